"""The bundled E-DSAC checkpoint (and the study's kept candidate): loadable, complete model card, one card episode
replays."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import edsac_envs  # noqa: F401  (registers the env ids)
import gymnasium as gym
import pytest

from sb3_edsac.edsac import EDSAC
from sb3_edsac.harness.evaluation.fixed_seed import read_evaluations
from sb3_edsac.harness.evaluation.protocol import DisturbanceConfig, EvalConfig, EvaluationResult, run_disturbances
from sb3_edsac.harness.main_job import CARD_RTOL, MODEL_DIR, load_card, replay_card_episode

# The study keeps its strongest non-bundled policies with cards made by the same `sb3-edsac bundle`: they must stay
# loadable and replay their cards too (a user evaluates them with the same commands); the risk-averse one also
# carries a knob older saves lack (risk_coef).
CANDIDATES = Path(__file__).resolve().parent.parent / "studies" / "paper_reproduction" / "candidates"
CARD_DIRS = pytest.mark.parametrize(
    "card_dir",
    [MODEL_DIR, CANDIDATES / "ft_lr_700k_s0", CANDIDATES / "risk2_400k_s9"],
    ids=["bundled", "candidate", "candidate_risk"],
)


@pytest.fixture(scope="module")
def card() -> dict[str, Any]:
    return load_card(MODEL_DIR)


@CARD_DIRS
def test_card_is_complete_and_traceable(card_dir: Path) -> None:
    card = load_card(card_dir)
    for key in (
        "algo",
        "env",
        "seed",
        "env_steps",
        "wall_minutes",
        "command",
        "machine",
        "settings",
        "evaluation",
        "reference_idm",
    ):
        assert key in card, key
    ev = card["evaluation"]
    assert len(ev["seeds"]) == len(ev["returns"]) == len(ev["failures"]) == len(ev["speed_kmh"]) > 0
    # made by the project's own zoo command, with its fixed-seed learning curve (what `sb3-edsac bundle` copies)
    command = card["command"].split()
    assert command[:2] == ["sb3-edsac", "train"] and "--fixed-seed-eval" in command
    assert command[command.index("--seed") + 1] == str(card["seed"]) and command[command.index("--algo") + 1] == card["algo"]
    curve = read_evaluations(card_dir)
    assert curve[-1]["steps"] == card["env_steps"]
    # the learning curve's last point is the bundled final model: the card's rerun evaluation equals it (a checkpoint
    # is saved one training round before its step's record, sb3_edsac.harness.model_card)
    if card.get("checkpoint") is None:
        assert curve[-1]["returns"] == pytest.approx(ev["returns"], rel=CARD_RTOL)
    assert (card_dir / "MODEL_CARD.md").read_text().count("|") > 10  # the evaluation table


@CARD_DIRS
def test_bundled_model_replays_its_card_episode(card_dir: Path) -> None:
    """Load the zip with the plain class and rerun the card's first evaluation episode (same seed, deterministic)."""
    card = load_card(card_dir)
    model = EDSAC.load(card_dir / "model.zip", device="cpu")
    assert model.reward_scale == card["settings"]["reward_scale"]
    assert model.risk_coef == card["settings"].get("risk_coef", 0.0)  # saved with the model; older saves risk-neutral
    replayed, recorded = replay_card_episode(model, card, index=0)
    assert replayed["failure"] == recorded["failure"]
    assert replayed["length"] == recorded["length"]
    assert math.isclose(replayed["return"], recorded["return"], rel_tol=CARD_RTOL, abs_tol=1e-6), (replayed, recorded)


def test_card_settings_build_a_learner(card: dict[str, Any]) -> None:
    """The from-scratch run of the main job reuses the card's settings: they must be valid EDSAC keywords."""
    env = gym.make("edsac/Highway-v0")
    model = EDSAC("MultiInputPolicy", env, buffer_size=10, **card["settings"])
    assert model.reward_scale == card["settings"]["reward_scale"]
    env.close()


def test_bundled_model_recovers_from_the_papers_steering_disturbance() -> None:
    """The paper's Experiment 2 on the test road (20 km/h held, lateral control by the policy, -50 deg held 1 s):
    the checkpoint brings the car back within 0.3 m of its lane centre without a failure and without its centre leaving
    the lane, as in ``studies/paper_reproduction`` (a checkpoint that only drives at highway speed fails this)."""
    result = EvaluationResult(name="edsac")
    cfg = EvalConfig(n_episodes=1, duration_s=20.0)
    run_disturbances(str(MODEL_DIR / "model.zip"), result, cfg, DisturbanceConfig(angles_deg=(-50.0,), n_seeds=1))
    (row,) = result.disturbances
    assert row["failure"] == "none" and row["returned_lane"] == row["onset_lane"] == 1
    assert math.isfinite(row["return_time_s"])  # it came back (simulated time; nothing is timed here)
    # it was pushed off its lane centre, but its centre never left the lane: the peak is below half a lane width
    # (the test road's lanes are the highway's, 3.75 m)
    lane_width = gym.make("edsac/Highway-v0").unwrapped.task.road.lane_width
    assert 0.2 < row["peak_deviation_m"] < 0.5 * lane_width
