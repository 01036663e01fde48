"""Ctrl-C caught in one place: a context manager that swaps in a SIGINT handler.

Every part of milpgrasp that must not be torn by Ctrl-C (a solve that returns its
incumbent, a sweep writing a row, an import) subclasses :class:`SigintCatcher` and
overrides :meth:`~SigintCatcher.on_sigint`. The rules are the same everywhere: the
handler is only swapped in the main thread (no other thread runs signal handlers), never
over an ignored SIGINT (a background job or ``nohup`` keeps ignoring it), and the
previous handler is put back on exit.

:class:`TermAsInterrupt` makes SIGTERM (``kill PID``, a batch system's stop) do what
Ctrl-C does at that moment, so that the command line keeps the best set found and writes
it, then exits 143 instead of 130.
"""

import importlib
import signal
import threading

__all__ = ["SigintCatcher", "Sticky", "Deferred", "import_deferred", "TermAsInterrupt"]


class SigintCatcher:
    """While active (``with catcher:``), SIGINT calls :meth:`on_sigint` instead of raising.

    Attributes
    ----------
    pressed : bool
        A SIGINT arrived while active.
    """

    def __init__(self):
        self.pressed = False
        self._previous = None

    def on_sigint(self, signum, frame):
        """The handler; the base class only records the press."""
        self.pressed = True

    def __enter__(self):
        main = threading.current_thread() is threading.main_thread()
        if main and signal.getsignal(signal.SIGINT) not in (signal.SIG_IGN, None):
            self._previous = signal.signal(signal.SIGINT, self.on_sigint)
        return self

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None
        return False


class Sticky(SigintCatcher):
    """Ctrl-C raises KeyboardInterrupt at once, as by default, and is also remembered.

    Python swallows an exception raised inside a finalizer or a weakref callback ("Exception
    ignored in ..."), and a SIGINT handler runs wherever the main thread is, a garbage
    collection included: a Ctrl-C 1 s into a dsearch solve was lost that way and the solve
    ran 29 s to its time limit. A search under this catcher calls :meth:`check` at its check
    points, which raises again what was swallowed.
    """

    def on_sigint(self, signum, frame):
        self.pressed = True
        raise KeyboardInterrupt

    def check(self):
        """Raise KeyboardInterrupt if a Ctrl-C arrived while active (call it at check points)."""
        if self.pressed:
            raise KeyboardInterrupt


class Deferred(SigintCatcher):
    """Within the block Ctrl-C waits; it is raised (KeyboardInterrupt) when the block ends.

    For steps that must not be torn: importing a module (cvxpy, Pyomo, numba) or loading
    compiled code, after which a partly initialised package breaks every later call.
    """

    def __exit__(self, *exc):
        previous = self._previous
        super().__exit__(*exc)
        if self.pressed and previous is not None:
            if callable(previous) and previous is not signal.default_int_handler:
                previous(signal.SIGINT, None)
            else:
                raise KeyboardInterrupt
        return False


_IMPORTED = {}


def import_deferred(name):
    """The module `name`, imported the first time within :class:`Deferred`; later calls, from
    loops that run every round, return it from a dict.

    For numba modules (a Ctrl-C while their compiled code loads would leave them half made)
    and for trimesh, whose package imports its optional parts in ``except BaseException``
    blocks: a Ctrl-C during ``import trimesh`` was swallowed, the mesh loaded without the
    part, and the solve after it ran to its limit as if no key had been pressed."""
    module = _IMPORTED.get(name)
    if module is None:
        with Deferred():
            module = importlib.import_module(name)
        _IMPORTED[name] = module
    return module


class TermAsInterrupt:
    """While active, SIGTERM does what SIGINT (Ctrl-C) would do at that moment.

    The handler calls the SIGINT handler in force when the signal arrives: a solve's
    :class:`SigintCatcher` then records the stop and returns its incumbent, a sweep
    finishes the row it is writing; Python's default handler raises KeyboardInterrupt.
    Only the main thread swaps handlers, and an ignored SIGTERM stays ignored.

    Attributes
    ----------
    received : bool
        A SIGTERM arrived while active (the command line then exits 143, not 130).
    """

    def __init__(self):
        self.received = False
        self._installed = False
        self._previous = None

    def on_sigterm(self, signum, frame):
        self.received = True
        handler = signal.getsignal(signal.SIGINT)
        if callable(handler) and handler is not signal.default_int_handler:
            handler(signal.SIGINT, frame)
        else:  # the default handler, or SIGINT ignored (nohup): a SIGTERM still stops
            raise KeyboardInterrupt

    def __enter__(self):
        main = threading.current_thread() is threading.main_thread()
        if main and hasattr(signal, "SIGTERM") and signal.getsignal(signal.SIGTERM) is not signal.SIG_IGN:
            self._previous = signal.signal(signal.SIGTERM, self.on_sigterm)
            self._installed = True
        return self

    def __exit__(self, *exc):
        if self._installed:
            signal.signal(signal.SIGTERM, signal.SIG_DFL if self._previous is None else self._previous)
            self._installed = False
        return False
