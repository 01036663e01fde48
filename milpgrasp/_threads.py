"""Work on the second core: compiled kernels (``nogil``) run on a thread beside the caller's.

:func:`each` runs a function on a few items, the first in the caller's thread and the others on one
worker thread (a daemon, made on first use and again in a forked child), when this process may use
two cores or more (its CPU affinity; ``MILPGRASP_THREADS=1`` says one) and :data:`PARALLEL`; else one
after the other. Its callers split a computation into parts that read nothing another part writes (the
sides of a cell search, :mod:`.oracle.cell_sides`; the starts of the probe's descents), so that its result
is the same on one core or two.
"""

import os
import sys
import threading

#: Run the items of :func:`each` at once when two cores allow (False: one after the other, the same
#: results; the tests compare the two).
PARALLEL = True
#: The interpreter's switch interval (seconds) while :func:`each` runs its items at once: a thread back
#: from a kernel waits for the other's Python to let go of the GIL at most this long (Python's default,
#: 5 ms, left a cone certificate's two sides no faster than one).
SWITCH_INTERVAL = 1e-4

_worker = []  # (pid, _Worker): the second core's thread, made again in a forked child
_lock = threading.Lock()
_cores = []


def _two_cores():
    """Whether this process may use two cores: its CPU affinity (``taskset``) allows two, and the
    environment variable ``MILPGRASP_THREADS`` is not ``1`` (one thread: e.g. many solves in parallel
    processes, one a core; the results are the same)."""
    if os.environ.get("MILPGRASP_THREADS", "").strip() == "1":
        return False
    try:
        return len(os.sched_getaffinity(0)) >= 2
    except (AttributeError, OSError):
        return (os.cpu_count() or 1) >= 2


def each(items, func):
    """``func(item)`` for every item: the first in this thread, the others on a second thread when
    :data:`PARALLEL` and two cores allow; returns when every one has (an exception of any is raised
    here once all are done: none is still writing when the caller unwinds)."""
    if not _cores:
        _cores.append(_two_cores())
    worker = _the_worker() if len(items) > 1 and PARALLEL and _cores[0] and not in_turn() else None
    if worker is None or threading.current_thread() is worker.thread:  # (a job's own each: in turn)
        for item in items:
            func(item)
        return
    with _fine_switching():
        jobs = [worker.submit(func, item) for item in items[1:]]
        try:
            func(items[0])
        finally:
            for job in jobs:
                job.wait()
    for job in jobs:
        if job.error is not None:
            raise job.error


class one_thread:
    """Within it, :func:`each` called from this thread runs its items in turn when ``active`` (the
    command line's ``--jobs 1``, a sweep's one thread a run; the results are the same). Per thread and
    nestable, so solves in other threads are not affected."""

    def __init__(self, active=True):
        self.active = bool(active)

    def __enter__(self):
        if self.active:
            _local.in_turn = getattr(_local, "in_turn", 0) + 1
        return self

    def __exit__(self, *exc):
        if self.active:
            _local.in_turn -= 1


def in_turn():
    """Whether :func:`each` runs its items in turn in this thread (inside :class:`one_thread`)."""
    return getattr(_local, "in_turn", 0) > 0


_local = threading.local()
_switching = [0, None]  # callers of each running items at once, the switch interval before the first


class _fine_switching:
    """:data:`SWITCH_INTERVAL` while any caller runs items at once; the interval as it was after the last."""

    def __enter__(self):
        with _lock:
            if not _switching[0]:
                _switching[1] = sys.getswitchinterval()
                sys.setswitchinterval(min(_switching[1], SWITCH_INTERVAL))
            _switching[0] += 1

    def __exit__(self, *exc):
        with _lock:
            _switching[0] -= 1
            if not _switching[0]:
                sys.setswitchinterval(_switching[1])


class _Job:
    def __init__(self, func, arg):
        self.func, self.arg, self.error = func, arg, None
        self.done = threading.Event()

    def wait(self):
        self.done.wait()


class _Worker:
    """A daemon thread running jobs in turn (a daemon: the command line's fast exit does not wait for it,
    :func:`milpgrasp.cli._end`)."""

    def __init__(self):
        import queue

        self.jobs = queue.SimpleQueue()
        self.thread = threading.Thread(target=self._loop, name="milpgrasp-second-core", daemon=True)
        self.thread.start()

    def submit(self, func, arg):
        job = _Job(func, arg)
        self.jobs.put(job)
        return job

    def _loop(self):
        while True:
            job = self.jobs.get()
            try:
                job.func(job.arg)
            except BaseException as error:  # (raised in the caller's thread by each)
                job.error = error
            job.done.set()


def _the_worker():
    """This process's worker, made now if need be; None when no thread can be started (under an
    address-space limit a thread's stack is refused first: the parts then run in turn, the same results)."""
    with _lock:
        if not _worker or _worker[0][0] != os.getpid():
            try:
                made = _Worker()
            except RuntimeError:  # "can't start new thread"
                return None
            _worker[:] = [(os.getpid(), made)]
        return _worker[0][1]
