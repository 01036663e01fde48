"""A Ctrl-C while trimesh is first imported is not swallowed (trimesh imports its optional
parts in ``except BaseException`` blocks, which ate a KeyboardInterrupt and left the parts
out): it is raised once the import is whole, and the package works afterwards."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_WRAPPED = r"""
from trimesh.exceptions import ExceptionWrapper
wrapped = sorted({name for name, mod in list(sys.modules.items()) if name.startswith("trimesh")
                  for value in vars(mod).values() if isinstance(value, ExceptionWrapper)})
"""

_INTERRUPTED = r"""
import os, signal, sys, threading
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy, scipy.sparse  # before the timer: the signal lands in trimesh's own imports
import milpgrasp
timer = threading.Timer(0.02, os.kill, args=(os.getpid(), signal.SIGINT))
timer.daemon = True
timer.start()
try:
    milpgrasp.load_object("gun")
    print("not interrupted")
    sys.exit(3)
except KeyboardInterrupt:
    pass
obj = milpgrasp.load_object("gun")  # the load that follows works
""" + _WRAPPED + r"""
print("interrupted", ",".join(wrapped) or "-", obj.mesh is not None)
"""

_CLEAN = r"""
import sys
import milpgrasp
milpgrasp.load_object("gun")
""" + _WRAPPED + r"""
print("clean", ",".join(wrapped) or "-", True)
"""


def _child(script):
    # no mesh cache: a mesh read before would load without importing trimesh at all
    env = dict(os.environ, MILPGRASP_CACHE_DIR="none")
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout.split()


def test_a_ctrl_c_during_the_trimesh_import_is_raised_and_leaves_trimesh_whole():
    status, wrapped, loaded = _child(_INTERRUPTED)
    assert status == "interrupted" and loaded == "True"
    # trimesh wraps the optional parts that are not installed; a swallowed Ctrl-C wrapped more
    assert wrapped == _child(_CLEAN)[1]
