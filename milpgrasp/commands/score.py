"""``milpgrasp score``: the true quality of grasps given by contact points and normals.

Reads grasps from an ``.npz`` (arrays ``points`` and ``normals`` of shape ``(M, k, 3)``, the
normals pointing *out of* the object; optional ``mu`` of shape ``(M,)`` or ``(M, k)``), a JSON
file (``{"points": ..., "normals": ...}`` with the same shapes, a list of such grasps, or the
``--json`` of ``milpgrasp select``, whose ``normals`` point into the object and whose object's
centre of mass is used) or a CSV file (one row per contact: ``grasp,x,y,z,nx,ny,nz[,mu]``, a
header line allowed), and writes one row per grasp as JSON or CSV (see
:meth:`milpgrasp.scoring.GraspScores.rows`).
"""

from . import FRICTION_NAMES, OLD_FRICTION_NAMES, canonical_friction, check_output

HELP = "score given grasps (contact points and outward normals): Q1 / Q-inf, friction, critical mu"

EPILOG = """\
GRASPS: an .npz with arrays points and normals of shape (M, k, 3), normals pointing out of the
object (optional mu, (M,) or (M, k)); a JSON file {"points": ..., "normals": ...}, a list of
them, or the --json of 'milpgrasp select' (one grasp, its normals pointing in); or a CSV file
with one row per contact: grasp,x,y,z,nx,ny,nz[,mu]. Output: one row per grasp (quality,
upper, exact, force_closure, margin, method, worst direction); the JSON's header names the metric,
the friction model and its coefficients (mu null: each grasp's from the file).

examples:
  milpgrasp score grasps.npz --friction pyramid --mu 0.5 --edges 8 --center 0,0,0
  milpgrasp score grasps.csv --friction pyramid --model mug.ply --out scores.csv
  milpgrasp select vase -k 7 --json sel.json && milpgrasp score sel.json --model vase
"""

#: Library parameter -> command-line flag, for error messages.
FLAGS = {"points": "GRASPS", "normals": "GRASPS", "mu": "--mu", "center": "--center",
         "torque_scale": "--torque-scale", "obj": "--model", "metric": "--metric", "friction": "--friction",
         "gravity": "--gravity", "time_limit": "--time-limit", "edges": "--edges", "source": "--model"}


