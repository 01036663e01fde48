"""Where a selection problem's table comes from: candidate contacts and their wrench sets.

:func:`contact_table` is the body of :meth:`SelectionProblem.from_contacts
<milpgrasp.SelectionProblem.from_contacts>` (the paper's Sections 3-5): the contacts' wrench
bases (:func:`contact_wrench_bases`), the ellipsoid norm of the disturbances (or of the
contacts' normal wrenches), the disturbance centre with gravity, the direction grid, the
memory estimate (:func:`table_bytes`) and the :class:`ProblemGeometry` that keeps all of it
beside the table for exact re-evaluation and plots. Nothing here knows a
:class:`~milpgrasp.SelectionProblem`: the problem stands on this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._validation import as_float_array, check_bool, check_choice, check_int, check_real

__all__ = ["ProblemGeometry", "contact_table", "contact_wrench_bases", "table_bytes", "METRICS",
           "DEFAULT_MAX_TABLE_BYTES"]

METRICS = ("qinf", "q1")


#: Default memory limit for the support table and its working arrays (1 GiB).
DEFAULT_MAX_TABLE_BYTES = 2**30


def _frozen(arr):
    arr = np.array(arr, dtype=np.float64, copy=True, order="C")
    arr.flags.writeable = False
    return arr


def contact_table(
    contacts: Any,
    k: int,
    *,
    metric: str = "qinf",
    friction: Any = None,
    disturbances: Any = None,
    gravity: Any = None,
    resolution: int = 3,
    directions: Any = None,
    center_of_mass: Any = None,
    normalize: bool = True,
    max_table_bytes: int = DEFAULT_MAX_TABLE_BYTES,
) -> tuple[np.ndarray, np.ndarray, ProblemGeometry]:
    """The support table of candidate contacts and where it came from: ``(support, offset, geometry)``.

    What :meth:`SelectionProblem.from_contacts <milpgrasp.SelectionProblem.from_contacts>`
    builds its problem from; its parameters, checks and messages are that method's (see its
    docstring for the wrench bases, the normalisation and the sign convention).
    """
    from .contacts import ContactSet
    from .ellipsoid import min_volume_ellipsoid, symmetric_factor
    from .friction import FrictionModel, Frictionless, SoftFinger, friction_model
    from .sphere import as_directions, covering_angle

    if not isinstance(contacts, ContactSet):
        raise TypeError(f"`contacts` must be a ContactSet (see sample_contacts), got {type(contacts).__name__}")
    n = len(contacts)
    metric = check_choice(metric, "metric", METRICS)
    k = check_int(k, "k", low=1)
    if k > n:
        raise ValueError(f"`k` must be <= the number of candidate contacts ({n}), got {k}")
    if friction is None:
        friction = Frictionless()
    elif not isinstance(friction, FrictionModel):
        friction = friction_model(friction)
    normalize = check_bool(normalize, "normalize")
    max_table_bytes = check_int(max_table_bytes, "max_table_bytes", low=1)
    space = contacts.dim
    dim = contacts.wrench_dim
    if isinstance(friction, SoftFinger) and space == 2:
        raise ValueError("`friction` SoftFinger needs spatial (3-D) contacts: a torsional moment has no planar wrench")

    if center_of_mass is None:
        center_of_mass = contacts.center_of_mass
    if center_of_mass is None:
        raise ValueError("`center_of_mass` is required when `contacts` carry none (made from user arrays)")
    com = as_float_array(center_of_mass, "center_of_mass", shape=(space,))

    full = contact_wrench_bases(contacts.points - com, contacts.normals, contacts.tangents)
    m = friction.columns(dim)
    bases = full[:, :, :m]

    # gravity: the weight acts at the centre of mass, so it has no torque about it
    g_wrench = np.zeros(dim)
    if gravity is not None:
        if np.ndim(gravity) == 0:
            g = check_real(gravity, "gravity", low=0.0)
            force = np.zeros(space)
            force[-1] = -g
        else:
            force = as_float_array(gravity, "gravity", shape=(space,))
        g_wrench[:space] = force

    if disturbances is not None:
        dist = as_float_array(disturbances, "disturbances", ndim=2)
        if dist.shape[1] != dim:
            raise ValueError(
                f"`disturbances` must be wrenches of dimension {dim} ({'fx, fy, fz, tx, ty, tz' if dim == 6 else 'fx, fy, torque'}), "
                f"got shape {dist.shape}"
            )
        if normalize:
            A, dist_center = _ellipsoid(min_volume_ellipsoid, dist, "disturbances")
        else:
            A, dist_center = np.eye(dim), dist.mean(axis=0)
        fitted_center = dist_center
    else:
        dist_center = np.zeros(dim)
        if normalize:
            # fitted with the torques over the contacts' reach (unit-free: the same fit in any unit of length,
            # where a box 3e7 units across got a norm 3% off its fit in metres), then mapped back
            reach = float(np.linalg.norm(contacts.points - com, axis=1).max())
            unit = np.ones(dim)
            unit[space:] = 1.0 / reach if reach > 0.0 else 1.0
            A_unit, c_unit = _ellipsoid(min_volume_ellipsoid, _fitted_wrenches(bases * unit[:, None], friction),
                                        "contacts", friction, bases.shape[0])
            # (the symmetric A of the same norm, its polar factor: accurate in the torques too however far
            # the reach is from 1, which the SVD was not: a tetrahedron 1e30 across got a bracket half its value)
            A, fitted_center = symmetric_factor(A_unit * unit), c_unit / unit
        else:
            A, fitted_center = np.eye(dim), np.zeros(dim)
    required = -(dist_center + g_wrench)
    x_c = check_centre_in_range(A, required, g_wrench, gravity is not None)

    if directions is None:
        resolution = check_int(resolution, "resolution", low=1)
        n_dirs = 2 * dim * resolution ** (dim - 1)
        what = f"`resolution`={resolution} ({n_dirs} directions in {dim}-D)"
    else:
        n_dirs = None
        what = "`directions`"
    if n_dirs is not None:
        _check_memory(n_dirs, n, dim, friction, max_table_bytes, what)
    dirs = as_directions(resolution if directions is None else directions, dim,
                         name="resolution" if directions is None else "directions")
    _check_memory(len(dirs), n, dim, friction, max_table_bytes, what)

    norm_bases = np.einsum("ab,kbm->kam", A, bases)
    support = friction.support(norm_bases, dirs)
    offset = dirs @ x_c
    angle = covering_angle(resolution, dim) if directions is None else None
    radii = friction.radius(norm_bases)
    top = np.sort(radii)[::-1][:k]
    lipschitz = float(np.linalg.norm(x_c) + (top.sum() if metric == "qinf" else top[0]))  # = lipschitz_for(k, metric)
    geometry = ProblemGeometry(
        directions=_frozen(dirs),
        bases=_frozen(norm_bases),
        raw_bases=_frozen(bases),
        transform=_frozen(A),
        ellipsoid_center=_frozen(fitted_center),
        center=_frozen(x_c),
        required_wrench=_frozen(required),
        gravity_wrench=_frozen(g_wrench),
        friction=friction,
        contacts=contacts,
        face_ids=contacts.face_ids,
        object_name=contacts.name,
        center_of_mass=_frozen(com),
        resolution=None if directions is not None else resolution,
        covering_angle=angle,
        lipschitz=lipschitz,
        radii=_frozen(radii),
        normalized=normalize,
    )
    return support, offset, geometry


@dataclass(frozen=True, eq=False)
class ProblemGeometry:
    """Where a :class:`SelectionProblem`'s table came from (made by :meth:`~SelectionProblem.from_contacts`).

    Attributes
    ----------
    directions : (n_directions, dim) float
        Unit directions ``y_j`` (rows of the table).
    bases : (n_candidates, dim, m) float
        Normalised wrench bases ``A @ basis`` (column 0 the unit normal force).
    raw_bases : (n_candidates, dim, m) float
        The same before normalisation, torques about ``center_of_mass``.
    transform : (dim, dim) float
        The normalisation ``A`` (identity when ``normalized`` is False).
    ellipsoid_center : (dim,) float
        Raw centre ``c`` of the fitted ellipsoid ``{w : ||A (w - c)|| <= 1}`` (of the
        disturbances, or of the contact normal wrenches when none are given; only the
        former moves the disturbance centre).
    center : (dim,) float
        The disturbance centre ``x_c`` in normalised coordinates.
    required_wrench : (dim,) float
        The raw wrench the contacts must supply on average, ``-(c_d + w_g)``.
    gravity_wrench : (dim,) float
        The weight's wrench ``w_g`` (zeros without gravity).
    friction : FrictionModel
    contacts : ContactSet
    face_ids : (n_candidates,) int
    object_name : str or None
    center_of_mass : (dim_space,) float
    resolution : int or None
        Grid resolution (None for explicit directions).
    covering_angle : float or None
        Rigorous covering angle of the grid (:func:`milpgrasp.covering_angle`).
    lipschitz : float
        An upper bound on ``max ||x - x_c||`` over the wrench set of *any* ``k``-subset
        (``k`` and metric as built; :meth:`lipschitz_for` for others): the constant ``L``
        of the certified interval ``[Q - L 2 sin(theta/2), Q]``.
    radii : (n_candidates,) float
        Per-candidate bound on ``max ||x||`` over its normalised wrench set.
    normalized : bool
    """

    directions: np.ndarray
    bases: np.ndarray
    raw_bases: np.ndarray
    transform: np.ndarray
    ellipsoid_center: np.ndarray
    center: np.ndarray
    required_wrench: np.ndarray
    gravity_wrench: np.ndarray
    friction: object
    contacts: object
    face_ids: np.ndarray
    object_name: object
    center_of_mass: np.ndarray
    resolution: object
    covering_angle: object
    lipschitz: float
    radii: np.ndarray
    normalized: bool = True

    def lipschitz_for(self, k: int, metric: str = "qinf") -> float:
        """The bound ``lipschitz`` for any `k`-subset under `metric`.

        ``||x_c|| + sum`` (Q∞) or ``max`` (Q1) of the ``k`` largest per-candidate radii.
        """
        k = check_int(k, "k", low=1, high=len(self.radii))
        metric = check_choice(metric, "metric", METRICS)
        top = np.sort(self.radii)[::-1][:k]
        return float(np.linalg.norm(self.center) + (top.sum() if metric == "qinf" else top[0]))

    @property
    def wrenches(self) -> np.ndarray:
        """(n_candidates, dim) float: normalised wrenches of the unit normal forces."""
        return self.bases[:, :, 0]

    @property
    def dim(self) -> int:
        """Wrench-space dimension (3 planar, 6 spatial)."""
        return self.bases.shape[1]


def contact_wrench_bases(arms: np.ndarray, normals: np.ndarray, tangents: np.ndarray) -> np.ndarray:
    """Raw wrench bases ``(n, dim, m_full)`` of contacts with lever arms `arms`.

    Columns: the unit normal force, the unit tangential forces, and (spatial only) a unit
    torsional moment about the normal, ``(0, n)``.

    Parameters
    ----------
    arms : (n, 2) or (n, 3) float
        ``point - center_of_mass``.
    normals : (n, space) float
    tangents : (n, space - 1, space) float
    """
    forces = np.concatenate([normals[:, None, :], tangents], axis=1)  # (n, c, space)
    if arms.shape[1] == 2:
        torque = arms[:, None, 0] * forces[:, :, 1] - arms[:, None, 1] * forces[:, :, 0]
        wrench = np.concatenate([forces, torque[:, :, None]], axis=2)  # (n, c, 3)
    else:
        torque = np.cross(arms[:, None, :], forces)
        wrench = np.concatenate([forces, torque], axis=2)  # (n, c, 6)
        torsion = np.concatenate([np.zeros_like(normals), normals], axis=1)[:, None, :]
        wrench = np.concatenate([wrench, torsion], axis=1)
    return np.ascontiguousarray(wrench.transpose(0, 2, 1))


#: The contacts' normal wrenches fit the natural norm unless the smallest singular value of their spread is
#: below this fraction of the largest: on a body of revolution (a cylinder, a cone, a bottle) every normal
#: meets the axis, so no normal wrench has a torque about it, and from a mesh stored in float32 the
#: spread there is rounding (about 3e-8 of the rest on a 20-sided cone), which made a norm 1e7 times
#: steeper about that axis and tables whose entries spanned 1e-1 to 1e7.
NORMALS_SPREAD = 1e-6


def check_centre_in_range(A, required, g_wrench, gravity_given):
    """The normalised disturbance centre ``A @ required``; refuse, naming ``gravity`` (when given and it
    alone overflows) or ``disturbances``, a load whose centre is beyond floating-point range in normalised coordinates: every
    offset, margin and Lipschitz constant would overflow (numpy warnings, then inf or nan). Shared by the
    tables of :func:`contact_table` and the grasps of :func:`milpgrasp.scoring.prepare_grasps`."""
    with np.errstate(over="ignore", invalid="ignore"):
        x_c = A @ required
        centre_square = float(np.dot(x_c, x_c))
    if not np.isfinite(centre_square):
        with np.errstate(over="ignore", invalid="ignore"):
            g_part = A @ g_wrench
            gravity_overflows = not np.isfinite(float(np.dot(g_part, g_part)))
        name = "gravity" if gravity_given and gravity_overflows else "disturbances"
        raise ValueError(
            f"`{name}` is too large: it moves the disturbance centre beyond floating-point range "
            f"(|x_c| overflows in normalised wrench coordinates); give loads comparable to the contact wrenches"
        )
    return x_c


def _fitted_wrenches(bases, friction):
    """The wrenches the natural norm's ellipsoid encloses when no disturbances are given.

    The contacts' normal wrenches (``bases[:, :, 0]``), as the paper's norm; where they span the
    wrench space only up to :data:`NORMALS_SPREAD` (the caller gives `bases` with their torques over the
    contacts' reach, so the test is the same in any unit of length: a plate in micrometres was refused
    and in metres was not) and the friction model has tangential (or torsional) columns, the corners
    of each contact's friction box instead: the normal wrench plus and minus ``mu`` times each unit
    tangential wrench (``torsional_mu`` times the torsional one),
    which a frictional contact can apply and which span the torques about the axis. Frictionless
    contacts so flat raise ValueError: no set of them holds the object (a norm fitted to rounding
    would be steeper than ``1 / NORMALS_SPREAD`` about that axis and make every table value noise).
    """
    normals = bases[:, :, 0]
    m = bases.shape[2]
    spread = normals - normals.mean(axis=0)
    sing = np.linalg.svd(spread, compute_uv=False)
    if sing.size == spread.shape[1] and sing[-1] >= NORMALS_SPREAD * sing[0]:
        return normals
    if m == 1:
        ratio = float(sing[-1] / sing[0]) if sing.size == spread.shape[1] and sing[0] > 0 else 0.0
        few = normals.shape[0] <= normals.shape[1]
        raise ValueError(
            "the normal wrenches of `contacts` do not span the wrench space, so they define no ellipsoid "
            + (f"norm ({normals.shape[0]} contacts are too few in a {normals.shape[1]}-D wrench space); give "
               "more contacts, or pass `disturbances` or normalize=False" if few else
               f"norm (their least spread is {ratio:.1e} of their largest: every normal meets one point or axis, "
               "a ball or a body of revolution, and frictionless contacts there hold no set); choose a friction "
               "model, or pass `disturbances` or normalize=False")
        )
    scales = friction._scales(m) if hasattr(friction, "_scales") else np.full(m - 1, float(getattr(friction, "mu", 0.0)))
    corners = [normals]
    for j in range(1, m):
        for sign in (1.0, -1.0):
            corners.append(normals + sign * scales[j - 1] * bases[:, :, j])
    return np.concatenate(corners)


def _ellipsoid(mve, points, name, friction=None, count=None):
    try:
        return mve(points)
    except ValueError as exc:
        if name == "contacts":
            import re

            # (the ellipsoid's own hint, `regularize`, is not this caller's: say what the contacts lack)
            flat = re.search(r"affine subspace of dimension \d+ < \d+", str(exc))
            why = flat.group(0) if flat else str(exc)
            frictionless = friction is None or getattr(friction, "name", "") == "frictionless"
            what = "normal wrenches" if frictionless else "wrenches (with their friction boxes)"
            raise ValueError(
                f"the {what} of `contacts` ({count} of them) do not span the wrench space, so they define no "
                f"ellipsoid norm (they span an {why}): give more contacts, or more varied ones, or pass "
                "`disturbances` or normalize=False"
                + (" (frictionless contacts whose normals all meet one point or axis hold no set: choose a "
                   "friction model)" if frictionless else "")
            ) from None
        raise ValueError(f"`disturbances` define no ellipsoid: {exc}") from None


def table_bytes(n_directions: int, n_candidates: int, dim: int, friction: Any) -> int:
    """Estimated peak bytes of building a support table: directions, table and work arrays."""
    work = 1
    if getattr(friction, "name", "") == "pyramid":
        work = 2 * int(getattr(friction, "edges", 4))
    elif getattr(friction, "name", "") != "frictionless":
        work = 2 * friction.columns(dim)
    return 8 * int(n_directions) * (int(n_candidates) * (1 + work) + 2 * dim)


def _format_bytes(b):
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if b >= size:
            return f"{b / size:.3g} {unit}"
    return f"{b} bytes"


def _check_memory(n_dirs, n_candidates, dim, friction, limit, what):
    need = table_bytes(n_dirs, n_candidates, dim, friction)
    if need > limit:
        raise ValueError(
            f"{what} needs about {_format_bytes(need)} for the support table of {n_candidates} candidates, "
            f"above the limit of {_format_bytes(limit)} (`max_table_bytes`); use a smaller resolution"
        )
