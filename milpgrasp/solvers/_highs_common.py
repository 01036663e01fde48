"""What the HiGHS-backed exact methods share: ``"milp"``, ``"cover"``, ``"cvxpy"``, ``"pyomo"``.

Their options' check, the gaps handed to HiGHS, the conflict rows of a model, and the
result's tail: HiGHS's answer rounded to a k-set (SATURATE standing in), its bound capped
by the trivial bound and the status decided on the re-evaluated margin.
"""

import time

import numpy as np

from .._validation import check_bool, check_int, check_real
from ..report import make_result
from ..result import Status, gap_closed
from . import _highs
from .saturate import saturate_indices

__all__ = ["trivial_bound", "finish_highs_result", "stopped_before_highs", "check_limits", "highs_gaps",
           "with_conflict_rows", "HIGHS_SLACK"]


def trivial_bound(problem):
    """A cheap valid upper bound on the optimal margin: :meth:`SelectionProblem.trivial_bound`."""
    return problem.trivial_bound()


def stopped_before_highs(problem, work, factor, stop, what, *, method, start_time, rel_gap, abs_gap):
    """The result of a HiGHS route that `stop` (a :class:`_highs.Stopped`) ended before HiGHS ran.

    `work` is `problem` rescaled by `factor` (:func:`_highs.scaled_for_highs`); the result has
    the warm start (SATURATE) and the trivial bound, in `problem`'s scale.
    """
    result = finish_highs_result(work, None, None, stop.status, f"{stop.reason} {what}", method=method,
                                 start_time=start_time, rel_gap=rel_gap, abs_gap=abs_gap / factor)
    return _highs.unscaled_result(problem, result, factor, start_time=start_time, work=work)


def check_limits(time_limit, rel_gap, abs_gap, threads, verbose):
    """Validate the options every HiGHS-backed method shares."""
    if time_limit is not None:
        time_limit = check_real(time_limit, "time_limit", low=0.0)
    rel_gap = check_real(rel_gap, "rel_gap", low=0.0)
    abs_gap = check_real(abs_gap, "abs_gap", low=0.0)
    if threads is not None:
        threads = check_int(threads, "threads", low=1)
    verbose = check_bool(verbose, "verbose")
    return time_limit, rel_gap, abs_gap, threads, verbose


def highs_gaps(problem, rel_gap, abs_gap):
    """``(mip_rel_gap, mip_abs_gap)`` for HiGHS such that HiGHS's gap test implies milpgrasp's.

    HiGHS divides its gap by ``max(1, |objective|)``, milpgrasp by ``max(|bound|,
    |margin|)`` (:func:`milpgrasp.result.relative_gap`): for margins below 1 HiGHS's
    test is the looser one, and a run HiGHS calls optimal would end HEURISTIC here. The
    relative gap is therefore shrunk by the SATURATE margin (a lower bound on the
    optimum) when that is below 1; ``"milp"`` re-runs HiGHS instead.
    """
    floor = problem.margin(saturate_indices(problem))
    if 0.0 < floor < 1.0:
        return rel_gap * floor, abs_gap
    return rel_gap, abs_gap


def _gap_closed(margin, bound, rel_gap, abs_gap):
    return bound is not None and np.isfinite(bound) and gap_closed(margin, bound, rel_gap, abs_gap)


def with_conflict_rows(model, problem):
    """`model` (a :class:`_highs.LinearModel`) with one row ``z_i + z_j <= 1`` per conflict of `problem`.

    The rows are appended after the model's own; `model` itself is returned when the
    problem has no conflicts.
    """
    import scipy.sparse as sp

    pairs = problem.conflicts
    if not pairs.shape[0]:
        return model
    m = pairs.shape[0]
    z0 = model.z.start or 0
    rows = sp.csr_matrix(
        (np.ones(2 * m), (np.repeat(np.arange(m), 2), (pairs + z0).ravel())), shape=(m, model.n_cols)
    )
    matrix = sp.vstack([model.matrix, rows], format="csc")
    matrix.sort_indices()
    return _highs.LinearModel(
        cost=model.cost, col_lower=model.col_lower, col_upper=model.col_upper, integrality=model.integrality,
        matrix=matrix, row_lower=np.concatenate([model.row_lower, np.full(m, -_highs.INF)]),
        row_upper=np.concatenate([model.row_upper, np.ones(m)]), z=model.z, t=model.t, u=model.u,
    )


