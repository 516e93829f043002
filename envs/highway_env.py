"""``edsac/Highway-v0``: the E-DSAC paper's four-lane highway task on highway-env's ``AbstractEnv``.

The task core (:class:`~edsac_envs.core.task.DrivingTask`: road, dynamic bicycle ego, sensors, observation, reward,
failures) is fed by the vectorised numpy IDM + MOBIL backend (:class:`~edsac_envs.traffic.idm_mobil.IDMMobilTraffic`).
highway-env's hooks are kept (``default_config``, ``_reset``, ``_rewards`` -> ``info["rewards"]``, ``_reward``,
``_is_terminated``, ``_is_truncated``, ``_info``), but ``configure`` deep-merges and rejects unknown keys and ill-typed
values (``edsac_envs.config.merge_config`` with the declared types of :meth:`EDSACHighwayEnv.config_types`), and
``step``/``reset``/``render`` are our own: highway-env's per-vehicle object simulation and its viewer (which needs its
``RoadNetwork``) would undo the vectorised design. There is no highway-env ``Road`` (``self.road`` stays ``None``), so
``AbstractEnv``'s methods that edit its vehicles (``simplify``, ``change_vehicles``, ``set_preferred_lane``,
``set_route_at_intersection``, ``set_vehicle_field``, ``call_vehicle_method``, ``randomize_behavior``,
``to_finite_mdp``) and ``get_available_actions`` (discrete actions only) raise ``NotImplementedError`` saying so.

Config: :meth:`EDSACHighwayEnv.shared_config` holds the keys both envs share (frequencies, road, the backend-agnostic
``traffic`` keys, start, rendering, the task core's sections); each env adds its backend's sections
(:meth:`EDSACHighwayEnv.backend_config`: here ``traffic.idm`` and ``traffic.mobil``; the SUMO env: ``sumo``).

Usage::

    import gymnasium as gym, edsac_envs
    env = gym.make("edsac/Highway-v0", config={"traffic": {"vehicles_count": 30}}, render_mode="rgb_array")
    obs, info = env.reset(seed=0, options={"start_lane": 0})

Episode: at most ``max_episode_steps`` = 500 steps of 0.1 s (truncation); a failure gives ``failure_reward`` (-5000),
``terminated=True`` and ``info["failure"]`` one of ``edsac_envs.core.FAILURES`` ("collision", "off_road",
"lane_change_too_soon"; else ``None``).
The episode is also truncated when the ego gets within ``traffic.window_ahead`` of the road's end.

Decisions where the paper is silent (also see ``edsac_envs.core.task``):

* the road is generated once from ``road.seed`` (default 0: the same 32 km highway every episode, like the paper's
  single road section); ``road.seed=None`` draws a new road from the env's RNG at every reset; a given
  ``road.curvature_profile`` ([[length_m, curvature_1_per_m], ...]) overrides generation;
* the traffic is warmed up for ``traffic.warmup_time`` s (20 s) before the episode starts, calibrated to the paper's
  observed traffic (~100 km/h): 10 veh/km/lane, IDM time gap 1.0 s, preferred speeds like SUMO's (the lane's upper
  limit x N(1, 0.1), clipped to the lane's range; trucks at most 90 km/h), see ``edsac_envs.traffic.idm_mobil``;
* the ego starts in a random lane (``start_lane`` config key or ``reset(options={"start_lane": k})``; the random lane
  is uniform, or drawn with the relative ``start_lane_weights``, rightmost lane first, e.g. to train more often from
  the rightmost lane where the paper's behaviour protocol starts) near a random arc length, on the lane centre in
  steady-state cornering, with a wanted speed uniform within the lane's range (or ``start_speed_kmh``); the backend
  fits it into a gap of its lane with the traffic's safe-gap rule (its leader and its follower at least IDM's desired
  gap ``s0 + v T + v dv / (2 sqrt(a b))`` away, the speed lowered in 0.5 m/s steps until that holds), so no start is
  an unavoidable failure;
* ``speed_hold_kmh`` (default None): lateral control only, the mode of the paper's real-vehicle test (20 km/h); a
  proportional speed hold replaces the action's acc_x_exp on every step (the rewards see the applied action);
* ``simulation_frequency`` / ``policy_frequency`` (both 10 Hz): ``acc_x_exp`` is held for the frames in between and the
  steering increment ``dxi`` (rad per policy step) is spread evenly over them; observation and reward are evaluated at
  policy steps only.
"""

