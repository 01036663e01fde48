"""The command line's contract (issue 28): stdout is the result only, one set of numbers,
arguments checked before any solve, one exit-status rule, one vocabulary, SIGTERM as Ctrl-C."""

import argparse
import io
import json
import os
import re
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import milpgrasp as mg
from milpgrasp.cli import flag_message, main
from milpgrasp.commands import EXIT_RULE

ROOT = Path(mg.__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))
TINY = ["vase", "--candidates", "30", "-k", "8", "--resolution", "2"]


def _run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def _usage(capsys, *argv):
    """An argparse refusal: exit status 2 and the message."""
    with pytest.raises(SystemExit) as stop:
        main(list(argv))
    return stop.value.code, capsys.readouterr().err


# -- the exit-status rule ----------------------------------------------------------------------
@pytest.mark.parametrize("command", ["select", "tow", "bench", "plot"])
def test_every_help_states_the_one_exit_rule(capsys, command):
    with pytest.raises(SystemExit) as stop:
        main([command, "--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert EXIT_RULE.strip() in out
    for code in ("0 ", "1 ", "2 ", "130", "143"):
        assert re.search(rf"^  {code}", out, re.M), code


def test_docs_state_the_exit_rule():
    text = (ROOT / "docs" / "cli.md").read_text()
    for line in EXIT_RULE.strip().splitlines()[1:6]:
        assert " ".join(line.split()[1:4]) in " ".join(text.split()), line


# -- arguments and paths checked before any solve ----------------------------------------------
@pytest.mark.parametrize("command", ["select", "tow", "bench"])
@pytest.mark.parametrize("value", ["0", "-5", "nan"])
def test_time_limit_must_be_positive(capsys, command, value):
    code, err = _usage(capsys, command, f"--time-limit={value}")
    assert code == 2
    assert f"argument --time-limit: must be a positive number of seconds, got '{value}'" in err


@pytest.fixture
def no_solve(monkeypatch):
    """The command must refuse before loading the mesh (a refusal after it would have solved)."""
    import milpgrasp.commands.select as select_cmd

    def loaded(*args, **kwargs):
        raise AssertionError("the mesh was loaded: the arguments were not checked first")

    monkeypatch.setattr(select_cmd, "_load_object", loaded)


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--json", "nodir/x.json"], r"`--json` 'nodir/x.json': directory 'nodir' does not exist"),
        (["--plot", "nodir/x.png"], r"`--plot` 'nodir/x.png': directory 'nodir' does not exist"),
        (["--plot", "x.xyz"], r"`--plot` 'x.xyz' must end in .png, .pdf, .svg"),
        (["--json", "-", "--plot", "-"], r"`--json` and `--plot` cannot both be stdout"),
        (["--friction", "frictionless", "--mu", "0.3"], r"`--mu` does not apply to `--friction frictionless`"),
        (["--friction", "coulomb", "--edges", "5"], r"`--edges` does not apply to `--friction coulomb`"),
        (["--edges", "5", "--torsional-mu", "0.2"], r"--edges and --torsional-mu belong to different friction models"),
        (["--jobs", "0"], r"`--jobs` must be >= 1, got 0"),
    ],
)
def test_select_refuses_before_any_solve(capsys, tmp_path, monkeypatch, no_solve, extra, match):
    monkeypatch.chdir(tmp_path)
    rc, out, err = _run(capsys, "select", *extra)
    assert rc == 2 and out == ""
    assert re.search(match, err), err
    assert err.startswith("milpgrasp select: error: ") and err.count("\n") == 1


def test_other_commands_check_their_outputs_first(capsys, tmp_path):
    rc, out, err = _run(capsys, "tow", "--json", str(tmp_path / "nodir" / "p.json"))
    assert rc == 2 and "`--json`" in err and "does not exist" in err and out == ""
    rc, out, err = _run(capsys, "bench", "--models", "random-table", "--k", "3", "--methods", "saturate",
                        "--results", str(tmp_path / "nodir" / "r.jsonl"))
    assert rc == 2 and "`--results`" in err and "does not exist" in err
    rc, _, err = _run(capsys, "bench", "--models", "random-table", "--k", "3", "--methods", "saturate", "--results", "-")
    assert rc == 2 and "`--results` cannot be stdout" in err
    results = tmp_path / "r.jsonl"
    results.write_text("")
    (tmp_path / "file").write_text("")
    rc, _, err = _run(capsys, "plot", str(results), "--out", str(tmp_path / "file"))
    assert rc == 2 and "`--out`" in err and "is a file, not a directory" in err


