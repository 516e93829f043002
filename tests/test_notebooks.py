"""The notebooks run end to end under nbmake with the smoke budgets of their parameters cell's nbmake metadata."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import nbformat
import papermill
import pytest

from sb3_edsac.harness.analysis import LABELS, load_study

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))


def test_expected_notebooks() -> None:
    assert [p.name for p in NOTEBOOKS] == ["01_quickstart.ipynb", "02_compare_baselines.ipynb", "03_highway_vs_sumo.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_structure(path: Path) -> None:
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(not c.outputs and c.execution_count is None for c in code), "outputs must be stripped in git"
    params = [c for c in code if "parameters" in c.metadata.get("tags", [])]
    assert len(params) == 1, "exactly one papermill parameters cell"
    assigned = {t.id for node in ast.parse(params[0].source).body if isinstance(node, ast.Assign) for t in node.targets}
    mock = params[0].metadata["nbmake"]["mock"]
    assert mock and set(mock) <= assigned, f"smoke budgets must override parameters: {set(mock) - assigned}"


def _run_nbmake(path: Path) -> None:
    # no cell timeout (-1): a slow machine must not fail the test; how long the notebooks take is not tested here
    cmd = [sys.executable, "-m", "pytest", "--nbmake", "--nbmake-timeout=-1", "-q", "-p", "no:cacheprovider", str(path)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=path.parent.parent)
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-3000:]


@pytest.mark.parametrize("path", [p for p in NOTEBOOKS if "02_" not in p.name], ids=lambda p: p.stem)
def test_runs_under_nbmake(path: Path) -> None:
    _run_nbmake(path)


@pytest.mark.xdist_group("ray")  # starts a local Ray instance: not at the same time as the grid tests
def test_compare_notebook_runs_under_nbmake() -> None:
    _run_nbmake(next(p for p in NOTEBOOKS if "02_" in p.name))


def test_compare_notebook_reads_the_committed_study(tmp_path: Path) -> None:
    """With STUDY set (its default), notebook 02 plots studies/paper_reproduction from the committed run folders."""
    repo = NOTEBOOKS[0].parent.parent
    out = tmp_path / "out"
    papermill.execute_notebook(
        str(next(p for p in NOTEBOOKS if "02_" in p.name)),
        str(tmp_path / "02.ipynb"),
        cwd=str(repo),
        kernel_name="python3",
        parameters={"STUDY": "studies/paper_reproduction/runs.json", "OUT_DIR": str(out), "LAST_K": 5},
        progress_bar=False,
    )
    md = (out / "final_returns.md").read_text()
    assert "E-DSAC vs DSAC (fixed permutation)" in md and "Encoding RL algorithms" in md
    # every algorithm of the study with as many seeds as its run folders hold (the study grows: counted, not written in)
    for table in load_study(repo / "studies" / "paper_reproduction" / "runs.json").values():
        for algo, seeds in table.groupby("algo")["seed"].nunique().items():
            assert f"| edsac/Highway-v0 | {LABELS[str(algo)]} | {seeds} |" in md, (algo, seeds)
    assert (out / "curves.png").stat().st_size > 1000
