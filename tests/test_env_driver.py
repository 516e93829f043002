"""IDMMobilDriver on the traffic's IDM/MOBIL code: the env's configured MOBIL parameters, overrides, politeness."""

from __future__ import annotations

from typing import Any

import edsac_envs  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from edsac_envs.drivers import MOBIL_KEYS, IDMMobilDriver
from edsac_envs.traffic.idm import default_mobil_config, idm_acceleration, mobil_incentive

EMPTY = {"traffic": {"vehicles_count": 0}, "road": {"length": 6000.0}, "start_speed_kmh": 70.0}
"""Empty 6 km road, ego at 70 km/h: from lane 1 the driver wants lane 2 (120 vs 100 km/h limit, gain ~0.36 m/s^2)."""


def _env(mobil: dict | None = None) -> Any:
    """An env on :data:`EMPTY` with a ``traffic.mobil`` override (typed ``Any``: tests reach into ``unwrapped``).

    :param mobil: the override
    """
    return gym.make("edsac/Highway-v0", config={**EMPTY, "traffic": {"vehicles_count": 0, "mobil": mobil or {}}})


def _decide(env: Any, driver: IDMMobilDriver, follower_gap: float | None = None, lane: int = 1) -> np.ndarray:
    """One action in ``lane`` with the 3 s rule satisfied.

    :param env: an env on :data:`EMPTY`
    :param driver: the driver
    :param follower_gap: centre distance (m) of a 25 m/s follower in the lane left of ``lane`` behind the ego, or
        ``None`` for none
    :param lane: the start lane
    :return: the action ``[dxi (rad), acc_x_exp (m/s^2)]``
    """
    obs, _ = env.reset(seed=0, options={"start_lane": lane})
    task = env.unwrapped.task
    if follower_gap is not None:
        task.set_traffic(task.make_traffic(s=[task.s - follower_gap], d=[task.road.lane_center(lane + 1)], speed=[25.0]))
    task.t_lanekeep = 5.0
    action, _ = driver.predict(obs)
    return np.asarray(action)


def _wants_left(env: Any, driver: IDMMobilDriver, follower_gap: float | None = None, lane: int = 1) -> bool:
    """One decision in ``lane`` (default 1) with the 3 s rule satisfied: does the driver steer towards the next lane left?

    :param env: an env on :data:`EMPTY`
    :param driver: the driver
    :param follower_gap: as in :func:`_decide`
    :param lane: the start lane
    """
    return float(_decide(env, driver, follower_gap, lane)[0]) > 0.05  # steering increment (rad): the controller's left turn


def test_driver_reads_the_env_mobil_section_and_overrides() -> None:
    env = _env({"min_acc_gain": 0.5, "politeness": 0.25})
    expected = {
        **{k: float(v) for k, v in default_mobil_config().items() if k in MOBIL_KEYS},
        "min_acc_gain": 0.5,
        "politeness": 0.25,
    }
    assert IDMMobilDriver.mobil_parameters(env) == expected
    assert IDMMobilDriver.mobil_parameters(env, {"min_acc_gain": 0.1})["min_acc_gain"] == 0.1
    assert IDMMobilDriver.mobil_parameters(None) == {k: float(default_mobil_config()[k]) for k in MOBIL_KEYS}


def test_the_env_threshold_decides_and_a_driver_value_overrides_it() -> None:
    default = _env()
    assert _wants_left(default, IDMMobilDriver(default))  # default threshold 0.2 < gain
    high = _env({"min_acc_gain": 1.0})
    assert not _wants_left(high, IDMMobilDriver(high))  # the env's threshold now exceeds the gain
    assert _wants_left(high, IDMMobilDriver(high, min_acc_gain=0.2))  # the driver's own value wins


def test_politeness_counts_the_new_followers_loss() -> None:
    """A 25 m/s follower 80 m behind in lane 2 is safe (it brakes less than 2 m/s^2) but loses ~1.3 m/s^2: selfish
    MOBIL changes lanes, polite MOBIL (p = 1) does not."""
    selfish, polite = _env(), _env({"politeness": 1.0})
    assert _wants_left(selfish, IDMMobilDriver(selfish), follower_gap=80.0)
    assert not _wants_left(polite, IDMMobilDriver(polite), follower_gap=80.0)


def test_driver_incentive_is_the_traffic_formula() -> None:
    env = _env({"politeness": 0.5})
    driver = IDMMobilDriver(env)
    _wants_left(env, driver, follower_gap=80.0)
    task = env.unwrapped.task
    idm = IDMMobilDriver.idm_parameters(env)
    u, v0_1, v0_2 = task.ego.u, task.road.speed_upper[1], task.road.speed_upper[2]

    def acc(v: float, v0: float, gap: float = np.inf, v_front: float = 0.0, hl: float = 0.0) -> float:
        return float(
            idm_acceleration(np.array([v]), np.array([v0]), np.array([gap]), np.array([v_front]), np.array([hl]), *idm)[0]
        )

    hl = 0.5 * (4.8 + task.ego.params.length)
    a_nf_new = acc(25.0, v0_2, 80.0, u, hl)
    expected = mobil_incentive(acc(u, v0_2), acc(u, v0_1), a_nf_new, acc(25.0, v0_2), 0.0, 0.0, 0.5)
    assert driver._gain(task, 2, acc(u, v0_1), a_nf_new) == pytest.approx(float(expected), abs=1e-12)


def test_lookahead_sees_the_fast_lanes_beyond_the_next_one() -> None:
    """Lanes 0 and 1 share the 100 km/h limit, so published MOBIL keeps the ego in lane 0 of an empty road; looking one
    lane beyond (lane 2, 120 km/h) makes lane 1 worth ~0.36 m/s^2 and the driver moves left. The lookahead is for the
    incentive only: the longitudinal command still drives towards lane 0's own limit (the same acc_x_exp)."""
    env = _env()
    plain, ahead = IDMMobilDriver(env), IDMMobilDriver(env, lookahead_lanes=1)
    assert not _wants_left(env, plain, lane=0)
    assert _wants_left(env, ahead, lane=0)
    assert float(_decide(env, ahead, lane=0)[1]) == pytest.approx(float(_decide(env, plain, lane=0)[1]), abs=1e-9)
    task = env.unwrapped.task
    upper = task.road.speed_upper
    assert ahead._incentive_speed(task, 1) == float(upper[2]) > float(upper[1])  # lane 2's limit, one beyond lane 1
    assert plain._incentive_speed(task, 1) == float(upper[1])
    # Towards the right, the lanes beyond are slower: from lane 2 the right candidate keeps lane 1's own limit.
    env.reset(seed=0, options={"start_lane": 2})
    task = env.unwrapped.task
    assert IDMMobilDriver(env, lookahead_lanes=3)._incentive_speed(task, 1) == float(upper[1])


@pytest.mark.parametrize("value", [-1, 0.5])
def test_lookahead_must_be_a_whole_number(value: float) -> None:
    with pytest.raises(ValueError, match="lookahead_lanes"):
        IDMMobilDriver(None, lookahead_lanes=value)
