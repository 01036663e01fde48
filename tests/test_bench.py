"""Sweeps: validation before any run, stable keys, resuming after SIGKILL, Dask = local."""

import collections
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from milpgrasp import solve
from milpgrasp.sweeps import (
    ProgressBar,
    Sweep,
    build_problem,
    load_config,
    parse_friction,
    parse_k,
    read_results,
    repair_results,
    run_key,
    run_one,
    run_sweep,
)
from milpgrasp.cli import main

ROOT = Path(__file__).resolve().parent.parent
SMALL = dict(models=["random-table"], k=[3, 4, 5], methods=["saturate", "random"], seeds=[0, 1], candidates=14, resolution=2)


def small_sweep(**changes):
    kwargs = {**SMALL, **changes}
    return Sweep(kwargs.pop("models"), kwargs.pop("k"), kwargs.pop("methods"), **kwargs)


def raw_keys(path):
    return [json.loads(line)["key"] for line in Path(path).read_text().splitlines() if line.strip()]


# -- settings ---------------------------------------------------------------------------
def test_parse_k_forms():
    assert parse_k("7:39:4") == [7, 11, 15, 19, 23, 27, 31, 35, 39]
    assert parse_k("3:5") == [3, 4, 5]
    assert parse_k("7,11") == [7, 11]
    assert parse_k([2, 3]) == [2, 3]
    assert parse_k(5) == [5]
    assert parse_k("0:2", "seeds", low=0) == [0, 1, 2]


@pytest.mark.parametrize("bad", ["7:3", "1:5:0", "a,b", "1:2:3:4", ""])
def test_parse_k_refuses_malformed(bad):
    with pytest.raises(ValueError, match="`k` must"):
        parse_k(bad)


def test_parse_friction():
    assert parse_friction("Coulomb:0.5") == ("coulomb", (0.5,))
    assert parse_friction("pyramid:0.3:4") == ("pyramid", (0.3, 4))
    with pytest.raises(ValueError, match="`frictions` entries must be"):
        parse_friction("coulomb")
    with pytest.raises(ValueError, match="mu must be >= 0"):
        parse_friction("coulomb:-1")
    with pytest.raises(ValueError, match="edges must be an integer >= 3"):
        parse_friction("pyramid:0.3:2")


def test_run_key_is_stable_and_depends_on_every_setting():
    spec = small_sweep().runs()[0]
    settings = spec.settings()
    shuffled = dict(reversed(list(settings.items())))
    assert run_key(shuffled) == spec.key
    keys = {spec.key}
    for field, value in [("k", 99), ("seed", 7), ("method", "greedy"), ("gravity", 0.5), ("options", {"a": 1})]:
        keys.add(run_key({**settings, field: value}))
    assert len(keys) == 6


def test_sweep_product_order_and_duplicates():
    sweep = small_sweep(k=[3, 3, 4])
    runs = sweep.runs()
    assert len(runs) == 2 * 2 * 2  # k listed twice is one run
    assert [r.method for r in runs[:2]] == ["saturate", "random"]
    assert len({r.key for r in runs}) == len(runs)


def test_options_reach_only_methods_that_accept_them():
    sweep = small_sweep(options={"rng": 3, "saturate": {"polish": True}})
    by_method = {r.method: r.options for r in sweep.runs()}
    assert by_method["random"] == {"rng": 3}
    assert by_method["saturate"] == {"polish": True}
    rows = [run_one(spec.settings()) for spec in sweep.runs()[:2]]
    plain = run_one(small_sweep().runs()[0].settings())
    assert rows[0]["margin"] >= plain["margin"] - 1e-12  # polish never lowers the value


