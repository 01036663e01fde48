"""``milpgrasp select [MODEL]``: choose k contacts on a mesh and report their quality.

The command samples candidate contacts, builds the support table
(:meth:`milpgrasp.SelectionProblem.from_contacts`), runs a method of the solver registry,
prints a short summary on stdout, and optionally writes the selection as JSON (``--json``)
and a picture of it (``--plot``). Progress and warnings go to stderr (the ``milpgrasp``
logger; ``-v``, ``-vv``, ``-q``). Ctrl-C stops the solve: what it found is still
summarised and written, and the exit status is 130.
"""

import argparse
import sys

from ..solvers import DEFAULT_METHOD  # one default for the API and the CLI

__all__ = ["register", "run", "DEFAULT_MODEL", "DEFAULT_METHOD", "FLAGS", "REWRITES"]

DEFAULT_MODEL = "brain"
#: Seconds an exact method gets when ``--time-limit`` is not given (every exact method alike).
EXACT_TIME_LIMIT = 60.0
FRICTION_CHOICES = ("none", "coulomb", "pyramid", "soft")

DESCRIPTION = """\
Choose k contacts on an object and report how well they hold it.

MODEL is a mesh file (OBJ, STL, OFF, PLY, GLB; the format is read from the content) or
the name of a bundled model (airplane, brain, gun, shark, vase; default brain). The
command samples candidate contacts, builds the support table, runs METHOD, and prints a
summary on stdout. The quality reported is the true one (exact, or a certified bracket).
"""

EPILOG = """\
examples:
  milpgrasp select brain -k 7
  milpgrasp select part.stl -k 6 --friction coulomb --mu 0.4 --plot part.png
  milpgrasp select vase -k 9 --method bnb --time-limit 30 -v --json vase.json
  milpgrasp select gun -k 8 --scheme surface --json - | python -m json.tool

Exit status 0 on success, 2 on bad input, 130 when interrupted (Ctrl-C; the summary, JSON
and picture of what was found are still written). Progress (-v), solver logs (-vv) and
warnings go to stderr; -q keeps the warnings that matter (not watertight, not force
closure, too few contacts) and errors.
"""

#: Library parameter names -> the flag a user of this command typed.
FLAGS = {
    "source": "MODEL", "k": "-k/--k", "n_candidates": "--candidates", "metric": "--metric", "method": "--method",
    "friction": "--friction", "mu": "--mu", "edges": "--edges", "torsional_mu": "--torsional-mu",
    "gravity": "--gravity", "resolution": "--resolution", "scheme": "--scheme", "rng": "--seed", "seed": "--seed",
    "time_limit": "--time-limit", "repair": "--repair", "obj": "MODEL",
}

#: Messages about parameters with no flag of their own, in the flags' terms.
REWRITES = (
    (r"^`resolution`=(\d+)", r"`--resolution` \1 is too large:"),
    (r" \(`max_table_bytes`\); use a smaller resolution", r"; use a smaller `--resolution` or fewer `--candidates`"),
    (r"more than `max_subsets`=(\d+); raise `max_subsets` or use an exact method such as 'milp'",
     r"more than its limit of \1; use a smaller `-k` or `--candidates`, or `--method milp`"),
)

