"""Benchmark "root_gap": how far the root LP bound is from the best selection, and what cuts add.

Every exact method here works from the LP relaxation ``max t  s.t.  t <= a_d . z - offset_d``
(each direction d), ``sum z = k``, ``0 <= z <= 1``. Its value at the root is a bound that
branching has to close. This benchmark measures that gap on the paper-like suite. It also
measures how much of the gap one family of valid cuts closes.

For each instance the benchmark reports:

- the root LP bound, solved by ``scipy.optimize.linprog``, independently of the package's
  persistent LP;
- the incumbent and the proven bound of ``bnb`` after a short limit;
- the best bound the root LP gives once it is strengthened by **per-direction cardinality
  cuts**, valid for every selection S that beats a level T. Row d needs
  ``sum_{i in S} a_{d,i} >= T + offset_d``. Take ``M`` to be the m largest entries of row d,
  with the entries sorted so that ``s_1 >= s_2 >= ...``. A selection with r members in M sums
  to at most ``s_1 + ... + s_r + s_{m+1} + ... + s_{m+k-r}``. So S needs at least ``r_m``
  members of M, where ``r_m`` is the smallest r whose sum reaches the level. The cut
  ``sum_{i in M} z_i >= r_m`` is added for every direction and for m in :data:`CUT_SIZES`.
  With the cuts, the LP for level T is a feasibility problem. Bisection between the
  incumbent and the root bound finds the largest feasible level, and that level is the
  strengthened bound.

The column "closed by cuts" is the share of the gap ``root - incumbent`` that the cuts
remove. A small share means the gap does not come from any single direction's knapsack
row. It comes from the directions together: the relaxation spreads z thinly over many
candidates, and only branching removes that.

Usage::

    python -m benchmarks root_gap [--quick] [--models=a,b] [--ks=7,11] [--time-limit=S]
                                  [--bisect=N] [--no-write]
"""

import argparse
import statistics
import sys
import time

import numpy as np

from ._report import table, write_section
from ._suite import suite_problem, timed_solve

MODELS = ("airplane", "shark", "brain", "gun", "vase")
KS = (7, 11, 23, 39)
CUT_SIZES = (3, 5, 8, 12, 16, 20, 25, 30, 40, 50, 60, 80)


def _linprog(c, **kw):
    from scipy.optimize import linprog

    return linprog(c, method="highs", **kw)


def root_lp_bound(support, offset, k):
    """The LP relaxation's optimum ``max t`` (scipy's HiGHS, dense rows)."""
    n_dirs, n = support.shape
    c = np.zeros(n + 1)
    c[-1] = -1.0
    a_ub = np.hstack([-support, np.ones((n_dirs, 1))])
    a_eq = np.r_[np.ones(n), 0.0][None]
    res = _linprog(c, A_ub=a_ub, b_ub=-offset, A_eq=a_eq, b_eq=[k], bounds=[(0, 1)] * n + [(None, None)])
    if res.status != 0:
        raise RuntimeError(f"root LP failed: {res.message}")
    return -res.fun


def cardinality_cuts(support, offset, k, level, sizes=CUT_SIZES):
    """``(rows, rhs)`` of the cuts ``sum_{i in M} z_i >= r_m`` for level `level`, or None.

    None means some direction cannot reach the level with any k candidates, so no
    selection beats it.
    """
    n_dirs, n = support.shape
    need = level + offset
    order = np.argsort(-support, axis=1, kind="stable")
    rank = np.argsort(order, axis=1)  # rank[d, i]: the place of candidate i in row d's order
    s = np.take_along_axis(support, order, axis=1)
    cs = np.concatenate([np.zeros((n_dirs, 1)), np.cumsum(s, axis=1)], axis=1)
    if np.any(cs[:, min(k, n)] < need - 1e-12):
        return None
    rows, rhs = [], []
    r = np.arange(k + 1)
    for m in sizes:
        if m >= n:
            continue
        tail = np.minimum(m + k - r, n)
        reach = cs[:, r] + cs[:, tail] - cs[:, [m]]  # (n_dirs, k+1): best sum with r members in M
        ok = reach >= need[:, None] - 1e-12
        r_m = np.where(ok.any(axis=1), ok.argmax(axis=1), k + 1)
        cut = r_m > 0
        rows.append(-(rank[cut] < m).astype(float))
        rhs.append(-r_m[cut].astype(float))
    return np.vstack(rows) if rows else np.zeros((0, n)), np.concatenate(rhs) if rhs else np.zeros(0)