# -- validation before any run ----------------------------------------------------------
@pytest.mark.parametrize(
    "changes, match",
    [
        ({"methods": ["saturate", "simulated-annealing"]}, r"unknown method\(s\) 'simulated-annealing'.*valid: 'saturate'"),
        ({"models": ["teapot-that-does-not-exist"]}, r"unknown model\(s\) 'teapot-that-does-not-exist'"),
        ({"k": [3, 20]}, r"`k` must be <= candidates=14; got \[20\]"),
        ({"metrics": ["q2"]}, r"`metrics` must be one of 'qinf', 'q1'"),
        ({"frictions": ["sticky"]}, r"`frictions` entries must be"),
        ({"frictions": ["coulomb:0.5"]}, r"'random-table' is frictionless only"),
        ({"gravity": ["heavy"]}, r"`gravity` must be a list of numbers"),
        ({"gravity": [-1.0]}, r"`gravity` must be >= 0.0"),
        ({"options": {"saturate": {"warp_speed": 9}}}, r"`options.saturate`: unknown option\(s\) warp_speed"),
        ({"options": {"warp_speed": 9}}, r"no method of the sweep accepts option `warp_speed`"),
        ({"options": {"bnb": {"time_limit": 1}}}, r"'bnb' is not one of the sweep's methods"),
        ({"candidates": 0}, r"`candidates` must be >= 1"),
    ],
)
def test_sweep_refuses_bad_settings(changes, match):
    with pytest.raises(ValueError, match=match):
        small_sweep(**changes)


def test_config_files_toml_and_json(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text(
        'models = ["random-table"]\nk = "3:4"\nmethods = ["saturate"]\ncandidates = 12\nresolution = 2\n'
        "[options.saturate]\n"
    )
    sweep = Sweep.from_config(load_config(toml))
    assert [r.k for r in sweep.runs()] == [3, 4]
    js = tmp_path / "s.json"
    js.write_text(json.dumps({"models": "random-table", "k": [3], "methods": "saturate,random", "candidates": 12}))
    assert len(Sweep.from_config(load_config(js)).runs()) == 2


@pytest.mark.parametrize(
    "name, text, match",
    [
        ("bad.toml", "models = [\n", "is not valid TOML"),
        ("bad.json", "{'models': 1}", "is not valid JSON"),
        ("list.json", "[1, 2]", "must hold a table of settings"),
        ("bad.yaml", "models: [a]", r"must end in \.toml or \.json"),
    ],
)
def test_malformed_config_files(tmp_path, name, text, match):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_config(path)


def test_config_keys_checked():
    with pytest.raises(ValueError, match=r"unknown config key\(s\) modles"):
        Sweep.from_config({"modles": ["random-table"], "k": 3, "methods": ["saturate"]})
    with pytest.raises(ValueError, match=r"lacks required key\(s\) methods"):
        Sweep.from_config({"models": ["random-table"], "k": 3})


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--models", "random-table", "--k", "3", "--methods", "saturate,nope"], "unknown method"),
        (["--models", "nomodel", "--k", "3", "--methods", "saturate"], "unknown model"),
        (["--models", "random-table", "--k", "3"], "at least --models, --k and --methods"),
        (["--models", "random-table", "--k", "3", "--methods", "saturate", "-o", "novalue"], "KEY=VALUE"),
        (["--models", "random-table", "--k", "3:1", "--methods", "saturate"], "`k` must"),
        (["--models", "random-table", "--k", "3", "--methods", "saturate,bnb", "-o", "bnb.rel_gap=-1"],
         "method 'bnb' refuses its options: `rel_gap` must be >= 0"),  # (before any run, not a row each)
        (["--models", "random-table", "--k", "3", "--methods", "bnb", "-o", "engine=nope"],
         "method 'bnb' refuses its options: `engine`"),
    ],
)
def test_cli_refuses_before_any_run(tmp_path, capsys, argv, match):
    results = tmp_path / "r.jsonl"
    status = main(["bench", *argv, "--candidates", "12", "--resolution", "2", "--results", str(results)])
    err = capsys.readouterr().err
    assert status == 2
    assert match in err and "milpgrasp bench: error:" in err
    assert len(err.strip().splitlines()) == 1
    assert not results.exists()


