"""A node of the search: which candidates are forced in (GOOD) and out (BAD)."""

from typing import NamedTuple

import numpy as np

__all__ = ["FREE", "GOOD", "BAD", "Node"]

from ..relax.node import BAD, FREE, GOOD  # the kit's state codes


class Node(NamedTuple):
    """One region of k-sets: the queue holds these, and the search processes one at a time.

    Attributes
    ----------
    bound : float
        An upper bound on the margin of every k-set of the node.
    state : (n_candidates,) int8
        FREE, GOOD or BAD per candidate; never changed in place once in a node.
    depth : int
        Branchings from the root.
    basis : tuple or None
        A stored LP basis to warm-start from (the parent's).
    order : (m,) int or None
        None for a node of Algorithm 3 (its MAYBE order comes from its own LP); for a
        *remainder* -- the union of a node's children ``i, i+1, ...`` -- the inherited
        MAYBE order under ``inherit_order=True`` (None by default: it is ordered afresh).
    reuse : (z, g, lam_b) or None
        The node's LP solution when it is already known (from the parent's LP or its
        strong branching), so that its first LP solve is skipped.
    trial : (int, int) or None
        The hand-off trial the node belongs to (:mod:`.search`): ``(threshold, arm)`` of
        the node with at most ``threshold`` contacts left that it descends from, where arm
        ``0`` is settled by the LP search and ``1`` by the direction search; None above
        the threshold. The node's processing time is charged to that trial.
    """

    bound: float
    state: np.ndarray
    depth: int
    basis: tuple | None = None
    order: np.ndarray | None = None
    reuse: tuple | None = None
    trial: tuple | None = None
