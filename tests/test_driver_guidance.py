"""Driver guidance: the Q-filtered behaviour-cloning term, the labelled buffer, the label driver, clear errors.

The loss is checked against its closed form and its gradient's direction; the buffer against labels that are a known
function of the stored observation (so a label stored one step off, or the bootstrap step's label, shows); the
actor update with hand-set critics (a real ``nn.Linear`` reading only the last action dimension) whose Q-filter is
known: on, the actor's other action dimension walks to the label; off, it does not.
"""

from __future__ import annotations

import edsac_envs  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
import torch as th
from edsac_envs.drivers import IDMMobilDriver
from helpers import TargetDictEnv, set_action_critics
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_edsac import DSAC, EDSAC
from sb3_edsac.buffers import DRIVER_ACTION_KEY, DriverLabelledDictReplayBuffer, NStepDictReplayBuffer, grow_replay_buffer
from sb3_edsac.driver_guidance import check_driver_bc_coef, check_driver_bc_decay, driver_bc_loss
from sb3_edsac.harness.warmup_drivers import attach_warmup_driver


def test_loss_counts_only_labelled_samples_the_critic_prefers_the_driver_on():
    actor = th.tensor([[0.0, 0.0], [0.5, -0.5], [0.2, 0.2], [0.1, 0.3]])
    driver = th.tensor([[1.0, 0.0], [0.0, 0.0], [float("nan"), 0.0], [0.4, 0.3]])
    v_driver = th.tensor([[2.0], [1.0], [5.0], [0.5]])
    v_actor = th.tensor([[1.0], [1.0], [0.0], [1.0]])
    loss, fraction = driver_bc_loss(actor, driver, v_driver, v_actor)
    # row 0: the driver scores higher -> (1 - 0)^2; row 1: equal scores, no pull; row 2: no label; row 3: lower score
    assert loss.item() == pytest.approx(1.0 / 4)
    assert fraction.item() == pytest.approx(1.0 / 4)


def test_loss_gradient_pulls_the_actor_toward_the_label():
    actor = th.tensor([[0.0, 0.6], [-0.3, 0.1]], requires_grad=True)
    driver = th.tensor([[0.5, 0.2], [0.2, -0.4]])
    loss, _ = driver_bc_loss(actor, driver, th.ones(2, 1), th.zeros(2, 1))
    loss.backward()
    assert actor.grad is not None
    # gradient descent moves every component toward its label
    assert th.all(th.sign(-actor.grad) == th.sign(driver - actor.detach()))


def test_without_the_filter_every_labelled_sample_pulls():
    actor = th.tensor([[0.0, 0.0], [0.5, -0.5], [0.2, 0.2]])
    driver = th.tensor([[1.0, 0.0], [0.0, 0.0], [float("nan"), 0.0]])
    loss, fraction = driver_bc_loss(actor, driver, None, None)
    assert loss.item() == pytest.approx((1.0 + 0.5) / 3)
    assert fraction.item() == pytest.approx(2 / 3)
    with pytest.raises(ValueError, match="both critic scores"):
        driver_bc_loss(actor, driver, th.zeros(3, 1), None)


def test_coefficient_is_validated_by_name():
    assert check_driver_bc_coef(2) == 2.0
    for bad in (-1.0, float("nan"), "x", True):
        with pytest.raises(ValueError, match="driver_bc_coef"):
            check_driver_bc_coef(bad)
    with pytest.raises(ValueError, match="driver_bc_filter"):
        DSAC("MultiInputPolicy", TargetDictEnv(), driver_bc_coef=1.0, driver_bc_filter="Q")


def _buffer(n_steps: int = 3, size: int = 40) -> DriverLabelledDictReplayBuffer:
    env = TargetDictEnv()
    return DriverLabelledDictReplayBuffer(
        size, env.observation_space, env.action_space, device="cpu", n_envs=1, n_steps=n_steps, gamma=0.9
    )


def _fill(buffer: DriverLabelledDictReplayBuffer, steps: int, labelled=lambda t: True) -> None:
    """Observation of step t: pos = (t, 0, 0); its label (-t / 100, t / 100); episodes of 7 steps."""
    for t in range(steps):
        obs = {"pos": np.array([[t, 0, 0]], np.float32), "vel": np.zeros((1, 2), np.float32)}
        nxt = {"pos": np.array([[t + 1, 0, 0]], np.float32), "vel": np.zeros((1, 2), np.float32)}
        info = {DRIVER_ACTION_KEY: np.array([-t / 100, t / 100], np.float32)} if labelled(t) else {}
        buffer.add(obs, nxt, np.zeros((1, 2), np.float32), np.ones(1, np.float32), np.array([t % 7 == 6]), [info])


