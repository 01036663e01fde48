"""Friction models: the wrench set W_i of one contact and its support function.

Every model works on a *wrench basis* per contact, ``basis`` of shape
``(n_contacts, dim, m)``: column 0 is the object wrench of a unit normal force, columns
``1 .. m-1`` the wrenches of unit tangential forces (one column for planar objects, two for
spatial ones), and for :class:`SoftFinger` the last column is the wrench of a unit
torsional moment about the normal. In the paper's notation ``G_i = [G_perp | G_par]``.

``W_i = {G_i f : f in F}`` where ``F`` is the model's set of admissible contact forces, always
truncated at a unit normal component ``f_perp <= 1`` (the effort budget of eqs. (20)-(21)):

* :class:`Frictionless`: ``F = {(f_perp, 0) : 0 <= f_perp <= 1}``, so ``W_i = [0, G_perp]``.
* :class:`Coulomb`: ``||f_par|| <= mu f_perp <= mu``. Its support function is the corrected
  eq. (21) (errata 1) ``h(y) = max(0, y.G_perp + mu ||G_par^T y||)``: the printed condition
  "if y.G_perp > 0" drops the directions the cone reaches although its axis does not.
* :class:`PyramidFriction`: the cone replaced by a pyramid with ``edges`` edges, inscribed
  (edge length ``mu``, inside the cone) or circumscribed (edge length ``mu / cos(pi/edges)``,
  containing it), so that inner <= Coulomb <= outer for every direction.
* :class:`SoftFinger`: elliptic soft-finger model
  ``||(f_par / mu, tau / torsional_mu)|| <= f_perp <= 1`` with ``tau`` the torsional moment,
  whose support is ``max(0, y.G_perp + ||(mu G_par^T y, torsional_mu G_tau^T y)||)``.

``support(basis, directions)`` returns the table ``H[j, i] = h_{W_i}(y_j)``,
``(n_directions, n_contacts)``, nonnegative because ``0 in W_i``. Polyhedral models also give
``generators(basis)`` with ``W_i = ConvexHull(0, generators[i])``, used for exact quality.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import as_float_array, check_bool, check_choice, check_int, check_real
from .sphere import _directions_view

__all__ = [
    "FrictionModel",
    "PolytopeSets",
    "ConeSets",
    "Frictionless",
    "Coulomb",
    "PyramidFriction",
    "SoftFinger",
    "friction_model",
    "FRICTION_MODELS",
]

#: The largest friction coefficient taken: a cone's tangential columns are ``mu`` times the normal one, and
#: beyond this the normal part's rounding (``1e-16 mu``) reaches the oracle's tolerances (at ``mu`` 1e155 its
#: squares overflow). No contact comes near it: this much friction is infinite friction to any grasp.
MU_MAX = 1e4
#: The most pyramid edges taken (the tables and the critical friction's kernels hold ``edges`` columns per
#: contact; 30,000 ran out of memory where 1,024 is already a cone to 5e-6).
EDGES_MAX = 1024


def _as_basis(basis: ArrayLike, min_columns: int, max_columns: int | None = None, *, model: str) -> NDArray[np.float64]:
    arr = as_float_array(basis, "basis", ndim=(2, 3))
    if arr.ndim == 2:  # (n_contacts, dim): one column per contact (frictionless generators)
        arr = arr[:, :, None]
    n_contacts, dim, m = arr.shape
    if dim < 2:
        raise ValueError(f"`basis` must have dim >= 2 wrench coordinates (axis 1), got shape {arr.shape}")
    if m < min_columns or (max_columns is not None and m > max_columns):
        want = f"{min_columns}" if max_columns == min_columns else (
            f">= {min_columns}" if max_columns is None else f"{min_columns}..{max_columns}")
        raise ValueError(
            f"`basis` for {model} must have {want} columns (axis 2: normal, tangential"
            f"{', torsional' if model == 'SoftFinger' else ''}), got shape {arr.shape}"
        )
    return arr


def _as_dirs(directions: int | ArrayLike, dim: int) -> NDArray[np.float64]:
    return _directions_view(directions, dim)  # read-only shared grid for a resolution: no copy


def _blocks(basis: NDArray[np.float64]) -> NDArray[np.float64]:
    """Basis columns grouped by column: ``(dim, m * n_contacts)``, column ``c * n + i`` = ``basis[i, :, c]``."""
    n_contacts, dim, m = basis.shape
    return np.ascontiguousarray(basis.transpose(1, 2, 0).reshape(dim, m * n_contacts))


# OpenBLAS runs a matrix product on several threads once m * n * k exceeds about 2.6e5; on a
# loaded machine a descheduled helper thread then stalls the call for a whole time slice
# (measured: 23 ms instead of 0.12 ms for 12,288 x 6 @ 6 x 20). Products are therefore done in
# row blocks small enough to stay single-threaded, which is as fast when the machine is idle.
_SINGLE_THREAD_WORK = 200_000

#: ``fill(P, out)``: writes the support of one block of projections ``P`` into ``out``.
_Fill = Callable[[NDArray[np.float64], NDArray[np.float64]], None]


def _block_rows(n_cols: int, inner: int) -> int:
    return max(16, _SINGLE_THREAD_WORK // max(1, n_cols * inner))


def matmul_rows(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a @ b`` for a tall ``a`` (rows, inner) and a small ``b`` (inner, cols), in row blocks."""
    out = np.empty((a.shape[0], b.shape[1]))
    rows = _block_rows(b.shape[1], b.shape[0])
    for start in range(0, a.shape[0], rows):
        np.matmul(a[start:start + rows], b, out=out[start:start + rows])
    return out


