"""milpgrasp._blas: numba's BLAS check answered without importing the package scipy.linalg."""

import subprocess
import sys
import textwrap

import pytest

_CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from milpgrasp import _blas
    assert _blas.preload()
    assert _blas.preload()  # (once: the second call finds it)
    assert "scipy.linalg" not in sys.modules
    blas = sys.modules["scipy.linalg.cython_blas"]
    assert "dgemm" in blas.__pyx_capi__
    import numba.np.arraymath as arraymath
    assert arraymath._HAVE_BLAS and "scipy.linalg" not in sys.modules
    @numba.njit
    def dot(a, b):
        return np.dot(a, b)
    a = np.arange(6.0).reshape(2, 3)
    assert np.allclose(dot(a, a.T), a @ a.T)
    import scipy.linalg
    from scipy.linalg import cython_blas
    assert cython_blas is blas
    assert np.allclose(scipy.linalg.blas.dgemm(1.0, a, a.T), a @ a.T)
    assert np.allclose(scipy.linalg.solve(np.eye(2) * 2.0, np.ones(2)), 0.5)
    print("ok")
""").replace("import numba.np.arraymath", "import numba\nimport numba.np.arraymath")


def test_preload_keeps_blas_and_scipy_linalg_working():
    pytest.importorskip("numba")
    proc = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "ok"


def test_preload_leaves_an_imported_scipy_linalg_alone():
    code = ("import sys, scipy.linalg; sys.modules.pop('scipy.linalg.cython_blas', None); "
            "from milpgrasp import _blas; print(_blas.preload())")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "False"