def test_buffer_keeps_each_transitions_label_with_its_observation():
    buffer = _buffer(n_steps=3)
    _fill(buffer, 30, labelled=lambda t: t % 5 != 0)
    data = buffer.sample(256)
    t = data.observations["pos"][:, 0]
    labels = data.driver_actions
    has = t % 5 != 0
    # the sampled observation's own label (not the bootstrap step's, which an n-step sample also reads)
    th.testing.assert_close(labels[has], th.stack([-t[has] / 100, t[has] / 100], dim=1))
    assert th.isnan(labels[~has]).all()
    assert has.any() and (~has).any()
    # the rest of the sample is the n-step buffer's own for the same transitions (the buffer has not wrapped: index t)
    reference = NStepDictReplayBuffer(40, buffer.observation_space, buffer.action_space, device="cpu", n_steps=3, gamma=0.9)
    _fill(reference, 30)
    inds = t.numpy().astype(int)
    same = reference._samples_at(inds, np.zeros_like(inds))
    th.testing.assert_close(data.rewards, same.rewards)
    th.testing.assert_close(data.discounts, same.discounts)
    th.testing.assert_close(data.next_observations["pos"], same.next_observations["pos"])


def test_grown_buffer_has_no_labels_in_its_new_slots():
    buffer = _buffer(size=10)
    _fill(buffer, 6)
    grow_replay_buffer(buffer, 20)
    assert np.isfinite(buffer.driver_actions[:6]).all()
    assert np.isnan(buffer.driver_actions[6:]).all()


