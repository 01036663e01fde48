"""Batch scoring of given grasps: exact Q1 against Qhull and the package's own oracle."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import milpgrasp as mg
from milpgrasp.contacts import tangent_frames
from milpgrasp.scoring import prepare_grasps, grasp_wrenches


def _random_grasps(m, k=4, seed=0, spread=0.3):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(m, k, 3))
    p /= np.linalg.norm(p, axis=2, keepdims=True)
    return p, p + spread * rng.normal(size=(m, k, 3))


def _dexnet_q1(points, outward, mu, edges, center, torque_scale):
    """The per-grasp way: the grasp matrix of pyramid edge wrenches, then Qhull's facets."""
    n = -outward / np.linalg.norm(outward, axis=1, keepdims=True)
    t = tangent_frames(n)
    cols = []
    for i in range(len(points)):
        for e in range(edges):
            a = 2 * np.pi * e / edges
            f = n[i] + mu * (np.cos(a) * t[i, 0] + np.sin(a) * t[i, 1])
            cols.append(np.r_[f, np.cross(points[i] - center, f) / torque_scale])
    g = np.vstack([np.zeros(6), cols])
    return max(0.0, float((-ConvexHull(g).equations[:, -1]).min()))


def test_pyramid_q1_matches_qhull():
    p, nout = _random_grasps(60, seed=1)
    center = np.array([0.1, -0.2, 0.05])
    s = mg.score_grasps(p, nout, friction=mg.PyramidFriction(0.6, edges=8), center=center, torque_scale=0.7)
    ref = np.array([_dexnet_q1(p[g], nout[g], 0.6, 8, center, 0.7) for g in range(60)])
    assert np.abs(s.quality - ref).max() < 1e-9
    assert s.exact.all()
    assert np.array_equal(s.force_closure, ref > 1e-9)
    assert 10 < s.force_closure.sum() < 60  # both kinds present
    # the worst direction attains the value: the support of the hull there, minus nothing (no load)
    geo = prepare_grasps(p, nout, friction=mg.PyramidFriction(0.6, edges=8), center=center, torque_scale=0.7)
    w = grasp_wrenches(geo).reshape(60, -1, 6)
    h = np.maximum(np.einsum("mnd,md->mn", w, s.direction).max(axis=1), 0.0)
    fc = s.force_closure
    assert np.allclose(h[fc], s.quality[fc], atol=1e-9)
    assert np.all(h[~fc] <= 1e-9)  # a separating direction


def test_per_contact_mu_and_circumscribed():
    p, nout = _random_grasps(12, seed=2)
    mu = np.linspace(0.2, 0.9, 48).reshape(12, 4)
    f = mg.PyramidFriction(0.5, edges=6, inscribed=False)
    s = mg.score_grasps(p, nout, friction=f, mu=mu, center=[0, 0, 0])
    for g in range(12):
        one = mg.score_grasps(p[g], nout[g], friction=mg.PyramidFriction(1.0, edges=6, inscribed=False),
                              mu=mu[g][None], center=[0, 0, 0])
        assert abs(one.quality[0] - s.quality[g]) < 1e-12
    # per-grasp coefficients broadcast over the contacts
    s1 = mg.score_grasps(p, nout, friction=f, mu=mu[:, 0], center=[0, 0, 0])
    s2 = mg.score_grasps(p, nout, friction=f, mu=np.repeat(mu[:, :1], 4, axis=1), center=[0, 0, 0])
    assert np.array_equal(s1.quality, s2.quality)


@pytest.mark.parametrize("friction", ["frictionless", mg.PyramidFriction(0.5, edges=4)])
def test_q1_matches_the_oracle_with_the_object_norm_and_gravity(friction):
    obj = mg.load_object("brain")
    c = mg.sample_contacts(obj, 40, rng=3)
    rng = np.random.default_rng(4)
    k = 8 if friction == "frictionless" else 4
    picks = np.array([rng.choice(40, k, replace=False) for _ in range(4)])
    pts = c.points[picks]
    outward = -c.normals[picks]
    s = mg.score_grasps(pts, outward, friction=friction, obj=obj, gravity=0.3)
    # the same wrench sets through the oracle: bases from the contacts, the object's norm
    from milpgrasp.scoring import _object_norm

    A = _object_norm(obj)
    x_c = A @ np.r_[0, 0, 0.3, 0, 0, 0]
    model = mg.friction_model(friction)
    from milpgrasp.oracle import set_true_quality
    from milpgrasp.problem_geometry import contact_wrench_bases

    for g in range(4):
        sub = c.subset(picks[g])
        full = contact_wrench_bases(sub.points - obj.center_of_mass, sub.normals, sub.tangents)
        bases = np.einsum("ab,kbm->kam", A, full[:, :, :model.columns(6)])
        t = set_true_quality(bases, "q1", center=x_c, friction=model)
        assert t.exact
        assert abs(t.margin - s.margin[g]) < 1e-7 * max(1.0, abs(t.margin))


