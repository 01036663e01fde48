"""The public API's annotations, checked by mypy (the modules listed are fully annotated)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Modules whose public functions carry annotations; mypy must accept each of them.
ANNOTATED = [
    "milpgrasp/result.py",
    "milpgrasp/solvers/__init__.py",
    "milpgrasp/instances.py",
]


@pytest.mark.slow
def test_mypy_accepts_the_annotated_public_api(tmp_path):
    pytest.importorskip("mypy")
    cmd = [sys.executable, "-m", "mypy", "--ignore-missing-imports", "--follow-imports=silent",
           "--cache-dir", str(tmp_path / "mypy"), *ANNOTATED]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_public_entry_points_are_annotated():
    import inspect

    import milpgrasp as mg

    for func in (mg.solve, mg.problem_from_model, mg.SelectionResult.from_dict, mg.SelectionResult.to_dict):
        sig = inspect.signature(func)
        assert sig.return_annotation is not inspect.Signature.empty, func.__qualname__
        for name, param in sig.parameters.items():
            if name not in ("self", "cls") and param.kind is not param.VAR_KEYWORD:
                assert param.annotation is not inspect.Parameter.empty, f"{func.__qualname__}({name})"
