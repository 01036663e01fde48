"""Solver comparison sweeps: objects x k x methods x seeds x settings, resumable.

A *sweep* is the Cartesian product of a few lists of settings (models, k, methods,
seeds, metrics, friction models, gravity magnitudes) at a fixed number of candidate
contacts and direction resolution. Every finished run is appended at once to a JSON-lines
file, one row per run, flushed and fsynced; the row carries its settings, a stable run
key (a hash of the settings), the result (quality, margin, bound, gap, status, nodes,
wall time, anytime history, selected set) and the versions of the software that produced
it. Running the same sweep again skips the runs whose key is already in the file, so a
sweep killed at any moment loses at most the runs that were in flight; a torn last line
(the writer killed in the middle of a row) is detected and cut off before resuming.

Runs go to local worker processes (:class:`concurrent.futures.ProcessPoolExecutor`) by
default, or to a Dask distributed cluster with ``scheduler=ADDRESS``. Only the parent
process writes the results file.

Configuration files
-------------------
A sweep can be read from TOML (Python >= 3.11) or JSON with these keys, all optional
except ``models``, ``k`` and ``methods``::

    models      = ["airplane", "brain"]   # bundled model names, mesh paths, or "random-table"
    k           = "7:39:4"                # list of ints, an int, or "start:stop:step" (stop inclusive)
    methods     = ["saturate", "bnb"]     # names from milpgrasp.methods()
    seeds       = [0]                     # candidate sample (and randomised methods') seeds
    metrics     = ["qinf"]                # "qinf" and/or "q1"
    frictions   = ["frictionless"]        # "frictionless", "coulomb:MU", "pyramid:MU:EDGES", "softfinger:MU:TORSION"
    gravity     = [0.0]                   # gravity magnitudes in units of the disturbance scale (0 = none)
    candidates  = 100                     # candidate contacts per instance
    resolution  = 3                       # direction grid resolution n (2*6*n^5 directions in 6-D)
    results     = "results.jsonl"         # where rows go (the command line may override it)

    [options]                             # options for every method that accepts them
    time_limit = 60
    [options.bnb]                         # options for one method (each must be accepted)
    rel_gap = 1e-4

The model ``"random-table"`` is a synthetic instance that needs no mesh: ``candidates``
random frictionless 6-D wrenches (standard normal) against as many random unit directions
as the grid of the given resolution has, with the support ``max(0, y . w)``; gravity
shifts the disturbance centre by ``gravity`` along +z force (the contacts must push up
against a weight along -z, as in :meth:`SelectionProblem.from_contacts`).

Examples
--------
>>> from milpgrasp.bench import Sweep, run_sweep, read_results
>>> sweep = Sweep(models=["random-table"], k=[3, 4], methods=["saturate"], candidates=12, resolution=2)
>>> len(sweep.runs())
2
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import itertools
import json
import os
import platform
import socket
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._validation import check_bool, check_choice, check_int, check_real
from .problem import METRICS

__all__ = [
    "Sweep",
    "RunSpec",
    "load_config",
    "parse_k",
    "parse_friction",
    "build_problem",
    "run_one",
    "run_sweep",
    "read_results",
    "repair_results",
    "run_key",
    "ProgressBar",
    "SYNTHETIC_MODELS",
]

SYNTHETIC_MODELS = ("random-table",)

# settings that identify a run (and are hashed into its key), in column order
SETTING_FIELDS = ("model", "k", "method", "seed", "metric", "friction", "gravity", "candidates", "resolution", "options")
_CONFIG_KEYS = (
    "models",
    "k",
    "methods",
    "seeds",
    "metrics",
    "frictions",
    "gravity",
    "candidates",
    "resolution",
    "options",
    "results",
)


# --------------------------------------------------------------------------------------
# settings
# --------------------------------------------------------------------------------------
def parse_k(value, name="k", *, low=1):
    """A list of k values from an int, a list of ints, ``"7,11,15"`` or ``"7:39:4"``.

    In ``"start:stop:step"`` the stop is inclusive (the paper's k = 7..39 step 4 is
    ``"7:39:4"``); ``"start:stop"`` steps by 1.
    """
    if isinstance(value, str):
        text = value.strip()
        try:
            if ":" in text:
                parts = [int(p) for p in text.split(":")]
                if len(parts) not in (2, 3):
                    raise ValueError
                start, stop = parts[0], parts[1]
                step = parts[2] if len(parts) == 3 else 1
                if step < 1 or stop < start:
                    raise ValueError
                out = list(range(start, stop + 1, step))
            else:
                out = [int(p) for p in text.split(",") if p.strip()]
        except ValueError:
            raise ValueError(
                f"`{name}` must be a list of integers, 'a,b,c' or 'start:stop:step' with start <= stop "
                f"and step >= 1; got {value!r}"
            ) from None
    elif isinstance(value, (list, tuple)):
        out = [check_int(v, name, low=low) for v in value]
    else:
        out = [check_int(value, name, low=low)]
    if not out:
        raise ValueError(f"`{name}` must hold at least one value, got {value!r}")
    for v in out:
        check_int(v, name, low=low)
    return out


_FRICTION_ARITY = {"frictionless": 0, "coulomb": 1, "pyramid": 2, "softfinger": 2}


def parse_friction(text):
    """``(kind, params)`` from a friction setting such as ``"coulomb:0.5"``.

    Accepted: ``"frictionless"``, ``"coulomb:MU"``, ``"pyramid:MU:EDGES"``,
    ``"softfinger:MU:TORSIONAL_MU"``.
    """
    if not isinstance(text, str):
        raise TypeError(f"`frictions` entries must be strings such as 'coulomb:0.5', got {text!r}")
    kind, *params = text.strip().lower().split(":")
    if kind not in _FRICTION_ARITY or len(params) != _FRICTION_ARITY[kind]:
        raise ValueError(
            "`frictions` entries must be 'frictionless', 'coulomb:MU', 'pyramid:MU:EDGES' or "
            f"'softfinger:MU:TORSIONAL_MU'; got {text!r}"
        )
    try:
        values = [float(p) for p in params]
    except ValueError:
        raise ValueError(f"`frictions` entry {text!r}: parameters must be numbers") from None
    if values and (values[0] < 0 or not np.isfinite(values[0])):
        raise ValueError(f"`frictions` entry {text!r}: mu must be >= 0")
    if kind == "pyramid":
        if values[1] != int(values[1]) or values[1] < 3:
            raise ValueError(f"`frictions` entry {text!r}: edges must be an integer >= 3")
        values[1] = int(values[1])
    return kind, tuple(values)


def _friction_model(text):
    kind, params = parse_friction(text)
    from . import friction as fr

    if kind == "frictionless":
        return fr.Frictionless()
    if kind == "coulomb":
        return fr.Coulomb(params[0])
    if kind == "pyramid":
        return fr.PyramidFriction(params[0], params[1])
    return fr.SoftFinger(params[0], params[1])


def run_key(settings):
    """A stable 16-hex-digit key of a run's settings (order of keys does not matter)."""
    canon = json.dumps({f: settings[f] for f in SETTING_FIELDS}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canon.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class RunSpec:
    """The settings of one run of a sweep."""

    model: str
    k: int
    method: str
    seed: int
    metric: str
    friction: str
    gravity: float
    candidates: int
    resolution: int
    options: dict = field(default_factory=dict, hash=False, compare=False)

    def settings(self):
        """The settings as a JSON-ready dictionary (the columns that identify the run)."""
        return {
            "model": self.model,
            "k": self.k,
            "method": self.method,
            "seed": self.seed,
            "metric": self.metric,
            "friction": self.friction,
            "gravity": self.gravity,
            "candidates": self.candidates,
            "resolution": self.resolution,
            "options": dict(sorted(self.options.items())),
        }

    @property
    def key(self):
        """The run key, :func:`run_key` of :meth:`settings`."""
        return run_key(self.settings())

    def label(self):
        """A short human-readable description."""
        extra = []
        if self.metric != "qinf":
            extra.append(self.metric)
        if self.friction != "frictionless":
            extra.append(self.friction)
        if self.gravity:
            extra.append(f"g={self.gravity:g}")
        tail = (" " + " ".join(extra)) if extra else ""
        return f"{self.model} k={self.k} {self.method} seed={self.seed}{tail}"


def _as_list(value, name, kind):
    if isinstance(value, str) and kind is str:
        items = [v.strip() for v in value.split(",") if v.strip()]
    elif isinstance(value, (list, tuple)):
        items = list(value)
    else:
        items = [value]
    if not items:
        raise ValueError(f"`{name}` must hold at least one value")
    return items


def _method_function(method):
    from . import solvers

    try:
        return solvers._resolve(method)
    except ImportError as exc:
        raise ImportError(f"method {method!r} is registered but its module cannot be imported: {exc}") from None


def _accepted_options(method):
    from .solvers import method_options

    _method_function(method)  # a registered method whose module cannot be imported is refused here
    return set(method_options(method))


def _known_models():
    try:
        from .objects import bundled_models
    except ImportError:
        return list(SYNTHETIC_MODELS)
    return list(bundled_models()) + list(SYNTHETIC_MODELS)


class Sweep:
    """A sweep: the product of settings lists, validated before any run.

    Parameters
    ----------
    models : list of str
        Bundled model names (:func:`milpgrasp.bundled_models`), mesh file paths, or
        ``"random-table"`` (a synthetic instance, see the module docstring).
    k : list of int or str
        Numbers of contacts; see :func:`parse_k` for the string forms.
    methods : list of str
        Method names from :func:`milpgrasp.methods`.
    seeds : list of int, default [0]
        Seeds of the candidate sample; randomised methods get the same seed as ``rng``.
    metrics : list of {"qinf", "q1"}, default ["qinf"]
    frictions : list of str, default ["frictionless"]
        See :func:`parse_friction`.
    gravity : list of float, default [0.0]
        Gravity magnitudes (0 = no gravity), passed to
        :meth:`SelectionProblem.from_contacts`.
    candidates : int, default 100
        Candidate contacts per instance.
    resolution : int, default 3
        Direction grid resolution.
    options : dict, optional
        Method options: plain keys apply to every method that accepts them (at least one
        must), a nested dict under a method's name applies to that method (every key must
        be accepted by it).

    Raises
    ------
    ValueError
        Unknown methods, models, metrics or friction settings, k above ``candidates``,
        options no method accepts.
    """

    def __init__(
        self,
        models,
        k,
        methods,
        *,
        seeds=(0,),
        metrics=("qinf",),
        frictions=("frictionless",),
        gravity=(0.0,),
        candidates=100,
        resolution=3,
        options=None,
    ):
        from . import solvers

        self.candidates = check_int(candidates, "candidates", low=1)
        self.resolution = check_int(resolution, "resolution", low=1)
        self.k = parse_k(k)
        too_big = [v for v in self.k if v > self.candidates]
        if too_big:
            raise ValueError(f"`k` must be <= candidates={self.candidates}; got {too_big}")
        self.methods = [str(m).strip().lower() for m in _as_list(methods, "methods", str)]
        registry = solvers.methods()
        unknown = [m for m in self.methods if m not in registry]
        if unknown:
            raise ValueError(
                f"unknown method(s) {', '.join(map(repr, unknown))} in `methods`; valid: {', '.join(map(repr, registry))}"
            )
        self.models = [str(m).strip() for m in _as_list(models, "models", str)]
        known = _known_models()
        bad = [m for m in self.models if m not in known and not Path(m).is_file()]
        if bad:
            raise ValueError(
                f"unknown model(s) {', '.join(map(repr, bad))} in `models`: neither a bundled model nor a "
                f"mesh file; bundled: {', '.join(map(repr, known))}"
            )
        self.seeds = parse_k(seeds, "seeds", low=0)
        self.metrics = [check_choice(m.strip() if isinstance(m, str) else m, "metrics", METRICS) for m in _as_list(metrics, "metrics", str)]
        self.frictions = [str(f).strip().lower() for f in _as_list(frictions, "frictions", str)]
        for f in self.frictions:
            parse_friction(f)
        grav = gravity.split(",") if isinstance(gravity, str) else _as_list(gravity, "gravity", float)
        try:
            grav = [float(g) for g in grav]
        except (TypeError, ValueError):
            raise ValueError(f"`gravity` must be a list of numbers, got {gravity!r}") from None
        self.gravity = [check_real(g, "gravity", low=0.0) for g in grav]
        synthetic_friction = [m for m in self.models if m in SYNTHETIC_MODELS]
        if synthetic_friction and any(f != "frictionless" for f in self.frictions):
            raise ValueError("`frictions`: the synthetic model 'random-table' is frictionless only")
        self.options = self._check_options(options or {})

    def _check_options(self, options):
        if not isinstance(options, dict):
            raise ValueError(f"`options` must be a table/dict of method options, got {options!r}")
        accepted = {m: _accepted_options(m) for m in self.methods}
        common = {k: v for k, v in options.items() if not isinstance(v, dict)}
        per_method = {k: v for k, v in options.items() if isinstance(v, dict)}
        for name, opts in per_method.items():
            if name not in self.methods:
                raise ValueError(f"`options.{name}`: {name!r} is not one of the sweep's methods {self.methods}")
            bad = sorted(set(opts) - accepted[name])
            if bad:
                raise ValueError(
                    f"`options.{name}`: unknown option(s) {', '.join(bad)} for method {name!r}; "
                    f"valid: {', '.join(sorted(accepted[name])) or 'none'}"
                )
        for opt in common:
            if not any(opt in accepted[m] for m in self.methods):
                raise ValueError(f"`options`: no method of the sweep accepts option `{opt}`")
        return {"common": common, "per_method": per_method, "accepted": accepted}

    def method_options(self, method):
        """The options one method receives (common ones it accepts, then its own)."""
        opts = {k: v for k, v in self.options["common"].items() if k in self.options["accepted"][method]}
        opts.update(self.options["per_method"].get(method, {}))
        return opts

    def runs(self):
        """Every :class:`RunSpec` of the sweep, in a fixed order.

        Models vary slowest, methods fastest (in the order given), so that a worker's
        instance cache is reused and a sweep cut short has every method on the instances
        it reached.
        """
        out, seen = [], set()
        for model, metric, friction, gravity, seed, k, method in itertools.product(
            self.models, self.metrics, self.frictions, self.gravity, self.seeds, self.k, self.methods
        ):
            spec = RunSpec(
                model=model,
                k=k,
                method=method,
                seed=seed,
                metric=metric,
                friction=friction,
                gravity=gravity,
                candidates=self.candidates,
                resolution=self.resolution,
                options=self.method_options(method),
            )
            if spec.key not in seen:  # a value listed twice is one run
                seen.add(spec.key)
                out.append(spec)
        return out

    @classmethod
    def from_config(cls, config):
        """A sweep from a dict read from a config file (see the module docstring)."""
        if not isinstance(config, dict):
            raise ValueError("the config must be a table (a JSON object) of sweep settings")
        unknown = sorted(set(config) - set(_CONFIG_KEYS))
        if unknown:
            raise ValueError(f"unknown config key(s) {', '.join(unknown)}; valid: {', '.join(_CONFIG_KEYS)}")
        missing = [key for key in ("models", "k", "methods") if key not in config]
        if missing:
            raise ValueError(f"the config lacks required key(s) {', '.join(missing)}")
        kwargs = {key: config[key] for key in _CONFIG_KEYS if key in config and key not in ("models", "k", "methods", "results")}
        return cls(config["models"], config["k"], config["methods"], **kwargs)


def load_config(path):
    """Read a sweep config file (``.toml`` or ``.json``); returns the dict.

    Raises ValueError with the file name and the parser's message for a malformed file.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise FileNotFoundError(f"config file {str(path)!r} does not exist") from None
    suffix = path.suffix.lower()
    if suffix == ".toml":
        try:
            import tomllib
        except ImportError:  # Python 3.10
            try:
                import tomli as tomllib
            except ImportError:
                raise ImportError(
                    "reading TOML configs needs Python >= 3.11 (tomllib) or `pip install tomli`; "
                    "or write the config as JSON"
                ) from None
        try:
            config = tomllib.loads(raw.decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"config file {str(path)!r} is not valid TOML: {exc}") from None
    elif suffix == ".json":
        try:
            config = json.loads(raw.decode("utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"config file {str(path)!r} is not valid JSON: {exc}") from None
    else:
        raise ValueError(f"config file {str(path)!r} must end in .toml or .json")
    if not isinstance(config, dict):
        raise ValueError(f"config file {str(path)!r} must hold a table of settings, got {type(config).__name__}")
    return config


# --------------------------------------------------------------------------------------
# one run (executed in a worker)
# --------------------------------------------------------------------------------------
_CACHE = {}
_CACHE_LOCK = threading.Lock()
_CACHE_SIZE = 8
_VERSIONS = None


def _versions():
    global _VERSIONS
    if _VERSIONS is None:
        import scipy

        from . import __version__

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


def _git_commit():
    """The checkout's commit (with ``+dirty`` when the package files differ), or None."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short=10", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=here, capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def _random_table(seed, candidates, resolution, metric, gravity):
    rng = np.random.default_rng(seed)
    dim = 6
    n_directions = 2 * dim * resolution ** (dim - 1)
    y = rng.normal(size=(n_directions, dim))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    w = rng.normal(size=(dim, candidates))
    support = np.maximum(y @ w, 0.0)
    centre = np.zeros(dim)
    centre[2] = gravity  # the contacts must supply the opposite of the weight (see from_contacts)
    from .problem import SelectionProblem

    return SelectionProblem.from_table(support, 1, metric=metric, offset=y @ centre)


def build_problem(model, *, k, seed=0, metric="qinf", friction="frictionless", gravity=0.0, candidates=100, resolution=3):
    """The :class:`~milpgrasp.SelectionProblem` of one run.

    Bundled models and mesh paths go through :func:`milpgrasp.load_object`,
    :func:`milpgrasp.sample_contacts` (``rng=seed``, the paper's random faces) and
    :meth:`SelectionProblem.from_contacts`; ``"random-table"`` is the synthetic
    instance of the module docstring. Tables are cached per process (the k-independent
    part), so a worker that runs several k or methods on one instance builds it once.
    """
    cache_key = (model, seed, metric, friction, float(gravity), candidates, resolution)
    with _CACHE_LOCK:
        base = _CACHE.get(cache_key)
    if base is None:
        if model in SYNTHETIC_MODELS:
            base = _random_table(seed, candidates, resolution, metric, gravity)
        else:
            from .contacts import sample_contacts
            from .objects import load_object
            from .problem import SelectionProblem

            obj = load_object(model)
            contacts = sample_contacts(obj, candidates, rng=seed)
            kwargs = {"metric": metric, "friction": _friction_model(friction), "resolution": resolution}
            if gravity:
                kwargs["gravity"] = gravity
            base = SelectionProblem.from_contacts(contacts, 1, **kwargs)
        with _CACHE_LOCK:
            if len(_CACHE) >= _CACHE_SIZE:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[cache_key] = base
    return base.with_k(k)


_WORKER_READY = False
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _init_worker(threads=1):
    """Once per worker process: the thread settings every run of this worker uses.

    Local workers are spawned with ``OMP/OPENBLAS/MKL_NUM_THREADS = threads`` in their
    environment (see :func:`run_sweep`), so BLAS reads the limit when numpy loads; here
    the variables are only filled in where missing, for the solvers' own subprocesses.
    HiGHS gets ``threads`` through each method's ``threads`` option (see :func:`run_one`).
    """
    global _WORKER_READY
    if _WORKER_READY:
        return
    for var in _THREAD_VARS:
        os.environ.setdefault(var, str(threads))
    _WORKER_READY = True


def run_one(settings, *, threads=1):
    """Run one sweep row from its settings dict; returns the row (a dict).

    A run that raises is recorded, not propagated: its row has status ``"error"`` and
    the exception in ``message``. Methods that accept ``threads`` get `threads` unless
    the sweep sets it; with ``threads=1`` the branch-and-bound searches alone
    (``race=None``: its raced search would be a second process); methods that accept
    ``rng`` get the run's seed.
    """
    _init_worker(threads)
    from .solvers import solve

    settings = {f: settings[f] for f in SETTING_FIELDS}
    row = {"key": run_key(settings), **settings}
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
        result = solve(problem, settings["method"], **opts).to_dict()
        result.pop("method")
        row.update(result)
        row["build_time"] = build_time
        row["n_directions"] = problem.n_directions
    except Exception as exc:  # a failed run is a result of the sweep
        row.update(
            selected=None,
            quality=None,
            margin=None,
            bound=None,
            gap=None,
            status="error",
            message=f"{type(exc).__name__}: {exc}",
            nodes=0,
            wall_time=time.perf_counter() - start,
            history=[],
        )
    row["versions"] = _versions()
    row["host"] = socket.gethostname()
    row["finished"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    return row


# --------------------------------------------------------------------------------------
# the results file
# --------------------------------------------------------------------------------------
def repair_results(path):
    """Cut a torn last line off a JSON-lines results file; returns the bytes removed.

    A line is torn when the writer was killed before its newline: everything after the
    last newline is dropped (a complete JSON object missing only its newline gets the
    newline instead).
    """
    path = Path(path)
    if not path.exists():
        return 0
    with open(path, "rb+") as fh:
        data = fh.read()
        if not data or data.endswith(b"\n"):
            return 0
        cut = data.rfind(b"\n") + 1
        tail = data[cut:]
        try:
            json.loads(tail.decode("utf-8"))
        except (ValueError, UnicodeDecodeError):
            fh.truncate(cut)
            fh.flush()
            os.fsync(fh.fileno())
            return len(tail)
        fh.seek(0, os.SEEK_END)
        fh.write(b"\n")
        fh.flush()
        os.fsync(fh.fileno())
        return 0


def read_results(path, *, repair=False):
    """The rows of a results file, one dict per run (the last row wins for a repeated key).

    Parameters
    ----------
    path : str or Path
    repair : bool, default False
        First cut a torn last line (see :func:`repair_results`); otherwise a torn last
        line is ignored.

    Raises
    ------
    ValueError
        A line other than the last is not a JSON object.
    """
    path = Path(path)
    if repair:
        repair_results(path)
    if not path.exists():
        return []
    rows = {}
    lines = path.read_bytes().split(b"\n")
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line.decode("utf-8"))
            if not isinstance(row, dict) or "key" not in row:
                raise ValueError
        except (ValueError, UnicodeDecodeError):
            if number == len(lines):  # torn last line (no newline after it)
                continue
            raise ValueError(f"results file {str(path)!r}: line {number} is not a results row") from None
        rows[row["key"]] = row
    return list(rows.values())


class _Writer:
    def __init__(self, path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fh = open(self.path, "ab")

    def write(self, row):
        self.fh.write((json.dumps(row, sort_keys=False, allow_nan=False, default=_json_default) + "\n").encode())
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self):
        self.fh.close()


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


# --------------------------------------------------------------------------------------
# progress
# --------------------------------------------------------------------------------------
class ProgressBar:
    """A one-line progress bar on a stream (stderr by default).

    Shows runs done, runs left, elapsed time and the latest result. On a terminal it
    redraws one line; elsewhere (logs, pipes) it prints one line per update.
    """

    def __init__(self, total, *, stream=None, width=24, skipped=0):
        self.total = total
        self.done = 0
        self.skipped = skipped
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.start = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def line(self, latest=""):
        frac = self.done / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        bar = "#" * filled + "." * (self.width - filled)
        elapsed = time.perf_counter() - self.start
        text = f"[{bar}] {self.done}/{self.total} done, {self.total - self.done} left, {elapsed:.1f}s"
        if latest:
            text += f" | {latest}"
        return text

    def update(self, latest=""):
        self.done += 1
        text = self.line(latest)
        if self.tty:
            self.stream.write("\r" + text[:200].ljust(120))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _describe(row):
    head = f"{row['model']} k={row['k']} {row['method']}"
    if row["status"] == "error":
        return f"{head}: error {row['message'][:80]}"
    return f"{head}: Q={row['quality']:.4g} {row['status']} {row['wall_time']:.2g}s"


# --------------------------------------------------------------------------------------
# the sweep
# --------------------------------------------------------------------------------------
def _pending(sweep, path, retry_errors):
    done = {}
    for row in read_results(path, repair=True):
        done[row["key"]] = row
    todo = []
    for spec in sweep.runs():
        row = done.get(spec.key)
        if row is None or (retry_errors and row.get("status") == "error"):
            todo.append(spec)
    return todo


def _run_local(tasks, workers, threads, on_row):
    if workers == 1:
        for settings in tasks:
            on_row(run_one(settings, threads=threads))
        return
    import multiprocessing

    window = 2 * workers
    it = iter(tasks)
    # Fresh (spawned) workers that inherit the thread limits in their environment, so that
    # BLAS/OpenMP read them when numpy loads; a forked worker would inherit the parent's
    # already-initialised thread pools instead.
    limits = {var: str(threads) for var in _THREAD_VARS}
    saved = {var: os.environ.get(var) for var in limits}
    os.environ.update(limits)
    try:
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(threads,)) as pool:
            running = set()
            try:
                for settings in itertools.islice(it, window):
                    running.add(pool.submit(run_one, settings, threads=threads))
                while running:
                    finished, running = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                    for fut in finished:
                        on_row(fut.result())
                    for settings in itertools.islice(it, len(finished)):
                        running.add(pool.submit(run_one, settings, threads=threads))
            except BaseException:
                for fut in running:
                    fut.cancel()
                raise
    finally:
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value