def register(subparsers):
    import argparse

    p = subparsers.add_parser("score", help=HELP, description=HELP, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("grasps", metavar="GRASPS", help="grasps file: .npz, .json or .csv (formats below)")
    p.add_argument("--friction", default="frictionless", choices=FRICTION_NAMES + tuple(OLD_FRICTION_NAMES),
                   help="friction model: frictionless, coulomb, pyramid or softfinger (default frictionless; "
                        "'none' and 'soft' are accepted for one release)")
    p.add_argument("--mu", type=float, help="friction coefficient (overrides the file's mu; default 0.5)")
    p.add_argument("--edges", type=int, help="pyramid edges, for --friction pyramid or --critical-mu (default 8)")
    p.add_argument("--torsional-mu", type=float, help="soft finger's torsional coefficient, for --friction softfinger "
                                                      "(default 0.1)")
    p.add_argument("--metric", default="q1", choices=("q1", "qinf"), help="metric (default q1: Ferrari-Canny)")
    p.add_argument("--center", help="x,y,z: the point torques are taken about (default: the file's, or --model's)")
    p.add_argument("--torque-scale", type=float, help="torques divided by this length (default 1)")
    p.add_argument("--model", help="the object (mesh, point cloud or bundled name): its centre of mass and "
                                   "ellipsoid norm")
    p.add_argument("--gravity", type=float, help="the object's weight in unit contact forces, along -z")
    p.add_argument("--time-limit", type=float,
                   help="seconds for the grasps the oracle scores (Q-inf, cones, Q1 of large pyramids)")
    p.add_argument("--critical-mu", action="store_true", help="add each grasp's critical friction coefficient "
                                                              "(pyramid with --edges)")
    p.add_argument("--out", default="-", help="output file, .json or .csv ('-': JSON on stdout, the default)")
    p.set_defaults(run=run)
    return p


def _read(path):
    """``(points, normals_outward, mu or None, center or None, ids or None)`` from a grasps file (`ids`: a
    CSV's own grasp ids, in the order the file first gives them)."""
    import json
    from pathlib import Path

    import numpy as np

    from .._validation import as_float_array

    file = Path(path)
    if not file.is_file():
        raise FileNotFoundError(f"grasps file {path!r} does not exist")
    suffix = file.suffix.lower()
    if suffix == ".npz":
        with np.load(file, allow_pickle=False) as data:
            missing = [k for k in ("points", "normals") if k not in data]
            if missing:
                raise ValueError(f'arrays "points" and "normals" are required in {path!r}; missing {missing}')
            mu = data["mu"] if "mu" in data else None
            center = data["center"] if "center" in data else None
            return data["points"], data["normals"], mu, center, None
    if suffix == ".json":
        try:
            doc = json.loads(file.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"grasps file {path!r} is not valid JSON ({exc})") from None
        if isinstance(doc, dict) and "selected" in doc and "object" in doc:
            # milpgrasp select's --json: one grasp, normals into the object
            missing = [key for key in ("points", "normals") if doc.get(key) is None]
            if missing or not isinstance(doc["object"], dict):
                what = f"keys {missing} are missing" if missing else '"object" is not an object'
                raise ValueError(f"grasps file {path!r} reads as the --json of 'milpgrasp select', but {what} "
                                 "(write it again with 'milpgrasp select ... --json FILE')")
            pts = as_float_array(doc["points"], "points")[None]
            center = doc["object"].get("center_of_mass")
            return pts, -as_float_array(doc["normals"], "normals")[None], None, center, None
        grasps = doc if isinstance(doc, list) else [doc]
        if not grasps or not all(isinstance(g, dict) and "points" in g and "normals" in g for g in grasps):
            raise ValueError(f'keys "points" and "normals" are required in every grasp of {path!r}')
        if len(grasps) == 1:
            g = grasps[0]
            mu = g.get("mu")
            return (g["points"], g["normals"], None if mu is None else np.asarray(mu, dtype=float), g.get("center"),
                    None)
        mus = [g.get("mu") for g in grasps]
        mu = None if all(m is None for m in mus) else np.asarray(mus, dtype=float)
        return [g["points"] for g in grasps], [g["normals"] for g in grasps], mu, None, None
    if suffix == ".csv":
        lines = [ln for ln in file.read_text().splitlines() if ln.strip()]
        if lines and not lines[0].split(",")[0].strip().lstrip("-").replace(".", "").isdigit():
            lines = lines[1:]  # a header
        try:
            table = np.array([[float(v) for v in ln.split(",")] for ln in lines])
        except ValueError as exc:
            raise ValueError(f"grasps file {path!r}: every row must be numbers grasp,x,y,z,nx,ny,nz[,mu] ({exc})") from None
        if table.ndim != 2 or table.shape[1] not in (7, 8):
            raise ValueError(f"grasps file {path!r}: rows must be grasp,x,y,z,nx,ny,nz[,mu] (7 or 8 columns)")
        ids, first, counts = np.unique(table[:, 0], return_index=True, return_counts=True)
        if len(set(counts.tolist())) > 1:
            raise ValueError(f"grasps file {path!r}: every grasp must have the same number of contacts, "
                             f"got {sorted(set(counts.tolist()))}")
        # the grasps in the order the file first names them, each keeping its own id
        rank = np.empty(len(ids), dtype=np.int64)
        rank[np.argsort(first, kind="stable")] = np.arange(len(ids))
        order = np.argsort(rank[np.searchsorted(ids, table[:, 0])], kind="stable")
        rows = table[order].reshape(len(ids), counts[0], table.shape[1])
        mu = rows[:, :, 7] if table.shape[1] == 8 else None
        return rows[:, :, 1:4], rows[:, :, 4:7], mu, None, rows[:, 0, 0]
    raise ValueError(f"grasps file {path!r}: expected a .npz, .json or .csv file")


def _friction_header(name, model, file_mu):
    """The friction model in the command's words (``softfinger``, not the library's ``soft``) and the
    coefficients it scored with: ``mu`` is null where each grasp's comes from the grasps file."""
    settings = {"friction": name}
    if name != "frictionless":
        settings["mu"] = None if file_mu is not None else float(model.mu)
    if name == "pyramid":
        settings["edges"] = int(model.edges)
    if name == "softfinger":
        settings["torsional_mu"] = float(model.torsional_mu)
    return settings


def run(args):
    import csv
    import json
    import logging
    import sys

    import numpy as np

    from ..friction import friction_model
    from ..objects import load_object
    from ..robust import critical_mu
    from ..scoring import score_grasps

    check_output(args.out, "--out", suffixes=(".json", ".csv"))  # (before any grasp is scored)
    if args.model is not None and args.center is not None:
        raise ValueError("give `--center` or `--model`, not both: `--model` takes torques about the object's "
                         "centre of mass")
    points, normals, file_mu, file_center, ids = _read(args.grasps)
    name = canonical_friction(args.friction, warn=logging.getLogger(__name__).warning)
    if args.mu is not None and name == "frictionless":
        raise ValueError("`--mu` needs `--friction` pyramid, coulomb or softfinger")
    if args.edges is not None and name != "pyramid" and not args.critical_mu:
        raise ValueError(f"`--edges` does not apply to `--friction {name}`: it is used by `--friction pyramid` "
                         "and `--critical-mu`")
    if args.torsional_mu is not None and name != "softfinger":
        raise ValueError(f"`--torsional-mu` does not apply to `--friction {name}`: it is used by "
                         "`--friction softfinger`")
    if args.time_limit is not None and not args.time_limit > 0:
        raise ValueError(f"`--time-limit` must be > 0 seconds, got {args.time_limit}")
    edges = 8 if args.edges is None else args.edges
    model = friction_model(name, mu=0.5 if args.mu is None else args.mu, edges=edges,
                           torsional_mu=0.1 if args.torsional_mu is None else args.torsional_mu)
    if file_mu is not None and name == "frictionless":
        logging.getLogger(__name__).warning("the grasps file gives `mu`, which `--friction frictionless` does not "
                                            "use; choose a friction model to score with it")
    mu = None if (args.mu is not None or name == "frictionless") else file_mu
    obj = None
    center = None
    if args.model is not None:
        obj = load_object(args.model)
    elif args.center is not None:
        try:
            center = [float(v) for v in args.center.split(",")]
        except ValueError:
            raise ValueError(f"`--center` must be x,y,z numbers, got {args.center!r}") from None
    else:
        center = file_center
    scores = score_grasps(points, normals, friction=model, metric=args.metric, mu=mu, center=center,
                          torque_scale=args.torque_scale, obj=obj, gravity=args.gravity, time_limit=args.time_limit)
    rows = scores.rows()
    if ids is not None:  # (a CSV's grasps keep the file's ids)
        for row, ident in zip(rows, ids):
            row["grasp"] = int(ident) if float(ident).is_integer() else float(ident)
    if args.critical_mu:
        crit = critical_mu(points, normals, edges=edges)
        for row, value in zip(rows, crit):
            row["critical_mu"] = float(value) if np.isfinite(value) else None
    out = args.out
    if out.lower().endswith(".csv"):
        with open(out, "w", newline="") as fh:
            fields = [k for k in rows[0] if k != "direction"] + [f"direction_{i}" for i in range(len(rows[0]["direction"]))]
            writer = csv.DictWriter(fh, fieldnames=fields)
            writer.writeheader()
            for row in rows:
                flat = {k: v for k, v in row.items() if k != "direction"}
                flat.update({f"direction_{i}": v for i, v in enumerate(row["direction"])})
                writer.writerow(flat)
        print(f"scored {len(rows)} grasps ({scores.force_closure.sum()} force closure) -> {out}", file=sys.stderr)
        return 0
    doc = {"metric": scores.metric, **_friction_header(name, model, mu), "n_grasps": len(rows), "grasps": rows}
    text = json.dumps(doc, indent=2, allow_nan=False)  # (strict JSON: a non-finite number is refused, not written)
    if out == "-":
        sys.stdout.write(text + "\n")
    else:
        with open(out, "w") as fh:
            fh.write(text)
        print(f"scored {len(rows)} grasps ({scores.force_closure.sum()} force closure) -> {out}", file=sys.stderr)
    return 0
