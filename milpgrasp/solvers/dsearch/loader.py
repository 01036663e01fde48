"""The compiled kernels, loaded once per process in a background thread.

Importing numba and loading the cached kernels takes one to two seconds in a fresh
process (a fresh install compiles them first, some tens of seconds), and that work must
not be torn: a KeyboardInterrupt inside numba's import or its cache loading leaves the
process unable to call the kernels again. So it runs in a daemon thread (signal handlers
only run in the main thread, so Ctrl-C never lands inside it) and the callers wait for it
in short timed joins (:func:`wait`), where a Ctrl-C or their own stop test returns
control at once; the thread then finishes harmlessly and the next call finds the kernels
ready. numba writes its cache files through a temporary file and a rename, so even an
interpreter that exits while the thread compiles leaves no torn cache behind.

The thread then warms the kernels with the function the search hands over at its import
(:func:`set_warm`: a 2 x 2 table for both metrics with the array types the search uses), so
that the first real call finds every specialisation loaded; the loader itself knows nothing
of the search, which imports it.
"""

import threading

__all__ = ["kernels", "ready", "set_warm", "start", "wait"]

POLL_SECONDS = 0.05  # longest wait between two looks at the caller's stop test
KERNELS = "milpgrasp.solvers.dsearch.kernels"

_lock = threading.Lock()
_thread = None
_module = None  # the kernels module, once imported
_ready = False  # True once the kernels are warm
_error = None  # what the thread raised, re-raised to every waiter
#: Set when the thread ends. The waiters poll this Event, never ``Thread.join``: a Ctrl-C
#: that interrupts a join (Python 3.11) leaves the thread reported dead while it runs, and
#: every later timed join returns at once; the waiters then spun holding the GIL and the
#: load took 13-17 s instead of under 1 s (a second solve after a Ctrl-C in the first).
_done = threading.Event()


_warm = None  # called in the load's thread once the module is imported (set_warm)


def set_warm(func):
    """Have the load call `func()` once the kernels are imported, to load their specialisations."""
    global _warm
    _warm = func


def _load():
    global _module, _ready, _error
    try:
        from ... import _jit

        # a compile (no cache yet) runs in milpgrasp._jit's background process, which outlives
        # this one, so a run stopped by its time limit still leaves the kernels cached
        _jit.prepare(KERNELS)
        from . import kernels as module

        _module = module
        if _warm is not None:
            _warm()
        _jit.loaded(KERNELS)
        _ready = True
    except BaseException as exc:  # noqa: BLE001  (handed to the waiters)
        _error = exc
    finally:
        _done.set()


def start():
    """Start loading the kernels in the background (once per process; returns at once)."""
    global _thread
    with _lock:
        if _thread is None:
            _thread = threading.Thread(target=_load, name="dsearch-kernels", daemon=True)
            _thread.start()


def ready():
    """True once the kernels are loaded and warm (never waits)."""
    return _ready


def wait(stop=None, poll=POLL_SECONDS):
    """Wait until the kernels are loaded: True, or False as soon as ``stop()`` is True.

    Parameters
    ----------
    stop : callable, optional
        Called every `poll` seconds while the load runs; True ends the wait (the load
        goes on in the background). A Ctrl-C (the default SIGINT handler) raises
        KeyboardInterrupt from the wait within `poll` seconds.
    poll : float
        Seconds between two looks at `stop`.

    Raises
    ------
    Exception
        Whatever the load raised (numba missing, a compilation error), on every call.
    """
    start()
    while not _done.is_set():
        if stop is not None and stop():
            return False
        _done.wait(poll)
    if _error is not None:
        raise _error
    return True


def kernels():
    """The kernels module, waiting for the load if it is still running (no stop test).

    The load's own thread gets the module as soon as it is imported (it warms it).
    """
    if _thread is not None and threading.current_thread() is _thread:
        return _module
    wait()
    return _module
