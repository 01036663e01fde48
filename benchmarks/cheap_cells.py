"""Benchmark "cheap_cells": how far the cone oracle's cheap bounds go without any cell programme.

An experiment for issue 25's oracle target (a median of 50 ms a set), measured beside the
certified oracle (:func:`milpgrasp.true_quality`, the baseline) in the same process. For each
case, the SATURATE set on the grid table (100 candidates, seed 0) is given to the oracle, whose
upper end ``U`` is then proven again to ``1e-3`` by a cell search that solves no programme: cells
of the cube's faces are split best first, 512 at a time, on the cheap bound alone, until every
cell's bound is at least ``U (1 - 1e-3)`` or a time cap is reached.

The cheap bound of a cell is the larger of the two the oracle already has: the linear bound of
the supporting point of the whole set at the cell's centre (``phi(y) >= x . y`` for any point
``x`` of ``K - x_c``, :meth:`~milpgrasp.oracle.sets._Sets.subgradients`) and the per-contact one
(:func:`milpgrasp.oracle.bounds._contact_bound`), each exact at the cell's corners where positive
(:func:`milpgrasp.oracle.bounds._floor_over_cell`). Both are certified, so a run that ends with
no open cell proves ``U (1 - 1e-3)``. Reported: the cells bounded, the seconds (NumPy, batched)
and the oracle's seconds and programme count.

Run::

    python -m benchmarks cheap_cells [--cases gun:coulomb:6,vase:coulomb:8] [--seconds 60] [--no-write]
"""

import argparse
import itertools
import os
import sys
import time

import numpy as np

from ._report import table, write_section

FRICTIONS = {"coulomb": dict(friction="coulomb", mu=0.5), "coulomb0.3": dict(friction="coulomb", mu=0.3),
             "soft": dict(friction="soft", mu=0.5)}
CASES = ("gun:coulomb:6", "airplane:coulomb:4", "brain:soft:6", "shark:coulomb0.3:3", "vase:coulomb:8", "vase:soft:8")
REL = 1e-3
BATCH = 512


def cheap_bound(sets, axis, sign, lo, hi):
    """(n,) certified lower bounds of ``min phi`` over `n` cells of one face (the oracle's
    :func:`milpgrasp.oracle.bounds._cheap_cell_bound`, no pool)."""
    from milpgrasp.oracle.bounds import _cheap_cell_bound

    return _cheap_cell_bound(sets, axis, sign, lo, hi)


def prove(sets, threshold, *, seconds):
    """Split the faces' cells on :func:`cheap_bound` until all are at least `threshold`
    (:func:`milpgrasp.oracle.bounds._refine_open`, the oracle's anytime finish, with this bound).

    Returns ``(cells bounded, seconds, proven, least open bound)``."""
    from milpgrasp.oracle.bounds import _refine_open

    dim, cells = sets.dim, [0]

    def counted(sets, axis, sign, lo, hi):
        cells[0] += lo.shape[0]
        return cheap_bound(sets, axis, sign, lo, hi)

    faces = [(-np.inf, i, axis, sign, -np.ones(dim - 1), np.ones(dim - 1))
             for i, (axis, sign) in enumerate(itertools.product(range(dim), (-1.0, 1.0)))]
    start = time.perf_counter()
    work, _ = _refine_open(sets, faces, threshold, start + seconds, batch=BATCH, bound=counted)
    least = min(work)[0] if work else np.inf
    return cells[0], time.perf_counter() - start, not work, least


def main(argv=()):
    import milpgrasp as mg
    from milpgrasp.oracle.api import _problem_sets
    from milpgrasp.problem import direction_rows
    from milpgrasp.report import table_results

    parser = argparse.ArgumentParser(prog="python -m benchmarks cheap_cells")
    parser.add_argument("--cases", default=",".join(CASES), help="model:friction:k, comma-separated")
    parser.add_argument("--seconds", type=float, default=60.0, help="cap per case of the cheap search")
    parser.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks.md")
    args = parser.parse_args(list(argv))
    rows = []
    for case in args.cases.split(","):
        model, friction, k = case.split(":")
        problem = mg.problem_from_model(model, k=int(k), n_candidates=100, metric="qinf", resolution=3, seed=0,
                                        **FRICTIONS[friction])
        with table_results():
            selected = mg.solve(problem, "saturate").selected
        t0 = time.perf_counter()
        truth = mg.true_quality(problem, selected)
        oracle_s = time.perf_counter() - t0
        threshold = truth.upper * (1.0 - REL)
        cells, cheap_s, proven, least = prove(_problem_sets(problem, selected), threshold, seconds=args.seconds)
        if proven:  # a certified lower end: no direction of a dense sample may be below it
            rows_, offsets = direction_rows(problem, np.random.default_rng(0).normal(size=(20_000, problem.geometry.dim)))
            sampled = float((rows_[:, selected].sum(axis=1) - offsets).min())
            if sampled < threshold - 1e-9 * max(1.0, abs(threshold)):
                raise AssertionError(f"{case}: proved {threshold} above a sampled value {sampled}")
        rows.append([f"{model} {friction} k={k}", f"{truth.evaluations}", f"{oracle_s:.2f}", f"{cells:,}",
                     f"{cheap_s:.2f}", "yes" if proven else f"no (least open {least:.4g} < {threshold:.4g})"])
        print(" | ".join(rows[-1]), flush=True)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    body = (
        "The cone oracle's cheap bounds alone (no cell programme), proving the certified oracle's upper end "
        f"to {REL:g} by best-first splitting ({BATCH} cells a batch, NumPy), beside the oracle itself (the "
        f"baseline, same process; its evaluations are its cell programmes and descents). Cap: "
        f"{args.seconds:g} s a case. Load average at the end: {load}.\n\n"
        + table(["set (SATURATE's)", "oracle evaluations", "oracle s", "cheap cells", "cheap s", "proven"], rows)
    )
    print(body)
    if not args.no_write:
        write_section("cheap_cells", body, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
