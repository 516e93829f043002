"""``--driver-kwargs``: the IDM + MOBIL driver's settings on the command line (parsing, the evaluation spec, the CLI).

The settings must reach the driver that acts: a lane-keeping time longer than the episode must keep a driver that
changes lanes with the env's settings in its lane, in the evaluation protocol and through ``sb3-edsac evaluate``.
Through ``sb3-edsac train``: tests/test_zoo.py.
"""

from __future__ import annotations

import inspect
import itertools

import edsac_envs  # noqa: F401
import gymnasium as gym
import pytest
from edsac_envs.drivers import DRIVER_SETTINGS, IDMMobilDriver

from sb3_edsac.harness.driver_options import IDMDriverSpec, parse_driver_kwargs
from sb3_edsac.harness.evaluation.cli import main
from sb3_edsac.harness.evaluation.policies import make_policy, policy_label
from sb3_edsac.harness.evaluation.protocol import EvalConfig, evaluate_policy_protocol

KEEP_LANE = {"min_lanekeep_time": 1000.0}  # s: longer than any episode here


def test_the_settings_are_the_drivers_numeric_keywords():
    """DRIVER_SETTINGS lists every keyword of the driver but its env and its role's lane memory (a new gain added to
    the driver without it would be refused on the command line)."""
    keywords = set(inspect.signature(IDMMobilDriver).parameters) - {"env", "lane_memory"}
    assert set(DRIVER_SETTINGS) == keywords and len(DRIVER_SETTINGS) == len(keywords)


def test_settings_are_parsed_to_floats():
    assert parse_driver_kwargs('{"max_braking_imposed": 4, "politeness": 0.5}') == {
        "max_braking_imposed": 4.0,
        "politeness": 0.5,
    }
    assert parse_driver_kwargs("{}") == {}


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("{max_braking_imposed: 4}", "not valid JSON"),
        ("[4]", "JSON object"),
        ('{"b_safe": 4}', "'b_safe'"),
        ('{"lane_memory": false}', "'lane_memory'"),  # set by the driver's role, not a setting
        ('{"politeness": true}', "politeness=True"),
        ('{"politeness": "high"}', "politeness='high'"),
        ('{"politeness": NaN}', "politeness=nan"),
    ],
)
def test_bad_settings_name_the_key_or_value(text, named):
    with pytest.raises(ValueError, match=named):
        parse_driver_kwargs(text)


def _lane_changes(policy, seed: int, steps: int) -> int:
    env = gym.make("edsac/Highway-v0")
    adapter = make_policy(policy, env)
    obs, _ = env.reset(seed=seed)
    adapter.reset(seed)
    lanes = [env.unwrapped.task.lane]
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(adapter.act(obs))
        lanes.append(env.unwrapped.task.lane)
        if terminated or truncated:
            break
    env.close()
    return sum(a != b for a, b in itertools.pairwise(lanes))


def test_the_spec_builds_the_driver_with_its_settings():
    assert _lane_changes("idm", seed=0, steps=500) > 0  # seed 0: the driver with the env's settings changes lanes
    assert _lane_changes(IDMDriverSpec(KEEP_LANE), seed=0, steps=500) == 0
    assert policy_label(IDMDriverSpec(KEEP_LANE)) == "idm"


def test_evaluate_gives_the_settings_to_its_idm_policies_and_notes_them(tmp_path, capsys):
    out = tmp_path / "eval"
    argv = ["--policy", "keeper=idm", "--episodes", "1", "--duration", "50", "--seed", "0", "--start-lane", "random"]
    assert main([*argv, "--driver-kwargs", '{"min_lanekeep_time": 1000}', "--no-plots", "--quiet", "--out", str(out)]) == 0
    summary = (out / "summary.md").read_text()
    assert '{"min_lanekeep_time": 1000.0}' in summary
    cfg = EvalConfig(n_episodes=1, duration_s=50.0, start_lane=None, seed=0)
    default = evaluate_policy_protocol("idm", cfg).episodes[0]
    kept = evaluate_policy_protocol(IDMDriverSpec(KEEP_LANE), cfg).episodes[0]
    assert default["lane_changes"] > 0 and kept["lane_changes"] == 0
    rows = (out / "episodes.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert rows[1].split(",")[header.index("lane_changes")] == "0"  # the CLI's driver kept its lane too


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        (["--policy", "idm", "--driver-kwargs", '{"bogus": 1}'], "'bogus'"),
        (["--policy", "zero", "--driver-kwargs", "{}"], "no --policy idm"),
    ],
)
def test_evaluate_rejects_bad_driver_settings(extra, named, tmp_path, capsys):
    assert main([*extra, "--episodes", "1", "--duration", "1", "--out", str(tmp_path)]) == 2
    assert named in capsys.readouterr().err
