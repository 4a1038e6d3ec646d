"""The tutorial notebook (examples/tutorial.py, a jupytext script) runs from top to bottom."""

from pathlib import Path

import pytest

TUTORIAL = Path(__file__).parents[1] / "examples" / "tutorial.py"


def test_tutorial_notebook_executes(tmp_path, monkeypatch):
    jupytext = pytest.importorskip("jupytext", reason="pip install -e '.[test]' installs jupytext")
    nbclient = pytest.importorskip("nbclient", reason="pip install -e '.[test]' installs nbclient")
    monkeypatch.setenv("WOUNDFLOW_TUTORIAL_DIR", str(tmp_path))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    notebook = jupytext.read(TUTORIAL)
    nbclient.NotebookClient(
        notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": tmp_path}}
    ).execute()
    outputs = "".join(out.get("text", "") for cell in notebook.cells for out in cell.get("outputs", []))
    # the fit finds the truth it was made from (treated-fiber with beta = 0.015)
    assert "beta: 0.01" in outputs and "(truth 0.015)" in outputs
    for name in ("layers.csv", "fit/fit.json", "fig1ab.png", "fig3.png", "map/results.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
