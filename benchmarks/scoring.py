"""Benchmark "scoring": batch scoring of given grasps against the per-grasp Qhull loop.

Instances: ``M`` random four-contact grasps on the unit sphere (seed 0; contacts uniform on
the sphere, outward normals the radius plus Gaussian noise of std 0.3, so about half of them
are force closure), torques about the centre, torque scale 1.

Parts, side by side in one process:

* **Q1, pyramid friction (mu = 0.5, 8 edges)**: :func:`milpgrasp.score_grasps` on all ``M``
  grasps against the way Dex-Net does it (for each grasp build the grasp matrix of the
  4 x 8 edge wrenches and call :class:`scipy.spatial.ConvexHull`, the smallest facet offset),
  timed on ``--baseline`` grasps and scaled to ``M``; the values are compared on those grasps;
* Q1 with 16-edge pyramids at 7 contacts (113 wrench points with the origin: beyond
  ``scoring._KERNEL_FASTER_UP_TO``, so the oracle scores them) against the Qhull loop and against the
  compiled facet enumeration forced on them;
* Q1 frictionless (7 contacts: fewer never close in space), Q∞ with pyramids (4 edges) and
  Q1 with Coulomb cones (the oracle, one grasp at a time) on a few grasps each;
* :func:`milpgrasp.critical_mu` of ``--critical`` grasps.

Usage::

    python -m benchmarks scoring [--grasps 10000] [--baseline 500] [--critical 1000] [--no-write]

The compiled kernels' one-time load is paid before the timed runs and reported on its own.
"""

import argparse
import time

import numpy as np

from ._report import table, write_section


def grasps(m, k=4, seed=0, spread=0.3):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(m, k, 3))
    p /= np.linalg.norm(p, axis=2, keepdims=True)
    return p, p + spread * rng.normal(size=(m, k, 3))


def dexnet_q1(points, outward, mu=0.5, edges=8):
    """The per-grasp baseline: the grasp matrix of the edge wrenches, then Qhull."""
    from scipy.spatial import ConvexHull, QhullError

    from milpgrasp.contacts import tangent_frames

    n = -outward / np.linalg.norm(outward, axis=1, keepdims=True)
    t = tangent_frames(n)
    a = 2 * np.pi * np.arange(edges) / edges
    forces = n[:, None, :] + mu * (np.cos(a)[None, :, None] * t[:, None, 0] + np.sin(a)[None, :, None] * t[:, None, 1])
    torques = np.cross(points[:, None, :], forces)
    g = np.vstack([np.zeros((1, 6)), np.concatenate([forces, torques], axis=2).reshape(-1, 6)])
    try:
        return max(0.0, float((-ConvexHull(g).equations[:, -1]).min()))
    except QhullError:
        return 0.0


