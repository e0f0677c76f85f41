"""The output folder's lock (one run at a time writes to it) and the run's log file."""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import logging
import os
import signal
import sys
from pathlib import Path

from pipeline.errors import JumplabError

LOCK_FILE = ".jumplab.lock"
LOG_FOLDER = "logs"

log = logging.getLogger("jumplab")


_HELD: set[int] = set()
"""File descriptors of the locks this process holds (a forked worker closes its copies)."""


@contextlib.contextmanager
def output_lock(out_dir: Path):
    """Hold an exclusive lock on ``out_dir`` for a run; a second concurrent run is refused.

    The lock is an ``flock`` on ``OUT/.jumplab.lock``, which holds the holder's pid and
    command line; it dies with the process that holds it (worker processes close their
    inherited copy: :func:`release_inherited`). A lock file left by a run that was killed
    is taken over with a message; a finished run removes it. While the lock is held,
    SIGTERM unwinds the run like Ctrl-C (temporary folders removed, the lock file too).
    """
    if out_dir.exists() and not out_dir.is_dir():
        raise JumplabError("is a file, expected an output folder", path=out_dir)
    path = out_dir / LOCK_FILE
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fd = _locked_fd(path)
    except OSError as err:  # a file of that name, a read-only or missing parent, ...
        raise JumplabError(
            f"cannot write to the output folder ({err.strerror})", path=out_dir
        ) from None
    if fd is None:
        raise JumplabError(
            "another jumplab run is writing to this output folder; wait for it to finish",
            path=out_dir,
        )
    _HELD.add(fd)
    previous_term = _unwind_on_sigterm()
    try:
        left = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
        if left:
            log.warning(
                "%s: taking over the lock of an earlier run that ended without releasing it "
                "(pid %s)",
                out_dir,
                left[:200],
            )
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()} {' '.join(sys.argv)}\n".encode(), 0)
        yield
    finally:
        if previous_term is not None:
            signal.signal(signal.SIGTERM, previous_term)
        with contextlib.suppress(OSError):
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                os.unlink(path)  # still holding the lock: nobody else can have taken it
        _HELD.discard(fd)
        os.close(fd)  # releases the flock


def _locked_fd(path: Path) -> int | None:
    """An fd of ``path`` holding its exclusive flock, or None when another process holds it.

    Retries when the file was removed or replaced between opening and locking it (a run
    finishing at that moment): the lock must be on the file that is there.
    """
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        except BaseException:
            os.close(fd)
            raise
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)


def _unwind_on_sigterm():
    """Make SIGTERM raise :class:`Terminated` in the main thread; the previous handler, or
    None when this is not the main thread (signals cannot be set there)."""

    def handler(signum, frame):
        raise Terminated()

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:
        return None


class Terminated(BaseException):  # noqa: N818 - like KeyboardInterrupt, a signal, not an error
    """SIGTERM received during a run (exit status 143)."""


def release_inherited() -> None:
    """In a forked worker: close the copies of the parent's lock fds (so the lock dies with
    the parent) and restore SIGTERM's default action."""
    for fd in list(_HELD):
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD.clear()
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextlib.contextmanager
def run_log(out_dir: Path):
    """Log everything of this run (debug level, tracebacks included) to OUT/logs/run-*.log."""
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%dT%H%M%SZ")
    folder = Path(out_dir) / LOG_FOLDER
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handler = logging.FileHandler(folder / f"run-{stamp}-{os.getpid()}.log", encoding="utf-8")
    except OSError as err:
        raise JumplabError(f"cannot write the run log ({err.strerror})", path=folder) from None
    handler.setLevel(logging.DEBUG)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    previous = log.level
    log.addHandler(handler)
    log.setLevel(logging.DEBUG)
    try:
        yield
    finally:
        log.removeHandler(handler)
        log.setLevel(previous)
        handler.close()
