"""The settings of a sweep: :class:`Sweep` (the product of settings lists, validated
before any run), :class:`RunSpec` (one run), the run key, and config files.

The configuration schema is in the docstring of :mod:`milpgrasp.sweeps`.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._validation import check_choice, check_int, check_real
from ..instances import SYNTHETIC_MODELS
from ..problem import METRICS

__all__ = ["Sweep", "RunSpec", "load_config", "parse_k", "parse_friction", "run_key", "SETTING_FIELDS"]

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




def parse_k(value: int | str | Sequence[int], name: str = "k", *, low: int = 1) -> list[int]:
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
#: Friction kinds accepted for one release, with a FutureWarning (``milpgrasp select`` spelt them so).
_OLD_FRICTION_KINDS = {"none": "frictionless", "soft": "softfinger"}
#: Config keys accepted under the Python API's name, for one release: API name -> config key.
_OLD_CONFIG_KEYS = {"n_candidates": "candidates"}


def _did_you_mean(word: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def canonical_friction_setting(text: str) -> str:
    """`text` (a friction setting) with an old kind (``none``, ``soft``) renamed, with a FutureWarning.

    Only the kind is rewritten (``"soft:0.5:0.1"`` -> ``"softfinger:0.5:0.1"``): the
    parameters are kept as written, so that run keys of existing results files stay the same.
    """
    kind, sep, rest = str(text).strip().lower().partition(":")
    if kind in _OLD_FRICTION_KINDS:
        new = _OLD_FRICTION_KINDS[kind]
        warnings.warn(f"friction {kind!r} is the old spelling of {new!r}; it is accepted in this release only",
                      FutureWarning, stacklevel=3)
        return new + sep + rest
    return str(text).strip().lower()


def parse_friction(text: str) -> tuple[str, tuple[float, ...]]:
    """``(kind, params)`` from a friction setting such as ``"coulomb:0.5"``.

    Accepted: ``"frictionless"``, ``"coulomb:MU"``, ``"pyramid:MU:EDGES"``,
    ``"softfinger:MU:TORSIONAL_MU"``.
    """
    if not isinstance(text, str):
        raise TypeError(f"`frictions` entries must be strings such as 'coulomb:0.5', got {text!r}")
    kind, *params = text.strip().lower().split(":")
    kind = _OLD_FRICTION_KINDS.get(kind, kind)
    if kind not in _FRICTION_ARITY or len(params) != _FRICTION_ARITY[kind]:
        raise ValueError(
            "`frictions` entries must be 'frictionless', 'coulomb:MU', 'pyramid:MU:EDGES' or "
            f"'softfinger:MU:TORSIONAL_MU'; got {text!r}" + _did_you_mean(kind, list(_FRICTION_ARITY))
        )
    try:
        values: list[float] = [float(p) for p in params]
    except ValueError:
        raise ValueError(f"`frictions` entry {text!r}: parameters must be numbers") from None
    if values and (values[0] < 0 or not np.isfinite(values[0])):
        raise ValueError(f"`frictions` entry {text!r}: mu must be >= 0")
    if kind == "pyramid":
        if values[1] != int(values[1]) or values[1] < 3:
            raise ValueError(f"`frictions` entry {text!r}: edges must be an integer >= 3")
        values[1] = int(values[1])
    return kind, tuple(values)




def run_key(settings: dict[str, Any]) -> str:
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
    options: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)

    def settings(self) -> dict[str, Any]:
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
    def key(self) -> str:
        """The run key, :func:`run_key` of :meth:`settings`."""
        return run_key(self.settings())

    def label(self) -> str:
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


def _as_list(value: object, name: str, kind: type) -> list[Any]:
    items: list[Any]
    if isinstance(value, str) and kind is str:
        items = [v.strip() for v in value.split(",") if v.strip()]
    elif isinstance(value, (list, tuple)):
        items = list(value)
    else:
        items = [value]
    if not items:
        raise ValueError(f"`{name}` must hold at least one value")
    return items


def _method_function(method: str) -> Callable[..., Any]:
    from .. import solvers

    try:
        return solvers._resolve(method)
    except ImportError as exc:
        raise ImportError(f"method {method!r} is registered but its module cannot be imported: {exc}") from None


def _accepted_options(method: str) -> set[str]:
    from ..solvers import method_options

    _method_function(method)  # a registered method whose module cannot be imported is refused here
    return set(method_options(method))


def _known_models() -> list[str]:
    try:
        from ..objects import bundled_models
    except ImportError:
        return list(SYNTHETIC_MODELS)
    return list(bundled_models()) + list(SYNTHETIC_MODELS)


class Sweep:
    """A sweep: the product of settings lists, validated before any run.

    Parameters
    ----------
    models : list of str
        Bundled model names (:func:`milpgrasp.bundled_models`), mesh file paths, or
        ``"random-table"`` (the synthetic instance of :mod:`milpgrasp.instances`).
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
        models: str | Sequence[str],
        k: int | str | Sequence[int],
        methods: str | Sequence[str],
        *,
        seeds: int | str | Sequence[int] = (0,),
        metrics: str | Sequence[str] = ("qinf",),
        frictions: str | Sequence[str] = ("frictionless",),
        gravity: float | str | Sequence[float] = (0.0,),
        candidates: int = 100,
        resolution: int = 3,
        options: dict[str, Any] | None = None,
    ) -> None:
        from .. import solvers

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
                + _did_you_mean(unknown[0], registry)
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
        self.frictions = [canonical_friction_setting(f) for f in _as_list(frictions, "frictions", str)]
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

    def _check_options(self, options: object) -> dict[str, Any]:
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
                    f"valid: {', '.join(sorted(accepted[name])) or 'none'}" + _did_you_mean(bad[0], sorted(accepted[name]))
                )
        for opt in common:
            if not any(opt in accepted[m] for m in self.methods):
                every = sorted(set().union(*accepted.values()))
                raise ValueError(f"`options`: no method of the sweep accepts option `{opt}`" + _did_you_mean(opt, every))
        limit = common.get("time_limit")
        if limit is not None and not (isinstance(limit, (int, float)) and not isinstance(limit, bool)
                                      and np.isfinite(limit) and limit > 0):
            raise ValueError(f"`options.time_limit` must be a positive number of seconds, got {limit!r}")
        return {"common": common, "per_method": per_method, "accepted": accepted}

    def method_options(self, method: str) -> dict[str, Any]:
        """The options one method receives (common ones it accepts, then its own)."""
        opts = {k: v for k, v in self.options["common"].items() if k in self.options["accepted"][method]}
        opts.update(self.options["per_method"].get(method, {}))
        return opts

    def runs(self) -> list[RunSpec]:
        """Every :class:`RunSpec` of the sweep, in a fixed order.

        Models vary slowest, methods fastest (in the order given), so that a worker's
        instance cache is reused and a sweep cut short has every method on the instances
        it reached.
        """
        out: list[RunSpec] = []
        seen: set[str] = set()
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
    def from_config(cls, config: dict[str, Any]) -> Sweep:
        """A sweep from a dict read from a config file (schema: :mod:`milpgrasp.sweeps`)."""
        if not isinstance(config, dict):
            raise ValueError("the config must be a table (a JSON object) of sweep settings")
        config = dict(config)
        for old, new in _OLD_CONFIG_KEYS.items():
            if old in config:
                if new in config:
                    raise ValueError(f"the config has both {old!r} and {new!r}; keep {new!r}")
                warnings.warn(f"config key {old!r} is spelt {new!r} in a sweep config; {old!r} is accepted in this "
                              "release only", FutureWarning, stacklevel=2)
                config[new] = config.pop(old)
        unknown = sorted(set(config) - set(_CONFIG_KEYS))
        if unknown:
            raise ValueError(f"unknown config key(s) {', '.join(unknown)}; valid: {', '.join(_CONFIG_KEYS)}"
                             + _did_you_mean(unknown[0], _CONFIG_KEYS))
        missing = [key for key in ("models", "k", "methods") if key not in config]
        if missing:
            raise ValueError(f"the config lacks required key(s) {', '.join(missing)}")
        kwargs = {key: config[key] for key in _CONFIG_KEYS if key in config and key not in ("models", "k", "methods", "results")}
        return cls(config["models"], config["k"], config["methods"], **kwargs)


def load_config(path: str | os.PathLike[str]) -> dict[str, Any]:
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
        if sys.version_info >= (3, 11):
            import tomllib
        else:  # Python 3.10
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
