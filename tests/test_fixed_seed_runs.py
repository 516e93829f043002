"""Fixed-seed evaluation in zoo runs (``sb3-edsac train --fixed-seed-eval``), the reduced-budget configs, and
``sb3-edsac bundle`` (a run's final model + model card), through the real CLI, rl_zoo3 and highway env."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import edsac_envs  # noqa: F401  (registers the env ids)
import gymnasium as gym
import numpy as np
import pytest
import torch
from helpers import benchmark_script
from stable_baselines3.common.vec_env import DummyVecEnv
from test_zoo import HIGHWAY, env_name, run_dirs, tiny_train

from sb3_edsac import EDSAC
from sb3_edsac.harness import cli, zoo
from sb3_edsac.harness.analysis import load_fixed_seed_study
from sb3_edsac.harness.evaluation.fixed_seed import (
    EPISODE_STEPS,
    EVAL_SEEDS,
    EVALUATIONS_FILE,
    RUN_CONFIG_FILE,
    FixedSeedEvalCallback,
    carry_evaluations,
    evaluate_fixed_seeds,
    read_evaluations,
)
from sb3_edsac.harness.model_card import bundle_run, run_source

REPO = Path(__file__).resolve().parent.parent
REDUCED = REPO / "zoo_configs" / "reduced_budget"


def _learning_benchmark() -> Any:
    return benchmark_script("learning")


def test_zoo_run_records_fixed_seed_evaluations_and_bundles(tmp_path: Path) -> None:
    import rl_zoo3

    run = tiny_train(tmp_path, "edsac", HIGHWAY, n=300, extra=("--fixed-seed-eval", "150"))
    records = read_evaluations(run)
    assert [r["steps"] for r in records] == [150, 300]
    assert all(len(r["returns"]) == len(r["failures"]) == 5 for r in records)
    record = json.loads((run / zoo.RUN_RECORD).read_text())
    assert record["command"][:2] == ["sb3-edsac", "train"] and "--fixed-seed-eval" in record["command"]
    assert "--fixed-seed-eval" not in record["argv"]  # ours, not the zoo's
    # The last evaluation is the final model's: the saved zip replays it exactly (deterministic policy, fixed seeds).
    model: Any = rl_zoo3.ALGOS["edsac"].load(run / f"{env_name(HIGHWAY)}.zip", device="cpu")
    assert evaluate_fixed_seeds(model)["returns"] == records[-1]["returns"]

    table = load_fixed_seed_study(tmp_path)  # a zoo log root: <root>/<algo>/<run>/evaluations.jsonl
    assert set(table["algo"]) == {"edsac"} and set(table["seed"]) == {0} and list(table["step"]) == [150, 300]
    assert set(table["env"]) == {HIGHWAY}

    card = bundle_run(run, tmp_path / "ckpt")
    # the settings are the run's hyper-parameters (tiny_train's -params overrides included), not a config file's
    assert (card["settings"]["learning_starts"], card["settings"]["batch_size"]) == (100, 32)
    assert card["settings"]["n_steps"] == 5 and card["settings"]["reward_scale"] == 0.01
    assert "--fixed-seed-eval" in card["command"] and card["env_steps"] == 300 and card["seed"] == 0
    assert card["evaluation"]["returns"] == records[-1]["returns"]
    assert card["reference_idm"] == evaluate_fixed_seeds("idm")
    assert (tmp_path / "ckpt" / "evaluations.jsonl").read_text() == (run / "evaluations.jsonl").read_text()
    env = gym.make(HIGHWAY)
    learner = EDSAC("MultiInputPolicy", env, buffer_size=10, **card["settings"])  # the main job's from-scratch run
    assert learner.n_steps == 5
    env.close()


def test_a_guided_run_bundles_its_driver_and_the_main_job_retrains_with_it(tmp_path: Path) -> None:
    """A run with a warm-up and driver labels: the card keeps its list-valued settings and its driver with the
    driver's settings, and the main job's from-scratch run gets that driver (without it, ``learn`` refuses to start:
    the labels need a label policy)."""
    from sb3_edsac.harness.main_job import train_from_scratch

    tuned = {"lateral_gain": 0.3}
    extra = ("warmup_steps:150", "driver_bc_coef:1.0", "warmup_noise_std:[0.1,0.0]", "--fixed-seed-eval", "150")
    run = tiny_train(
        tmp_path, "edsac", HIGHWAY, n=300, extra=(*extra, "--warmup-driver", "idm", "--driver-kwargs", json.dumps(tuned))
    )
    card = bundle_run(run, tmp_path / "ckpt")
    assert card["settings"]["warmup_noise_std"] == [0.1, 0.0] and card["settings"]["driver_bc_coef"] == 1.0
    assert card["driver"] == {"name": "idm", "settings": tuned}
    assert '`idm` with {"lateral_gain": 0.3}' in (tmp_path / "ckpt" / "MODEL_CARD.md").read_text()
    # no wall-clock cap (the main job's time limit would make the step count depend on the machine's speed)
    budget = {"train_steps": 200, "train_minutes": math.inf, "eval_every": 200, "learning_starts": 100, "batch_size": 16}
    budget.update(net=[16, 16], eval_seeds=EVAL_SEEDS[:1])
    (tmp_path / "scratch").mkdir()
    model, record = train_from_scratch(tmp_path / "scratch", card, budget, seed=0)
    assert record["timesteps"] == 200
    assert model.label_policy.params["lateral_gain"] == model.warmup_policy.params["lateral_gain"] == 0.3
    assert np.isfinite(model.replay_buffer.driver_actions[:200, 0]).all()
    plain = bundle_run(
        tiny_train(tmp_path / "plain", "edsac", HIGHWAY, n=300, extra=("--fixed-seed-eval", "150")), tmp_path / "p"
    )
    assert plain["driver"] is None and "rule driver of the warm-up" not in (tmp_path / "p" / "MODEL_CARD.md").read_text()


def test_bundle_a_checkpoint_of_a_run_instead_of_its_final_model(tmp_path: Path) -> None:
    """The card is the checkpoint's: its step count, its curve cut at it, its own rerun evaluation, its file name."""
    import rl_zoo3

    run = tiny_train(tmp_path, "edsac", HIGHWAY, n=300, extra=("--fixed-seed-eval", "150", "--save-freq", "150"))
    records = read_evaluations(run)
    card = bundle_run(run, tmp_path / "ckpt", checkpoint="rl_model_150_steps.zip")
    assert card["env_steps"] == 150 and card["checkpoint"] == "rl_model_150_steps.zip"
    assert read_evaluations(tmp_path / "ckpt") == records[:1]  # the 300-step record scored weights it does not have
    checkpoint: Any = rl_zoo3.ALGOS["edsac"].load(run / "rl_model_150_steps.zip", device="cpu")
    assert card["evaluation"] == {
        "seeds": list(EVAL_SEEDS),
        "episode_steps": EPISODE_STEPS,
        **evaluate_fixed_seeds(checkpoint),
    }
    assert "`rl_model_150_steps.zip` (not its final model" in (tmp_path / "ckpt" / "MODEL_CARD.md").read_text()
    final = bundle_run(run, tmp_path / "final")
    assert final["checkpoint"] is None and final["env_steps"] == 300
    with pytest.raises(FileNotFoundError, match=r"--checkpoint rl_model_9_steps.zip: .*rl_model_150_steps.zip"):
        bundle_run(run, tmp_path / "bad", checkpoint="rl_model_9_steps.zip")
    with pytest.raises(FileNotFoundError, match=r"--checkpoint best_model\.zip"):
        bundle_run(run, tmp_path / "bad", checkpoint="best_model.zip")  # the zoo's pick is not a checkpoint


