"""The lock that gives one sweep at a time a results file: an exclusive advisory lock on a
sidecar file ``<results>.lock`` that names the holder.

The lock is the operating system's (``flock`` on POSIX, ``msvcrt.locking`` on Windows), so
it goes away with its process, even after ``kill -9``: a stale sidecar file is never an
obstacle. The sidecar holds ``pid host`` of the holder, for the message a second sweep
prints; the holder removes it when it lets go.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Literal

__all__ = ["ResultsFileLocked", "ResultsLock", "lock_path"]

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    # the optional-module idiom: `fcntl is None` selects msvcrt below
    fcntl = None  # type: ignore[assignment]
    import msvcrt


class ResultsFileLocked(OSError):
    """Another sweep (another process) holds the lock of the results file."""


def lock_path(results: str | os.PathLike[str]) -> Path:
    """The sidecar lock file of a results file: ``<results>.lock`` next to it."""
    file = Path(results)
    return file.with_name(file.name + ".lock")


def _try_lock(fd: int) -> bool:
    try:
        if fcntl is not None:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        else:  # pragma: no cover - Windows
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
    except OSError:
        return False
    return True


def _holder(path: str | os.PathLike[str]) -> str:
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace").split()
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

    def acquire(self) -> ResultsLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        told = False
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            if _try_lock(fd):
                # the holder before us may have removed the file after we opened it: our lock is
                # then on a name nobody else can find, so start again on the current file
                try:
                    same = os.path.samestat(os.fstat(fd), os.stat(self.path))
                except FileNotFoundError:
                    same = False
                if same:
                    break
                os.close(fd)
                continue
            os.close(fd)
            holder = _holder(self.path)
            if not self.wait:
                raise ResultsFileLocked(
                    f"results file {str(self.results)!r} is in use by another sweep ({holder}); "
                    "wait for it to finish or pass --wait"
                )
            if not told and self.on_wait is not None:
                self.on_wait(holder)
                told = True
            time.sleep(self.poll)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
        self.fd = fd
        return self

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            if fcntl is not None:
                os.unlink(self.path)  # while still locked, so no one locks a removed file
        except OSError:
            pass
        finally:
            os.close(self.fd)  # closing the descriptor lets go of the lock
            self.fd = None

    def __enter__(self) -> ResultsLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> Literal[False]:
        self.release()
        return False
