"""``sb3-edsac evaluate`` on tiny budgets: every policy kind, both envs, tables, figures and videos."""

from __future__ import annotations

import csv
from pathlib import Path

import edsac_envs  # noqa: F401
import gymnasium as gym
import imageio.v2 as imageio
import pytest

from sb3_edsac import EDSAC
from sb3_edsac.harness.evaluation.cli import main
from sb3_edsac.harness.evaluation.policies import make_policy
from sb3_edsac.harness.evaluation.protocol import EvalConfig, evaluate_policy_protocol, evaluate_progress_line

SMALL = {"net_arch": [16], "features_extractor_kwargs": {"net_arch": [16]}}


@pytest.fixture(scope="module")
def model_zip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    env = gym.make("edsac/Highway-v0")
    path = tmp_path_factory.mktemp("model") / "edsac_tiny.zip"
    EDSAC("MultiInputPolicy", env, seed=0, policy_kwargs=SMALL).save(path)
    env.close()
    return path


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_evaluate_highway_every_policy_kind(model_zip: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "eval"
    rc = main(
        [
            "--policy",
            f"edsac={model_zip}",
            "--policy",
            "rule",
            "--policy",
            "random",
            "--policy",
            "zero",
            "--episodes",
            "2",
            "--duration",
            "2",
            "--out",
            str(out),
            "--disturbance",
            "--disturbance-angles",
            "-50",
            "--disturbance-start",
            "0.5",
            "--disturbance-episode",
            "1.5",
            "--video",
            "gif",
            "--video-seconds",
            "1",
        ]
    )
    assert rc == 0
    captured = capsys.readouterr()
    assert str(out.resolve()) in captured.out
    # progress on stderr: each policy's first and last episode always report (2 episodes: both)
    progress = [line for line in captured.err.splitlines() if line.startswith("[evaluate]")]
    assert [line.split(",")[0] for line in progress] == [
        f"[evaluate] {p}: {i}/2 episodes" for p in ("edsac", "idm", "random", "zero") for i in (1, 2)
    ]
    # nothing of the lines' elapsed / ETA fields (real time) is asserted: evaluate_progress_line is tested with fixed inputs
    episodes = _rows(out / "episodes.csv")
    assert [(r["policy"], r["episode"]) for r in episodes] == [
        (p, str(i)) for p in ("edsac", "idm", "random", "zero") for i in range(2)
    ]
    for r in episodes:
        # simulated time (0.1 s steps), capped by --duration 2: not the wall clock
        assert 0 < int(r["steps"]) <= 20 and float(r["duration_s"]) == pytest.approx(0.1 * int(r["steps"]))
        assert float(r["ego_speed_kmh"]) > 0.0
        assert r["failure"] in ("none", "collision", "off_road", "lane_change_too_soon")
    assert {r["policy"] for r in _rows(out / "summary.csv")} == {"edsac", "idm", "random", "zero"}
    dist = _rows(out / "disturbances.csv")
    assert [r["policy"] for r in dist] == ["edsac", "idm", "random", "zero"]
    md = (out / "summary.md").read_text()
    assert "| metric | edsac | idm | random | zero |" in md and "Steering disturbances" in md
    for name in ("speeds", "lane_change_before_after", "gap_joint", "trajectory_idm", "state_action_edsac", "disturbances"):
        assert (out / f"{name}.png").stat().st_size > 1000
    frames = imageio.mimread(out / "episode_idm.gif")
    assert len(frames) == 11 and frames[0].shape == (300, 900, 3)  # 1 s at 10 Hz + the reset frame
    assert frames[0].std() > 1.0  # not a blank image


@pytest.mark.xdist_group("sumo")
def test_evaluate_sumo_env(model_zip: Path, tmp_path: Path) -> None:
    out = tmp_path / "sumo"
    rc = main(
        [
            "--env",
            "edsac/SumoHighway-v0",
            "--policy",
            "rule",
            "--policy",
            "idm",
            "--policy",
            "random",
            "--policy",
            str(model_zip),
            "--episodes",
            "1",
            "--duration",
            "2",
            "--out",
            str(out),
            "--no-plots",
            "--video",
            "mp4",
            "--video-seconds",
            "0.5",
            "--disturbance",
            "--disturbance-angles",
            "-35",
            "--disturbance-start",
            "0.5",
            "--disturbance-episode",
            "1",
        ]
    )
    assert rc == 0
    episodes = _rows(out / "episodes.csv")
    assert [r["policy"] for r in episodes] == ["sumo", "idm", "random", "edsac_tiny"]
    sumo = episodes[0]
    assert sumo["failure"] == "none" and float(sumo["duration_s"]) == pytest.approx(2.0)
    # the SUMO driver ignores actions, so it has no disturbance rows; the others do
    assert [r["policy"] for r in _rows(out / "disturbances.csv")] == ["idm", "random", "edsac_tiny"]
    assert (out / "episode_sumo.mp4").stat().st_size > 1000


def test_evaluate_progress_line_format() -> None:
    assert evaluate_progress_line("idm", 3, 10, 12.0) == "[evaluate] idm: 3/10 episodes, 12.0 s, ETA 28.0 s"
    assert evaluate_progress_line("edsac", 1, 100, 2.5) == "[evaluate] edsac: 1/100 episodes, 2.5 s, ETA 247.5 s"
    assert evaluate_progress_line("zero", 4, 4, 7.3) == "[evaluate] zero: 4/4 episodes, 7.3 s, ETA 0.0 s"
    assert evaluate_progress_line("zero", 0, 4, 0.0) == "[evaluate] zero: 0/4 episodes, 0.0 s, ETA n/a"


def test_evaluate_progress_throttle_and_quiet(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    cfg = EvalConfig(n_episodes=5, duration_s=0.3)
    ticks = iter(range(100))
    clock = lambda: 1.5 * next(ticks)  # noqa: E731  (start: 0 s; after episode k: 1.5 k s)
    every: list[str] = []
    evaluate_policy_protocol("zero", cfg, progress=every.append, progress_every_s=0.0, clock=clock)
    assert every == [evaluate_progress_line("zero", i, 5, 1.5 * i) for i in range(1, 6)]
    ticks = iter(range(100))
    throttled: list[str] = []
    evaluate_policy_protocol("zero", cfg, progress=throttled.append, progress_every_s=2.5, clock=clock)
    # first and last episode always; in between only once 2.5 s have passed since the last line (at 4.5 s)
    assert [line.split(",")[0] for line in throttled] == [f"[evaluate] zero: {i}/5 episodes" for i in (1, 3, 5)]
    evaluate_policy_protocol("zero", cfg)  # the library default is silent
    assert "[evaluate]" not in capsys.readouterr().err

    out = tmp_path / "quiet"
    assert main(["--policy", "zero", "--episodes", "2", "--duration", "0.3", "--no-plots", "--quiet", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "[evaluate]" not in captured.err and str(out.resolve()) in captured.out
    assert len(_rows(out / "episodes.csv")) == 2


def test_evaluate_rejects_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["--policy", "rule", "--env-config", "{not json", "--out", str(tmp_path)]) == 2
    assert "--env-config" in capsys.readouterr().err
    with pytest.raises(KeyError, match="vehicles_cont"):
        main(
            [
                "--policy",
                "rule",
                "--env-config",
                '{"traffic": {"vehicles_cont": 3}}',
                "--episodes",
                "1",
                "--duration",
                "0.2",
                "--out",
                str(tmp_path),
            ]
        )
    env = gym.make("edsac/Highway-v0")
    with pytest.raises(ValueError, match="needs edsac/SumoHighway-v0"):
        make_policy("sumo", env)
    with pytest.raises(TypeError, match="no predict"):
        make_policy(object(), env)
    env.close()


def test_disturbance_seeds_give_one_episode_per_angle_and_seed(tmp_path: Path) -> None:
    out = tmp_path / "dist"
    args = [
        "--policy",
        "zero",
        "--episodes",
        "1",
        "--duration",
        "0.5",
        "--no-plots",
        "--quiet",
        "--seed",
        "7",
        "--out",
        str(out),
        "--disturbance",
        "--disturbance-angles",
        "-50",
        "-35",
        "--disturbance-start",
        "0.2",
        "--disturbance-episode",
        "0.6",
        "--disturbance-seeds",
        "2",
    ]
    assert main(args) == 0
    rows = _rows(out / "disturbances.csv")
    assert [(r["angle_deg"], r["seed"]) for r in rows] == [("-50.0", "7"), ("-50.0", "8"), ("-35.0", "7"), ("-35.0", "8")]


def test_disturbance_seeds_must_be_positive(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        main(["--policy", "zero", "--disturbance", "--disturbance-seeds", "0"])
    assert "--disturbance-seeds" in capsys.readouterr().err
