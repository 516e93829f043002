"""RL-Zoo integration through the real ``sb3-edsac`` CLI and the real rl_zoo3 (tiny budgets, small nets)."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from sb3_edsac.encoders.esc import PAPER_NET_ARCH
from sb3_edsac.harness import cli, zoo
from sb3_edsac.harness.zoo.interruption import sigterm_as_interrupt
from sb3_edsac.harness.zoo.resume import prune_replay_buffers, replay_buffer_path, run_checkpoints
from sb3_edsac.schedules import CosineSchedule

REPO = Path(__file__).resolve().parent.parent
HIGHWAY = "edsac/Highway-v0"
SUMO = "edsac/SumoHighway-v0"
# The SUMO env is part of the matrix when its module exists; parametrised, never skipped.
ENVS = [HIGHWAY, "Pendulum-v1"] + ([SUMO] if importlib.util.find_spec("edsac_envs.sumo_env") else [])
OUR_ALGOS = list(zoo.ALGO_CLASSES)

SMALL = "dict(net_arch=[16], features_extractor_kwargs=dict(net_arch=[16]))"
FLAT = "features_extractor_class=get_class_by_name('stable_baselines3.common.torch_layers.FlattenExtractor')"


def small_policy_kwargs(algo: str, env: str) -> str:
    """Tiny nets that keep each YAML entry's state representation (the -params override replaces policy_kwargs).

    :param algo: zoo algorithm key
    :param env: env id
    :return: the ``policy_kwargs`` value for ``-params``
    """
    if env == "Pendulum-v1":
        return "dict(net_arch=[16])" if algo == "dsac" else f"dict(net_arch=[16], {FLAT})"
    if algo == "dsac":
        fp = "get_class_by_name('sb3_edsac.encoders.FixedPermutationExtractor')"
        return f"dict(net_arch=[16], features_extractor_class={fp})"
    if algo == "edsac_m6":
        return "dict(net_arch=[16], features_extractor_kwargs=dict(net_arch=[16], nearest_k=6))"
    return SMALL


def env_name(env: str) -> str:
    """The zoo's name of an env in run folder names.

    :param env: env id
    :return: the id with ``/`` replaced by ``-``
    """
    return env.replace("/", "-")


def run_dirs(root: Path, algo: str, env: str) -> list[Path]:
    """The zoo run folders of one algorithm and env.

    :param root: the ``-f`` folder
    :param algo: zoo algorithm key
    :param env: env id
    :return: the folders, sorted
    """
    return sorted((root / algo).glob(f"{env_name(env)}_*"))


def tiny_argv(root: Path, algo: str, env: str, seed: int = 0, n: int = 300, extra: tuple[str, ...] = ()) -> list[str]:
    """The arguments of ``sb3-edsac train`` with a tiny budget and tiny nets.

    :param root: the ``-f`` folder
    :param algo: zoo algorithm key
    :param env: env id
    :param seed: training seed
    :param n: env steps (``-n``); evaluations at ``n // 2`` and ``n``
    :param extra: further arguments (``-params`` entries continue the ones given here)
    :return: the arguments after ``sb3-edsac``
    """
    return [
        "train",
        "--algo",
        algo,
        "--env",
        env,
        "-n",
        str(n),
        "--seed",
        str(seed),
        "-f",
        str(root),
        "--eval-freq",
        str(n // 2),
        "--eval-episodes",
        "1",
        "--device",
        "cpu",
        "-params",
        "learning_starts:100",
        "batch_size:32",
        "buffer_size:2000",
        f"policy_kwargs:{small_policy_kwargs(algo, env)}",
        *extra,
    ]


def tiny_train(root: Path, algo: str, env: str, seed: int = 0, n: int = 300, extra: tuple[str, ...] = ()) -> Path:
    """``sb3-edsac train`` with a tiny budget and tiny nets, through the CLI (:func:`tiny_argv`).

    :param root: the ``-f`` folder
    :param algo: zoo algorithm key
    :param env: env id
    :param seed: training seed
    :param n: env steps (``-n``)
    :param extra: further arguments
    :return: the newest run folder of ``algo`` on ``env``
    """
    assert cli.main(tiny_argv(root, algo, env, seed, n, extra)) == 0
    dirs = run_dirs(root, algo, env)
    assert dirs, f"no run folder for {algo} on {env}"
    return dirs[-1]


def test_import_does_not_need_rl_zoo3() -> None:
    code = (
        "import sys, sb3_edsac, sb3_edsac.harness.cli, sb3_edsac.harness.zoo, sb3_edsac.harness.grid; "
        "assert 'rl_zoo3' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# E-DSAC (M = 6) needs a vehicle set: it has no Pendulum-v1 entry.
MATRIX = [(a, e) for a in OUR_ALGOS for e in ENVS if not (a == "edsac_m6" and e == "Pendulum-v1")]


@pytest.mark.parametrize(("algo", "env"), MATRIX)
def test_train_and_enjoy(tmp_path: Path, algo: str, env: str) -> None:
    import rl_zoo3

    n = 200 if env == "Pendulum-v1" else 300
    run = tiny_train(tmp_path, algo, env, seed=3, n=n)
    name = env_name(env)
    assert run.name == f"{name}_1"
    assert (run / f"{name}.zip").is_file() and (run / name / "config.yml").is_file()
    record = json.loads((run / zoo.RUN_RECORD).read_text())
    assert record["status"] == "done" and record["algo"] == algo and record["env"] == env and record["seed"] == 3
    with np.load(run / "evaluations.npz") as data:
        assert list(data["timesteps"]) == [n // 2, n]
        assert np.isfinite(data["results"]).all()
    # The config came from zoo_configs/<algo>.yml (found without --conf-file) and keeps the raw schedule strings.
    assert str(REPO / "zoo_configs" / f"{algo}.yml") in record["argv"]
    model: Any = rl_zoo3.ALGOS[algo].load(run / f"{name}.zip", device="cpu")
    actor: Any = model.policy.actor
    assert type(model) is rl_zoo3.ALGOS[algo] and model.num_timesteps == n
    extractor = type(actor.features_extractor).__name__
    if env != "Pendulum-v1":
        assert extractor == ("FixedPermutationExtractor" if algo == "dsac" else "ESCExtractor")
    if algo == "edsac_m6" and env != "Pendulum-v1":
        assert actor.features_extractor.nearest_k == 6

    reward_log = tmp_path / "enjoy"
    steps = 210 if env == "Pendulum-v1" else 120
    assert (
        cli.main(
            [
                "enjoy",
                "--algo",
                algo,
                "--env",
                env,
                "-f",
                str(tmp_path),
                "--exp-id",
                "1",
                "-n",
                str(steps),
                "--no-render",
                "--deterministic",
                "--device",
                "cpu",
                "--reward-log",
                str(reward_log),
            ]
        )
        == 0
    )
    monitor = list(reward_log.glob("*monitor.csv"))
    assert monitor, "enjoy wrote no monitor file"
    rows = monitor[0].read_text().strip().splitlines()[2:]  # header comment + column names
    assert len(rows) >= 1 and all(math.isfinite(float(r.split(",")[0])) for r in rows)


def test_cos_schedule_reaches_end_value(tmp_path: Path) -> None:
    import rl_zoo3

    extra = ("learning_rate:'cos_1e-3_1e-5'", "actor_learning_rate:'cos_5e-4_2e-5'")
    run = tiny_train(tmp_path, "dsac", "Pendulum-v1", n=200, extra=extra)
    model: Any = rl_zoo3.ALGOS["dsac"].load(run / "Pendulum-v1.zip", device="cpu")
    assert isinstance(model.lr_schedule, CosineSchedule)  # the zoo alone would have made it linear
    assert model.lr_schedule(0.0) == pytest.approx(1e-5) and model.lr_schedule(1.0) == pytest.approx(1e-3)
    # cosine, not linear, in between: at 25% of training the cosine has lost only ~14.6% of the range
    assert model.lr_schedule(0.75) == pytest.approx(1e-5 + (1e-3 - 1e-5) * 0.5 * (1 + math.cos(math.pi / 4)))
    # the last update ran at progress 0: the optimizers hold the end values
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(1e-5, rel=1e-6)
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(2e-5, rel=1e-6)
    saved = yaml.load((run / "Pendulum-v1" / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert dict(saved)["learning_rate"] == "cos_1e-3_1e-5"


def test_checkpoints_carry_the_replay_buffer_and_resume_continues(tmp_path: Path) -> None:
    import rl_zoo3

    first = tiny_train(tmp_path, "edsac", HIGHWAY, n=300, extra=("--save-freq", "100", "--run-key", "k1", "--run-tag", "t1"))
    assert (zoo.read_run_record(first) or {})["run_key"] == "k1"
    assert zoo.latest_checkpoint(first)[2] == 300
    for steps in (100, 200, 300):
        assert (first / f"rl_model_{steps}_steps.zip").is_file()
        assert (first / f"rl_model_replay_buffer_{steps}_steps.pkl").is_file()
    # as if the run had been killed while saving its last checkpoint: SB3 writes the zip first, then the buffer
    (first / "rl_model_replay_buffer_300_steps.pkl").unlink()
    assert zoo.latest_checkpoint(first)[1:] == (first / "rl_model_replay_buffer_200_steps.pkl", 200)
    resumed = tiny_train(tmp_path, "edsac", HIGHWAY, n=400, extra=("--save-freq", "100", "--resume", str(first)))
    assert resumed != first
    record = json.loads((resumed / zoo.RUN_RECORD).read_text())
    assert record["status"] == "done" and record["resumed_from"] == str(first / "rl_model_200_steps.zip")
    assert record["run_key"] is None and record["tag"] == ""  # nothing of the first call leaks into the second
    model: Any = rl_zoo3.ALGOS["edsac"].load(resumed / f"{env_name(HIGHWAY)}.zip", device="cpu")
    assert model.num_timesteps == 400  # continued from 200 to the -n total, not 200 + 400
    assert (resumed / "rl_model_400_steps.zip").is_file() and not (resumed / "rl_model_200_steps.zip").exists()
    # the zoo's evaluations.npz of the new folder is the whole curve: the first run's evaluation at 150 (its 300 lies
    # after the resumed checkpoint), then the resumed run's own at 400
    with np.load(first / "evaluations.npz") as source, np.load(resumed / "evaluations.npz") as curve:
        assert curve["timesteps"].tolist() == [150, 400]
        np.testing.assert_array_equal(curve["results"][0], source["results"][0])
    # the schedules continued too: the last update ran at progress 0 (end of the cosine), as in an uninterrupted run
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(model.lr_schedules["actor"](0.0))
    with pytest.raises(FileNotFoundError, match="no rl_model"):
        zoo.latest_checkpoint(tmp_path)


def test_a_run_killed_while_saving_a_buffer_leaves_no_truncated_buffer_under_a_checkpoint_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import gymnasium as gym
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.save_util import load_from_pkl

    from sb3_edsac.harness.zoo.experiment import TrainRun, adapt_zoo_callbacks

    model = SAC("MlpPolicy", gym.make("Pendulum-v1"), learning_starts=1000, buffer_size=500, seed=0, device="cpu")
    callbacks: list[Any] = [CheckpointCallback(50, str(tmp_path), name_prefix="rl_model", save_replay_buffer=True)]
    adapt_zoo_callbacks(callbacks, TrainRun())  # as the zoo's checkpoint callback is adapted in every training run
    save = model.save_replay_buffer
    calls = []

    def dies_while_writing(path: Any) -> None:
        """The first save completes; the second writes half a buffer, then the process 'dies'."""
        calls.append(Path(path))
        if len(calls) == 1:
            return save(path)
        Path(path).write_bytes(b"half a pickle")
        raise RuntimeError("killed")

    monkeypatch.setattr(model, "save_replay_buffer", dies_while_writing)
    with pytest.raises(RuntimeError, match="killed"):
        model.learn(100, callback=callbacks)
    assert (tmp_path / "rl_model_100_steps.zip").is_file()  # SB3 wrote the model before the buffer
    assert not replay_buffer_path(tmp_path, 100).exists() and not list(tmp_path.glob("*.partial"))
    # so --resume picks the last complete checkpoint, whose buffer loads (SB3 calls the callbacks of step N before it
    # stores that step's transition: a checkpoint at N holds N - 1)
    checkpoint, buffer_file, steps = zoo.latest_checkpoint(tmp_path)
    assert (checkpoint.name, buffer_file, steps) == ("rl_model_50_steps.zip", replay_buffer_path(tmp_path, 50), 50)
    assert buffer_file is not None and load_from_pkl(buffer_file).pos == 49


def test_training_through_the_shield_logs_the_env_returns_and_stores_the_penalised_rewards(tmp_path: Path) -> None:
    """rl_zoo3's ``env_wrapper`` puts :class:`~edsac_envs.shielded_env.ShieldedEnv` outside the ``Monitor``: the
    monitor's episode returns are the env's (paper units), the replay buffer's rewards are the learner's, the env's
    less 1000 per step the shield steered back, times ``reward_scale`` (random steering before ``learning_starts``
    needs the shield)."""
    from stable_baselines3.common.save_util import load_from_pkl

    wrapper = "env_wrapper:{'edsac_envs.shielded_env.ShieldedEnv': {'penalties': {'steer': 1000.0}}}"
    run = tiny_train(tmp_path, "edsac", HIGHWAY, n=300, extra=(wrapper, "--save-freq", "300"))
    assert "ShieldedEnv" in (run / env_name(HIGHWAY) / "config.yml").read_text()
    episodes = [line.split(",") for line in (run / "0.monitor.csv").read_text().splitlines()[2:]]
    buffer = load_from_pkl(run / "rl_model_replay_buffer_300_steps.pkl")
    rewards = buffer.rewards[: buffer.pos, 0].astype(np.float64) / 0.01  # reward_scale of zoo_configs/edsac.yml
    start, charged = 0, 0.0
    for ret, length, _ in episodes:
        stored = float(rewards[start : start + int(length)].sum())
        start += int(length)
        steered = (float(ret) - stored) / 1000.0
        assert steered == pytest.approx(round(steered), abs=1e-3) and round(steered) >= 0
        charged += steered
    assert charged >= 1


def test_carried_zoo_evaluations_stop_at_the_checkpoint_and_refuse_another_episode_count(tmp_path: Path) -> None:
    import gymnasium as gym
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    source = tmp_path / "source"
    source.mkdir()
    steps, results = np.array([100, 200, 300]), np.arange(6.0).reshape(3, 2)
    np.savez(source / zoo.ZOO_EVALUATIONS, timesteps=steps, results=results, ep_lengths=np.full((3, 2), 5))

    def callback(episodes: int, name: str) -> EvalCallback:
        """:return: an evaluation callback of ``episodes`` episodes logging to ``tmp_path/name``"""
        return EvalCallback(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), n_eval_episodes=episodes, log_path=tmp_path / name)

    same = callback(2, "same")
    assert zoo.carry_zoo_evaluations(same, source, up_to_steps=250) == 2
    assert same.evaluations_timesteps == [100, 200] and same.evaluations_results == [[0.0, 1.0], [2.0, 3.0]]
    with np.load(tmp_path / "same" / zoo.ZOO_EVALUATIONS) as written:  # on disk before the first new evaluation
        assert written["timesteps"].tolist() == [100, 200] and written["ep_lengths"].tolist() == [[5, 5], [5, 5]]
    other = callback(3, "other")  # 3 episodes per row cannot join rows of 2 in one array
    with pytest.warns(UserWarning, match="2 episodes per evaluation, this run evaluates 3"):
        assert zoo.carry_zoo_evaluations(other, source, up_to_steps=300) == 0
    assert other.evaluations_timesteps == [] and not (tmp_path / "other").exists()


def test_sigterm_as_interrupt_raises_keyboard_interrupt_in_its_block_and_restores_the_handler() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt, match="SIGTERM"), sigterm_as_interrupt():
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(10**7):  # the handler runs between two bytecodes of this thread, long before this loop ends
            pass
    assert signal.getsignal(signal.SIGTERM) is before  # a later SIGTERM of the process is not turned into Ctrl-C


def test_a_sigterm_stops_training_with_a_checkpoint_where_it_stopped_and_resume_continues_from_it(tmp_path: Path) -> None:
    import rl_zoo3
    from stable_baselines3.common.save_util import load_from_pkl

    # No periodic checkpoint before the budget (100k): the only checkpoint can be the one the stop writes.
    argv = tiny_argv(tmp_path, "edsac", HIGHWAY, n=100_000, extra=("--fixed-seed-eval", "200", "--save-freq", "100000"))
    child = subprocess.Popen(
        [sys.executable, "-m", "sb3_edsac", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    assert child.stdout is not None
    seen = []
    for line in child.stdout:  # training is under way once the first fixed-seed evaluation reports
        seen.append(line)
        if "] 200 steps  eval return" in line:
            break
    child.send_signal(signal.SIGTERM)
    rest, _ = child.communicate()
    assert child.returncode == 0, "".join(seen) + rest
    run = run_dirs(tmp_path, "edsac", HIGHWAY)[-1]
    record = json.loads((run / zoo.RUN_RECORD).read_text())
    assert record["status"] == "interrupted"
    stopped = record["num_timesteps"]
    assert 200 <= stopped < 100_000
    checkpoint, buffer_file, steps = zoo.latest_checkpoint(run)
    assert steps == stopped and checkpoint == run / f"rl_model_{stopped}_steps.zip" and buffer_file is not None
    assert not list(run.glob("*.partial"))
    model: Any = rl_zoo3.ALGOS["edsac"].load(checkpoint, device="cpu")
    assert model.num_timesteps == stopped
    buffer = load_from_pkl(buffer_file)  # every transition up to the stop, one per env step
    assert buffer.pos == stopped % buffer.buffer_size and buffer.full == (stopped >= buffer.buffer_size)
    resumed = tiny_train(tmp_path, "edsac", HIGHWAY, n=stopped + 100, extra=("--save-freq", "100000", "--resume", str(run)))
    record = json.loads((resumed / zoo.RUN_RECORD).read_text())
    assert record["status"] == "done" and record["resumed_from"] == str(checkpoint)
    assert rl_zoo3.ALGOS["edsac"].load(resumed / f"{env_name(HIGHWAY)}.zip", device="cpu").num_timesteps == stopped + 100


def test_keep_buffers_prunes_the_oldest_buffers_of_its_own_run_only(tmp_path: Path) -> None:
    first = tiny_train(tmp_path, "edsac", HIGHWAY, n=300, extra=("--save-freq", "100", "--keep-buffers", "2"))
    assert [k for k, _ in run_checkpoints(first)] == [100, 200, 300]  # every model checkpoint stays
    assert sorted(p.name for p in first.glob("*.pkl")) == [
        "rl_model_replay_buffer_200_steps.pkl",
        "rl_model_replay_buffer_300_steps.pkl",
    ]
    assert zoo.latest_checkpoint(first)[1] == first / "rl_model_replay_buffer_300_steps.pkl"  # still resumable
    resumed = tiny_train(
        tmp_path, "edsac", HIGHWAY, n=400, extra=("--save-freq", "100", "--keep-buffers", "1", "--resume", str(first))
    )
    assert [p.name for p in resumed.glob("*.pkl")] == ["rl_model_replay_buffer_400_steps.pkl"]
    assert len(list(first.glob("*.pkl"))) == 2  # the resumed run's source folder is not pruned
    with pytest.raises(SystemExit, match=r"--keep-buffers '0'"):
        tiny_train(tmp_path, "edsac", HIGHWAY, n=100, extra=("--keep-buffers", "0"))


def test_prune_replay_buffers_orders_by_env_steps_not_by_name(tmp_path: Path) -> None:
    for steps in (80_000, 90_000, 100_000, 110_000):
        replay_buffer_path(tmp_path, steps).write_bytes(b"")
    (tmp_path / "rl_model_100000_steps.zip").write_bytes(b"")
    deleted = prune_replay_buffers(tmp_path, keep=2)
    # by name "100000" < "80000" < "90000": a name sort would delete the two newest
    assert deleted == [replay_buffer_path(tmp_path, 80_000), replay_buffer_path(tmp_path, 90_000)]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "rl_model_100000_steps.zip",
        "rl_model_replay_buffer_100000_steps.pkl",
        "rl_model_replay_buffer_110000_steps.pkl",
    ]
    with pytest.raises(ValueError, match="keep=0"):
        prune_replay_buffers(tmp_path, keep=0)


def test_resume_sets_a_new_knob_on_the_model_and_refuses_a_key_the_algorithm_does_not_take(tmp_path: Path) -> None:
    import rl_zoo3

    first = tiny_train(tmp_path, "edsac", HIGHWAY, n=200, extra=("--save-freq", "200"))
    resumed = tiny_train(tmp_path, "edsac", HIGHWAY, n=300, extra=("risk_coef:1.5", "--resume", str(first)))
    model: Any = rl_zoo3.ALGOS["edsac"].load(resumed / f"{env_name(HIGHWAY)}.zip", device="cpu")
    assert model.risk_coef == 1.5  # SB3's load set it and the resumed run saved it
    with pytest.raises(SystemExit, match="risk_cof"):
        tiny_train(tmp_path, "edsac", HIGHWAY, n=300, extra=("risk_cof:1.5", "--resume", str(first)))


def test_resume_with_a_larger_buffer_size_keeps_every_transition_and_the_curve(tmp_path: Path) -> None:
    from stable_baselines3.common.save_util import load_from_pkl

    from sb3_edsac.harness.evaluation.fixed_seed import read_evaluations

    every = ("--save-freq", "300", "--fixed-seed-eval", "300")
    first = tiny_train(tmp_path, "edsac", HIGHWAY, n=300, extra=("buffer_size:301", *every))
    resumed = tiny_train(tmp_path, "edsac", HIGHWAY, n=600, extra=("buffer_size:601", *every, "--resume", str(first)))
    # the resumed folder's curve starts with the first run's evaluation, then its own
    carried, own = read_evaluations(resumed)
    assert carried == read_evaluations(first)[0] and (carried["steps"], own["steps"]) == (300, 600)
    before = load_from_pkl(first / "rl_model_replay_buffer_300_steps.pkl")
    after = load_from_pkl(resumed / "rl_model_replay_buffer_600_steps.pkl")
    # the old 301-transition buffer would have wrapped at step 301 and overwritten the first run's transitions.
    # SB3 runs the checkpoint callback before it stores the step's transition: a checkpoint at step N holds N - 1.
    assert after.buffer_size == 601 and not after.full and (before.pos, after.pos) == (299, 299 + 299)
    for key, stored in before.observations.items():
        np.testing.assert_array_equal(after.observations[key][: before.pos], stored[: before.pos], err_msg=key)
    np.testing.assert_array_equal(after.rewards[: before.pos], before.rewards[: before.pos])
    assert np.any(after.observations["ego"][before.pos : after.pos] != 0)  # the resumed steps were appended after them


def test_a_dotted_hyperparams_key_changes_one_policy_option_and_keeps_the_others(tmp_path: Path) -> None:
    """``policy_kwargs.critic_layer_norm:True`` after the tiny nets' ``policy_kwargs``: the LayerNorm critics with the
    16-unit layers kept (a replacing override would drop them to the default sizes), and ``config.yml`` says so."""
    import rl_zoo3

    run = tiny_train(tmp_path, "edsac", HIGHWAY, n=200, extra=("policy_kwargs.critic_layer_norm:True",))
    model: Any = rl_zoo3.ALGOS["edsac"].load(run / f"{env_name(HIGHWAY)}.zip", device="cpu")
    critic = model.policy.critic
    assert critic.layer_norm and critic.net_arch == [16]
    saved = yaml.load((run / env_name(HIGHWAY) / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    # the tiny nets came as a dict (``-params policy_kwargs:dict(...)``), so the merge is a dict too
    assert dict(saved)["policy_kwargs"] == {
        "net_arch": [16],
        "features_extractor_kwargs": {"net_arch": [16]},
        "critic_layer_norm": True,
    }
    with pytest.raises(SystemExit, match=r"policy_kwargs\.\.x"):
        tiny_train(tmp_path, "edsac", HIGHWAY, n=200, extra=("policy_kwargs..x:1",))


def test_malformed_schedule_names_the_key(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="actor_learning_rate"):
        tiny_train(tmp_path, "dsac", "Pendulum-v1", n=200, extra=("actor_learning_rate:'cos_1e-3'",))
    record = json.loads((run_dirs(tmp_path, "dsac", "Pendulum-v1")[-1] / zoo.RUN_RECORD).read_text())
    assert record["status"] == "failed" and "actor_learning_rate" in record["error"]


def test_preprocess_schedules_keeps_zoo_semantics() -> None:
    zoo.register()
    out = zoo.preprocess_schedules({"learning_rate": "lin_0.5", "clip_range": 0.2, "critic_learning_rate": 1e-4})
    assert out["learning_rate"](0.5) == pytest.approx(0.25) and out["learning_rate"](0.0) == 0.0
    assert out["clip_range"](0.3) == 0.2 and out["critic_learning_rate"](0.1) == pytest.approx(1e-4)


def test_optimize_edsac_with_journal_storage(tmp_path: Path) -> None:
    import optuna
    from optuna.storages.journal import JournalFileBackend

    storage = tmp_path / "study.log"
    argv = [
        "train",
        "--algo",
        "edsac",
        "--env",
        HIGHWAY,
        "-n",
        "200",
        "-f",
        str(tmp_path),
        "-optimize",
        "--n-trials",
        "1",
        "--n-evaluations",
        "1",
        "--eval-episodes",
        "1",
        "--storage",
        str(storage),
        "--study-name",
        "t",
        "--sampler",
        "random",
        "--pruner",
        "none",
        "--device",
        "cpu",
        "-params",
        "learning_starts:50",
        f"policy_kwargs:{SMALL}",
    ]
    assert cli.main(argv) == 0
    study = optuna.load_study(study_name="t", storage=optuna.storages.JournalStorage(JournalFileBackend(str(storage))))
    trial = study.trials[0]
    assert trial.state == optuna.trial.TrialState.COMPLETE
    assert {"critic_lr", "actor_lr", "alpha_lr", "policy_delay", "tau"} <= set(trial.params)
    converted = zoo.convert_dsac_params(trial.params)
    assert converted["critic_learning_rate"].startswith("cos_") and converted["batch_size"] in (64, 128, 256, 512)


def test_reserved_run_folders_are_unique(tmp_path: Path) -> None:
    zoo.register()
    got: list[str] = []
    barrier = threading.Barrier(8)

    def reserve() -> None:
        """Reserve one folder once all threads are ready."""
        barrier.wait()
        got.append(zoo.reserve_run_dir(str(tmp_path / "edsac"), "edsac-Highway-v0"))

    threads = [threading.Thread(target=reserve) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(Path(p).name for p in got) == sorted(f"edsac-Highway-v0_{i}" for i in range(1, 9))


def test_configs_are_found_from_any_working_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(zoo.configs.CONFIGS_ENV_VAR, raising=False)
    monkeypatch.chdir(tmp_path)  # no ./zoo_configs here: the folder beside the package source must be found
    assert zoo.zoo_configs_dir() == REPO / "zoo_configs"
    assert zoo.find_config("edsac") == REPO / "zoo_configs" / "edsac.yml" and zoo.find_config("ppo") is None
    (tmp_path / "ppo.yml").write_text("{}\n")
    monkeypatch.setenv(zoo.configs.CONFIGS_ENV_VAR, str(tmp_path))
    assert zoo.find_config("ppo") == tmp_path / "ppo.yml" and zoo.find_config("edsac") is None


def test_prepare_argv() -> None:
    args = zoo.prepare_argv("train", ["--algo", "edsac", "--env", SUMO])
    assert args[args.index("--gym-packages") + 1] == "edsac_envs"
    assert args[args.index("--conf-file") + 1] == str(REPO / "zoo_configs" / "edsac.yml")
    assert args[args.index("--vec-env") + 1] == "subproc"  # libsumo: one simulation per process
    assert args[args.index("--eval-freq") + 1] == "20000" and args[args.index("--eval-episodes") + 1] == "5"
    assert args[args.index("--save-freq") + 1] == str(zoo.DEFAULT_SAVE_FREQ)  # long runs checkpoint by default
    mine = zoo.prepare_argv(
        "train", ["--algo", "sac", "--env", "Pendulum-v1", "--conf-file", "x.yml", "--gym-packages", "foo"]
    )
    assert mine.count("--conf-file") == 1 and "--eval-freq" not in mine
    assert mine[mine.index("--gym-packages") + 1 : mine.index("--gym-packages") + 3] == ["edsac_envs", "foo"]
    assert "--conf-file" not in zoo.prepare_argv("train", ["--algo", "ppo", "--env", "Pendulum-v1"])


def test_yaml_configs() -> None:
    import rl_zoo3.exp_manager

    files = sorted((REPO / "zoo_configs").glob("*.yml"))
    assert {f.stem for f in files} >= {"edsac", "edsac_m6", "dsac", "esac", "etd3", "eddpg", "sac", "tqc"}
    number = r"^[-+]?[0-9.]+(e[-+]?[0-9]+)?$"
    for path in files:
        entries = yaml.safe_load(path.read_text())
        assert {HIGHWAY, SUMO} <= set(entries), path.name
        for env, hp in entries.items():
            assert "n_timesteps" in hp and "policy" in hp, f"{path.name}:{env}"
            for key, value in hp.items():
                # YAML 1.1 reads 1e-3 as a string: every number must have been written so that it parses as one
                assert not (isinstance(value, str) and re.match(number, value)), f"{path.name}:{env}:{key}"
            if isinstance(hp.get("policy_kwargs"), str):
                kwargs = eval(hp["policy_kwargs"], vars(rl_zoo3.exp_manager))  # as the zoo does
                assert isinstance(kwargs, dict)
                # The YAML strings write the paper's 5 x 128 nets out; they must equal the one constant.
                for nets in (kwargs, kwargs.get("features_extractor_kwargs", {})):
                    assert nets.get("net_arch", list(PAPER_NET_ARCH)) == list(PAPER_NET_ARCH), f"{path.name}:{env}"
    edsac = yaml.safe_load((REPO / "zoo_configs" / "edsac.yml").read_text())[HIGHWAY]
    # Table II
    assert (edsac["batch_size"], edsac["gamma"], edsac["tau"], edsac["policy_delay"], edsac["target_entropy"]) == (
        256,
        0.99,
        0.001,
        2,
        -2.0,
    )
    assert (
        edsac["critic_learning_rate"],
        edsac["encoder_learning_rate"],
        edsac["actor_learning_rate"],
        edsac["ent_coef_learning_rate"],
    ) == ("cos_8e-5_4e-5", "cos_8e-5_4e-5", "cos_5e-5_4e-5", "cos_1e-4_4e-5")
    assert isinstance(edsac["n_timesteps"], float)
    m6 = yaml.safe_load((REPO / "zoo_configs" / "edsac_m6.yml").read_text())[HIGHWAY]
    assert "nearest_k=6" in m6["policy_kwargs"] and "nearest_k" not in edsac["policy_kwargs"]


def test_cli_dispatch_errors(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    assert cli.main(["bogus"]) == 2
    assert "unknown command 'bogus'" in capsys.readouterr().err
    assert cli.main([]) == 2
    monkeypatch.setitem(cli.COMMANDS, "evaluate", ("sb3_edsac.no_such_module:main", "x"))
    assert cli.main(["evaluate"]) == 2
    assert "sb3_edsac.no_such_module is not available" in capsys.readouterr().err
    out = subprocess.run([sys.executable, "-m", "sb3_edsac", "--help"], capture_output=True, text=True, check=True)
    assert all(c in out.stdout for c in ("train", "enjoy", "plot", "grid", "evaluate", "export"))


def _warmup_run(root: Path, seed: int, *options: str) -> tuple[Path, float, float]:
    """A 540-step run whose first 500 steps the warm-up driver drives (``options``: more train options), its first
    training episode's return and length."""
    extra = ("warmup_steps:500", "learning_starts:540", "--warmup-driver", "idm", *options, "--save-freq", "100000")
    run = tiny_train(root, "edsac", HIGHWAY, seed=seed, n=540, extra=extra)
    ret, length = (float(x) for x in (run / "0.monitor.csv").read_text().splitlines()[2].split(",")[:2])
    return run, ret, length


