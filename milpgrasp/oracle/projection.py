"""The disturbance centre outside the wrench set: ``-dist(x_c, K)`` by projection (method ``"projection"``)."""

import numpy as np

from ..tolerances import TOL
from .result import _tol


def _projection(sets):
    """``(lower, upper, direction)`` bracketing ``-dist(x_c, K)`` (a second-order cone programme).

    Exact cones for Coulomb and soft fingers, the vertices for polytopes. ``lower`` is
    ``-|p - x_c|`` for a point ``p`` of ``K`` made exactly feasible, ``upper`` the true ``phi``
    at ``(x_c - p) / |x_c - p|``.
    """
    import clarabel

    from ._clarabel import CscMatrix, solver as clarabel_solver

    k, dim, m = sets.bases.shape
    if sets.polyhedral:
        g = sets.verts.shape[1]
        gen = sets.verts.reshape(k * g, dim).T  # (dim, k g)
        n_f = k * g
    else:
        tb = np.concatenate([sets.axis[:, :, None], sets.tb], axis=2)
        m = tb.shape[2]
        gen = tb.transpose(1, 0, 2).reshape(dim, k * m)  # (dim, k m): per contact (f0, scaled tangential)
        n_f = k * m
    n = n_f + 1  # the forces and the distance s
    rows, blocks, cones = [], [], []
    # budget: sum of the normal components <= 1 per contact (qinf) or overall (q1)
    normal_cols = np.arange(k) * (g if sets.polyhedral else m)
    if sets.polyhedral:
        per = [np.arange(i * g, (i + 1) * g) for i in range(k)]
        rows.append(-np.eye(n_f, n))
        blocks.append(np.zeros(n_f))
        cones.append(clarabel.NonnegativeConeT(n_f))
    else:
        per = [np.array([c]) for c in normal_cols]
    budget = np.zeros((k if sets.metric == "qinf" else 1, n))
    for i, cols in enumerate(per):
        budget[i if sets.metric == "qinf" else 0, cols] = 1.0
    rows.append(budget)
    blocks.append(np.ones(budget.shape[0]))
    cones.append(clarabel.NonnegativeConeT(budget.shape[0]))
    if not sets.polyhedral:
        for i in range(k):
            a = np.zeros((m, n))
            a[np.arange(m), np.arange(i * m, (i + 1) * m)] = -1.0
            rows.append(a)
            blocks.append(np.zeros(m))
            cones.append(clarabel.SecondOrderConeT(m))
    dist = np.zeros((dim + 1, n))
    dist[0, n_f] = -1.0
    dist[1:, :n_f] = -gen
    rows.append(dist)
    blocks.append(np.concatenate([[0.0], -sets.center]))
    cones.append(clarabel.SecondOrderConeT(dim + 1))
    a_all = CscMatrix.from_dense(np.vstack(rows))
    b_all = np.concatenate(blocks)
    cost = np.zeros(n)
    cost[n_f] = 1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = 1e-12
    settings.tol_gap_rel = 1e-12
    settings.tol_feas = 1e-12
    settings.tol_ktratio = 1e-10
    empty = CscMatrix(np.zeros(0), np.zeros(0), np.zeros(n + 1), (n, n))
    solver = clarabel_solver(empty, cost, a_all, b_all, cones, settings)
    sol = solver.solve()
    f = np.asarray(sol.x)[:n_f]
    # make the forces exactly feasible, so that p is a point of K
    if sets.polyhedral:
        f = np.maximum(f, 0.0).reshape(k, g)
        if sets.metric == "qinf":
            f /= np.maximum(f.sum(axis=1, keepdims=True), 1.0)
        else:
            f /= max(f.sum(), 1.0)
    else:
        f = f.reshape(k, m).copy()
        f[:, 0] = np.maximum(f[:, 0], np.linalg.norm(f[:, 1:], axis=1))
        if sets.metric == "qinf":
            f /= np.maximum(f[:, :1], 1.0)
        else:
            f /= max(f[:, 0].sum(), 1.0)
    lower, upper, y = _bracket_from_point(sets, gen @ f.ravel())
    if sets.polyhedral and y is not None and upper - lower > _tol(upper):
        polished = _polish_projection(sets, gen, f)
        if polished is not None:
            lo2, up2, y2 = _bracket_from_point(sets, polished)
            if y2 is not None and up2 - lo2 < upper - lower:
                lower, upper, y = lo2, up2, y2
    return lower, upper, y


def _bracket_from_point(sets, p):
    """``(-|x_c - p|, phi((x_c - p) / |x_c - p|), direction)`` for a point ``p`` of ``K``."""
    gap = sets.center - p
    d = float(np.linalg.norm(gap))
    if d <= TOL.zero:
        return -d, None, None
    y = gap / d
    return -d, float(sets.phi(y[None, :])[0]), y


def _polish_projection(sets, gen, f):
    """The exact nearest point on the face the conic solution identifies (an equality-constrained
    least-squares problem on its active vertices), made feasible; None when it is not feasible."""
    k, g = f.shape
    active = f > 1e-7 * max(1.0, float(f.max()))
    if not active.any():
        return None
    if sets.metric == "qinf":
        groups = [np.flatnonzero(active[i]) + i * g for i in range(k)]
        tight = [grp for i, grp in enumerate(groups) if grp.size and f[i].sum() > 1.0 - 1e-7]
    else:
        flat = np.flatnonzero(active.ravel())
        groups = [flat]
        tight = [flat] if f.sum() > 1.0 - 1e-7 else []
    cols = np.concatenate([grp for grp in groups if grp.size])
    v = gen[:, cols]
    n_c = cols.size
    a = np.zeros((len(tight), n_c))
    position = {c: j for j, c in enumerate(cols)}
    for r, grp in enumerate(tight):
        a[r, [position[c] for c in grp]] = 1.0
    kkt = np.block([[v.T @ v, a.T], [a, np.zeros((len(tight), len(tight)))]])
    rhs = np.concatenate([v.T @ sets.center, np.ones(len(tight))])
    sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
    lam = sol[:n_c]
    if lam.min() < -1e-9:
        return None
    full = np.zeros(k * g)
    full[cols] = np.maximum(lam, 0.0)
    full = full.reshape(k, g)
    if sets.metric == "qinf":
        full /= np.maximum(full.sum(axis=1, keepdims=True), 1.0)
    else:
        full /= max(full.sum(), 1.0)
    return gen @ full.ravel()
