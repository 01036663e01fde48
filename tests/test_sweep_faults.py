"""Fault injection on `milpgrasp bench` (real subprocesses): kill -9, Ctrl-C, torn and
foreign results files, two sweeps on one file. After any of them every finished run is
in the results file exactly once, and the rest run on the next invocation.

The slow runs are ``bnb`` on the random table with a 0.6 s time limit (it never proves
optimality there in that time), so a fault reliably lands in the middle of a solve.
"""

import collections
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from milpgrasp.sweeps import Sweep, run_sweep

ROOT = Path(__file__).resolve().parent.parent
HAVE_PROC = Path("/proc/self/task").is_dir()
SLOW = dict(models="random-table", k="3:7", methods="saturate,bnb", candidates=40, resolution=3, time_limit=0.6)
FAST = dict(models="random-table", k="3:5", methods="saturate,random", candidates=14, resolution=2, time_limit=None)


def sweep_of(spec):
    options = {} if spec["time_limit"] is None else {"time_limit": spec["time_limit"]}
    return Sweep(
        spec["models"], spec["k"], spec["methods"], candidates=spec["candidates"], resolution=spec["resolution"], options=options
    )


def bench(results, spec, *extra):
    argv = [sys.executable, "-m", "milpgrasp", "bench", "--models", spec["models"], "--k", spec["k"]]
    argv += ["--methods", spec["methods"], "--candidates", str(spec["candidates"]), "--resolution", str(spec["resolution"])]
    if spec["time_limit"] is not None:
        argv += ["--time-limit", str(spec["time_limit"])]
    return argv + ["--results", str(results), "--quiet", *extra]


def environment():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


