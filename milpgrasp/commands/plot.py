"""``milpgrasp plot``: the paper's figures from a sweep's results (see :mod:`milpgrasp.figures`)."""

HELP = "draw Figures 2-4 and the anytime plot from 'milpgrasp bench' results"

EPILOG = """\
Writes fig2_quality.png, fig3_time.png and anytime.png to --out (and fig4_gravity.png with
--gravity-model), one per figure, and prints where each went.

examples:
  milpgrasp plot results.jsonl
  milpgrasp plot results.jsonl --out figs --metric q1
  milpgrasp plot results.jsonl --gravity-model brain --gravity 0,3
"""


def register(subparsers):
    import argparse

    p = subparsers.add_parser("plot", help=HELP, description=HELP, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("results", help="JSON-lines results file written by 'milpgrasp bench'")
    p.add_argument("--out", default="figures", help="output directory for the PNGs (default: figures)")
    p.add_argument("--metric", default="qinf", choices=("qinf", "q1"), help="metric of Figures 2 and 3 (default qinf)")
    p.add_argument("--gravity-model", metavar="MODEL", help="also draw Figure 4 (contacts without/with gravity) on MODEL")
    p.add_argument(
        "--gravity",
        default="0,3",
        help="weights (in unit contact forces) of Figure 4's panels, comma separated (default 0,3)",
    )
    p.set_defaults(run=run)
    return p


def run(args):
    from pathlib import Path

    from . import check_output

    from ..sweeps import read_results
    from ..figures import plot_results

    check_output(args.out, "--out", stdout=False, directory=True)
    if not Path(args.results).is_file():
        raise FileNotFoundError(f"results file {args.results!r} does not exist")
    rows = read_results(args.results)
    if not rows:
        raise ValueError(f"results file {args.results!r} holds no rows")
    try:
        gravity = tuple(float(g) for g in args.gravity.split(","))
    except ValueError:
        raise ValueError(f"`--gravity` must be comma-separated numbers, got {args.gravity!r}") from None
    written = plot_results(rows, args.out, metric=args.metric, gravity_model=args.gravity_model, gravity=gravity)
    for name, path in written.items():
        print(f"{name}: {path}")
    return 0
