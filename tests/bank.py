"""A shared bank of small selection problems with known structure, for every solver's tests.

Each entry is ``(name, SelectionProblem)``. The bank is deterministic (fixed seeds) and
small enough for brute force (at most a few thousand k-subsets). Later modules extend it
with mesh- and friction-derived instances; keep every instance brute-forceable.
"""

import numpy as np

from milpgrasp.problem import SelectionProblem


def random_table(seed, n_directions=40, n_candidates=10, k=3, metric="qinf", *, offset_scale=0.0, ties=False):
    """A random 'wrench-like' table: positive parts of unit directions against random vectors."""
    rng = np.random.default_rng(seed)
    dim = 4
    y = rng.normal(size=(n_directions, dim))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    w = rng.normal(size=(dim, n_candidates))
    support = np.maximum(y @ w, 0.0)
    if ties:
        support = np.round(support, 1)
        support[:, 1] = support[:, 0]  # two identical candidates
    offset = offset_scale * (y @ rng.normal(size=dim))
    return SelectionProblem.from_table(support, k, metric=metric, offset=offset)


def random_bank():
    """Random tables for both metrics: plain, with ties, with an offset, unreachable centre."""
    bank = []
    for metric in ("qinf", "q1"):
        for seed in range(6):
            k = 2 + seed % 4
            bank.append((f"random-{metric}-{seed}", random_table(seed, k=k, metric=metric)))
        for seed in range(3):
            bank.append((f"ties-{metric}-{seed}", random_table(100 + seed, k=3, metric=metric, ties=True)))
        for seed in range(3):
            bank.append((f"offset-{metric}-{seed}", random_table(200 + seed, k=4, metric=metric, offset_scale=0.3)))
        # a large offset: no k-set reaches the disturbance centre, every margin is negative
        bank.append((f"unreachable-{metric}", random_table(300, k=3, metric=metric, offset_scale=50.0)))
    return bank


def bank():
    """Every instance of the shared bank (extended as geometric front ends land)."""
    return random_bank()
