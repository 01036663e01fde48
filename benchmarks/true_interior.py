"""Benchmark "true_interior": would more rows prune the direction search's interior on the true metric?

The true-metric direction search (``solve(..., "bnb", directions="true")``) proves the level
just above its incumbent's TRUE value, on the grid table plus the rows its separator adds.
For brain k = 11 that level is about 1.01 where the grid optimum is 1.24 (the grid
over-estimates every good set by 15-25%), so the search must exhaust a far lower level than
the grid solve does. This benchmark asks whether a better table could shrink that search:
it runs the level search of the grid table at `--level` (default: the best known true value),
samples the nodes with ``r`` contacts left to choose that the table's top-r test lets
through, and tests each on dense random directions (``--directions``, plus the grid): a
node dies there when some direction ``y`` has ``sum of the selected h_i(y) + the r largest
free h_i(y) - y . x_c`` below the level: the top-r test of a row at ``y`` (each row of a table
is such a direction), so the share killed estimates, from below (a sample of the sphere), what
any table of true-metric rows could prune there. A node no direction kills is part of the
search whatever rows are added.

Frictionless Q∞ only (``h_i(y) = max(0, y . w_i)``). It measures, it does not assert.

Usage::

    python -m benchmarks true_interior [--instances=brain:11] [--level=V] [--rs=6,4,3]
                                       [--nodes=100] [--directions=100000] [--no-write]
"""

import argparse
import time

import numpy as np

from ._report import table, write_section
from ._suite import suite_problem

#: best known true values of the suite (docs/benchmarks.md, sections true_quality_exact and dsearch_true;
#: brain 11: the direction search's set at 166 s of a 180 s true-metric run, 2026-12-24)
BEST_KNOWN = {("brain", 11): 1.0238, ("vase", 11): 1.0587, ("shark", 11): 0.9907, ("gun", 11): 0.9693}


class _NodeSampler:
    """A stand-in for the search's NodeLP that keeps (never prunes) the nodes it is asked about
    with exactly `r` contacts left: the kernel asks it before it evaluates each node with at
    least ``lp_r = r`` left, so the nodes kept are those the search reaches, before its own tests."""

    def __init__(self, k, r, limit):
        self.lp_r = r
        self.k = k
        self.rcount = np.zeros(k + 1, dtype=np.int64)
        self.limit = limit
        self.nodes = []

    def retable(self, tables):
        pass

    def kernel_time(self, nodes, seconds):
        pass

    def tune(self):
        pass

    def check(self, status, level, slack):
        from milpgrasp.solvers.dsearch.codes import SELECTED

        if len(self.nodes) < self.limit and int((status == SELECTED).sum()) == self.k - self.lp_r:
            self.nodes.append(status.copy())
        return False, None


def sample_nodes(problem, level, r, count, seconds=60.0):
    """Nodes with `r` contacts left that the true-metric level search at `level` reaches and that
    pass its table's top-r test (:func:`node_upper_bound` at least `level`), and the rows added.

    The search is the direction search's with a separator as the true-metric loop's: every set it
    finds gets the oracle's worst directions as rows (:func:`milpgrasp.true_quality`), and the search
    goes on over the grown table (the grid table alone lets through nearly every leaf: the grid
    over-estimates the good sets by 15-25%)."""
    from milpgrasp.oracle import true_quality
    from milpgrasp.solvers.dsearch import LevelSearch, Tables, loader, node_upper_bound
    from milpgrasp.solvers.dsearch.codes import EXHAUSTED, FOUND

    loader.start()
    loader.wait(lambda: False)
    tables = Tables(problem.support, problem.offset, problem.k, problem.metric,
                    directions=problem.geometry.directions)
    sampler = _NodeSampler(problem.k, r, 4 * count)
    search = LevelSearch(tables, lp=sampler)
    start = time.perf_counter()
    table, added = problem, 0
    while len(sampler.nodes) < 4 * count and time.perf_counter() - start < seconds:
        code = search.run(level, 2000)
        if code == EXHAUSTED:
            break
        if code == FOUND:
            truth = true_quality(problem, np.sort(search.found), count=8, warn=False)
            grown = table.with_directions(truth.directions)
            m = table.n_directions
            tables = tables.grow(grown.support[m:], grown.offset[m:])
            search.retable(tables)
            table, added = grown, added + grown.n_directions - m
    alive = [s for s in sampler.nodes if node_upper_bound(tables, s) >= level]
    return alive[:count], search.nodes, added


def dense_values(problem, nodes, r, n_directions, seed=0):
    """Each node's smallest ``sum selected + top-r free - offset`` over `n_directions` random unit
    directions and the grid's."""
    from milpgrasp.solvers.dsearch.codes import FREE, SELECTED

    geo = problem.geometry
    rng = np.random.default_rng(seed)
    y = rng.normal(size=(n_directions, geo.dim))
    y = np.vstack([y / np.linalg.norm(y, axis=1, keepdims=True), geo.directions])
    h = np.maximum(0.0, y @ geo.wrenches.T)
    hc = y @ geo.center
    out = []
    for status in nodes:
        base = h[:, status == SELECTED].sum(axis=1)
        free = h[:, status == FREE]
        top = -np.partition(-free, r - 1, axis=1)[:, :r].sum(axis=1)
        out.append(float((base + top - hc).min()))
    return np.array(out)


def main(argv):
    parser = argparse.ArgumentParser(prog="python -m benchmarks true_interior")
    parser.add_argument("--instances", default="brain:11")
    parser.add_argument("--level", type=float, default=None, help="default: the best known true value")
    parser.add_argument("--rs", default="6,4,3", help="contacts left of the nodes sampled")
    parser.add_argument("--nodes", type=int, default=100, help="nodes tested per r")
    parser.add_argument("--directions", type=int, default=100_000, help="random directions of the dense test")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(argv)
    rows = []
    for spec in args.instances.split(","):
        name, k = spec.split(":")
        k = int(k)
        problem = suite_problem(name, k)
        level = args.level if args.level is not None else BEST_KNOWN[(name, k)]
        for r in (int(x) for x in args.rs.split(",")):
            nodes, searched, added = sample_nodes(problem, level, r, args.nodes)
            values = dense_values(problem, nodes, r, args.directions)
            killed = int((values < level).sum())
            quart = np.quantile(values, [0.0, 0.5]) if values.size else [np.nan, np.nan]
            rows.append([f"{name} {k}", f"{level:.4f}", r, len(nodes), searched, added, f"{killed}/{len(nodes)}",
                         f"{quart[0]:.4f}", f"{quart[1]:.4f}"])
            print(" | ".join(map(str, rows[-1])), flush=True)
    body = (
        "Nodes with r contacts left that the true-metric level search (the grid table, the oracle's worst "
        "directions of each set found added as rows) reaches at the level (the best known true value) and "
        "that its top-r test keeps; *killed*: those that some of the dense random directions "
        "(and the grid) would prune, an estimate (from below: a sample, not the whole sphere) of what any table of true-metric rows could prune. "
        "A node none kills stays in the true-metric search whatever rows the separator adds. The sampling "
        "stops after 60 s of search (fewer nodes tested then); the counts do not depend on the machine's load "
        "otherwise.\n\n"
        + table(["instance", "level", "r", "nodes tested", "search nodes", "rows added", "killed by dense directions",
                 "min node value", "median node value"], rows)
    )
    print(body)
    if not args.no_write:
        write_section("true_interior", body, argv=argv)
