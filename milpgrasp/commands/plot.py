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


#: Library parameter -> command-line flag, for error messages.
FLAGS = {"gravity": "--gravity", "source": "--gravity-model", "metric": "--metric", "rows": "RESULTS"}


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
        help="weights (in unit contact forces) of Figure 4's panels, comma separated (default 0,3; with "
             "--gravity-model)",
    )
    p.set_defaults(run=run)
    return p


def run(args):
    import shutil
    import tempfile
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
    if args.gravity is not None and args.gravity_model is None:
        raise ValueError("`--gravity` sets Figure 4's weights: it needs `--gravity-model`")
    try:
        gravity = tuple(float(g) for g in ("0,3" if args.gravity is None else args.gravity).split(","))
    except ValueError:
        raise ValueError(f"`--gravity` must be comma-separated numbers, got {args.gravity!r}") from None
    # drawn into a folder of its own first: a figure that fails (Figure 4's model or weights) leaves
    # nothing in --out, not the figures drawn before it
    with tempfile.TemporaryDirectory(prefix="milpgrasp-plot-") as tmp:
        drawn = plot_results(rows, tmp, metric=args.metric, gravity_model=args.gravity_model, gravity=gravity)
        folder = Path(args.out)
        folder.mkdir(parents=True, exist_ok=True)
        written = {name: Path(shutil.move(str(path), str(folder / Path(path).name))) for name, path in drawn.items()}
    for name, path in written.items():
        print(f"{name}: {path}")
    return 0
