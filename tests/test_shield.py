"""The rule-based safety shield (``edsac_envs.shield``) on scenes built by hand, and ``sb3-edsac evaluate --shield``."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import edsac_envs  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from edsac_envs.drivers import IDMMobilDriver
from edsac_envs.shield import SafetyShield
from edsac_envs.shielded_env import ShieldedEnv

from sb3_edsac.harness.evaluation.cli import main, run_evaluation
from sb3_edsac.harness.evaluation.protocol import EvalConfig

EMPTY = {"traffic": {"vehicles_count": 0}, "road": {"length": 6000.0}, "start_speed_kmh": 90.0}
"""Empty 6 km road, ego at 90 km/h (a vehicle placed into the task's scene is seen by the shield's next decision; the
traffic backend does not step it)."""


class Constant:
    """A policy that always sends the same action (physical units)."""

    def __init__(self, dxi: float, acc: float) -> None:
        self.action = np.array([dxi, acc], dtype=np.float32)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        return self.action.copy(), state


class Wheel:
    """A policy that holds the steering wheel at a fixed angle (rad) of ``env``'s ego: a steady drift sideways."""

    def __init__(self, env: Any, angle: float) -> None:
        self.env, self.angle = env, angle
        self.action = np.zeros(2, dtype=np.float32)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        self.action = np.array([self.angle - self.env.unwrapped.task.ego.xi, 0.0], dtype=np.float32)
        return self.action.copy(), state


LEFT = Constant(0.01, 0.0)
"""Steers left: about 0.6 deg of wheel per step, across the next lane line within a few seconds at 90 km/h."""


def _drive(policy: Any, lane: int, t_lanekeep: float, steps: int = 60, shield: bool = True) -> dict:
    """Drive ``policy`` (through the shield or not) from ``lane`` on :data:`EMPTY` for ``steps`` steps.

    :param policy: the policy
    :param lane: the start lane
    :param t_lanekeep: the ego's time in its lane at the start (s)
    :param steps: steps of 0.1 s
    :param shield: through a :class:`SafetyShield` with its defaults
    :return: ``lanes`` visited, the ``failure`` (or ``None``), the ``shield``
    """
    env: Any = gym.make("edsac/Highway-v0", config=EMPTY)
    obs, _ = env.reset(seed=0, options={"start_lane": lane})
    env.unwrapped.task.t_lanekeep = t_lanekeep
    guard = SafetyShield(policy, env) if shield else policy
    lanes, failure = {env.unwrapped.task.lane}, None
    for _ in range(steps):
        action, _ = guard.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        lanes.add(env.unwrapped.task.lane)
        if terminated or truncated:
            failure = info.get("failure")
            break
    env.close()
    return {"lanes": lanes, "failure": failure, "shield": guard}


def test_a_crossing_before_the_3_s_rule_is_held_back() -> None:
    """0.5 s after a lane change the left-steering policy breaks the 3 s rule on its own; through the shield it stays in
    its lane (the shield steers back) and does not fail."""
    alone = _drive(LEFT, 1, 0.5, shield=False)
    assert alone["failure"] == "lane_change_too_soon"
    guarded = _drive(LEFT, 1, 0.5, steps=25)
    assert guarded["failure"] is None and guarded["lanes"] == {1}
    assert guarded["shield"].last_interventions["steer"] > 0


def test_a_legal_safe_crossing_goes_ahead() -> None:
    """Long after the last change, on an empty road, the shield lets the policy change lanes (it blocks failures, not
    lane changes): into lane 2, and then, the 3 s rule applying again, not on into lane 3 (no failure either way)."""
    guarded = _drive(LEFT, 1, 10.0)
    assert guarded["failure"] is None and guarded["lanes"] == {1, 2}


def test_leaving_the_road_is_held_back() -> None:
    """From the leftmost lane a left-steering policy leaves the road; through the shield it keeps lane 3."""
    alone = _drive(LEFT, 3, 10.0, steps=120, shield=False)
    assert alone["failure"] == "off_road"
    guarded = _drive(LEFT, 3, 10.0, steps=120)
    assert guarded["failure"] is None and guarded["lanes"] == {3}


