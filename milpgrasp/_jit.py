"""The compile cache of every numba kernel module: the kernels' decorator, and the policy in one place.

Every ``@njit(cache=True)`` of milpgrasp goes through :func:`njit` here (the kernel modules
import it instead of numba's), which gives the dispatcher milpgrasp's cache instead of
numba's own. The policy has three rooms:

- here, the face: :func:`njit` (a kernel module split over files keeps one cache: a part
  names its home in ``JIT_HOME``), and one log line when a compile in the caller's thread
  passes a second; the names the rest of the package uses are re-exported from the rooms;
- :mod:`milpgrasp._jit_cache`, where and how: the cache's place (:func:`cache_root`: the
  first writable of ``MILPGRASP_CACHE_DIR`` (``none``: in memory), ``NUMBA_CACHE_DIR``, the
  package's ``__pycache__/numba``, the user's cache directory; else in memory with one
  warning), a kernel module's subdirectory keyed by its source, the sources it imports its
  constants from, numba's and Python's versions and the machine (:func:`module_dir`: an edit
  anywhere numba compiles in, or an upgrade, never loads stale code), the cache files sealed
  with a SHA-256 checked before numba unpickles them (a damaged file is deleted and rebuilt; a
  failed write gives one warning and the process goes on without the disk), and a module's
  ``READY`` mark trusted only while its files pass their seals (:func:`is_ready`);
- :mod:`milpgrasp._jit_background`, who compiles: a solve never waits for a compile it can
  do without. The callers with a NumPy path ask :func:`available` (True when the kernels are
  loaded or cached; otherwise one background process ``python -m milpgrasp._jit warm MODULE``
  is started, at low priority and in its own session, and the caller takes its NumPy path
  meanwhile); the direction search, which has no NumPy path, waits for that process within its
  time limit (:func:`prepare`). ``MILPGRASP_JIT=sync`` compiles in the caller.

``python -m milpgrasp._jit warm [--no-nice] [MODULE ...]`` compiles kernel modules into the
cache (all of :data:`KERNEL_MODULES` by default): what the background process runs, and what
an installer may run.
"""

from __future__ import annotations

import os
import sys
import threading
from typing import Any, Callable

from . import _blas
from . import _jit_background as _background
from . import _jit_cache as _cache
from ._jit_background import KERNEL_MODULES, available, loaded, prepare, warm
from ._jit_cache import CacheWarning, cache_root, is_ready, module_dir

__all__ = [
    "KERNEL_MODULES", "njit", "cache_root", "module_dir", "available", "prepare", "loaded", "is_ready", "warm",
    "CacheWarning",
]

#: A compile in the caller's thread longer than this logs its line.
_SLOW_COMPILE = 1.0


# -- the decorator -----------------------------------------------------------------------

def njit(*args: Any, **options: Any) -> Any:
    """numba's ``njit``, with ``cache=True`` meaning milpgrasp's sealed cache (see the module docstring).

    Used as ``@njit``, ``@njit(cache=True)`` or ``@njit(cache=True, fastmath=...)``; explicit
    signatures are not taken (they would compile at import, before the cache is attached).
    """
    cache = bool(options.pop("cache", False))

    def decorate(func: Callable[..., Any]) -> Any:
        _blas.preload()  # (numba's registries then skip importing scipy.linalg: milpgrasp._blas)
        import numba

        dispatcher = numba.njit(**options)(func)
        if not hasattr(dispatcher, "enable_caching"):  # NUMBA_DISABLE_JIT=1: the Python function itself
            return dispatcher
        _watch_compiles()
        if cache:
            path = module_dir(_home(func))
            if path is not None:
                dispatcher._cache = _cache._cache_classes()["SealedCache"](dispatcher.py_func, path)
        return dispatcher

    if len(args) == 1 and callable(args[0]) and not options:
        return decorate(args[0])
    if args:
        raise TypeError("milpgrasp._jit.njit takes no explicit signatures")
    return decorate


def _home(func: Callable[..., Any]) -> str:
    """The kernel module whose cache holds `func`: its own, or the one its module names in
    ``JIT_HOME`` (a part of a kernel module split over files: the home imports the part, so the
    home's cache key hashes the part's source, and the home's ``READY`` mark lists the part's files)."""
    module = sys.modules.get(func.__module__)
    home = getattr(module, "JIT_HOME", None)
    if home is None:
        return func.__module__
    home = str(home)
    if (home, func.__module__) not in _homes:
        part = os.path.abspath(_cache._module_file(func.__module__))
        if part not in map(os.path.abspath, _cache._imported_sources(_cache._module_file(home))):
            raise ImportError(f"`JIT_HOME` of {func.__module__} names {home}, which does not import it "
                              "relatively: the home's cache key would not see an edit of the part")
        _homes.add((home, func.__module__))
    return home


_homes: set[tuple[str, str]] = set()  # (home, part) pairs checked: the home imports the part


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
            if depth == 0 and module.startswith("milpgrasp") and not _background._in_warmer:
                timer = threading.Timer(_SLOW_COMPILE, _background._announce, args=(module, False))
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


if __name__ == "__main__":
    # the background room of the package (its state is what the kernels' callers read)
    from milpgrasp import _jit_background as _package_background

    sys.exit(_package_background._main(sys.argv[1:]))
