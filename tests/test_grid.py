"""``sb3-edsac grid`` on a real local Ray instance (tiny zoo runs), resuming, failures, then ``sb3-edsac plot``."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from sb3_edsac import cli, grid
from sb3_edsac.analysis.loading import TIDY_COLUMNS

ENV = "edsac/Highway-v0"
TINY = ["-n", "300", "--eval-freq", "150", "--eval-episodes", "1", "--device", "cpu", "-params", "learning_starts:100",
        "batch_size:32", "buffer_size:2000",
        "policy_kwargs:dict(net_arch=[16], features_extractor_kwargs=dict(net_arch=[16]))"]


def _ray_stopped() -> bool:
    import ray

    return not ray.is_initialized()


@pytest.mark.xdist_group("ray")
def test_grid_runs_resumes_and_plots(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    argv = ["grid", "--algos", "edsac", "esac", "--envs", ENV, "--seeds", "0", "1", "-f", str(logs), "--num-cpus", "2",
            "--", *TINY]
    assert cli.main(argv) == 0
    assert _ray_stopped()
    runs = sorted(p for p in logs.glob("*/*") if p.is_dir() and p.parent.name != "grid_logs")
    assert len(runs) == 4 and {r.parent.name for r in runs} == {"edsac", "esac"}
    records = [json.loads((r / "sb3_edsac_run.json").read_text()) for r in runs]
    assert {(r["algo"], r["seed"]) for r in records} == {("edsac", 0), ("edsac", 1), ("esac", 0), ("esac", 1)}
    assert all(r["status"] == "done" for r in records)

    table = pd.read_csv(logs / "grid_results.csv")
    assert list(table.columns) == TIDY_COLUMNS
    assert table.groupby(["algo", "seed"]).size().to_dict() == {("edsac", 0): 2, ("edsac", 1): 2, ("esac", 0): 2,
                                                                 ("esac", 1): 2}
    assert sorted(table["step"].unique()) == [150, 300] and table["eval_return"].notna().all()
    assert (table["env"] == ENV).all() and (table["episode_length"] >= 1).all()

    # a rerun skips every finished point: no new folder, no Ray start
    assert cli.main(argv) == 0
    assert sorted(p for p in logs.glob("*/*") if p.is_dir() and p.parent.name != "grid_logs") == runs
    status = pd.read_csv(logs / "grid_status.csv")
    assert (status["status"] == "skipped (done)").all() and len(status) == 4

    out = tmp_path / "figures"
    assert cli.main(["plot", "-f", str(logs), "-o", str(out)]) == 0
    for stem in ("curves_extension_edsac-Highway-v0", "curves_all_edsac-Highway-v0"):
        for ext in ("png", "svg"):
            assert (out / f"{stem}.{ext}").stat().st_size > 1000
    md = (out / "final_returns.md").read_text()
    assert "| edsac/Highway-v0 | E-DSAC (M in [1, N]) | 2 |" in md and "| edsac/Highway-v0 | E-SAC | 2 |" in md
    assert "95% percentile bootstrap" in md


@pytest.mark.xdist_group("ray")
def test_grid_failure_is_reported_and_retried(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    base = ["grid", "--algos", "edsac", "--envs", ENV, "--seeds", "7", "-f", str(logs), "--num-cpus", "1", "--"]
    assert cli.main([*base, *TINY, "no_such_keyword:1"]) == 1  # the constructor rejects the unknown keyword
    assert _ray_stopped()
    status = pd.read_csv(logs / "grid_status.csv")
    assert status["status"].tolist() == ["failed"] and status["rc"].iloc[0] != 0
    assert "no_such_keyword" in Path(status["log"].iloc[0]).read_text()
    record = json.loads(next(logs.glob("edsac/*/sb3_edsac_run.json")).read_text())
    assert record["status"] == "failed"
    # --skip-failed reports it without running it
    assert cli.main([*base[:-1], "--skip-failed", "--", *TINY]) == 1
    assert pd.read_csv(logs / "grid_status.csv")["status"].iloc[0].startswith("failed")
    # a plain rerun retries it, in a new folder
    assert cli.main([*base, *TINY]) == 0
    status = pd.read_csv(logs / "grid_status.csv")
    assert status["status"].tolist() == ["done"] and status["attempts"].iloc[0] == 2
    assert len(pd.read_csv(logs / "grid_results.csv")) == 2  # only the finished attempt


def test_build_points_and_commands(tmp_path: Path) -> None:
    points = grid.build_points(["edsac", "dsac"], [ENV, "Pendulum-v1"], [0, 1, 2],
                               [["small", "batch_size:64"], ["big", "batch_size:512"]])
    assert len(points) == 2 * 2 * 3 * 2 and len({p.key for p in points}) == 24
    cmd = grid.point_command(points[0], tmp_path, ["-n", "10", "-params", "gamma:0.9", "batch_size:32"])
    i = cmd.index("-params")
    assert cmd[i + 1 :] == ["gamma:0.9", "batch_size:32", "batch_size:64"]  # one -params, the override last
    assert cmd.count("-params") == 1 and cmd[cmd.index("--run-key") + 1] == points[0].key
    with pytest.raises(ValueError, match="key:value"):
        grid.build_points(["edsac"], [ENV], [0], [["tag", "oops"]])
    with pytest.raises(ValueError, match="seeds"):
        grid.build_points(["edsac"], [ENV], [])