def test_an_occupied_gap_is_not_entered() -> None:
    """The ego steering left, about to cross into lane 2 long after its last change: with the gap free the shield lets
    the policy's steering through; with a car beside it in lane 2 (placed into the scene the shield reads) it steers
    back to lane 1's centre instead, the driver's lane-keeping command."""
    env: Any = gym.make("edsac/Highway-v0", config=EMPTY)
    env.reset(seed=0, options={"start_lane": 1})
    task = env.unwrapped.task
    task.t_lanekeep = 10.0
    shield = SafetyShield(LEFT, env)
    while shield.crossing(task)[0] == 0:  # drive until the crossing is within the horizon
        env.step(LEFT.action)
        task = env.unwrapped.task
    assert shield.crossing(task)[0] == 1 and task.lane == 1
    assert np.array_equal(shield.correct(task, LEFT.action), LEFT.action)
    task.set_traffic(task.make_traffic(s=[task.s], d=[task.road.lane_center(2)], speed=[task.ego.u]))
    held = shield.correct(task, LEFT.action)
    back = float(np.clip(shield.driver.steer_towards(task, 1), -np.pi / 9, np.pi / 9))
    assert float(held[0]) == pytest.approx(back, abs=1e-6)
    assert back < 0.0  # back to the right, towards lane 1's centre
    env.close()


def _near_the_line(wheel: float, offset: float) -> tuple[Any, Any]:
    """An env whose ego held its steering wheel at ``wheel`` rad from lane 1 (10 s after its last change) until its
    centre is ``offset`` m left of lane 1's centre; returns ``(env, task)``."""
    env: Any = gym.make("edsac/Highway-v0", config=EMPTY)
    obs, _ = env.reset(seed=0, options={"start_lane": 1})
    env.unwrapped.task.t_lanekeep = 10.0
    task, policy = env.unwrapped.task, Wheel(env, wheel)
    while task.d - task.road.lane_center(1) < offset:
        obs, *_ = env.step(policy.predict(obs)[0])
        task = env.unwrapped.task
    return env, task


def test_a_crossing_at_a_crawl_is_held_back() -> None:
    """Creeping towards the line (lateral speed below min_lateral_speed) the crossing is held back; the same scene with
    min_lateral_speed 0 lets it through."""
    env, task = _near_the_line(0.02, 1.5)
    lateral = task.ego.u * np.sin(task.ego.phi - task.road_heading)
    strict, lax = SafetyShield(LEFT, env, min_lateral_speed=lateral + 0.2), SafetyShield(LEFT, env, min_lateral_speed=0.0)
    assert strict.crossing(task)[0] == 1 and 0.0 < lateral
    back = float(strict.correct(task, LEFT.action)[0])
    assert back < 0.0 and strict.last_interventions["steer"] == 1
    assert np.array_equal(lax.correct(task, LEFT.action), LEFT.action)
    # A policy that turns back harder than the controller keeps its own increment; one that turns back less does not.
    assert abs(1.1 * back) < np.pi / 9  # inside the action bound, so no clip decides the comparison
    assert float(strict.correct(task, np.float32([1.1 * back, 0.0]))[0]) == pytest.approx(1.1 * back, abs=1e-6)
    assert float(strict.correct(task, np.float32([0.5 * back, 0.0]))[0]) == pytest.approx(back, abs=1e-6)
    env.close()


def test_beside_a_car_the_body_keeps_off_the_line() -> None:
    """0.8 m left of its lane centre and moving away from the line, the ego is not crossing; with a car beside it in
    lane 2 its body is inside the guarded band (half its width plus EDGE_MARGIN from the line), so the shield treats it
    as crossing now and steers back."""
    env, task = _near_the_line(0.05, 0.8)
    task.ego.phi = task.road_heading - 0.01  # now drifting right, away from the line
    shield = SafetyShield(Constant(0.0, 0.0), env)
    assert shield.crossing(task)[0] == 0
    task.set_traffic(task.make_traffic(s=[task.s], d=[task.road.lane_center(2)], speed=[task.ego.u], width=2.5, length=15.0))
    assert shield.crossing(task) == (1, 0.0)
    assert float(shield.correct(task, np.float32([0.0, 0.0]))[0]) < 0.0
    env.close()


