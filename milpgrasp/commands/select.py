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

import numpy as np

from ..solvers import DEFAULT_METHOD  # one default for the API and the CLI
from . import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, FRICTION_NAMES, OLD_FRICTION_NAMES, canonical_friction,
               check_output, is_stdout, positive_seconds)

__all__ = ["register", "run", "DEFAULT_MODEL", "DEFAULT_METHOD", "FLAGS", "REWRITES"]

DEFAULT_MODEL = "brain"
#: Seconds an exact method gets when ``--time-limit`` is not given (every exact method alike).
EXACT_TIME_LIMIT = 60.0
FRICTION_CHOICES = FRICTION_NAMES + tuple(OLD_FRICTION_NAMES)  # the old spellings warned, for one release
#: The coefficient flags, the model each one implies alone, and their defaults.
_COEFFICIENTS = (("mu", "--mu", ("coulomb", "pyramid", "softfinger"), 0.5),
                 ("edges", "--edges", ("pyramid",), 4),
                 ("torsional_mu", "--torsional-mu", ("softfinger",), 0.1))
_PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff", ".webp")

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

Friction: --mu alone implies --friction coulomb, --edges alone pyramid, --torsional-mu alone
softfinger; a coefficient that the chosen model does not use is refused. The names are
frictionless, coulomb, pyramid, softfinger ('none' and 'soft' are accepted for one release).
In the Python API, --candidates is `n_candidates` and --seed is `rng`/`seed`.
A time limit or the memory ending the solve still exits 0 (status time_limit or
memory_limit). Ctrl-C (or SIGTERM) stops the solve: the summary, JSON and picture of what was found are
still written. Exit status 1 here means that the chosen set cannot hold the object (not
force closure, or not even the load's centre). -q keeps the warnings that matter (not
watertight, not force closure, too few contacts) and errors.
"""

#: Library parameter names -> the flag a user of this command typed.
FLAGS = {
    "source": "MODEL", "k": "-k/--k", "n_candidates": "--candidates", "metric": "--metric", "method": "--method",
    "friction": "--friction", "mu": "--mu", "edges": "--edges", "torsional_mu": "--torsional-mu",
    "gravity": "--gravity", "resolution": "--resolution", "scheme": "--scheme", "rng": "--seed", "seed": "--seed",
    "time_limit": "--time-limit", "repair": "--repair", "obj": "MODEL", "workers": "--jobs", "threads": "--jobs",
    "race": "--jobs",
}

#: Messages about parameters with no flag of their own, in the flags' terms.
REWRITES = (
    (r"choose a friction model, or pass `disturbances` or normalize=False", r"choose a friction model (`--friction`)"),
    (r"give more contacts, or more varied ones, or pass `disturbances` or normalize=False",
     r"give more `--candidates`, or another `--scheme`"),
    (r"give more contacts, or pass `disturbances` or normalize=False", r"give more `--candidates`"),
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
    p.add_argument("--friction", choices=FRICTION_CHOICES, default=None, metavar="NAME",
                   help="friction model: frictionless, coulomb, pyramid or softfinger (default frictionless, "
                        "or the one a coefficient below implies)")
    p.add_argument("--mu", type=float, default=None,
                   help="friction coefficient (default 0.5; alone, it implies --friction coulomb)")
    p.add_argument("--edges", type=int, default=None,
                   help="pyramid edges for --friction pyramid (default 4; alone, it implies pyramid)")
    p.add_argument("--torsional-mu", type=float, default=None,
                   help="torsional coefficient for --friction softfinger (default 0.1; alone, it implies softfinger)")
    p.add_argument("--candidates", type=int, default=100,
                   help="number of candidate contacts (default 100; `n_candidates` in the Python API)")
    p.add_argument("--scheme", choices=("faces", "surface"), default="faces",
                   help="candidate sampling: face centres (the paper's) or area-weighted points (better on CAD meshes)")
    p.add_argument("--resolution", type=int, default=3, help="direction grid resolution n (default 3)")
    p.add_argument("--gravity", type=_gravity, default=None, metavar="G|X,Y,Z",
                   help="the object's weight in contact-force units: a magnitude along -z or a force vector")
    p.add_argument("--seed", type=int, default=0, help="seed for candidate sampling and randomised methods")
    p.add_argument("--time-limit", type=positive_seconds, default=None, metavar="SECONDS",
                   help=f"seconds (> 0), for methods that take a time limit (default {EXACT_TIME_LIMIT:g} for the "
                        "exact methods: bnb, dsearch, milp, cover, cvxpy, pyomo; the result then holds the best set "
                        "and a proven bound)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="cores a method may use: 1 keeps bnb from racing a second search and dsearch to one "
                        "process, and sets HiGHS's threads for milp and cover (default: the method's own)")
    p.add_argument("--repair", action="store_true", help="drop zero-area and duplicate faces instead of refusing")
    p.add_argument("--json", metavar="FILE", help="write the selection and its settings as JSON ('-': stdout)")
    p.add_argument("--plot", metavar="FILE",
                   help="write a picture of the object with the chosen contacts (PNG, PDF, SVG by the name; "
                        "'-': a PNG on stdout)")
    p.set_defaults(run=run)
    return p


def _fmt(x, spec=".6g"):
    """A number of the summary; a missing one (None, NaN, inf) is spelled ``none`` (``null`` in the JSON)."""
    if x is None or not np.isfinite(float(x)):
        return "none"
    return format(float(x), spec)


def _json_number(x):
    """A number of the JSON: a missing one (None, NaN, inf) is ``null``."""
    return None if x is None or not np.isfinite(float(x)) else float(x)


def _gap_reference(result):
    """The value the gap of `result` is measured against: the grid value or the true margin."""
    return ("grid value", result.grid_margin) if result.objective == "grid" else ("margin", result.margin)


def _gap_text(result):
    """The relative gap, the absolute one and what they are measured against, or ``none``."""
    if result.bound is None or not np.isfinite(result.gap):
        return "none"
    name, value = _gap_reference(result)
    return f"{_fmt(result.gap, '.3g')} (bound - {name} = {_fmt(result.bound - value, '.3g')})"


def _quality_text(result):
    """The true quality, exact or as its certified bracket, spelled as the plot's title spells it."""
    from ..plotting import quality_text

    text = quality_text(result.quality_bracket, exact=bool(result.exact))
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