def test_score_checks_its_output_and_its_centre_before_scoring(capsys, tmp_path, monkeypatch):
    """An unwritable or mistyped ``--out`` and ``--center`` beside ``--model`` are refused before any grasp
    is scored (an unwritable ``--out`` was found after 300 grasps, in Python's words; ``--center`` beside
    ``--model`` was ignored)."""
    import milpgrasp.scoring

    grasps = tmp_path / "g.npz"
    pts = np.random.default_rng(0).normal(size=(3, 4, 3))
    np.savez(grasps, points=pts, normals=pts)
    monkeypatch.setattr(milpgrasp.scoring, "score_grasps", lambda *a, **k: pytest.fail("scored"))
    for extra, match in ((["--center", "0,0,0", "--out", str(tmp_path / "nodir" / "s.json")], "does not exist"),
                         (["--center", "0,0,0", "--out", str(tmp_path / "s.txt")], "must end in .json, .csv"),
                         (["--center", "1,1,1", "--model", "brain"], "not both")):
        rc, out, err = _run(capsys, "score", str(grasps), *extra)
        assert rc == 2 and match in err and out == "" and len(err.strip().splitlines()) == 1


# -- one vocabulary, errors in the command line's words -----------------------------------------
def test_a_mistyped_option_or_choice_gets_a_suggestion(capsys):
    code, err = _usage(capsys, "select", "--candidats", "5")
    assert code == 2 and "unrecognized arguments: --candidats (did you mean --candidates?)" in err
    code, err = _usage(capsys, "select", "--method", "bbn")
    assert code == 2 and "invalid choice: 'bbn'" in err and "(did you mean bnb?)" in err
    code, err = _usage(capsys, "tow", "--rope", "pair", "--vehicels", "3")
    assert code == 2 and "(did you mean --vehicles?)" in err
    # another command's option is named as such (it was offered as "did you mean" itself)
    code, err = _usage(capsys, "select", "gun", "--min-separation", "0.5")
    assert code == 2 and "--min-separation 0.5 (--min-separation is an option of 'milpgrasp tow')" in err
    code, err = _usage(capsys, "select", "--vehicels", "3")
    assert code == 2 and "--vehicles" not in err  # (tow's --vehicles is not select's)


def test_library_hints_are_said_in_flags():
    from milpgrasp.commands.select import FLAGS

    text = flag_message("`n_candidates` must be <= the number of faces of 'box' (12) for scheme='faces', got 20 "
                        "(use scheme='surface' for more)", FLAGS)
    assert text == ("`--candidates` must be <= the number of faces of 'box' (12) for `--scheme faces`, got 20 "
                    "(use `--scheme surface` for more)")


def test_too_many_face_candidates_names_the_flag(capsys, tmp_path):
    import trimesh

    path = tmp_path / "box.ply"
    trimesh.creation.box().export(path)
    rc, out, err = _run(capsys, "select", str(path), "--candidates", "20", "-k", "7", "--resolution", "2")
    assert rc == 2 and "(use `--scheme surface` for more)" in err and "scheme=" not in err


def test_mu_alone_implies_coulomb_and_old_spellings_are_warned():
    from milpgrasp.commands.select import _friction_settings

    said = []

    def args(**given):
        base = dict(friction=None, mu=None, edges=None, torsional_mu=None)
        return argparse.Namespace(**{**base, **given})

    a = args(mu=0.3)
    _friction_settings(a, lambda m, always=False: said.append(m))
    assert (a.friction, a.mu, a.edges, a.torsional_mu) == ("coulomb", 0.3, 4, 0.1)
    a = args(edges=6)
    _friction_settings(a, said.append)
    assert (a.friction, a.mu, a.edges) == ("pyramid", 0.5, 6)
    a = args()
    _friction_settings(a, said.append)
    assert a.friction == "frictionless" and not said
    for old, new in (("none", "frictionless"), ("soft", "softfinger")):
        a = args(friction=old)
        _friction_settings(a, lambda m, always=False: said.append(m))
        assert a.friction == new and said.pop() == (
            f"`--friction` {old!r} is the old spelling of {new!r}; it is accepted in this release only")