def test_carried_evaluations_stop_at_the_resumed_checkpoint(tmp_path: Path) -> None:
    source, target = tmp_path / "first", tmp_path / "resumed"
    source.mkdir()
    records = [{"steps": n, "wall_s": float(n)} for n in (5, 10, 15)]
    (source / EVALUATIONS_FILE).write_text("".join(json.dumps(r) + "\n" for r in records))
    # the record at 15 scored weights the checkpoint at 10 does not have: it stays behind
    assert carry_evaluations(source, target, 10) == 2
    assert read_evaluations(target) == records[:2]
    with pytest.raises(FileExistsError, match="already has evaluation records"):
        carry_evaluations(source, target, 15)  # would interleave two curves


def test_fixed_seed_eval_needs_a_positive_period(tmp_path: Path) -> None:
    for bad in ("0", "-5", "5k"):
        with pytest.raises(SystemExit, match="--fixed-seed-eval"):
            cli.main(["train", "--algo", "edsac", "--env", HIGHWAY, "-n", "10", "-f", str(tmp_path), "--fixed-seed-eval", bad])
    assert not run_dirs(tmp_path, "edsac", HIGHWAY)  # refused before any run folder exists


def test_callback_evaluates_at_each_period_with_several_envs(tmp_path: Path) -> None:
    """Two envs move the step counter by 2: evaluations at the first count at or past each multiple of 3, none skipped."""
    env = DummyVecEnv([lambda: gym.make(HIGHWAY)] * 2)
    small = dict(net_arch=[8], features_extractor_kwargs=dict(net_arch=[8]))
    model = EDSAC("MultiInputPolicy", env, policy_kwargs=small, learning_starts=100, buffer_size=100, seed=0)
    callback = FixedSeedEvalCallback(tmp_path, every=3, total=10, seeds=(1000,), verbose=0, save_model=False)
    model.learn(10, callback=callback)
    assert [r["steps"] for r in read_evaluations(tmp_path)] == [4, 6, 10]
    assert not (tmp_path / "model.zip").exists()
    with pytest.raises(ValueError, match="every"):
        FixedSeedEvalCallback(tmp_path, every=0, total=10)
    env.close()


