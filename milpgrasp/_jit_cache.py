"""The compile cache of the numba kernels: where it lives and how its files are sealed.

The room of :mod:`milpgrasp._jit` (the kernels' decorator and the policy's summary) that
owns the disk: :func:`cache_root` (the place, chosen once per process), :func:`module_dir`
(a kernel module's subdirectory, keyed by whatever numba compiles in), the sealed cache
files (numba's cache classes subclassed so that every ``.nbi`` / ``.nbc`` carries a SHA-256
of its content, checked before numba unpickles it) and :func:`is_ready` (a module's
``READY`` mark, trusted only while its files pass their seals). Who compiles into it is
:mod:`milpgrasp._jit_background`.

Where (:func:`cache_root`, the first writable of):
  1. ``MILPGRASP_CACHE_DIR`` (the value ``none`` keeps the kernels in memory);
  2. ``NUMBA_CACHE_DIR`` (a user's own numba cache directory is respected);
  3. ``__pycache__/numba`` inside the installed package (a source checkout, a writable venv);
  4. the user's cache directory: ``$XDG_CACHE_HOME/milpgrasp/numba`` or ``~/.cache/milpgrasp/numba``
     (``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows), so a read-only install
     compiles once per user;
  5. none: the kernels compile in memory for this process, with one warning.

How: a truncated or corrupted file (it gave ``EOFError: Ran out of input`` on every later
run, and flipped bits crashed the interpreter) fails its seal, is deleted and rebuilt by the
next compile. A write that fails (a full disk, a quota: ``OSError``) gives one warning and
the process goes on without writing to the cache (``_disk_failed``, read by the other rooms
as an attribute of this module: it changes while they run).

Old keys: a module's caches under keys no longer in use (an edit, an upgrade) are removed by
:func:`prune` once unused for two weeks, when a new cache of the module is marked ready.
"""

from __future__ import annotations

import errno
import hashlib
import json
import logging
import os
import pickle
import platform
import re
import shutil
import sys
import tempfile
import threading
import time
import warnings
from typing import Any

__all__ = ["cache_root", "module_dir", "is_ready", "prune", "CacheWarning"]

_LOG = logging.getLogger("milpgrasp.jit")

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))
#: The decorator's module: the kernel modules import ``njit`` from it, and it is no part of
#: what numba compiles (an edit there must not invalidate every cache).
_FACE = os.path.join(_PACKAGE_DIR, "_jit.py")
_READY = "READY"
#: Days a kernel module's cache under another key (an older source, another numba or Python)
#: stays unused before :func:`prune` removes it.
_STALE_DAYS = 14.0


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


#: A top-level relative import: ``from .mod import ...`` at the start of a line (its dots, its module).
_RELATIVE_IMPORT = re.compile(rb"^from[ \t]+(\.+)[ \t]*([\w.]*)[ \t]+import\b", re.MULTILINE)


def _imported_sources(path: str) -> list[str]:
    """The files of the relative imports of `path` (the constants numba compiles in), but this one.

    Read from the lines that begin with ``from .``: every top-level ``from . import`` statement
    of a module formatted as this package's are (each statement on its own line), found without
    parsing the module (``ast.parse`` of the kernel modules took 0.04 CPU s of every process;
    ``tests/test_jit_cache.py`` checks the two agree on every kernel module). A line of a string
    that looks like one only adds a file to the key (an edit there recompiles for nothing).
    """
    with open(path, "rb") as f:
        source = f.read()
    here = os.path.dirname(path)
    out = []
    for dots, module in _RELATIVE_IMPORT.findall(source):
        base = here
        for _ in range(len(dots) - 1):
            base = os.path.dirname(base)
        name = module.decode()
        target = os.path.join(base, *name.split(".")) if name else base
        for candidate in (target + ".py", os.path.join(target, "__init__.py")):
            if os.path.isfile(candidate) and os.path.abspath(candidate) != _FACE:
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
    if not (isinstance(files, list) and all(_plain_name(n) for n in files)):
        # a mark that is not a list of this directory's file names is damaged (nothing it names is touched:
        # a "files" of null crashed every solve, and a name "../x" that failed its seal was deleted there)
        _remove(mark)
        _LOG.info("the compile cache mark of %s was damaged: it is rebuilt", name)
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
    try:  # the mark's time says when the cache was last used (read by prune)
        os.utime(mark)
    except OSError:
        pass
    return True


def _plain_name(name: object) -> bool:
    """Whether `name` (read from a ``READY`` mark) is a plain file name: no directory, not hidden."""
    return isinstance(name, str) and bool(name) and os.path.basename(name) == name and not name.startswith(".") \
        and "/" not in name and "\\" not in name