def test_cli_refuses_malformed_config(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text("models = 'random-table'\nk = [3\n")
    assert main(["bench", str(cfg), "--results", str(tmp_path / "r.jsonl")]) == 2
    assert "is not valid TOML" in capsys.readouterr().err
    assert not (tmp_path / "r.jsonl").exists()


# -- runs and the results file ----------------------------------------------------------
def test_run_one_matches_a_direct_solve():
    spec = small_sweep().runs()[1]  # random, seed 0
    row = run_one(spec.settings())
    problem = build_problem("random-table", k=spec.k, seed=spec.seed, candidates=14, resolution=2)
    direct = solve(problem, "random", rng=spec.seed)
    assert row["key"] == spec.key and row["status"] == "heuristic"
    assert row["selected"] == direct.selected.tolist()
    assert row["quality"] == pytest.approx(direct.quality, abs=1e-12)
    assert row["margin"] == pytest.approx(problem.margin(row["selected"]), abs=1e-12)
    for field in ("bound", "gap", "nodes", "wall_time", "history", "versions", "n_directions"):
        assert field in row
    assert row["versions"]["milpgrasp"] and row["versions"]["numpy"] == np.__version__


def test_run_on_a_bundled_model_matches_from_contacts():
    import milpgrasp as mg

    sweep = Sweep(["brain"], [7], ["saturate"], frictions=["coulomb:0.5"], gravity=[2.0], candidates=20, resolution=2)
    (spec,) = sweep.runs()
    row = run_one(spec.settings())
    contacts = mg.sample_contacts(mg.load_object("brain"), 20, rng=0)
    problem = mg.SelectionProblem.from_contacts(contacts, 7, friction=mg.Coulomb(0.5), gravity=2.0, resolution=2)
    direct = mg.solve(problem, "saturate")
    assert row["status"] == "heuristic" and row["n_directions"] == problem.n_directions
    assert row["selected"] == direct.selected.tolist()
    # the grid value is deterministic; the cone's certified bracket depends on the oracle's time
    # budget (wider under load), so the two runs' brackets need only intersect
    assert row["grid_margin"] == pytest.approx(direct.grid_margin, abs=1e-12)
    assert row["margin"] <= direct.margin_upper + 1e-9 and direct.margin <= row["margin_upper"] + 1e-9


def test_dry_run_lists_pending_runs(tmp_path, capsys):
    results = tmp_path / "r.jsonl"
    run_sweep(small_sweep(k=[3]), results, workers=1, progress=False)
    argv = ["bench", "--models", "random-table", "--k", "3,4", "--methods", "saturate,random", "--seeds", "0,1"]
    argv += ["--candidates", "14", "--resolution", "2", "--results", str(results), "--dry-run"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert len(captured.out.splitlines()) == 4 and all(" k=4 " in line for line in captured.out.splitlines())
    assert "4 of 8 runs pending" in captured.err


def test_failed_run_is_a_row_with_status_error():
    spec = small_sweep(methods=["saturate"]).runs()[0]
    settings = {**spec.settings(), "k": 15}  # more than the 14 candidates: the problem refuses
    row = run_one(settings)
    assert row["status"] == "error" and "`k` must be <= 14" in row["message"]


def test_rerun_skips_and_extension_runs_only_new(tmp_path):
    path = tmp_path / "r.jsonl"
    first = run_sweep(small_sweep(), path, workers=1, progress=False)
    assert len(first) == 12
    assert run_sweep(small_sweep(), path, workers=1, progress=False) == []
    more = run_sweep(small_sweep(k=[3, 4, 5, 6]), path, workers=1, progress=False)
    assert sorted({r["k"] for r in more}) == [6] and len(more) == 4
    keys = raw_keys(path)
    assert len(keys) == len(set(keys)) == 16


def test_process_workers_give_the_same_rows(tmp_path):
    serial = {r["key"]: r for r in run_sweep(small_sweep(), tmp_path / "a.jsonl", workers=1, progress=False)}
    pooled = {r["key"]: r for r in run_sweep(small_sweep(), tmp_path / "b.jsonl", workers=2, progress=False)}
    assert serial.keys() == pooled.keys()
    for key, row in serial.items():
        assert pooled[key]["selected"] == row["selected"]
        assert pooled[key]["quality"] == row["quality"]


def test_torn_last_line_is_repaired(tmp_path):
    path = tmp_path / "r.jsonl"
    run_sweep(small_sweep(seeds=[0]), path, workers=1, progress=False)
    good = path.read_bytes()
    path.write_bytes(good + b'{"key": "abc", "model": "ran')  # killed mid-write
    assert len(read_results(path)) == 6  # readers ignore the torn tail
    assert repair_results(path) == len(b'{"key": "abc", "model": "ran')
    assert path.read_bytes() == good
    assert (tmp_path / "r.jsonl.quarantine").read_bytes() == b'{"key": "abc", "model": "ran\n'  # kept, not lost
    # a complete row missing only its newline is kept
    last = good.splitlines()[-1]
    path.write_bytes(good[: -len(last) - 1])
    with open(path, "ab") as fh:
        fh.write(last)
    assert repair_results(path) == 0 and path.read_bytes() == good
    # the resumed sweep appends cleanly after a torn tail
    path.write_bytes(good + b'{"key": "torn')
    new = run_sweep(small_sweep(seeds=[0, 1]), path, workers=1, progress=False)
    assert len(new) == 6
    keys = raw_keys(path)
    assert len(keys) == len(set(keys)) == 12


def test_corrupt_middle_line_is_an_error_for_readers(tmp_path):
    path = tmp_path / "r.jsonl"
    run_sweep(small_sweep(seeds=[0], k=[3]), path, workers=1, progress=False)
    first, second = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(first + b"not json\n" + second)
    with pytest.raises(ValueError, match=r"line 2 is not a results row .*r\.jsonl\.quarantine"):
        read_results(path)
    assert len(read_results(path, repair=True)) == 2
    assert path.read_bytes() == first + second


def test_progress_bar_shows_done_left_and_latest(tmp_path):
    stream = io.StringIO()
    run_sweep(small_sweep(seeds=[0], k=[3]), tmp_path / "r.jsonl", workers=1, stream=stream)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("[") and "1/2 done, 1 left" in lines[0] and "random-table k=3 saturate: Q=" in lines[0]
    assert "2/2 done, 0 left" in lines[-1]
    bar = ProgressBar(4, stream=io.StringIO())
    assert "0/4 done, 4 left" in bar.line()


def test_sigkill_halfway_then_rerun_gives_every_row_once(tmp_path):
    results = tmp_path / "r.jsonl"
    args = [
        sys.executable, "-m", "milpgrasp", "bench", "--models", "random-table", "--k", "2:13",
        "--seeds", "0:7", "--methods", "saturate,random", "--candidates", "40", "--resolution", "3",
        "--workers", "2", "--results", str(results),
    ]  # fmt: skip
    expected = {r.key for r in Sweep(["random-table"], "2:13", ["saturate", "random"], seeds="0:7", candidates=40, resolution=3).runs()}
    assert len(expected) == 192
    proc = subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            if results.exists() and results.read_bytes().count(b"\n") >= 8:
                break
            if proc.poll() is not None:
                pytest.fail("the sweep finished before it could be killed")
            time.sleep(0.005)
        os.killpg(proc.pid, signal.SIGKILL)  # the whole group: parent and its workers
    finally:
        proc.wait(10)
    done_at_kill = results.read_bytes().count(b"\n")
    assert 8 <= done_at_kill < len(expected)
    rerun = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert "runs already in" in rerun.stderr
    keys = raw_keys(results)
    counts = collections.Counter(keys)
    assert set(counts) == expected
    assert max(counts.values()) == 1


# -- Dask -------------------------------------------------------------------------------
def test_dask_cluster_gives_the_same_rows_as_local(tmp_path):
    distributed = pytest.importorskip("distributed")
    sweep = small_sweep()
    local = {r["key"]: r for r in run_sweep(sweep, tmp_path / "local.jsonl", workers=1, progress=False)}
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None, silence_logs=40
    ) as cluster:
        remote = run_sweep(sweep, tmp_path / "dask.jsonl", scheduler=cluster.scheduler_address, progress=False)
        with distributed.Client(cluster, set_as_default=False) as client:
            again = run_sweep(small_sweep(k=[6]), tmp_path / "dask.jsonl", scheduler=client, progress=False)
    remote = {r["key"]: r for r in remote}
    assert remote.keys() == local.keys()
    for key, row in local.items():
        for field in ("selected", "quality", "margin", "status", "model", "k", "method", "seed"):
            assert remote[key][field] == row[field], field
    assert len(again) == 4
    keys = raw_keys(tmp_path / "dask.jsonl")
    assert len(keys) == len(set(keys)) == 16


def test_missing_distributed_says_what_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ImportError, match=r"pip install milpgrasp\[dask\]"):
        run_sweep(small_sweep(), tmp_path / "r.jsonl", scheduler="tcp://127.0.0.1:1", progress=False)


