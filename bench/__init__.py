"""Benchmarks run by ``make bench``: each ``bench_*.py`` module has a ``main()`` that prints
its measurements — speed and memory as ratios against a baseline measured in the same run, and
(``bench_com_check``) the com stage's and the CoM check's errors against generated truth."""
