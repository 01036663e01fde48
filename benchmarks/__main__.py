"""Run benchmarks: ``python -m benchmarks [NAME ...] [OPTIONS]`` (all of them without names).

Each ``benchmarks/<name>.py`` module provides ``main(argv)``.
"""

import sys
from importlib import import_module
from pathlib import Path

HERE = Path(__file__).resolve().parent


def available():
    return sorted(p.stem for p in HERE.glob("*.py") if not p.stem.startswith("_"))


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    # leading words name benchmarks; everything from the first option on goes to each of them
    split = next((i for i, a in enumerate(argv) if a.startswith("-")), len(argv))
    names, rest = argv[:split], argv[split:]
    valid = available()
    unknown = [n for n in names if n not in valid]
    if unknown:
        print(f"unknown benchmark(s) {unknown}; valid: {valid}", file=sys.stderr)
        return 2
    for name in names or valid:
        print(f"== benchmark {name}", flush=True)
        import_module(f"benchmarks.{name}").main(rest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
