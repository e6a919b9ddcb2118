"""The notebooks run end to end on a short scenario (a broken notebook fails CI)."""

from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
SHORT = """
name = "short"
start_speed = 10.0
[[segment]]
kind = "straight"
length = 30.0
[[segment]]
kind = "arc"
radius = 20.0
angle_deg = 60.0
[[segment]]
kind = "straight"
length = 20.0
"""


def test_compare_planners_notebook_runs(tmp_path, monkeypatch):
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT)
    monkeypatch.setenv("NEARLIMIT_SCENARIO", str(scenario))
    monkeypatch.setenv("NEARLIMIT_PLANNERS", "nlp scp")
    monkeypatch.setenv("NEARLIMIT_NOTEBOOK_OUT", str(tmp_path / "out"))
    notebook = nbformat.read(NOTEBOOKS / "compare_planners.ipynb", as_version=4)
    NotebookClient(
        notebook,
        timeout=600,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    ).execute()
    outputs = "".join(
        o.get("text", "")
        for cell in notebook.cells
        if cell.cell_type == "code"
        for o in cell.outputs
    )
    assert "nlp" in outputs and "scp" in outputs and "finished" in outputs
    assert (tmp_path / "out" / "speed.png").exists() and (tmp_path / "out" / "nlp.rrd").exists()