from __future__ import annotations

import copy
from typing import Any, NoReturn

import numpy as np
from edsac_envs.config import Nullable, extend_config, merge_config
from edsac_envs.core.observation import observation_space
from edsac_envs.core.road import Road
from edsac_envs.core.task import (
    ACTION_HIGH,
    ACTION_LOW,
    COLLISION,
    DrivingTask,
    StepResult,
    default_task_config,
    speed_hold_acceleration,
)
from edsac_envs.core.traffic_interface import EgoPose, TrafficBackend, TrafficState
from edsac_envs.rendering import Renderer
from edsac_envs.traffic.idm_mobil import IDMMobilTraffic, default_backend_config
from edsac_envs.traffic.placement import TrafficPlacer, start_lane_probabilities
from edsac_envs.traffic.population import TRAFFIC_CONFIG_TYPES, shared_traffic_config
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv

__all__ = ["EDSACHighwayEnv"]

_TRAFFIC_BY_CONFIG = (
    "the traffic's behaviour is set by the config (traffic.idm / traffic.mobil on edsac/Highway-v0, "
    "the sumo section on edsac/SumoHighway-v0)"
)
_SCENE_BY_TASK = (
    "read or build scenes on the task core instead (env.unwrapped.task.traffic, task.set_traffic, task.make_traffic)"
)


