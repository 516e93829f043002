"""Deployable decision module: parity with model.predict (<= 1e-5) and an SB3-free runner in a subprocess."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import sysconfig
from collections.abc import Iterator
from pathlib import Path

import edsac_envs  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_edsac import DSAC, EDDPG, EDSAC, ESAC, ETD3, FixedPermutationExtractor, esc_policy_kwargs
from sb3_edsac.deploy import OBS_KEYS, DeployedPolicy, build_deployable, canonical_ranks, export_torchscript
from sb3_edsac.deploy import runner as deploy_runner
from sb3_edsac.encoders.sets import canonical_order
from sb3_edsac.harness.evaluation.loading import detect_algo
from sb3_edsac.harness.export import collect_observations, export_model, main, parity_check

RUNNER = Path(__file__).resolve().parents[1] / "sb3_edsac" / "deploy" / "runner.py"
SMALL = {"net_arch": [32, 32], "features_extractor_kwargs": {"net_arch": [32, 32]}}


@pytest.fixture(scope="module")
def env() -> Iterator[gym.Env]:
    e = gym.make("edsac/Highway-v0")
    yield e
    e.close()


@pytest.fixture(scope="module")
def observations() -> dict[str, np.ndarray]:
    obs = collect_observations(n=96, seed=3)
    # add edge cases: an empty set and a full set
    obs["mask"][0] = 0.0
    obs["vehicles"][0] = 0.0
    obs["mask"][1] = 1.0
    return obs


def _scramble(model: BaseAlgorithm, scale: float = 1.0, seed: int = 0) -> None:
    """Random, larger actor weights so that actions spread over the action range (not all near the centre).

    :param model: the model whose actor is overwritten in place
    :param scale: weight scale (times 1 / sqrt(fan-in))
    :param seed: seed of the weights
    """
    actor = model.policy.actor
    assert isinstance(actor, th.nn.Module)
    gen = th.Generator().manual_seed(seed)
    with th.no_grad():
        for p in actor.parameters():
            p.copy_(th.randn(p.shape, generator=gen) * scale / max(p.shape[-1], 1) ** 0.5)


def _check(model: BaseAlgorithm, observations: dict[str, np.ndarray], tmp_path: Path) -> dict[str, float]:
    """Export both formats, assert parity and a non-trivial batch, return the differences by format.

    :param model: the model to export
    :param observations: the parity batch
    :param tmp_path: output folder
    """
    report = export_model(model, tmp_path, observations=observations)
    assert report.ok, report.max_abs_diff
    assert 0.0 <= report.float32_noise < 1e-4  # the model's own float32 error, reported next to the parity
    actions, _ = model.predict(observations, deterministic=True)
    assert np.std(actions, axis=0).min() > 1e-3  # the check compares varied, non-trivial actions
    saved = json.loads((tmp_path / "policy.export.json").read_text())
    assert saved["ok"] and set(saved["max_abs_diff"]) == {"torchscript", "onnx"}
    return report.max_abs_diff


def _save_observations(path: Path, observations: dict[str, np.ndarray]) -> None:
    """The ``.npz`` the runner reads (``--obs``).

    :param path: the file to write
    :param observations: the batch
    """
    np.savez(path, vehicles=observations["vehicles"], mask=observations["mask"], ego=observations["ego"])


def test_canonical_ranks_match_the_training_sort() -> None:
    gen = th.Generator().manual_seed(0)
    rows = th.randint(-3, 4, (64, 10, 6), generator=gen).to(th.float32)  # small integers: many exact ties
    rows[:, 3] = rows[:, 5]  # duplicated rows
    real = th.rand((64, 10), generator=gen) > 0.3
    rows = th.where(real.unsqueeze(-1), rows, 0.0)
    order = canonical_order(rows, real, (0, 1))
    ranks = canonical_ranks(rows, real, (0, 1))
    sorted_by_rank = th.empty_like(order).scatter_(1, ranks, th.arange(10).expand(64, 10))
    assert th.equal(
        rows.gather(1, sorted_by_rank.unsqueeze(-1).expand(-1, -1, 6)), rows.gather(1, order.unsqueeze(-1).expand(-1, -1, 6))
    )


def test_parity_edsac_trained(env: gym.Env, observations: dict[str, np.ndarray], tmp_path: Path) -> None:
    model = EDSAC("MultiInputPolicy", env, learning_starts=32, batch_size=16, seed=0, policy_kwargs=SMALL)
    model.learn(64)
    _scramble(model)
    diff = _check(model, observations, tmp_path)
    assert max(diff.values()) <= 1e-5


def test_parity_edsac_nearest_k_and_max_pooling(env: gym.Env, observations: dict[str, np.ndarray], tmp_path: Path) -> None:
    kw = {"net_arch": [32], "features_extractor_kwargs": {"net_arch": [32], "nearest_k": 6, "pooling": "max"}}
    model = EDSAC("MultiInputPolicy", env, seed=1, policy_kwargs=kw)
    _scramble(model, seed=1)
    _check(model, observations, tmp_path)


def test_parity_sac_with_esc_extractor(env: gym.Env, observations: dict[str, np.ndarray], tmp_path: Path) -> None:
    model = SAC("MultiInputPolicy", env, seed=2, policy_kwargs=esc_policy_kwargs({"net_arch": [32]}, net_arch=[32]))
    _scramble(model, seed=2)
    _check(model, observations, tmp_path)


@pytest.mark.parametrize("kind", ["dsac_fixed_permutation", "etd3", "eddpg_mean"])
def test_parity_other_algorithms(kind: str, env: gym.Env, observations: dict[str, np.ndarray], tmp_path: Path) -> None:
    model: BaseAlgorithm
    if kind == "dsac_fixed_permutation":
        model = DSAC(
            "MultiInputPolicy",
            env,
            seed=3,
            policy_kwargs={"net_arch": [32], "features_extractor_class": FixedPermutationExtractor},
        )
    elif kind == "etd3":
        model = ETD3("MultiInputPolicy", env, seed=3, policy_kwargs=SMALL)
    else:
        model = EDDPG(
            "MultiInputPolicy",
            env,
            seed=3,
            policy_kwargs={**SMALL, "features_extractor_kwargs": {"net_arch": [32], "pooling": "mean"}},
        )
    _scramble(model, seed=3)
    _check(model, observations, tmp_path)


def test_parity_detects_a_wrong_module(env: gym.Env, observations: dict[str, np.ndarray]) -> None:
    model = EDSAC("MultiInputPolicy", env, seed=4, policy_kwargs=SMALL)
    _scramble(model, seed=4)
    module = build_deployable(model)
    assert parity_check(model, module, observations) <= 1e-5
    with th.no_grad():  # a rescaling bug of 0.01 must show up
        module.high.add_(0.01)
        module.low.sub_(0.01)
    assert parity_check(model, module, observations) > 1e-3


def test_parity_of_a_file_detects_a_stale_export(env: gym.Env, observations: dict[str, np.ndarray], tmp_path: Path) -> None:
    """A file is loaded with the runner's DeployedPolicy and compared: a file of other weights must fail the check."""
    model = EDSAC("MultiInputPolicy", env, seed=4, policy_kwargs=SMALL)
    _scramble(model, seed=4)
    path = export_torchscript(model, tmp_path / "policy.pt")
    assert parity_check(model, path, observations) <= 1e-5
    assert DeployedPolicy(path).meta["extractor"] == "ESCExtractor"
    _scramble(model, seed=40)  # the model moves on, the file does not
    assert parity_check(model, path, observations) > 1e-3


