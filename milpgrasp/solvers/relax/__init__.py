"""The relaxation kit under the two exact searches (methods "bnb" and "dsearch").

Both bound a node -- candidates forced in (GOOD), forced out (BAD), the rest free -- by the
LP relaxation of the max-min model over generated rows; neither imports the other for it:

- :mod:`.lp`: :class:`CardinalityLP`, the persistent warm-started highspy LP;
- :mod:`.rows`: the row families of the two metrics and :class:`RowPool`, the rows in the LP;
- :mod:`.bounds`: the Lagrangian bounds of a node, of its children and of its fixings;
- :mod:`.node`: the node state codes, the one row-generated node-LP loop
  (:func:`solve_node`), the LP rounding, and :func:`root_bound` (the whole problem's LP bound).
"""

from .bounds import child_bounds, forced_bounds, lagrangian_bound
from .lp import CardinalityLP, LPSolution
from .node import BAD, FREE, GOOD, NodeLPRun, NodeRound, lp_order, lp_rounding, root_bound, solve_node
from .rows import RowPool, row_family

__all__ = ["BAD", "FREE", "GOOD", "CardinalityLP", "LPSolution", "NodeLPRun", "NodeRound", "RowPool",
           "child_bounds", "forced_bounds", "lagrangian_bound", "lp_order", "lp_rounding", "root_bound",
           "row_family", "solve_node"]
