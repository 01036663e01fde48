"""``milpgrasp tow``: where should aerial vehicles fly to carry a payload (Section 8)."""

from . import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, check_output, is_stdout, positive_seconds

HELP = "place aerial vehicles that tow a payload on ropes (the paper's Section 8)"

EPILOG = """\
Forces are in units of one vehicle's maximum thrust: k vehicles can never lift a weight above k.
Several --load values are planned one after the other and drawn side by side (the paper's Figure 6).
Exit status 1 here means that some chosen arrangement cannot lift its load. Ctrl-C (or SIGTERM)
stops: the plans found so far are still printed and written; loads not reached are skipped.

examples:
  milpgrasp tow --vehicles 4 --load 0.4 3.6 --plot towing.png
  milpgrasp tow --vehicles 3 --load 2.0 --ropes triangle --method milp --json plan.json
"""

#: Library parameter names -> the flag a user of this command typed.
FLAGS = {
    "n_vehicles": "-k/--vehicles", "k": "-k/--vehicles", "weight": "--load", "load": "--load",
    "acceleration": "--acceleration", "n_candidates": "--candidates", "radius": "--radius",
    "min_elevation": "--min-elevation", "layout": "--ropes", "ropes": "--ropes", "size": "--size",
    "payload_size": "--size", "directions": "--directions", "force_scale": "--force-scale",
    "torque_scale": "--torque-scale", "method": "--method", "time_limit": "--time-limit", "rng": "--seed",
    "seed": "--seed", "refine": "--refine", "min_separation": "--min-separation",
}

#: `-k/--vehicles` above the candidates is reported as a bare number: say which.
REWRITES = ((r"^`n_vehicles` must be <= (\d+), got (\d+)$",
             r"`-k/--vehicles` must be <= the number of `--candidates` (\1), got \2"),)


