"""The main job (``make run``) end to end on its ``--smoke`` budget."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from sb3_edsac.main_job import main


def test_main_job_smoke_writes_one_complete_results_folder(tmp_path: Path, capsys) -> None:
    out = tmp_path / "main"
    assert main(["--out", str(out), "--smoke"]) == 0
    printed = capsys.readouterr().out
    assert str(out.resolve()) in printed
    for name in ("summary.md", "summary.csv", "episodes.csv", "lane_changes.csv", "disturbances.csv", "speeds.png",
                 "gap_joint.png", "lane_change_before_after.png", "trajectory_edsac.png", "state_action_edsac.png",
                 "disturbances.png", "episode_edsac.mp4", "training_curve.png", "model.zip", "exported/policy.pt",
                 "exported/policy.onnx"):
        assert (out / name).stat().st_size > 0, name
    with (out / "episodes.csv").open() as f:
        assert [r["policy"] for r in csv.DictReader(f)] == ["edsac", "rule", "random"]
    run = json.loads((out / "run.json").read_text())
    assert run["export"]["torchscript"] <= 1e-5 and run["train"]["timesteps"] == 300 and run["smoke"]
    assert "E-DSAC trained 300 env steps" in (out / "summary.md").read_text()
