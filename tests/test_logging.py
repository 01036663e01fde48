"""The milpgrasp logger: silent by default, progress at INFO, the CLI's -v/-q on stderr."""

import io
import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import milpgrasp as mg
from milpgrasp import _logging
from bank import random_table


def test_package_logger_has_a_null_handler_and_modules_log_below_it():
    logger = logging.getLogger("milpgrasp")
    assert any(isinstance(h, logging.NullHandler) for h in logger.handlers)
    assert _logging.get_logger("milpgrasp.solvers.bnb.search").parent.name.startswith("milpgrasp")
    assert _logging.get_logger("figures").name == "milpgrasp.figures"


def test_a_library_user_sees_nothing_by_default():
    # a fresh interpreter, no logging configured: a solve and a record on a module logger print nothing
    # (without the NullHandler, logging's last-resort handler would write the warning to stderr)
    code = ("import logging, milpgrasp as mg, sys; sys.path.insert(0, 'tests'); from bank import random_table; "
            "mg.solve(random_table(0, n_candidates=12, k=4), 'bnb'); "
            "logging.getLogger('milpgrasp.objects').warning('hidden')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=Path(__file__).resolve().parents[1],
                          env={"PYTHONPATH": str(Path(mg.__file__).resolve().parents[1]), "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "" and proc.stderr == ""


def test_bnb_progress_is_logged_at_info_and_never_printed(capsys, caplog):
    problem = random_table(1, n_directions=60, n_candidates=16, k=5)
    with caplog.at_level(logging.INFO, logger="milpgrasp"):
        result = mg.solve(problem, "bnb", verbose=True, race=None, engine="lp")  # the LP search prints these
    assert result.status.value == "optimal"
    out, err = capsys.readouterr()
    assert out == ""
    lines = [r for r in caplog.records if r.name == "milpgrasp.solvers.bnb.search"]
    assert lines and all(r.levelno == logging.INFO and r.getMessage().startswith("bnb: nodes") for r in lines)


def test_verbose_without_logging_configured_shows_progress_on_stderr(capsys):
    logger = logging.getLogger("milpgrasp")
    assert not [h for h in logger.handlers if not isinstance(h, logging.NullHandler)]
    _logging.progress(_logging.get_logger("milpgrasp.test"), "step 1", verbose=True)
    _logging.progress(_logging.get_logger("milpgrasp.test"), "step 2", verbose=False)
    out, err = capsys.readouterr()
    assert out == "" and err == "step 1\n"


def test_solver_log_callback_sends_highs_lines_to_debug(caplog):
    import highspy

    h = highspy.Highs()
    h.setOptionValue("output_flag", True)
    h.setOptionValue("log_to_console", False)
    h.setCallback(_logging.solver_log_callback(prefix="lp: "), None)
    h.startCallback(highspy.cb.HighsCallbackType.kCallbackLogging)
    h.addVars(2, np.zeros(2), np.ones(2))
    h.changeColsCost(2, np.array([0, 1], dtype=np.int32), np.array([-1.0, -1.0]))
    h.addRow(-highspy.kHighsInf, 1.5, 2, np.array([0, 1], dtype=np.int32), np.array([1.0, 1.0]))
    with caplog.at_level(logging.DEBUG, logger="milpgrasp"):
        h.run()
    lines = [r for r in caplog.records if r.name == "milpgrasp.solvers.highs"]
    assert lines and all(r.levelno == logging.DEBUG and r.getMessage().startswith("lp: ") for r in lines)
    assert any("2 cols" in r.getMessage() for r in lines)


@pytest.mark.parametrize(
    "verbose, quiet, shown",
    [
        (0, False, {"warning", "important"}),
        (1, False, {"info", "warning", "important"}),
        (2, False, {"debug", "info", "warning", "important"}),
        (0, True, {"important"}),
    ],
)
def test_cli_levels(verbose, quiet, shown):
    stream = io.StringIO()
    handler = _logging.configure_cli(verbose, quiet, command="select", stream=stream)
    try:
        log = _logging.get_logger("milpgrasp.commands.select")
        log.debug("debug")
        log.info("info")
        log.warning("warning")
        log.warning("important", extra={"important": True})
    finally:
        _logging.unconfigure_cli(handler)
    lines = stream.getvalue().splitlines()
    assert {line.rsplit(" ", 1)[-1] for line in lines} == shown
    assert all(line.startswith("milpgrasp select: ") for line in lines)
    assert any(line.endswith("warning: important") for line in lines)
    assert handler not in logging.getLogger("milpgrasp").handlers


def test_quiet_cli_keeps_the_k_le_dim_warning(capsys):
    from milpgrasp.cli import main

    rc = main(["select", "gun", "--candidates", "30", "-k", "6", "-q"])
    out, err = capsys.readouterr()
    assert rc == 1  # solved, and no 6 frictionless contacts hold the object
    assert out.startswith("object    gun")  # -q quiets stderr only: the summary stays
    assert "force closure needs at least 7" in err


def test_sweep_progress_lines_go_to_the_logger_off_a_terminal(caplog):
    from milpgrasp.sweeps.progress import ProgressBar

    stream = io.StringIO()  # not a terminal: one line per update
    bar = ProgressBar(3, stream=stream)
    bar.update("first")
    assert stream.getvalue().startswith("[") and "1/3 done" in stream.getvalue()
    with caplog.at_level(logging.INFO, logger="milpgrasp"):
        before = stream.getvalue()
        bar.update("second")
    assert stream.getvalue() == before
    (record,) = [r for r in caplog.records if r.name == "milpgrasp.sweeps"]
    assert "2/3 done" in record.getMessage() and record.getMessage().endswith("| second")


# -- solver logs: on the DEBUG logger, never on stdout (issue 18) ---------------------------
SOLVER_LOG_CASES = [("milp", "qinf"), ("milp", "q1"), ("cover", "q1"), ("cvxpy", "qinf"), ("pyomo", "qinf")]


def _small(metric):
    return random_table(3, n_directions=120, n_candidates=14, k=4, metric=metric)


@pytest.mark.parametrize("method, metric", SOLVER_LOG_CASES)
def test_solver_logs_are_debug_records_and_never_reach_stdout(method, metric, capfd, caplog):
    from milpgrasp.solvers import solve

    capfd.readouterr()
    with caplog.at_level(logging.DEBUG, logger="milpgrasp"):
        result = solve(_small(metric), method)
    out, err = capfd.readouterr()  # file descriptors 1 and 2: HiGHS's C-level output included
    assert result.status.value == "optimal", result.message
    assert out == "" and err == ""
    lines = [r for r in caplog.records if r.name == "milpgrasp.solvers.highs"]
    assert lines and all(r.levelno == logging.DEBUG for r in lines)
    text = "\n".join(r.getMessage() for r in lines)
    assert "MIP has" in text and "Presolv" in text, text[:500]  # (HiGHS's banner comes once a process)
    if method == "cover":
        assert all(r.getMessage().startswith("cover level ") for r in lines)


@pytest.mark.parametrize("method, metric", SOLVER_LOG_CASES)
def test_solver_logs_are_off_at_the_default_level(method, metric, capfd, caplog):
    from milpgrasp.solvers import solve

    capfd.readouterr()
    with caplog.at_level(logging.WARNING, logger="milpgrasp"):
        solve(_small(metric), method)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert not [r for r in caplog.records if r.name.startswith("milpgrasp.solvers.highs")]


def test_verbose_without_logging_shows_the_highs_log_on_stderr_only(capfd):
    from milpgrasp.solvers import solve

    logger = logging.getLogger("milpgrasp")
    assert not [h for h in logger.handlers if not isinstance(h, logging.NullHandler)]
    capfd.readouterr()
    solve(_small("qinf"), "milp", verbose=True)
    out, err = capfd.readouterr()
    assert out == ""
    assert "MIP has" in err and "Presolv" in err


def test_cvxpy_compilation_log_goes_to_the_logger_not_to_stderr(capfd, caplog):
    from milpgrasp.solvers import solve

    capfd.readouterr()
    with caplog.at_level(logging.DEBUG, logger="milpgrasp"):
        solve(_small("qinf"), "cvxpy")
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    lines = [r.getMessage() for r in caplog.records if r.name == "milpgrasp.modeling.cvxpy"]
    assert "Compilation" in lines and any(line.startswith("Compiling problem") for line in lines), lines[:5]
    assert not logging.getLogger("__cvxpy__").filters  # the forwarding ends with the call


def test_bnb_node_lps_stay_quiet_at_debug(caplog):
    from milpgrasp.solvers import solve

    with caplog.at_level(logging.DEBUG, logger="milpgrasp"):
        solve(_small("qinf"), "bnb", race=None)
    assert not [r for r in caplog.records if r.name.startswith("milpgrasp.solvers.highs")]


def test_highs_lines_handed_over_in_pieces_are_joined():
    records = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append(record.getMessage())

    logger = logging.getLogger("milpgrasp.test.pieces")
    handler = Keep(level=logging.DEBUG)
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG)
    try:
        callback = _logging.solver_log_callback(logger, prefix="p: ")
        for piece in ("Presolving ", "model\n201 rows", ", 17 cols\n", "\n", "last"):
            callback(0, piece, None, None, None)
        assert records == ["p: Presolving model", "p: 201 rows, 17 cols"]
        callback.flush()
        assert records[-1] == "p: last"
    finally:
        logger.removeHandler(handler)
        logger.setLevel(logging.NOTSET)


@pytest.mark.parametrize("method", ["milp", "cover"])
def test_select_vv_shows_solver_logs_on_stderr_and_keeps_stdout_for_the_summary(method, capfd):
    from milpgrasp.cli import main

    capfd.readouterr()
    rc = main(["select", "vase", "--candidates", "20", "-k", "7", "--metric", "q1", "--method", method,
               "--time-limit", "4", "-vv"])
    out, err = capfd.readouterr()
    assert rc == (1 if "not force closure" in out else 0), err  # the set a time limit leaves may not hold
    assert [line[:10].rstrip() for line in out.splitlines()] == [
        "object", "problem", "method", "quality", "margin", "time", "selected"]
    assert "[milpgrasp.solvers.highs] " in err and "MIP has" in err
    if method == "cover":
        assert "cover: level" in err  # the level lines (progress, INFO)


def test_select_json_dash_with_solver_logs_keeps_stdout_for_the_json(capfd, tmp_path, monkeypatch):
    import json

    from milpgrasp.cli import main

    monkeypatch.chdir(tmp_path)
    capfd.readouterr()
    rc = main(["select", "vase", "--candidates", "20", "-k", "7", "--metric", "q1", "--method", "milp",
               "--time-limit", "4", "--json", "-", "-vv"])
    out, err = capfd.readouterr()
    doc = json.loads(out)  # stdout is the JSON and nothing else
    assert rc == (1 if doc["force_closure"] is False else 0), err
    assert len(doc["selected"]) == 7
    assert "[milpgrasp.solvers.highs] " in err and err.count("\n") > 20
