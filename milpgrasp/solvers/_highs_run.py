"""The HiGHS runtime: quiet solver instances, the status table, runs under a clock and Ctrl-C.

With ``solvers/_highs.py`` (the selection models as arrays, which re-exports these names)
and ``solvers/relax/lp.py`` (the node LP of the exact searches), the only users of :mod:`highspy`. Everything HiGHS reports is
translated here, through one table, :data:`STATUS_TABLE`, into
:class:`milpgrasp.result.Status`; the raw HiGHS status is kept in the message.
"""

import ctypes
import logging
import os
import sys
import threading
import time

from .._interrupt import SigintCatcher
from .._logging import TRACE, get_logger, solver_log_callback, solver_log_enabled
from ..result import Status
from ._budget import STOP_WORDS, Budget, stop_words

__all__ = [
    "STATUS_TABLE",
    "map_status",
    "bound_proven",
    "PROVEN_STATUSES",
    "new_highs",
    "route_log",
    "run_highs",
    "is_infeasible",
    "INF",
    "SolveGuard",
    "Stopped",
    "BuildCancelled",
    "call_guarded",
    "runs_left_running",
    "exit_if_left_running",
    "highspy",
]

try:
    import highspy
except ImportError as exc:  # pragma: no cover - highspy is a hard dependency
    raise ImportError("milpgrasp's exact solvers need highspy: `pip install highspy`") from exc

INF = float(highspy.kHighsInf)
_MS = highspy.HighsModelStatus

# HiGHS model status -> (our Status, or None when HiGHS has no usable answer; description;
# whether HiGHS's dual bound is a proof). None means: infeasible, unbounded, or a HiGHS
# error; callers decide what that means (an infeasible set-cover level is an answer, an
# infeasible selection model is a bug). A bound that is not a proof is never read: the run
# that ran out of memory reports ``mip_dual_bound`` 0.0, below sets it had found.
STATUS_TABLE = {
    _MS.kOptimal: (Status.OPTIMAL, "optimal within the requested gap", True),
    _MS.kTimeLimit: (Status.TIME_LIMIT, STOP_WORDS[Status.TIME_LIMIT], True),
    _MS.kIterationLimit: (Status.NODE_LIMIT, "iteration limit reached", True),
    _MS.kSolutionLimit: (Status.NODE_LIMIT, "node or solution limit reached", True),
    _MS.kInterrupt: (Status.INTERRUPTED, STOP_WORDS[Status.INTERRUPTED], True),
    _MS.kHighsInterrupt: (Status.INTERRUPTED, STOP_WORDS[Status.INTERRUPTED], True),
    _MS.kObjectiveBound: (Status.HEURISTIC, "objective bound reached", False),
    _MS.kObjectiveTarget: (Status.HEURISTIC, "objective target reached", False),
    _MS.kMemoryLimit: (Status.MEMORY_LIMIT, "memory limit reached", False),
    _MS.kInfeasible: (None, "infeasible", False),
    _MS.kUnboundedOrInfeasible: (None, "unbounded or infeasible", False),
    _MS.kUnbounded: (None, "unbounded", False),
    _MS.kNotset: (None, "not solved", False),
    _MS.kLoadError: (None, "load error", False),
    _MS.kModelError: (None, "model error", False),
    _MS.kPresolveError: (None, "presolve error", False),
    _MS.kSolveError: (None, "solve error", False),
    _MS.kPostsolveError: (None, "postsolve error", False),
    _MS.kModelEmpty: (None, "empty model", False),
    _MS.kUnknown: (None, "unknown (numerical trouble)", False),
}

#: The statuses after which HiGHS's dual bound is a proof (from :data:`STATUS_TABLE`).
PROVEN_STATUSES = frozenset(status for status, _, proven in STATUS_TABLE.values() if proven)

_INFEASIBLE = (_MS.kInfeasible, _MS.kUnboundedOrInfeasible)


def map_status(model_status):
    """Translate a HiGHS model status into ``(Status or None, message)``.

    Parameters
    ----------
    model_status : highspy.HighsModelStatus
        As returned by ``Highs.getModelStatus()``.

    Returns
    -------
    status : Status or None
        None when HiGHS has no usable answer (infeasible, unbounded or an error).
    message : str
        A description that keeps the raw HiGHS status, e.g.
        ``"HiGHS kTimeLimit: time limit reached"``.
    """
    status, text, _ = STATUS_TABLE.get(model_status, (None, "unrecognised status", False))
    name = getattr(model_status, "name", str(model_status))
    return status, f"HiGHS {name}: {text}"