def register(subparsers):
    import argparse

    p = subparsers.add_parser(
        "tow", help=HELP, description=HELP, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--vehicles", "-k", type=int, default=4, help="number of vehicles to place (default 4)")
    p.add_argument("--load", type=float, nargs="+", default=[1.0], metavar="WEIGHT",
                   help="payload weight(s) in vehicle-thrust units (default 1.0)")
    p.add_argument("--acceleration", type=float, nargs=3, metavar=("AX", "AY", "AZ"),
                   help="expected payload acceleration in units of g (adds inertial load)")
    p.add_argument("--candidates", type=int, default=60,
                   help="candidate positions on the hemisphere (default 60; `n_candidates` in the Python API)")
    p.add_argument("--radius", type=float, default=4.0, help="hemisphere radius (default 4.0)")
    p.add_argument("--min-elevation", type=float, default=20.0, help="lowest ring's elevation in degrees (default 20)")
    p.add_argument("--ropes", default="corners", choices=("corners", "center", "pair", "triangle"),
                   help="attachment-point layout on the payload's top face (default corners)")
    p.add_argument("--size", type=float, nargs=3, default=(2.0, 1.2, 0.8), metavar=("X", "Y", "Z"),
                   help="payload box edge lengths (default 2.0 1.2 0.8)")
    p.add_argument("--directions", type=int, default=2,
                   help="direction grid resolution n (12 n^5 directions plus the 12 axes; default 2)")
    p.add_argument("--force-scale", type=float, default=0.5, help="expected force disturbance (default 0.5)")
    p.add_argument("--torque-scale", type=float, default=0.5, help="expected torque disturbance (default 0.5)")
    p.add_argument("--method", default="saturate+polish", help="selection method (default saturate+polish)")
    p.add_argument("--time-limit", type=positive_seconds, metavar="SECONDS",
                   help="time limit in seconds, > 0 (methods that take one)")
    p.add_argument("--seed", type=int, help="random seed (methods that take an rng)")
    p.add_argument("--refine", type=int, default=10, help="cutting-direction rounds for the lift check (default 10)")
    p.add_argument("--min-separation", type=float, metavar="DISTANCE",
                   help="no two vehicles closer than DISTANCE (same units as --radius; default: no minimum)")
    p.add_argument("--plot", metavar="FILE", help="draw the arrangement(s) to FILE (PNG, PDF, SVG; '-': a PNG on stdout)")
    p.add_argument("--json", metavar="FILE", help="write the plan(s) to FILE as JSON ('-': stdout)")
    p.set_defaults(run=run)
    return p


def _method_options(method, args):
    from ..solvers import method_options

    accepted = method_options(method)
    options = {}
    if args.time_limit is not None:
        if "time_limit" not in accepted:
            raise ValueError(f"`--time-limit`: method {method!r} takes no time limit")
        options["time_limit"] = args.time_limit
    if args.seed is not None:
        if "rng" not in accepted:
            raise ValueError(f"`--seed`: method {method!r} takes no random seed")
        options["rng"] = args.seed
    return options


def run(args):
    import json
    import sys
    import warnings

    import numpy as np

    from .. import towing
    from .._validation import check_real

    from .select import _PLOT_SUFFIXES

    if not args.load:
        raise ValueError("`--load` needs at least one weight")
    check_output(args.json, "--json")
    check_output(args.plot, "--plot", suffixes=_PLOT_SUFFIXES)
    if is_stdout(args.json) and is_stdout(args.plot):
        raise ValueError("`--json` and `--plot` cannot both be stdout ('-')")
    to_stdout = is_stdout(args.json) or is_stdout(args.plot)

    def say(text):
        # the summary: stdout, unless stdout carries the JSON or the picture; -q quiets stderr only
        if not to_stdout:
            print(text, file=sys.stdout)
        elif not args.quiet:
            print(text, file=sys.stderr)

    from ..solvers import check_extra

    check_extra(args.method)  # an unknown method, or one whose extra is missing: refused before any solve
    options = _method_options(args.method, args)
    points = towing.attachment_points(args.ropes, size=args.size)
    # (in degrees here: the API's check, in radians, would print the radians)
    check_real(args.min_elevation, "min_elevation", low=0.0, high=90.0, high_open=True)
    from ..result import Status

    for weight in args.load:  # (every load checked before the first is planned: no plan printed, then exit 2)
        towing.disturbance_wrenches(towing.load_wrench(weight, acceleration=args.acceleration),
                                    force_scale=args.force_scale, torque_scale=args.torque_scale)
    plans = []
    interrupted = False
    for weight in args.load:
        wrench = towing.load_wrench(weight, acceleration=args.acceleration)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", towing.LiftWarning)  # reported below, once per load
            plan = towing.plan(
                points, args.vehicles, load=wrench, method=args.method, n_candidates=args.candidates,
                radius=args.radius, min_elevation=np.radians(args.min_elevation), directions=args.directions,
                force_scale=args.force_scale, torque_scale=args.torque_scale, payload_size=args.size,
                refine=args.refine, min_separation=args.min_separation, **options,
            )
        plans.append(plan)
        elev = ", ".join(f"{e:.1f}" for e in np.degrees(plan.elevations))
        say(f"load {weight:g}: {args.vehicles} vehicles at candidates {plan.selected.tolist()} "
              f"(elevations {elev} deg, mean {np.degrees(plan.mean_elevation):.1f} deg)")
        if args.min_separation is not None and args.vehicles > 1:
            say(f"  closest pair of vehicles {plan.closest_distance:.4g} apart "
                  f"(--min-separation {args.min_separation:g})")
        say(f"  margin {plan.margin:.4g}, lift capacity {plan.lift_ratio:.4g} x load, "
              f"status {plan.result.status.value}, {plan.result.wall_time:.3g} s"
              + ("" if plan.can_lift else "  ** CANNOT LIFT: use more vehicles or a lighter load **"))
        if plan.result.status is Status.INTERRUPTED:
            interrupted = True  # keep what was found; the loads after this one are not planned
            break
    if args.json:
        payload = {
            "vehicles": args.vehicles, "ropes": args.ropes, "size": list(args.size), "method": args.method,
            "min_separation": args.min_separation,
            "plans": [p.to_dict() for p in plans],
        }
        if is_stdout(args.json):
            json.dump(payload, sys.stdout, indent=2)
            sys.stdout.write("\n")
            sys.stdout.flush()
        else:
            with open(args.json, "w") as fh:
                json.dump(payload, fh, indent=2)
            say(f"wrote {args.json}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig = towing.plot_arrangements(plans, path=None if is_stdout(args.plot) else args.plot)
        if is_stdout(args.plot):
            fig.savefig(sys.stdout.buffer, format="png")
            sys.stdout.flush()
        else:
            say(f"wrote {args.plot}")
        plt.close(fig)
    if interrupted:
        from .._logging import get_logger

        get_logger("milpgrasp.commands.tow").warning(
            f"interrupted: planned {len(plans)} of {len(args.load)} loads, the last one with the best arrangement "
            "found before the stop (Ctrl-C or SIGTERM)", extra={"important": True})
        return EXIT_INTERRUPTED
    return EXIT_OK if all(p.can_lift for p in plans) else EXIT_FAILED
