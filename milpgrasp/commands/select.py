"""``milpgrasp select [MODEL]``: choose k contacts on a mesh and report their quality.

MODEL is a mesh file (OBJ, STL, OFF, PLY, GLB) or the name of a bundled model (default
``brain``). The command samples candidate contacts, builds the support table
(:meth:`milpgrasp.SelectionProblem.from_contacts`), runs a method of the solver registry,
prints a short summary, and optionally writes the selection as JSON (``--json``) and a
picture of it (``--plot``).
"""

import argparse
import sys

__all__ = ["register", "run", "DEFAULT_MODEL", "DEFAULT_METHOD"]

DEFAULT_MODEL = "brain"
DEFAULT_METHOD = "saturate+polish"
FRICTION_CHOICES = ("none", "coulomb", "pyramid", "soft")


def _gravity(text):
    parts = [p for p in text.replace(",", " ").split() if p]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a magnitude G or a vector X,Y,Z, got {text!r}") from None
    if len(values) not in (1, 2, 3):
        raise argparse.ArgumentTypeError(f"expected a magnitude G or a vector X,Y,Z, got {text!r}")
    return values[0] if len(values) == 1 else values


def register(subparsers):
    """Add the ``select`` subcommand to `subparsers`."""
    from ..solvers import methods

    p = subparsers.add_parser(
        "select",
        help="choose k contacts on an object (mesh file or bundled model) and report their quality",
        description=__doc__.split("\n\n")[1].replace("\n", " "),
    )
    p.add_argument("model", nargs="?", default=DEFAULT_MODEL, metavar="MODEL",
                   help=f"mesh file or bundled model name (default {DEFAULT_MODEL})")
    p.add_argument("--k", type=int, default=11, help="number of contacts to choose (default 11)")
    p.add_argument("--metric", choices=("qinf", "q1"), default="qinf", help="quality metric (default qinf)")
    p.add_argument("--method", choices=methods(), default=DEFAULT_METHOD, metavar="METHOD",
                   help=f"one of {', '.join(methods())} (default {DEFAULT_METHOD})")
    p.add_argument("--friction", choices=FRICTION_CHOICES, default="none", help="friction model (default none)")
    p.add_argument("--mu", type=float, default=0.5, help="friction coefficient (default 0.5)")
    p.add_argument("--edges", type=int, default=4, help="pyramid edges for --friction pyramid (default 4)")
    p.add_argument("--torsional-mu", type=float, default=0.1, help="torsional coefficient for --friction soft")
    p.add_argument("--candidates", type=int, default=100, help="number of candidate contacts (default 100)")
    p.add_argument("--scheme", choices=("faces", "surface"), default="faces",
                   help="candidate sampling: face centres (the paper's) or area-weighted points")
    p.add_argument("--resolution", type=int, default=3, help="direction grid resolution n (default 3)")
    p.add_argument("--gravity", type=_gravity, default=None, metavar="G|X,Y,Z",
                   help="the object's weight in contact-force units: a magnitude along -z or a force vector")
    p.add_argument("--seed", type=int, default=0, help="seed for candidate sampling and randomised methods")
    p.add_argument("--time-limit", type=float, default=None, help="seconds, for methods that take a time limit")
    p.add_argument("--repair", action="store_true", help="drop zero-area and duplicate faces instead of refusing")
    p.add_argument("--json", metavar="FILE", help="write the selection and its settings as JSON")
    p.add_argument("--plot", metavar="FILE", help="write a PNG of the object with the chosen contacts")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(run=run)
    return p


def _fmt(x, spec=".6g"):
    if x is None:
        return "none"
    return format(float(x), spec)


def _quality_text(result):
    """The true quality, exact or as its certified bracket, and what it is."""
    lower, upper = result.quality_bracket
    if result.exact:
        text = f"{_fmt(lower, '.4g')} (true, exact)"
    else:
        text = f"in [{_fmt(lower, '.4g')}, {_fmt(upper, '.4g')}] (true, certified bracket)"
    return text + ("" if result.force_closure is not False else ", not force closure")


