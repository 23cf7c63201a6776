"""examples/python/tour.ipynb runs top to bottom (nbclient): a broken cell fails this test."""

from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

TOUR = Path(__file__).resolve().parents[2] / "examples" / "python" / "tour.ipynb"


def test_the_tour_notebook_runs():
    nb = nbformat.read(TOUR, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(TOUR.parent)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    # the plots were drawn: three cells show images
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 3
