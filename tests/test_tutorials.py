"""Execute every tutorial in docs/ (```python blocks in order, one namespace, cwd = a tmp dir).

A tutorial that breaks fails here, with the file, the block number and the block's first
line in the message.
"""

import os
import re
import traceback
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"
TUTORIALS = sorted((DOCS / "tutorials").glob("*.md")) + [DOCS / "index.md"]
_BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)


def python_blocks(text):
    """The ```python blocks of a Markdown text, in order (other fences are skipped)."""
    return [m.group(1) for m in _BLOCK.finditer(text)]


def run_markdown(path, workdir):
    """Run the blocks of `path` in one namespace with `workdir` as the current directory."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    blocks = python_blocks(Path(path).read_text())
    namespace = {"__name__": "__tutorial__"}
    old = os.getcwd()
    os.chdir(workdir)
    try:
        for number, code in enumerate(blocks, 1):
            try:
                exec(compile(code, f"{Path(path).name}[block {number}]", "exec"), namespace)
            except Exception:
                first = code.strip().splitlines()[0] if code.strip() else ""
                pytest.fail(
                    f"{Path(path).name}: block {number} ({first!r}) raised:\n{traceback.format_exc()}", pytrace=False
                )
    finally:
        os.chdir(old)
        plt.close("all")
    return blocks, namespace


def test_block_extraction():
    text = "intro\n```python\na = 1\n```\n```\nnot python\n```\n```python\nb = a + 1\n```\n"
    blocks = python_blocks(text)
    assert blocks == ["a = 1\n", "b = a + 1\n"]


def test_a_failing_block_is_reported_with_its_number(tmp_path):
    md = tmp_path / "broken.md"
    md.write_text("```python\nx = 1\n```\n\n```python\nraise RuntimeError('boom')\n```\n")
    with pytest.raises(pytest.fail.Exception, match=r"broken.md: block 2 .*boom"):
        run_markdown(md, tmp_path)


@pytest.mark.parametrize("path", [p for p in TUTORIALS if p.exists()], ids=lambda p: p.name)
def test_tutorial_runs(path, tmp_path):
    blocks, _ = run_markdown(path, tmp_path)
    if path.name != "index.md":
        assert blocks, f"{path.name} has no ```python blocks"
