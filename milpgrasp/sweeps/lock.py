"""The lock that gives one sweep at a time a results file: an exclusive lock on a sidecar
file ``<results>.lock`` (the :mod:`filelock` package), and a note ``<results>.lock.holder``
that names the holder.

The lock is the operating system's (``flock`` on POSIX, ``msvcrt.locking`` on Windows,
through :class:`filelock.FileLock`), so it goes away with its process, even after
``kill -9``: a stale sidecar file is never an obstacle. The holder's ``pid host`` is kept in
a second file, for the message a second sweep prints, because :mod:`filelock` may truncate
the lock file when it opens it (its 3.x releases do); the holder removes both when it lets
go, the lock file while still holding it (a process that locked the removed file sees that
it has no link left and starts again: :mod:`filelock` checks).
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import filelock

__all__ = ["ResultsFileLocked", "ResultsLock", "lock_path"]


class ResultsFileLocked(OSError):
    """Another sweep (another process) holds the lock of the results file."""


def lock_path(results: str | os.PathLike[str]) -> Path:
    """The sidecar lock file of a results file: ``<results>.lock`` next to it."""
    file = Path(results)
    return file.with_name(file.name + ".lock")


def _holder_path(lock: Path) -> Path:
    return lock.with_name(lock.name + ".holder")


def _holder(path: str | os.PathLike[str]) -> str:
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace").split()
    except FileNotFoundError:  # between the holder's lock and its note
        return "a process that is starting"
    except OSError:
        return "an unknown process"
    if len(text) >= 2:
        return f"pid {text[0]} on {text[1]}"
    if text:
        return f"pid {text[0]}"
    return "a process that is starting"


class ResultsLock:
    """An exclusive lock on a results file for the duration of a sweep.

    Parameters
    ----------
    results : str or Path
        The results file (the lock is its sidecar ``<results>.lock``).
    wait : bool, default False
        Wait for the holder to finish instead of raising at once.
    poll : float, default 0.2
        Seconds between attempts while waiting.
    on_wait : callable, optional
        Called once with the holder's description when the lock is busy and `wait` is set.

    Raises
    ------
    ResultsFileLocked
        On :meth:`acquire` (or entering the ``with`` block), when another process holds the
        lock and `wait` is false.
    """

    def __init__(
        self,
        results: str | os.PathLike[str],
        *,
        wait: bool = False,
        poll: float = 0.2,
        on_wait: Callable[[str], object] | None = None,
    ) -> None:
        self.results = Path(results)
        self.path = lock_path(results)
        self.wait = bool(wait)
        self.poll = float(poll)
        self.on_wait = on_wait
        self.fd: int | None = None
        self._lock: filelock.FileLock | None = None

    def acquire(self) -> ResultsLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        lock = filelock.FileLock(str(self.path))
        try:
            lock.acquire(timeout=0)
        except filelock.Timeout:
            holder = _holder(_holder_path(self.path))
            if not self.wait:
                raise ResultsFileLocked(
                    f"results file {str(self.results)!r} is in use by another sweep ({holder}); "
                    "wait for it to finish or pass --wait"
                ) from None
            if self.on_wait is not None:
                self.on_wait(holder)
            # polled here rather than by a blocking acquire: filelock refuses to block on a lock
            # that another instance in the same thread holds (a deadlock it cannot tell from
            # a holder in another thread that is about to let go)
            while True:
                time.sleep(self.poll)
                try:
                    lock.acquire(timeout=0)
                    break
                except filelock.Timeout:
                    continue
        self._lock = lock
        note = _holder_path(self.path)
        note.write_text(f"{os.getpid()} {socket.gethostname()}\n", encoding="utf-8")
        self.fd = 0  # held (kept for callers that test it)
        return self

    def release(self) -> None:
        lock, self._lock = self._lock, None
        if lock is None:
            return
        self.fd = None
        for path in (_holder_path(self.path), self.path):  # while still locked, so no one keeps a removed file
            try:
                os.unlink(path)
            except OSError:
                pass
        lock.release()

    def __enter__(self) -> ResultsLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> Literal[False]:
        self.release()
        return False
