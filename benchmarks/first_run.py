"""The first run: ``milpgrasp select`` on an empty compile cache against a warm one.

``python -m benchmarks first_run`` runs each command in a fresh interpreter
(``python -m milpgrasp ...``) with ``MILPGRASP_CACHE_DIR`` pointing at a new, empty
temporary directory, in three ways:

- **cold**: the default policy of :mod:`milpgrasp._jit` (the kernels compile in a background
  process, the run takes its NumPy paths meanwhile); the background compiles the run
  started are stopped before the next run, so every cold run is cold;
- **cold, compiled in the run** (``MILPGRASP_JIT=sync``: the kernels compile in the run that
  needs them, as before the policy; the baseline);
- **warm**: the cache filled once by ``python -m milpgrasp._jit warm`` (what an installer may
  run; its time is reported too), then the same command.

It reports the median over `--repeat` runs of the wall time of the whole command and of the
solve time the command reports, the quality and the nodes of the runs, for the demo
(``select``: brain, k = 11, 100 candidates, saturate+polish on the true metric) and for
``select --method dsearch --time-limit 10``.
"""

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ._report import machine, table, write_section

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = (("demo: select", ["select"]),
            ("select --method dsearch --time-limit 10", ["select", "--method", "dsearch", "--time-limit", "10"]))


def _env(cache, mode):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "MILPGRASP_JIT")}
    env["MILPGRASP_CACHE_DIR"] = str(cache)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    if mode == "sync":
        env["MILPGRASP_JIT"] = "sync"
    return env


def _stop_background(cache):
    """Stop the background compiles a run started (their pids are in their lock files)."""
    for lock in Path(cache).glob("*/WARMING"):
        try:
            os.killpg(int(float(lock.read_text().split()[0])), signal.SIGTERM)
        except (OSError, ValueError, IndexError):
            pass


def _run(args, cache, mode, out):
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "milpgrasp", *args, "--json", str(out)], env=_env(cache, mode),
                          capture_output=True, text=True, cwd=str(out.parent))
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{args} exited {proc.returncode}: {proc.stderr[-2000:]}")
    result = json.loads(out.read_text())["result"]
    notes = [line for line in proc.stderr.splitlines() if "compiling" in line]
    return {"wall": wall, "solve": result["wall_time"], "quality": result["quality"], "nodes": result["nodes"],
            "lines": len(notes)}


def _fmt(runs, key, digits=2):
    return f"{statistics.median(r[key] for r in runs):.{digits}f}"


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks first_run")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks.md")
    args = parser.parse_args(list(argv))
    rows = []
    with tempfile.TemporaryDirectory(prefix="milpgrasp-first-run-") as tmp:
        tmp = Path(tmp)
        out = tmp / "result.json"
        warm_cache = tmp / "warm"
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "milpgrasp._jit", "warm", "--no-nice"], env=_env(warm_cache, "sync"),
                       check=True, capture_output=True)
        install = time.perf_counter() - start
        print(f"python -m milpgrasp._jit warm (every kernel module): {install:.1f} s", flush=True)
        for label, command in COMMANDS:
            found = {}
            for mode in ("cold", "sync", "warm"):
                runs = []
                for r in range(args.repeat):
                    cache = warm_cache if mode == "warm" else tmp / f"{mode}-{label[:4]}-{r}"
                    try:
                        runs.append(_run(command, cache, mode, out))
                    finally:
                        if mode != "warm":
                            _stop_background(cache)
                    print(f"{label:42s} {mode:5s} wall {runs[-1]['wall']:6.2f} s  solve {runs[-1]['solve']:6.2f} s  "
                          f"quality {runs[-1]['quality']:.4f}  nodes {runs[-1]['nodes']}", flush=True)
                found[mode] = runs
            ratio = (statistics.median(r["wall"] for r in found["sync"])
                     / statistics.median(r["wall"] for r in found["cold"]))
            for mode, name in (("cold", "empty cache (background compile, NumPy meanwhile)"),
                               ("sync", "empty cache, compiled in the run (baseline)"), ("warm", "warm cache")):
                runs = found[mode]
                rows.append([label, name, _fmt(runs, "wall"), _fmt(runs, "solve"),
                             " / ".join(f"{r['quality']:.4f}" for r in runs), " / ".join(str(r["nodes"]) for r in runs),
                             f"{ratio:.1f}x" if mode == "cold" else ""])
    body = "\n".join([
        f"Each run a fresh interpreter (`python -m milpgrasp select ...`) with `MILPGRASP_CACHE_DIR` a new empty "
        f"directory (cold) or one filled by `python -m milpgrasp._jit warm` ({install:.1f} s for every kernel module: "
        "what an installer may run). Medians of "
        f"{args.repeat} runs, wall time of the whole command and the solve time it reports; the quality and nodes "
        "of every run. Taken with other jobs running on the machine: read the ratios.",
        "",
        table(["command", "cache", "wall s", "solve s", "quality", "nodes", "baseline / cold"], rows),
        "",
        f"Machine: {machine()}.",
    ])
    print(body)
    if not args.no_write:
        write_section("first_run", body, argv=argv)
