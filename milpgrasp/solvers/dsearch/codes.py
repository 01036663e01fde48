"""The constants shared by the compiled kernels and the Python side of the direction search.

Kept apart from :mod:`.kernels` so that the Python side can name them without importing
numba (the kernels are loaded in the background, :mod:`.loader`).
"""

__all__ = [
    "FREE", "SELECTED", "EXCLUDED", "EXHAUSTED", "FOUND", "BUDGET", "LPCHECK", "I_SP", "I_EXPAND", "I_NODES",
    "I_NSEL", "I_KILL", "I_PAIR_CUTS", "I_LPOK", "I_LP_CUTS", "N_IST", "N_KILLERS", "N_TIGHT", "N_PACK",
]

FREE, SELECTED, EXCLUDED = 0, 1, 2
EXHAUSTED, FOUND, BUDGET = 0, 1, 2
LPCHECK = 3  # the node to evaluate next has many contacts left: the caller checks its LP first

# ist indices
I_SP = 0  # levels on the stack
I_EXPAND = 1  # 1 when the current node still has to be evaluated
I_NODES = 2  # node evaluations so far
I_NSEL = 3  # selected candidates (forced ones included)
I_KILL = 4  # next slot of the killer ring
I_PAIR_CUTS = 5  # nodes killed by the antipodal joint test only
I_LPOK = 6  # 1 when the caller's LP check kept the node to evaluate next
I_LP_CUTS = 7  # nodes pruned by the caller's LP check
N_IST = 8

N_KILLERS = 16  # directions that pruned recently, tried first
N_TIGHT = 64  # rows counted exactly for branching, besides the killers and the parent's row
N_PACK = 32  # Q1: rows in the disjoint packing bound
