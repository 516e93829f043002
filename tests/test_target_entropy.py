"""The falling target entropy (``target_entropy_final`` / ``target_entropy_decay``): schedule, validation, save/load."""

from __future__ import annotations

import pytest
from helpers import ConstantRewardBandit

from sb3_edsac import DSAC, EDSAC
from sb3_edsac.target_entropy import check_target_entropy_decay, target_entropy_at
from sb3_edsac.toy_envs import SetToyEnv


@pytest.mark.parametrize(
    ("step", "expected"), [(0, -1.0), (30_000, -1.0), (40_000, -1.6), (55_000, -2.5), (80_000, -4.0), (200_000, -4.0)]
)
def test_target_falls_linearly_over_the_span_only(step, expected):
    assert target_entropy_at(-1.0, -4.0, (30_000, 80_000), step) == pytest.approx(expected)


def test_target_may_also_rise():
    assert target_entropy_at(-2.0, 1.0, (0, 10), 5) == pytest.approx(-0.5)


def test_no_final_is_a_constant_target():
    assert target_entropy_at(-2.0, None, None, 10**9) == -2.0


@pytest.mark.parametrize(
    ("final", "decay", "message"),
    [
        (-4.0, None, "target_entropy_decay=None"),
        (None, (0, 10), "target_entropy_final=None"),
        ("low", (0, 10), "target_entropy_final must be a finite float (nats), got 'low'"),
        (float("nan"), (0, 10), "target_entropy_final must be a finite float (nats), got nan"),
        (-4.0, (10, 10), "target_entropy_decay=(10, 10)"),
        (-4.0, (-5, 10), "target_entropy_decay=(-5, 10)"),
        (-4.0, (0, 10.5), "target_entropy_decay=(0, 10.5)"),
        (-4.0, "0,10", "target_entropy_decay='0,10'"),
        (-4.0, (0, 5, 10), "target_entropy_decay=(0, 5, 10)"),
    ],
)
def test_bad_settings_name_the_key(final, decay, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        check_target_entropy_decay(final, decay)


def test_a_zoo_list_is_accepted():
    assert check_target_entropy_decay(-3, [5, 7]) == (-3.0, (5, 7))


def test_the_algorithm_validates_at_construction():
    with pytest.raises(ValueError, match="target_entropy_decay=None"):
        DSAC("MlpPolicy", ConstantRewardBandit(), target_entropy_final=-4.0)


@pytest.mark.parametrize("algo", [DSAC, EDSAC])
def test_the_schedule_survives_save_load_and_continues_over_env_steps(tmp_path, algo):
    env = ConstantRewardBandit() if algo is DSAC else SetToyEnv(n_max=6, d1=3, d2=2, max_steps=10)
    policy = "MlpPolicy" if algo is DSAC else "MultiInputPolicy"
    model = algo(
        policy,
        env,
        learning_starts=10,
        batch_size=8,
        target_entropy=-1.0,
        target_entropy_final=-3.0,
        target_entropy_decay=(0, 100),
        policy_kwargs=dict(net_arch=[8]) if algo is DSAC else dict(net_arch=[8], features_extractor_kwargs=dict(net_arch=[8])),
        seed=0,
    )
    model.learn(40)
    assert model.current_target_entropy() == pytest.approx(-1.8)
    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip", env=model.get_env())
    assert loaded.current_target_entropy() == pytest.approx(-1.8)
    loaded.learn(20, reset_num_timesteps=False)  # a resumed run continues the schedule instead of restarting it
    assert loaded.num_timesteps == 60
    assert loaded.current_target_entropy() == pytest.approx(-2.2)
