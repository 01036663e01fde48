"""The compile cache of every numba kernel module: where it lives, how it is checked, who compiles.

Every ``@njit(cache=True)`` of milpgrasp goes through :func:`njit` here (the kernel modules
import it instead of numba's), which gives the dispatcher this module's cache instead of
numba's own. The policy, in one place:

Where (:func:`cache_root`, chosen once per process, the first writable of):
  1. ``MILPGRASP_CACHE_DIR`` (the value ``none`` keeps the kernels in memory);
  2. ``NUMBA_CACHE_DIR`` (a user's own numba cache directory is respected);
  3. ``__pycache__/numba`` inside the installed package (a source checkout, a writable venv);
  4. the user's cache directory: ``$XDG_CACHE_HOME/milpgrasp/numba`` or ``~/.cache/milpgrasp/numba``
     (``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows), so a read-only install
     compiles once per user;
  5. none: the kernels compile in memory for this process, with one warning.
  Each kernel module caches in its own subdirectory keyed by the module's source and the
  sources it imports its constants from, numba's and Python's versions and the machine
  (:func:`module_dir`), so an edit anywhere numba compiles in, or an upgrade, never loads
  stale code.

How: every cache file (numba's index ``.nbi`` and data ``.nbc``) is sealed with a SHA-256
of its content, checked before numba unpickles it. A truncated or corrupted file (it gave
``EOFError: Ran out of input`` on every later run, and flipped bits crashed the
interpreter) fails the check, is deleted and rebuilt by the next compile. A write that
fails (a full disk, a quota: ``OSError``) gives one warning and the process goes on
without writing to the cache.

Who compiles: a solve never waits for a compile it can do without. The callers with a NumPy
path ask :func:`available`: True when the module's kernels are loaded or known to be cached
(the module's ``READY`` mark, written once its kernels were compiled and saved); otherwise it
starts one background process (``python -m milpgrasp._jit warm MODULE``, at low priority,
in its own session so that a Ctrl-C of the run does not stop it) that compiles them into the
cache, logs one line, and returns False: the caller takes its NumPy path meanwhile, and
switches to the kernels when they are ready. The direction search, which has no NumPy
path, waits for the same background process in its loader thread (:func:`prepare`) within
its time limit. With no disk cache the compile runs in a thread of this process instead.
``MILPGRASP_JIT=sync`` compiles in the caller (as the background process itself does).
A compile of over a second in the caller's thread logs one line too.
"""

from __future__ import annotations

import errno
import hashlib
import json
import logging
import os
import pickle
import platform
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from typing import Any, Callable

__all__ = [
    "KERNEL_MODULES", "njit", "cache_root", "module_dir", "available", "prepare", "loaded", "is_ready", "warm",
    "CacheWarning",
]

_LOG = logging.getLogger("milpgrasp.jit")

#: Kernel module -> (what it computes, for the message; the function that warms it: compiles
#: every specialisation its callers use, ``module:function``).
KERNEL_MODULES = {
    "milpgrasp.solvers._polish_kernel": ("swap polish", "milpgrasp.solvers._warm:polish"),
    "milpgrasp.oracle.kernels": ("facet scan", "milpgrasp.solvers._warm:facets"),
    "milpgrasp.solvers.dsearch.kernels": ("direction search", "milpgrasp.solvers._warm:dsearch"),
    "milpgrasp.solvers._probe_kernel": ("descent of the true metric's cheap looks", "milpgrasp.solvers._warm:probe"),
}
#: The modules whose callers have no NumPy path (they wait for the compile, within their limits).
_NO_NUMPY_PATH = ("milpgrasp.solvers.dsearch.kernels",)
#: How long a compile takes, for the message: the demo's two modules about 19 s on a quiet
#: machine, all three 82 s on a loaded one (section "first_run" of docs/benchmarks.md).
_ABOUT = "10-30 s"

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))
_READY = "READY"
_WARMING = "WARMING"
#: A warming lock older than this is taken over (a warmer that was killed).
_STALE_SECONDS = 900.0
#: Seconds between two looks at the disk for a ``READY`` mark (available() runs in loops).
_LOOK_EVERY = 0.1
#: A compile in the caller's thread longer than this logs its line.
_SLOW_COMPILE = 1.0


class CacheWarning(UserWarning):
    """The compile cache cannot be used (no writable place, a failed write): kernels compile in memory."""


# -- where ------------------------------------------------------------------------------

def _user_cache_dir() -> str:
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or os.path.join(os.path.expanduser("~"), "AppData", "Local")
    elif sys.platform == "darwin":
        base = os.path.join(os.path.expanduser("~"), "Library", "Caches")
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "milpgrasp", "numba")


