"""`milpgrasp select`: summary, JSON round trip, plot, every registered method, errors without tracebacks."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import milpgrasp as mg
from milpgrasp import methods
from milpgrasp.oracle import true_quality
from milpgrasp.cli import main
from milpgrasp import problem_from_model
from milpgrasp.commands.select import DEFAULT_MODEL

SMALL = ["--candidates", "30", "--k", "6"]


def rebuild(settings):
    """The problem the settings recorded by ``--json`` describe, built from them alone."""
    names = ("k", "metric", "friction", "mu", "edges", "torsional_mu", "gravity", "resolution", "scheme", "seed", "repair")
    return problem_from_model(settings["model"], n_candidates=settings["candidates"], **{n: settings[n] for n in names})


def _run(capsys, *argv):
    rc = main(["select", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _rule(out):
    """The exit status the summary calls for: 1 when the set is not force closure, else 0."""
    (quality,) = [line for line in out.splitlines() if line.startswith("quality ")]
    return 1 if "not force closure" in quality else 0


def test_no_arguments_runs_on_a_bundled_model(capsys):
    rc, out, err = _run(capsys)
    assert rc == _rule(out), err
    assert out.startswith(f"object    {DEFAULT_MODEL} (watertight mesh, 5120 faces), 100 candidates")
    for label in ("problem   qinf, k=11, 2916 directions", "method    saturate+polish", "quality ", "bound ",
                  "gap ", "grid value ", "(exact)", "objective true", "time ", "selected "):
        assert label in out
    assert len(re.search(r"selected  (.*)", out).group(1).split()) == 11


def test_json_round_trip_reevaluates_to_the_printed_quality(capsys, tmp_path):
    path = tmp_path / "sel.json"
    rc, out, err = _run(capsys, "shark", "--k", "9", "--gravity", "1.5", "--friction", "coulomb", "--mu", "0.3",
                        "--seed", "4", "--json", str(path))
    assert rc == _rule(out), err
    doc = json.loads(path.read_text())
    # a cone: the true quality is a certified bracket, printed as such
    lower, upper = (float(v) for v in re.search(r"quality   in \[(\S+), (\S+)\]", out).groups())
    assert doc["quality_bracket"] == pytest.approx([lower, upper], rel=1e-3)
    assert doc["quality"] == doc["quality_bracket"][0] and doc["quality_exact"] is False
    # rebuild the problem from the recorded settings alone and re-evaluate the recorded set
    settings = doc["settings"]
    problem = rebuild(settings)
    contacts = problem.geometry.contacts
    assert problem.margin(doc["selected"]) == doc["grid_margin"]
    # both brackets contain the true margin, whatever effort each got (the report's is a time
    # budget, so under load it may be wider): they intersect, and the upper ends agree on the grid
    truth = true_quality(problem, doc["selected"], time_limit=3.0)
    recorded = mg.SelectionResult.from_dict(doc["result"])
    assert truth.lower - 1e-9 <= recorded.margin_upper and recorded.margin <= truth.upper + 1e-9
    assert np.isfinite(recorded.margin) and recorded.margin <= recorded.margin_upper <= doc["grid_margin"] + 1e-9
    np.testing.assert_allclose(doc["points"], contacts.points[doc["selected"]])
    np.testing.assert_allclose(doc["normals"], contacts.normals[doc["selected"]])
    assert doc["face_ids"] == [int(f) for f in contacts.face_ids[doc["selected"]]]
    assert doc["object"]["name"] == "shark" and doc["object"]["watertight"] is True
    assert settings["gravity"] == 1.5 and settings["friction"] == "coulomb" and settings["k"] == 9
    assert doc["versions"]["milpgrasp"] and doc["versions"]["numpy"] == np.__version__
    assert doc["objective"] == "true"  # a cone: the true metric optimised by default, its value bracketed
    assert mg.SelectionResult.from_dict(doc["result"]).quality == doc["quality"]


def test_frictionless_json_has_the_exact_true_quality_and_a_plot(capsys, tmp_path):
    png, js = tmp_path / "fig.png", tmp_path / "sel.json"
    rc, out, err = _run(capsys, "vase", *SMALL, "--gravity", "0,0,-2", "--plot", str(png), "--json", str(js))
    assert rc == _rule(out), err
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    doc = json.loads(js.read_text())
    assert doc["settings"]["gravity"] == [0.0, 0.0, -2.0]
    assert doc["quality_exact"] is True and doc["objective"] == "true"
    assert doc["quality_bracket"] == [doc["quality"], doc["quality"]]
    problem = rebuild(doc["settings"])
    assert doc["quality"] == pytest.approx(true_quality(problem, doc["selected"]).quality, abs=1e-9)
    assert doc["grid_margin"] >= doc["margin"] - 1e-12
    assert "(exact)" in out


def test_quiet_quiets_stderr_only(capsys):
    rc, out, err = _run(capsys, "gun", *SMALL, "--k", "7", "--quiet")
    assert rc == 0 and err == ""
    assert out.startswith("object    gun") and "selected  " in out  # the summary is the result: -q keeps it


def test_quiet_keeps_the_warning_that_no_set_can_hold_the_object(capsys):
    rc, out, err = _run(capsys, "gun", *SMALL, "--quiet")  # k = 6 frictionless in 6-D
    assert rc == 1  # solved, but the set cannot hold the object
    assert "not force closure" in out
    assert "force closure needs at least 7" in err and "cannot hold the object" in err


def _run_fd(capfd, *argv):
    rc = main(["select", *argv])
    out, err = capfd.readouterr()
    return rc, out, err


@pytest.mark.parametrize("method", methods())
def test_every_registered_method_runs(capfd, method):
    # --json -: stdout (file descriptor 1 included, where HiGHS's C++ code writes) is the JSON only
    metric = "q1" if method == "cover" else "qinf"
    rc, out, err = _run_fd(capfd, "brain", "--candidates", "12", "--k", "4", "--resolution", "2", "--metric", metric,
                           "--method", method, "--time-limit", "20", "--json", "-")
    assert rc == 1, err  # k = 4 frictionless in 6-D: solved, never force closure
    doc = json.loads(out)
    assert doc["result"]["method"] == method and len(doc["selected"]) == 4
    problem = rebuild(doc["settings"])
    assert problem.margin(doc["selected"]) == pytest.approx(doc["grid_margin"], abs=1e-12)
    # k = 4 frictionless in 6-D: never force closure, and said so before and after solving
    assert doc["force_closure"] is False and doc["quality"] == 0.0
    assert "force closure needs at least 7" in err and "not force closure" in err


def test_exact_methods_agree_with_brute_force(capsys, tmp_path):
    values = {}
    for method in ("brute", "milp", "bnb"):
        path = tmp_path / f"{method}.json"
        rc, out, err = _run(capsys, "airplane", "--candidates", "12", "--k", "7", "--resolution", "2", "--method",
                            method, "--json", str(path))
        assert rc == _rule(out), err
        assert (rc == 1) == (json.loads(path.read_text())["force_closure"] is False)
        values[method] = json.loads(path.read_text())["margin"]
    assert values["milp"] == pytest.approx(values["brute"], abs=1e-6)
    assert values["bnb"] == pytest.approx(values["brute"], abs=1e-6)


def test_open_mesh_warns_on_one_line_and_runs(capsys, tmp_path):
    path = tmp_path / "open.obj"
    # an open box (no top): not watertight
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                    "f 1 4 3 2\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n")
    rc, out, err = _run(capsys, str(path), "--candidates", "10", "--k", "5", "--resolution", "2")
    assert rc == 1  # k = 5 frictionless: solved, and no set holds the object
    lines = err.strip().splitlines()
    assert lines[0].startswith("milpgrasp select: warning: mesh 'open' is not watertight")
    # one line per warning; the others say that no 5 frictionless contacts hold it
    assert all(line.startswith("milpgrasp select: warning: ") for line in lines) and len(lines) <= 3
    assert "open mesh, 10 faces" in out


def _garbage(tmp_path):
    p = tmp_path / "garbage.stl"
    p.write_bytes(bytes(range(256)) * 2)
    return p


def _empty(tmp_path):
    p = tmp_path / "empty.obj"
    p.write_bytes(b"")
    return p


def _nan(tmp_path):
    p = tmp_path / "nan.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 nan 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    return p


def _sliver(tmp_path):
    p = tmp_path / "sliver.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\nf 1 2 2\n")
    return p


@pytest.mark.parametrize(
    "make, extra, match",
    [
        (lambda t: t / "missing.ply", [], r"error: MODEL '.*missing\.ply': no such mesh file"),
        (None, ["nosuchmodel"], r"not a bundled model name \(bundled models: airplane, brain"),
        (_empty, [], r"is empty; expected a OBJ mesh"),
        (_garbage, [], r"garbage\.stl' (is not a readable STL mesh|does not look like a mesh file)"),
        (lambda t: t, [], "is a directory; expected a mesh file"),
        (_nan, [], "vertices with NaN or infinite coordinates"),
        (_sliver, [], r"has 1 zero-area faces \(of 5\)"),
        (None, ["brain", "--k", "0"], "`-k/--k` must be >= 1"),
        (None, ["brain", "--k", "101"], r"`-k/--k` must be <= the number of candidate contacts \(100\), got 101"),
        (None, ["brain", "--candidates", "6000"], r"`--candidates` must be <= the number of faces of 'brain' \(5120\)"),
        (None, ["brain", "--friction", "coulomb", "--mu", "-0.5"], "`--mu` must be >= 0"),
        (None, ["brain", "--resolution", "12"], r"`--resolution` 12 is too large: .* needs about .* GB .* above the limit of .*; use a smaller `--resolution` or fewer `--candidates`$"),
        (None, ["brain", "--gravity", "-3"], "`--gravity` must be >= 0"),
        (None, ["brain", "--metric", "qinf", "--method", "cover", "--candidates", "12", "--k", "3"],
         "method 'cover' solves the 'q1' metric only"),
    ],
)
def test_bad_input_exits_2_with_one_line(capsys, tmp_path, make, extra, match):
    argv = ([str(make(tmp_path))] if make is not None else []) + extra
    rc, out, err = _run(capsys, *argv)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("milpgrasp select: error: ")
    assert re.search(match, lines[0]), lines[0]
    assert "Traceback" not in err


def test_argparse_rejects_unknown_choices(capsys):
    with pytest.raises(SystemExit) as info:
        main(["select", "--friction", "glue"])
    assert info.value.code == 2
    assert "invalid choice: 'glue'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["select", "--gravity", "1,2,3,4"])
    assert "expected a magnitude G or a vector X,Y,Z" in capsys.readouterr().err


def _console_script():
    here = Path(sys.executable).parent / "milpgrasp"
    return str(here) if here.exists() else shutil.which("milpgrasp")


def test_console_script_subprocess(tmp_path):
    script = _console_script()
    assert script, "the milpgrasp console script is not installed"
    js = tmp_path / "out.json"
    ok = subprocess.run([script, "select", "vase", "--k", "7", "--candidates", "40", "--json", str(js)],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert "object    vase" in ok.stdout and json.loads(js.read_text())["settings"]["k"] == 7
    bad = subprocess.run([script, "select", str(tmp_path / "nope.obj")], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "no such mesh file" in bad.stderr and "Traceback" not in bad.stderr


# -- output channels, help, flags, Ctrl-C (issue 18) ---------------------------------------


def test_help_is_plain_text_with_examples(capsys):
    for command in ("select", "tow", "bench", "plot"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        assert "examples:\n  milpgrasp " + command in text, command
        assert not re.search(r":(func|meth|class|mod):|``", text), command
        assert "-v, --verbose" in text and "-q, --quiet" in text


def test_short_k(capsys):
    rc, out, err = _run(capsys, "vase", "--candidates", "30", "-k", "8")
    assert rc == _rule(out), err
    assert "k=8," in out and len(re.search(r"selected  (.*)", out).group(1).split()) == 8


def test_json_dash_writes_the_document_to_stdout(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = _run(capsys, "vase", "--candidates", "30", "-k", "8", "--json", "-")
    assert rc == 0, err
    doc = json.loads(out)  # stdout is the JSON and nothing else
    assert len(doc["selected"]) == 8
    assert not (tmp_path / "-").exists()
    assert err.startswith("object    vase")  # the summary moved to stderr


def test_verbose_keeps_stdout_for_the_summary(capsys):
    rc, out, err = _run(capsys, "vase", "--candidates", "30", "-k", "8", "-vv")
    assert rc == _rule(out), err
    assert [line[:10].rstrip() for line in out.splitlines()] == [
        "object", "problem", "method", "quality", "margin", "time", "selected"]


def test_quiet_keeps_the_not_watertight_warning(capsys, tmp_path):
    path = tmp_path / "open.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                    "f 1 4 3 2\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n")
    rc, out, err = _run(capsys, str(path), "--candidates", "10", "-k", "7", "--resolution", "2", "-q")
    assert rc == _rule(out) and out.startswith("object    open")
    assert "milpgrasp select: warning: mesh 'open' is not watertight" in err


@pytest.mark.parametrize(
    "extra, match",
    [
        (["brain", "--method", "brute", "-k", "8"],
         r"more than its limit of \d+; use a smaller `-k` or `--candidates`, or `--method milp`$"),
        (["brain", "--resolution", "12"], r"^milpgrasp select: error: `--resolution` 12 is too large: "),
        (["brain", "--friction", "pyramid", "--edges", "2"], r"`--edges`"),
    ],
)
def test_errors_name_the_flag_typed(capsys, extra, match):
    rc, out, err = _run(capsys, *extra)
    assert rc == 2
    assert re.search(match, err.strip()), err
    assert not re.search(r"`(max_subsets|max_table_bytes|source|n_candidates)`", err)


def test_duplicate_faces_are_refused_with_the_flag_to_use(capsys, tmp_path):
    import trimesh

    box = trimesh.creation.box()
    path = tmp_path / "dup.ply"
    trimesh.Trimesh(box.vertices, np.vstack([box.faces, box.faces[:4]]), process=False).export(path)
    rc, out, err = _run(capsys, str(path), "--candidates", "10", "-k", "7", "--resolution", "2")
    assert rc == 2 and "has 4 duplicate faces (of 16)" in err and "(or pass `--repair` to drop the copies)" in err
    rc, out, err = _run(capsys, str(path), "--candidates", "10", "-k", "7", "--resolution", "2", "--repair")
    assert rc == _rule(out), err
    assert "(watertight mesh, 12 faces)" in out


def test_misnamed_ply_loads(capsys, tmp_path):
    import trimesh

    path = tmp_path / "part.stl"
    path.write_bytes(trimesh.exchange.ply.export_ply(trimesh.creation.icosphere(subdivisions=2)))
    rc, out, err = _run(capsys, str(path), "--candidates", "30", "-k", "7", "--resolution", "2")
    assert rc == _rule(out), err
    assert "part (watertight mesh, 320 faces)" in out


def _plate(path, strips=20):
    """A 4 x 4 x 0.2 plate as CAD exports it: two triangles per face, the rim cut into strips."""
    import trimesh

    corners = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])
    heights = np.linspace(0.0, 0.2, strips + 1)
    vertices = np.array([[x, y, z] for z in heights for x, y in corners])
    faces = [[0, 2, 1], [0, 3, 2], [4 * strips, 4 * strips + 1, 4 * strips + 2], [4 * strips, 4 * strips + 2, 4 * strips + 3]]
    for j in range(strips):
        for c in range(4):
            a, b = 4 * j + c, 4 * j + (c + 1) % 4
            faces += [[a, b, b + 4], [a, b + 4, a + 4]]
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    trimesh.repair.fix_normals(mesh)
    mesh.export(path)
    return path


def test_cad_mesh_suggests_scheme_surface(capsys, tmp_path):
    from milpgrasp.contacts import face_area_concentration

    path = _plate(tmp_path / "plate.stl")
    assert face_area_concentration(mg.load_object(path)) > 0.9  # the 4 large triangles hold about 91% of the area
    rc, out, err = _run(capsys, str(path), "--candidates", "40", "-k", "7", "--resolution", "2")
    assert rc == _rule(out), err
    (hint,) = [line for line in err.splitlines() if "--scheme surface" in line]
    assert re.match(r"milpgrasp select: warning: 9\d% of the surface is on the largest tenth of the faces", hint)
    rc, out, err = _run(capsys, str(path), "--candidates", "40", "-k", "7", "--resolution", "2", "--scheme", "surface")
    assert rc == _rule(out) and "--scheme surface" not in err
    rc, out, err = _run(capsys, "brain", "--candidates", "40", "-k", "7", "--resolution", "2")
    assert rc == _rule(out) and "--scheme surface" not in err  # a scanned mesh: faces of similar size


def test_ctrl_c_writes_the_result_and_exits_130(tmp_path):
    import os
    import signal

    js, png = tmp_path / "int.json", tmp_path / "int.png"
    env = dict(os.environ, PYTHONPATH=str(Path(mg.__file__).resolve().parents[1]))
    proc = subprocess.Popen(
        [sys.executable, "-m", "milpgrasp", "select", "brain", "-k", "7", "--method", "bnb", "--time-limit", "60",
         "-v", "--json", str(js), "--plot", str(png)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )
    try:
        seen = 0
        for line in proc.stderr:
            seen += "bnb: nodes" in line or "dsearch:" in line  # engine "auto" may take the direction search
            if seen == 2:  # the search is under way
                proc.send_signal(signal.SIGINT)
                break
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert seen == 2
    assert proc.returncode == 130, err
    assert "status interrupted" in out and "interrupted" in err
    doc = json.loads(js.read_text())
    assert doc["status"] == "interrupted" and len(doc["selected"]) == 7
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_tow_refuses_a_load_its_disturbances_cannot_be_told_from_before_planning_any(capsys, tmp_path):
    """A load 1e12 times the expected disturbance: rounding swallows the disturbances (it failed with an
    unrelated "`points` ... all points coincide"); every load is checked before the first is planned, so
    `--load 1 1e12` prints no plan and writes no JSON before its exit 2."""
    from milpgrasp import towing

    with pytest.raises(ValueError, match=r"`load` 1e\+12 is too large against the expected disturbances"):
        towing.disturbance_wrenches(towing.load_wrench(1e12))
    assert towing.disturbance_wrenches(towing.load_wrench(1e8)).shape == (13, 6)
    js = tmp_path / "plan.json"
    assert main(["tow", "--load", "1", "1e12", "--json", str(js)]) == 2
    out, err = capsys.readouterr()
    assert not out and "`--load` 1e+12 is too large" in err and "--force-scale" in err and not js.exists()


def test_too_few_candidates_for_a_norm_are_said_in_the_commands_words(capsys):
    """One or three candidates span no wrench space: the error says to give more `--candidates`, not the
    library's `regularize=eps`, `disturbances` or normalize=False (which the command line has not)."""
    for args in (["-k", "1", "--candidates", "1", "--friction", "coulomb"], ["-k", "1", "--candidates", "3"]):
        rc, out, err = _run(capsys, "brain", *args)
        assert rc == 2 and not out, args
        assert "give more `--candidates`" in err and "regularize" not in err and "normalize=False" not in err, err


def test_tow_errors_name_its_flags(capsys):
    assert main(["tow", "--candidates", "3", "--directions", "1"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "milpgrasp tow: error: `-k/--vehicles` must be <= the number of `--candidates` (3), got 4"


def test_exact_methods_get_a_default_time_limit_on_the_command_line(capsys, tmp_path, monkeypatch):
    import milpgrasp.commands.select as select_cmd

    monkeypatch.setattr(select_cmd, "EXACT_TIME_LIMIT", 0.5)
    path = tmp_path / "c.json"
    rc, out, err = _run(capsys, "brain", "--candidates", "60", "-k", "7", "--metric", "q1", "--method", "cover",
                        "--json", str(path))
    assert rc == _rule(out), err
    doc = json.loads(path.read_text())
    assert doc["result"]["wall_time"] < 10.0
    assert doc["status"] in ("optimal", "time_limit") and doc["bound"] is not None
