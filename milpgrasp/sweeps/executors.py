"""Where the runs of a sweep execute: in this process, in local worker processes, or on a
Dask cluster; and :func:`run_sweep`, which holds the results file's lock, hands out the
pending runs and writes their rows as they finish.

Only the parent process writes the results file. Local workers are plain subprocesses
(see :mod:`milpgrasp.sweeps.worker`), not :mod:`multiprocessing` ones: they die with
their parent, and no resource tracker outlives a killed sweep.
"""

from __future__ import annotations

import collections
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from types import FrameType
from typing import IO, TYPE_CHECKING, Any

from .._dask import dask_client
from .._interrupt import SigintCatcher
from .._validation import check_bool, check_int
from .config import Sweep
from .lock import ResultsLock
from .progress import ProgressBar, _describe
from .results import _quarantine, ResultsWriter, pending_runs
from .run import _THREAD_VARS, _error_row, run_one
from .worker import BOOT, PARENT_VAR, PATH_VAR, THREADS_VAR

if TYPE_CHECKING:
    import distributed

#: A row of the results file (see :mod:`milpgrasp.sweeps.results`), and what receives one.
Row = dict[str, Any]
OnRow = Callable[[Row], None]

__all__ = ["run_sweep", "SweepInterrupted"]

_STOP_GRACE = 1.0  # seconds the workers of an interrupted sweep get to exit before SIGKILL


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a sweep. ``rows`` are the rows it wrote before; the runs that were
    in flight have no row and are pending on the next run of the sweep."""

    def __init__(self, rows: list[Row]) -> None:
        super().__init__(f"sweep interrupted after writing {len(rows)} rows")
        self.rows = rows


class _Interrupts(SigintCatcher):
    """While active (in the main thread): Ctrl-C raises KeyboardInterrupt as usual and sets
    `pressed`, except inside :meth:`hold` (a row being written), where it waits for the end
    of the block, so that no row is torn by Ctrl-C. A process that ignores SIGINT keeps
    ignoring it."""

    def __init__(self) -> None:
        super().__init__()
        self.holding = False
        self.deferred = False

    def on_sigint(self, signum: int, frame: FrameType | None) -> None:
        self.pressed = True
        if self.holding:
            self.deferred = True
        else:
            raise KeyboardInterrupt

    @contextmanager
    def hold(self) -> Iterator[None]:
        self.holding, self.deferred = True, False
        try:
            yield
        finally:
            self.holding = False
        if self.deferred:
            self.deferred = False
            raise KeyboardInterrupt


def _run_here(tasks: Sequence[Row], threads: int, on_row: OnRow, interrupts: _Interrupts) -> None:
    for settings in tasks:
        row = run_one(settings, threads=threads)
        # a solver that catches Ctrl-C returns its incumbent: not the run's result
        if interrupts.pressed or row["status"] == "interrupted":
            raise KeyboardInterrupt
        on_row(row)


def _exit_text(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


class _Worker:
    """One local worker process and the thread that reads its answers into `answers`."""

    def __init__(self, threads: int, answers: queue.Queue[tuple[_Worker, dict[str, Any] | None]]) -> None:
        env = dict(os.environ)
        # BLAS/OpenMP read these when numpy loads in the fresh process
        env.update({var: str(threads) for var in _THREAD_VARS})
        env.update({PARENT_VAR: str(os.getpid()), PATH_VAR: json.dumps(sys.path), THREADS_VAR: str(threads)})
        self.proc = subprocess.Popen(
            [sys.executable, "-c", BOOT], stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, close_fds=True
        )
        # both are pipes (PIPE above)
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.stdin: IO[bytes] = self.proc.stdin
        self.stdout: IO[bytes] = self.proc.stdout
        self.ready = False
        self.task: tuple[int, Row] | None = None
        self.sent_at = 0.0  # set by send
        self.reader = threading.Thread(target=self._read, args=(answers,), name="milpgrasp-sweep-reader", daemon=True)
        self.reader.start()

    def _read(self, answers: queue.Queue[tuple[_Worker, dict[str, Any] | None]]) -> None:
        # a worker answers {"ready": true}, then {"id": ..., "row": ...} per run; None: it ended
        for line in self.stdout:
            try:
                answers.put((self, json.loads(line)))
            except ValueError:
                continue
        answers.put((self, None))

    def send(self, task_id: int, settings: Row) -> None:
        self.task = (task_id, settings)
        self.sent_at = time.perf_counter()
        try:
            self.stdin.write((json.dumps({"id": task_id, "settings": settings}) + "\n").encode())
            self.stdin.flush()
        except OSError:
            pass  # it died: its reader reports the end

    def close(self) -> None:
        try:
            self.stdin.close()
        except OSError:
            pass

    def stop(self, deadline: float) -> None:
        """Close its lifeline; a busy worker is told to stop (SIGTERM), killed at `deadline`."""
        self.close()
        if self.task is not None and self.proc.poll() is None:
            self.proc.terminate()
        try:
            self.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.reader.join(1.0)
        self.stdout.close()


def _run_local(tasks: Sequence[Row], workers: int, threads: int, on_row: OnRow) -> None:
    answers: queue.Queue[tuple[_Worker, dict[str, Any] | None]] = queue.Queue()
    todo = collections.deque(enumerate(tasks))
    pool: list[_Worker] = []
    try:
        for _ in range(min(workers, len(todo))):
            worker = _Worker(threads, answers)
            pool.append(worker)
            worker.send(*todo.popleft())
        while any(worker.task is not None for worker in pool):
            try:
                worker, message = answers.get(timeout=0.5)  # a timeout keeps Ctrl-C prompt on every platform
            except queue.Empty:
                continue
            if message is None:  # the worker's stdout ended: it exited
                code = worker.proc.wait()
                pool.remove(worker)
                if worker.task is None:
                    continue
                if not worker.ready:
                    raise OSError(f"a sweep worker process ended before its first run ({_exit_text(code)}); its error is above")
                (_, settings), worker.task = worker.task, None
                on_row(_error_row(settings, f"the worker process died ({_exit_text(code)})", time.perf_counter() - worker.sent_at))
                if todo:
                    worker = _Worker(threads, answers)
                    pool.append(worker)
                    worker.send(*todo.popleft())
                continue
            if message.get("ready"):
                worker.ready = True
                continue
            if worker.task is None or message.get("id") != worker.task[0]:
                raise RuntimeError(f"a sweep worker answered a run it was not given: {message.get('id')!r}")
            worker.task = None
            on_row(message["row"])
            if todo:
                worker.send(*todo.popleft())
            else:
                worker.close()
    except KeyboardInterrupt:
        _salvage(answers, on_row)
        raise
    finally:
        deadline = time.monotonic() + _STOP_GRACE
        for worker in pool:
            worker.stop(deadline)


def _salvage(answers: queue.Queue[tuple[_Worker, dict[str, Any] | None]], on_row: OnRow) -> None:
    """After Ctrl-C: write the rows that had already arrived (done runs, not in flight)."""
    while True:
        try:
            worker, message = answers.get_nowait()
        except queue.Empty:
            return
        if message and "row" in message and worker.task is not None and message.get("id") == worker.task[0]:
            worker.task = None
            on_row(message["row"])


def _run_dask(tasks: Sequence[Row], scheduler: str | distributed.Client, threads: int, on_row: OnRow) -> None:
    client, own = dask_client(scheduler)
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


def run_sweep(
    sweep: Sweep,
    results: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | distributed.Client | None = None,
    threads: int = 1,
    progress: bool = True,
    retry_errors: bool = False,
    wait: bool = False,
    stream: IO[str] | None = None,
) -> list[Row]:
    """Run every pending run of `sweep`, appending one row per finished run to `results`.

    For its whole duration the sweep holds the results file's lock (the sidecar
    ``<results>.lock``): a second sweep on the same file refuses at once, or with `wait`
    waits for the first to finish and then runs only what is still pending. Under the
    lock, lines of the file that are not rows (torn by a kill, or foreign) are first moved
    to ``<results>.quarantine`` and reported in one line on `stream`.

    Parameters
    ----------
    sweep : Sweep
    results : str or Path
        The JSON-lines results file; runs whose key is already there are skipped (except
        rows with status ``"interrupted"`` of older versions, which are run again).
    workers : int, optional
        Local worker processes (default: the number of CPUs, at most the number of
        pending runs); 1 runs in this process.
    scheduler : str or distributed.Client, optional
        Run on a Dask cluster at this address instead of local workers.
    threads : int, default 1
        Threads per run for methods that accept ``threads`` (HiGHS), and the BLAS/OpenMP
        threads of each worker; ``bnb`` races its second search only with 2 or more.
    progress : bool, default True
        Show a progress bar on `stream`.
    retry_errors : bool, default False
        Run again the runs whose row has status ``"error"`` (the new row supersedes it).
    wait : bool, default False
        Wait for another sweep that holds the results file instead of raising.
    stream : file, optional
        Where progress and reports go (default stderr).

    Returns
    -------
    list of dict
        The rows written by this call, in completion order.

    Raises
    ------
    ResultsFileLocked
        Another sweep holds the results file and `wait` is false.
    NotAResultsFile
        The file exists and is not a results file; it is left untouched.
    SweepInterrupted
        Ctrl-C (SIGINT): the sweep stopped its runs; the rows written before are in
        ``rows``, the runs in flight have no row and are pending on the next call.
    """
    if not isinstance(sweep, Sweep):
        raise TypeError(f"`sweep` must be a Sweep, got {type(sweep).__name__}")
    threads = check_int(threads, "threads", low=1)
    progress = check_bool(progress, "progress")
    wait = check_bool(wait, "wait")
    if workers is not None:
        workers = check_int(workers, "workers", low=1)
    out: IO[str] = stream if stream is not None else sys.stderr
    written: list[Row] = []

    def waiting(holder: str) -> None:
        out.write(f"waiting for the sweep that holds {results} ({holder}) to finish\n")
        out.flush()

    interrupts = _Interrupts()
    try:
        with interrupts, ResultsLock(results, wait=wait, on_wait=waiting):
            report = _quarantine(results)
            if report:
                out.write(report + "\n")
                out.flush()
            todo = pending_runs(sweep, results, retry_errors=retry_errors)
            if workers is None:
                workers = max(1, min(os.cpu_count() or 1, len(todo)))
            total = len(sweep.runs())
            bar = ProgressBar(total, stream=out) if progress else None
            if bar is not None:
                bar.done = total - len(todo)
                if total - len(todo):
                    out.write(f"{total - len(todo)} of {total} runs already in {results}; {len(todo)} to go\n")
            if not todo:
                return written
            writer = ResultsWriter(results)

            def on_row(row: Row) -> None:
                if row["status"] == "interrupted":  # Ctrl-C reached the solve: not the run's result
                    raise KeyboardInterrupt
                with interrupts.hold():
                    writer.write(row)
                    written.append(row)
                if bar is not None:
                    bar.update(_describe(row))

            tasks = [spec.settings() for spec in todo]
            try:
                if scheduler is not None:
                    _run_dask(tasks, scheduler, threads, on_row)
                elif workers == 1:
                    _run_here(tasks, threads, on_row, interrupts)
                else:
                    _run_local(tasks, workers, threads, on_row)
            finally:
                writer.close()
                if bar is not None:
                    bar.close()
    except KeyboardInterrupt:
        raise SweepInterrupted(written) from None
    return written
