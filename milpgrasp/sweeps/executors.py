"""Where the runs of a sweep execute: local worker processes or a Dask cluster; and
:func:`run_sweep`, which hands them the pending runs and writes their rows as they finish.

Only the parent process writes the results file.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import os

from .._validation import check_bool, check_int
from .config import Sweep
from .progress import ProgressBar, _describe
from .results import _Writer, pending_runs
from .run import _THREAD_VARS, _init_worker, run_one

__all__ = ["run_sweep"]


def _run_local(tasks, workers, threads, on_row):
    if workers == 1:
        for settings in tasks:
            on_row(run_one(settings, threads=threads))
        return
    import multiprocessing

    window = 2 * workers
    it = iter(tasks)
    # Fresh (spawned) workers that inherit the thread limits in their environment, so that
    # BLAS/OpenMP read them when numpy loads; a forked worker would inherit the parent's
    # already-initialised thread pools instead.
    limits = {var: str(threads) for var in _THREAD_VARS}
    saved = {var: os.environ.get(var) for var in limits}
    os.environ.update(limits)
    try:
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(threads,)) as pool:
            running = set()
            try:
                for settings in itertools.islice(it, window):
                    running.add(pool.submit(run_one, settings, threads=threads))
                while running:
                    finished, running = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                    for fut in finished:
                        on_row(fut.result())
                    for settings in itertools.islice(it, len(finished)):
                        running.add(pool.submit(run_one, settings, threads=threads))
            except BaseException:
                for fut in running:
                    fut.cancel()
                raise
    finally:
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value


def _dask_client(scheduler):
    try:
        import distributed
    except ImportError:
        raise ImportError("running a sweep on a Dask cluster needs dask.distributed: pip install milpgrasp[dask]") from None
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    if not isinstance(scheduler, str):
        raise TypeError(f"`scheduler` must be an address string or a distributed.Client, got {type(scheduler).__name__}")
    try:
        return distributed.Client(scheduler, timeout="10s", set_as_default=False), True
    except OSError as exc:
        raise OSError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None


def _run_dask(tasks, scheduler, threads, on_row):
    client, own = _dask_client(scheduler)
    import distributed
    try:
        with client.as_current():
            futures = [client.submit(run_one, settings, threads=threads, pure=False) for settings in tasks]
            try:
                for fut in distributed.as_completed(futures):
                    on_row(fut.result())
            except BaseException:
                client.cancel(futures)
                raise
    finally:
        if own:
            client.close()


def run_sweep(sweep, results, *, workers=None, scheduler=None, threads=1, progress=True, retry_errors=False, stream=None):
    """Run every pending run of `sweep`, appending one row per finished run to `results`.

    Parameters
    ----------
    sweep : Sweep
    results : str or Path
        The JSON-lines results file; runs whose key is already there are skipped, a torn
        last line is repaired first.
    workers : int, optional
        Local worker processes (default: the number of CPUs, at most the number of
        pending runs); 1 runs in this process.
    scheduler : str or distributed.Client, optional
        Run on a Dask cluster at this address instead of local workers.
    threads : int, default 1
        Threads per run for methods that accept ``threads`` (HiGHS), and the BLAS/OpenMP
        threads of each worker; ``bnb`` races its second search only with 2 or more.
    progress : bool, default True
        Show a progress bar on `stream` (stderr).
    retry_errors : bool, default False
        Run again the runs whose row has status ``"error"`` (the new row supersedes it).

    Returns
    -------
    list of dict
        The rows written by this call, in completion order.
    """
    if not isinstance(sweep, Sweep):
        raise TypeError(f"`sweep` must be a Sweep, got {type(sweep).__name__}")
    threads = check_int(threads, "threads", low=1)
    progress = check_bool(progress, "progress")
    todo = pending_runs(sweep, results, retry_errors=retry_errors)
    if workers is None:
        workers = max(1, min(os.cpu_count() or 1, len(todo)))
    workers = check_int(workers, "workers", low=1)
    total = len(sweep.runs())
    bar = ProgressBar(total, stream=stream) if progress else None
    if bar is not None:
        bar.done = total - len(todo)
        if total - len(todo):
            (bar.stream).write(f"{total - len(todo)} of {total} runs already in {results}; {len(todo)} to go\n")
    written = []
    if not todo:
        return written
    writer = _Writer(results)

    def on_row(row):
        writer.write(row)
        written.append(row)
        if bar is not None:
            bar.update(_describe(row))

    tasks = [spec.settings() for spec in todo]
    try:
        if scheduler is not None:
            _run_dask(tasks, scheduler, threads, on_row)
        else:
            _run_local(tasks, workers, threads, on_row)
    finally:
        writer.close()
        if bar is not None:
            bar.close()
    return written
