"""A second branch-and-bound search raced in a subprocess (``bnb``'s ``race`` option).

No single branching rule wins on the paper-like suite: ordering MAYBE by a tight row
(``branching="row"``) proves some instances ten times sooner than reliability branching
and others six times later (``docs/benchmarks.md``, section "bnb_options"). HiGHS MILP
uses both cores of a two-core machine; ``bnb`` uses the second one for the other rule.

The two searches solve the same problem and talk over a private socket pair:

- ``("inc", selected)``: a new incumbent (the receiver re-evaluates it from its table);
- ``("bound", bound, nodes)``: the sender's proven global bound, about four times a second;
- ``("result", status, bound, selected, nodes)``: the subprocess's last word;
- ``("stop",)``: the main search is done, the subprocess reports and exits.

Each side prunes against the better incumbent and may close on the other's bound: both
bounds are proofs for the same table, so their minimum is one too. The subprocess is a
fresh interpreter (``python -m milpgrasp.solvers._race FD``), never a fork: a forked
HiGHS thread pool can deadlock, and spawning through :mod:`multiprocessing` would
re-import the caller's main module. POSIX only (it passes a descriptor to the child).
"""

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from multiprocessing.connection import Connection

__all__ = ["available", "Link", "Peer"]

SHARE_EVERY = 0.25  # seconds between bound messages


def available():
    """True where a raced search can run (POSIX: a descriptor is passed to the child)."""
    return os.name == "posix"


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


class Peer(Link):
    """The main search's end: starts the subprocess and stops it again.

    Parameters
    ----------
    problem : SelectionProblem
    options : dict
        ``_Search`` keyword arguments for the raced search (branching included).
    incumbent : (k,) int ndarray or None
        The main search's incumbent, handed over at the start.
    """

    def __init__(self, problem, options, incumbent):
        ours, theirs = socket.socketpair()
        env = dict(os.environ)
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            env.setdefault(var, "1")
        self.stderr = tempfile.TemporaryFile()
        self.error_text = ""  # the tail of its standard error, once it has ended
        self.killed = False  # True when `finish` had to kill it
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "milpgrasp.solvers._race", str(theirs.fileno())],
                pass_fds=(theirs.fileno(),),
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
        super().__init__(Connection(ours.detach()))
        self.send(("start", problem, options, incumbent))

    def finish(self, handle, done, timeout):
        """Ask the subprocess to stop, pass its messages (lists) to `handle` until `done()`
        (its result has arrived), the channel closes or `timeout` seconds have passed,
        and reap the process (killed if it has not exited by then)."""
        self.send(("stop",))
        deadline = time.perf_counter() + timeout
        while not done() and self.alive and time.perf_counter() < deadline:
            handle(self.poll(0.05))
        self.close()
        try:
            self.proc.wait(timeout=0.2)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            self.killed = True
        self.error_text = self._read_stderr()

    def _read_stderr(self, limit=400):
        try:
            self.stderr.seek(0)
            return self.stderr.read().decode("utf-8", "replace").strip()[-limit:]
        except (OSError, ValueError):
            return ""
        finally:
            self.stderr.close()


def main(argv):
    """The subprocess: read the problem, search, report, exit."""
    from .bnb import _Search

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the main search handles Ctrl-C and stops us
    link = Link(Connection(int(argv[1])))
    msgs = link.poll(timeout=30.0)
    if not msgs or msgs[0][0] != "start":
        return 1
    _, problem, options, incumbent = msgs[0]
    search = _Search(problem, **options)
    search.link = link
    if incumbent is not None:
        search.offer(incumbent, shared=True)
    search.receive(msgs[1:])
    status, bound = search.run()
    link.send(("result", status.name, bound, search.incumbent, search.nodes))
    link.close()
    return 0


if __name__ == "__main__":  # pragma: no cover - runs in the subprocess
    sys.exit(main(sys.argv))
