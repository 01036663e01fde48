"""Benchmark "friction_cli": the default solve with friction from the command line, trees interleaved.

The 30 CLI solves of issue 25's default-solve target (five bundled models x {Coulomb 0.5, pyramid
8 edges, soft finger 0.5} x k in {4, 8}, 100 candidates), optionally on meshes exported from
trimesh (held-out shapes: a torus, a capsule, a noisy icosphere), each one
``python -m milpgrasp select MESH -k K --friction ... --json -`` in its own process, run once per
source tree (e.g. main and a branch) one right after the other, so that both see the same load.
Per solve: the solve's ``wall_time`` from the JSON, the whole process's wall and CPU seconds
(``process``: the interpreter, the imports, the mesh load, the problem's build, the solve, the output
and the exit; its CPU from ``RUSAGE_CHILDREN``), the solve's CPU seconds (``time.process_time``
around ``milpgrasp.solvers.solve`` in the CLI process, by a wrapper that calls the CLI's own
``main``), the certified lower end (``quality``) and its bracket. *Best known*: the optimum the
exact column proved in ``benchmarks/results/friction*.jsonl`` (bundled models), else the largest
certified lower end of this run. Prints a Markdown table; writes nothing::

    python -m benchmarks friction_cli [--trees=MAIN,BRANCH] [--models=airplane,...] [--k=4,8]
                                      [--frictions=coulomb,pyramid,soft] [--held-out] [--repeat=1]
                                      [--metric=qinf|q1]
"""

import argparse
import glob
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODELS = ("airplane", "brain", "gun", "shark", "vase")
FRICTIONS = {
    "coulomb": (["--friction", "coulomb", "--mu", "0.5"], "coulomb-0.5"),
    "pyramid": (["--friction", "pyramid", "--edges", "8"], "pyramid-8"),
    "pyramid16": (["--friction", "pyramid", "--edges", "16"], "pyramid-16"),  # (finer pyramids: Q1's hull size)
    "pyramid32": (["--friction", "pyramid", "--edges", "32"], "pyramid-32"),
    "soft": (["--friction", "soft", "--mu", "0.5"], "soft-0.5"),
    "frictionless": ([], "frictionless"),  # (not in the default set: the check that it did not get worse)
}
HELD_OUT = ("torus", "capsule", "icosphere")

# runs the CLI as the console script does (``main()`` reads sys.argv, so the process ends by the
# command line's own fast exit, as a user's does) and reports the solve's CPU seconds on stderr
# from an exit handler (which that exit runs)
_WRAPPER = """
import atexit, sys, time
import milpgrasp.solvers as solvers
solve = solvers.solve
spent = []
def timed(*args, **kwargs):
    cpu = time.process_time()
    try:
        return solve(*args, **kwargs)
    finally:
        spent.append(time.process_time() - cpu)
solvers.solve = timed
atexit.register(lambda: sys.stderr.write("SOLVE_CPU %r\\n" % (sum(spent),)))
def compiles():  # the kernels' specialisations this process compiled (a warm cache: none)
    found = 0
    for name, module in list(sys.modules.items()):
        if name.startswith("milpgrasp.") and "numba" in sys.modules:
            for value in list(vars(module).values()):
                stats = getattr(value, "stats", None)
                if getattr(value, "py_func", None) is not None and stats is not None and hasattr(stats, "cache_misses"):
                    found += sum(stats.cache_misses.values())
    sys.stderr.write("COMPILES %d\\n" % found)
atexit.register(compiles)
from milpgrasp.cli import main
sys.argv[0] = "milpgrasp"
sys.exit(main())
"""


def held_out_meshes(folder):
    """The held-out meshes exported from trimesh into `folder`: name -> path."""
    import numpy as np
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    rng = np.random.default_rng(0)
    sphere.vertices = sphere.vertices * (1.0 + 0.05 * rng.standard_normal((len(sphere.vertices), 1)))
    meshes = {
        "torus": trimesh.creation.torus(1.0, 0.35, 48, 24),
        "capsule": trimesh.creation.capsule(1.5, 0.4, [24, 24]),
        "icosphere": sphere,
    }
    paths = {}
    for name, mesh in meshes.items():
        paths[name] = os.path.join(folder, f"{name}.ply")
        mesh.export(paths[name])
    return paths


def proven_optima():
    """(model, friction name, k) -> the proven optimum's certified lower end, from the results files."""
    best = {}
    for path in glob.glob(str(HERE / "results" / "friction*.jsonl")):
        with open(path) as f:
            for line in f:
                row = json.loads(line)
                if row.get("column") == "exact" and row.get("status") == "optimal":
                    key = (row["model"], row["friction"], row["k"])
                    best[key] = max(best.get(key, 0.0), row["lower"])
    return best


