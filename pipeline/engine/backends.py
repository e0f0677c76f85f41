"""Running many units: in this process, in local worker processes, or on a Dask cluster.

The outputs are identical whichever is used; only the order in which units complete differs.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

WATCHDOG_S = 0.5
"""How often a worker checks that the process that started it is still alive (s)."""


def run_units(
    job: Callable[[Any], Any], args: Sequence[Any], *, jobs: int = 1, scheduler: str | None = None
) -> Iterator[Any]:
    """Yield ``job(a)`` for every ``a`` of ``args`` as each completes.

    ``scheduler`` (a Dask scheduler address) wins over ``jobs``; ``jobs > 1`` runs that many
    local processes; else the units run one after the other in this process. ``job`` and its
    arguments must be picklable for the first two.
    """
    if scheduler:
        from dask.distributed import Client, as_completed

        with Client(scheduler) as client:
            for future in as_completed(client.map(job, args, pure=False)):
                yield future.result()
    elif jobs > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        pool = ProcessPoolExecutor(
            max_workers=jobs, initializer=_worker_start, initargs=(os.getpid(),)
        )
        try:
            for future in as_completed([pool.submit(job, a) for a in args]):
                yield future.result()
        except BaseException:  # Ctrl-C, SIGTERM, a failed unit: stop the workers now
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown()
    else:
        for a in args:
            yield job(a)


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