class Started:
    """A sweep started in the background; its output goes to files, so that processes it
    leaves behind cannot hold a pipe open and hang the test."""

    count = 0

    def __init__(self, argv, cwd):
        Started.count += 1
        self.out_path = Path(cwd) / f"sweep{Started.count}.out"
        self.err_path = Path(cwd) / f"sweep{Started.count}.err"
        with open(self.out_path, "w") as out, open(self.err_path, "w") as err:
            self.proc = subprocess.Popen(argv, cwd=cwd, env=environment(), stdout=out, stderr=err)
        self.pid = self.proc.pid

    def poll(self):
        return self.proc.poll()

    @property
    def returncode(self):
        return self.proc.returncode

    def finish(self, timeout=60):
        """Wait for the end; returns (stdout, stderr)."""
        try:
            self.proc.wait(timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
        return self.out_path.read_text(), self.err_path.read_text()


def start(argv, cwd):
    return Started(argv, cwd)


def run(argv, cwd, timeout=60):
    return subprocess.run(argv, cwd=cwd, env=environment(), capture_output=True, text=True, timeout=timeout)


def key_counts(path):
    return collections.Counter(json.loads(line)["key"] for line in Path(path).read_bytes().splitlines() if line.strip())


def finished_lines(path):
    return Path(path).read_bytes().count(b"\n") if Path(path).exists() else 0


def wait_for_rows(path, n, proc, timeout=30):
    deadline = time.monotonic() + timeout
    while finished_lines(path) < n:
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended (status {proc.returncode}) before writing {n} rows: {proc.finish()[1]}")
        if time.monotonic() > deadline:
            pytest.fail(f"the sweep wrote fewer than {n} rows in {timeout} s")
        time.sleep(0.01)


def descendants(pid):
    """Every process below `pid`, from /proc/<pid>/task/*/children."""
    out, todo = [], [pid]
    while todo:
        parent = todo.pop()
        for task in Path(f"/proc/{parent}/task").glob("*"):
            try:
                kids = [int(p) for p in (task / "children").read_text().split()]
            except OSError:
                continue
            out += kids
            todo += kids
    return out


def alive(pid):
    """True while `pid` runs (a zombie, dead but not yet reaped by its new parent, is not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def wait_until_dead(pids, timeout=5.0):
    deadline = time.monotonic() + timeout
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.02)
    return [p for p in pids if alive(p)]


def assert_each_run_once(path, spec):
    counts = key_counts(path)
    assert set(counts) == {r.key for r in sweep_of(spec).runs()}
    assert max(counts.values()) == 1
    statuses = {json.loads(line)["status"] for line in Path(path).read_bytes().splitlines()}
    assert "interrupted" not in statuses


@pytest.mark.skipif(not HAVE_PROC, reason="needs /proc to list the sweep's processes")
def test_kill9_of_the_parent_takes_its_workers_and_resume_completes_each_run_once(tmp_path):
    results = tmp_path / "r.jsonl"
    proc = start(bench(results, SLOW, "--workers", "2"), tmp_path)
    children = []
    try:
        wait_for_rows(results, 2, proc)
        children = descendants(proc.pid)
        assert len(children) >= 2  # the two workers (and nothing the sweep would leave behind)
        os.kill(proc.pid, signal.SIGKILL)  # the parent alone, not its process group
        proc.finish(10)
        assert wait_until_dead(children) == []
    finally:
        proc.finish(10)
        for pid in filter(alive, children):  # survivors of a failed test, not to outlive it
            os.kill(pid, signal.SIGKILL)
    at_kill = finished_lines(results)
    assert 2 <= at_kill < len(sweep_of(SLOW).runs())
    resumed = run(bench(results, SLOW, "--workers", "2"), tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert_each_run_once(results, SLOW)


@pytest.mark.parametrize("workers", [1, 2])
def test_ctrl_c_stops_the_sweep_with_130_and_the_runs_in_flight_run_on_resume(tmp_path, workers):
    results = tmp_path / "r.jsonl"
    order = [r.key for r in sweep_of(SLOW).runs()]
    proc = start(bench(results, SLOW, "--workers", str(workers)), tmp_path)
    workers_seen = []
    try:
        wait_for_rows(results, 1, proc)
        time.sleep(0.3)  # into a bnb solve
        workers_seen = descendants(proc.pid) if HAVE_PROC else []
        sent = time.monotonic()
        proc.proc.send_signal(signal.SIGINT)
        _, err = proc.finish(10)
        took = time.monotonic() - sent
        # 130; Python >= 3.12 may end the process by SIGINT instead (see commands/bench.py), which a shell reports as 130
        assert proc.returncode == 130 or (sys.version_info >= (3, 12) and proc.returncode == -signal.SIGINT), err
        assert "interrupted:" in err and "rerun the same command to resume" in err
        assert took < 3.0
        assert wait_until_dead(workers_seen) == []
    finally:
        proc.finish(10)
        for pid in filter(alive, workers_seen):
            os.kill(pid, signal.SIGKILL)
    written = key_counts(results)
    assert max(written.values()) == 1 and len(written) < len(order)
    if workers == 1:
        running = order[len(written)]  # the serial sweep runs in order: the next one was in flight
        assert list(written) == order[: len(written)]
        assert running not in written
    resumed = run(bench(results, SLOW, "--workers", str(workers)), tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{len(order) - len(written)} runs written" in resumed.stdout
    assert_each_run_once(results, SLOW)
    if workers == 1:
        rows = {json.loads(line)["key"]: json.loads(line) for line in results.read_bytes().splitlines()}
        # rerun to its end: a result of its method, not an interrupted one (whether the run in flight was a
        # bnb solve or the next saturate depends on how soon the bnb before it ended)
        done = {"bnb": ("time_limit", "optimal"), "saturate": ("heuristic",)}[rows[running]["method"]]
        assert rows[running]["status"] in done, rows[running]


def test_a_torn_line_ending_in_a_newline_is_quarantined_and_the_sweep_resumes(tmp_path):
    results = tmp_path / "r.jsonl"
    run_sweep(sweep_of({**FAST, "k": "3:4"}), results, workers=1, progress=False)
    rows = results.read_bytes()
    first, rest = rows.split(b"\n", 1)
    torn = first[: len(first) // 2]  # the prefix of a row, as a kill in the middle of a write leaves it
    results.write_bytes(first + b"\n" + torn + b"\n" + rest + b'{"some": "foreign line"}\n')
    resumed = run(bench(results, FAST, "--workers", "1"), tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    report = [line for line in resumed.stderr.splitlines() if "quarantine" in line]
    assert len(report) == 1 and "moved 2 lines" in report[0] and "(lines 2, 6)" in report[0]
    assert (tmp_path / "r.jsonl.quarantine").read_bytes() == torn + b"\n" + b'{"some": "foreign line"}\n'
    assert_each_run_once(results, FAST)
    again = run(bench(results, FAST, "--workers", "1"), tmp_path)
    assert again.returncode == 0 and "quarantine" not in again.stderr


@pytest.mark.parametrize("content", [b"my notes\nabout grasps\n", b'{"key": 1}\n[1, 2]\n', b"\x00\xff binary"])
def test_a_file_that_is_not_a_results_file_is_refused_and_left_byte_identical(tmp_path, content):
    notes = tmp_path / "notes.txt"
    notes.write_bytes(content)
    before = notes.stat()
    refused = run(bench(notes, FAST, "--workers", "1"), tmp_path)
    assert refused.returncode == 2
    assert refused.stderr.strip().count("\n") == 0
    assert "is not a milpgrasp results file" in refused.stderr and "notes.txt" in refused.stderr
    assert notes.read_bytes() == content and notes.stat().st_mtime_ns == before.st_mtime_ns
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]  # no quarantine, no lock left
    dry = run(bench(notes, FAST, "--dry-run"), tmp_path)
    assert dry.returncode == 2 and notes.read_bytes() == content


def test_an_empty_file_is_a_results_file(tmp_path):
    results = tmp_path / "empty.jsonl"
    results.write_bytes(b"")
    done = run(bench(results, FAST, "--workers", "1"), tmp_path)
    assert done.returncode == 0, done.stderr
    assert_each_run_once(results, FAST)


def test_a_second_sweep_on_the_same_file_refuses_or_waits_and_each_run_is_written_once(tmp_path):
    results = tmp_path / "r.jsonl"
    first = start(bench(results, SLOW, "--workers", "1"), tmp_path)
    try:
        wait_for_rows(results, 1, first)
        refused = run(bench(results, SLOW, "--workers", "1"), tmp_path)
        assert refused.returncode == 2
        line = refused.stderr.strip()
        assert "\n" not in line
        assert f"is in use by another sweep (pid {first.pid} on" in line and "r.jsonl" in line and "--wait" in line
        waiting = start(bench(results, SLOW, "--workers", "1", "--wait"), tmp_path)
        out, err = waiting.finish(60)
        assert waiting.returncode == 0, err
        assert f"waiting for the sweep that holds {results} (pid {first.pid}" in err
        assert "0 runs written" in out  # it ran after the first sweep had written everything
    finally:
        first.finish(60)
    assert first.returncode == 0
    assert_each_run_once(results, SLOW)


@pytest.mark.skipif(not HAVE_PROC, reason="needs /proc to find the workers")
def test_a_worker_killed_mid_run_gives_an_error_row_and_the_sweep_goes_on(tmp_path):
    results = tmp_path / "r.jsonl"
    proc = start(bench(results, SLOW, "--workers", "2"), tmp_path)
    try:
        wait_for_rows(results, 1, proc)
        time.sleep(0.3)  # both workers are in a solve (a bnb run takes 0.6 s)
        victim = descendants(proc.pid)[0]
        os.kill(victim, signal.SIGKILL)
        _, err = proc.finish(60)
    finally:
        proc.finish(10)
    assert proc.returncode == 0, err
    rows = [json.loads(line) for line in results.read_bytes().splitlines()]
    failed = [row for row in rows if row["status"] == "error"]
    assert len(failed) == 1 and failed[0]["message"] == "the worker process died (killed by SIGKILL)"
    assert_each_run_once(results, SLOW)
    retried = run(bench(results, SLOW, "--workers", "1", "--retry-errors"), tmp_path)
    assert retried.returncode == 0 and "1 runs written" in retried.stdout
    last = {json.loads(line)["key"]: json.loads(line) for line in results.read_bytes().splitlines()}
    assert last[failed[0]["key"]]["status"] != "error"