def cut_level_feasible(support, offset, k, level):
    """Whether the root LP with the cuts admits every direction at `level` or above."""
    cuts = cardinality_cuts(support, offset, k, level)
    if cuts is None:
        return False
    rows, rhs = cuts
    n = support.shape[1]
    a_ub = np.vstack([-support, rows])
    b_ub = np.r_[-(level + offset), rhs]
    res = _linprog(np.zeros(n), A_ub=a_ub, b_ub=b_ub, A_eq=np.ones((1, n)), b_eq=[k], bounds=[(0, 1)] * n)
    return res.status == 0


def cut_bound(support, offset, k, lo, hi, steps):
    """Bisect the largest level the strengthened LP admits, in ``[lo, hi]``. Returns the upper end.

    `lo` must be a level some selection reaches (the incumbent): the LP is then feasible there.
    """
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if cut_level_feasible(support, offset, k, mid):
            lo = mid
        else:
            hi = mid
    return hi


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks root_gap")
    parser.add_argument("--quick", action="store_true", help="two instances only")
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--ks", default=",".join(str(k) for k in KS))
    parser.add_argument("--time-limit", type=float, default=10.0, help="bnb limit for the incumbent")
    parser.add_argument("--bisect", type=int, default=8, help="bisection steps of the cut bound")
    parser.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks.md")
    args = parser.parse_args(list(argv))
    models = [m for m in args.models.split(",") if m]
    ks = [int(k) for k in args.ks.split(",") if k]
    if args.quick:
        models, ks = models[:1], ks[:2]
    rows, closed_by_k, ratio_by_k = [], {}, {}
    for name in models:
        for k in ks:
            problem = suite_problem(name, k)
            support = np.asarray(problem.support, dtype=float)
            offset = np.asarray(problem.offset, dtype=float)
            t0 = time.perf_counter()
            root = root_lp_bound(support, offset, k)
            t_root = time.perf_counter() - t0
            res, t_b = timed_solve(problem, "bnb", time_limit=args.time_limit, rel_gap=1e-4)
            inc = res.grid_margin
            t0 = time.perf_counter()
            cut = cut_bound(support, offset, k, inc, root, args.bisect) if root > inc + 1e-9 else root
            t_cut = time.perf_counter() - t0
            share = (root - cut) / (root - inc) if root > inc + 1e-9 else 1.0
            closed_by_k.setdefault(k, []).append(share)
            if inc > 0:
                ratio_by_k.setdefault(k, []).append(root / inc)
            row = [
                name, k, f"{root:.5f}", f"{cut:.5f}", f"{inc:.5f}", f"{res.bound:.5f}",
                f"{root / inc:.2f}" if inc > 0 else "-", f"{100 * share:.1f}%",
                f"{t_root:.2f} / {t_cut:.1f} s",
            ]
            rows.append(row)
            print(" | ".join(str(c) for c in row), flush=True)
    headers = [
        "model", "k", "root LP bound", "root LP + cuts", f"bnb incumbent ({args.time_limit:g} s)",
        "bnb bound", "root / incumbent", "closed by cuts", "time (root / cuts)",
    ]
    per_k = ", ".join(f"k = {k}: {100 * statistics.median(v):.1f}%" for k, v in sorted(closed_by_k.items()))
    per_k_ratio = ", ".join(f"k = {k}: {statistics.median(v):.2f}" for k, v in sorted(ratio_by_k.items()))
    summary = (
        f"Instances: {len(rows)} (the suite of the \"bnb\" section). Root LP bound over the bnb "
        f"incumbent, median per k: {per_k_ratio}. Share of that gap closed by the "
        f"per-direction cardinality cuts (bisection, {args.bisect} steps), median per k: {per_k}."
    )
    body = "\n\n".join([summary, table(headers, rows)])
    print(body)
    if not args.no_write:
        write_section("root_gap", body, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
