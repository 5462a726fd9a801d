"""Every notebook runs top to bottom on the bundled data, offline."""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


def run_notebook(name: str) -> nbformat.NotebookNode:
    notebook = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = NotebookClient(
        notebook,
        timeout=600,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOKS)}},
    )
    client.execute()
    return notebook


def outputs(notebook: nbformat.NotebookNode) -> list[dict]:
    return [out for cell in notebook.cells if cell.cell_type == "code" for out in cell.outputs]


@pytest.fixture(scope="module")
def explore() -> nbformat.NotebookNode:
    return run_notebook("explore_district.ipynb")


def test_explore_district_shows_the_table_and_figures(explore):
    results = outputs(explore)
    html = " ".join(o.get("data", {}).get("text/html", "") for o in results)
    assert "path length [m]" in html and "mean VRF" in html  # the Table 1 comparison
    assert "osm_kls Scene" in html
    assert sum("image/png" in o.get("data", {}) for o in results) >= 4
    assert not [o for o in results if o.get("output_type") == "error"]


def test_custom_scene_plans_and_exports():
    results = outputs(run_notebook("custom_scene.ipynb"))
    text = " ".join(str(o.get("data", {}).get("text/plain", "")) for o in results)
    assert "plan.gpkg" in text and "route.gpx" in text
    assert any("image/png" in o.get("data", {}) for o in results)