def test_qinf_and_cones_through_the_oracle():
    p = np.array([[[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]], dtype=float)
    pyr = mg.PyramidFriction(0.5, edges=4)
    q1 = mg.score_grasps(p, p, friction=pyr, center=[0, 0, 0])
    qinf = mg.score_grasps(p, p, friction=pyr, center=[0, 0, 0], metric="qinf")
    assert q1.exact[0] and qinf.exact[0] and qinf.force_closure[0]
    assert qinf.quality[0] >= q1.quality[0]  # the Minkowski sum contains the hull
    # a cone (certified bracket, effort-limited here) lies between its inscribed and circumscribed pyramids
    cone = mg.score_grasps(p, p, friction=mg.Coulomb(0.5), center=[0, 0, 0], time_limit=2.0)
    outer = mg.score_grasps(p, p, friction=mg.PyramidFriction(0.5, edges=4, inscribed=False), center=[0, 0, 0])
    assert cone.quality[0] <= cone.upper[0] <= outer.quality[0] + 1e-9
    assert cone.upper[0] >= q1.quality[0] - 1e-9


def test_frictionless_needs_seven_contacts_in_space():
    p, nout = _random_grasps(5, k=4, seed=5)
    s = mg.score_grasps(p, nout, center=[0, 0, 0])
    assert not s.force_closure.any() and np.all(s.quality == 0) and s.exact.all()


def test_planar_grasps_match_qhull():
    rng = np.random.default_rng(6)
    a = rng.uniform(0, 2 * np.pi, size=(30, 3))
    p = np.stack([np.cos(a), np.sin(a)], axis=2)
    s = mg.score_grasps(p, p, friction=mg.PyramidFriction(0.3), center=[0.05, 0])
    for g in range(30):
        n = -p[g]
        t = np.stack([n[:, 1], -n[:, 0]], axis=1)
        cols = []
        for i in range(3):
            for sign in (1, -1):
                f = n[i] + sign * 0.3 * t[i]
                r = p[g, i] - [0.05, 0]
                cols.append([f[0], f[1], r[0] * f[1] - r[1] * f[0]])
        eq = ConvexHull(np.vstack([np.zeros(3), cols])).equations
        assert abs(max(0.0, (-eq[:, -1]).min()) - s.quality[g]) < 1e-9


@pytest.mark.parametrize("kwargs, match", [
    (dict(points=np.zeros((2, 3, 3)), normals=np.ones((2, 4, 3))), "`normals` must have the shape"),
    (dict(points=np.full((1, 3, 3), np.nan), normals=np.ones((1, 3, 3))), "`points` must contain only finite"),
    (dict(points=np.zeros((1, 3, 3)), normals=np.zeros((1, 3, 3))), "`normals` must be nonzero"),
    (dict(points=np.zeros((2, 1, 3)), normals=np.ones((2, 1, 3))), "at least 2 contacts"),
    (dict(points=np.zeros((2, 3, 4)), normals=np.ones((2, 3, 4))), "`points` must have 2 or 3"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        mg.score_grasps(kwargs["points"], kwargs["normals"], center=[0, 0, 0])


def test_bad_options():
    p, nout = _random_grasps(2)
    with pytest.raises(ValueError, match="`center` \\(or `obj`\\) is required"):
        mg.score_grasps(p, nout)
    with pytest.raises(ValueError, match="`mu` must be"):
        mg.score_grasps(p, nout, friction="pyramid", mu=np.ones(3), center=[0, 0, 0])
    with pytest.raises(ValueError, match="`mu` is given"):
        mg.score_grasps(p, nout, mu=0.5, center=[0, 0, 0])
    with pytest.raises(ValueError, match="`torque_scale` must be >"):
        mg.score_grasps(p, nout, center=[0, 0, 0], torque_scale=0.0)
    with pytest.raises(ValueError, match="`metric` must be one of"):
        mg.score_grasps(p, nout, center=[0, 0, 0], metric="q2")
    with pytest.raises(ValueError, match="either `obj`"):
        mg.score_grasps(p, nout, center=[0, 0, 0], obj=mg.load_object("brain"))


def test_rows_are_json_ready():
    import json

    p, nout = _random_grasps(3)
    s = mg.score_grasps(p, nout, friction=mg.PyramidFriction(0.5, edges=8), center=[0, 0, 0])
    rows = json.loads(json.dumps(s.rows()))
    assert [r["grasp"] for r in rows] == [0, 1, 2] and len(rows[0]["direction"]) == 6


def test_cli_score_npz_csv_and_a_selection(tmp_path, capsys):
    import json

    from milpgrasp.cli import main

    p, nout = _random_grasps(4, seed=7)
    np.savez(tmp_path / "g.npz", points=p, normals=nout)
    assert main(["score", str(tmp_path / "g.npz"), "--friction", "pyramid", "--center", "0,0,0", "--critical-mu"]) == 0
    doc = json.loads(capsys.readouterr().out)
    ref = mg.score_grasps(p, nout, friction=mg.PyramidFriction(0.5, edges=8), center=[0, 0, 0])
    assert [r["quality"] for r in doc["grasps"]] == pytest.approx(ref.quality.tolist(), abs=1e-12)
    assert all("critical_mu" in r for r in doc["grasps"])
    assert (doc["metric"], doc["friction"], doc["mu"], doc["edges"]) == ("q1", "pyramid", 0.5, 8)
    rows = [[g, *p[g, i], *nout[g, i]] for g in range(4) for i in range(4)]
    (tmp_path / "g.csv").write_text("grasp,x,y,z,nx,ny,nz\n" + "\n".join(",".join(map(str, r)) for r in rows))
    out = tmp_path / "o.csv"
    assert main(["score", str(tmp_path / "g.csv"), "--friction", "pyramid", "--center", "0,0,0", "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert len(lines) == 5 and lines[0].startswith("grasp,quality,upper")
    assert float(lines[1].split(",")[1]) == pytest.approx(ref.quality[0], abs=1e-12)
    # bad input: one clear error, exit 2
    assert main(["score", str(tmp_path / "g.npz")]) == 2
    assert "`--center` (or `--model`) is required" in capsys.readouterr().err
    # the friction names are select's: softfinger, and 'soft' for one release with a warning
    assert main(["score", str(tmp_path / "g.npz"), "--friction", "softfinger", "--center", "0,0,0"]) == 0
    soft = json.loads(capsys.readouterr().out)
    assert (soft["friction"], soft["mu"], soft["torsional_mu"]) == ("softfinger", 0.5, 0.1)  # (the library's 'soft')
    np.savez(tmp_path / "mu.npz", points=p, normals=nout, mu=np.full(4, 0.3))
    assert main(["score", str(tmp_path / "mu.npz"), "--friction", "coulomb", "--center", "0,0,0"]) == 0
    assert json.loads(capsys.readouterr().out)["mu"] is None  # each grasp's from the file
    assert main(["score", str(tmp_path / "g.npz"), "--friction", "soft", "--center", "0,0,0"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out) == soft and "'soft' is the old spelling of 'softfinger'" in err
    # a file without the keys names the keys (not the flag they map to)
    (tmp_path / "bad.json").write_text(json.dumps([{"points": [[0, 0, 1]]}]))
    assert main(["score", str(tmp_path / "bad.json"), "--center", "0,0,0"]) == 2
    assert 'keys "points" and "normals" are required in every grasp' in capsys.readouterr().err


def test_cli_score_keeps_a_csvs_grasp_ids_and_refuses_what_it_would_drop(tmp_path, capsys):
    """A CSV's grasps keep their own ids, in the file's order (they were renumbered 0..M-1 in sorted order,
    so that a row named another grasp); coefficients the model does not use, a time limit of 0, a weight
    or a friction coefficient beyond range and a damaged select --json are refused, exit 2, one line."""
    import json

    from milpgrasp.cli import main

    p, nout = _random_grasps(3, seed=8)
    ids = [7, 2, 40]
    rows = [[ids[g], *p[g, i], *nout[g, i]] for g in range(3) for i in range(4)]
    (tmp_path / "g.csv").write_text("grasp,x,y,z,nx,ny,nz\n" + "\n".join(",".join(map(str, r)) for r in rows))
    assert main(["score", str(tmp_path / "g.csv"), "--friction", "pyramid", "--center", "0,0,0"]) == 0
    doc = json.loads(capsys.readouterr().out)
    ref = mg.score_grasps(p, nout, friction=mg.PyramidFriction(0.5, edges=8), center=[0, 0, 0])
    assert [r["grasp"] for r in doc["grasps"]] == ids
    assert [r["quality"] for r in doc["grasps"]] == pytest.approx(ref.quality.tolist(), abs=1e-12)
    np.savez(tmp_path / "g.npz", points=p, normals=nout)
    grasps = str(tmp_path / "g.npz")
    for args, said in [(["--edges", "5"], "`--edges` does not apply to `--friction frictionless`"),
                       (["--friction", "coulomb", "--torsional-mu", "0.2"], "`--torsional-mu` does not apply"),
                       (["--friction", "coulomb", "--metric", "qinf", "--time-limit", "0"], "`--time-limit` must be > 0"),
                       (["--friction", "coulomb", "--gravity", "1e160"], "`--gravity` is too large"),
                       (["--friction", "coulomb", "--mu", "1e200"], "`--mu` must be <= 10000"),
                       (["--critical-mu", "--edges", "30000"], "`--edges` must be <= 1024")]:
        assert main(["score", grasps, "--center", "0,0,0", *args]) == 2, args
        out, err = capsys.readouterr()
        assert not out and said in err and "Traceback" not in err, (args, err)
    assert main(["score", grasps, "--model", str(tmp_path / "no.stl")]) == 2
    assert "`--model` " in capsys.readouterr().err  # (the library's `source`)
    assert main(["score", grasps, "--center", "0,0,0", "--critical-mu", "--edges", "6"]) == 0  # (edges of the crit)
    capsys.readouterr()
    for broken in ({"selected": [1], "object": {}}, {"selected": [1], "object": None, "points": [[0, 0, 1]],
                                                      "normals": [[0, 0, 1]]}):
        (tmp_path / "sel.json").write_text(json.dumps(broken))
        assert main(["score", str(tmp_path / "sel.json")]) == 2
        assert "reads as the --json of 'milpgrasp select'" in capsys.readouterr().err


@pytest.mark.parametrize("ready_after", [0, 1, 99])
def test_first_run_oracle_scores_until_kernels_compile(monkeypatch, ready_after):
    """While the Q1 kernels compile (a first run) the oracle scores the grasps, chunk by chunk,
    and the kernels take the rest once ready: the same numbers as the kernels alone."""
    import milpgrasp._jit as jit

    p, nout = _random_grasps(20, seed=4)
    pyr = mg.PyramidFriction(0.6, edges=4)
    ref = mg.score_grasps(p, nout, friction=pyr, center=[0.05, 0, 0])
    looks = []

    def available(name):
        looks.append(name)
        return len(looks) > ready_after

    monkeypatch.setattr(jit, "available", available)
    s = mg.score_grasps(p, nout, friction=pyr, center=[0.05, 0, 0])
    assert set(looks) == {"milpgrasp._score_kernels"}
    assert len(s) == 20
    assert np.abs(s.quality - ref.quality).max() < 1e-9
    assert np.abs(s.margin - ref.margin).max() < 1e-9
    assert np.array_equal(s.force_closure, ref.force_closure) and s.exact.all()
    assert 0 < ref.force_closure.sum() < 20  # both kinds of grasp
    assert len(looks) == min(ready_after + 1, 3)  # one look a chunk of 8
    first = min(8 * ready_after, 20)  # grasps the oracle scored: its method for an outside centre
    assert "nearest" not in s.method[:first] and "projection" not in s.method[first:]
    assert ("projection" in s.method[:first]) == (first > 0)


def test_q1_of_large_pyramid_grasps_goes_to_the_oracle_with_the_same_values(monkeypatch):
    """Beyond _KERNEL_FASTER_UP_TO wrench points the oracle scores Q1 (7 contacts of 16-edge pyramids, 113
    points: its cell search), faster there than the facet enumeration; both are exact and agree."""
    import milpgrasp.scoring as scoring

    p, nout = _random_grasps(4, k=7, seed=3)
    model = mg.PyramidFriction(0.5, edges=16)
    by_oracle = mg.score_grasps(p, nout, friction=model, center=[0, 0, 0])
    assert 7 * 16 + 1 > scoring._KERNEL_FASTER_UP_TO and "cells" in set(by_oracle.method)
    monkeypatch.setattr(scoring, "_KERNEL_FASTER_UP_TO", 1000)
    by_kernel = mg.score_grasps(p, nout, friction=model, center=[0, 0, 0])
    assert by_oracle.exact.all() and by_kernel.exact.all() and by_oracle.force_closure.any()
    np.testing.assert_allclose(by_oracle.quality, by_kernel.quality, atol=1e-9)
