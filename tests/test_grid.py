"""``sb3-edsac grid`` on a real local Ray instance (tiny zoo runs), resuming, failures, then ``sb3-edsac plot``."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sb3_edsac import EDSAC
from sb3_edsac.harness import cli, grid, zoo
from sb3_edsac.harness.analysis.loading import TIDY_COLUMNS

ENV = "edsac/Highway-v0"
TINY = [
    "-n",
    "300",
    "--eval-freq",
    "150",
    "--eval-episodes",
    "1",
    "--device",
    "cpu",
    "-params",
    "learning_starts:100",
    "batch_size:32",
    "buffer_size:2000",
    "policy_kwargs:dict(net_arch=[16], features_extractor_kwargs=dict(net_arch=[16]))",
]


# the counts of a progress line; its elapsed field is real time, so only grid_progress_line's fixed-input test reads it
PROGRESS = re.compile(r"\[grid\] runs done (\d+) / running (\d+) / failed (\d+) of (\d+), elapsed ")


def _ray_stopped() -> bool:
    """:return: whether no Ray instance is left running in this process"""
    import ray  # optional extra (zoo)

    return not ray.is_initialized()


def _progress(err: str) -> list[tuple[int, ...]]:
    """(done, running, failed, total) of every ``[grid]`` line; each must start as a progress line does.

    :param err: captured stderr
    :return: one tuple per progress line
    """
    lines = [line for line in err.splitlines() if line.startswith("[grid]")]
    matches = [PROGRESS.match(line) for line in lines]
    assert all(matches), lines
    return [tuple(int(g) for g in m.groups()) for m in matches if m is not None]


@pytest.mark.xdist_group("ray")
def test_grid_runs_resumes_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    logs = tmp_path / "logs"
    argv = [
        "grid",
        "--algos",
        "edsac",
        "esac",
        "--envs",
        ENV,
        "--seeds",
        "0",
        "1",
        "-f",
        str(logs),
        "--num-cpus",
        "2",
        "--progress-every",
        "0.2",
        "--",
        *TINY,
    ]
    assert cli.main(argv) == 0
    assert _ray_stopped()
    progress = _progress(capsys.readouterr().err)
    assert progress[0] == (0, 0, 0, 4) and progress[-1] == (4, 0, 0, 4)
    assert all(
        total == 4 and failed == 0 and running <= 2 and done + running <= 4  # 2 Ray CPUs: at most 2 at once
        for done, running, failed, total in progress
    )
    # done never goes back
    assert [p[0] for p in progress] == sorted(p[0] for p in progress)
    runs = sorted(p for p in logs.glob("*/*") if p.is_dir() and p.parent.name != "grid_logs")
    assert len(runs) == 4 and {r.parent.name for r in runs} == {"edsac", "esac"}
    records = [zoo.read_run_record(r) or {} for r in runs]
    assert {(r["algo"], r["seed"]) for r in records} == {("edsac", 0), ("edsac", 1), ("esac", 0), ("esac", 1)}
    assert all(r["status"] == "done" for r in records)

    table = pd.read_csv(logs / "grid_results.csv")
    assert list(table.columns) == TIDY_COLUMNS
    assert table.groupby(["algo", "seed"]).size().to_dict() == {
        ("edsac", 0): 2,
        ("edsac", 1): 2,
        ("esac", 0): 2,
        ("esac", 1): 2,
    }
    assert sorted(table["step"].unique()) == [150, 300] and table["eval_return"].notna().all()
    assert (table["env"] == ENV).all() and (table["episode_length"] >= 1).all()

    # a rerun skips every finished point: no new folder, no Ray start, no progress lines
    assert cli.main(argv) == 0
    assert _progress(capsys.readouterr().err) == []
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
def test_grid_failure_is_reported_and_retried(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    logs = tmp_path / "logs"
    base = ["grid", "--algos", "edsac", "--envs", ENV, "--seeds", "7", "-f", str(logs), "--num-cpus", "1", "--"]
    assert cli.main([*base, *TINY, "no_such_keyword:1"]) == 1  # the constructor rejects the unknown keyword
    assert _ray_stopped()
    progress = _progress(capsys.readouterr().err)
    assert progress[0] == (0, 0, 0, 1) and progress[-1] == (0, 0, 1, 1)
    status = pd.read_csv(logs / "grid_status.csv")
    assert status["status"].tolist() == ["failed"] and status["rc"].iloc[0] != 0
    assert "no_such_keyword" in Path(status["log"].iloc[0]).read_text()
    [(_, record)] = zoo.iter_run_records(logs)
    assert record["status"] == "failed"
    # --skip-failed reports it without running it
    assert cli.main([*base[:-1], "--skip-failed", "--", *TINY]) == 1
    assert pd.read_csv(logs / "grid_status.csv")["status"].iloc[0].startswith("failed")
    # a plain rerun retries it, in a new folder (--quiet: the result lines print, the progress lines do not)
    capsys.readouterr()
    assert cli.main([*base[:-1], "--quiet", "--", *TINY]) == 0
    captured = capsys.readouterr()
    assert "[grid]" not in captured.err and f"grid: edsac|{ENV}|7|: done" in captured.out
    status = pd.read_csv(logs / "grid_status.csv")
    assert status["status"].tolist() == ["done"] and status["attempts"].iloc[0] == 2
    assert len(pd.read_csv(logs / "grid_results.csv")) == 2  # only the finished attempt


def test_build_points_and_commands(tmp_path: Path) -> None:
    points = grid.build_points(
        ["edsac", "dsac"], [ENV, "Pendulum-v1"], [0, 1, 2], [["small", "batch_size:64"], ["big", "batch_size:512"]]
    )
    assert len(points) == 2 * 2 * 3 * 2 and len({p.key for p in points}) == 24
    cmd = grid.point_command(points[0], tmp_path, ["-n", "10", "-params", "gamma:0.9", "batch_size:32"])
    i = cmd.index("-params")
    assert cmd[i + 1 :] == ["gamma:0.9", "batch_size:32", "batch_size:64"]  # one -params, the override last
    assert cmd.count("-params") == 1 and cmd[cmd.index("--run-key") + 1] == points[0].key
    # --conf-dir: each point its own algorithm's file, as an absolute path (the runs may start elsewhere)
    dsac = next(p for p in points if p.algo == "dsac")
    for point in (points[0], dsac):
        conf = grid.point_command(point, tmp_path, conf_dir="configs")
        assert conf[conf.index("--conf-file") + 1] == str(Path("configs").resolve() / f"{point.algo}.yml")
    assert "--conf-file" not in cmd
    with pytest.raises(ValueError, match="key:value"):
        grid.build_points(["edsac"], [ENV], [0], [["tag", "oops"]])
    with pytest.raises(ValueError, match="seeds"):
        grid.build_points(["edsac"], [ENV], [])


def test_conf_dir_must_hold_every_algorithm(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "edsac.yml").write_text("{}\n")
    with pytest.raises(SystemExit):
        grid.main(["--algos", "edsac", "dsac", "--envs", ENV, "--conf-dir", str(tmp_path), "--dry-run"])
    assert f"no config for {tmp_path / 'dsac.yml'}" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        grid.main(["--algos", "edsac", "--envs", ENV, "--conf-dir", str(tmp_path), "--", "--conf-file=x.yml"])
    assert "exclusive" in capsys.readouterr().err
    assert grid.main(["--algos", "edsac", "--envs", ENV, "--seeds", "0", "--conf-dir", str(tmp_path), "--dry-run"]) == 0
    assert f"--conf-file {tmp_path / 'edsac.yml'}" in capsys.readouterr().out


def test_grid_progress_line_format(capsys: pytest.CaptureFixture) -> None:
    assert grid.grid_progress_line(3, 2, 1, 8, 125.4) == "[grid] runs done 3 / running 2 / failed 1 of 8, elapsed 125 s"
    assert grid.grid_progress_line(0, 0, 0, 1, 0.0) == "[grid] runs done 0 / running 0 / failed 0 of 1, elapsed 0 s"
    with pytest.raises(SystemExit):
        grid.main(["--algos", "edsac", "--envs", ENV, "--progress-every", "0"])
    assert "--progress-every must be > 0" in capsys.readouterr().err


@pytest.mark.xdist_group("ray")
def test_a_killed_point_resumes_from_its_newest_checkpoint_and_keeps_its_curve(tmp_path: Path) -> None:
    logs = (tmp_path / "logs").resolve()
    point = grid.GridPoint("edsac", ENV, 3)
    every = ["--eval-freq", "100", "--save-freq", "100", *TINY[4:]]  # TINY without its -n and --eval-freq
    # the point's own command with a budget it will not reach, killed (SIGKILL: no handler runs, as when the machine
    # goes down) once its 200-step checkpoint is complete: the evaluation at 300 steps reports after it (one process,
    # in step order), so the test waits on the run's output, not on time
    child = subprocess.Popen(
        grid.point_command(point, logs, ["-n", "100000", *every]), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    assert child.stdout is not None
    seen = []
    for line in child.stdout:
        seen.append(line)
        if "Eval num_timesteps=300" in line:
            break
    else:
        raise AssertionError("the run ended before its 300-step evaluation:\n" + "".join(seen))
    assert list(logs.glob("edsac/*/rl_model_replay_buffer_200_steps.pkl"))
    child.kill()
    child.wait()
    [(killed, record)] = zoo.iter_run_records(logs)
    assert record["status"] == "running"  # what a dead process leaves behind
    _, _, stopped = zoo.latest_checkpoint(killed)
    assert stopped >= 200
    with np.load(killed / zoo.ZOO_EVALUATIONS) as data:  # which evaluations ran before the kill depends on timing
        before = [int(t) for t in data["timesteps"] if t <= stopped]
    assert before[0] == 100
    # a failed attempt would start over: only a stopped or killed one continues
    assert grid.resume_source([{**record, "status": "failed", "path": str(killed)}]) is None
    assert grid.resume_source([{**record, "path": str(killed)}]) == str(killed)

    argv = ["grid", "--algos", "edsac", "--envs", ENV, "--seeds", "3", "-f", str(logs), "--num-cpus", "1", "--quiet"]
    assert cli.main([*argv, "--", "-n", str(stopped + 100), *every]) == 0
    status = pd.read_csv(logs / "grid_status.csv")
    assert status[["status", "attempts", "resumed_from"]].values.tolist() == [["done", 2, str(killed)]]
    resumed = Path(status["run"].iloc[0])
    new_record = zoo.read_run_record(resumed) or {}
    assert new_record["status"] == "done" and new_record["resumed_from"] == str(killed / f"rl_model_{stopped}_steps.zip")
    model = EDSAC.load(resumed / f"{ENV.replace('/', '-')}.zip", device="cpu")
    assert model.num_timesteps == stopped + 100  # 100 more steps, not a new run of stopped + 100
    # the table holds the whole curve in the finished folder: the killed attempt's evaluations up to its checkpoint,
    # then the resumed attempt's own
    steps = pd.read_csv(logs / "grid_results.csv")["step"].tolist()
    assert steps == [*before, stopped + 100]
