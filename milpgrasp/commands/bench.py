"""``milpgrasp bench``: a resumable solver comparison sweep (the library: :mod:`milpgrasp.sweeps`)."""

import json
import sys

from . import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, check_output, positive_seconds

HELP = "run a solver comparison sweep (objects x k x methods x seeds), resumable"

EPILOG = """\
Settings come from CONFIG (.toml or .json, schema: python -c "import milpgrasp.sweeps as s; help(s)")
and/or the list options below (a list option overrides the config's key). Lists are comma
separated; k also takes start:stop:step with the stop inclusive (the paper's 7:39:4).

examples:
  milpgrasp bench --models airplane,brain --k 7:39:4 --methods saturate,random,bnb --time-limit 60
  milpgrasp bench sweep.toml --workers 2 --results runs.jsonl
  milpgrasp bench sweep.toml --scheduler tcp://10.0.0.5:8786
Rerunning the same command skips the runs already in the results file. One sweep at a
time holds a results file: a second one refuses (exit 2), or waits with --wait. Lines of
the file that are not results rows go to RESULTS.quarantine; a file with no results row
is refused untouched. Ctrl-C (or SIGTERM) stops the sweep; the runs that were in flight
have no row and run on the next invocation. Exit status 1 here means that every run of
this invocation ended in status 'error'. Friction settings: frictionless, coulomb:MU,
pyramid:MU:EDGES, softfinger:MU:TORSION ('none' and 'soft' accepted for one release).
Guarantees: docs/guarantees.md.
"""