@pytest.mark.parametrize("threads, raced", [(1, False), (2, True)])
def test_run_one_races_bnb_only_with_two_threads(threads, raced):
    """A sweep run's CPU budget is `threads`: bnb's raced search is a second process."""
    (spec,) = small_sweep(methods=["bnb"], options={"race_delay": 0.0, "engine": "lp"}).runs()[:1]
    row = run_one(spec.settings(), threads=threads)
    assert row["status"] == "optimal"
    assert ("raced a branching='row' search" in row["message"]) is raced


# -- the results file's lock, foreign files, interrupted rows -----------------------------
def test_a_locked_results_file_is_refused_or_waited_for(tmp_path):
    import threading

    from milpgrasp.sweeps import ResultsFileLocked
    from milpgrasp.sweeps.lock import ResultsLock

    path = tmp_path / "r.jsonl"
    with ResultsLock(path):
        with pytest.raises(ResultsFileLocked, match=rf"r\.jsonl' is in use by another sweep \(pid {os.getpid()} on .*--wait"):
            run_sweep(small_sweep(), path, workers=1, progress=False)
    assert not path.exists() and not (tmp_path / "r.jsonl.lock").exists()
    lock = ResultsLock(path).acquire()
    threading.Timer(0.5, lock.release).start()
    stream = io.StringIO()
    start = time.monotonic()
    rows = run_sweep(small_sweep(), path, workers=1, progress=False, wait=True, stream=stream)
    assert time.monotonic() - start >= 0.4 and len(rows) == 12
    assert stream.getvalue().startswith(f"waiting for the sweep that holds {path} (pid {os.getpid()}")


