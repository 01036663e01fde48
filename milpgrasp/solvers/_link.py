"""One end of a channel between two searches (a send that never raises, a receive that never
blocks), and the worker process at its other end: spawned, reaped, its error output kept.
Messages are named tuples, one type per kind; the two both searches send are here.

Shared by the raced search of ``bnb`` (:mod:`milpgrasp.solvers.bnb.race`) and the second
process of ``dsearch`` (:mod:`milpgrasp.solvers.dsearch.parallel`).
"""

import os
import socket
import subprocess
import sys
import tempfile
from multiprocessing.connection import Connection
from typing import NamedTuple

import numpy as np

__all__ = ["Incumbent", "Link", "Stop", "WorkerLink"]

#: the thread pools a worker process runs with one thread (the two searches share the cores)
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class Incumbent(NamedTuple):
    """A new incumbent of the sender (indices; the receiver re-evaluates it): a message of both searches."""

    selected: np.ndarray


class Stop(NamedTuple):
    """The main side is done: the worker reports and exits (a message of both searches)."""


class Link:
    """One end of the channel: a send that never raises, a receive that never blocks.

    A peer that died or closed its end is simply gone (``alive`` turns False): the
    search on this side goes on alone.
    """

    def __init__(self, conn):
        self.conn = conn
        self.alive = True

    def send(self, msg):
        if not self.alive:
            return
        try:
            self.conn.send(msg)
        except (OSError, ValueError):
            self.alive = False

    def poll(self, timeout=0.0):
        """Every message already waiting (after waiting up to `timeout` for the first)."""
        out = []
        while self.alive:
            try:
                if not self.conn.poll(timeout):
                    break
                out.append(self.conn.recv())
            except (EOFError, OSError):
                self.alive = False
            timeout = 0.0
        return out

    def close(self):
        self.alive = False
        self.conn.close()


class WorkerLink(Link):
    """A :class:`Link` to a fresh interpreter, ``python -m MODULE FD`` (never a fork: a forked
    HiGHS thread pool can deadlock).

    `module` reads its end of a socket pair from descriptor ``FD``; `pass_fds` are further
    descriptors it inherits, `thread_vars` the environment variables set to 1 unless the
    caller's environment sets them. The standard error goes to a temporary file, whose tail
    :meth:`stderr_tail` reads once. The checkout this module belongs to goes first on the
    worker's ``PYTHONPATH``.
    """

    def __init__(self, module, *, pass_fds=(), thread_vars=THREAD_VARS):
        ours, theirs = socket.socketpair()
        env = dict(os.environ)
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
        for var in thread_vars:
            env.setdefault(var, "1")
        self.stderr = tempfile.TemporaryFile()  # noqa: SIM115  (read and closed in stderr_tail)
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", module, str(theirs.fileno())],
                pass_fds=(theirs.fileno(), *pass_fds),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=self.stderr,
                env=env,
            )
        except BaseException:  # OSError, ValueError (no usable interpreter), interrupts
            ours.close()
            self.stderr.close()
            raise
        finally:
            theirs.close()
        Link.__init__(self, Connection(ours.detach()))

    def reap(self, timeout):
        """Wait up to `timeout` seconds for the process to exit, else kill it; True when killed."""
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            return True
        return False

    def stderr_tail(self, limit):
        """The last `limit` characters of its standard error (stripped; "" when unreadable);
        the file is closed."""
        try:
            self.stderr.seek(0)
            return self.stderr.read().decode("utf-8", "replace").strip()[-limit:]
        except (OSError, ValueError):
            return ""
        finally:
            self.stderr.close()
