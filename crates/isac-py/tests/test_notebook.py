"""The notebooks of examples/ run headless, as a user's Jupyter runs them (nbclient, the
`python3` kernel of this environment), and are kept in the repository without outputs."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
NOTEBOOKS = sorted((ROOT / "examples").glob("*.ipynb"))


def test_there_is_a_notebook() -> None:
    assert NOTEBOOKS, "examples/*.ipynb"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_the_notebook_is_stored_without_outputs(path: Path) -> None:
    nb = json.loads(path.read_text(encoding="utf-8"))
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code and all(c["outputs"] == [] and c["execution_count"] is None for c in code), (
        f"{path.name} has outputs: strip them (jupyter nbconvert --clear-output --inplace {path.name})"
    )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_the_notebook_runs_headless_with_its_plots_inline(path: Path, tmp_path: Path) -> None:
    nbformat = pytest.importorskip("nbformat", reason="the test extra has nbformat")
    nbclient = pytest.importorskip("nbclient", reason="the test extra has nbclient")
    nb = nbformat.read(str(path), as_version=4)
    # raises CellExecutionError (with the cell and its traceback) when a cell fails
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    pictures = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(pictures) >= 3, "Fig. 3, the sweep and the ellipses are drawn inline"
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    # the coverage of the reported ellipses, printed by the notebook, within 4 standard errors
    rows = re.findall(r"ellipse covers ([0-9.]+) \(theory ([0-9.]+) ± ([0-9.]+)\)", text)
    assert len(rows) == 2, text
    for covered, theory, se in rows:
        assert abs(float(covered) - float(theory)) < 4 * float(se), rows
