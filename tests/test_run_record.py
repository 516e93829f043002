"""The run record: one definition (file name, writer, readers) shared by the zoo, the grid and the analysis."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

from sb3_edsac.harness import grid, zoo
from sb3_edsac.harness.analysis import load_runs
from sb3_edsac.harness.zoo import run_record
from sb3_edsac.harness.zoo.run_record import RUN_RECORD, iter_run_records, read_run_record, write_run_record

HARNESS = Path(__file__).resolve().parents[1] / "sb3_edsac" / "harness"


def test_write_then_read_round_trips_and_merges(tmp_path: Path) -> None:
    assert read_run_record(tmp_path) is None  # a plain zoo run: no record
    write_run_record(tmp_path, algo="edsac", env="edsac/Highway-v0", seed=3, status="running", run_key=None, argv=["-n"])
    assert read_run_record(tmp_path) == {
        "algo": "edsac",
        "env": "edsac/Highway-v0",
        "seed": 3,
        "status": "running",
        "run_key": None,
        "argv": ["-n"],
    }
    write_run_record(tmp_path, status="done", num_timesteps=300)  # merged: the start fields stay
    record = read_run_record(tmp_path)
    assert record is not None and record["status"] == "done" and record["num_timesteps"] == 300
    assert record["algo"] == "edsac" and record["seed"] == 3
    assert json.loads((tmp_path / RUN_RECORD).read_text()) == record  # plain JSON, in the one file name
    assert sorted(p.name for p in tmp_path.iterdir()) == [RUN_RECORD]  # no temp file left behind


@pytest.mark.parametrize("text", ["{not json", "[1, 2]"])
def test_a_bad_record_raises_for_the_reader_and_is_skipped_by_the_scan(tmp_path: Path, text: str) -> None:
    bad, good = tmp_path / "edsac" / "env_1", tmp_path / "edsac" / "env_2"
    bad.mkdir(parents=True)
    good.mkdir()
    (bad / RUN_RECORD).write_text(text)
    write_run_record(good, run_key="k", status="done")
    with pytest.raises(ValueError):
        read_run_record(bad)
    assert list(iter_run_records(tmp_path)) == [(good, {"run_key": "k", "status": "done"})]


def test_scan_reads_only_the_zoo_layout(tmp_path: Path) -> None:
    run = tmp_path / "sac" / "Pendulum-v1_1"
    run.mkdir(parents=True)
    write_run_record(run, run_key="a")
    write_run_record(tmp_path, run_key="root")  # not a run folder: <root>/<algo>/<run>/ only
    (tmp_path / "sac" / "Pendulum-v1_1" / "nested").mkdir()
    write_run_record(tmp_path / "sac" / "Pendulum-v1_1" / "nested", run_key="too deep")
    assert [(d, r["run_key"]) for d, r in iter_run_records(tmp_path)] == [(run, "a")]


def test_grid_and_analysis_read_what_the_writer_wrote(tmp_path: Path) -> None:
    env = "edsac/Highway-v0"
    runs = {}
    for n, (status, started) in enumerate([("failed", 1.0), ("done", 2.0)], start=1):
        run = tmp_path / "edsac" / f"edsac-Highway-v0_{n}"
        run.mkdir(parents=True)
        np.savez(
            run / "evaluations.npz", timesteps=np.array([100]), results=np.array([[float(n)]]), ep_lengths=np.array([[10]])
        )
        write_run_record(run, algo="edsac", env=env, seed=0, tag="", run_key=f"edsac|{env}|0|", status=status, started=started)
        runs[status] = run
    scanned = grid.scan_records(tmp_path)
    assert list(scanned) == [f"edsac|{env}|0|"]
    assert [(r["status"], r["path"]) for r in scanned[f"edsac|{env}|0|"]] == [
        ("failed", str(runs["failed"])),
        ("done", str(runs["done"])),
    ]
    table = load_runs(tmp_path)  # the failed attempt is left out
    assert table["run"].tolist() == [str(runs["done"])] and table["eval_return"].tolist() == [2.0]


def test_the_file_name_is_declared_once() -> None:
    assert zoo.RUN_RECORD is run_record.RUN_RECORD
    declared = []
    for path in sorted(HARNESS.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value == RUN_RECORD:
                declared.append(path.relative_to(HARNESS).as_posix())
    assert declared == ["zoo/run_record.py"]
