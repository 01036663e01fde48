"""Who compiles the numba kernels: the background process, and whether a caller may use them now.

The room of :mod:`milpgrasp._jit` that decides who compiles. A solve never waits for a
compile it can do without: the callers with a NumPy path ask :func:`available`, True when
the module's kernels are loaded or known to be cached (:func:`milpgrasp._jit_cache.is_ready`);
otherwise it starts one background process (``python -m milpgrasp._jit warm MODULE``, at low
priority, in its own session so that a Ctrl-C of the run does not stop it) that compiles them
into the cache (:func:`warm`: the module's warm function in :mod:`milpgrasp.solvers._warm`),
logs one line, and returns False: the caller takes its NumPy path meanwhile. The direction
search, which has no NumPy path, waits for the same process (:func:`prepare`) within its
time limit. With no disk cache (or after a failed write) nothing is compiled in the
background. ``MILPGRASP_JIT=sync`` compiles in the caller (as the background process itself
does).
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import threading
import time
from typing import Any, Callable

from . import _jit_cache as _cache
from ._jit_cache import _READY, _numba_version, _remove, cache_root, is_ready, module_dir

__all__ = ["KERNEL_MODULES", "available", "prepare", "loaded", "warm"]

_LOG = logging.getLogger("milpgrasp.jit")

#: Kernel module -> (what it computes, for the message; the function that warms it: compiles
#: every specialisation its callers use, ``module:function``).
KERNEL_MODULES = {
    "milpgrasp.solvers._polish_kernel": ("swap polish", "milpgrasp.solvers._warm:polish"),
    "milpgrasp.oracle.kernels": ("facet scan", "milpgrasp.solvers._warm:facets"),
    "milpgrasp.solvers.dsearch.kernels": ("direction search", "milpgrasp.solvers._warm:dsearch"),
    "milpgrasp.solvers._probe_kernel": ("descent of the true metric's cheap looks", "milpgrasp.solvers._warm:probe"),
    "milpgrasp._score_kernels": ("grasp scoring", "milpgrasp.solvers._warm:score"),
    "milpgrasp.oracle._cell_kernels": ("oracle cell search", "milpgrasp.oracle.fast_cells:warm"),
    "milpgrasp.solvers.relax._simplex_kernel": ("dual simplex of the node LPs", "milpgrasp.solvers._warm:simplex"),
}
#: The modules whose callers have no NumPy path (they wait for the compile, within their limits).
_NO_NUMPY_PATH = ("milpgrasp.solvers.dsearch.kernels",)
#: How long a compile takes, for the message: the demo's two modules about 19 s on a quiet
#: machine, the first three 82 s on a loaded one (section "first_run" of docs/benchmarks.md).
_ABOUT = "10-30 s"

_WARMING = "WARMING"
#: A warming lock older than this is taken over (a warmer that was killed).
_STALE_SECONDS = 900.0
#: Seconds between two looks at the disk for a ``READY`` mark (available() runs in loops).
_LOOK_EVERY = 0.1

# -- the state of this process ----------------------------------------------------------

_in_warmer = False  # set in the background process: it compiles in its own thread, silently
_state_lock = threading.Lock()
_loaded: set[str] = set()
_warmers: dict[str, Any] = {}  # name -> the Popen of our background compile
_last_look: dict[str, float] = {}
_announced: list[str] = []


def _announce(name: str, background: bool) -> None:
    """The one line per process that says kernels are being compiled (the first compile says it)."""
    if _announced or _in_warmer:
        return
    _announced.append(name)
    if cache_root() is None or _cache._disk_failed:
        later = "not cached: no writable cache directory"
    else:
        later = "cached for later runs"
    if not background:
        _LOG.warning("compiling numba kernels once (about %s; %s)", _ABOUT, later)
    elif name in _NO_NUMPY_PATH:
        _LOG.warning("compiling numba kernels once, in the background (about %s; %s); the %s waits for them",
                     _ABOUT, later, KERNEL_MODULES[name][0])
    else:
        _LOG.warning("compiling numba kernels once, in the background (about %s; %s); NumPy meanwhile",
                     _ABOUT, later)


# -- who compiles --------------------------------------------------------------------------

def _mode() -> str:
    if _in_warmer:
        return "sync"
    return os.environ.get("MILPGRASP_JIT", "background").strip().lower() or "background"


def _lock_holder(path: str) -> int | None:
    """The pid of a live warmer holding the lock file `path`, else None (and a stale lock removed)."""
    try:
        with open(path) as f:
            pid, started = (float(x) for x in f.read().split())
    except (OSError, ValueError):
        return None
    alive = True
    if os.name == "posix":  # (on Windows os.kill would end the process: the age decides there)
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            alive = False
        except OSError:
            pass
    if alive and time.time() - started < _STALE_SECONDS:
        return int(pid)
    _remove(path)
    return None


#: The background process: this package (the directory holding it first on the path while it
#: is imported, whatever the process's own path finds first), then :func:`_main`.
_WARMER = ("import sys; sys.path.insert(0, sys.argv[1]); from milpgrasp import _jit_background as b; "
           "sys.path.remove(sys.argv[1]); sys.exit(b._main(sys.argv[2:]))")


def _spawn(name: str) -> bool:
    """Start the background compile of `name` unless one runs (here or in another process).

    False when none runs and none could be started (no disk cache, or ours failed).
    """
    running = _warmers.get(name)
    if running is not None and running.poll() is None:
        return True
    path = module_dir(name)
    if path is None or _cache._disk_failed:
        return False
    lock = os.path.join(path, _WARMING)
    if _lock_holder(lock) is not None:
        return True
    if running is not None:  # ours ended without its READY mark: it failed, compile here
        return False
    env = dict(os.environ)
    env["MILPGRASP_CACHE_DIR"] = str(cache_root())
    try:
        os.makedirs(path, exist_ok=True)
        log = open(os.path.join(path, "warm.log"), "wb")
    except OSError:
        return False
    with log:
        kwargs: dict[str, Any] = {}
        if os.name == "posix":
            kwargs["start_new_session"] = True  # a Ctrl-C of the run does not stop the compile
        else:
            kwargs["creationflags"] = getattr(subprocess, "CREATE_NEW_PROCESS_GROUP", 0)
        try:
            proc = subprocess.Popen([sys.executable, "-c", _WARMER, os.path.dirname(_cache._PACKAGE_DIR), "warm", name],
                                    env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                    cwd=path, **kwargs)
        except OSError:
            return False
    try:  # the warmer writes it too; written here at once, no second warmer starts meanwhile
        with open(lock, "w") as f:
            f.write(f"{proc.pid} {time.time()}")
    except OSError:
        pass
    _warmers[name] = proc
    _announce(name, True)
    return True


def available(name: str) -> bool:
    """Whether the kernels of module `name` can be called now without compiling in this thread.

    True when they are loaded in this process, or cached (the module's ``READY`` mark), or
    with ``MILPGRASP_JIT=sync``. Otherwise their compile is started in the background (once)
    and this returns False at once: the caller takes its NumPy path. With no disk cache (or
    after a failed write) nothing is compiled for such callers: a compile in this process
    would hold the interpreter for longer than the NumPy path costs a run. Cheap enough for
    loops (the disk is looked at every 0.1 s at most).
    """
    if name in _loaded:
        return True
    if _mode() == "sync":
        return True
    now = time.monotonic()
    if now - _last_look.get(name, -1.0) < _LOOK_EVERY:
        return False
    _last_look[name] = now
    with _state_lock:
        if is_ready(name):
            _loaded.add(name)
            return True
        _spawn(name)  # (none started: no disk cache, or the background compile failed: NumPy for good)
    return False


def prepare(name: str, stop: Callable[[], bool] | None = None, poll: float = 0.05) -> bool:
    """Make the kernels of `name` cheap to load, for a caller that has no NumPy path.

    Waits (polling `stop`) while a background process compiles them into the cache, starting
    it if needed; returns True when they are cached, loaded, or must be compiled by the caller
    (no disk cache, or the background compile failed), False when `stop()` ended the wait.
    """
    if name in _loaded or _mode() == "sync":
        return True
    while True:
        with _state_lock:
            if is_ready(name):
                return True
            if not _spawn(name):
                return True
        if stop is not None and stop():
            return False
        time.sleep(poll)


def loaded(name: str) -> None:
    """Record that the kernels of `name` are loaded in this process (their caller imported them)."""
    _loaded.add(name)


def warm(name: str) -> float:
    """Compile (or load) every specialisation of kernel module `name` that its callers use; seconds.

    In the background process, also writes the module's ``READY`` mark once everything was
    compiled and saved (not after a failed write: the mark promises a cache).
    """
    import importlib

    start = time.perf_counter()
    if name not in KERNEL_MODULES:
        raise ValueError(f"`name` must be one of {sorted(KERNEL_MODULES)}, got {name!r}")
    module, func = KERNEL_MODULES[name][1].split(":")
    getattr(importlib.import_module(module), func)()
    seconds = time.perf_counter() - start
    _loaded.add(name)
    path = module_dir(name)
    if path is not None and not _cache._disk_failed:
        try:
            with open(os.path.join(path, _READY), "w") as f:
                files = sorted(n for n in os.listdir(path) if n.endswith((".nbi", ".nbc")))
                json.dump({"seconds": round(seconds, 2), "numba": _numba_version(), "files": files}, f)
        except OSError:
            pass
        else:
            _cache.prune(name)
    return seconds


def _main(argv: list[str]) -> int:
    """``python -m milpgrasp._jit warm [--no-nice] [MODULE ...]``: compile kernel modules into the
    cache (all by default; what the background process runs, at low priority unless
    ``--no-nice``, and what an installer may run)."""
    global _in_warmer
    if not argv or argv[0] != "warm":
        print("usage: python -m milpgrasp._jit warm [--no-nice] [MODULE ...]", file=sys.stderr)
        return 2
    _in_warmer = True
    nice = "--no-nice" not in argv
    names = [a for a in argv[1:] if a != "--no-nice"] or list(KERNEL_MODULES)
    if os.name == "posix" and nice:
        try:
            os.nice(10)  # the run that started it keeps its core
        except OSError:
            pass
    status = 0
    for name in names:
        path = module_dir(name)
        lock = os.path.join(path, _WARMING) if path is not None else None
        if lock is not None:
            try:
                with open(lock, "w") as f:
                    f.write(f"{os.getpid()} {time.time()}")
            except OSError:
                lock = None
        try:
            seconds = warm(name)
            print(f"{name}: {seconds:.1f} s", flush=True)
        except Exception as exc:  # noqa: BLE001  (reported; the callers compile themselves)
            print(f"{name}: failed: {exc!r}", flush=True)
            status = 1
        finally:
            if lock is not None:
                _remove(lock)
        if _cache._disk_failed:
            status = 3
    return status
