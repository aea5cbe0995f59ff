"""Every notebook in examples/ runs from top to bottom at a small size (OCTO_EXAMPLES_SMALL=1)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.ipynb"))


def test_there_are_examples() -> None:
    names = [p.name for p in EXAMPLES]
    assert len(names) >= 4 and "01_standard_reach.ipynb" in names


@pytest.mark.parametrize("notebook", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(notebook: Path, monkeypatch, tmp_path) -> None:
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("OCTO_EXAMPLES_SMALL", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join(filter(None, [str(notebook.parent.parent), os.environ.get("PYTHONPATH")]))
    )
    book = nbformat.read(notebook, as_version=4)
    for cell in book.cells:
        assert cell.get("outputs", []) == [], f"{notebook.name}: commit examples without outputs"
    client = nbclient.NotebookClient(
        book, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    errors = [o for c in book.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