def bound_proven(model_status):
    """True when HiGHS's dual bound after a run that ended with `model_status` is a proof.

    From :data:`STATUS_TABLE`: after the optimum, a limit or an interrupt; not after a
    memory failure, an objective bound or target, an error or an unknown status (nor for
    a status HiGHS adds later). Callers then keep the bounds proven before (the trivial
    bound, the bounds HiGHS reported during its search) and never read ``mip_dual_bound``.
    """
    return bool(STATUS_TABLE.get(model_status, (None, "", False))[2])


def is_infeasible(model_status):
    """True when HiGHS proved the model infeasible (or unbounded-or-infeasible)."""
    return model_status in _INFEASIBLE


_banner_done = False


def _absorb_banner():
    # HiGHS prints a copyright banner from C++ to stdout when the first instance of the
    # process is created; house style forbids prints, so the first instance is made with
    # file descriptor 1 pointing at /dev/null.
    global _banner_done
    if _banner_done:
        return
    _banner_done = True
    try:
        sys.stdout.flush()
        libc = ctypes.CDLL(None)
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):  # pragma: no cover - exotic platforms
        highspy.Highs()
        return
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 1)
            highspy.Highs()
            libc.fflush(None)
        finally:
            os.dup2(saved, 1)
            os.close(devnull)
    finally:
        os.close(saved)


def new_highs(*, threads=None, time_limit=None, verbose=False, log_level=None, log_prefix="", **options):
    """A quiet :class:`highspy.Highs` instance with the common options set.

    Parameters
    ----------
    threads : int, optional
        HiGHS ``threads`` option (None: the HiGHS default). :func:`run_highs` copes with
        HiGHS's process-wide scheduler when this changes between solves.
    time_limit : float, optional
        Seconds (HiGHS ``time_limit``); None for no limit.
    verbose : bool, default False
        Show the HiGHS log on stderr even when logging is not configured for it.
    log_level : int, optional
        The level of HiGHS's log lines: ``logging.DEBUG`` for a method's own solve (on
        the ``milpgrasp.solvers.highs`` logger). The default, :data:`milpgrasp._logging.TRACE`
        on ``milpgrasp.solvers.highs.lp``, suits the small LPs that ``bnb`` and the
        oracle run thousands of times: their logs stay off at DEBUG.
    log_prefix : str, default ""
        Put before every log line.
    **options
        Further HiGHS options, passed to ``setOptionValue``.

    Notes
    -----
    HiGHS never writes to the console (stdout): its log, when wanted (`verbose`, or the
    logger enabled for `log_level`; see :func:`route_log`), comes line by line through a
    logging callback to the logger.
    """
    _absorb_banner()
    h = highspy.Highs()
    route_log(h, verbose=verbose, level=TRACE if log_level is None else log_level, prefix=log_prefix)
    if threads is not None:
        h.setOptionValue("threads", int(threads))
    if time_limit is not None:
        h.setOptionValue("time_limit", float(max(time_limit, 0.0)))
    for name, value in options.items():
        if h.setOptionValue(name, value) != highspy.HighsStatus.kOk:
            raise ValueError(f"HiGHS refused option {name}={value!r}")
    return h


def route_log(h, *, verbose=False, level=logging.DEBUG, prefix=""):
    """Send the log of the Highs instance `h` to the milpgrasp logger, never to stdout.

    HiGHS's console output is turned off. When the lines would be shown (the logger
    ``milpgrasp.solvers.highs`` (``.lp`` below DEBUG) is enabled for `level` with a
    handler, or `verbose`), HiGHS's output is turned on and its lines reach the logger
    through ``h.cbLogging`` (:func:`milpgrasp._logging.solver_log_callback`); otherwise
    HiGHS does not format them at all. Call again before a run when `h` was made
    elsewhere (Pyomo's instance). Returns whether the log is on.
    """
    logger = get_logger("milpgrasp.solvers.highs" if level >= logging.DEBUG else "milpgrasp.solvers.highs.lp")
    on = bool(verbose) or solver_log_enabled(logger, level)
    h.setOptionValue("log_to_console", False)
    h.setOptionValue("output_flag", on)
    if on:
        h.cbLogging.subscribe(solver_log_callback(logger, level=level, prefix=prefix, verbose=verbose))
    return on


