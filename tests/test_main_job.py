"""The main job (``make run``) end to end on its ``--smoke`` budget, with the bundled checkpoint."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from sb3_edsac.harness.main_job import SHIELDED_NAME, main


def test_main_job_smoke_writes_one_complete_results_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "main"
    assert main(["--out", str(out), "--smoke"]) == 0
    printed = capsys.readouterr()
    assert str(out.resolve()) in printed.out
    assert "reproduced" in printed.out and "NOT reproduced" not in printed.out
    assert "[evaluate] edsac: 1/1 episodes" in printed.err  # progress lines of the protocol
    for name in (
        "summary.md",
        "summary.csv",
        "episodes.csv",
        "lane_changes.csv",
        "disturbances.csv",
        "speeds.png",
        "gap_joint.png",
        "lane_change_before_after.png",
        "trajectory_edsac.png",
        "state_action_edsac.png",
        "disturbances.png",
        "episode_edsac.mp4",
        "learning_curve.png",
        "model.zip",
        "exported/policy.pt",
        "exported/policy.onnx",
        "sumo/summary.md",
        "sumo/episodes.csv",
        "from_scratch/evaluations.jsonl",
    ):
        assert (out / name).stat().st_size > 0, name
    with (out / "episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["policy"] for r in rows] == ["edsac", SHIELDED_NAME, "rule", "random"]
    # the candidate drives through the shield (its correction columns are filled), the bundled checkpoint does not
    assert rows[1]["shield_steer_pct"] not in ("", "nan") and rows[0]["shield_steer_pct"] in ("", "nan")
    with (out / "sumo" / "episodes.csv").open() as f:
        assert [r["policy"] for r in csv.DictReader(f)] == ["edsac", "sumo", "idm"]
    run = json.loads((out / "run.json").read_text())
    assert run["export"]["torchscript"] <= 1e-5 and run["train"]["timesteps"] == 300 and run["smoke"]
    # the smoke budget is 300 steps on any machine: no wall-clock cap decides how far the run gets
    assert run["train"]["stopped_by"] == "timesteps"
    assert run["card_episode"]["ok"]
    assert len((out / "from_scratch" / "evaluations.jsonl").read_text().splitlines()) == 2  # every 150 of 300 steps
    assert "bundled E-DSAC checkpoint" in (out / "summary.md").read_text()


def test_main_job_refuses_a_missing_shielded_candidate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--out", str(tmp_path / "main"), "--smoke", "--no-sumo", "--shielded-candidate", str(tmp_path)]) == 2
    assert "--shielded-candidate" in capsys.readouterr().err
