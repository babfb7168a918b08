"""Every teaching notebook runs top to bottom (fast mode); a failing cell fails the suite.

Where the documentation site was just built from these sources (CI builds it first and sets
``SQPGLIDE_NOTEBOOKS_BUILT=1``), the build has executed every notebook with errors raised, so the
test checks that each notebook's page is there and newer than its source instead of executing it
a second time.
"""
import os
from pathlib import Path

import jupytext
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "docs" / "notebooks").glob("*.py"))
SITE = ROOT / "docs" / "_build" / "html" / "notebooks"
BUILT = os.environ.get("SQPGLIDE_NOTEBOOKS_BUILT") == "1"


def test_notebooks_exist():
    assert len(NOTEBOOKS) >= 13


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path, monkeypatch):
    if BUILT:
        page = SITE / f"{path.stem}.html"
        assert page.is_file(), f"{page} was not built"
        assert page.stat().st_mtime >= path.stat().st_mtime, f"{page} is older than its source"
        return
    monkeypatch.setenv("SQPGLIDE_FAST", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = jupytext.read(path)
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