def _writable(path: str) -> bool:
    """Whether files can be created in `path` (made if missing). Tried, not asked: ``os.access``
    says yes to root on a read-only directory, and no to nothing."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return True
    except OSError:
        return False


def _candidates() -> list[tuple[str, str]]:
    out = []
    for var in ("MILPGRASP_CACHE_DIR", "NUMBA_CACHE_DIR"):
        value = os.environ.get(var, "").strip()
        if value:
            out.append((var, value))
    out.append(("package", os.path.join(_PACKAGE_DIR, "__pycache__", "numba")))
    out.append(("user", _user_cache_dir()))
    return out


_root_lock = threading.Lock()
_root: list[str | None] = []  # [] until chosen, then [path or None]
_disk_failed = False  # a write failed: nothing more is written in this process
_warned: set[str] = set()


def _warn_once(key: str, message: str) -> None:
    """One warning per `key` and process: a log line when the ``milpgrasp`` loggers are shown
    (the command line), else a :class:`CacheWarning`."""
    if key in _warned:
        return
    _warned.add(key)
    from ._logging import _has_handler

    if _has_handler(_LOG, logging.WARNING):
        _LOG.warning("%s", message.removeprefix("milpgrasp: "))
    else:
        warnings.warn(message, CacheWarning, stacklevel=3)


def cache_root() -> str | None:
    """The directory of the compile cache of this process, or None (kernels in memory).

    The first writable of the list in the module docstring; chosen once per process.
    """
    with _root_lock:
        if not _root:
            chosen = None
            tried = []
            for source, path in _candidates():
                if source == "MILPGRASP_CACHE_DIR" and path.lower() == "none":
                    _root.append(None)
                    return None
                if _writable(path):
                    chosen = os.path.abspath(path)
                    break
                tried.append(path)
            _root.append(chosen)
            if chosen is None:
                _warn_once("root", "milpgrasp: no writable place for the compile cache (tried "
                           + ", ".join(tried) + "); the numba kernels are compiled in memory when needed, "
                           "for this process only (set MILPGRASP_CACHE_DIR to a writable directory)")
        return _root[0]


def _module_file(name: str) -> str:
    parts = name.split(".")
    if parts[0] == "milpgrasp":
        return os.path.join(_PACKAGE_DIR, *parts[1:]) + ".py"
    module = sys.modules.get(name)
    if module is None or not getattr(module, "__file__", None):
        import importlib.util

        spec = importlib.util.find_spec(name)
        if spec is None or not spec.origin:
            raise ValueError(f"`name` {name!r} is not an importable module")
        return spec.origin
    return str(module.__file__)


def _imported_sources(path: str) -> list[str]:
    """The files of the relative imports of `path` (the constants numba compiles in), but this one."""
    import ast

    with open(path, "rb") as f:
        tree = ast.parse(f.read())
    here = os.path.dirname(path)
    out = []
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level:
            base = here
            for _ in range(node.level - 1):
                base = os.path.dirname(base)
            target = os.path.join(base, *(node.module or "").split(".")) if node.module else base
            for candidate in (target + ".py", os.path.join(target, "__init__.py")):
                if os.path.isfile(candidate) and os.path.abspath(candidate) != os.path.abspath(__file__):
                    out.append(candidate)
                    break
    return sorted(set(out))


def _numba_version() -> str:
    numba = sys.modules.get("numba")
    if numba is not None:
        return str(numba.__version__)
    from importlib.metadata import version

    return version("numba")


_dirs: dict[str, str] = {}


def module_dir(name: str) -> str | None:
    """The cache directory of kernel module `name` (``<root>/<name>-<key>``), or None (no cache).

    The key hashes the module's source, the sources of its relative imports, numba's and
    Python's versions and the machine: whatever changes what numba would compile.
    """
    root = cache_root()
    if root is None:
        return None
    found = _dirs.get(name)
    if found is None:
        path = _module_file(name)
        h = hashlib.sha256()
        for part in (_numba_version(), sys.version, getattr(sys, "abiflags", ""), platform.machine()):
            h.update(part.encode() + b"\0")
        for source in [path, *_imported_sources(path)]:
            with open(source, "rb") as f:
                h.update(f.read() + b"\0")
        found = _dirs[name] = os.path.join(root, f"{name}-{h.hexdigest()[:16]}")
    return found


_checked: set[str] = set()  # modules whose cache files were checked whole in this process


def is_ready(name: str) -> bool:
    """Whether kernel module `name` is known to be cached.

    Its ``READY`` mark exists, and (checked once per process: a few milliseconds for a few
    megabytes) every cache file the mark lists is there and passes its seal. A missing or
    damaged file removes the mark (and the damaged file): the module then compiles again in
    the background, numba reusing the entries that are sound, and this run takes its NumPy
    path instead of a compile of its own.
    """
    path = module_dir(name)
    if path is None:
        return False
    mark = os.path.join(path, _READY)
    if name in _checked:
        return os.path.exists(mark)
    try:
        with open(mark) as f:
            files = json.load(f).get("files", [])
    except (OSError, ValueError, AttributeError):
        return False
    sound = True
    for n in files:
        file = os.path.join(path, str(n))
        try:
            with open(file, "rb") as f:
                _unseal(f.read(), file)
        except _Damaged:
            _remove(file)
            sound = False
        except OSError:
            sound = False
    if not sound:
        _remove(mark)
        _LOG.info("the compile cache of %s was incomplete or damaged: it is rebuilt", name)
        return False
    _checked.add(name)
    return True


# -- how: the sealed cache files ----------------------------------------------------------------

_MAGIC = b"milpgrasp-jit-1\n"
_DIGEST = 32


class _Damaged(OSError):
    """A cache file that fails its check (an OSError, so numba's loader treats it as missing)."""


def _seal(payload: bytes) -> bytes:
    return _MAGIC + hashlib.sha256(payload).digest() + payload


def _unseal(blob: bytes, path: str) -> bytes:
    head = len(_MAGIC) + _DIGEST
    payload = blob[head:]
    if len(blob) < head or blob[: len(_MAGIC)] != _MAGIC or hashlib.sha256(payload).digest() != blob[len(_MAGIC):head]:
        raise _Damaged(errno.EIO, "damaged compile cache file", path)
    return payload


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


_classes: dict[str, Any] = {}


def _cache_classes() -> dict[str, Any]:
    """numba's cache classes, subclassed (built at the first kernel, when numba is imported)."""
    if _classes:
        return _classes
    from numba.core import caching

    class Locator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        def __init__(self, py_func, py_file, path):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = path

        def get_cache_path(self):
            return self._cache_path

    class Impl(caching.CompileResultCacheImpl):
        def __init__(self, py_func, path):  # numba's looks for a locator; ours is given
            import inspect

            self._lineno = py_func.__code__.co_firstlineno
            qualname = getattr(py_func, "__qualname__", py_func.__name__)
            source = inspect.getfile(py_func)
            self._locator = Locator(py_func, source, path)
            modname = os.path.splitext(os.path.basename(source))[0]
            self._filename_base = self.get_filename_base(f"{modname}.{qualname}", getattr(sys, "abiflags", ""))

    class SealedFile(caching.IndexDataCacheFile):
        def _read(self, path):
            with open(path, "rb") as f:
                return _unseal(f.read(), path)

        def discard(self):
            """Remove the index and every data file of this function (rebuilt by the next save)."""
            prefix = self._index_name[: -len(".nbi")] + "."
            try:
                names = os.listdir(self._cache_path)
            except OSError:
                return
            for n in names:
                if n == self._index_name or (n.startswith(prefix) and n.endswith(".nbc")):
                    _remove(os.path.join(self._cache_path, n))
            _LOG.info("removed the damaged compile cache entry %s", self._index_path)

        def _load_index(self):
            try:
                payload = self._read(self._index_path)
                version, stamp, overloads = pickle.loads(payload)
            except FileNotFoundError:
                return {}
            except Exception:  # noqa: BLE001  (damaged: whatever unpickling a bad file raises)
                self.discard()
                return {}
            if version != self._version or stamp != self._source_stamp:
                return {}
            return overloads

        def _save_index(self, overloads):
            payload = self._dump((self._version, self._source_stamp, overloads))
            with self._open_for_write(self._index_path) as f:
                f.write(_seal(payload))

        def _load_data(self, name):
            path = self._data_path(name)
            payload = self._read(path)  # FileNotFoundError, _Damaged: OSError, a miss for numba
            try:
                return pickle.loads(payload)
            except Exception as exc:  # noqa: BLE001
                _remove(path)
                raise _Damaged(errno.EIO, f"unreadable compile cache file ({exc!r})", path) from None

        def _save_data(self, name, data):
            with self._open_for_write(self._data_path(name)) as f:
                f.write(_seal(self._dump(data)))

    class SealedCache(caching.FunctionCache):
        def __init__(self, py_func, path):  # as numba's, with our locator and file format
            self._name = repr(py_func)
            self._py_func = py_func
            self._impl = Impl(py_func, path)
            self._cache_path = path
            self._cache_file = SealedFile(cache_path=path, filename_base=self._impl.filename_base,
                                          source_stamp=self._impl.locator.get_source_stamp())
            self.enable()

        def load_overload(self, sig, target_context):
            if _disk_failed:
                return None
            try:
                return super().load_overload(sig, target_context)
            except Exception:  # noqa: BLE001  (a sealed file that numba still cannot rebuild)
                self._cache_file.discard()
                return None

        def save_overload(self, sig, data):
            global _disk_failed
            if _disk_failed:
                return
            try:
                super().save_overload(sig, data)
            except OSError as exc:
                _disk_failed = True
                _warn_once("write", f"milpgrasp: cannot write the compile cache in {self._cache_path} ({exc}); "
                                    "compiling in memory from now on")

    _classes.update(Locator=Locator, Impl=Impl, SealedFile=SealedFile, SealedCache=SealedCache)
    return _classes


# -- the decorator -----------------------------------------------------------------------

def njit(*args: Any, **options: Any) -> Any:
    """numba's ``njit``, with ``cache=True`` meaning this module's cache (see the module docstring).

    Used as ``@njit``, ``@njit(cache=True)`` or ``@njit(cache=True, fastmath=...)``; explicit
    signatures are not taken (they would compile at import, before the cache is attached).
    """
    cache = bool(options.pop("cache", False))

    def decorate(func: Callable[..., Any]) -> Any:
        import numba

        dispatcher = numba.njit(**options)(func)
        if not hasattr(dispatcher, "enable_caching"):  # NUMBA_DISABLE_JIT=1: the Python function itself
            return dispatcher
        _watch_compiles()
        if cache:
            path = module_dir(func.__module__)
            if path is not None:
                dispatcher._cache = _cache_classes()["SealedCache"](dispatcher.py_func, path)
        return dispatcher

    if len(args) == 1 and callable(args[0]) and not options:
        return decorate(args[0])
    if args:
        raise TypeError("milpgrasp._jit.njit takes no explicit signatures")
    return decorate


_watching: list[Any] = []


def _watch_compiles() -> None:
    """Log one line when a kernel's compile in some thread of this process passes a second."""
    if _watching:
        return
    from numba.core import event

    class Listener(event.Listener):
        def __init__(self):
            self.local = threading.local()

        def on_start(self, ev):
            depth = getattr(self.local, "depth", 0)
            self.local.depth = depth + 1
            module = getattr(getattr(ev.data.get("dispatcher"), "py_func", None), "__module__", "")
            if depth == 0 and module.startswith("milpgrasp") and not _in_warmer:
                timer = threading.Timer(_SLOW_COMPILE, _announce, args=(module, False))
                timer.daemon = True
                timer.start()
                self.local.timer = timer

        def on_end(self, ev):
            self.local.depth = getattr(self.local, "depth", 1) - 1
            if self.local.depth == 0 and getattr(self.local, "timer", None) is not None:
                self.local.timer.cancel()
                self.local.timer = None

    _watching.append(Listener())
    event.register("numba:compile", _watching[0])


_announced: list[str] = []


def _announce(name: str, background: bool) -> None:
    """The one line per process that says kernels are being compiled (the first compile says it)."""
    if _announced or _in_warmer:
        return
    _announced.append(name)
    if cache_root() is None or _disk_failed:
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

_in_warmer = False  # set in the background process: it compiles in its own thread, silently
_state_lock = threading.Lock()
_loaded: set[str] = set()
_warmers: dict[str, Any] = {}  # name -> the Popen of our background compile
_last_look: dict[str, float] = {}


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
_WARMER = ("import sys; sys.path.insert(0, sys.argv[1]); from milpgrasp import _jit; sys.path.remove(sys.argv[1]); "
           "sys.exit(_jit._main(sys.argv[2:]))")


def _spawn(name: str) -> bool:
    """Start the background compile of `name` unless one runs (here or in another process).

    False when none runs and none could be started (no disk cache, or ours failed).
    """
    running = _warmers.get(name)
    if running is not None and running.poll() is None:
        return True
    path = module_dir(name)
    if path is None or _disk_failed:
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
            proc = subprocess.Popen([sys.executable, "-c", _WARMER, os.path.dirname(_PACKAGE_DIR), "warm", name],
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
    if path is not None and not _disk_failed:
        try:
            with open(os.path.join(path, _READY), "w") as f:
                files = sorted(n for n in os.listdir(path) if n.endswith((".nbi", ".nbc")))
                json.dump({"seconds": round(seconds, 2), "numba": _numba_version(), "files": files}, f)
        except OSError:
            pass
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
        if _disk_failed:
            status = 3
    return status


if __name__ == "__main__":
    # the package's own module, not this __main__ copy: the kernels' callers read its state
    from milpgrasp import _jit as _package_module

    sys.exit(_package_module._main(sys.argv[1:]))