def _top_k(values, k):
    """The k indices with the largest values (a MILP incumbent rounded to a k-set)."""
    values = np.asarray(values, dtype=np.float64)
    order = np.argsort(-values, kind="stable")
    return np.sort(order[:k])


# HiGHS proves its bounds only up to its feasibility tolerances (1e-6 on rows and on
# integrality, scaled by the objective's size): a bound within this of the exactly
# re-evaluated margin is no evidence of a better set.
HIGHS_SLACK = 1e-6


def _lift_bound(bound, margin, *, closed):
    """Lift a HiGHS bound that is within its tolerance of the margin (or, when HiGHS
    declared the gap closed, within its tolerance above it) to the margin."""
    slack = HIGHS_SLACK * max(1.0, abs(margin))
    if margin - slack <= bound < margin or (closed and margin <= bound <= margin + slack):
        return margin
    return bound


#: Seconds the SATURATE stand-in of a solve stopped by its limit or Ctrl-C may take (its
#: bisection ends with the best set so far): 1 s of a full one on a 2,000 x 3,000 table
#: came on top of a 3 s limit.
_STAND_IN_SECONDS = 0.25


def finish_highs_result(
    problem, z, bound, status, message, *, method, start_time, rel_gap, abs_gap, nodes=0, prefix=""
):
    """A :class:`SelectionResult` from what a modelling layer got back from HiGHS.

    The shared tail of ``"cvxpy"`` and ``"pyomo"``: `z` (HiGHS's selection values, or
    None without a solution) is rounded to its ``k`` largest entries; without one the
    SATURATE set stands in (its bisection cut to :data:`_STAND_IN_SECONDS` when the solve
    was stopped). `status` and `message` are those of
    :func:`milpgrasp.solvers._highs.run_highs` (or of the guard that stopped the solve
    before HiGHS ran). The bound is HiGHS's dual bound capped by :func:`trivial_bound`
    (the trivial bound alone when HiGHS did not answer, or when :data:`_highs.STATUS_TABLE`
    says its bound is no proof: out of memory, an error); the status is OPTIMAL only when
    milpgrasp's gap test holds on the re-evaluated margin.
    """
    if prefix:
        message = f"{prefix}; {message}"
    until = time.perf_counter() + _STAND_IN_SECONDS

    def late():  # stopped by its limit or Ctrl-C: the stand-in's bisection is cut short
        return time.perf_counter() >= until

    stop = late if status in (Status.TIME_LIMIT, Status.INTERRUPTED) else None
    selected = problem.check_selection(saturate_indices(problem, stop=stop))
    margin = problem.margin(selected)
    if z is not None and np.all(np.isfinite(np.asarray(z, dtype=np.float64))):
        candidate = _top_k(np.asarray(z, dtype=np.float64).ravel(), problem.k)
        if not problem.feasible(candidate):
            message += "; HiGHS's set, rounded, violates a conflict: the SATURATE set stands in"
        elif problem.margin(candidate) >= margin:
            selected, margin = problem.check_selection(candidate), problem.margin(candidate)
        else:
            message += "; the SATURATE set beats HiGHS's"
    else:
        message += "; no HiGHS solution, the SATURATE set stands in"
    upper = trivial_bound(problem)
    if status in _highs.PROVEN_STATUSES and bound is not None and np.isfinite(bound):
        upper = min(upper, float(bound))
    upper = _lift_bound(upper, margin, closed=status is Status.OPTIMAL)
    if _gap_closed(margin, upper, rel_gap, abs_gap):
        status = Status.OPTIMAL
    elif status is Status.OPTIMAL or status is None:
        message += "; gap not proven on the re-evaluated margin"
        status = Status.HEURISTIC
    elapsed = time.perf_counter() - start_time
    return make_result(
        problem,
        selected,
        method=method,
        status=status,
        start_time=start_time,
        bound=upper,
        message=message,
        nodes=max(int(nodes or 0), 0),
        history=((elapsed, margin, max(upper, margin)),),
    )


def _solution(x):
    sol = _highs.highspy.HighsSolution()
    sol.col_value = np.asarray(x, dtype=np.float64)
    sol.value_valid = True
    return sol


def _monotone(history):
    out = []
    best, bound = -np.inf, np.inf
    for t, inc, b in sorted(history, key=lambda h: h[0]):
        best = max(best, inc)
        bound = min(bound, b)
        out.append((t, best, max(bound, best)))
    return out
