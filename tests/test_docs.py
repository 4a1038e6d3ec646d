"""The API reference builds from the docstrings with warnings treated as errors."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def test_api_reference_builds_strictly(tmp_path):
    pytest.importorskip("mkdocstrings", reason="pip install -e '.[test]' installs the docs extra")
    if shutil.which("mkdocs") is None:
        pytest.skip("mkdocs is not on PATH")
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    solvers = (tmp_path / "site" / "api" / "solvers" / "index.html").read_text()
    assert "woundflow.solvers.lagrangian" in solvers  # submodules are documented, not only the package
