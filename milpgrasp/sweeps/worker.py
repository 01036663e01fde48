"""A local worker process of a sweep: reads runs from its stdin, writes rows to its stdout.

Started by :func:`~milpgrasp.sweeps.run_sweep` as ``python -c BOOT`` (see :data:`BOOT`),
not through :mod:`multiprocessing`, so that a sweep needs no resource tracker and the
worker's life is tied to its parent's in two ways:

- on Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)``: the kernel kills the worker the moment
  its parent dies, even in the middle of a solve that holds the GIL;
- everywhere, its stdin is a lifeline: the parent's end closes when the parent exits or
  dies, and the worker then stops (SIGTERM to itself, so that solvers clean up their own
  subprocesses; ``os._exit`` two seconds later if that did not end it).

The worker ignores SIGINT: Ctrl-C at a terminal reaches the whole process group, and the
parent alone decides what an interrupted sweep does (it stops its workers).

Protocol: one JSON object per line; the worker says ``{"ready": true}`` once imported,
the parent sends ``{"id": N, "settings": {...}}``, the worker answers
``{"id": N, "row": {...}}``. The solvers' own output (their fd 1) is
sent to stderr so that it never mixes with the rows.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import sys
import threading
import time
from types import FrameType
from typing import NoReturn

__all__ = ["BOOT", "main"]

PARENT_VAR = "MILPGRASP_SWEEP_PARENT"
PATH_VAR = "MILPGRASP_SWEEP_PATH"
THREADS_VAR = "MILPGRASP_SWEEP_THREADS"
_PR_SET_PDEATHSIG = 1

# Run with `python -c`: the death signal is armed before the heavy imports, and a parent
# that died before that is noticed (the worker has been adopted by another process).
BOOT = f"""\
import os, signal, sys
signal.signal(signal.SIGINT, signal.SIG_IGN)
if sys.platform.startswith("linux"):
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl({_PR_SET_PDEATHSIG}, int(signal.SIGKILL), 0, 0, 0)
    except Exception:
        pass
if os.getppid() != int(os.environ["{PARENT_VAR}"]):
    os._exit(1)
import json
sys.path[:] = json.loads(os.environ["{PATH_VAR}"])
from milpgrasp.sweeps.worker import main
main()
"""

_GRACE = 2.0  # seconds a worker whose parent is gone has to stop by SIGTERM before os._exit


def _stop(signum: int, frame: FrameType | None) -> NoReturn:
    raise SystemExit(128 + signum)


def main() -> None:
    """The worker's loop (see the module docstring)."""
    from .results import _json_default
    from .run import _error_row, _init_worker, run_one

    threads = int(os.environ.get(THREADS_VAR, "1"))
    channel = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    signal.signal(signal.SIGTERM, _stop)
    tasks: queue.Queue[bytes | None] = queue.Queue()
    state = {"busy": False}

    def lifeline() -> None:
        for line in sys.stdin.buffer:
            tasks.put(line)
        tasks.put(None)
        if state["busy"]:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(_GRACE)
            os._exit(1)

    threading.Thread(target=lifeline, name="milpgrasp-sweep-lifeline", daemon=True).start()
    _init_worker(threads)
    channel.write(b'{"ready": true}\n')
    channel.flush()
    while True:
        line = tasks.get()
        if line is None:
            return
        message = json.loads(line)
        state["busy"] = True
        start = time.perf_counter()
        row = run_one(message["settings"], threads=threads)
        try:
            text = json.dumps({"id": message["id"], "row": row}, default=_json_default)
        except (TypeError, ValueError) as exc:
            text = json.dumps({"id": message["id"], "row": _error_row(message["settings"], exc, time.perf_counter() - start)})
        state["busy"] = False
        try:
            channel.write((text + "\n").encode())
            channel.flush()
        except (BrokenPipeError, OSError):
            os._exit(1)