class _ObservationLabeller:
    """A label policy whose action is a known function of the observation: ``tanh(pos[:2])``."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.tanh(np.asarray(observation["pos"])[:, :2]), state


def test_collected_labels_belong_to_the_observation_acted_on():
    model = DSAC("MultiInputPolicy", TargetDictEnv(), learning_starts=1000, driver_bc_coef=1.0, n_steps=3, seed=0)
    assert isinstance(model.replay_buffer, DriverLabelledDictReplayBuffer)
    model.label_policy = _ObservationLabeller()
    model.learn(60)
    stored = model.replay_buffer
    obs = stored.observations["pos"][:60, 0]
    np.testing.assert_allclose(stored.driver_actions[:60, 0], np.tanh(obs[:, :2]), atol=1e-6)
    assert not np.allclose(stored.driver_actions[1:60, 0], np.tanh(obs[:59, :2]), atol=1e-3)  # one step off differs


def _guided(coef: float, bc_filter: str = "q", **kwargs) -> DSAC:
    model = DSAC(
        "MultiInputPolicy",
        TargetDictEnv(),
        learning_starts=1000,
        driver_bc_coef=coef,
        driver_bc_filter=bc_filter,
        **kwargs,
        learning_rate=3e-3,
        critic_learning_rate=0.0,  # the hand-set critics stay as set
        ent_coef=1e-4,
        policy_delay=1,
        batch_size=64,
        seed=1,
        policy_kwargs=dict(net_arch=[32, 32]),
    )
    model.label_policy = _ObservationLabeller()
    model.learn(200)  # fills the buffer (no update before learning_starts)
    return model


def _deterministic(model: DSAC) -> np.ndarray:
    obs = {k: v[:200, 0] for k, v in model.replay_buffer.observations.items()}
    return model.predict(obs, deterministic=True)[0]


@pytest.mark.parametrize(("label_first", "pulled"), [(0.95, True), (-0.95, False)])
def test_actor_walks_to_the_label_only_where_the_critic_prefers_it(label_first, pulled):
    """Critic: mu = a_1 (the last dimension). Labels (a_0 = -0.5, a_1 = +-0.95): the filter is on for +0.95 (the
    driver scores above the actor's a_1 < 0.95) until the critic's gradient takes a_1 past it, off for -0.95;
    dimension 0 carries no critic gradient, so only the behaviour-cloning term can move it to -0.5. A flipped filter,
    a missing one or a flipped sign fail here."""
    model = _guided(coef=20.0)
    set_action_critics(model, [(1.0, 0.0), (1.0, 0.0)])
    model.replay_buffer.driver_actions[:200, 0] = (-0.5, label_first)
    before = _deterministic(model)[:, 0]
    model.train(gradient_steps=300, batch_size=64)
    after = _deterministic(model)[:, 0]
    fraction = model.logger.name_to_value["train/bc_fraction"]
    if pulled:
        assert np.abs(after + 0.5).mean() < 0.3 * np.abs(before + 0.5).mean()
        # the critic's own gradient takes a_1 past the driver's 0.95, and there the filter falls silent
        assert 0.0 < fraction < 0.5
        assert np.all(_deterministic(model)[:, 1] > label_first)
    else:
        assert np.abs(after + 0.5).mean() > 0.7 * np.abs(before + 0.5).mean()
        assert fraction < 0.1


def test_without_the_filter_the_actor_walks_to_the_label_against_the_critic():
    """The same hand-set critics with labels the critic scores lower (a_1 = -0.95): without the filter dimension 0 still
    walks to -0.5, and a_1 settles between the critic's +1 and the label, where 2 lambda |a_1 + 0.95| meets the slope."""
    model = _guided(coef=20.0, bc_filter="none")
    set_action_critics(model, [(1.0, 0.0), (1.0, 0.0)])
    model.replay_buffer.driver_actions[:200, 0] = (-0.5, -0.95)
    before = _deterministic(model)[:, 0]
    model.train(gradient_steps=300, batch_size=64)
    after = _deterministic(model)
    assert np.abs(after[:, 0] + 0.5).mean() < 0.3 * np.abs(before + 0.5).mean()
    assert model.logger.name_to_value["train/bc_fraction"] == 1.0
    assert np.all(after[:, 1] < -0.8)  # lambda 20 against a slope of 1: within 1 / 40 of the label, up to the actor's fit


@pytest.mark.parametrize(("coef", "final", "pulled"), [(20.0, 0.0, False), (0.0, 20.0, True)])
def test_the_pull_has_the_weight_of_its_ramp_at_this_env_step(coef, final, pulled):
    """lambda ramps from ``coef`` to ``final`` over env steps 0-100; after the 200 collected steps it is ``final``.
    Fallen to 0, the label no longer moves the actor's dimension 0 (which carries no critic gradient); risen from 0,
    labels were collected all along and it walks there. The initial lambda used throughout, the ramp read backwards or
    no labels while lambda starts at 0 fail here."""
    model = _guided(coef=coef, bc_filter="none", driver_bc_coef_final=final, driver_bc_decay=(0, 100))
    assert isinstance(model.replay_buffer, DriverLabelledDictReplayBuffer)
    assert np.isfinite(model.replay_buffer.driver_actions[:200, 0]).all()
    set_action_critics(model, [(1.0, 0.0), (1.0, 0.0)])
    model.replay_buffer.driver_actions[:200, 0] = (-0.5, 0.95)
    before = _deterministic(model)[:, 0]
    model.train(gradient_steps=300, batch_size=64)
    after = _deterministic(model)[:, 0]
    assert model.logger.name_to_value["train/bc_coef"] == final
    if pulled:
        assert np.abs(after + 0.5).mean() < 0.3 * np.abs(before + 0.5).mean()
    else:  # dimension 0 drifts a little with the shared layers, not to the label
        assert np.abs(after + 0.5).mean() > 0.7 * np.abs(before + 0.5).mean()


def test_the_ramp_is_linear_over_its_span_validated_and_saved(tmp_path):
    model = DSAC(
        "MultiInputPolicy", TargetDictEnv(), driver_bc_coef=5.0, driver_bc_coef_final=1.0, driver_bc_decay=[20, 100], seed=0
    )
    for step, expected in ((0, 5.0), (20, 5.0), (60, 3.0), (100, 1.0), (10**6, 1.0)):
        model.num_timesteps = step
        assert model.current_driver_bc_coef() == pytest.approx(expected)
    model.num_timesteps = 60
    model.save(tmp_path / "m.zip")
    loaded = DSAC.load(tmp_path / "m.zip", env=TargetDictEnv())
    assert (loaded.driver_bc_coef_final, loaded.driver_bc_decay) == (1.0, (20, 100))
    assert loaded.current_driver_bc_coef() == pytest.approx(3.0)  # a resumed run continues the ramp
    assert check_driver_bc_decay(None, None) == (None, None)
    for final, decay, key in (
        (-1.0, (0, 10), "driver_bc_coef_final"),
        (1.0, None, "driver_bc_decay"),
        (1.0, (5, 5), "driver_bc_decay"),
    ):
        with pytest.raises(ValueError, match=key):
            check_driver_bc_decay(final, decay)
    with pytest.raises(ValueError, match="driver_bc_decay"):
        DSAC("MultiInputPolicy", TargetDictEnv(), driver_bc_coef_final=1.0)


def test_without_the_coefficient_nothing_is_labelled_or_pulled():
    model = DSAC("MultiInputPolicy", TargetDictEnv(), learning_starts=1000, seed=0)
    assert not isinstance(model.replay_buffer, DriverLabelledDictReplayBuffer)
    model.label_policy = _ObservationLabeller()  # ignored
    model.learn(20)
    assert model._pending_labels is None


def test_errors_name_the_problem(tmp_path):
    with pytest.raises(ValueError, match="driver_bc_coef"):
        DSAC("MlpPolicy", "Pendulum-v1", driver_bc_coef=1.0)  # a Box observation space: no labelled buffer
    with pytest.raises(ValueError, match="replay_buffer_class"):
        DSAC("MultiInputPolicy", TargetDictEnv(), driver_bc_coef=1.0, replay_buffer_class=NStepDictReplayBuffer)
    model = DSAC("MultiInputPolicy", TargetDictEnv(), driver_bc_coef=0.5, learning_starts=10)
    with pytest.raises(ValueError, match="label_policy"):
        model.learn(5)
    model.label_policy = _ObservationLabeller()
    model.save(tmp_path / "m.zip")
    loaded = DSAC.load(tmp_path / "m.zip", env=TargetDictEnv())
    assert loaded.driver_bc_coef == 0.5 and loaded.label_policy is None  # the label driver holds the env: not saved
    assert isinstance(loaded.replay_buffer, DriverLabelledDictReplayBuffer)


def test_label_driver_decides_from_the_scene_alone():
    """The memoryless driver's action is a fresh driver's at every step of an episode the ordinary driver drives,
    lane changes included, where the ordinary driver (which keeps its lane target) differs."""
    env = gym.make("edsac/Highway-v0")
    env.reset(seed=0)  # an episode with lane changes where the two disagree (seeds 3 and 4 keep their lane)
    keeper, memoryless = IDMMobilDriver(env), IDMMobilDriver(env, lane_memory=False)
    differs = 0
    for _ in range(500):
        action, _ = keeper.predict(None)
        fresh, _ = IDMMobilDriver(env).predict(None)
        np.testing.assert_array_equal(memoryless.predict(None)[0], fresh)
        differs += int(not np.array_equal(action, fresh))
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    assert differs > 0  # the episode had a lane change in progress


def test_attach_gives_a_labels_only_model_its_label_driver():
    env = make_vec_env("edsac/Highway-v0", n_envs=1, seed=0, vec_env_cls=DummyVecEnv)
    model = EDSAC("MultiInputPolicy", env, driver_bc_coef=1.0, learning_starts=50, batch_size=16, seed=0)
    assert attach_warmup_driver(model, "idm") is None
    assert isinstance(model.label_policy, IDMMobilDriver) and not model.label_policy.lane_memory
    model.learn(80)
    assert np.isfinite(model.replay_buffer.driver_actions[:80, 0]).all()
    assert 0.0 <= model.logger.name_to_value["train/bc_fraction"] <= 1.0
    plain = EDSAC("MultiInputPolicy", env, seed=0)
    with pytest.raises(ValueError, match="driver_bc_coef"):
        attach_warmup_driver(plain, "idm")


def test_attach_gives_both_drivers_the_settings():
    """Both drivers act with the given settings (a lateral gain that changes the steering), the label driver
    memoryless: their actions are those of drivers built with them, not the env's settings' driver's."""
    env = make_vec_env("edsac/Highway-v0", n_envs=1, seed=0, vec_env_cls=DummyVecEnv)
    model = EDSAC("MultiInputPolicy", env, driver_bc_coef=1.0, warmup_steps=10, seed=0)
    settings = {"lateral_gain": 0.6, "heading_gain": 3.0}
    attach_warmup_driver(model, "idm", settings)
    env.reset()
    for _ in range(3):  # a little off the lane centre first, where the gains matter (no steering at its bound)
        env.step(np.array([[0.01, 0.0]]))
    label = model.label_policy.predict(None)[0]
    np.testing.assert_array_equal(label, IDMMobilDriver(env, lane_memory=False, **settings).predict(None)[0])
    np.testing.assert_array_equal(model.warmup_policy.predict(None)[0], IDMMobilDriver(env, **settings).predict(None)[0])
    assert not np.allclose(label, IDMMobilDriver(env, lane_memory=False).predict(None)[0])