def test_a_foreign_file_is_refused_untouched(tmp_path):
    from milpgrasp.sweeps import NotAResultsFile

    path = tmp_path / "notes.txt"
    path.write_bytes(b"shopping: 3 grippers\n")
    with pytest.raises(NotAResultsFile, match="is not a milpgrasp results file"):
        run_sweep(small_sweep(), path, workers=1, progress=False)
    with pytest.raises(NotAResultsFile):
        repair_results(path)
    assert path.read_bytes() == b"shopping: 3 grippers\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_interrupted_rows_of_older_versions_are_run_again(tmp_path):
    from milpgrasp.sweeps.results import pending_runs

    path = tmp_path / "r.jsonl"
    run_sweep(small_sweep(), path, workers=1, progress=False)
    rows = [json.loads(line) for line in path.read_bytes().splitlines()]
    rows[4]["status"] = "interrupted"
    path.write_text("".join(json.dumps(row) + "\n" for row in rows))
    assert [spec.key for spec in pending_runs(small_sweep(), path)] == [rows[4]["key"]]
    (again,) = run_sweep(small_sweep(), path, workers=1, progress=False)
    assert again["key"] == rows[4]["key"] and again["status"] == "heuristic"


def test_ctrl_c_during_a_write_waits_for_the_end_of_the_row():
    from milpgrasp.sweeps.executors import _Interrupts

    done = []
    with _Interrupts() as interrupts:
        with pytest.raises(KeyboardInterrupt):
            with interrupts.hold():
                signal.raise_signal(signal.SIGINT)
                done.append("the row")
    assert done == ["the row"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