def run_one(tree, mesh, k, friction, metric="qinf"):
    """One CLI solve with `tree`'s milpgrasp: a dict of the figures."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, "-c", _WRAPPER, "select", mesh, "-k", str(k), *FRICTIONS[friction][0], "--metric", metric,
           "--json", "-"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # (one child at a time: this one's CPU)
    process_cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    if proc.returncode != 0:
        return {"error": proc.stderr[-500:], "elapsed": elapsed}
    data = json.loads(proc.stdout)
    cpu = next((float(line.split()[1]) for line in proc.stderr.splitlines() if line.startswith("SOLVE_CPU")), float("nan"))
    compiled = next((int(line.split()[1]) for line in proc.stderr.splitlines() if line.startswith("COMPILES")), None)
    return {"wall": data["wall_time"], "cpu": cpu, "lower": data["quality"], "upper": data["margin_upper"],
            "selected": data["selected"], "elapsed": elapsed, "process_cpu": process_cpu, "load": os.getloadavg()[0],
            "compiles": compiled}


def main(argv=()):
    ap = argparse.ArgumentParser(prog="python -m benchmarks friction_cli")
    ap.add_argument("--trees", default=".", help="comma-separated source trees (e.g. a main checkout and a branch)")
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--k", default="4,8")
    ap.add_argument("--frictions", default="coulomb,pyramid,soft")
    ap.add_argument("--held-out", action="store_true", help="also the trimesh meshes")
    ap.add_argument("--only-held-out", action="store_true")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--metric", choices=("qinf", "q1"), default="qinf",
                    help="the quality metric (q1: best known from this run; the proven optima are Q-inf's)")
    ap.add_argument("--jsonl", default=None, help="append every solve to this file")
    args = ap.parse_args(list(argv))
    trees = [Path(t).resolve() for t in args.trees.split(",")]
    meshes = {} if args.only_held_out else {m: str(Path("models") / f"{m}.ply") for m in args.models.split(",")}
    tmp = tempfile.mkdtemp(prefix="friction_cli_")
    if args.held_out or args.only_held_out:
        meshes.update(held_out_meshes(tmp))
    instances = [(m, f, int(k)) for m in meshes for f in args.frictions.split(",") for k in args.k.split(",")]
    rows = {}
    for rep in range(args.repeat):
        for inst in instances:
            for t, tree in enumerate(trees if (rep + len(rows)) % 2 == 0 else trees[::-1]):
                mesh = meshes[inst[0]] if os.path.isabs(meshes[inst[0]]) else str(tree / meshes[inst[0]])
                res = run_one(tree, mesh, inst[2], inst[1], args.metric)
                res.update(tree=str(tree), instance=inst, rep=rep)
                rows.setdefault(inst, {}).setdefault(str(tree), []).append(res)
                shown = ("wall", "cpu", "elapsed", "process_cpu", "lower", "error", "load", "compiles")
                print(inst, tree.name, {k: v for k, v in res.items() if k in shown},
                      flush=True)
                if args.jsonl:
                    with open(args.jsonl, "a") as f:
                        f.write(json.dumps(res) + "\n")
    report(rows, trees, instances, args.metric)


def report(rows, trees, instances, metric="qinf"):
    proven = proven_optima() if metric == "qinf" else {}
    names = [t.name or str(t) for t in trees]
    head = ["instance"] + [f"{n} {c}" for n in names for c in ("wall s", "process s", "CPU s", "lower")] + \
        ["best known"] + \
        [f"{n} / best" for n in names]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    shares = {str(t): [] for t in trees}
    for inst in instances:
        runs = rows.get(inst, {})
        lowers = [r["lower"] for rs in runs.values() for r in rs if "lower" in r]
        key = (inst[0], FRICTIONS[inst[1]][1], inst[2])
        best = max(lowers + [proven.get(key, 0.0)])
        cells = [f"{inst[0]} {inst[1]} {inst[2]}"]
        ratio = []
        for t in trees:
            rs = [r for r in runs.get(str(t), []) if "lower" in r]
            if not rs:
                cells += ["-", "-", "-", "-"]
                ratio.append("-")
                continue
            cells += [f"{statistics.median(r[c] for r in rs):.2f}" for c in ("wall", "elapsed", "cpu")]
            cells.append(f"{min(r['lower'] for r in rs):.4f}")
            share = min(r["lower"] for r in rs) / best if best > 0 else float("nan")
            shares[str(t)].append((share, [r["wall"] for r in rs], [r["cpu"] for r in rs], [r["elapsed"] for r in rs]))
            ratio.append(f"{share:.3f}")
        cells.append(f"{best:.4f}" + (" (proven)" if key in proven and proven[key] >= best - 1e-9 else ""))
        print("| " + " | ".join(cells + ratio) + " |")
    print()
    for t, n in zip(trees, names):
        s = shares[str(t)]
        if not s:
            continue
        walls = [w for _, ws, _, _ in s for w in ws]
        cpus = [c for _, _, cs, _ in s for c in cs]
        whole = [e for _, _, _, es in s for e in es]
        whole_cpu = [r.get("process_cpu", float("nan")) for rs in rows.values() for r in rs.get(str(t), [])
                     if "lower" in r]
        print(f"{n}: >= 95% of best known {sum(x >= 0.95 for x, _, _, _ in s)}/{len(s)}; "
              f"median wall {statistics.median(walls):.2f} s, "
              f"median CPU {statistics.median(cpus):.2f} s, total CPU {sum(cpus):.1f} s; under 2 s wall "
              f"{sum(w < 2 for w in walls)}/{len(walls)}, under 2 CPU s {sum(c < 2 for c in cpus)}/{len(cpus)}; "
              f"the whole process: median {statistics.median(whole):.2f} s, "
              f"under 2 s {sum(e < 2 for e in whole)}/{len(whole)}, "
              f"median CPU {statistics.median(whole_cpu):.2f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
