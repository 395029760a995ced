"""docs/build.py: the HTML reference of the public API builds without a single pdoc warning."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_the_api_reference_builds_with_warnings_as_errors(tmp_path):
    out = tmp_path / "html"
    proc = subprocess.run([sys.executable, str(ROOT / "docs" / "build.py"), "--out", str(out), "--strict"],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-4000:]
    pages = {p.relative_to(out).as_posix() for p in out.rglob("*.html")}
    # one page per subpackage, and the front page carries the units / frames / shapes table
    for sub in ("cli", "cloud", "io", "measure", "plots", "seg", "stats", "synth"):
        assert f"sunkit/{sub}.html" in pages
    front = (out / "sunkit.html").read_text()
    assert "millimetres" in front and "x right, y down, z forward" in front and "<table" in front


@pytest.mark.slow
def test_the_readme_python_example_runs(tmp_path):
    readme = (ROOT / "README.md").read_text()
    block = readme.split("## From Python", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    assert len(block.strip().splitlines()) <= 12
    proc = subprocess.run([sys.executable, "-c", block], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "p0001" in proc.stdout and "p0002" in proc.stdout and " mm" in proc.stdout
