"""Packaging: the wheel carries every package and the bundled models as package data."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
tomllib = pytest.importorskip("tomllib")  # Python >= 3.11


def _config():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_the_package_list_names_every_package_on_disk():
    on_disk = {
        ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "milpgrasp").rglob("__init__.py")
    }
    listed = set(_config()["packages"])
    assert listed - {"milpgrasp.models"} == on_disk
    assert _config()["package-dir"] == {"milpgrasp.models": "models"}


@pytest.mark.slow
def test_the_wheel_ships_the_models_inside_the_package(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    (wheel,) = tmp_path.glob("milpgrasp-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    models = {Path(n).name for n in names if n.startswith("milpgrasp/models/")}
    expected = {p.name for p in (ROOT / "models").glob("*.ply")} | {"README.md"}
    assert expected <= models  # with generate.py, the script that made them
    assert not any(".data/data/" in n for n in names)  # no data-files any more
    assert "milpgrasp/solvers/bnb/search.py" in names and "milpgrasp/py.typed" in names
