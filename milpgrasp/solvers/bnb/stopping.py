"""How a bnb search stops early: Ctrl-C as a flag, and the check points that read it.

A ``KeyboardInterrupt`` raised by Python's default handler lands between any two
bytecodes, for instance after a node has left the queue and before anything else
holds its bound: the bound then reported would be that of a partial node set, and
could be beaten by a set never examined. So while a search runs, Ctrl-C only sets a
flag (:class:`CtrlC`), and the search stops at its check points (between LP solves of
the row generation, between bisection steps of SATURATE, between swaps of the polish,
between nodes), where every region not yet searched is accounted for. A check point
raises :class:`SearchStopped`, which the search loop turns into a status.
"""

from ..._interrupt import SigintCatcher

__all__ = ["CtrlC", "SearchStopped"]


class SearchStopped(Exception):
    """Raised at a check point: Ctrl-C, the time limit or the other search asked to stop.

    Parameters
    ----------
    status : Status
        ``Status.INTERRUPTED`` or ``Status.TIME_LIMIT``.
    """

    def __init__(self, status):
        super().__init__(status.name)
        self.status = status


class CtrlC(SigintCatcher):
    """While active (in the main thread), Ctrl-C sets `pressed` instead of raising.

    A process that ignores SIGINT (a background job, ``nohup``, the raced search's
    subprocess) keeps ignoring it: the handler is only swapped in for the default one or
    a caller's own handler, and put back on exit. Outside the main thread no signal
    handler runs, so there is nothing to swap.

    Attributes
    ----------
    pressed : bool
        A SIGINT arrived while active (or :meth:`press` was called).
    checks : int
        Check points passed so far, over every search sharing this object.
    """

    def __init__(self):
        super().__init__()
        self.checks = 0

    def press(self, *_):
        """Record a Ctrl-C (the signal handler; also callable directly)."""
        self.pressed = True

    on_sigint = press

    def check(self):
        """True once pressed; called at every check point of the searches (counted in `checks`)."""
        self.checks += 1
        return self.pressed