class Stopped(Exception):
    """Raised inside a solve when its :class:`SolveGuard` says stop; `status` says why."""

    def __init__(self, status):
        super().__init__(stop_words(status))
        self.status = status
        self.reason = stop_words(status)


class SolveGuard(SigintCatcher):
    """The clock and the Ctrl-C flag of one solve, checked while models are built and run.

    While active (``with guard:``, in the main thread) Ctrl-C sets `pressed` instead of
    raising, so that a solve stopped at any moment still returns its incumbent and a
    valid bound (status INTERRUPTED). A process that ignores SIGINT (a background job,
    ``nohup``) keeps ignoring it: the handler is only swapped in for the default one or
    a caller's own handler.

    Parameters
    ----------
    time_limit : float or None
        Seconds from `start`; None for no limit.
    start : float, optional
        ``time.perf_counter()`` at the start of the solve (default: now).
    """

    def __init__(self, time_limit=None, *, start=None):
        super().__init__()
        self.pressed = False
        self._previous = None
        #: the solve's clock and this catcher (:class:`~._budget.Budget`)
        self.budget = Budget(time_limit, start=start, catcher=self)
        self.start = self.budget.start

    def remaining(self):
        """Seconds left (never negative), or None without a limit (the budget's)."""
        return self.budget.remaining()

    def stop_reason(self):
        """Status.INTERRUPTED after Ctrl-C, Status.TIME_LIMIT past the deadline, else None."""
        return self.budget.stop_status()

    def check(self):
        """Raise :class:`Stopped` when the solve must stop."""
        reason = self.stop_reason()
        if reason is not None:
            raise Stopped(reason)



# How often the waiting thread looks at the guard, and how long a HiGHS run that was
# asked to stop may take to reach one of its interrupt checks before the call returns
# without it. HiGHS checks for interrupts in its simplex, IPM and MIP loops but not in
# presolve nor in the MIP's root LP (measured: 5.5 s of presolve and > 100 s of root LP
# without a single callback on the 291,701-column Q1 model of brain, 100 faces).
_POLL_SECONDS = 0.05
_GRACE_SECONDS = 0.5

# HiGHS runs that were left behind (asked to stop, still running): the next guarded run
# waits for them, since HiGHS keeps one thread scheduler per process.
_left_running = []


def runs_left_running():
    """How many HiGHS runs that a guard stopped are still running in this process."""
    return sum(thread.is_alive() for thread in _left_running)


def exit_if_left_running(status):
    """End the process now with `status` when a HiGHS run is still left running; else return.

    A process whose interpreter shuts down while HiGHS still runs in a worker thread
    aborts in HiGHS's static destructors (``terminate called without an active
    exception``, status 134) or hangs when HiGHS calls back into Python. The command
    line calls this with its exit status once everything is written: stdout, stderr and
    the log handlers are flushed, and the process ends by ``os._exit``.
    """
    if not runs_left_running():
        return
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    os._exit(int(status))


def _wait_for_left_runs(guard):
    """Wait until no earlier run is left running; False if `guard` stopped first."""
    while _left_running:
        thread = _left_running[0]
        thread.join(_POLL_SECONDS)
        if not thread.is_alive():
            _left_running.pop(0)
        elif guard.stop_reason() is not None:
            return False
    return True


def _run_in_thread(h, guard):
    """``h.run()`` in a worker thread, stopped through interrupt callbacks when `guard` says.

    Returns the HighsStatus, or None when the run did not end within the grace period
    after the guard stopped (it is then left to stop at its next interrupt check, and
    `h` must not be read).
    """

    def interrupt_if_stopped(event):
        if guard.stop_reason() is not None:
            event.interrupt()

    for callback in (h.cbSimplexInterrupt, h.cbIpmInterrupt, h.cbMipInterrupt):
        callback.subscribe(interrupt_if_stopped)
    outcome = {}

    def target():
        try:
            outcome["status"] = h.run()
        except BaseException as exc:  # pragma: no cover - re-raised in the caller
            outcome["error"] = exc

    # not a daemon: an interpreter that shuts down while HiGHS still runs aborts in
    # HiGHS's static destructors (status 134); Python waits for this thread instead,
    # which ends at HiGHS's next interrupt check (the guard stays stopped). The command
    # line does not wait (:func:`exit_if_left_running`).
    thread = threading.Thread(target=target, name="milpgrasp-highs", daemon=False)
    thread.start()
    stopped_at = None
    while True:
        thread.join(_POLL_SECONDS)
        if not thread.is_alive():
            break
        if stopped_at is None:
            if guard.stop_reason() is not None:
                stopped_at = time.perf_counter()
        elif time.perf_counter() - stopped_at > _GRACE_SECONDS:
            _left_running.append(thread)
            return None
    if "error" in outcome:
        raise outcome["error"]
    return outcome["status"]


