"""notebooks/explore_walkthrough.ipynb runs top to bottom (tiny settings), so it cannot rot."""

from __future__ import annotations

import json

import pytest

from tests.helpers import REPO

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

TINY = {"overrides": ["+preset=tiny", "log.rerun=false", "scene=easy", "scene.layout.distance=close"], "device": "cpu"}


def test_explore_walkthrough_runs(monkeypatch):
    monkeypatch.setenv("VISTA_NOTEBOOK_PARAMS", json.dumps(TINY))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    path = REPO / "notebooks" / "explore_walkthrough.ipynb"
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(REPO)}})
    client.execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 2  # the map with the plan, the trajectory
    text = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    assert "vista:" in text and "SPL" in text and "| method |" in text and "plan timings" in text