@pytest.mark.parametrize("algo", ["edsac", "edsac_m6", "dsac", "esac", "etd3", "eddpg"])
def test_reduced_budget_configs_build_the_learning_benchmarks_models(tmp_path: Path, algo: str) -> None:
    """``zoo_configs/reduced_budget/<algo>.yml`` through the zoo and ``benchmarks/learning.py run --n-steps 5`` build the
    same learner: same hyper-parameters, rates, exploration noise, networks and encoder settings (the yaml must not
    drift from the benchmark whose numbers it quotes)."""
    import rl_zoo3

    argv = ["train", "--algo", algo, "--env", HIGHWAY, "--conf-file", str(REDUCED / f"{algo}.yml"), "-n", "4"]
    assert cli.main([*argv, "--seed", "0", "-f", str(tmp_path), "--eval-freq", "0", "--device", "cpu"]) == 0
    run = run_dirs(tmp_path, algo, HIGHWAY)[-1]
    zoo_model: Any = rl_zoo3.ALGOS[algo].load(run / f"{env_name(HIGHWAY)}.zip", device="cpu")
    learning = _learning_benchmark()
    args = learning.build_parser().parse_args(["run", "--out", str(tmp_path / "lb"), "--algo", algo, "--n-steps", "5"])
    env = gym.make(HIGHWAY)
    bench = learning.make_model(args, env)
    keys = ("reward_scale", "n_steps", "variant", "learning_starts", "batch_size", "gradient_steps", "gamma", "tau")
    for key in (*keys, "policy_delay", "target_entropy", "ent_coef"):
        assert getattr(zoo_model, key, None) == getattr(bench, key, None), key
    assert zoo_model.train_freq.frequency == bench.train_freq.frequency
    assert zoo_model.lr_schedule(0.5) == pytest.approx(bench.lr_schedule(0.5))
    for name in getattr(bench, "lr_schedules", {}):
        assert zoo_model.lr_schedules[name](0.5) == pytest.approx(bench.lr_schedules[name](0.5)), name
    assert type(zoo_model.action_noise) is type(bench.action_noise)
    if bench.action_noise is not None:  # E-TD3 / E-DDPG: Gaussian noise of the same std
        assert list(zoo_model.action_noise._sigma) == list(bench.action_noise._sigma)
    assert repr(zoo_model.policy) == repr(bench.policy)
    assert {k: v.shape for k, v in zoo_model.policy.state_dict().items()} == {
        k: v.shape for k, v in bench.policy.state_dict().items()
    }
    zoo_enc, bench_enc = zoo_model.policy.critic.features_extractor, bench.policy.critic.features_extractor
    for attr in ("nearest_k", "distance_scale", "k"):
        assert getattr(zoo_enc, attr, None) == getattr(bench_enc, attr, None), attr
    for (name, a), (_, b) in zip(zoo_enc.named_buffers(), bench_enc.named_buffers(), strict=True):
        assert torch.equal(a, b), name
    env.close()


