"""Benchmark "friction_certs": CPU and wall seconds of one certificate with friction, source trees interleaved.

The oracle's cost in the default solve is that of its certificates (``mg.true_quality`` at the default
``rel_tol=1e-3``). Fixed sets, the same in every tree: on the friction suite's problems
(:func:`benchmarks.friction._problem`: 100 candidates, Q∞, resolution 3) the set SATURATE picks on the
grid for each model, friction model (Coulomb 0.5 and 0.3, soft finger 0.5, pyramid 8 edges) and k, and
the default solve's answer (``mg.solve(problem)`` in the first tree) on the vase at k = 8, the hardest
certificates of the CLI target (issue 25). Each tree certifies every set in a process of its own (its
compiled cell loop loaded first), once per round, the trees' order reversed every other round, so that
they see the same load. Per set: the CPU seconds (``time.process_time``) of the call, the least over
the rounds, and the least wall seconds (the sides of a search run on two cores: :mod:`milpgrasp.oracle.cell_sides`);
the brackets must meet across trees (each lower end at most every upper end)::

    python -m benchmarks friction_certs [--trees=/work/main,.] [--models=airplane,...] [--k=6,8]
                                        [--frictions=coulomb-0.5,...] [--repeat=2] [--no-answers] [--no-write]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

import numpy as np

from ._report import cpu_body, table, write_section

MODELS = ("airplane", "brain", "gun", "shark", "vase")
FRICTIONS = ("coulomb-0.5", "coulomb-0.3", "soft-0.5", "pyramid-8")
KS = (6, 8)

# run in a tree's root: "sets" writes the fixed sets, "certify" the CPU seconds of each certificate
_WORKER = """
import json, os, sys, time
sys.path.insert(0, os.getcwd())
from benchmarks.friction import _problem
import milpgrasp as mg
mode, path, out = sys.argv[1:4]
tasks = json.load(open(path))
res = {}
if mode == "sets":
    from milpgrasp.report import table_results
    for key, (model, friction, k, kind) in tasks.items():
        problem = _problem(model, friction, k)
        if kind == "answer":
            res[key] = [int(i) for i in mg.solve(problem).selected]
        else:
            with table_results():
                res[key] = [int(i) for i in mg.solve(problem, "saturate").selected]
else:
    from milpgrasp.oracle import fast_cells
    fast_cells.load(True)
    fast_cells.load(False)
    forget = getattr(fast_cells, "forget", lambda: None)  # (a tree that keeps searches for a resume: a fresh one)
    for key, (model, friction, k, selected) in tasks.items():
        problem = _problem(model, friction, k)
        forget()
        t0, w0 = time.process_time(), time.perf_counter()
        t = mg.true_quality(problem, selected, time_limit=30.0, warn=False)
        res[key] = dict(cpu=time.process_time() - t0, wall=time.perf_counter() - w0, lower=t.lower, upper=t.upper,
                        limited=bool(t.limited), cells=int(t.evaluations))