def _chunked(dirs: NDArray[np.float64], flat: NDArray[np.float64], n_out: int, fill: _Fill) -> NDArray[np.float64]:
    """Evaluate ``fill(P, out)`` on row blocks of directions, ``P = dirs[block] @ flat``.

    One matrix product per block; the blocking keeps the products single-threaded (see
    above) and avoids allocating the full ``(n_directions, m * n_contacts)`` projections.
    """
    out = np.empty((dirs.shape[0], n_out))
    rows = _block_rows(flat.shape[1], flat.shape[0])
    for start in range(0, dirs.shape[0], rows):
        block = dirs[start:start + rows] @ flat
        fill(block, out[start:start + rows])
    return out


def _cone_support(basis: NDArray[np.float64], dirs: NDArray[np.float64], scales: ArrayLike) -> NDArray[np.float64]:
    """``max(0, y.G_0 + ||(s_c y.G_c)_c||)``: scaled columns 1..m-1, computed in place per chunk."""
    n = basis.shape[0]
    m = basis.shape[2]
    sq = np.asarray(scales, dtype=np.float64) ** 2
    flat = _blocks(basis)

    def fill(p: NDArray[np.float64], o: NDArray[np.float64]) -> None:
        np.multiply(p[:, n:2 * n], p[:, n:2 * n], out=o)
        if sq[0] != 1.0:
            o *= sq[0]
        tmp = np.empty_like(o)
        for c in range(2, m):
            np.multiply(p[:, c * n:(c + 1) * n], p[:, c * n:(c + 1) * n], out=tmp)
            if sq[c - 1] != 1.0:
                tmp *= sq[c - 1]
            o += tmp
        np.sqrt(o, out=o)
        o += p[:, :n]
        np.maximum(o, 0.0, out=o)

    return _chunked(dirs, flat, n, fill)


@dataclass(frozen=True)
class PolytopeSets:
    """Polytope wrench sets ``W_i = conv(0, vertices[i])``, as :meth:`FrictionModel.wrench_sets` describes them.

    Attributes
    ----------
    vertices : (n_contacts, n_gen, dim) float
        The vertices other than the origin.
    edges : (n_edges, dim) float
        Directions parallel to every edge of every ``W_i`` (a superset is fine: the facets of a
        Minkowski sum are orthogonal to ``dim - 1`` of them).
    """

    vertices: NDArray[np.float64]
    edges: NDArray[np.float64]


@dataclass(frozen=True)
class ConeSets:
    """Truncated second-order cones ``W_i = {axis[i] s + tangential[i] u : |u| <= s <= 1}``.

    The support is ``h_i(y) = max(0, y . axis[i] + |tangential[i]^T y|)``.

    Attributes
    ----------
    axis : (n_contacts, dim) float
        The wrench of a unit normal force.
    tangential : (n_contacts, dim, q) float
        The scaled tangential (and torsional) wrench columns.
    """

    axis: NDArray[np.float64]
    tangential: NDArray[np.float64]