def run_highs(h, guard=None):
    """Run `h`; return ``(Status or None, message, model_status)``.

    HiGHS keeps one thread scheduler per process and refuses to run when an instance
    asks for a different number of threads; the scheduler is then reset and the run
    retried once.

    With a :class:`SolveGuard` the run happens in a worker thread while the calling
    thread watches the guard: a stop (Ctrl-C or the deadline) interrupts HiGHS at its
    next interrupt check, and when HiGHS is in a phase without one (presolve, the MIP's
    root LP) the call returns within about half a second anyway, with the guard's status
    and ``model_status`` None; `h` must then not be read (it stops by itself later).
    """
    if guard is None:
        run = h.run
    else:
        if guard.stop_reason() is not None:
            return guard.stop_reason(), f"HiGHS not started ({guard.stop_reason().value} first)", None
        if not _wait_for_left_runs(guard):
            return guard.stop_reason(), "HiGHS not started: an earlier run is still stopping", None

        def run():
            return _run_in_thread(h, guard)

    run_status = run()
    if run_status is None:
        status = guard.stop_reason()
        return status, f"HiGHS left to stop by itself ({stop_words(status)} in a phase without interrupt checks)", None
    if run_status == highspy.HighsStatus.kError and h.getModelStatus() == _MS.kNotset:
        highspy.Highs.resetGlobalScheduler(True)
        run_status = run()
        if run_status is None:
            status = guard.stop_reason()
            return status, f"HiGHS left to stop by itself ({stop_words(status)})", None
    model_status = h.getModelStatus()
    status, message = guarded_status(model_status, guard)
    return status, message, model_status


def guarded_status(model_status, guard=None):
    """:func:`map_status`, with an interrupt at the guard's deadline read as the time limit."""
    status, message = map_status(model_status)
    if guard is not None and status is Status.INTERRUPTED and guard.stop_reason() is Status.TIME_LIMIT:
        # the guard's deadline interrupted HiGHS before HiGHS's own clock ran out
        status, message = Status.TIME_LIMIT, "HiGHS kInterrupt: stopped at the time limit by milpgrasp's clock"
    return status, message


class BuildCancelled(BaseException):
    """Raised inside a worker thread of :func:`call_guarded` to end a step nobody awaits.

    A BaseException, as KeyboardInterrupt: a library's ``except Exception`` must not take it
    for a failure and go on another way.
    """


# how long call_guarded waits for a cancelled worker to end (it runs Python code, where an
# asynchronous exception lands at the next bytecode)
_CANCEL_WAIT = 0.3


def call_guarded(func, guard, *, cancel=False):
    """``func()`` in a worker thread, or :class:`Stopped` as soon as `guard` says stop.

    For a step that cannot be interrupted from inside (a modelling layer's compilation).

    Parameters
    ----------
    func : callable
    guard : SolveGuard
    cancel : bool, default False
        When the guard stops first, end the worker by raising :class:`BuildCancelled` in
        it (``PyThreadState_SetAsyncExc``: it lands at the worker's next Python bytecode)
        and wait up to ``_CANCEL_WAIT`` s for it: a worker left running competes for the
        GIL with the caller, whose own return (pure Python and many small numpy calls)
        then took several times longer. Only for a `func` whose partial work is thrown
        away (a model build); without `cancel`, the worker is left to finish and its
        answer dropped (an import, which must not be torn).
    """
    outcome = {}
    state = {"abandoned": False}

    def target():
        try:
            outcome["value"] = func()
        except BaseException as exc:  # re-raised in the caller
            outcome["error"] = exc
        finally:
            if state["abandoned"]:
                outcome.clear()  # nobody reads it: no cycle (exception, traceback, frame) kept

    guard.check()
    thread = threading.Thread(target=target, name="milpgrasp-build", daemon=True)
    thread.start()
    try:
        while True:
            thread.join(_POLL_SECONDS)
            if not thread.is_alive():
                break
            guard.check()
    except Stopped:
        state["abandoned"] = True
        if cancel and thread.is_alive():
            ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread.ident), ctypes.py_object(BuildCancelled))
            thread.join(_CANCEL_WAIT)
        outcome.clear()
        raise
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]
