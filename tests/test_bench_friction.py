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
