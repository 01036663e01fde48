"""Figures from sweep rows: the plotted values are the sweep's aggregates, PNGs are written."""

import statistics

import numpy as np
import pytest

from milpgrasp.sweeps import Sweep, read_results, run_sweep
from milpgrasp.cli import main
from milpgrasp.figures import figure_anytime, figure_gravity, figure_quality, figure_time, plot_results, select_rows


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    path = tmp_path_factory.mktemp("fig") / "r.jsonl"
    sweep = Sweep(
        ["random-table"],
        [3, 5, 7],
        ["saturate", "random", "uniform", "milp"],
        seeds=[0, 1],
        candidates=16,
        resolution=2,
        options={"time_limit": 10},
    )
    run_sweep(sweep, path, workers=1, progress=False)
    out = read_results(path)
    assert all(r["status"] != "error" for r in out)
    return out


def _line(ax, label):
    """The line of `label` (an exact method's label goes on with its proven count)."""
    (line,) = [ln for ln in ax.lines if ln.get_label() == label or ln.get_label().startswith(label + " (")]
    return line


def test_figure_quality_plots_the_mean_over_instances(rows):
    fig = figure_quality(rows)
    ax = fig.axes[0]
    for method in ("saturate", "random", "uniform", "milp"):
        line = _line(ax, method)
        ks = sorted({r["k"] for r in rows})
        want = [statistics.mean(r["quality"] for r in rows if r["method"] == method and r["k"] == k) for k in ks]
        np.testing.assert_allclose(line.get_xdata(), ks)
        np.testing.assert_allclose(line.get_ydata(), want, rtol=1e-12)
    assert "Q∞" in ax.get_ylabel() and "k" in ax.get_xlabel()
    # the exact method is never below a heuristic on any instance
    by = {(r["seed"], r["k"], r["method"]): r["quality"] for r in rows}
    assert all(by[(s, k, "milp")] >= by[(s, k, m)] - 1e-9 for (s, k, m) in by)


def test_figure_quality_plots_the_grid_value_on_request():
    base = {"model": "m", "method": "saturate", "metric": "qinf", "status": "heuristic", "candidates": 9, "wall_time": 0.1}
    rows = [
        {**base, "k": k, "seed": s, "quality": 0.1 * k + s, "grid_margin": 0.3 * k + 2 * s} for k in (3, 5) for s in (0, 1)
    ]
    grid = _line(figure_quality(rows, value="grid_margin").axes[0], "saturate")
    np.testing.assert_allclose(grid.get_ydata(), [0.9 + 1, 1.5 + 1], rtol=1e-12)
    assert "grid value" in grid.axes.get_ylabel()
    true = _line(figure_quality(rows).axes[0], "saturate")
    np.testing.assert_allclose(true.get_ydata(), [0.3 + 0.5, 0.5 + 0.5], rtol=1e-12)
    assert "true value" in true.axes.get_ylabel()
    with pytest.raises(ValueError, match="no 'grid_margin' values"):
        figure_quality([{k: v for k, v in r.items() if k != "grid_margin"} for r in rows], value="grid_margin")
    with pytest.raises(ValueError, match="`value` must be one of"):
        figure_quality(rows, value="margin")


def test_figure_time_is_log_scale_median(rows):
    fig = figure_time(rows)
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    assert "(s" in ax.get_ylabel()
    line = _line(ax, "milp")
    want = [statistics.median(r["wall_time"] for r in rows if r["method"] == "milp" and r["k"] == k) for k in (3, 5, 7)]
    np.testing.assert_allclose(line.get_ydata(), want, rtol=1e-12)


