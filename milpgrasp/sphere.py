"""Direction sets on the unit sphere and their covering-angle bounds.

The sampled quality formulas (9)-(10) and (12)-(13) take a minimum over unit directions
``y``; here the sphere is replaced by a finite set. The paper's scheme
(:func:`sphere_directions`) puts a cell-centred ``n x ... x n`` grid on each of the
``2 * dim`` faces of the cube ``[-1, 1]^dim`` and projects it radially onto the sphere.

:func:`covering_angle` bounds the angle from any unit vector to its nearest grid
direction. The paper's Proposition 2 prints ``sqrt(dim) / (2 n)``, which is too small
(errata 2); :func:`printed_covering_angle` keeps that value only so that the tests can
show that it is exceeded.

Proof of the bound used here. Take a unit vector ``u`` and let ``x = u / ||u||_inf``,
a point on a face of the cube, say ``x_dim = 1``. Its other ``dim - 1`` coordinates lie in
``[-1, 1]``, so the centre ``c`` of the grid cell containing ``x`` differs from ``x`` by at
most ``1 / n`` in each of them: ``||x - c|| <= d = sqrt(dim - 1) / n``. Both points lie on
the hyperplane ``x_dim = 1``, at distance 1 from the origin. In the 2-plane through the
origin, ``x`` and ``c``, the segment ``[x, c]`` lies on a line at distance ``h >= 1`` from the
origin, and a segment of length ``d`` on such a line subtends at most ``2 atan(d / (2 h))
<= 2 atan(d / 2)`` (the subtended angle ``atan(t2 / h) - atan(t1 / h)`` with
``t2 - t1 = d`` is largest for the symmetric position ``t1 = -d / 2``). Hence the angle
between ``u`` and the direction of ``c`` is at most ``2 atan(sqrt(dim - 1) / (2 n))``.
The bound is nearly tight: a unit vector through a face centre (``n`` even) is
``atan(sqrt(dim - 1) / n)`` from its nearest sample.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import product

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import SeedLike, as_float_array, as_rng, check_int
from .tolerances import TOL

__all__ = [
    "sphere_directions",
    "covering_angle",
    "printed_covering_angle",
    "random_directions",
    "fibonacci_directions",
    "as_directions",
]


def _grid(n: int, dim: int) -> NDArray[np.float64]:
    # small grids (the common n = 3..5) are cached; the caller copies
    if 2 * dim * n ** (dim - 1) <= 200_000:
        return _grid_cached(n, dim)
    return _grid_build(n, dim)


@lru_cache(maxsize=16)
def _grid_cached(n: int, dim: int) -> NDArray[np.float64]:
    return _grid_build(n, dim)


def _grid_build(n: int, dim: int) -> NDArray[np.float64]:
    ticks = (2.0 * np.arange(n) + 1.0) / n - 1.0  # cell centres of [-1, 1] cut in n cells
    face = np.array(list(product(ticks, repeat=dim - 1))) if dim > 1 else np.zeros((1, 0))
    face = face.reshape(n ** (dim - 1), dim - 1)
    blocks = []
    for axis in range(dim):
        for sign in (1.0, -1.0):
            block = np.empty((face.shape[0], dim))
            block[:, axis] = sign
            block[:, [a for a in range(dim) if a != axis]] = face
            blocks.append(block)
    out = np.concatenate(blocks, axis=0)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    out.flags.writeable = False
    return out


def sphere_directions(n: int, dim: int) -> NDArray[np.float64]:
    """The paper's direction set: a cell-centred grid on each face of the cube, normalised.

    Parameters
    ----------
    n : int
        Grid resolution per face, ``n >= 1``.
    dim : int
        Dimension of the space, ``dim >= 2`` (3 for planar wrenches, 6 for spatial ones).

    Returns
    -------
    directions : (2 * dim * n ** (dim - 1), dim) float
        Distinct unit rows, faces ordered ``+e_0, -e_0, +e_1, -e_1, ...``, and within a face
        the grid in lexicographic order of the remaining coordinates. A new array each call.

    Notes
    -----
    The rows are distinct: a cell centre has coordinates of absolute value at most
    ``1 - 1/n < 1`` off its face axis, so it lies on exactly one face.

    Examples
    --------
    >>> sphere_directions(4, 6).shape
    (12288, 6)
    >>> sphere_directions(1, 3).tolist()[:2]
    [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]
    """
    return _checked_grid(n, dim).copy()


def _checked_grid(n: int, dim: int, name: str = "n") -> NDArray[np.float64]:
    """The (possibly cached, read-only) grid after validating `n` and `dim`."""
    n = check_int(n, name, low=1)
    dim = check_int(dim, "dim", low=2)
    size = 2 * dim * n ** (dim - 1)
    if size > 50_000_000:
        raise ValueError(f"`{name}`={n} in `dim`={dim} would give {size} directions; choose a smaller `{name}`")
    return _grid(n, dim)


def covering_angle(n: int, dim: int) -> float:
    """A rigorous upper bound on the angle from any unit vector to its nearest grid direction.

    Parameters
    ----------
    n : int
        Grid resolution of :func:`sphere_directions`, ``n >= 1``.
    dim : int
        Dimension, ``dim >= 2``.

    Returns
    -------
    angle : float
        ``2 * atan(sqrt(dim - 1) / (2 n))`` radians (proof in the module docstring; errata 2).

    Examples
    --------
    >>> round(covering_angle(4, 3), 4)
    0.3499
    """
    n = check_int(n, "n", low=1)
    dim = check_int(dim, "dim", low=2)
    return float(2.0 * np.arctan(np.sqrt(dim - 1.0) / (2.0 * n)))


def printed_covering_angle(n: int, dim: int) -> float:
    """The angle printed in the paper's Proposition 2, ``sqrt(dim) / (2 n)``: NOT a valid bound.

    Kept only to document errata 2: for ``dim = 3, n = 4`` it is 0.217 rad, while unit
    vectors exist at 0.339 rad from every grid direction. Use :func:`covering_angle`.
    """
    n = check_int(n, "n", low=1)
    dim = check_int(dim, "dim", low=2)
    return float(np.sqrt(dim) / (2.0 * n))


def random_directions(m: int, dim: int, *, rng: SeedLike = 0) -> NDArray[np.float64]:
    """``m`` independent uniformly distributed unit vectors.

    Parameters
    ----------
    m : int
        Number of directions, ``m >= 1``.
    dim : int
        Dimension, ``dim >= 2``.
    rng : int, numpy.random.Generator or None, default 0
        Seed or generator.

    Returns
    -------
    directions : (m, dim) float
    """
    m = check_int(m, "m", low=1)
    dim = check_int(dim, "dim", low=2)
    gen = as_rng(rng)
    out = gen.normal(size=(m, dim))
    norms = np.linalg.norm(out, axis=1, keepdims=True)
    while np.any(norms < 1e-12):  # probability zero, but never divide by zero
        bad = norms[:, 0] < 1e-12
        out[bad] = gen.normal(size=(int(bad.sum()), dim))
        norms = np.linalg.norm(out, axis=1, keepdims=True)
    return out / norms


def fibonacci_directions(m: int) -> NDArray[np.float64]:
    """``m`` nearly evenly spread unit vectors in 3-D on a Fibonacci (golden-angle) spiral.

    Parameters
    ----------
    m : int
        Number of directions, ``m >= 1``.

    Returns
    -------
    directions : (m, 3) float
        Rows ``(r cos phi, r sin phi, z)`` with ``z = 1 - (2 i + 1) / m`` and
        ``phi = i * pi * (3 - sqrt(5))``.
    """
    m = check_int(m, "m", low=1)
    i = np.arange(m, dtype=np.float64)
    z = 1.0 - (2.0 * i + 1.0) / m
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def as_directions(directions: int | ArrayLike, dim: int, *, name: str = "directions") -> NDArray[np.float64]:
    """Unit direction rows from a grid resolution or an explicit array.

    Parameters
    ----------
    directions : int or (n_directions, dim) array_like
        An int ``n`` means ``sphere_directions(n, dim)``; an array is checked (finite, no
        zero rows) and its rows normalised to unit length.
    dim : int
        Dimension of the space.
    name : str, default "directions"
        Parameter name used in error messages.

    Returns
    -------
    directions : (n_directions, dim) float
        A new array of unit rows.
    """
    out = _directions_view(directions, dim, name=name)
    return out.copy() if not out.flags.writeable else out


def _directions_view(directions: int | ArrayLike, dim: int, *, name: str = "directions") -> NDArray[np.float64]:
    """Like :func:`as_directions`, but a grid resolution returns the shared read-only grid (no copy)."""
    dim = check_int(dim, "dim", low=2)
    if isinstance(directions, (int, np.integer)) and not isinstance(directions, bool):
        if directions < 1:
            raise ValueError(f"`{name}` as a grid resolution must be >= 1, got {directions}")
        return _checked_grid(int(directions), dim, name=name)
    if isinstance(directions, (bool, float, np.floating, str)):
        raise TypeError(f"`{name}` must be a grid resolution (int) or an (n_directions, {dim}) array, "
                        f"got {type(directions).__name__} {directions!r}")
    arr = as_float_array(directions, name, shape=(None, dim))
    if arr.shape[0] == 0:
        raise ValueError(f"`{name}` must hold at least one direction, got shape {arr.shape}")
    norms = np.linalg.norm(arr, axis=1, keepdims=True)
    if np.any(norms <= TOL.zero):
        raise ValueError(f"`{name}` must not contain zero rows")
    return arr / norms