class EDSACHighwayEnv(AbstractEnv):
    """The paper's multi-lane highway task with numpy IDM + MOBIL traffic.

    :param config: config overrides (deep-merged into :meth:`default_config`; unknown keys raise ``KeyError``)
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    config: dict[str, Any]
    time: float  # s since the reset (highway-env starts it at the int 0)
    task: DrivingTask
    backend: TrafficBackend
    edsac_road: Road
    _result: StepResult

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        self._road_key: str | None = None
        self._renderer: Renderer | None = None
        self.task = None  # type: ignore[assignment]  # only until the reset in AbstractEnv.__init__ builds it
        super().__init__(config=config, render_mode=render_mode)

    # ------------------------------------------------------------------ config
    @classmethod
    def default_config(cls) -> dict:
        """Defaults (units in comments): :meth:`shared_config` plus :meth:`backend_config`.

        Nested sections are deep-merged; unknown keys raise ``KeyError``, ill-typed values ``ConfigTypeError``.
        """
        return extend_config(cls.shared_config(), cls.backend_config())

    @classmethod
    def shared_config(cls) -> dict:
        """The keys every E-DSAC highway env has, whatever its traffic backend (units in comments)."""
        cfg = AbstractEnv.default_config()
        for key in ("observation", "action", "other_vehicles_type", "neighbour_vehicles_connected_lanes"):
            cfg.pop(key, None)  # highway-env's factories are not used (custom spaces below)
        for key in ("manual_control", "real_time_rendering", "show_trajectories", "render_agent", "offscreen_rendering"):
            cfg.pop(key, None)  # highway-env's viewer and manual control are not used (own renderer and step)
        cfg.update(
            {
                "simulation_frequency": 10,  # Hz, dt of the ego model and the traffic
                "policy_frequency": 10,  # Hz
                "max_episode_steps": 500,
                "road": {
                    "length": 32000.0,  # m
                    "lanes_count": 4,
                    "lane_width": 3.75,  # m
                    "speed_ranges_kmh": [[60.0, 100.0], [80.0, 100.0], [90.0, 120.0], [100.0, 120.0]],  # lane 0 first
                    "min_radius": 1500.0,  # m
                    "max_radius": 6000.0,  # m
                    "curvature_profile": None,  # [[length_m, curvature_1_per_m], ...] overrides generation
                    "seed": 0,  # road generation seed; None = a new road from the env RNG every reset
                },
                "traffic": shared_traffic_config(),
                "start_lane": None,  # None = random
                "start_lane_weights": None,  # relative weights of the random start lane, lane 0 first; None = uniform
                "start_speed_kmh": None,  # None = uniform in the start lane's range
                "speed_hold_kmh": None,  # km/h, lateral control only (a speed hold replaces acc_x_exp); None = off
                "screen_width": 900,  # px
                "screen_height": 300,  # px
                "scaling": 4.0,  # px per m
                "centering_position": [0.35, 0.5],
                "show_sensors": True,
            }
        )
        cfg.update(default_task_config())
        return cfg

    @classmethod
    def backend_config(cls) -> dict:
        """The traffic backend's own keys, added to :meth:`shared_config`: the numpy backend's ``traffic.idm`` and
        ``traffic.mobil`` sections (``edsac_envs.traffic.idm``)."""
        return {"traffic": default_backend_config()}

    @classmethod
    def config_types(cls) -> dict:
        """Declared types of the keys whose default is ``None`` (``edsac_envs.config.Nullable``), shared and backend's."""
        shared = {
            "road": {"curvature_profile": Nullable(list), "seed": Nullable(int)},
            "traffic": dict(TRAFFIC_CONFIG_TYPES),
            "start_lane": Nullable(int),
            "start_lane_weights": Nullable(list),
            "start_speed_kmh": Nullable(float),
            "speed_hold_kmh": Nullable(float),
        }
        return extend_config(shared, cls.backend_config_types())

    @classmethod
    def backend_config_types(cls) -> dict:
        """Declared types of the backend's nullable keys (none for the numpy backend)."""
        return {}

    def configure(self, config: dict | None) -> None:
        """Deep-merge ``config`` into the current config.

        :param config: overrides; ``KeyError`` names any unknown key (nested ones too), ``ConfigTypeError`` any value
            of the wrong type (``None``-default keys: their declared types, :meth:`config_types`)
        """
        self.config = merge_config(self.config, config, types=self.config_types())

    def define_spaces(self) -> None:
        """Observation space per ``observation_mode``; action ``Box([-pi/9, -4], [pi/9, 2])`` = [dxi, acc_x_exp]."""
        self.observation_space = observation_space(self.config["observation_mode"], int(self.config["max_observed_vehicles"]))
        self.action_space = spaces.Box(ACTION_LOW, ACTION_HIGH, dtype=np.float32)

    # ------------------------------------------------------------------ scene
    def _make_road(self) -> Road:
        """The road of the ``road`` section: a given ``curvature_profile``, else generated from ``seed`` (or the env RNG)."""
        rc = self.config["road"]
        n_lanes, lane_width = int(rc["lanes_count"]), float(rc["lane_width"])
        speed_ranges: list[tuple[float, float]] = [tuple(r) for r in rc["speed_ranges_kmh"]]
        if rc["curvature_profile"] is not None:
            profile: list[tuple[float, float]] = [tuple(p) for p in rc["curvature_profile"]]
            return Road(profile, n_lanes=n_lanes, lane_width=lane_width, speed_ranges_kmh=speed_ranges)
        rng = self.np_random if rc["seed"] is None else np.random.default_rng(int(rc["seed"]))
        return Road.generate(
            rng,
            length=float(rc["length"]),
            min_radius=float(rc["min_radius"]),
            max_radius=float(rc["max_radius"]),
            n_lanes=n_lanes,
            lane_width=lane_width,
            speed_ranges_kmh=speed_ranges,
        )

    def _reset(self) -> None:
        """Build (or reuse) the road, the task and the traffic, then place the ego and the traffic."""
        key = repr(self.config["road"])
        if self._road_key != key or self.config["road"]["seed"] is None:
            self.edsac_road = self._make_road()
            self._road_key = key
        road = self.edsac_road
        self.task = self._make_task(road)
        rng = self.np_random
        lane = self._start_lane
        if lane is None:
            weights = self.config["start_lane_weights"]
            if weights is None:
                lane = int(rng.integers(road.n_lanes))
            else:
                lane = int(rng.choice(road.n_lanes, p=start_lane_probabilities(weights, road.n_lanes)))
        if not 0 <= int(lane) < road.n_lanes:
            raise ValueError(f"start_lane must be in [0, {road.n_lanes - 1}], got {lane}")
        hold = self.config["speed_hold_kmh"]
        if hold is not None and not (np.isfinite(hold) and hold > 0):
            raise ValueError(f"speed_hold_kmh must be a positive speed (km/h) or None, got {hold}")
        lo, hi = road.speed_range(int(lane))
        v_kmh = self.config["start_speed_kmh"]
        speed = float(rng.uniform(lo, hi)) if v_kmh is None else float(v_kmh) / 3.6
        behind = float(self.config["traffic"]["window_behind"]) + 100.0
        # Room for the traffic warm-up (at most ~40 m/s) and 3 km of episode ahead.
        warmup = 40.0 * float(self.config["traffic"]["warmup_time"])
        s_hi = max(road.length - 3000.0 - warmup, behind + 1.0)
        s = float(rng.uniform(behind, s_hi))
        d = float(road.lane_center(int(lane)))
        self.task.set_ego(s, d, speed)
        self.backend, traffic = self._start_traffic(road, self.task.ego_pose(), rng)
        start = getattr(self.backend, "ego_start", None)
        if start is not None:  # the backend fitted the ego into its lane with the traffic's safe-gap rule
            self.task.set_ego(float(start[0]), d, float(start[1]))
        self.task.set_traffic(traffic)

    def _make_task(self, road: Road) -> DrivingTask:
        """The episode's task core (hook: another backend may drive the ego differently).

        :param road: the episode's road
        """
        return DrivingTask(road, self.config)

    def _start_traffic(self, road: Road, ego: EgoPose, rng: np.random.Generator) -> tuple[TrafficBackend, TrafficState]:
        """The episode's traffic backend and its initial traffic around ``ego`` (hook for other backends).

        :param road: the episode's road
        :param ego: the ego's initial pose
        :param rng: the env's generator; every draw of the traffic comes from it
        :return: ``(backend, initial traffic)``
        """
        if getattr(self, "backend", None) is not None:
            self.backend.close()
        backend = IDMMobilTraffic(self.config["traffic"])
        return backend, backend.reset(road, ego, rng)

    def _traffic_placer(self) -> TrafficPlacer:
        """The initial traffic of a backend that inserts a given start (the SUMO env): the numpy backend's.

        Its slot grid, warm-up and ego fit with this env's ``traffic`` section (``traffic.idm`` / ``traffic.mobil``
        default where the env has none), so a seed starts both envs from the same vehicles and ego.
        """
        return IDMMobilTraffic(self.config["traffic"])

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Reset; ``options`` may hold ``"config"`` (merged first) and ``"start_lane"`` (this episode only).

        :param seed: seed of the env's generator (road if ``road.seed`` is None, start, traffic, sensor noise)
        :param options: ``{"config": overrides, "start_lane": lane}``, both optional
        """
        super(AbstractEnv, self).reset(seed=seed, options=options)
        options = dict(options or {})
        unknown = set(options) - {"config", "start_lane"}
        if unknown:
            raise KeyError(f"unknown reset option(s) {sorted(unknown)} (known: config, start_lane)")
        if "config" in options:
            self.configure(options["config"])
        self._start_lane = options.get("start_lane", self.config["start_lane"])
        self.define_spaces()
        self.time = self.steps = 0
        self.done = False
        self._reset()
        self._result = self.task.evaluate(self.np_random, action=np.zeros(2))
        obs = self._result.observation
        info = self._info(obs, np.zeros(2, dtype=np.float32))
        if self.render_mode == "human":
            self.render()
        return obs, info

    # ------------------------------------------------------------------ step
    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        """Clip the action (non-finite -> ``ValueError``), simulate, observe, reward, check failures.

        :param action: ``[dxi (rad per policy step), acc_x_exp (m/s^2)]``; with ``speed_hold_kmh`` set, acc_x_exp is
            replaced by the speed hold's (``edsac_envs.core.task.speed_hold_acceleration``) and ``info`` reports the
            applied action
        """
        if self.task is None:
            raise RuntimeError("call reset() before step()")
        frames = max(int(self.config["simulation_frequency"] // self.config["policy_frequency"]), 1)
        dt = 1.0 / float(self.config["simulation_frequency"])
        hold = self.config["speed_hold_kmh"]
        if hold is not None:  # lateral control only (the paper's real-vehicle test): the policy's acc_x_exp is replaced
            action = self.task.clip_action(action)
            action[1] = speed_hold_acceleration(float(hold) / 3.6, float(self.task.ego.u))
        applied = self.task.step(action, self.backend, dt, frames)
        self.time += 1.0 / float(self.config["policy_frequency"])
        self.steps += 1
        self._result = self.task.evaluate(self.np_random)
        obs = self._result.observation
        reward = self._reward(applied)
        terminated = self._is_terminated()
        truncated = self._is_truncated()
        info = self._info(obs, applied)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _rewards(self, action: Any) -> dict[str, float]:
        """The paper's reward terms of the last evaluated state: ``speed``, ``smooth``, ``rule``, ``safe``.

        :param action: unused (the terms of the last evaluation)
        """
        return {k: float(v) for k, v in self._result.terms.items()}

    def _reward(self, action: Any) -> float:
        """failure_reward on failure, else the sum of the terms (paper eq. (reward_function)).

        :param action: unused (the reward of the last evaluation)
        """
        return float(self._result.reward)

    def _is_terminated(self) -> bool:
        """A failure (collision, off_road, lane_change_too_soon) ends the episode."""
        return self._result.failure is not None

    def _is_truncated(self) -> bool:
        """``max_episode_steps`` reached, or the ego within ``traffic.window_ahead`` of the road's end."""
        end = self.edsac_road.length - float(self.config["traffic"]["window_ahead"])
        return self.steps >= int(self.config["max_episode_steps"]) or self.task.s >= end

    def _info(self, obs: Any, action: Any = None) -> dict:
        """``rewards`` (per term), ``failure``, and diagnostics (speed m/s, lane, s m, observed count, action).

        :param obs: the observation (unused)
        :param action: the applied action, or ``None``
        """
        t = self.task
        return {
            "rewards": self._rewards(action),
            "failure": self._result.failure,
            "crashed": self._result.failure == COLLISION,
            "speed": float(t.ego.u),
            "lane": int(t.lane),
            "s": float(t.s),
            "t_lanekeep": float(t.t_lanekeep),
            "observed": int(t.observed.size),
            "action": np.asarray(action, dtype=np.float32) if action is not None else None,
        }

    # ------------------------------------------------------------------ highway-env's road and vehicle methods
    def _no_highway_road(self, method: str, instead: str) -> NotImplementedError:
        """The error of an ``AbstractEnv`` method that needs highway-env's ``Road`` of vehicle objects.

        :param method: the method's name
        :param instead: what to use instead
        """
        return NotImplementedError(
            f"{type(self).__name__}.{method}: this env has no highway-env road (self.road is None; the traffic is the "
            f"backend's vehicle arrays, env.unwrapped.task.traffic, a TrafficState); {instead}"
        )

    def simplify(self) -> NoReturn:
        """Not available (highway-env's road is needed): the observation already holds only the sensed vehicles.

        :raises NotImplementedError: always
        """
        raise self._no_highway_road(
            "simplify", "the observation already holds only the sensed vehicles, nearest first (max_observed_vehicles)"
        )

    def change_vehicles(self, vehicle_class_path: str) -> NoReturn:
        """Not available (highway-env's vehicle classes do not drive this traffic).

        :param vehicle_class_path: ignored
        :raises NotImplementedError: always
        """
        raise self._no_highway_road("change_vehicles", _TRAFFIC_BY_CONFIG)

    def set_preferred_lane(self, preferred_lane: int | None = None) -> NoReturn:
        """Not available (no highway-env vehicles with routes).

        :param preferred_lane: ignored
        :raises NotImplementedError: always
        """
        raise self._no_highway_road("set_preferred_lane", _TRAFFIC_BY_CONFIG)

    def set_route_at_intersection(self, _to: str) -> NoReturn:
        """Not available (a highway without intersections, no highway-env routes).

        :param _to: ignored
        :raises NotImplementedError: always
        """
        raise self._no_highway_road("set_route_at_intersection", "the highway has no intersections")

    def set_vehicle_field(self, args: tuple[str, object]) -> NoReturn:
        """Not available (no highway-env vehicle objects).

        :param args: ignored
        :raises NotImplementedError: always
        """
        raise self._no_highway_road("set_vehicle_field", _SCENE_BY_TASK)

    def call_vehicle_method(self, args: tuple[str, tuple[object]]) -> NoReturn:
        """Not available (no highway-env vehicle objects).

        :param args: ignored
        :raises NotImplementedError: always
        """
        raise self._no_highway_road("call_vehicle_method", _SCENE_BY_TASK)

    def randomize_behavior(self) -> NoReturn:
        """Not available (no highway-env ``IDMVehicle`` objects).

        :raises NotImplementedError: always
        """
        instead = f"preferred speeds are drawn per vehicle already (traffic.speed_factor_mean / std); {_TRAFFIC_BY_CONFIG}"
        raise self._no_highway_road("randomize_behavior", instead)

    def to_finite_mdp(self) -> NoReturn:
        """Not available: highway-env's finite MDP needs its lanes and discrete meta-actions.

        :raises NotImplementedError: always
        """
        raise self._no_highway_road(
            "to_finite_mdp",
            "finite_mdp also needs discrete meta-actions, and the E-DSAC action "
            "is continuous (a Box of [dxi (rad), acc_x_exp (m/s^2)])",
        )

    def get_available_actions(self) -> NoReturn:
        """Not available: the action space is continuous, there are no discrete meta-actions to list.

        :raises NotImplementedError: always
        """
        raise NotImplementedError(
            f"{type(self).__name__}.get_available_actions: the action space is a continuous Box "
            "([dxi (rad), acc_x_exp (m/s^2)]), there are no discrete meta-actions; use "
            "env.action_space"
        )

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        """Top-down view around the ego: road, lanes, traffic, ego, observed vehicles (red) and sensor ranges."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.config, human=self.render_mode == "human")
        frame = self._renderer.draw(self.task)
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        """Close the renderer and the traffic backend."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if getattr(self, "backend", None) is not None:
            self.backend.close()
        super().close()

    def __deepcopy__(self, memo: dict) -> EDSACHighwayEnv:
        """A copy of the env and its episode state (without the renderer and viewer).

        :param memo: deepcopy's memo
        """
        cls = self.__class__
        result = cls.__new__(cls)
        memo[id(self)] = result
        for k, v in self.__dict__.items():
            setattr(result, k, None if k in ("_renderer", "viewer") else copy.deepcopy(v, memo))
        return result