def _friction_settings(args, warn):
    """Fill in ``args.friction``, ``mu``, ``edges`` and ``torsional_mu``; refuse coefficients the model ignores."""
    given = [(name, flag, models) for name, flag, models, _ in _COEFFICIENTS if getattr(args, name) is not None]
    if args.friction is None:
        implied = {models[0] for name, flag, models in given}
        if len(implied) > 1:
            flags = " and ".join(flag for _, flag, _ in given)
            raise ValueError(f"{flags} belong to different friction models; choose one with `--friction`")
        args.friction = implied.pop() if implied else "frictionless"
    else:
        args.friction = canonical_friction(args.friction, warn=lambda m: warn(m, always=True))
    for name, flag, models in given:
        if args.friction not in models:
            raise ValueError(f"`{flag}` does not apply to `--friction {args.friction}`: "
                             f"it is used by `--friction {' / '.join(models)}`")
    for name, _, _, default in _COEFFICIENTS:
        if getattr(args, name) is None:
            setattr(args, name, default)


def _check_arguments(args):
    """Everything that can be refused before loading the mesh and solving (exit status 2)."""
    from ..solvers import check_extra

    check_extra(args.method)  # cvxpy, pyomo: the extra to install
    check_output(args.json, "--json")
    check_output(args.plot, "--plot", suffixes=_PLOT_SUFFIXES)
    if is_stdout(args.json) and is_stdout(args.plot):
        raise ValueError("`--json` and `--plot` cannot both be stdout ('-')")
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"`--jobs` must be >= 1, got {args.jobs}")


#: Methods whose solver picks its own threads, which ``--jobs`` does not reach.
_OWN_THREADS = ("cvxpy", "pyomo")