def _versions():
    import platform
    from importlib import metadata

    out = {"python": platform.python_version()}
    for name in ("milpgrasp", "numpy", "scipy", "trimesh", "highspy", "matplotlib"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _load_object(args, warn):
    """The object of `args.model`, its load warnings (e.g. not watertight) passed to `warn`."""
    import warnings

    from ..objects import load_object

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obj = load_object(args.model, repair=args.repair)
    for w in caught:
        warn(str(w.message))
    return obj


def _problem(obj, args):
    """The problem of the parsed arguments on the loaded `obj` (settings as ``--json`` records them)."""
    from ..instances import problem_from_model

    return problem_from_model(
        obj, k=args.k, n_candidates=args.candidates, metric=args.metric, friction=args.friction, mu=args.mu,
        edges=args.edges, torsional_mu=args.torsional_mu, gravity=args.gravity, resolution=args.resolution,
        scheme=args.scheme, seed=args.seed,
    )


def run(args):
    """Run ``milpgrasp select`` with parsed arguments; returns the exit status."""
    import json
    import time

    import numpy as np

    import warnings

    from ..solvers import QualityWarning, method_options, solve

    def say(text):
        if not args.quiet:
            print(text)

    def warn(text, always=False):
        if always or not args.quiet:
            print(f"milpgrasp select: warning: {' '.join(text.split())}", file=sys.stderr)

    t0 = time.perf_counter()
    obj = _load_object(args, warn)
    problem = _problem(obj, args)
    contacts = problem.geometry.contacts
    setup = time.perf_counter() - t0

    accepted = method_options(args.method)
    options = {}
    if args.time_limit is not None:
        if "time_limit" in accepted:
            options["time_limit"] = args.time_limit
        else:
            warn(f"--time-limit ignored: method {args.method!r} takes no time limit")
    if "rng" in accepted:
        options["rng"] = args.seed
    if "verbose" in accepted and not args.quiet:
        options["verbose"] = True  # exact methods report progress about once a second
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", QualityWarning)
        result = solve(problem, args.method, **options)
    for w in caught:
        if issubclass(w.category, QualityWarning):
            warn(str(w.message), always=True)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)

    geo = problem.geometry
    sel = result.selected

    kind = "polygon" if obj.is_planar else ("watertight mesh" if obj.watertight else "open mesh")
    friction_text = args.friction if args.friction == "none" else f"{args.friction} mu={args.mu:g}"
    say(f"object    {obj.name} ({kind}, {obj.n_faces} faces), {len(contacts)} candidates "
        f"({args.scheme}, seed {args.seed})")
    say(f"problem   {args.metric}, k={problem.k}, {problem.n_directions} directions (resolution "
        f"{args.resolution}), friction {friction_text}, gravity {args.gravity if args.gravity is not None else 0}")
    say(f"method    {result.method}  status {result.status.value}  nodes {result.nodes}  "
        f"objective {result.objective}")
    say(f"quality   {_quality_text(result)}")
    say(f"margin    {_fmt(result.margin)}  grid value {_fmt(result.grid_margin)}  bound {_fmt(result.bound)}  "
        f"gap {'inf' if not np.isfinite(result.gap) else _fmt(result.gap, '.3g')}")
    say(f"time      {result.wall_time:.3f} s solve, {setup:.3f} s setup")
    say(f"selected  {' '.join(str(int(i)) for i in sel)}")
    if result.force_closure is False:
        warn(f"the selected set cannot hold the object against every disturbance near the centre "
             f"(true quality 0, margin {_fmt(result.margin)}): "
             + ("it is not force closure" if not np.any(geo.center) else
                "it does not even reach the load's centre (gravity or loads too large for these contacts)"),
             always=True)

    if args.json:
        settings = {
            "model": str(args.model), "k": problem.k, "metric": args.metric, "method": args.method,
            "friction": args.friction, "mu": args.mu, "edges": args.edges, "torsional_mu": args.torsional_mu,
            "candidates": args.candidates, "scheme": args.scheme, "resolution": args.resolution,
            "gravity": args.gravity, "seed": args.seed, "time_limit": args.time_limit, "repair": args.repair,
        }
        doc = {
            "object": {
                "name": obj.name, "source": obj.source, "n_faces": obj.n_faces, "watertight": obj.watertight,
                "center_of_mass": np.asarray(obj.center_of_mass).tolist(), "com_method": obj.com_method,
                "scale": obj.scale,
            },
            "settings": settings,
            "selected": [int(i) for i in sel],
            "face_ids": [int(f) for f in geo.face_ids[sel]],
            "points": contacts.points[sel].tolist(),
            "normals": contacts.normals[sel].tolist(),
            "quality": float(result.quality),
            "quality_bracket": [float(v) for v in result.quality_bracket],
            "quality_exact": bool(result.exact),
            "force_closure": result.force_closure,
            "margin": float(result.margin),
            "grid_margin": float(result.grid_margin),
            "objective": result.objective,
            "bound": None if result.bound is None else float(result.bound),
            "gap": None if not np.isfinite(result.gap) else float(result.gap),
            "status": result.status.value,
            "n_directions": problem.n_directions,
            "disturbance_center": geo.center.tolist(),
            "result": result.to_dict(),
            "versions": _versions(),
        }
        with open(args.json, "w") as fh:
            json.dump(doc, fh, indent=2)
        say(f"wrote     {args.json}")
    if args.plot:
        from ..plotting import plot_selection

        title = (f"{obj.name}: {args.method} ({result.status.value}), k={problem.k}, {args.metric} "
                 f"{_quality_text(result)}, friction {friction_text}"
                 + (f", gravity {args.gravity}" if args.gravity is not None else ""))
        gravity = geo.gravity_wrench[: obj.dim] if args.gravity is not None else None
        plot_selection(obj, contacts, sel, path=args.plot, title=title, gravity=gravity)
        say(f"wrote     {args.plot}")
    return 0
