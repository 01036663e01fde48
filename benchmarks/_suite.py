"""The paper-like suite shared by the benchmarks: the bundled models, 100 random faces each.

Frictionless contacts at resolution n = 3 (2,916 directions in 6-D), wrenches normalised
by their minimum-volume ellipsoid (``SelectionProblem.from_contacts``'s default).
"""

import time

KS = tuple(range(7, 40, 4))


def suite_contacts(models=None, seed=0):
    """``{name: ContactSet}``: 100 random faces (seed `seed`) of each bundled model."""
    import milpgrasp

    names = milpgrasp.bundled_models() if models is None else models
    return {name: milpgrasp.sample_contacts(milpgrasp.load_object(name), 100, rng=seed) for name in names}


def suite_problem(contacts, name, k, metric="qinf"):
    """The suite instance for model `name` at `k` contacts."""
    from milpgrasp.problem import SelectionProblem

    return SelectionProblem.from_contacts(contacts[name], k, metric=metric, resolution=3)


def timed_solve(problem, method, **options):
    """``(result, wall seconds)`` of one :func:`milpgrasp.solve`."""
    from milpgrasp.solvers import solve

    t0 = time.perf_counter()
    res = solve(problem, method, **options)
    return res, time.perf_counter() - t0


def fmt_proof(res, elapsed):
    """A table cell: the time to proof, or the gap left at the limit ("-" without a run)."""
    if res is None:
        return "-"
    if res.optimal:
        return f"{elapsed:.2f} s"
    return f"gap {res.gap:.2g} @ {elapsed:.0f} s"
