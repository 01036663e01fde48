"""Benchmark "towing": the exact support of the vehicles' wrench sets against the conic reference,
and the time to plan an arrangement.

Support: ``n_vehicles`` candidate positions on the hemisphere (radius 4, lowest ring at 20
degrees) above a 2 x 1.2 x 0.8 box, every vehicle tied to the attachment points of a layout,
against the paper's 2,916 directions in 6-D (grid n = 3). The exact enumeration
(``method="exact"``), the per-entry Lawson-Hanson NNLS (``"nnls"``, timed on a slice and
scaled per entry) and the batched Clarabel SOCP (``"conic"``, the reference) run in the same
process; the table records median times, the ratio to the reference and the largest
difference from it.

Selection: ``towing.plan`` with 60 candidates and k = 4 at a light and a heavy load,
directions n = 3 (plus the 12 axes), for several methods: the table build and the whole plan
(selection, lift check and cutting-direction rounds).

Usage::

    python -m benchmarks towing [--quick] [--no-write]
"""

import argparse
import time

import numpy as np

from ._report import median_time, table, write_section


def _support_rows(n_vehicles, n_grid, layouts, repeat, nnls_entries):
    import milpgrasp as mg
    from milpgrasp import towing

    directions = mg.sphere_directions(n_grid, 6)
    positions = towing.candidate_positions(n_vehicles, radius=4.0, min_elevation=np.radians(20.0))
    rows = []
    for layout in layouts:
        points = towing.attachment_points(layout)
        t_exact = median_time(lambda: towing.vehicle_support(directions, positions, points), repeat=repeat)
        exact = towing.vehicle_support(directions, positions, points)
        t0 = time.perf_counter()
        conic = towing.vehicle_support(directions, positions, points, method="conic")
        t_conic = time.perf_counter() - t0
        n_slice = max(1, nnls_entries // directions.shape[0])
        t_nnls = median_time(
            lambda: towing.vehicle_support(directions, positions[:n_slice], points, method="nnls"), repeat=1, warmup=0
        )
        t_nnls *= n_vehicles / n_slice
        diff = float(np.abs(exact - conic).max())
        entries = n_vehicles * directions.shape[0]
        rows.append([
            layout, points.shape[0], f"{n_vehicles} x {directions.shape[0]}", f"{t_exact * 1e3:.1f}",
            f"{t_nnls:.2f} (est.)", f"{t_conic:.2f}", f"{t_conic / t_exact:.0f}x", f"{diff:.1e}",
            f"{t_exact / entries * 1e9:.0f}",
        ])
        print(f"support {layout}: exact {t_exact * 1e3:.1f} ms, nnls ~{t_nnls:.2f} s, conic {t_conic:.2f} s, "
              f"ratio {t_conic / t_exact:.0f}x, max diff {diff:.1e}", flush=True)
    return rows


def _selection_rows(n_grid, methods, loads, time_limit):
    import warnings

    from milpgrasp import towing

    rows = []
    for load in loads:
        t0 = time.perf_counter()
        problem = towing.towing_problem("corners", 4, load=load, n_candidates=60, directions=n_grid)
        t_table = time.perf_counter() - t0
        for method in methods:
            options = {"time_limit": time_limit} if method in ("milp", "bnb") else {}
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", towing.LiftWarning)
                p = towing.plan_from_problem(problem, method=method, **options)
            t_plan = time.perf_counter() - t0
            rows.append([
                load, method, problem.n_directions, f"{t_table:.2f}", f"{t_plan:.2f}", p.n_cuts,
                f"{p.margin:.4f}", p.result.status.value, f"{np.degrees(p.mean_elevation):.1f}",
                "yes" if p.can_lift else "no",
            ])
            print(f"plan load {load} {method}: {t_plan:.2f} s, cuts {p.n_cuts}, margin {p.margin:.4f}, "
                  f"mean elevation {np.degrees(p.mean_elevation):.1f} deg, can lift {p.can_lift}", flush=True)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m benchmarks towing", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 vehicles, 384 directions, fewer methods")
    parser.add_argument("--no-write", action="store_true", help="do not rewrite docs/benchmarks.md")
    args = parser.parse_args(argv)
    if args.quick:
        support = _support_rows(20, 2, ("corners",), repeat=3, nnls_entries=400)
        selection = _selection_rows(2, ("saturate+polish",), (0.4, 3.6), time_limit=10.0)
    else:
        support = _support_rows(100, 3, ("center", "triangle", "corners"), repeat=7, nnls_entries=3000)
        selection = _selection_rows(3, ("saturate", "saturate+polish", "greedy", "milp"), (0.4, 3.6), time_limit=60.0)
    body = (
        "Support of the vehicles' wrench sets (eq. 28-30), every candidate against every direction. "
        "`exact`: the vectorised active-set enumeration of the dual least-distance problem (median of repeats); "
        "`nnls`: Lawson-Hanson per entry (timed on a slice, scaled); `conic`: the batched Clarabel SOCP, the "
        "reference (one run); `max abs diff`: the largest difference between exact and conic.\n\n"
        + table(["ropes", "R", "vehicles x directions", "exact (ms)", "nnls (s)", "conic (s)",
                 "conic / exact", "max abs diff", "exact ns/entry"], support)
        + "\n\nPlanning with `towing.plan_from_problem` (60 candidates, k = 4, corners): the table build, then the "
        "selection with the lift check and cutting-direction rounds (`cuts`).\n\n"
        + table(["load", "method", "directions", "table (s)", "plan (s)", "cuts", "margin", "status",
                 "mean elevation (deg)", "can lift"], selection)
    )
    if not args.no_write:
        write_section("towing", body, command="python -m benchmarks towing" + (" --quick" if args.quick else ""))
    return 0