def _jobs_options(method, jobs, accepted):
    """The options of `method` that keep it to `jobs` cores."""
    options = {}
    if jobs is None:
        return options
    if "race" in accepted:
        options["race"] = None if jobs == 1 else "auto"
    if "workers" in accepted:
        options["workers"] = min(jobs, 2)
    if "threads" in accepted:
        options["threads"] = jobs
    return options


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

    from .._logging import get_logger
    from .._threads import one_thread
    from ..contacts import face_area_concentration
    from ..result import Status
    from ..solvers import QualityWarning, method_info, method_options, solve

    log = get_logger("milpgrasp.commands.select")
    json_to_stdout = is_stdout(args.json)
    to_stdout = json_to_stdout or is_stdout(args.plot)

    def say(text):
        # the summary: stdout, unless stdout carries the JSON or the picture; -q quiets stderr only
        if not to_stdout:
            print(text, file=sys.stdout)
        elif not args.quiet:
            print(text, file=sys.stderr)

    def warn(text, always=False):
        log.warning(" ".join(str(text).split()), extra={"important": always})

    _friction_settings(args, warn)
    _check_arguments(args)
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
    jobs_options = _jobs_options(args.method, args.jobs, accepted)
    if args.jobs is not None and not jobs_options and args.method in _OWN_THREADS:
        warn(f"--jobs does not reach the HiGHS threads of method {args.method!r} (its modelling layer sets them)",
             always=True)
    options.update(jobs_options)

    t0 = time.perf_counter()
    obj = _load_object(args, warn)
    problem = _problem(obj, args)
    contacts = problem.geometry.contacts
    setup = time.perf_counter() - t0
    concentration = face_area_concentration(obj)
    if args.scheme == "faces" and concentration > 0.5:
        warn(f"{concentration:.0%} of the surface is on the largest tenth of the faces (a CAD mesh?): face-centre "
             "candidates crowd onto the small faces; --scheme surface samples by area")

    # a progress line (bnb, cover's levels) is shown from -v; the raw solver logs reach the
    # DEBUG logger (-vv) by themselves, never stdout
    if "verbose" in accepted and args.method not in _SOLVER_LOG_METHODS and log.isEnabledFor(logging.INFO):
        options["verbose"] = True
    with warnings.catch_warnings(record=True) as caught, one_thread(args.jobs == 1):  # (the oracle's too)
        warnings.simplefilter("always", QualityWarning)
        result = solve(problem, args.method, **options)
    for w in caught:
        if issubclass(w.category, QualityWarning):
            warn(str(w.message), always=True)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    interrupted = result.status is Status.INTERRUPTED
    if options.get("verbose"):
        # the last progress line in the summary's numbers (a search's own lines show its
        # working table and, for dsearch, the level it tests)
        log.info(f"{result.method}: done: status {result.status.value}  margin {_fmt(result.margin)}  "
                 f"bound {_fmt(result.bound)}  gap {_gap_text(result)}")

    geo = problem.geometry
    sel = result.selected

    kind = "polygon" if obj.is_planar else ("watertight mesh" if obj.watertight else "open mesh")
    friction_text = args.friction if args.friction == "frictionless" else (
        f"{args.friction} mu={args.mu:g}" + (f" edges={args.edges}" if args.friction == "pyramid" else "")
        + (f" torsional_mu={args.torsional_mu:g}" if args.friction == "softfinger" else ""))
    say(f"object    {obj.name} ({kind}, {obj.n_faces} faces), {len(contacts)} candidates "
        f"({args.scheme}, seed {args.seed})")
    say(f"problem   {args.metric}, k={problem.k}, {problem.n_directions} directions (resolution "
        f"{args.resolution}), friction {friction_text}, gravity {args.gravity if args.gravity is not None else 0}")
    say(f"method    {result.method}  status {result.status.value}  nodes {result.nodes}  "
        f"objective {result.objective}")
    say(f"quality   {_quality_text(result)}")
    say(f"margin    {_fmt(result.margin)}  grid value {_fmt(result.grid_margin)}  bound {_fmt(result.bound)}  "
        f"gap {_gap_text(result)}")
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
            "jobs": args.jobs,
        }
        record = result.to_dict()
        doc = {
            # the result's own keys first: SelectionResult.from_dict reads this document as it is
            **record,
            "object": {
                "name": obj.name, "source": obj.source, "n_faces": obj.n_faces, "watertight": obj.watertight,
                "center_of_mass": np.asarray(obj.center_of_mass).tolist(), "com_method": obj.com_method,
                "scale": obj.scale,
            },
            "settings": settings,
            "face_ids": [int(f) for f in geo.face_ids[sel]],
            "points": contacts.points[sel].tolist(),
            "normals": contacts.normals[sel].tolist(),
            "quality_bracket": [float(v) for v in result.quality_bracket],
            "quality_upper": float(result.quality_upper),
            "quality_exact": bool(result.exact),
            "force_closure": result.force_closure,
            "gap_absolute": (None if result.bound is None else _json_number(result.bound - _gap_reference(result)[1])),
            "gap_against": _gap_reference(result)[0].replace(" ", "_"),
            "n_directions": problem.n_directions,
            "disturbance_center": geo.center.tolist(),
            "result": record,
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
        target = sys.stdout.buffer if is_stdout(args.plot) else args.plot
        plot_selection(
            obj, contacts, sel, path=target, gravity=gravity,
            mu=args.mu if args.friction != "frictionless" else None,
            name=obj.name, method=args.method, status=result.status.value, k=problem.k, metric=args.metric,
            quality=result.quality_bracket, exact=bool(result.exact), force_closure=result.force_closure,
            friction=args.friction,
        )
        if is_stdout(args.plot):
            sys.stdout.flush()
        else:
            say(f"wrote     {args.plot}")
    if interrupted:
        log.warning("interrupted: the result above is the best set found before the stop (Ctrl-C or SIGTERM)",
                    extra={"important": True})
        return EXIT_INTERRUPTED
    if result.status is Status.MEMORY_LIMIT:  # solved with a limit, as a time limit
        warn("out of memory: the result above is the best set found, with the bound proven before it", always=True)
    return EXIT_FAILED if result.force_closure is False else EXIT_OK