def register(subparsers):
    import argparse

    p = subparsers.add_parser(
        "bench", help=HELP, description=HELP, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("config", nargs="?", help="sweep config file (.toml or .json)")
    p.add_argument("--models", help="bundled model names, mesh paths or 'random-table'")
    p.add_argument("--k", help="numbers of contacts: 7,11,15 or 7:39:4")
    p.add_argument("--methods", help="method names, e.g. saturate,saturate+polish,bnb,milp")
    p.add_argument("--seeds", help="candidate sample seeds (default 0)")
    p.add_argument("--metrics", help="qinf and/or q1 (default qinf)")
    p.add_argument("--frictions", help="frictionless, coulomb:MU, pyramid:MU:EDGES, softfinger:MU:TORSION")
    p.add_argument("--gravity", help="gravity magnitudes (default 0)")
    p.add_argument("--candidates", type=int,
                   help="candidate contacts per instance (default 100; `n_candidates` in the Python API)")
    p.add_argument("--resolution", type=int, help="direction grid resolution n (default 3)")
    p.add_argument(
        "--option",
        "-o",
        action="append",
        default=[],
        metavar="[METHOD.]KEY=VALUE",
        help="a method option (VALUE parsed as JSON when it can be), repeatable",
    )
    p.add_argument("--time-limit", type=positive_seconds, metavar="SECONDS",
                   help="time limit in seconds (> 0) for every method that takes one")
    p.add_argument("--results", help="JSON-lines results file (default: the config's, else results.jsonl)")
    p.add_argument("--workers", type=int, help="local worker processes (default: number of CPUs)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster at ADDRESS instead")
    p.add_argument("--threads", type=int, default=1, help="HiGHS/BLAS threads per run (default 1)")
    p.add_argument("--wait", action="store_true", help="wait for another sweep on the results file instead of refusing")
    p.add_argument("--retry-errors", action="store_true", help="rerun runs recorded with status 'error'")
    p.add_argument("--dry-run", action="store_true", help="list the pending runs and exit")
    p.set_defaults(run=run)
    return p


def _parse_value(text):
    try:
        return json.loads(text)
    except ValueError:
        return text


def _options(items, time_limit):
    options = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"`--option` must look like KEY=VALUE or METHOD.KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        key = key.strip()
        if not key:
            raise ValueError(f"`--option` must look like KEY=VALUE or METHOD.KEY=VALUE, got {item!r}")
        if "." in key:
            method, key = key.rsplit(".", 1)
            options.setdefault(method, {})
            if not isinstance(options[method], dict):
                raise ValueError(f"`--option`: {method!r} is both an option and a method")
            options[method][key] = _parse_value(value)
        else:
            options[key] = _parse_value(value)
    if time_limit is not None:
        options["time_limit"] = time_limit
    return options


def _forget_handled_interrupt():
    """Let ``python -m milpgrasp`` end with our exit status 130 after a handled Ctrl-C.

    CPython (3.11 and earlier here) sets a global flag when a KeyboardInterrupt passes
    through code run by ``exec`` of a string (numba and dataclasses generate such code),
    even when the interrupt is caught later, and a ``python -m`` process with the flag set
    kills itself with SIGINT at exit instead of returning its status. The flag moved into
    the runtime's private state in 3.12, out of reach; there a shell still sees 130.
    """
    if sys.version_info >= (3, 12):
        return
    try:
        import ctypes

        ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt").value = 0
    except (ImportError, AttributeError, ValueError, OSError):  # not CPython, or another build
        pass


def _try_options(sweep):
    """Each method's options tried on a tiny table of each of the sweep's metrics, before the first run: a
    value the method refuses (``rel_gap=-1``, an unknown engine) ends the command with exit status 2
    rather than in one error row per run (a few ms a method)."""
    import numpy as np

    from ..problem import SelectionProblem
    from ..solvers import method_info, solve

    table = np.random.default_rng(0).random((6, 5)) - 0.3
    for method in sweep.methods:
        options = sweep.method_options(method)
        for metric in (m for m in sweep.metrics if options and m in method_info(method).metrics):
            try:
                solve(SelectionProblem.from_table(table, 2, metric=metric, offset=np.zeros(6)), method, **options)
            except ImportError:
                break  # (an extra not installed: each run says so, as before)
            except (ValueError, TypeError) as exc:
                raise ValueError(f"method {method!r} refuses its options: {exc}") from None


def run(args):
    import warnings

    from .._logging import get_logger
    from ..sweeps import Sweep, SweepInterrupted, load_config, run_sweep

    log = get_logger("milpgrasp.commands.bench")

    config = load_config(args.config) if args.config else {}
    for name in ("models", "k", "methods", "seeds", "metrics", "frictions", "gravity", "candidates", "resolution"):
        value = getattr(args, name)
        if value is not None:
            config[name] = value
    cli_options = _options(args.option, args.time_limit)
    if cli_options:
        merged = dict(config.get("options", {}))
        for key, value in cli_options.items():
            if isinstance(value, dict) and isinstance(merged.get(key), dict):
                merged[key] = {**merged[key], **value}
            else:
                merged[key] = value
        config["options"] = merged
    results = args.results or config.pop("results", None) or "results.jsonl"
    config.pop("results", None)
    if not args.config and not all(key in config for key in ("models", "k", "methods")):
        raise ValueError("give a CONFIG file or at least --models, --k and --methods")
    check_output(results, "--results", stdout=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FutureWarning)
        sweep = Sweep.from_config(config)
    for w in caught:  # an old spelling: said in the command's words, once
        log.warning(str(w.message).replace("config key", "key"), extra={"important": True})
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"`--workers` must be >= 1, got {args.workers}")
    if args.threads is not None and args.threads < 1:
        raise ValueError(f"`--threads` must be >= 1, got {args.threads}")
    _try_options(sweep)
    if args.dry_run:
        from ..sweeps.results import pending_runs

        runs = sweep.runs()
        pending = pending_runs(sweep, results, retry_errors=args.retry_errors)
        for spec in pending:
            print(f"{spec.key}  {spec.label()}")
        print(f"{len(pending)} of {len(runs)} runs pending ({results})", file=sys.stderr)
        return EXIT_OK
    try:
        rows = run_sweep(
            sweep,
            results,
            workers=args.workers,
            scheduler=args.scheduler,
            threads=args.threads,
            progress=not args.quiet,
            retry_errors=args.retry_errors,
            wait=args.wait,
        )
    except SweepInterrupted as stop:
        print(
            f"interrupted: {len(stop.rows)} runs written to {results}; the runs in flight are pending, "
            "rerun the same command to resume",
            file=sys.stderr,
        )
        _forget_handled_interrupt()
        return EXIT_INTERRUPTED
    errors = sum(row["status"] == "error" for row in rows)
    print(f"{len(rows)} runs written to {results}" + (f" ({errors} with status 'error')" if errors else ""))
    if rows and errors == len(rows):
        log.warning(f"every run ended in status 'error' (the first: {rows[0].get('message', '')})",
                    extra={"important": True})
        return EXIT_FAILED
    return EXIT_OK