def _polygon_edges(vertices: NDArray[np.float64]) -> NDArray[np.float64]:
    """Edge directions of pyramids ``conv(0, vertices[i])`` whose base vertices run round a polygon."""
    k, g, dim = vertices.shape
    apex = vertices.reshape(-1, dim)
    if g == 1:
        return apex
    if g == 2:
        return np.vstack([apex, vertices[:, 0] - vertices[:, 1]])
    base = np.roll(vertices, -1, axis=1) - vertices  # (k, g, dim)
    if g % 2 == 0:
        base = base[:, : g // 2]  # a centrally symmetric polygon: opposite edges are parallel
    return np.vstack([apex, base.reshape(-1, dim)])


class FrictionModel:
    """Base class: a friction model maps wrench bases to support tables.

    Attributes
    ----------
    name : str
        Registry name.
    min_columns : int
        Fewest basis columns the model uses.
    polyhedral : bool
        Whether ``W_i`` is a polytope with :meth:`generators`.
    """

    name: ClassVar[str] = "base"
    min_columns: ClassVar[int] = 1
    max_columns: ClassVar[int | None] = None
    polyhedral: ClassVar[bool] = False

    def columns(self, dim: int) -> int:
        """Number of basis columns this model expects for wrench dimension `dim` (3 planar, 6 spatial)."""
        dim = check_int(dim, "dim", low=2)
        tangential = 1 if dim <= 3 else 2
        return self._columns(tangential)

    def _columns(self, tangential: int) -> int:
        return 1 + tangential

    def _support(self, b: NDArray[np.float64], dirs: NDArray[np.float64]) -> NDArray[np.float64]:
        raise NotImplementedError(f"{type(self).__name__} does not define its support function")

    def _radius(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        raise NotImplementedError(f"{type(self).__name__} does not define its radius")

    def generators(self, basis: ArrayLike) -> NDArray[np.float64]:
        """Generators ``(n_contacts, n_gen, dim)`` with ``W_i = ConvexHull(0, generators[i])``.

        Only the polyhedral models (``polyhedral = True``) have them; the others raise TypeError.
        """
        raise TypeError(f"{type(self).__name__} is not polyhedral: its wrench sets have no finite generators")

    def wrench_sets(self, basis: ArrayLike) -> PolytopeSets | ConeSets:
        """What the true-quality oracle needs to know of the wrench sets of `basis`.

        A new wrench-set model is one subclass: its support function (``_support``) and this
        description (polytope vertices with their edge directions, or second-order cones).

        Parameters
        ----------
        basis : (n_contacts, dim, m) float

        Returns
        -------
        PolytopeSets or ConeSets
        """
        raise TypeError(f"{type(self).__name__} does not describe its wrench sets (no `wrench_sets`): no oracle for it")

    def check_basis(self, basis: ArrayLike) -> NDArray[np.float64]:
        """Return `basis` as a float ``(n_contacts, dim, m)`` array, or raise ValueError."""
        return _as_basis(basis, self.min_columns, self.max_columns, model=type(self).__name__)

    def support(self, basis: ArrayLike, directions: int | ArrayLike) -> NDArray[np.float64]:
        """Support table ``H[j, i] = h_{W_i}(y_j)``.

        Parameters
        ----------
        basis : (n_contacts, dim, m) float
            Wrench bases (see the module docstring).
        directions : int or (n_directions, dim) float
            Unit directions, or a grid resolution for :func:`milpgrasp.sphere_directions`.

        Returns
        -------
        support : (n_directions, n_contacts) float
            Nonnegative.
        """
        b = self.check_basis(basis)
        dirs = _as_dirs(directions, b.shape[1])
        return self._support(b, dirs)

    def radius(self, basis: ArrayLike) -> NDArray[np.float64]:
        """Upper bound on ``max ||x||`` over each ``W_i``, shape ``(n_contacts,)``."""
        b = self.check_basis(basis)
        return self._radius(b)


@dataclass(frozen=True)
class Frictionless(FrictionModel):
    """No friction: a contact pushes along its normal only, ``W_i = [0, G_perp]``.

    Only column 0 of the basis is used (extra columns are ignored), and a 2-D array of
    generators ``(n_contacts, dim)`` is accepted as well.
    """

    name = "frictionless"
    min_columns = 1
    polyhedral = True

    def _columns(self, tangential: int) -> int:
        return 1

    def _support(self, b: NDArray[np.float64], dirs: NDArray[np.float64]) -> NDArray[np.float64]:
        table = matmul_rows(dirs, np.ascontiguousarray(b[:, :, 0].T))
        return np.maximum(table, 0.0, out=table)

    def _radius(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.linalg.norm(b[:, :, 0], axis=1)

    def generators(self, basis: ArrayLike) -> NDArray[np.float64]:
        """Vertices other than the origin: ``(n_contacts, 1, dim)``, the normal wrenches."""
        b = self.check_basis(basis)
        return np.ascontiguousarray(b[:, :, 0][:, None, :])

    def wrench_sets(self, basis: ArrayLike) -> PolytopeSets:
        """The segments ``[0, G_perp]``: their vertices are their edges."""
        verts = self.generators(basis)
        return PolytopeSets(verts, verts[:, 0, :])


@dataclass(frozen=True)
class Coulomb(FrictionModel):
    """Coulomb friction cone ``||f_par|| <= mu f_perp``, truncated at ``f_perp <= 1``.

    Parameters
    ----------
    mu : float
        Friction coefficient, ``0 <= mu <= MU_MAX`` (1e4).

    Notes
    -----
    Support (corrected eq. (21), errata 1): ``h(y) = max(0, y.G_perp + mu ||G_par^T y||)``.
    Any number ``m - 1 >= 1`` of tangential columns is accepted.
    """

    mu: float = 0.5
    name = "coulomb"
    min_columns = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", check_real(self.mu, "mu", low=0.0, high=MU_MAX))

    def _support(self, b: NDArray[np.float64], dirs: NDArray[np.float64]) -> NDArray[np.float64]:
        return _cone_support(b, dirs, np.full(b.shape[2] - 1, self.mu))

    def _radius(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.linalg.norm(b[:, :, 0], axis=1) + self.mu * np.linalg.norm(b[:, :, 1:], ord=2, axis=(1, 2))

    def wrench_sets(self, basis: ArrayLike) -> ConeSets:
        """Cones with axis ``G_perp`` and tangential columns ``mu G_par``."""
        b = self.check_basis(basis)
        return ConeSets(np.ascontiguousarray(b[:, :, 0]), np.ascontiguousarray(b[:, :, 1:] * self.mu))


@dataclass(frozen=True)
class PyramidFriction(FrictionModel):
    """Polyhedral approximation of the Coulomb cone with `edges` edges.

    Parameters
    ----------
    mu : float
        Friction coefficient, ``0 <= mu <= MU_MAX`` (1e4).
    edges : int, default 4
        Number of pyramid edges, ``3 <= edges <= EDGES_MAX`` (1,024) (spatial contacts, two tangential columns).
    inscribed : bool, default True
        Inscribed pyramid (edges ``G_perp + mu (cos a_k G_1 + sin a_k G_2)``,
        ``a_k = 2 pi k / edges``: inside the cone), or circumscribed (edge length
        ``mu / cos(pi / edges)``: its faces touch the cone, so it contains it).

    Notes
    -----
    With a single tangential column (planar contacts) the cone is exactly the two edges
    ``G_perp +- mu G_1``; `edges` and `inscribed` then make no difference.
    """

    mu: float = 0.5
    edges: int = 4
    inscribed: bool = True
    name = "pyramid"
    min_columns = 2
    max_columns = 3
    polyhedral = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", check_real(self.mu, "mu", low=0.0, high=MU_MAX))
        object.__setattr__(self, "edges", check_int(self.edges, "edges", low=3, high=EDGES_MAX))
        object.__setattr__(self, "inscribed", check_bool(self.inscribed, "inscribed"))

    @property
    def edge_length(self) -> float:
        """Tangential length of each edge per unit normal force."""
        return self.mu if self.inscribed else self.mu / np.cos(np.pi / self.edges)

    def _coefficients(self, m: int) -> NDArray[np.float64]:
        """``(n_gen, m)`` force coordinates of the edges (unit normal component)."""
        if m == 2:
            return np.array([[1.0, self.mu], [1.0, -self.mu]])
        a = 2.0 * np.pi * np.arange(self.edges) / self.edges
        r = self.edge_length
        return np.column_stack([np.ones(self.edges), r * np.cos(a), r * np.sin(a)])

    def generators(self, basis: ArrayLike) -> NDArray[np.float64]:
        """Edge wrenches ``(n_contacts, n_gen, dim)``: ``W_i = ConvexHull(0, generators[i])``."""
        b = self.check_basis(basis)
        coef = self._coefficients(b.shape[2])
        return np.einsum("idm,gm->igd", b, coef)

    def _support(self, b: NDArray[np.float64], dirs: NDArray[np.float64]) -> NDArray[np.float64]:
        gens = self.generators(b)  # (n, g, dim)
        n, g, dim = gens.shape
        flat = np.ascontiguousarray(gens.transpose(2, 1, 0).reshape(dim, g * n))  # column e * n + i

        def fill(p: NDArray[np.float64], o: NDArray[np.float64]) -> None:
            np.maximum(p[:, :n], 0.0, out=o)
            for e in range(1, g):
                np.maximum(o, p[:, e * n:(e + 1) * n], out=o)

        return _chunked(dirs, flat, n, fill)

    def _radius(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.linalg.norm(self.generators(b), axis=2).max(axis=1)

    def wrench_sets(self, basis: ArrayLike) -> PolytopeSets:
        """The pyramids ``conv(0, generators)``; edges: the generators and the sides of the base polygon."""
        verts = self.generators(basis)
        return PolytopeSets(verts, _polygon_edges(verts))


@dataclass(frozen=True)
class SoftFinger(FrictionModel):
    """Elliptic soft-finger model: friction plus a torsional moment about the normal.

    Parameters
    ----------
    mu : float
        Tangential friction coefficient, ``0 <= mu <= MU_MAX`` (1e4).
    torsional_mu : float
        Torsional coefficient (a length in the basis' units: the largest torsional moment
        per unit normal force when there is no tangential force), ``>= 0``.

    Notes
    -----
    Basis columns: 0 normal, ``1 .. m-2`` tangential, ``m-1`` the wrench of a unit
    torsional moment. Admissible forces ``||(f_par / mu, tau / torsional_mu)|| <= f_perp <= 1``
    (a zero coefficient forbids that component). Support:
    ``h(y) = max(0, y.G_perp + ||(mu G_par^T y, torsional_mu G_tau^T y)||)``.
    """

    mu: float = 0.5
    torsional_mu: float = 0.1
    name = "soft"
    min_columns = 3

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", check_real(self.mu, "mu", low=0.0, high=MU_MAX))
        object.__setattr__(self, "torsional_mu", check_real(self.torsional_mu, "torsional_mu", low=0.0))

    def _columns(self, tangential: int) -> int:
        return 2 + tangential

    def _scales(self, m: int) -> NDArray[np.float64]:
        return np.concatenate([np.full(m - 2, self.mu), [self.torsional_mu]])

    def _support(self, b: NDArray[np.float64], dirs: NDArray[np.float64]) -> NDArray[np.float64]:
        return _cone_support(b, dirs, self._scales(b.shape[2]))

    def _radius(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        scaled = b[:, :, 1:] * self._scales(b.shape[2])
        return np.linalg.norm(b[:, :, 0], axis=1) + np.linalg.norm(scaled, ord=2, axis=(1, 2))

    def wrench_sets(self, basis: ArrayLike) -> ConeSets:
        """Cones with axis ``G_perp`` and columns ``(mu G_par, torsional_mu G_tau)``."""
        b = self.check_basis(basis)
        return ConeSets(np.ascontiguousarray(b[:, :, 0]), np.ascontiguousarray(b[:, :, 1:] * self._scales(b.shape[2])))


FRICTION_MODELS = ("frictionless", "none", "coulomb", "pyramid", "soft", "softfinger")


def friction_model(
    name: str | FrictionModel,
    *,
    mu: float = 0.5,
    edges: int = 4,
    inscribed: bool = True,
    torsional_mu: float = 0.1,
) -> FrictionModel:
    """A friction model from its name (for the command line and configuration files).

    Parameters
    ----------
    name : {"frictionless", "none", "coulomb", "pyramid", "soft", "softfinger"} or FrictionModel
        A model instance is returned unchanged.
    mu, edges, inscribed, torsional_mu
        Passed to the model that uses them.

    Returns
    -------
    model : FrictionModel

    Examples
    --------
    >>> friction_model("coulomb", mu=0.3)
    Coulomb(mu=0.3)
    """
    if isinstance(name, FrictionModel):
        return name
    if not isinstance(name, str):
        raise TypeError(f"`name` must be a friction model name or a FrictionModel, got {type(name).__name__}")
    key = check_choice(name, "name", FRICTION_MODELS)
    if key in ("frictionless", "none"):
        return Frictionless()
    if key == "coulomb":
        return Coulomb(mu)
    if key == "pyramid":
        return PyramidFriction(mu, edges, inscribed)
    return SoftFinger(mu, torsional_mu)