def prune(name: str) -> list[str]:
    """Remove the caches of kernel module `name` under other keys unused for :data:`_STALE_DAYS`.

    An edit of a kernel's source or an upgrade gives the module a new directory; the old ones
    stay for other installs sharing the place (a user's cache directory), and go once their
    ``READY`` mark (touched by :func:`is_ready`; the directory's own time where there is no mark)
    is that old. Returns the directory names removed; called when a new cache is marked ready.
    """
    path = module_dir(name)
    if path is None:
        return []
    root, own = os.path.split(path)
    prefix = name + "-"
    key_length = len(own) - len(prefix)
    removed = []
    try:
        entries = os.listdir(root)
    except OSError:
        return []
    for entry in entries:
        key = entry[len(prefix):]
        if entry == own or not entry.startswith(prefix) or len(key) != key_length:
            continue
        if any(c not in "0123456789abcdef" for c in key):
            continue
        folder = os.path.join(root, entry)
        mark = os.path.join(folder, _READY)
        try:
            used = os.path.getmtime(mark if os.path.exists(mark) else folder)
        except OSError:
            continue
        if time.time() - used >= _STALE_DAYS * 86400.0:
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(entry)
            _LOG.info("removed the compile cache %s, unused for %.0f days", entry, _STALE_DAYS)
    return removed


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


#: Load a cached kernel without numba's registries while nothing has compiled (:func:`_light_load`);
#: False: numba's own way (the baseline of ``python -m benchmarks jit_start``).
LIGHT_LOAD = True


def _light_load(cache: Any, sig: Any, target_context: Any) -> Any:
    """A cached kernel, loaded without numba's registries; None when the cache has no entry.

    numba's ``Cache.load_overload`` first refreshes the target context: it imports and installs
    every typing and lowering registry (``numba.np.arraymath``, ``numba.typed``, the random
    generators, ...; 0.2-0.4 CPU s, the largest part of a first call), which a compile needs and
    a load does not: the entry is machine code, the types of its signature and environment are
    unpickled by module name, and what the code links against is the process's symbol table.
    Every symbol numba registers there is registered here too: the C helpers and the exception
    classes at the context's creation (``BaseContext.__init__``), the C maths functions
    (``CPUContext.init``), the runtime's allocation functions (``rtsys.initialize``, the one part
    of the refresh a load needs), the hash secret (importing ``numba.cpython.hashing``), and the
    threading layer of a parallel kernel (its entry's ``reload_init``). A compile later in the
    process refreshes by itself (numba's compiler pipeline does, whatever the cache did). The
    entry's environments are rebuilt without importing their modules
    (:func:`_environment_without_import`).
    """
    from numba.core import environment
    from numba.core.runtime import rtsys

    import numba.cpython.hashing  # noqa: F401  (registers the hash secret's symbols at import)

    rtsys.initialize(target_context)
    rebuild = environment._rebuild_env
    environment._rebuild_env = _environment_without_import  # (under numba's compiler lock: its loads' unpickling)
    try:
        return cache._load_overload(sig, target_context)
    finally:
        environment._rebuild_env = rebuild


def _environment_without_import(modname: str, consts: Any, env_name: str) -> Any:
    """numba's ``_rebuild_env`` (what unpickling an entry's environments calls), without importing
    a module that is not imported yet: its globals are then a dict holding only ``__name__``.

    An entry's environments are those of every function compiled into it, numba's own overloads
    among them (``np.empty`` from ``numba.np.arrayobj``, ``np.sort`` from ``arraymath``, ...); their
    modules, imported only for their globals, cost about 0.1 CPU s of the first call. Only
    object-mode code reads an environment's globals (``numba.core.pylowering``); nopython code, all
    that ``njit`` compiles, reads its constants, which are unpickled as before (importing whatever
    they need). An imported module's environment is numba's: its module's globals.
    """
    from numba.core import environment

    env = environment.lookup_environment(env_name)
    if env is not None:
        return env
    module = sys.modules.get(modname) if modname else None
    env = environment.Environment(module.__dict__ if module is not None else {"__name__": modname})
    env.consts[:] = consts
    env.env_name = env_name
    environment.Environment._memo[env_name] = env
    return env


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
            if LIGHT_LOAD:
                try:
                    found = _light_load(self, sig, target_context)
                except Exception:  # noqa: BLE001  (numba's own way below: the registries first)
                    found = None
                if found is not None:
                    return found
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