def test_run_source_refuses_folders_without_a_learning_curve(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"evaluations\.jsonl"):
        run_source(tmp_path)
    (tmp_path / "evaluations.jsonl").write_text('{"steps": 1, "returns": [0.0]}\n')
    with pytest.raises(FileNotFoundError, match="neither"):
        run_source(tmp_path)


def test_learning_benchmark_knobs_reach_the_learner(tmp_path: Path) -> None:
    """``--lr`` schedule strings reach every optimizer, ``--target-entropy`` the alpha loss, ``--gamma`` the targets,
    ``--warmup-steps`` / ``--warmup-noise-std`` / ``--warmup-handover`` the warm-up (E-DSAC and the presets); what a
    learner lacks is refused with the flag's name."""
    learning = _learning_benchmark()
    parse = learning.build_parser().parse_args
    env = gym.make(HIGHWAY)
    args = parse(["run", "--out", str(tmp_path), "--lr", "cos_3e-4_3e-5", "--target-entropy", "-1", "--gamma", "0.995"])
    model = learning.make_model(args, env)
    assert (
        model.target_entropy == -1.0
        and model.gamma == 0.995
        and (model.warmup_steps, model.warmup_noise_std, model.warmup_handover) == (0, 0.0, 0)
    )
    for algo in ("edsac", "esac"):
        warm_args = ["run", "--out", str(tmp_path), "--algo", algo, "--warmup-steps", "300", "--warmup-noise-std", "0.3"]
        warm = learning.make_model(parse([*warm_args, "--warmup-handover", "50"]), env)
        assert (warm.warmup_steps, warm.warmup_noise_std, warm.warmup_handover) == (300, 0.3, 50), algo
    for name, schedule in model.lr_schedules.items():
        assert (schedule(1.0), schedule(0.0)) == pytest.approx((3e-4, 3e-5)), name
    with pytest.raises(ValueError, match="--lr"):
        learning.make_model(parse(["run", "--out", str(tmp_path), "--lr", "fast"]), env)
    with pytest.raises(SystemExit, match="--target-entropy"):
        learning.make_model(parse(["run", "--out", str(tmp_path), "--algo", "etd3", "--target-entropy", "0"]), env)
    with pytest.raises(SystemExit, match="--lr cos_3e-4_3e-5"):
        learning.make_model(parse(["run", "--out", str(tmp_path), "--algo", "esac", "--lr", "cos_3e-4_3e-5"]), env)
    env.close()