def test_runner_keys_are_the_module_inputs() -> None:
    """The runner repeats the input names (it must stand alone): they must stay those of the exported module."""
    assert deploy_runner.KEYS == OBS_KEYS


def test_importing_the_deploy_package_loads_no_harness_or_env() -> None:
    code = (
        "import sys, sb3_edsac.deploy; bad = [m for m in sys.modules if m.startswith(('sb3_edsac.harness', "
        "'edsac_envs'))]; assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_build_rejects_non_set_observations() -> None:
    model = SAC("MlpPolicy", "Pendulum-v1", seed=0, policy_kwargs={"net_arch": [8]})
    with pytest.raises(TypeError, match="Dict observation space"):
        build_deployable(model)


def test_runner_subprocess_without_stable_baselines3(
    env: gym.Env, observations: dict[str, np.ndarray], tmp_path: Path
) -> None:
    model = ETD3("MultiInputPolicy", env, seed=5, policy_kwargs=SMALL)
    _scramble(model, seed=5)
    assert export_model(model, tmp_path, observations=observations).ok
    _save_observations(tmp_path / "obs.npz", observations)
    expected, _ = model.predict(observations, deterministic=True)
    # Block SB3 (and this package) at import time: the runner must not need them.
    code = (
        "import sys, runpy\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('stable_baselines3', 'sb3_edsac', 'gymnasium'):\n"
        "            raise ImportError('blocked: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        f"sys.argv = ['deploy_runner.py'] + sys.argv[1:]\n"
        f"runpy.run_path({str(RUNNER)!r}, run_name='__main__')\n"
        "assert 'stable_baselines3' not in sys.modules\n"
    )
    for suffix in ("pt", "onnx"):
        out = tmp_path / f"actions_{suffix}.npz"
        proc = subprocess.run(
            [
                sys.executable,
                "-c",
                code,
                str(tmp_path / f"policy.{suffix}"),
                "--obs",
                str(tmp_path / "obs.npz"),
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout.strip().splitlines()[-1])["sb3_imported"] is False
        np.testing.assert_allclose(np.load(out)["actions"], expected, atol=1e-5)


def test_runner_file_runs_without_the_repository_on_the_path(
    env: gym.Env, observations: dict[str, np.ndarray], tmp_path: Path
) -> None:
    """The runner copied to a bare folder, run as ``python deploy_runner.py`` with only site-packages on the path.

    ``-S`` skips ``site`` and with it the editable install's finder, and ``PYTHONPATH`` holds only site-packages (numpy,
    torch, onnxruntime): neither the repository nor ``sb3_edsac`` is importable, as on a target machine.
    """
    model = EDSAC("MultiInputPolicy", env, seed=7, policy_kwargs=SMALL)
    _scramble(model, seed=7)
    report = export_model(model, tmp_path / "exported", observations=observations)
    assert report.ok
    target = tmp_path / "target"
    target.mkdir()
    shutil.copy(RUNNER, target / "deploy_runner.py")
    for path in report.files.values():
        shutil.copy(path, target)
    _save_observations(target / "obs.npz", observations)
    expected, _ = model.predict(observations, deterministic=True)
    site_packages = sorted({sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]})
    bare_env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    bare_env["PYTHONPATH"] = os.pathsep.join(site_packages)
    assert importlib.util.find_spec("sb3_edsac") is not None  # here it is importable ...
    probe = subprocess.run(
        [sys.executable, "-S", "-c", "import importlib.util as u; print(u.find_spec('sb3_edsac'))"],
        cwd=target,
        env=bare_env,
        capture_output=True,
        text=True,
    )
    assert probe.stdout.strip() == "None", probe  # ... there it is not
    for name in ("policy.pt", "policy.onnx"):
        out = target / f"actions_{name}.npz"
        proc = subprocess.run(
            [sys.executable, "-S", "deploy_runner.py", name, "--obs", "obs.npz", "--out", out.name],
            cwd=target,
            env=bare_env,
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout.strip().splitlines()[-1])["sb3_imported"] is False
        actions = np.load(out)["actions"]
        assert actions.shape == expected.shape and np.std(actions, axis=0).min() > 1e-3
        np.testing.assert_allclose(actions, expected, rtol=0, atol=1e-5)


def test_export_cli_on_a_saved_zip(env: gym.Env, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    model = EDDPG("MultiInputPolicy", env, seed=6, policy_kwargs=SMALL)
    model.save(tmp_path / "eddpg.zip")
    assert detect_algo(tmp_path / "eddpg.zip") == "eddpg"
    rc = main([str(tmp_path / "eddpg.zip"), "--out", str(tmp_path / "exp"), "--n-check", "32", "--format", "torchscript"])
    assert rc == 0
    assert (tmp_path / "exp" / "policy.pt").exists() and not (tmp_path / "exp" / "policy.onnx").exists()
    assert "max|a_export - a_predict|" in capsys.readouterr().out
    with pytest.raises(FileNotFoundError, match="model file not found"):
        main([str(tmp_path / "missing.zip")])


@pytest.mark.parametrize("name", ["esac", "etd3", "eddpg"])
def test_detect_algo_tells_the_presets_apart(env: gym.Env, tmp_path: Path, name: str) -> None:
    """The presets share one policy module: the saved settings (policy delay, target smoothing) tell them apart."""
    model = {"esac": ESAC, "etd3": ETD3, "eddpg": EDDPG}[name]("MultiInputPolicy", env, seed=1, policy_kwargs=SMALL)
    model.save(tmp_path / f"{name}.zip")
    assert detect_algo(tmp_path / f"{name}.zip") == name
