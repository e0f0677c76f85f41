"""The engine: runs declared stages over units (sessions, the study) with a content-hash cache.

It knows nothing of any particular stage. By job:

- :mod:`~pipeline.engine.declare` — what a stage is (:class:`Stage`, :class:`Param`), parameter
  resolution and stage selection;
- :mod:`~pipeline.engine.cache` — cache keys (inputs, parameters, code version), stored results
  and provenance;
- :mod:`~pipeline.engine.store` — building a stage folder under a temporary name and swapping it
  in whole, and recovering from a swap that a kill interrupted;
- :mod:`~pipeline.engine.chain` — running one stage, and the chain of stages of one unit;
- :mod:`~pipeline.engine.backends` — where units and stages run: in this process, in local processes
  or on a Dask cluster;
- :mod:`~pipeline.engine.lock` — the output folder's lock and the run's log file.

The stages themselves are declared in :mod:`pipeline.stages`; :mod:`pipeline.runner` puts the
two together for ``jumplab run`` and ``jumplab study``.
"""