def test_learning_benchmark_training_episode_length_truncates_training_only(tmp_path: Path) -> None:
    """``--train-episode-steps`` sets where the training env truncates (the default is the evaluations' length), and a
    length below one step is refused with the flag's name."""
    learning = _learning_benchmark()
    parse = learning.build_parser().parse_args
    default = learning.training_env_config(parse(["run", "--out", str(tmp_path)]))
    assert default == {"max_episode_steps": learning.EPISODE_STEPS}
    env = gym.make(
        HIGHWAY, config=learning.training_env_config(parse(["run", "--out", str(tmp_path), "--train-episode-steps", "7"]))
    )
    env.reset(seed=0)
    ends = [env.step(np.zeros(2, dtype=np.float32))[2:4] for _ in range(7)]
    assert ends == [(False, False)] * 6 + [(False, True)]  # truncated at the 7th step, not terminated
    env.close()
    with pytest.raises(SystemExit, match="--train-episode-steps 0"):
        learning.training_env_config(parse(["run", "--out", str(tmp_path), "--train-episode-steps", "0"]))


def test_learning_benchmark_resume_keeps_the_record_it_continues(tmp_path: Path) -> None:
    """A ``--resume`` run record nests the one it continues (nothing of the first command is lost), a fresh run does not
    inherit an old record, and every record names its machine."""
    learning = _learning_benchmark()
    parse = learning.build_parser().parse_args
    seed_dir = tmp_path / "seed_0"
    seed_dir.mkdir()
    first = learning.run_config(parse(["run", "--out", str(tmp_path), "--steps", "200"]), seed_dir)
    (seed_dir / RUN_CONFIG_FILE).write_text(json.dumps(first))
    resumed_once = learning.run_config(parse(["run", "--out", str(tmp_path), "--steps", "300", "--resume"]), seed_dir)
    assert (resumed_once["steps"], resumed_once["resumed_from"]["steps"]) == (300, 200)
    assert "resumed_from" not in resumed_once["resumed_from"]
    (seed_dir / RUN_CONFIG_FILE).write_text(json.dumps(resumed_once))
    resumed_twice = learning.run_config(parse(["run", "--out", str(tmp_path), "--steps", "400", "--resume"]), seed_dir)
    chain = [resumed_twice["steps"], resumed_twice["resumed_from"]["steps"]]
    assert [*chain, resumed_twice["resumed_from"]["resumed_from"]["steps"]] == [400, 300, 200]
    fresh = learning.run_config(parse(["run", "--out", str(tmp_path), "--steps", "100"]), seed_dir)
    assert "resumed_from" not in fresh and fresh["machine"]["cpu"]


