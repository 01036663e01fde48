"""Compiled swap evaluation of the polish for ``"qinf"`` tables (numba, ``cache=True``).

:func:`swap_margins` fills the same matrix as the numpy loop of
:func:`milpgrasp.solvers.polish.polish_indices` wherever it matters: the margin of every swap
``(o, i)`` whose margin reaches the current one is computed exactly, with the same floating
point operations (``(v_j - H[j, o]) + H[j, i]``, minimised over the rows); a swap that falls
below it is abandoned at the first row that shows so and gets that row's value (still below
the current margin, so it can neither improve nor tie). The rows where the set is weakest
are visited first, so most swaps are abandoned after a few rows. The kernels read the table
row by row (``support[j, :]``), as it is stored, so no transposed copy is made.
"""

import numpy as np
from numba import njit

@njit(cache=True)
def set_values(support, offset, sel, out):
    """``out[j] = -offset[j] + sum_t support[j, sel[t]]``, summed in the order of `sel` (as numpy's
    ``-offset + support.T[sel].sum(axis=0)``, to the last bit)."""
    for j in range(support.shape[0]):
        acc = support[j, sel[0]]
        for t in range(1, sel.shape[0]):
            acc += support[j, sel[t]]
        out[j] = -offset[j] + acc


@njit(cache=True)
def swap_margins(support, v, order, outs, ins, margin, out):
    """``out[r, c]`` = margin of ``S - outs[r] + ins[c]`` when it is ``>= margin``, else a value below.

    Every swap starts alive; the rows are visited in `order`, and at each row every live
    swap's running minimum is updated; a swap whose minimum falls below `margin` dies there.
    The weakest rows of the set come first, and they kill most swaps at once.

    Parameters
    ----------
    support : (n_rows, n_candidates) float64
        The table.
    v : (n_rows,) float64
        Per-row values of the current set (offsets included).
    order : (n_rows,) int64
        The rows in the order they are visited (the weakest of `v` first; any permutation
        gives the same result).
    outs, ins : (n_outs,), (n_ins,) int64
        Candidates leaving and entering.
    margin : float
    out : (n_outs, n_ins) float64
    """
    n_rows = v.shape[0]
    n_ins = ins.shape[0]
    n_pairs = outs.shape[0] * n_ins
    alive = np.empty(n_pairs, dtype=np.int64)
    col_out = np.empty(n_pairs, dtype=np.int64)
    col_in = np.empty(n_pairs, dtype=np.int64)
    m = np.full(n_pairs, np.inf)
    for p in range(n_pairs):
        alive[p] = p
        col_out[p] = outs[p // n_ins]
        col_in[p] = ins[p % n_ins]
    n_alive = n_pairs
    for t in range(n_rows):
        if n_alive == 0:
            break
        j = order[t]
        vj = v[j]
        row = support[j]
        a = 0
        while a < n_alive:
            p = alive[a]
            x = (vj - row[col_out[p]]) + row[col_in[p]]
            if x < m[p]:
                m[p] = x
                if x < margin:  # below: abandoned
                    n_alive -= 1
                    alive[a] = alive[n_alive]
                    continue
            a += 1
    for p in range(n_pairs):
        out[p // n_ins, p % n_ins] = m[p]