def test_the_shield_brakes_as_idm_demands_and_passes_a_safe_action_unchanged() -> None:
    """Behind a car 35 m ahead and 5 m/s slower the shield's acc_x_exp is IDM's braking (interaction term only, the
    shield's time gap), below the policy's request; on an empty road the policy's action passes through exactly."""
    env: Any = gym.make("edsac/Highway-v0", config=EMPTY)
    env.reset(seed=0, options={"start_lane": 1})
    task = env.unwrapped.task
    shield = SafetyShield(Constant(0.0, 1.5), env)
    assert np.array_equal(shield.correct(task, np.array([0.003, 1.5], dtype=np.float32)), np.float32([0.003, 1.5]))
    task.set_traffic(task.make_traffic(s=[task.s + 35.0], d=[task.road.lane_center(1)], speed=[20.0]))
    braked = shield.correct(task, np.array([0.0, 1.5], dtype=np.float32))
    reference = IDMMobilDriver(env)
    reference.act(task)
    expected = reference.idm_command(task, 1, np.inf, shield.time_gap)
    assert -4.0 < expected < -0.5  # braking, inside the action bound (-4 m/s^2), so the comparison is not a clip
    assert float(braked[1]) == pytest.approx(expected, abs=1e-5)
    assert shield.last_interventions["acc"] == 1
    # A larger time gap demands more braking in the same scene (the setting is used, not the traffic's).
    assert float(SafetyShield(Constant(0.0, 1.5), env, time_gap=1.0).correct(task, np.float32([0.0, 1.5]))[1]) < expected
    env.close()


@pytest.mark.parametrize(
    ("settings", "named"),
    [({"time_gaps": 1.0}, "time_gaps"), ({"horizon": 0.0}, "horizon"), ({"keep_margin": -0.1}, "keep_margin")],
)
def test_bad_settings_are_refused_by_name(settings: dict, named: str) -> None:
    with pytest.raises(ValueError, match=named):
        SafetyShield.check_settings(settings)