def main(argv=None):
    import milpgrasp as mg

    ap = argparse.ArgumentParser(prog="python -m benchmarks scoring")
    ap.add_argument("--grasps", type=int, default=10_000)
    ap.add_argument("--baseline", type=int, default=500)
    ap.add_argument("--critical", type=int, default=1000)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)

    p, nout = grasps(args.grasps)
    pyr8 = mg.PyramidFriction(0.5, edges=8)
    t0 = time.perf_counter()
    mg.score_grasps(p[:4], nout[:4], friction=pyr8, center=[0, 0, 0])
    mg.critical_mu(p[:4], nout[:4])
    load = time.perf_counter() - t0

    rows = []
    t0 = time.perf_counter()
    s = mg.score_grasps(p, nout, friction=pyr8, center=[0, 0, 0])
    batch = time.perf_counter() - t0
    nb = min(args.baseline, args.grasps)
    t0 = time.perf_counter()
    ref = np.array([dexnet_q1(p[g], nout[g]) for g in range(nb)])
    loop = (time.perf_counter() - t0) / nb * args.grasps
    diff = float(np.abs(ref - s.quality[:nb]).max())
    rows.append(["Q1 pyramid 8 edges (exact)", args.grasps, f"{batch:.2f}", f"{loop:.1f} (from {nb})",
                 f"{loop / batch:.1f}x", f"{diff:.1e}", f"{s.force_closure.mean():.2f}"])

    # Q1 of grasps beyond the facet enumeration's faster range (7 x 16 edge wrenches and the origin: 113 points):
    # the oracle, against the Qhull loop and against the enumeration itself (forced, in the same process)
    from milpgrasp import scoring

    big, pyr16 = 20, mg.PyramidFriction(0.5, edges=16)
    pb, nb16 = grasps(big, k=7, seed=3)
    t0 = time.perf_counter()
    sb = mg.score_grasps(pb, nb16, friction=pyr16, center=[0, 0, 0])
    batch_big = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref_big = np.array([dexnet_q1(pb[g], nb16[g], edges=16) for g in range(big)])
    loop_big = time.perf_counter() - t0
    faster_up_to = scoring._KERNEL_FASTER_UP_TO
    scoring._KERNEL_FASTER_UP_TO = scoring._MAX_KERNEL_POINTS
    try:
        t0 = time.perf_counter()
        sk = mg.score_grasps(pb, nb16, friction=pyr16, center=[0, 0, 0])
        kernel_big = time.perf_counter() - t0
    finally:
        scoring._KERNEL_FASTER_UP_TO = faster_up_to
    diff_big = max(np.abs(ref_big - sb.quality).max(), np.abs(sk.quality - sb.quality).max())
    rows.append([f"Q1 pyramid 16 edges, 7 contacts (exact, the oracle; the facet enumeration forced: "
                 f"{kernel_big:.2f} s, {kernel_big / batch_big:.1f}x)", big, f"{batch_big:.2f}", f"{loop_big:.1f}",
                 f"{loop_big / batch_big:.1f}x", f"{diff_big:.1e}", f"{sb.force_closure.mean():.2f}"])

    p7, n7 = grasps(2000, k=7, seed=1)
    t0 = time.perf_counter()
    s7 = mg.score_grasps(p7, n7, center=[0, 0, 0])
    rows.append(["Q1 frictionless, 7 contacts (exact)", 2000, f"{time.perf_counter() - t0:.2f}", "", "", "",
                 f"{s7.force_closure.mean():.2f}"])

    few = 10
    t0 = time.perf_counter()
    sq = mg.score_grasps(p[:few], nout[:few], friction=mg.PyramidFriction(0.5, edges=4), center=[0, 0, 0],
                         metric="qinf")
    rows.append(["Q∞ pyramid 4 edges (oracle, exact)", few, f"{time.perf_counter() - t0:.2f}", "", "", "",
                 f"{sq.force_closure.mean():.2f}"])
    t0 = time.perf_counter()
    sc = mg.score_grasps(p[:few], nout[:few], friction=mg.Coulomb(0.5), center=[0, 0, 0])
    rows.append([f"Q1 Coulomb (oracle, {int(sc.exact.sum())}/{few} exact, the others bracketed)", few,
                 f"{time.perf_counter() - t0:.2f}", "", "", "", f"{sc.force_closure.mean():.2f}"])

    pc, nc = grasps(args.critical, seed=2, spread=0.5)
    t0 = time.perf_counter()
    mus = mg.critical_mu(pc, nc)
    crit = time.perf_counter() - t0
    rows.append([f"critical mu (8-edge pyramid, tol 1e-4; median {np.median(mus[np.isfinite(mus)]):.3f})",
                 args.critical, f"{crit:.2f}", "", "", "", f"{np.isfinite(mus).mean():.2f}"])

    # robust selection: S = 20 scenarios, k = 8, 100 candidates, the default method
    obj = mg.load_object("brain")
    cands = mg.sample_contacts(obj, 100, rng=0)
    noise = dict(position_noise=0.02 * obj.scale, normal_noise=0.1)
    t0 = time.perf_counter()
    nominal = mg.solve(mg.SelectionProblem.from_contacts(cands, 8), directions="grid")
    t_nominal = time.perf_counter() - t0
    t0 = time.perf_counter()
    stacked = mg.robust_problem(cands, 8, n_scenarios=20, rng=1, **noise)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    robust = mg.solve(stacked)
    t_solve = time.perf_counter() - t0
    robust_rows = [["brain, 100 candidates, k = 8, frictionless Q∞, resolution 3", stacked.n_directions,
                    f"{t_build:.2f}", f"{t_solve:.2f}", robust.method, f"{t_nominal:.2f}",
                    f"{stacked.margin(list(nominal.selected)):.4f}", f"{robust.margin:.4f}"]]

    headers = ["case", "grasps", "batch s", "per-grasp Qhull loop s", "ratio", "max |diff|", "force closure"]
    body = (table(headers, rows) + f"\n\nOne-time load of the compiled kernels: {load:.2f} s (paid before the timed "
            "runs). The Qhull loop is timed on its first grasps and scaled to the whole batch; `max |diff|` "
            "compares the two on those grasps. Figures taken with other jobs running on the 2 cores: read the "
            "ratio, not the absolute times.")
    body += ("\n\nRobust selection (S = 20 scenarios and the nominal copy, positions slid by 2% of the object's "
             "size, normals tilted by 0.1 rad; the default method on the stacked table):\n\n"
             + table(["instance", "rows", "build s", "solve s", "method", "nominal solve s",
                      "worst-case margin of the nominal choice", "of the robust choice"], robust_rows))
    print(body)
    if not args.no_write:
        extra = [] if args.grasps == 10_000 else [f"--grasps {args.grasps}"]
        write_section("scoring", body, argv=extra)