def _dask_client(scheduler):
    try:
        import distributed
    except ImportError:
        raise ImportError("running a sweep on a Dask cluster needs dask.distributed: pip install milpgrasp[dask]") from None
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    if not isinstance(scheduler, str):
        raise TypeError(f"`scheduler` must be an address string or a distributed.Client, got {type(scheduler).__name__}")
    try:
        return distributed.Client(scheduler, timeout="10s", set_as_default=False), True
    except OSError as exc:
        raise OSError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None


def _run_dask(tasks, scheduler, threads, on_row):
    client, own = _dask_client(scheduler)
    import distributed
    try:
        with client.as_current():
            futures = [client.submit(run_one, settings, threads=threads, pure=False) for settings in tasks]
            try:
                for fut in distributed.as_completed(futures):
                    on_row(fut.result())
            except BaseException:
                client.cancel(futures)
                raise
    finally:
        if own:
            client.close()


def run_sweep(sweep, results, *, workers=None, scheduler=None, threads=1, progress=True, retry_errors=False, stream=None):
    """Run every pending run of `sweep`, appending one row per finished run to `results`.

    Parameters
    ----------
    sweep : Sweep
    results : str or Path
        The JSON-lines results file; runs whose key is already there are skipped, a torn
        last line is repaired first.
    workers : int, optional
        Local worker processes (default: the number of CPUs, at most the number of
        pending runs); 1 runs in this process.
    scheduler : str or distributed.Client, optional
        Run on a Dask cluster at this address instead of local workers.
    threads : int, default 1
        Threads per run for methods that accept ``threads`` (HiGHS), and the BLAS/OpenMP
        threads of each worker; ``bnb`` races its second search only with 2 or more.
    progress : bool, default True
        Show a progress bar on `stream` (stderr).
    retry_errors : bool, default False
        Run again the runs whose row has status ``"error"`` (the new row supersedes it).

    Returns
    -------
    list of dict
        The rows written by this call, in completion order.
    """
    if not isinstance(sweep, Sweep):
        raise TypeError(f"`sweep` must be a Sweep, got {type(sweep).__name__}")
    threads = check_int(threads, "threads", low=1)
    progress = check_bool(progress, "progress")
    todo = _pending(sweep, results, retry_errors)
    if workers is None:
        workers = max(1, min(os.cpu_count() or 1, len(todo)))
    workers = check_int(workers, "workers", low=1)
    total = len(sweep.runs())
    bar = ProgressBar(total, stream=stream) if progress else None
    if bar is not None:
        bar.done = total - len(todo)
        if total - len(todo):
            (bar.stream).write(f"{total - len(todo)} of {total} runs already in {results}; {len(todo)} to go\n")
    written = []
    if not todo:
        return written
    writer = _Writer(results)

    def on_row(row):
        writer.write(row)
        written.append(row)
        if bar is not None:
            bar.update(_describe(row))

    tasks = [spec.settings() for spec in todo]
    try:
        if scheduler is not None:
            _run_dask(tasks, scheduler, threads, on_row)
        else:
            _run_local(tasks, workers, threads, on_row)
    finally:
        writer.close()
        if bar is not None:
            bar.close()
    return written
