"""The "dsearch" benchmark's results file: a row per solve, resumed without re-solving."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import dsearch as bench  # noqa: E402


def test_rows_are_appended_and_a_rerun_resumes(tmp_path, capsys):
    results = tmp_path / "runs.jsonl"
    argv = ["--time-limit=1", "--instances=airplane:7", "--methods=dsearch,bnb-lp", "--no-write",
            f"--results={results}"]
    assert bench.main(argv) == 0
    rows = [json.loads(line) for line in results.read_text().splitlines()]
    assert [r["method"] for r in rows] == ["dsearch", "bnb-lp"]
    assert all(r["model"] == "airplane" and r["k"] == 7 and r["elapsed"] <= 5.0 for r in rows)
    first = capsys.readouterr()
    assert "2 new solves" in first.err and "**Per k**" in first.out
    # the same settings again: nothing is solved, the report is rebuilt from the file
    assert bench.main(argv) == 0
    assert len(results.read_text().splitlines()) == 2
    again = capsys.readouterr()
    assert "0 new solves" in again.err
    assert again.out.split("Solves from")[1] == first.out.split("Solves from")[1]
    # another time limit is another run: its solves are added beside the first ones
    assert bench.main([a if not a.startswith("--time-limit") else "--time-limit=0.5" for a in argv]) == 0
    assert len(results.read_text().splitlines()) == 4


def test_a_torn_last_line_is_quarantined_not_glued_to_the_next_row(tmp_path, capsys):
    results = tmp_path / "runs.jsonl"
    results.write_bytes(b'{"key": "dsearch|grid|airplane|k=7|se')  # a kill mid-write
    assert bench.main(["--time-limit=0.5", "--instances=airplane:7", "--methods=bnb-lp", "--no-write",
                       f"--results={results}"]) == 0
    lines = results.read_text().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["method"] == "bnb-lp"
    assert (tmp_path / "runs.jsonl.quarantine").exists()


def _has_commit(commit):
    import subprocess

    root = Path(__file__).resolve().parent.parent
    try:
        return subprocess.run(["git", "cat-file", "-e", f"{commit}^{{commit}}"], cwd=root,
                              capture_output=True).returncode == 0
    except OSError:
        return False


def test_the_filed_bnb_runs_from_its_own_commit_on_the_same_table(tmp_path, capsys):
    import pytest

    from benchmarks._filed import FILED_COMMIT

    if not _has_commit(FILED_COMMIT):
        pytest.skip(f"the repository's history lacks commit {FILED_COMMIT} (a shallow clone)")
    results = tmp_path / "runs.jsonl"
    assert bench.main(["--time-limit=0.5", "--instances=shark:7", "--methods=bnb-filed", "--no-write",
                       f"--results={results}"]) == 0
    (row,) = [json.loads(line) for line in results.read_text().splitlines()]
    assert row["method"] == "bnb-filed" and row["code"] == FILED_COMMIT
    # the old code solved today's table (checked entry by entry) and reports a valid bound
    assert row["bound"] is None or row["bound"] >= row["grid_margin"] - 1e-9
    assert "bnb-filed" in capsys.readouterr().out


def test_a_ctrl_c_writes_no_row_for_the_stopped_solve(tmp_path):
    import os
    import signal
    import threading

    import pytest

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    results = tmp_path / "runs.jsonl"
    timer = threading.Timer(1.0, os.kill, args=(os.getpid(), signal.SIGINT))
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            bench.main(["--time-limit=30", "--instances=gun:15", "--methods=bnb-lp", "--no-write",
                        f"--results={results}"])
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    # the stopped solve is no measurement: nothing written, and the next run solves it again
    assert not results.exists() or results.read_text() == ""


def test_the_node_lp_benchmark_prints_both_parts(monkeypatch, capsys):
    from benchmarks import dsearch_lp

    monkeypatch.setattr(dsearch_lp, "LEVELS", (("shark", 7, 0.66670), ("shark", 11, 1.2113)))
    assert dsearch_lp.main(["--time-limit=2", "--solves=shark:7", "--no-write"]) == 0
    out = capsys.readouterr().out
    body = out[out.index("**Level searches**"):]
    assert "**Whole solves**" in body
    # shark k = 7 at a level above its optimum: proven with and without checks; k = 11: the
    # fixed depth too
    assert body.count("| shark k=7 | 0.6667 |") == 2 and body.count("| shark k=11 | 1.2113 |") == 3
    assert "no checks (baseline)" in body and "tuned (default)" in body
    with pytest.raises(SystemExit):
        dsearch_lp.main(["--solves=shark", "--no-write"])


def test_the_node_bound_benchmark_checks_and_times_both_forms(capsys):
    from benchmarks import node_bound

    assert node_bound.main(["--repeats=1", "--reload-runs=0", "--no-write"]) == 0
    out = capsys.readouterr().out
    assert out.count("| random table, 2,000 candidates |") == 3 and out.count("| brain, 100 candidates |") == 3
    assert "Seconds until the compiled kernels" not in out  # no reload runs asked for


def test_the_friction_oracle_benchmark_prints_its_tables(monkeypatch, capsys):
    from benchmarks import friction_oracle

    monkeypatch.setattr(friction_oracle, "FRICTIONS", friction_oracle.FRICTIONS[1:3])  # coulomb 0.5, pyramid 4
    friction_oracle.main(["--models=gun", "--k=3", "--baseline=none", "--no-write"])
    out = capsys.readouterr().out
    body = out[out.index("Targets (issue 25)"):]
    assert "| **coulomb 0.5** | all | 2 |" in body and "| **pyramid 4** | all | 2 |" in body
    assert "Baseline" not in body


def test_the_kicks_benchmark_prints_both_parts(capsys):
    from benchmarks import dsearch_kicks

    assert dsearch_kicks.main(["--models=shark", "--ks=7", "--kick-cpu=0.5", "--solves=shark:7", "--time-limit=30",
                               "--no-write"]) == 0
    out = capsys.readouterr().out
    body = out[out.index("**Starts**"):]
    assert "**Whole solves**" in body and body.count("| shark k=7 |") == 3
    assert "kicks=False (baseline)" in body and "kicks (default)" in body
    with pytest.raises(SystemExit):
        dsearch_kicks.main(["--solves=shark", "--no-write"])
