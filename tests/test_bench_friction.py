"""The "friction" benchmark: its rows, the resume from the results file, and its report."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import friction as bench  # noqa: E402


def test_rows_resume_and_report(tmp_path, capsys):
    results = tmp_path / "friction.jsonl"
    argv = ["--models=gun", "--frictions=pyramid-4", "--k=3", "--columns=fc,default", "--no-write",
            f"--results={results}"]
    assert bench.main(argv) == 0
    rows = [json.loads(line) for line in results.read_text().splitlines()]
    assert [r["column"] for r in rows] == ["default", "fc"]  # fc scores the default's set: after it
    default, fc = rows
    assert default["objective"] == "true" and default["lower"] <= default["upper"] <= default["grid_margin"] + 1e-9
    # a pyramid's sampled hull is its exact Q1: the Dex-Net score and the certified one agree
    assert abs(fc["sampled"] - fc["q1_lower"]) <= 1e-6 * max(1.0, abs(fc["q1_lower"]))
    first = capsys.readouterr()
    assert "2 new rows" in first.err and "Targets (issue 25)" in first.out
    assert bench.main(argv) == 0  # resumed: nothing solved again
    assert len(results.read_text().splitlines()) == 2 and "0 new rows" in capsys.readouterr().err
    assert bench.main([*argv, "--report-only"]) == 0
    assert "| gun | pyramid-4 | 3 |" in capsys.readouterr().out


def test_the_report_sets_a_baseline_s_exact_column_beside_the_run_s():
    from argparse import Namespace

    args = Namespace(time_limit=60.0)

    def row(k, optimal, elapsed, commit):
        key = bench._key("gun", "coulomb-0.5", k, "exact", args)
        return key, {"key": key, "model": "gun", "friction": "coulomb-0.5", "k": k, "column": "exact",
                     "optimal": optimal, "gap": 1e-4 if optimal else 0.2, "elapsed": elapsed, "lower": 1.0,
                     "upper": 1.0, "versions": {"milpgrasp_commit": commit}}

    done = dict([row(4, True, 5.0, "new"), row(6, True, 30.0, "new")])
    baseline = dict([row(4, True, 9.0, "old"), row(6, False, 60.0, "old")])
    instances = [("gun", "coulomb-0.5", 4), ("gun", "coulomb-0.5", 6)]
    targets, _, details = bench.report(done, instances, args, baseline)
    assert "2/2 of the k <= 6 instances run proven; on the 2 of them in the baseline run" in targets
    assert "code old): 1 proven there, 2 here." in targets
    assert "bnb baseline" in details and "| gap 0.2 60 s |" in details and "| proven 9 s |" in details
    targets, _, details = bench.report(done, instances, args)
    assert targets.endswith("2/2 of the k <= 6 instances run proven.") and "baseline" not in details


def test_the_cli_benchmark_times_the_process_a_user_runs():
    """friction_cli runs the command line as the console script does: the process ends by its
    fast exit, and the solve's CPU still reaches the benchmark (from an exit handler)."""
    from benchmarks import friction_cli

    tree = Path(__file__).resolve().parent.parent
    row = friction_cli.run_one(tree, "gun", 3, "pyramid")
    assert "error" not in row, row.get("error")
    assert 0.0 < row["cpu"] <= row["process_cpu"] and 0.0 < row["wall"] <= row["elapsed"]
    assert 0.0 < row["lower"] <= row["upper"] and len(row["selected"]) == 3
    assert isinstance(row["compiles"], int) and row["compiles"] >= 0  # (the kernels' compiles in the process)
