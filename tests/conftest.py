import os
import signal

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")
# the kernels compile in the caller (milpgrasp._jit): a test never sees the NumPy stand-ins of a
# cold cache in one run and the kernels in the next (tests/test_jit_cache.py tests the default)
os.environ.setdefault("MILPGRASP_JIT", "sync")
# A runner started as a background job (`make test &` in a script, nohup) inherits SIGINT ignored,
# and the package keeps an ignored SIGINT ignored: the Ctrl-C tests would see no Ctrl-C (one
# failed, then a SIGTERM test's KeyboardInterrupt ended the whole run). The suite runs with
# Python's default handler, as an interactive user's shell gives; the tests of an ignored
# SIGINT set it themselves.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(autouse=True)
def _fresh_oracle_searches():
    """Every test starts without the oracle's kept searches (milpgrasp.oracle.fast_cells resumes the
    search of a set asked again): a test's first call on a set is a fresh search, whatever ran before."""
    import sys

    kept = sys.modules.get("milpgrasp.oracle.fast_cells")
    if kept is not None:
        kept.forget()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def default_sigint():
    """SIGINT at Python's default handler for the test, whatever the runner inherited.

    A runner started as a background job inherits SIGINT ignored; the Ctrl-C tests need
    the handler an interactive user has.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)
