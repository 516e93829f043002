"""Every public member of highway-env's ``AbstractEnv`` either works on ``edsac/Highway-v0`` or refuses clearly.

The env keeps no highway-env ``Road`` (``self.road`` is ``None``), so the inherited methods that edit highway-env
vehicles would crash inside highway-env with an ``AttributeError``; they must raise a ``NotImplementedError`` that
names the env and the method instead. The members are found by introspecting ``AbstractEnv`` (no hard-coded list),
so a highway-env upgrade that adds one makes this test ask for plausible arguments for it.
"""

from __future__ import annotations

import inspect
import traceback
from types import SimpleNamespace
from typing import Any

import edsac_envs  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from edsac_envs.highway_env import EDSACHighwayEnv
from highway_env.envs.common.abstract import AbstractEnv

CONFIG = {"traffic": {"vehicles_count": 10}, "road": {"length": 6000.0}}

PLAUSIBLE: dict[str, Any] = {
    "action": lambda env: np.zeros(2, dtype=np.float32),
    "args": lambda env: ("randomize_behavior", ()),  # (method, args) and (field, value) alike
    "config": lambda env: {"sensors": {"noise": False}},
    "name": lambda env: "spec",
    "preferred_lane": lambda env: 1,
    "value": lambda env: env.spec,
    "vehicle_class_path": lambda env: "highway_env.vehicle.behavior.IDMVehicle",
    "wrapper": lambda env: SimpleNamespace(frames_per_sec=None),
    "_to": lambda env: "o1",
}
"""Plausible values of ``AbstractEnv``'s method parameters, by name (required ones must be here; optional ones here are
passed too)."""


def public_members() -> list[str]:
    """The public names of ``AbstractEnv`` (its own and inherited from ``gymnasium.Env``)."""
    return [name for name, _ in inspect.getmembers(AbstractEnv) if not name.startswith("_")]


def call_plausibly(env: EDSACHighwayEnv, name: str) -> Any:
    """Call the member ``name`` of ``env`` with plausible values for its required parameters (attributes: read it).

    :param env: a reset env (unwrapped)
    :param name: the member's name
    """
    static = inspect.getattr_static(AbstractEnv, name)
    if not callable(static) and not isinstance(static, classmethod | staticmethod):
        return getattr(env, name)  # a property or an attribute
    member = getattr(env, name)
    kwargs = {}
    for p in inspect.signature(member).parameters.values():
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        if p.default is inspect.Parameter.empty:
            assert p.name in PLAUSIBLE, f"AbstractEnv.{name} needs a plausible value for its parameter {p.name!r}"
        if p.name in PLAUSIBLE:
            kwargs[p.name] = PLAUSIBLE[p.name](env)
    return member(**kwargs)


def test_the_walk_covers_the_road_based_methods() -> None:
    names = set(public_members())
    assert {
        "simplify",
        "change_vehicles",
        "set_preferred_lane",
        "set_route_at_intersection",
        "set_vehicle_field",
        "call_vehicle_method",
        "randomize_behavior",
        "to_finite_mdp",
        "reset",
        "step",
    } <= names


@pytest.mark.parametrize("name", public_members())
def test_abstract_env_member_works_or_refuses_clearly(name: str) -> None:
    env: Any = gym.make("edsac/Highway-v0", config=CONFIG).unwrapped
    metadata = dict(EDSACHighwayEnv.metadata)  # update_metadata writes into the class's dict
    try:
        env.reset(seed=0)
        try:
            call_plausibly(env, name)
        except NotImplementedError as exc:
            assert str(exc).startswith(f"EDSACHighwayEnv.{name}: "), str(exc)
            assert "road" in str(exc) or "action" in str(exc), str(exc)
        except Exception as exc:  # the failure this test exists for: a crash from inside highway-env
            frames = [f.filename for f in traceback.extract_tb(exc.__traceback__)]
            pytest.fail(f"EDSACHighwayEnv.{name} raised {type(exc).__name__}: {exc} (frames: {frames[-3:]})")
        # The env still works afterwards (a refused call changed nothing).
        if name != "close":
            env.step(np.zeros(2, dtype=np.float32))
    finally:
        env.close()
        EDSACHighwayEnv.metadata.clear()
        EDSACHighwayEnv.metadata.update(metadata)


def test_refusals_say_what_to_use_instead() -> None:
    env: Any = gym.make("edsac/Highway-v0", config=CONFIG).unwrapped
    try:
        env.reset(seed=0)
        with pytest.raises(NotImplementedError, match=r"EDSACHighwayEnv\.simplify: .*no highway-env road"):
            env.simplify()
        with pytest.raises(NotImplementedError, match=r"traffic\.idm / traffic\.mobil"):
            env.change_vehicles("highway_env.vehicle.behavior.IDMVehicle")
        with pytest.raises(NotImplementedError, match=r"continuous Box"):
            env.get_available_actions()
        with pytest.raises(NotImplementedError, match=r"task\.set_traffic"):
            env.set_vehicle_field(("target_speed", 30.0))
        assert env.road is None and env.vehicle is None  # no highway-env road or controlled vehicle, by design
    finally:
        env.close()