def test_sweep_config_speaks_the_same_words():
    from milpgrasp.sweeps import Sweep

    with pytest.warns(FutureWarning, match=r"friction 'none' is the old spelling of 'frictionless'"):
        sweep = Sweep(["random-table"], [3], ["saturate"], frictions=["none"], candidates=8)
    assert sweep.frictions == ["frictionless"]
    with pytest.warns(FutureWarning, match=r"'soft' is the old spelling of 'softfinger'"):
        assert Sweep(["brain"], [3], ["saturate"], frictions="soft:0.5:0.1").frictions == ["softfinger:0.5:0.1"]
    with pytest.warns(FutureWarning, match=r"config key 'n_candidates' is spelt 'candidates'"):
        sweep = Sweep.from_config({"models": ["random-table"], "k": [3], "methods": ["saturate"], "n_candidates": 9})
    assert sweep.candidates == 9
    with pytest.raises(ValueError, match=r"unknown config key\(s\) metods; .*\(did you mean 'methods'\?\)"):
        Sweep.from_config({"models": ["random-table"], "k": [3], "methods": ["saturate"], "metods": []})
    with pytest.raises(ValueError, match=r"no method of the sweep accepts option `time_limt` \(did you mean 'time_limit'\?\)"):
        Sweep(["random-table"], [3], ["bnb"], options={"time_limt": 5})
    with pytest.raises(ValueError, match=r"`options.time_limit` must be a positive number of seconds, got 0"):
        Sweep(["random-table"], [3], ["bnb"], options={"time_limit": 0})


def test_jobs_keeps_each_method_to_its_cores():
    from milpgrasp.commands.select import _jobs_options
    from milpgrasp.solvers import method_options

    assert _jobs_options("bnb", 1, method_options("bnb")) == {"race": None}
    assert _jobs_options("dsearch", 1, method_options("dsearch")) == {"workers": 1}
    assert _jobs_options("milp", 3, method_options("milp")) == {"threads": 3}
    assert _jobs_options("saturate", 1, method_options("saturate")) == {}
    assert _jobs_options("bnb", None, method_options("bnb")) == {}


def test_jobs_one_keeps_the_friction_oracle_to_one_thread(capsys, monkeypatch):
    """``--jobs 1`` runs the solve of any method inside :class:`_threads.one_thread`, so the cell
    searches run their sides in turn, and nothing is left switched after; the switch is per thread
    (solves in other threads, e.g. a sweep's, keep their own); cvxpy's HiGHS is not reached, and says so."""
    import threading

    import milpgrasp.solvers as solvers
    from milpgrasp import _threads

    during, seen = [], []
    solve, each = solvers.solve, _threads.each
    monkeypatch.setattr(solvers, "solve", lambda *a, **kw: (during.append(_threads.in_turn()), solve(*a, **kw))[1])
    monkeypatch.setattr(_threads, "each", lambda items, func: (seen.append(_threads.in_turn()), each(items, func))[1])
    argv = ["select", "vase", "--candidates", "30", "-k", "4", "--friction", "coulomb", "--method", "saturate", "-q"]
    rc, out, err = _run(capsys, *argv, "--jobs", "1")
    assert rc == 0, err
    assert during == [True] and all(seen) and not _threads.in_turn()
    seen.clear()
    rc, out2, err = _run(capsys, *argv)
    drop_time = lambda text: [line for line in text.splitlines() if not line.startswith("time")]  # noqa: E731
    assert rc == 0 and during == [True, False] and not any(seen)
    assert drop_time(out2) == drop_time(out)  # the same result on two threads
    with pytest.raises(RuntimeError), _threads.one_thread():
        raise RuntimeError
    other = []
    with _threads.one_thread(), _threads.one_thread(False):
        thread = threading.Thread(target=lambda: other.append(_threads.in_turn()))
        thread.start()
        thread.join()
        assert _threads.in_turn()
    assert other == [False] and not _threads.in_turn()
    pytest.importorskip("cvxpy")
    rc, out, err = _run(capsys, "select", "vase", "--candidates", "20", "-k", "7", "--resolution", "2",
                       "--method", "cvxpy", "--jobs", "2")
    assert rc == 0 and "--jobs does not reach the HiGHS threads of method 'cvxpy'" in err