json.dump(res, open(out, "w"))
"""


def _run(tree, mode, tasks):
    with tempfile.TemporaryDirectory() as tmp:
        path, out = os.path.join(tmp, "tasks.json"), os.path.join(tmp, "out.json")
        with open(path, "w") as fh:
            json.dump(tasks, fh)
        env = dict(os.environ, PYTHONPATH=os.path.abspath(tree))
        proc = subprocess.run([sys.executable, "-c", _WORKER, mode, path, out], cwd=tree, env=env,
                              capture_output=True, text=True)
        if proc.returncode:
            raise RuntimeError(f"worker failed in {tree}:\n{proc.stderr[-2000:]}")
        with open(out) as fh:
            return json.load(fh)


def measure(trees, models, frictions, ks, repeat, answers):
    specs = {f"{m} {f} {k} saturate": (m, f, k, "saturate") for m in models for f in frictions for k in ks}
    if answers and "vase" in models:
        specs.update({f"vase {f} 8 answer": ("vase", f, 8, "answer") for f in frictions})
    sets = _run(trees[0], "sets", specs)
    tasks = {key: (*specs[key][:3], sets[key]) for key in specs}
    runs = {tree: [] for tree in trees}
    for r in range(repeat):
        for tree in (trees if r % 2 == 0 else trees[::-1]):
            print(f"round {r + 1}: {tree}", flush=True)
            runs[tree].append(_run(tree, "certify", tasks))
    rows = {}
    for key in tasks:
        rows[key] = {tree: dict(runs[tree][0][key], cpu=min(run[key]["cpu"] for run in runs[tree]),
                                wall=min(run[key].get("wall", np.nan) for run in runs[tree])) for tree in trees}
    return rows


def report(trees, rows):
    names = [os.path.basename(os.path.abspath(t)) or t for t in trees]
    base = trees[0]
    meet = all(rows[key][a]["lower"] <= rows[key][b]["upper"] + 1e-9 * max(1.0, abs(rows[key][b]["upper"]))
               for key in rows for a in trees for b in trees)
    groups = {}
    for key, per in rows.items():
        groups.setdefault(" ".join(key.split()[1:2]), []).append(per)
    out = []
    for friction, pers in sorted(groups.items()):
        line = [friction, str(len(pers))]
        for what in ("cpu", "wall"):
            for tree in trees:
                line.append(f"{statistics.median(p[tree][what] for p in pers):.3f}")
            for tree in trees[1:]:
                line.append(f"{statistics.median(p[tree][what] / p[base][what] for p in pers):.2f}")
        out.append(line)
    heads = [head for what in ("CPU", "wall") for head in [f"{n} median {what} s" for n in names]
             + [f"{n} / {names[0]} {what} (median ratio)" for n in names[1:]]]
    summary = table(["friction", "sets", *heads], out)
    hard = sorted(rows, key=lambda key: -rows[key][base]["cpu"])[:10]
    detail = table(["set", *[f"{n} CPU s" for n in names], *[f"{n} wall s" for n in names],
                    *[f"{n} cells" for n in names], "lower", "upper"],
                   [[key, *[f"{rows[key][t][what]:.3f}" for what in ("cpu", "wall") for t in trees],
                     *[str(rows[key][t]["cells"]) for t in trees],
                     f"{rows[key][trees[-1]]['lower']:.6f}", f"{rows[key][trees[-1]]['upper']:.6f}"] for key in hard])
    totals = ", ".join(f"{n} {sum(rows[key][t]['cpu'] for key in rows):.2f} s" for n, t in zip(names, trees))
    walls = ", ".join(f"{n} {sum(rows[key][t]['wall'] for key in rows):.2f} s" for n, t in zip(names, trees))
    limited = sum(rows[key][t]["limited"] for key in rows for t in trees)
    return "\n\n".join([
        f"{len(rows)} sets. Total CPU: {totals}; total wall: {walls}. Brackets meet across trees: "
        f"{'yes' if meet else 'NO'}; effort limits hit: {limited}.",
        summary,
        f"The ten dearest certificates in {names[0]}:",
        detail,
    ])


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks friction_certs")
    parser.add_argument("--trees", default=".", help="comma-separated source trees (e.g. a main checkout and a branch)")
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--frictions", default=",".join(FRICTIONS))
    parser.add_argument("--k", default=",".join(map(str, KS)))
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--no-answers", action="store_true", help="leave out the default solve's vase k = 8 answers")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(list(argv))
    trees = [t for t in args.trees.split(",") if t]
    rows = measure(trees, [m for m in args.models.split(",") if m], [f for f in args.frictions.split(",") if f],
                   [int(k) for k in args.k.split(",") if k], max(1, args.repeat), not args.no_answers)
    body = cpu_body([
        "Sets: SATURATE's on the grid of each instance, and the default solve's vase k = 8 answers (solved in "
        f"{trees[0]}); per set the least CPU seconds of {max(1, args.repeat)} rounds (in each tree's own worker "
        "process, around the call alone), trees interleaved.",
        report(trees, rows),
    ])
    print(body)
    if not args.no_write:
        write_section("friction certificates", body, command=" ".join(["python -m benchmarks friction_certs", *argv]))


if __name__ == "__main__":
    main(sys.argv[1:])
