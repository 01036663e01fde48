"""The selection models as declarative statements a reader can check against the paper.

* :func:`to_cvxpy` ``(problem, relax=False) -> cvxpy.Problem`` (variables in
  ``.var_dict``: ``"z"``, ``"t"``, for Q1 ``"u"``);
* :func:`to_pyomo` ``(problem, relax=False) -> pyomo ConcreteModel`` (components ``z``,
  ``t``, ``margin``, ``cardinality``, for Q1 ``u``, ``assign``, ``link``).

The same models as sparse arrays for highspy are built by
:func:`milpgrasp.solvers._highs.selection_arrays`. cvxpy and Pyomo are imported only when
one of these functions is called; a missing layer raises ImportError saying what to
install.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..problem import SelectionProblem

__all__ = ["to_cvxpy", "to_pyomo"]


def to_cvxpy(problem: SelectionProblem, relax: bool = False) -> Any:
    """The selection model as a :class:`cvxpy.Problem`; see :func:`milpgrasp.modeling.cvxpy_model.to_cvxpy`."""
    from .cvxpy_model import to_cvxpy as build

    return build(problem, relax=relax)


def to_pyomo(problem: SelectionProblem, relax: bool = False) -> Any:
    """The selection model as a Pyomo ``ConcreteModel``; see :func:`milpgrasp.modeling.pyomo_model.to_pyomo`."""
    from .pyomo_model import to_pyomo as build

    return build(problem, relax=relax)