def _benchmark_study(
    root: Path, seed_returns: dict[int, list[float]], failing_seed: int | None = None, env_steps_per_update: int | None = None
) -> Path:
    """A learning-benchmark folder: reference.json and one evaluation of 2 episodes every 5k steps per seed (with an
    ``updates`` count of 5k / ``env_steps_per_update`` per evaluation where that is given)."""
    root.mkdir(parents=True)
    (root / "reference.json").write_text(
        json.dumps({"returns": [100.0, 100.0], "speed_kmh": [100.0, 100.0], "failures": [None, None]})
    )
    for seed, returns in seed_returns.items():
        (root / f"seed_{seed}").mkdir()
        lines = [
            json.dumps(
                {
                    "steps": 5000 * (i + 1),
                    "returns": [r, r],
                    "failures": ["collision" if seed == failing_seed else None, None],
                    "speed_kmh": [100.0, 100.0],
                    "wall_s": 60.0 * (i + 1),
                    **({"updates": 5000 * (i + 1) // env_steps_per_update} if env_steps_per_update else {}),
                }
            )
            for i, r in enumerate(returns)
        ]
        (root / f"seed_{seed}" / "evaluations.jsonl").write_text("\n".join(lines) + "\n")
    return root


def test_learning_benchmark_compare_at_the_same_seeds_and_budget(tmp_path: Path) -> None:
    """``compare --seeds --until``: a study extended to more steps and seeds is compared on the common ones only."""
    learning = _learning_benchmark()
    a = _benchmark_study(tmp_path / "a", {0: [1.0, 2.0, 3.0, 900.0], 1: [5.0, 6.0, 7.0, 900.0], 2: [0.0] * 4}, failing_seed=1)
    b = _benchmark_study(tmp_path / "b", {0: [10.0, 20.0, 30.0], 1: [50.0, 60.0, 70.0]})
    argv = ["compare", str(a), str(b), "--out", str(tmp_path / "c"), "--last", "2", "--seeds", "0", "1", "--until", "15000"]
    learning.main(argv)
    rows = [line.split(" | ") for line in (tmp_path / "c" / "comparison.md").read_text().splitlines()[2:]]
    assert rows[0][1] == "0, 1" and rows[0][2] == "5 +- 2"  # finals 3 and 7 at 15k (900 at 20k is cut)
    assert rows[0][3] == "4 +- 2 (2 / 6)" and rows[0][4] == "2/8"  # seed 1 fails one episode per evaluation
    assert rows[1][3] == "45 +- 20 (25 / 65)" and rows[1][4] == "0/8"


def test_learning_benchmark_compare_on_gradient_updates(tmp_path: Path) -> None:
    """``compare --axis updates``: studies with different env steps per update are cut at the same update count and
    their competence is told in updates (a bug that kept cutting by env steps would keep all of ``tf4``)."""
    learning = _learning_benchmark()
    # tf1: one update per env step; tf4: one per 4 env steps. Competent = no failure and a return >= 100.
    tf1 = _benchmark_study(tmp_path / "tf1", {0: [50.0, 150.0, 150.0]}, env_steps_per_update=1)
    tf4 = _benchmark_study(tmp_path / "tf4", {0: [10.0, 20.0, 30.0, 120.0, 900.0]}, env_steps_per_update=4)
    out = tmp_path / "c"
    learning.main(["compare", str(tf1), str(tf4), "--out", str(out), "--last", "1", "--axis", "updates", "--until", "5000"])
    rows = [line.split(" | ") for line in (out / "comparison.md").read_text().splitlines()[2:]]
    assert rows[0][0] == "| tf1 (to 5k gradient updates)" and rows[0][2] == "50 +- 0"  # one evaluation at 5k updates
    assert rows[1][0] == "| tf4 (to 5k gradient updates)" and rows[1][2] == "120 +- 0"  # four at 1.25k .. 5k updates
    assert rows[0][-1] == "- |" and rows[1][-1] == "5k |"  # competent after 5k updates (20k env steps)
    learning.main(["compare", str(tf1), str(tf4), "--out", str(out), "--last", "1"])  # the same studies on env steps
    rows = [line.split(" | ") for line in (out / "comparison.md").read_text().splitlines()[2:]]
    assert rows[0][-1] == "10k |" and rows[1][-1] == "20k |"
    old = _benchmark_study(tmp_path / "old", {0: [1.0]})  # records written before the update count was logged
    with pytest.raises(SystemExit, match=r"old.*no 'updates'"):
        learning.main(["compare", str(old), "--out", str(out), "--axis", "updates"])


def test_learning_benchmark_summary_tells_competence_in_steps_updates_and_minutes(tmp_path: Path) -> None:
    """``summarize``: a seed's competence row names the first evaluation with no failure at the driver's return, in env
    steps and updates (the cell's wall-minute part is not checked); a seed that never gets there (or always fails an
    episode) reads "not reached"."""
    learning = _learning_benchmark()
    study = _benchmark_study(
        tmp_path / "s", {0: [50.0, 150.0, 90.0], 1: [200.0, 200.0]}, failing_seed=1, env_steps_per_update=4
    )
    learning.main(["summarize", str(study)])
    rows = {r.split(" | ")[0]: r.split(" | ") for r in (study / "summary.md").read_text().splitlines()[3:]}
    assert rows["| 0"][3].startswith("10000 / 2500 / ") and rows["| 0"][2] == "5000"
    assert rows["| 1"][3] == "not reached" and rows["| 1"][2] == "not reached"
    assert (study / "learning_curves.png").stat().st_size > 0
