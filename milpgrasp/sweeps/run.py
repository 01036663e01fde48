"""One run of a sweep, executed in a worker: the problem (cached per process), the solve,
and the row that records them with the versions of the software.
"""

from __future__ import annotations

import os
import platform
import socket
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..instances import problem_from_model
from .config import SETTING_FIELDS, _accepted_options, parse_friction, run_key

if TYPE_CHECKING:
    from ..problem import SelectionProblem

__all__ = ["build_problem", "run_one"]

# (model, seed, metric, friction, gravity, candidates, resolution) -> the problem at k = 1
_CACHE: dict[tuple[Any, ...], SelectionProblem] = {}
_CACHE_LOCK = threading.Lock()
_CACHE_SIZE = 8
_VERSIONS: dict[str, str] | None = None


def _versions() -> dict[str, str]:
    global _VERSIONS
    if _VERSIONS is None:
        import scipy

        from .. import __version__

        out = {"milpgrasp": __version__, "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__}
        from importlib.metadata import PackageNotFoundError, version

        for dist in ("highspy", "cvxpy", "pyomo"):
            try:
                out[dist] = version(dist)
            except PackageNotFoundError:  # pragma: no cover - dependencies
                pass
        commit = _git_commit()
        if commit:
            out["milpgrasp_commit"] = commit
        _VERSIONS = out
    return dict(_VERSIONS)


def _git_commit() -> str | None:
    """The checkout's commit (with ``+dirty`` when the package files differ), or None."""
    import subprocess

    here = Path(__file__).resolve().parent.parent  # the package, not only milpgrasp/sweeps
    try:
        head = subprocess.run(["git", "rev-parse", "--short=10", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=here, capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def _friction_settings(text: str) -> dict[str, Any]:
    """The friction keywords of :func:`~milpgrasp.problem_from_model` for a sweep's friction
    setting such as ``"pyramid:0.3:4"`` (see :func:`~milpgrasp.sweeps.parse_friction`)."""
    kind, params = parse_friction(text)
    if kind == "frictionless":
        return {"friction": kind}
    if kind == "coulomb":
        return {"friction": kind, "mu": params[0]}
    if kind == "pyramid":
        return {"friction": kind, "mu": params[0], "edges": params[1]}
    return {"friction": kind, "mu": params[0], "torsional_mu": params[1]}


def build_problem(
    model: str,
    *,
    k: int,
    seed: int = 0,
    metric: str = "qinf",
    friction: str = "frictionless",
    gravity: float = 0.0,
    candidates: int = 100,
    resolution: int = 3,
) -> SelectionProblem:
    """The :class:`~milpgrasp.SelectionProblem` of one run.

    :func:`milpgrasp.problem_from_model` with the run's settings (``n_candidates`` =
    `candidates`, the paper's random faces with ``seed``; `friction` a sweep friction
    setting, see :func:`~milpgrasp.sweeps.parse_friction`). Tables are cached per process
    (the k-independent part), so a worker that runs several k or methods on one instance
    builds it once.
    """
    cache_key = (model, seed, metric, friction, float(gravity), candidates, resolution)
    with _CACHE_LOCK:
        base = _CACHE.get(cache_key)
    if base is None:
        base = problem_from_model(
            model,
            k=1,
            n_candidates=candidates,
            metric=metric,
            gravity=gravity or None,
            resolution=resolution,
            seed=seed,
            **_friction_settings(friction),
        )
        with _CACHE_LOCK:
            if len(_CACHE) >= _CACHE_SIZE:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[cache_key] = base
    return base.with_k(k)


_WORKER_READY = False
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _init_worker(threads: int = 1) -> None:
    """Once per worker process: the thread settings every run of this worker uses.

    Local workers are spawned with ``OMP/OPENBLAS/MKL_NUM_THREADS = threads`` in their
    environment (see :func:`~milpgrasp.sweeps.run_sweep`), so BLAS reads the limit when numpy loads; here
    the variables are only filled in where missing, for the solvers' own subprocesses.
    HiGHS gets ``threads`` through each method's ``threads`` option (see :func:`run_one`).
    """
    global _WORKER_READY
    if _WORKER_READY:
        return
    for var in _THREAD_VARS:
        os.environ.setdefault(var, str(threads))
    _WORKER_READY = True


def run_one(settings: Mapping[str, Any], *, threads: int = 1) -> dict[str, Any]:
    """Run one sweep row from its settings dict; returns the row (a dict).

    A run that raises is recorded, not propagated: its row has status ``"error"`` and
    the exception in ``message``. Methods that accept ``threads`` get `threads` unless
    the sweep sets it; with ``threads=1`` the branch-and-bound searches alone
    (``race=None``: its raced search would be a second process) and the friction oracle runs its
    certificates on one thread (:class:`milpgrasp._threads.one_thread`); methods that accept
    ``rng`` get the run's seed.
    """
    _init_worker(threads)
    from .._threads import one_thread
    from ..solvers import solve

    settings = {f: settings[f] for f in SETTING_FIELDS}
    row: dict[str, Any] = {"key": run_key(settings), **settings}
    start = time.perf_counter()
    try:
        problem = build_problem(
            settings["model"],
            k=settings["k"],
            seed=settings["seed"],
            metric=settings["metric"],
            friction=settings["friction"],
            gravity=settings["gravity"],
            candidates=settings["candidates"],
            resolution=settings["resolution"],
        )
        build_time = time.perf_counter() - start
        opts = dict(settings["options"])
        accepted = _accepted_options(settings["method"])
        if "threads" in accepted:
            opts.setdefault("threads", threads)
        if "race" in accepted and threads < 2:
            opts.setdefault("race", None)  # bnb's raced search is a second process
        if "rng" in accepted:
            opts.setdefault("rng", settings["seed"])
        if "verbose" in accepted:
            opts.setdefault("verbose", False)
        with one_thread(threads < 2):  # the friction oracle's certificates too (the same results)
            result = solve(problem, settings["method"], **opts).to_dict()
        result.pop("method")
        row.update(result)
        row["build_time"] = build_time
        row["n_directions"] = problem.n_directions
    except Exception as exc:  # a failed run is a result of the sweep
        return _error_row(settings, exc, time.perf_counter() - start)
    return _stamp(row)


def _stamp(row: dict[str, Any]) -> dict[str, Any]:
    row["versions"] = _versions()
    row["host"] = socket.gethostname()
    row["finished"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    return row


def _error_row(settings: Mapping[str, Any], exc: BaseException | str, wall_time: float) -> dict[str, Any]:
    """The row of a run that failed with `exc` (an exception, or a message string)."""
    settings = {f: settings[f] for f in SETTING_FIELDS}
    message = exc if isinstance(exc, str) else f"{type(exc).__name__}: {exc}"
    row: dict[str, Any] = {"key": run_key(settings), **settings}
    row.update(
        selected=None,
        quality=None,
        margin=None,
        grid_margin=None,
        objective=None,
        bound=None,
        gap=None,
        status="error",
        message=message,
        nodes=0,
        wall_time=wall_time,
        history=[],
    )
    return _stamp(row)
