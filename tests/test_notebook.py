"""examples/tour.ipynb runs headless from top to bottom (when the notebook extra is installed)."""

from __future__ import annotations

import pytest
from conftest import ROOT

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("rerun_notebook")


def test_the_tour_notebook_runs(tmp_path):
    """In a folder of its own, as a reader's copy: its recordings/ is written there, not in the checkout."""
    notebook = nbformat.read(ROOT / "examples" / "tour.ipynb", as_version=4)
    client = nbclient.NotebookClient(
        notebook, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "6 landmarks, 58 records after the first line" in text
    assert "sigma_r=0.8" in text and "mean" in text  # the 15-run study and the evaluation table
    viewers = [o for o in outputs if o.output_type == "display_data" and "application/vnd.jupyter.widget-view+json" in o.data]
    assert len(viewers) >= 3, "explore displayed too few widgets (its sliders, viewer and table)"
    pictures = [o for o in outputs if o.output_type == "display_data" and "image/png" in o.data]
    assert pictures or "no renderer available" in text, "the picture of the run for the saved notebook is missing"
    assert "EkfSlam(landmarks=6, state=15" in text  # the filter's repr, before the table
    assert (tmp_path / "recordings" / "tour.rrd").stat().st_size > 0
