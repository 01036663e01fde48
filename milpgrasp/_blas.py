"""numba's start without ``scipy.linalg``: the BLAS module numba checks for, loaded by itself.

Before its first compile or cache load, numba loads its implementation registries; one of them
(``numba.np.arraymath``) checks at import that ``scipy.linalg.cython_blas`` imports (for
``np.dot``). Importing that submodule imports the package ``scipy.linalg`` first (with
``scipy.sparse`` and scipy's array-API layer): about 0.2 CPU s of every process that loads a
kernel (half of numba's registry load), though no milpgrasp kernel needs ``scipy.linalg``
itself. :func:`preload` loads the extension module ``cython_blas`` alone under its full name, so
that numba's check finds it in ``sys.modules`` (Python imports no parent package of a module it
already holds). The extension is the one scipy ships (numba reads the same capsules from it);
``import scipy.linalg`` later in the process works as before and finds the same module. Anything
unexpected (no scipy, another layout, the package already imported) leaves the import to numba.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sys
import threading

__all__ = ["preload"]

_NAME = "scipy.linalg.cython_blas"
_lock = threading.Lock()


def preload() -> bool:
    """Load ``scipy.linalg.cython_blas`` without its package (once); True when it is in ``sys.modules``."""
    with _lock:
        if _NAME in sys.modules:
            return True
        if "scipy.linalg" in sys.modules or "numba.np.arraymath" in sys.modules:
            return False  # (nothing to save)
        try:
            spec = importlib.util.find_spec("scipy")
            if spec is None or spec.origin is None:
                return False
            folder = os.path.join(os.path.dirname(spec.origin), "linalg")
            for suffix in importlib.machinery.EXTENSION_SUFFIXES:
                path = os.path.join(folder, "cython_blas" + suffix)
                if os.path.isfile(path):
                    break
            else:
                return False
            import scipy  # noqa: F401  (the top package: light, and the extension's parent)

            loader = importlib.machinery.ExtensionFileLoader(_NAME, path)
            found = importlib.util.spec_from_file_location(_NAME, path, loader=loader)
            if found is None:
                return False
            module = importlib.util.module_from_spec(found)
            sys.modules[_NAME] = module
            try:
                loader.exec_module(module)
            except BaseException:
                del sys.modules[_NAME]
                raise
        except Exception:
            return False
        return True