# -- stdout is the result only ----------------------------------------------------------------
def test_json_dash_is_stdout_for_tow_too(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = _run(capsys, "tow", "--vehicles", "3", "--load", "0.5", "--candidates", "20", "--json", "-")
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["vehicles"] == 3 and len(doc["plans"]) == 1
    assert not (tmp_path / "-").exists()
    assert err.startswith("load 0.5: 3 vehicles")  # the summary moved to stderr
    rc, out, err = _run(capsys, "tow", "--vehicles", "3", "--load", "0.5", "--candidates", "20", "-q")
    assert rc == 0 and err == "" and out.startswith("load 0.5: 3 vehicles")  # -q quiets stderr only


def test_c_level_writes_to_stdout_land_on_stderr():
    code = ("import os, sys\n"
            "from milpgrasp._logging import CommandStdout\n"
            "with CommandStdout():\n"
            "    os.write(1, b'from C\\n')\n"
            "    print('the result')\n"
            "print('after')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=ENV)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "the result\nafter\n" and proc.stderr == "from C\n"


def test_a_closed_pipe_ends_quietly():
    proc = subprocess.Popen(
        [sys.executable, "-m", "milpgrasp", "tow", "--vehicles", "3", "--load", "0.5", "2", "9", "--candidates", "20",
         "--json", "-"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV)
    proc.stdout.close()  # the reader has gone before the first byte (`| head -0`)
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert "Broken pipe" not in err and "Errno 32" not in err and "Traceback" not in err, err
    assert proc.returncode == 1  # the usual rule: load 9 cannot be lifted by 3 vehicles


_ENDING = r"""
import atexit, sys, threading, time
from pathlib import Path
out = Path(sys.argv[1])
atexit.register(lambda: print("exit handler ran", flush=True))
if sys.argv[2] == "thread":  # a thread the interpreter waits for: the ordinary shutdown
    threading.Thread(target=lambda: (time.sleep(0.3), (out / "late.txt").write_text("done"))).start()
from milpgrasp.cli import main
print("buffered, not flushed", end="")
sys.argv = ["milpgrasp", "select", "no-such-model", "-k", "2"]
sys.exit(main())  # as python -m milpgrasp does
"""


@pytest.mark.parametrize("thread", ["none", "thread"])
def test_the_command_line_ends_with_its_exit_handlers_run_and_everything_written(tmp_path, thread):
    proc = subprocess.run([sys.executable, "-c", _ENDING, str(tmp_path), thread], capture_output=True, text=True,
                          timeout=120, env=ENV)
    assert proc.returncode == 2  # the refusal's status, through the fast exit as through the ordinary one
    assert proc.stdout == "buffered, not flushedexit handler ran\n"
    assert "no such mesh file" in proc.stderr
    assert (tmp_path / "late.txt").exists() == (thread == "thread")


def test_pyomo_json_on_stdout_parses(capfd):
    # HiGHS warned about tiny coefficients on the console (stdout) while Pyomo loaded the rows
    pytest.importorskip("pyomo")
    rc = main(["select", "brain", "-k", "6", "--candidates", "20", "--resolution", "2", "--seed", "266", "--method",
               "pyomo", "--time-limit", "2", "--json", "-"])
    out, err = capfd.readouterr()
    assert rc == 1, err  # k = 6 frictionless in 6-D: never force closure
    assert json.loads(out)["method"] == "pyomo"
    assert "HighsSparseMatrix" not in out


def test_a_missing_extra_is_named(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)  # as if not installed
    rc, out, err = _run(capsys, "select", *TINY, "--method", "cvxpy")
    assert rc == 2 and out == ""
    assert 'method \'cvxpy\' needs the optional package cvxpy: pip install "milpgrasp[cvxpy]"' in err
    problem = mg.SelectionProblem.from_table(np.eye(4), 2)
    with pytest.raises(ImportError, match=r"milpgrasp\[cvxpy\]"):
        mg.solve(problem, "cvxpy")
    assert mg.solve(problem, "saturate").selected.size == 2  # the core runs without it


# -- one set of numbers -----------------------------------------------------------------------
def test_summary_json_and_title_agree(capsys, tmp_path, monkeypatch):
    from milpgrasp.plotting import quality_text, selection_title

    monkeypatch.chdir(tmp_path)
    rc, out, err = _run(capsys, "select", *TINY, "--method", "bnb", "--time-limit", "3", "-v", "--json", "r.json")
    assert rc == (1 if "not force closure" in out else 0), err
    doc = json.loads((tmp_path / "r.json").read_text())
    result = mg.SelectionResult.from_dict(doc)  # the document as written, not only its "result"
    assert result == mg.SelectionResult.from_dict(doc["result"])
    summary = dict(line.split(None, 1) for line in out.splitlines() if line.strip())
    assert summary["quality"].removesuffix(", not force closure") == quality_text(doc["quality_bracket"],
                                                                                   exact=doc["quality_exact"])
    assert f"quality {summary['quality']}" in selection_title(quality=doc["quality_bracket"],
                                                               exact=doc["quality_exact"])
    margin = re.match(r"(\S+)  grid value (\S+)  bound (\S+)  gap (\S+) \(bound - (margin|grid value) = (\S+)\)",
                      summary["margin"])
    assert margin, summary["margin"]
    assert float(margin.group(1)) == pytest.approx(doc["margin"], rel=1e-5)
    assert float(margin.group(3)) == pytest.approx(doc["bound"], rel=1e-5)
    assert float(margin.group(4)) == pytest.approx(doc["gap"], rel=1e-2, abs=1e-3)
    assert float(margin.group(6)) == pytest.approx(doc["gap_absolute"], rel=1e-2, abs=1e-3)
    assert margin.group(5).replace(" ", "_") == doc["gap_against"]
    # the last progress line (-v) says what the summary says
    (done,) = [line for line in err.splitlines() if line.startswith("milpgrasp select: bnb: done: ")]
    assert done.endswith(f"margin {margin.group(1)}  bound {margin.group(3)}  gap {summary['margin'].split('  gap ')[1]}")


def test_missing_values_are_none_in_the_summary_and_null_in_the_json(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = _run(capsys, "select", *TINY, "--json", "r.json")  # a heuristic: no bound
    assert rc == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["bound"] is None and doc["gap"] is None and doc["gap_absolute"] is None
    assert "bound none  gap none" in out and not re.search(r"\b(inf|nan|null)\b", out)


def test_an_exact_zero_is_zero_in_the_title_as_in_the_summary():
    from milpgrasp.plotting import quality_text, selection_title

    assert quality_text((0.0, 4.959e-16), exact=True) == "0 (exact)"
    assert selection_title(quality=(0.0, 4.959e-16), exact=True) == "quality 0 (exact)"
    assert quality_text((0.1, 0.2), exact=False) == "in [0.1, 0.2] (certified)"


# -- SIGTERM, handled as Ctrl-C ----------------------------------------------------------------
@pytest.mark.skipif(not hasattr(signal, "SIGTERM") or os.name != "posix", reason="POSIX signals")
def test_sigterm_writes_the_result_and_exits_143(tmp_path):
    js = tmp_path / "term.json"
    # (100 candidates: a proof of some 30 s; on the 30 of TINY the proof (1-2 s) could end between the
    # progress line and the signal, and the test failed about one run in three)
    proc = subprocess.Popen(
        [sys.executable, "-m", "milpgrasp", "select", "vase", "--candidates", "100", "-k", "8", "--resolution", "2",
         "--method", "bnb", "--time-limit", "60", "-v",
         "--json", str(js)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )
    try:
        seen = 0
        for line in proc.stderr:
            seen += "bnb: nodes" in line or "dsearch:" in line
            if seen == 1:  # the search is under way
                proc.send_signal(signal.SIGTERM)
                break
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert seen == 1
    assert proc.returncode == 143, err
    assert "status interrupted" in out and "selected  " in out and "terminated" not in out
    doc = json.loads(js.read_text())
    assert doc["status"] == "interrupted" and len(doc["selected"]) == 8


def test_term_as_interrupt_calls_the_sigint_handler_in_force():
    from milpgrasp._interrupt import SigintCatcher, TermAsInterrupt

    before = signal.getsignal(signal.SIGTERM)
    with TermAsInterrupt() as term, SigintCatcher() as catcher:
        signal.raise_signal(signal.SIGTERM)
    assert term.received and catcher.pressed
    with pytest.raises(KeyboardInterrupt), TermAsInterrupt():
        signal.raise_signal(signal.SIGTERM)  # Python's default SIGINT handler: KeyboardInterrupt
    assert signal.getsignal(signal.SIGTERM) == before


# -- sweeps: exit 1 when every run failed; the progress bar ------------------------------------
def test_bench_exits_1_when_every_run_failed(capsys, tmp_path):
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 3\n")  # a face on a vertex that does not exist
    rc, out, err = _run(capsys, "bench", "--models", str(bad), "--k", "3", "--methods", "saturate,random",
                        "--workers", "1", "--results", str(tmp_path / "r.jsonl"), "-q")
    assert rc == 1, err
    assert "2 runs written" in out and "(2 with status 'error')" in out
    assert "every run ended in status 'error'" in err


def test_progress_bar_shows_rate_and_eta():
    from milpgrasp.sweeps.progress import ProgressBar

    stream = io.StringIO()
    bar = ProgressBar(3, stream=stream)
    bar.update("latest")
    line = stream.getvalue()
    assert "1/3 done, 2 left" in line and "ETA " in line and "run/s" in line and line.rstrip().endswith("| latest")


# -- smaller items -----------------------------------------------------------------------------
def test_the_no_closure_warning_points_at_the_callers_line():
    geometry_problem = mg.problem_from_model("vase", k=4, n_candidates=12, resolution=2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mg.solve(geometry_problem, "saturate")
    from milpgrasp.solvers import QualityWarning

    (w,) = [w for w in caught if issubclass(w.category, QualityWarning)]
    assert w.filename == __file__


def test_plot_selection_draws_into_a_given_axes(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import trimesh

    from milpgrasp.plotting import plot_selection

    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(subdivisions=1).export(path)
    obj = mg.load_object(path)
    contacts = mg.sample_contacts(obj, 20, rng=0)
    fig = plt.figure()
    ax = fig.add_subplot(1, 2, 2, projection="3d")
    out = plot_selection(obj, contacts, [0, 3, 5], ax=ax, k=3, quality=(0.0, 1e-17), exact=True)
    assert out is fig and len(fig.axes) == 1 and "quality 0 (exact)" in ax.get_title()
    with pytest.raises(ValueError, match=r"`ax` must be .* a 3-D axes \(projection='3d'\) for a mesh; got a 2-D"):
        plot_selection(obj, contacts, [0], ax=fig.add_subplot(1, 2, 1))
    plt.close(fig)


def test_a_sweep_with_one_k_has_one_tick_and_separate_markers():
    import matplotlib

    matplotlib.use("Agg")
    from milpgrasp.figures import figure_quality, figure_time

    base = {"model": "m", "metric": "qinf", "status": "heuristic", "candidates": 9, "k": 7, "options": {}}
    rows = [{**base, "method": m, "seed": s, "quality": 0.5, "wall_time": 0.1} for m in ("saturate", "random")
            for s in (0, 1)]
    for figure in (figure_quality, figure_time):
        ax = figure(rows).axes[0]
        assert list(ax.get_xticks()) == [7]
        xs = {ln.get_label(): float(np.ravel(ln.get_xdata())[0]) for ln in ax.lines if ln.get_label() in ("saturate", "random")}
        assert len(xs) == 2 and xs["saturate"] != xs["random"] and all(abs(x - 7) < 0.5 for x in xs.values())