def test_figure_time_draws_every_exact_run_hollow_where_it_stopped_at_the_limit():
    base = {"metric": "qinf", "candidates": 9, "seed": 0, "options": {"time_limit": 5.0}, "quality": 0.5}
    rows = [{**base, "model": o, "k": k, "method": "bnb", "bound": 1.0,
             "status": "optimal" if o == "a" or k == 3 else "time_limit", "wall_time": 0.5 * k if o == "a" or k == 3 else 5.0}
            for o in ("a", "b") for k in (3, 5)]
    rows += [{**base, "model": o, "k": k, "method": "saturate", "bound": None, "status": "heuristic", "wall_time": 0.01}
             for o in ("a", "b") for k in (3, 5)]
    ax = figure_time(rows).axes[0]
    assert _line(ax, "bnb").get_label() == "bnb (3/4 proven)"
    assert _line(ax, "saturate").get_label() == "saturate"  # a heuristic: no count, no markers per run
    points = [c for c in ax.collections if c.get_offsets().shape[0] and c.get_offsets().shape[1] == 2
              and type(c).__name__ == "PathCollection"]
    filled = [c for c in points if len(c.get_facecolors())]
    hollow = [c for c in points if not len(c.get_facecolors())]
    assert sorted(y for c in filled for _, y in c.get_offsets()) == [1.5, 1.5, 2.5]
    assert [tuple(c.get_offsets()[:, 1]) for c in hollow] == [(5.0,)]  # b at k = 5: stopped, drawn at the limit


def test_figure_anytime_draws_incumbent_and_bound(rows):
    fig = figure_anytime(rows, methods=("milp",), n_panels=2)
    ax = fig.axes[0]
    labels = [ln.get_label() for ln in ax.lines]
    assert "milp incumbent" in labels and "milp bound" in labels
    assert ax.get_xscale() == "log"
    inc = _line(ax, "milp incumbent").get_ydata()
    bnd = _line(ax, "milp bound").get_ydata()
    finite = np.isfinite(bnd) & np.isfinite(inc)
    assert np.all(bnd[finite] >= inc[finite] - 1e-7)


def test_plot_results_writes_pngs(rows, tmp_path):
    written = plot_results(rows, tmp_path / "figs")
    assert set(written) == {"quality", "time", "anytime"}
    for path in written.values():
        data = path.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_plot_command(rows, tmp_path, capsys):
    import json

    path = tmp_path / "r.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["plot", str(path), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "fig2_quality.png").exists()
    assert main(["plot", str(tmp_path / "missing.jsonl")]) == 2
    assert "does not exist" in capsys.readouterr().err
    # a figure that fails (Figure 4's weights or model) leaves nothing: not even the figures before it
    for bad in (["--gravity-model", "brain", "--gravity", "nan"], ["--gravity-model", str(tmp_path / "no.ply")],
                ["--gravity", "0,3"]):
        assert main(["plot", str(path), "--out", str(tmp_path / "failed"), *bad]) == 2, bad
        err = capsys.readouterr().err
        assert "`--gravity" in err and not (tmp_path / "failed").exists(), (bad, err)


def test_figure_gravity_contacts_move_under_a_heavy_object():
    fig = figure_gravity("brain", gravity=(0.0, 3.0), k=12, candidates=100, resolution=2)
    titles = [ax.get_title() for ax in fig.axes]
    assert "no gravity" in titles[0] and "weight 3" in titles[1]
    (g0, r0, h0), (g3, r3, h3) = fig.gravity_info
    assert (g0, g3) == (0.0, 3.0)
    assert h3 < h0 - 0.1  # the paper's Figure 4: with weight, contacts go under the object
    assert r3.quality < r0.quality  # and the ball that must be covered is off-centre


def test_errors():
    with pytest.raises(ValueError, match="no successful runs"):
        figure_quality([])
    row = {"model": "m", "k": 3, "method": "saturate", "seed": 0, "quality": 1.0, "wall_time": 0.1, "status": "heuristic", "candidates": 9}
    with pytest.raises(ValueError, match="mix metrics"):
        figure_quality([{**row, "metric": "qinf"}, {**row, "metric": "q1"}])
    with pytest.raises(ValueError, match="anytime history"):
        figure_anytime([{**row, "metric": "qinf", "history": []}])
    assert select_rows([{**row, "status": "error", "quality": None}]) == []


def test_plot_results_takes_rows_with_only_the_keys_it_plots(tmp_path):
    """A hand-made row needs no ``seed`` (a KeyError traceback before); one without ``wall_time`` is refused
    by name."""
    row = {"key": "a", "model": "brain", "k": 5, "method": "saturate", "status": "heuristic", "quality": 0.1,
           "metric": "qinf"}
    written = plot_results([{**row, "wall_time": 0.1}, {**row, "key": "b", "k": 6, "wall_time": 0.2}], tmp_path / "f")
    assert set(written) == {"quality", "time"}
    with pytest.raises(ValueError, match="row 'a' has no number `wall_time`"):
        plot_results([row], tmp_path / "g")


