"""The open frontier of a stopped direction search, as sub-problems of its own.

A depth-first search stopped at a level ``T`` has ruled out part of its sub-problem (no
set there reaches ``T``) and left the rest open. The open rest, read off the stack of a
:class:`~.search.LevelSearch`, is a few nodes, each given by its fixings:

* at each stack level ``d`` whose node has children not yet taken, the node with its
  children up to and including the current one excluded (the untaken siblings along the
  current path, together with the children the node's branching had found dead, which
  are cheap to rule out again);
* the current node when it awaits its evaluation.

These nodes are pairwise disjoint: the node of level ``d`` excludes the candidate the path
takes there, the deeper ones include it. With the part ruled out they partition the
sub-problem: a set of level ``d``'s node whose first member in that row's child order is
one of the children before the current one lies in a finished child (ruled out), one
whose first member is the current child lies deeper on the path, and any other lies in
level ``d``'s open node. So a search of the frontier nodes finishes the proof, and no
node already explored is explored again (a cluster task hands the frontier back to the
driver instead of its whole subtree, :mod:`milpgrasp.solvers.cluster`).

Most frontier nodes lie deep on the path, with few contacts left to choose: searching one as
a task of its own would cost more in set-up (its table, its LP) than its search.
:func:`settle` gives each a short search on the tables at hand first, at the same level: a
node it exhausts is ruled out; one it does not finish is handed back whole (at most those
few evaluations are searched again).
"""

import numpy as np

from . import codes
from .codes import EXCLUDED, FREE, SELECTED

__all__ = ["frontier", "settle"]

#: node evaluations a stopped search spends on each of its frontier nodes (:func:`settle`)
SETTLE_NODES = 200


def frontier(search):
    """The open nodes of a stopped `search` (module docstring), with an upper bound on each.

    Parameters
    ----------
    search : LevelSearch
        Stopped between kernel calls (a budget, a time limit, a set found).

    Returns
    -------
    list of (include, exclude, bound)
        ``include`` and ``exclude`` (int arrays, the search's columns, sorted) fix the
        node's candidates IN and OUT, the search's own fixings included; ``bound``
        (:func:`~.search.node_upper_bound`) bounds the margin of every k-set of the node.
        Empty when the search is exhausted.
    """
    from .search import node_upper_bound

    if search.exhausted:
        return []
    ist = search.ist
    include = [int(i) for i in search.include]
    exclude = [int(i) for i in search.exclude]
    out = []

    def node(inc, exc):
        status = np.full(search.tables.n_candidates, FREE, dtype=np.int8)
        status[np.asarray(exc, dtype=np.int64)] = EXCLUDED
        status[np.asarray(inc, dtype=np.int64)] = SELECTED
        return (np.sort(np.asarray(inc, dtype=np.int64)), np.sort(np.asarray(exc, dtype=np.int64)),
                node_upper_bound(search.tables, status))

    for d in range(int(ist[codes.I_SP])):
        c = int(search.chi[d])
        kids = [int(i) for i in search.children[d, : int(search.nch[d])]]
        if c + 1 < len(kids):
            out.append(node(include, exclude + kids[: c + 1]))
        if c < 0:  # a node just branched, no child taken: its open node above holds all of it
            return out
        exclude += kids[:c]
        include.append(kids[c])
    if ist[codes.I_EXPAND] == 1:
        out.append(node(include, exclude))
    return out


def settle(tables, nodes, level, *, budget=SETTLE_NODES):
    """Frontier `nodes` after a short search of each at `level` on `tables`.

    Parameters
    ----------
    tables : Tables
        The stopped search's tables.
    nodes : list of (include, exclude, bound)
        Its frontier (:func:`frontier`).
    level : float
        The level it searched at.
    budget : int
        Node evaluations per node at most (no node LPs).

    Returns
    -------
    kept : list of (include, exclude, bound)
        The nodes not ruled out: a node whose bound is below `level` and one its short search
        exhausted are dropped; the others are kept whole (the short search's own frontier
        would multiply the nodes, each a task: gun k = 11 made 148 tasks so, against 25; at
        most `budget` evaluations are searched again).
    evaluated : int
        Node evaluations spent.
    """
    from .codes import EXHAUSTED
    from .search import LevelSearch

    kept, evaluated = [], 0
    for include, exclude, bound in nodes:
        if bound < level:
            continue
        search = LevelSearch(tables, include, exclude)
        code = search.run(level, budget)
        evaluated += search.nodes
        if code != EXHAUSTED:
            kept.append((include, exclude, bound))
    return kept, evaluated
