"""Where units and stages run: in this process, in local worker processes, or on a Dask cluster.

:func:`workers` opens one executor for a whole run: the sessions (:func:`run_units`) and then
the study stages (:func:`pipeline.engine.chain.run_chain`) are submitted to it, so the worker
processes that ran the sessions, their imports done, run the study stages too. The outputs are
identical whichever is used; only the order in which units and stages complete differs.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from typing import Any

WATCHDOG_S = 0.5
"""How often a worker checks that the process that started it is still alive (s)."""


class InProcess(Executor):
    """Runs each call in this process when it is submitted (``--jobs 1``): a caller that
    collects what finished after each submission runs everything one after the other."""

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as err:  # re-raised by result(); Ctrl-C and exits propagate here
            future.set_exception(err)
        return future


@contextlib.contextmanager
def workers(jobs: int = 1, scheduler: str | None = None) -> Iterator[Executor]:
    """The executor of a run: a Dask cluster's at ``scheduler`` (which wins over ``jobs``),
    ``jobs > 1`` local worker processes, else :class:`InProcess`. What is submitted to the
    first two must be picklable. An exception (Ctrl-C, SIGTERM, a broken worker) stops the
    local workers at once."""
    if scheduler:
        from dask.distributed import Client

        with Client(scheduler) as client:
            yield client.get_executor(pure=False)
    elif jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(
            max_workers=jobs, initializer=_worker_start, initargs=(os.getpid(),)
        )
        try:
            yield pool
        except BaseException:
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown()
    else:
        yield InProcess()


def run_units(job: Callable[[Any], Any], args: Sequence[Any], executor: Executor) -> Iterator[Any]:
    """Yield ``job(a)`` for every ``a`` of ``args`` as each completes (in order in process)."""
    running: list[Future] = []
    for a in args:
        running.append(executor.submit(job, a))
        yield from (f.result() for f in finished(running, block=False))
    while running:
        yield from (f.result() for f in finished(running, block=True))


def finished(running: list[Future], *, block: bool) -> list[Future]:
    """The futures of ``running`` that are done, taken out of it in its order; with ``block``
    at least one (waiting for it) unless ``running`` is empty."""
    done, _ = wait(running, timeout=None if block else 0, return_when=FIRST_COMPLETED)
    out = [f for f in running if f in done]
    running[:] = [f for f in running if f not in done]
    return out


def _worker_start(parent_pid: int) -> None:
    """First thing in a local worker: drop the inherited lock, and die with the parent.

    A parent killed by SIGKILL or SIGTERM (``timeout``, a batch scheduler, the OOM killer)
    must not leave workers behind: on Linux the kernel sends SIGKILL when the parent dies
    (``PR_SET_PDEATHSIG``); everywhere a watchdog thread exits when the parent pid changes.
    """
    from pipeline.engine.lock import release_inherited

    release_inherited()
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the line above
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        threading.Event().wait(WATCHDOG_S)
    os._exit(1)