def test_warmup_driver_drives_the_first_episode_as_the_idm_driver(tmp_path: Path) -> None:
    """The first training episode (reset seed = the run's seed) is the IDM + MOBIL driver's on that seed, to the digit."""
    seed = 3
    run, ret, length = _warmup_run(tmp_path, seed)
    from sb3_edsac.harness.evaluation.fixed_seed import evaluate_fixed_seeds

    driver = evaluate_fixed_seeds("idm", seeds=(seed,))
    assert driver["failures"] == [None] and driver["lengths"] == [500]
    assert length == 500 and ret == pytest.approx(driver["returns"][0], rel=1e-6)
    assert json.loads((run / zoo.RUN_RECORD).read_text())["warmup_driver"] == "idm"
    with pytest.raises(SystemExit, match="--warmup-driver 'sumo'"):
        cli.main(["train", "--algo", "edsac", "--env", HIGHWAY, "-n", "10", "--warmup-driver", "sumo"])


def test_driver_kwargs_reach_the_warmup_and_label_drivers(tmp_path: Path) -> None:
    """With ``--driver-kwargs`` the first training episode is the driver with those settings on that seed, to the
    digit, not the driver with the env's settings, and the run record keeps them (the label driver's settings:
    tests/test_driver_guidance.py)."""
    from sb3_edsac.harness.driver_options import IDMDriverSpec
    from sb3_edsac.harness.evaluation.fixed_seed import evaluate_fixed_seeds

    seed, settings = 3, {"lateral_gain": 0.3}
    run, ret, _ = _warmup_run(tmp_path, seed, "--driver-kwargs", json.dumps(settings))
    tuned = evaluate_fixed_seeds(IDMDriverSpec(settings), seeds=(seed,))["returns"][0]
    default = evaluate_fixed_seeds("idm", seeds=(seed,))["returns"][0]
    assert ret == pytest.approx(tuned, rel=1e-6) and ret != pytest.approx(default, rel=1e-6)
    assert json.loads((run / zoo.RUN_RECORD).read_text())["driver_kwargs"] == settings
    with pytest.raises(SystemExit, match="--driver-kwargs"):
        cli.main(["train", "--algo", "edsac", "--env", HIGHWAY, "-n", "10", "--driver-kwargs", "{}"])
    with pytest.raises(SystemExit, match="'b_safe'"):
        cli.main(
            [
                "train",
                "--algo",
                "edsac",
                "--env",
                HIGHWAY,
                "-n",
                "10",
                "--warmup-driver",
                "idm",
                "--driver-kwargs",
                '{"b_safe": 4}',
            ]
        )