def test_k_axes_have_integer_ticks(rows):
    for figure in (figure_quality, figure_time):
        ax = figure(rows).axes[0]
        ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
        assert ticks and all(float(t).is_integer() for t in ticks), ticks


def test_anytime_panels_carry_a_short_model_name(rows):
    from milpgrasp.figures import short_name

    assert short_name("/home/me/meshes/part-7.stl") == "part-7"
    assert short_name("brain") == "brain" and short_name("random-table") == "random-table"
    renamed = [dict(r, model="/very/long/absolute/path/to/widget.ply") for r in rows]
    fig = figure_anytime(renamed, methods=("milp",), n_panels=2)
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert titles and all(t.startswith("widget, k=") for t in titles), titles
    assert "/very/long" not in figure_quality(renamed).axes[0].get_title()


def test_plot_results_logs_paths_instead_of_printing(rows, tmp_path, capsys, caplog):
    import logging

    with caplog.at_level(logging.INFO, logger="milpgrasp"):
        written = plot_results(rows, tmp_path / "figs")
    assert capsys.readouterr().out == ""
    assert {f"wrote {p}" for p in written.values()} <= {r.getMessage() for r in caplog.records}


# -- pictures of a selection (milpgrasp.plotting) -----------------------------------------


def test_selection_title_is_built_from_its_pieces():
    from milpgrasp.plotting import selection_title

    title = selection_title("brain", method="bnb", status="interrupted", k=7, metric="qinf", quality=(0.38, 0.41),
                            exact=False, friction="coulomb", mu=0.4, gravity=3.0)
    assert title == "brain, k=7, Q∞, coulomb μ=0.4, gravity 3\nbnb (interrupted), quality in [0.38, 0.41] (certified)"
    exact = selection_title("vase", method="saturate", status="heuristic", k=9, metric="q1", quality=(0.25, 0.25),
                            exact=True, force_closure=False, friction="none")
    assert exact == "vase, k=9, Q1, frictionless\nsaturate (heuristic), quality 0.25 (exact), not force closure"
    assert selection_title(k=3) == "k=3"


def _cone_collections(fig):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    return [c for ax in fig.axes for c in ax.collections
            if isinstance(c, Poly3DCollection) and len(c.get_facecolor()) and c.get_facecolor()[0][0] == 1.0]


def test_friction_cones_are_drawn_at_the_chosen_contacts():
    import matplotlib.pyplot as plt

    from milpgrasp import load_object, planar_object, sample_contacts
    from milpgrasp.plotting import _cone_rays, _cone_surface, plot_selection

    obj = load_object("brain")
    contacts = sample_contacts(obj, 40, rng=0)
    chosen = [1, 5, 9, 20, 33]
    with_cones = plot_selection(obj, contacts, chosen, mu=0.5, friction="coulomb", method="bnb", status="optimal",
                                k=5, metric="qinf", quality=0.2, exact=True)
    assert _cone_collections(with_cones)
    assert with_cones._suptitle.get_text().startswith("brain, k=5, Q∞, coulomb μ=0.5\n")
    without = plot_selection(obj, contacts, chosen)
    assert not _cone_collections(without) and without._suptitle is None
    plt.close("all")
    # the cone's half-angle is atan(mu) about the normal, apex at the contact, opening outwards
    p, n = np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, -1.0])
    for tri in _cone_surface(p, n, 0.5, 2.0):
        np.testing.assert_array_equal(tri[0], p)
        for rim in tri[1:]:
            d = rim - p
            assert np.degrees(np.arccos(-d @ n / np.linalg.norm(d))) == pytest.approx(np.degrees(np.arctan(0.5)))
    for ray in _cone_rays(np.array([0.0, 1.0]), 0.3):
        assert np.arccos(ray @ np.array([0.0, -1.0])) == pytest.approx(np.arctan(0.3))
    square = planar_object([[0, 0], [1, 0], [1, 1], [0, 1]])
    fig = plot_selection(square, sample_contacts(square, 12, rng=0), [0, 3, 6, 9], mu=0.3)
    assert sum(line.get_color() == "tab:orange" for line in fig.axes[0].lines) == 8  # two rays per contact
    with pytest.raises(ValueError, match="`mu` must be a finite number >= 0"):
        plot_selection(square, sample_contacts(square, 12, rng=0), [0], mu=-1.0)
    plt.close("all")