def _wrapped_and_shielded(policy_of: Any, penalties: dict, steps: int = 25) -> tuple[list, list]:
    """The same episode twice: the policy through a :class:`ShieldedEnv` and through a :class:`SafetyShield` around it.

    :param policy_of: builds the policy from its env
    :param penalties: the wrapper's penalties
    :param steps: steps of 0.1 s (the episode starts in lane 1, 0.5 s after a lane change)
    :return: per step ``(reward, info)`` of the wrapper's episode and ``(reward, action)`` of the shield's
    """
    runs = []
    for wrapped in (True, False):
        env: Any = gym.make("edsac/Highway-v0", config=EMPTY)
        if wrapped:
            env = ShieldedEnv(env, penalties=penalties)
        obs, _ = env.reset(seed=0, options={"start_lane": 1})
        env.unwrapped.task.t_lanekeep = 0.5
        policy = policy_of(env)
        actor = policy if wrapped else SafetyShield(policy, env)
        rows = []
        for _ in range(steps):
            action, _ = actor.predict(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            rows.append((reward, info, np.asarray(action)))
            assert not (terminated or truncated)
        runs.append(rows)
        env.close()
    return runs[0], runs[1]


def test_training_through_the_shield_steps_the_corrected_action_and_charges_each_correction() -> None:
    """A :class:`ShieldedEnv` steps the shield's correction of the learner's action (the same episode as the shielded
    policy's, not the left-steering policy's own lane change too soon), and its reward is the env's less the penalty
    of each correction that acted at that step; the term is reported in ``info["rewards"]``."""
    penalties = {"steer": 100.0, "acc": 7.0}
    wrapped, shielded = _wrapped_and_shielded(lambda env: LEFT, penalties)
    steered = 0
    for (reward, info, _), (plain, plain_info, _) in zip(wrapped, shielded, strict=True):
        assert info["s"] == plain_info["s"] and info["lane"] == plain_info["lane"] == 1
        charge = sum(penalties[kind] for kind, acted in info["shield"].items() if acted)
        assert reward == pytest.approx(plain - charge, abs=1e-9)
        assert info["rewards"]["shield_penalty"] == -charge
        steered += info["shield"]["steer"]
    assert steered > 0  # the correction acted, so the comparison above charged something


def test_a_safe_policy_trains_through_the_shield_as_without_it() -> None:
    """Keeping the lane on an empty road needs no correction: the wrapper's rewards are the env's, nothing charged."""
    wrapped, shielded = _wrapped_and_shielded(lambda env: Constant(0.0, 0.0), {"steer": 100.0, "acc": 7.0})
    assert [r for r, _, _ in wrapped] == [r for r, _, _ in shielded]
    assert not any(any(info["shield"].values()) for _, info, _ in wrapped)


@pytest.mark.parametrize(
    ("penalties", "named"), [({"brake": 1.0}, "brake"), ({"steer": -1.0}, "steer"), ({"acc": True}, "acc")]
)
def test_bad_shield_penalties_are_refused_by_name(penalties: dict, named: str) -> None:
    with pytest.raises(ValueError, match=named):
        ShieldedEnv.check_penalties(penalties)
    with pytest.raises(ValueError, match="unknown setting 'gap'"):
        ShieldedEnv(gym.make("edsac/Highway-v0", config=EMPTY), gap=1.0)
    with pytest.raises(RuntimeError, match="no policy"):
        SafetyShield(None, gym.make("edsac/Highway-v0", config=EMPTY)).predict(None)


def test_evaluate_shield_names_the_policy_and_notes_its_settings(tmp_path: Path) -> None:
    """``run_evaluation(shield=...)``: a learned policy is evaluated through the shield (its own name plus ``+shield``,
    the settings in ``summary.md``); the rule driver is left as it is. The left-steering policy from lane 0 with the
    task's start t_lanekeep changes lanes only when the shield allows it: no failure."""
    config = EvalConfig(n_episodes=1, duration_s=6.0, start_lane=0, env_config=EMPTY)
    files = run_evaluation(
        [(None, LEFT), ("idm", "idm")], tmp_path, config, plots=False, progress=False, shield={"time_gap": 0.8}
    )
    summary = Path(files["summary_md"]).read_text()
    assert "Constant+shield" in summary and "| idm |" in summary.replace("idm+shield", "")
    assert json.dumps({"time_gap": 0.8}) in summary
    with Path(files["episodes"]).open() as f:
        rows = {r["policy"]: r for r in csv.DictReader(f)}
    assert rows["Constant+shield"]["failure"] == "none"
    # The left-steering policy starts with t_lanekeep 0: the shield held its first crossing back for some steps, and
    # the table says so; the unshielded driver reports no corrections.
    assert float(rows["Constant+shield"]["shield_steer_pct"]) > 0.0
    assert rows["idm"]["shield_steer_pct"] in ("", "nan")
    assert "steps the safety shield steered back (%)" in summary
    plain = run_evaluation([("idm", "idm")], tmp_path / "plain", config, plots=False, progress=False)
    assert "safety shield" not in Path(plain["summary_md"]).read_text()


def test_evaluate_cli_refuses_shield_settings_without_the_shield_or_with_unknown_keys(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    base = ["--policy", "zero", "--episodes", "1", "--duration", "0.2", "--out", str(tmp_path)]
    assert main([*base, "--shield-kwargs", '{"time_gap": 0.5}']) == 2
    assert "needs --shield" in capsys.readouterr().err
    assert main([*base, "--shield", "--shield-kwargs", '{"gap": 0.5}']) == 2
    assert "'gap'" in capsys.readouterr().err
    assert main([*base, "--shield", "--shield-kwargs", '{"time_gap": -1}']) == 2
    assert "time_gap" in capsys.readouterr().err