#: Methods whose ``verbose`` is only their raw solver log, which is on the DEBUG logger (-vv)
#: anyway; the others' (bnb, cover's levels) is a progress line, shown from -v.
_SOLVER_LOG_METHODS = ("milp", "cvxpy", "pyomo")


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
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("model", nargs="?", default=DEFAULT_MODEL, metavar="MODEL",
                   help=f"mesh file or bundled model name (default {DEFAULT_MODEL})")
    p.add_argument("-k", "--k", type=int, default=11, help="number of contacts to choose (default 11)")
    p.add_argument("--metric", choices=("qinf", "q1"), default="qinf", help="quality metric (default qinf)")
    p.add_argument("--method", choices=methods(), default=DEFAULT_METHOD, metavar="METHOD",
                   help=f"one of {', '.join(methods())} (default {DEFAULT_METHOD})")
    p.add_argument("--friction", choices=FRICTION_CHOICES, default="none", help="friction model (default none)")
    p.add_argument("--mu", type=float, default=0.5, help="friction coefficient (default 0.5)")
    p.add_argument("--edges", type=int, default=4, help="pyramid edges for --friction pyramid (default 4)")
    p.add_argument("--torsional-mu", type=float, default=0.1, help="torsional coefficient for --friction soft")
    p.add_argument("--candidates", type=int, default=100, help="number of candidate contacts (default 100)")
    p.add_argument("--scheme", choices=("faces", "surface"), default="faces",
                   help="candidate sampling: face centres (the paper's) or area-weighted points (better on CAD meshes)")
    p.add_argument("--resolution", type=int, default=3, help="direction grid resolution n (default 3)")
    p.add_argument("--gravity", type=_gravity, default=None, metavar="G|X,Y,Z",
                   help="the object's weight in contact-force units: a magnitude along -z or a force vector")
    p.add_argument("--seed", type=int, default=0, help="seed for candidate sampling and randomised methods")
    p.add_argument("--time-limit", type=float, default=None,
                   help=f"seconds, for methods that take a time limit (default {EXACT_TIME_LIMIT:g} for the exact "
                        "methods: bnb, dsearch, milp, cover, cvxpy, pyomo; the result then holds the best set and a "
                        "proven bound)")
    p.add_argument("--repair", action="store_true", help="drop zero-area and duplicate faces instead of refusing")
    p.add_argument("--json", metavar="FILE", help="write the selection and its settings as JSON ('-': stdout)")
    p.add_argument("--plot", metavar="FILE", help="write a PNG of the object with the chosen contacts")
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
        warn(str(w.message), always=True)  # not watertight: the centre of mass is a guess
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
    import logging
    import time
    import warnings

    import numpy as np

    from .._logging import get_logger
    from ..contacts import face_area_concentration
    from ..result import Status
    from ..solvers import QualityWarning, method_info, method_options, solve

    log = get_logger("milpgrasp.commands.select")
    json_to_stdout = args.json == "-"
    summary = sys.stderr if json_to_stdout else sys.stdout  # stdout then carries the JSON only

    def say(text):
        if not args.quiet:
            print(text, file=summary)

    def warn(text, always=False):
        log.warning(" ".join(str(text).split()), extra={"important": always})

    t0 = time.perf_counter()
    obj = _load_object(args, warn)
    problem = _problem(obj, args)
    contacts = problem.geometry.contacts
    setup = time.perf_counter() - t0
    concentration = face_area_concentration(obj)
    if args.scheme == "faces" and concentration > 0.5:
        warn(f"{concentration:.0%} of the surface is on the largest tenth of the faces (a CAD mesh?): face-centre "
             "candidates crowd onto the small faces; --scheme surface samples by area")

    accepted = method_options(args.method)
    options = {}
    if args.time_limit is None and "time_limit" in accepted and method_info(args.method).exact:
        options["time_limit"] = EXACT_TIME_LIMIT  # an exact solve on the command line ends
    if args.time_limit is not None:
        if "time_limit" in accepted:
            options["time_limit"] = args.time_limit
        else:
            warn(f"--time-limit ignored: method {args.method!r} takes no time limit", always=True)
    if "rng" in accepted:
        options["rng"] = args.seed
    # a progress line (bnb, cover's levels) is shown from -v; the raw solver logs reach the
    # DEBUG logger (-vv) by themselves, never stdout
    if "verbose" in accepted and args.method not in _SOLVER_LOG_METHODS and log.isEnabledFor(logging.INFO):
        options["verbose"] = True
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", QualityWarning)
        result = solve(problem, args.method, **options)
    for w in caught:
        if issubclass(w.category, QualityWarning):
            warn(str(w.message), always=True)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    interrupted = result.status is Status.INTERRUPTED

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
            "quality_upper": float(result.quality_upper),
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
        if json_to_stdout:
            json.dump(doc, sys.stdout, indent=2)
            sys.stdout.write("\n")
            sys.stdout.flush()
        else:
            with open(args.json, "w") as fh:
                json.dump(doc, fh, indent=2)
            say(f"wrote     {args.json}")
    if args.plot:
        from ..plotting import plot_selection

        gravity = geo.gravity_wrench[: obj.dim] if args.gravity is not None else None
        plot_selection(
            obj, contacts, sel, path=args.plot, gravity=gravity, mu=args.mu if args.friction != "none" else None,
            name=obj.name, method=args.method, status=result.status.value, k=problem.k, metric=args.metric,
            quality=result.quality_bracket, exact=bool(result.exact), force_closure=result.force_closure,
            friction=args.friction,
        )
        say(f"wrote     {args.plot}")
    if interrupted:
        log.warning("interrupted: the result above is the best set found before Ctrl-C", extra={"important": True})
        return 130
    return 0
