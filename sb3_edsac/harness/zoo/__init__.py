"""RL Baselines3 Zoo integration: our algorithms, configs, env package and schedules inside ``rl_zoo3``.

rl_zoo3 has no plugin hook (docs/library_facts.md): we mutate ``rl_zoo3.ALGOS`` (and Optuna's
``HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``) in place, then call ``rl_zoo3.train.train()`` or
``rl_zoo3.enjoy.enjoy()`` with a rewritten ``sys.argv``. Everything here imports rl_zoo3 lazily, inside functions,
so ``import sb3_edsac`` never needs it.

What :func:`train` / :func:`enjoy` add to the zoo's own command line:

- algorithm keys ``dsac``, ``edsac``, ``edsac_m6`` (E-DSAC, M = 6), ``esac``, ``etd3``, ``eddpg`` (:data:`ALGO_CLASSES`);
- ``--gym-packages edsac_envs`` (registers ``edsac/Highway-v0`` and ``edsac/SumoHighway-v0``);
- ``--conf-file zoo_configs/<algo>.yml`` when none is given and that file exists (:func:`find_config`);
- ``cos_<start>_<end>`` learning rates: the zoo turns any ``xxx_<float>`` into a linear schedule (and crashes on two
  numbers), :func:`preprocess_schedules` makes ``cos_`` a real cosine (paper, Table II) and parses the
  per-optimizer keys of DSAC/E-DSAC (``actor_learning_rate`` ...) the same way;
- unique run folders: the zoo picks ``<env>_<N>`` as 1 + the largest existing N, so two runs started together can
  write into one folder; :class:`UniqueRunExperimentManager` reserves the folder with an atomic ``mkdir`` and moves to
  the next N when it already exists, keeping the zoo layout ``<log-folder>/<algo>/<env>_<N>/``;
- a run record ``sb3_edsac_run.json`` in each run folder (algo, env, seed, status, the ``--run-key`` given by the
  grid runner), which :mod:`sb3_edsac.harness.grid` uses to skip finished runs;
- ``--vec-env subproc`` for ``edsac/SumoHighway-v0`` (libsumo allows one simulation per process and the zoo builds a
  train and an eval env) unless ``--vec-env`` is given;
- on the ``edsac/`` envs, the paper's evaluation protocol by default (every 20000 steps, 5 episodes) unless
  ``--eval-freq`` / ``--eval-episodes`` is given;
- checkpoints that can be resumed: on the ``edsac/`` envs a checkpoint every :data:`DEFAULT_SAVE_FREQ` steps unless
  ``--save-freq`` is given, each with its replay buffer (``rl_model_<N>_steps.zip`` +
  ``rl_model_replay_buffer_<N>_steps.pkl``); ``--resume RUN_DIR`` continues the latest checkpoint of a run (model,
  replay buffer, step counter and learning-rate schedules) up to ``-n`` total steps, in a new run folder whose record
  names the one it resumed.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "ALGO_CLASSES",
    "ENV_PACKAGE",
    "LR_KEYS",
    "RUN_RECORD",
    "UniqueRunExperimentManager",
    "convert_dsac_params",
    "enjoy",
    "find_config",
    "latest_checkpoint",
    "prepare_argv",
    "preprocess_schedules",
    "register",
    "sample_dsac_params",
    "train",
    "zoo_configs_dir",
]

#: Zoo algorithm key -> ``module:Class``. ``edsac_m6`` is E-DSAC on the six nearest vehicles (paper's E-DSAC (M = 6));
#: it is a separate key so its runs get their own ``logs/edsac_m6/`` folder and curve.
ALGO_CLASSES: dict[str, str] = {
    "dsac": "sb3_edsac.dsac:DSAC",
    "edsac": "sb3_edsac.edsac:EDSAC",
    "edsac_m6": "sb3_edsac.edsac:EDSAC",
    "esac": "sb3_edsac.presets:ESAC",
    "etd3": "sb3_edsac.presets:ETD3",
    "eddpg": "sb3_edsac.presets:EDDPG",
}
#: The gymnasium package the zoo must import (``--gym-packages``).
ENV_PACKAGE = "edsac_envs"
#: Learning-rate keywords understood by :func:`preprocess_schedules` (the first is the zoo's own).
LR_KEYS: tuple[str, ...] = (
    "learning_rate",
    "actor_learning_rate",
    "critic_learning_rate",
    "encoder_learning_rate",
    "ent_coef_learning_rate",
)
#: Env ids that allow one instance per process (libsumo): ``train`` runs them in ``SubprocVecEnv`` by default.
ONE_PER_PROCESS_ENVS: tuple[str, ...] = ("edsac/SumoHighway-v0",)
#: Name of the per-run record written into each run folder.
RUN_RECORD = "sb3_edsac_run.json"
#: The paper's evaluation protocol (Sec. V-D): every 20000 iterations, mean return of 5 episodes.
PAPER_EVAL_FREQ = 20000
PAPER_EVAL_EPISODES = 5
#: Checkpoint period (env steps) on the ``edsac/`` envs when ``--save-freq`` is not given.
DEFAULT_SAVE_FREQ = 100_000
_ZOO_SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf", "delta_std")


def _load_class(spec: str) -> type:
    module, name = spec.split(":")
    return getattr(importlib.import_module(module), name)


# ---------------------------------------------------------------------------------------------- configs
def zoo_configs_dir() -> Path:
    """Folder holding ``<algo>.yml``: ``$SB3_EDSAC_ZOO_CONFIGS``, else ``zoo_configs/`` next to the package source
    (a checkout or an editable install), else ``<prefix>/share/sb3-edsac/zoo_configs`` (a wheel install, see
    ``[options.data_files]`` in setup.cfg), else ``./zoo_configs``.

    :return: the folder (it may not exist when none of the candidates does; :func:`find_config` then finds nothing)
    """
    env = os.environ.get("SB3_EDSAC_ZOO_CONFIGS")
    candidates = [Path(env)] if env else []
    candidates += [
        Path(__file__).resolve().parents[2] / "zoo_configs",
        Path(sys.prefix) / "share" / "sb3-edsac" / "zoo_configs",
        Path.cwd() / "zoo_configs",
    ]
    for path in candidates:
        if path.is_dir():
            return path
    return candidates[0]


def find_config(algo: str) -> Path | None:
    """Our YAML for ``algo`` (``zoo_configs/<algo>.yml``), or ``None`` (the zoo then uses its own file).

    :param algo: zoo algorithm key, e.g. ``"edsac"`` or ``"sac"``
    :return: the path when it exists
    """
    path = zoo_configs_dir() / f"{algo}.yml"
    return path if path.is_file() else None


# ---------------------------------------------------------------------------------------------- schedules
def preprocess_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
    """The zoo's ``_preprocess_schedules`` plus real cosine schedules and the per-optimizer rate keys.

    ``"cos_<start>_<end>"`` -> :class:`~sb3_edsac.schedules.CosineSchedule` (the paper's cosine annealing, Table II);
    ``"lin_<v>"`` -> linear to 0 (the zoo's meaning, unchanged); numbers -> constant. The keys of :data:`LR_KEYS`
    other than ``learning_rate`` (DSAC / E-DSAC only) go through :func:`sb3_edsac.schedules.as_schedule` too, so a
    malformed string fails here with the key in the message. The saved ``config.yml`` keeps the raw strings.

    :param hyperparams: one YAML entry after the zoo's overrides (modified in place)
    :return: the same dict, schedules as callables
    :raises ValueError: naming the key and the value for a malformed schedule string
    """
    from rl_zoo3.exp_manager import ExperimentManager

    from sb3_edsac.schedules import as_schedule

    ours: dict[str, Any] = {}
    for key in LR_KEYS:
        value = hyperparams.get(key)
        if key != "learning_rate" and value is not None:
            ours[key] = as_schedule(hyperparams.pop(key), name=key)
        elif isinstance(value, str) and value.startswith("cos_"):
            ours[key] = as_schedule(hyperparams.pop(key), name=key)
    for key in _ZOO_SCHEDULE_KEYS:
        value = hyperparams.get(key)
        if isinstance(value, str) and (len(value.split("_")) != 2 or value.startswith("cos_")):
            # The zoo would crash with "not enough/too many values to unpack" (or silently go linear for cos_).
            ours[key] = as_schedule(hyperparams.pop(key), name=key)
    # Before register() patched it, the class attribute is still the zoo's own function.
    zoo_preprocess = _ORIGINAL_PREPROCESS.get("f", ExperimentManager._preprocess_schedules)
    hyperparams = zoo_preprocess(hyperparams)
    hyperparams.update(ours)
    return hyperparams


_ORIGINAL_PREPROCESS: dict[str, Any] = {}


# ---------------------------------------------------------------------------------------------- Optuna
def convert_dsac_params(params: dict[str, Any]) -> dict[str, Any]:
    """Optuna trial parameters -> DSAC / E-DSAC keywords (also used by ``--trial-id``).

    Rates become ``cos_<start>_<start * lr_end_ratio>`` strings (the paper anneals every rate with a cosine).
    ``policy_kwargs`` is left alone so the YAML's encoder (ESC, fixed permutation) survives the trial.

    :param params: the raw trial parameters sampled by :func:`sample_dsac_params`
    :return: keywords for the algorithm constructor
    """
    ratio = float(params.get("lr_end_ratio", 1.0))

    def cos(value: float) -> str:
        return f"cos_{value:.6g}_{value * ratio:.6g}"

    out: dict[str, Any] = {
        "gamma": 1.0 - float(params["one_minus_gamma"]),
        "batch_size": 2 ** int(params["batch_size_pow"]),
        "tau": float(params["tau"]),
        "policy_delay": int(params["policy_delay"]),
        "learning_rate": cos(float(params["critic_lr"])),
        "critic_learning_rate": cos(float(params["critic_lr"])),
        "actor_learning_rate": cos(float(params["actor_lr"])),
        "ent_coef_learning_rate": cos(float(params["alpha_lr"])),
        "train_freq": int(params["train_freq"]),
        "gradient_steps": int(params["train_freq"]),  # one gradient step per collected transition
    }
    return out


def sample_dsac_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """Optuna sampler for ``dsac`` / ``edsac``: discount, batch, Polyak rate, update delay m, per-network rates.

    Ranges are centred on Table II (value/feature 8e-5, policy 5e-5, alpha 1e-4, tau 1e-3, m = 2, batch 256).

    :param trial: the Optuna trial
    :param n_actions: action dimension (unused; the zoo's sampler signature)
    :param n_envs: number of envs (unused)
    :param additional_args: the zoo's extra arguments (unused)
    :return: constructor keywords (see :func:`convert_dsac_params`)
    """
    params = {
        "one_minus_gamma": trial.suggest_float("one_minus_gamma", 1e-3, 0.03, log=True),
        "batch_size_pow": trial.suggest_int("batch_size_pow", 6, 9),
        "tau": trial.suggest_float("tau", 5e-4, 0.02, log=True),
        "policy_delay": trial.suggest_int("policy_delay", 1, 3),
        "critic_lr": trial.suggest_float("critic_lr", 1e-5, 1e-3, log=True),
        "actor_lr": trial.suggest_float("actor_lr", 1e-5, 1e-3, log=True),
        "alpha_lr": trial.suggest_float("alpha_lr", 1e-5, 1e-3, log=True),
        "lr_end_ratio": trial.suggest_float("lr_end_ratio", 0.1, 1.0),
        "train_freq": trial.suggest_int("train_freq", 1, 4),
    }
    return convert_dsac_params(params)


# ---------------------------------------------------------------------------------------------- run folders
def _reserve_run_dir(log_path: str, env_name: str, suffix: str = "") -> str:
    """Create ``<log_path>/<env_name>_<N><suffix>`` with the smallest free ``N`` above the latest, atomically.

    ``os.mkdir`` fails when the folder exists, so two processes can never get the same folder.

    :param log_path: ``<log-folder>/<algo>/``
    :param env_name: the zoo's env name (``/`` replaced by ``-``)
    :param suffix: the zoo's ``-uuid`` suffix, if any
    :return: the created folder
    """
    from rl_zoo3.utils import get_latest_run_id

    os.makedirs(log_path, exist_ok=True)
    run_id = get_latest_run_id(log_path, env_name) + 1
    while True:
        path = os.path.join(log_path, f"{env_name}_{run_id}{suffix}")
        try:
            os.mkdir(path)
            return path
        except FileExistsError:
            run_id += 1


def _write_record(path: str | Path, **fields: Any) -> None:
    """Merge ``fields`` into the run record :data:`RUN_RECORD` of ``path`` (temp file, then rename: readers never see half).

    :param path: the run folder
    :param fields: JSON-serialisable values
    """
    record_path = Path(path) / RUN_RECORD
    record: dict[str, Any] = {}
    if record_path.is_file():
        record = json.loads(record_path.read_text())
    record.update(fields)
    tmp = record_path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True))
    os.replace(tmp, record_path)


_RUN_STATE: dict[str, Any] = {}


@contextlib.contextmanager
def _continue_counting(cls: type) -> Iterator[None]:
    """Make ``cls.learn`` keep ``num_timesteps`` (``reset_num_timesteps=False``) while the zoo trains a resumed model.

    Patched on the class, not the instance: the instance's ``__dict__`` is what ``save`` (and every checkpoint) pickles.
    """
    had_own = "learn" in cls.__dict__
    original = cls.learn

    def learn(self: Any, total_timesteps: int, **kwargs: Any) -> Any:
        kwargs["reset_num_timesteps"] = False
        return original(self, total_timesteps, **kwargs)

    cls.learn = learn  # type: ignore[method-assign]
    try:
        yield
    finally:
        if had_own:
            cls.learn = original  # type: ignore[method-assign]
        else:
            del cls.learn


def _experiment_manager_class() -> type:
    from rl_zoo3.exp_manager import ExperimentManager

    class _UniqueRun(ExperimentManager):
        """The zoo's ExperimentManager with an atomically reserved run folder and a run record."""

        def __init__(self, args: Any, algo: str, env_id: str, log_folder: str, *rest: Any, **kwargs: Any) -> None:
            super().__init__(args, algo, env_id, log_folder, *rest, **kwargs)
            if self.optimize_hyperparameters:
                return  # the zoo writes trials under the study's own folders, no run folder
            self.save_path = _reserve_run_dir(self.log_path, str(self.env_name), kwargs.get("uuid_str", ""))
            self.params_path = f"{self.save_path}/{self.env_name}"
            _RUN_STATE["save_path"] = self.save_path
            _write_record(
                self.save_path,
                algo=algo,
                env=env_id,
                seed=int(self.seed),
                run_key=_RUN_STATE.get("run_key"),
                tag=_RUN_STATE.get("tag", ""),
                status="running",
                n_timesteps=None,
                started=time.time(),
                pid=os.getpid(),
                argv=_RUN_STATE.get("argv", []),
                resumed_from=_RUN_STATE.get("resumed_from"),
            )

        def create_callbacks(self) -> None:
            super().create_callbacks()
            from stable_baselines3.common.callbacks import CheckpointCallback

            for callback in self.callbacks:
                if isinstance(callback, CheckpointCallback):
                    callback.save_replay_buffer = True  # a checkpoint of an off-policy run is useless without it

        def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: Any) -> Any:
            model = super()._load_pretrained_agent(hyperparams, env)
            buffer = _RUN_STATE.get("resume_buffer")
            if buffer and hasattr(model, "load_replay_buffer"):
                model.load_replay_buffer(buffer)
            return model

        def learn(self, model: Any) -> None:
            target = int(self.n_timesteps)
            _RUN_STATE["target_timesteps"] = target
            if _RUN_STATE.get("resumed_from"):
                # Continue the step counter (and so every schedule) up to the -n total instead of restarting at 0.
                self.n_timesteps = max(target - int(model.num_timesteps), 0)
                with _continue_counting(type(model)):
                    super().learn(model)
            else:
                super().learn(model)  # the zoo swallows KeyboardInterrupt: check that the budget was reached
            _RUN_STATE["num_timesteps"] = int(model.num_timesteps)
            _RUN_STATE["completed"] = model.num_timesteps >= target

        def save_trained_model(self, model: Any) -> None:
            super().save_trained_model(model)
            if not self.optimize_hyperparameters:
                status = "done" if _RUN_STATE.get("completed") else "interrupted"
                _write_record(
                    self.save_path,
                    status=status,
                    n_timesteps=int(self.n_timesteps),
                    num_timesteps=_RUN_STATE.get("num_timesteps"),
                    finished=time.time(),
                )

    return _UniqueRun


class UniqueRunExperimentManager:
    """Factory of the zoo's ``ExperimentManager`` subclass used by :func:`train` (built lazily: rl_zoo3 is optional).

    The subclass reserves ``<log-folder>/<algo>/<env>_<N>/`` with an atomic ``mkdir`` (so concurrent runs never share
    a folder) and writes :data:`RUN_RECORD` with status ``running`` -> ``done`` (budget reached) or ``interrupted``.
    """

    @staticmethod
    def get() -> type:
        """:return: the ExperimentManager subclass"""
        return _experiment_manager_class()


# ---------------------------------------------------------------------------------------------- registration
def register() -> None:
    """Register our algorithms, Optuna entries and the ``cos_`` schedules in rl_zoo3 (idempotent).

    :raises ImportError: when rl_zoo3 is missing, with the extra to install
    """
    try:
        import rl_zoo3
        import rl_zoo3.exp_manager
        from rl_zoo3 import hyperparams_opt
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(f"the RL-Zoo commands need rl_zoo3: pip install 'sb3-edsac[zoo]' ({exc})") from exc
    for key, spec in ALGO_CLASSES.items():
        rl_zoo3.ALGOS[key] = _load_class(spec)  # mutate in place: train/enjoy/exp_manager share this dict
    for key in ("dsac", "edsac", "edsac_m6"):
        hyperparams_opt.HYPERPARAMS_SAMPLER[key] = sample_dsac_params
        hyperparams_opt.HYPERPARAMS_CONVERTER[key] = convert_dsac_params
    # E-SAC/E-TD3/E-DDPG are SB3's SAC/TD3/DDPG: reuse the zoo's samplers. They return policy_kwargs=net_arch only,
    # which the presets merge over the ESC defaults, so the encoder survives a trial.
    for key, base in (("esac", "sac"), ("etd3", "td3"), ("eddpg", "ddpg")):
        hyperparams_opt.HYPERPARAMS_SAMPLER[key] = hyperparams_opt.HYPERPARAMS_SAMPLER[base]
        hyperparams_opt.HYPERPARAMS_CONVERTER[key] = hyperparams_opt.HYPERPARAMS_CONVERTER[base]
    em = rl_zoo3.exp_manager.ExperimentManager
    if not _ORIGINAL_PREPROCESS:
        _ORIGINAL_PREPROCESS["f"] = em._preprocess_schedules
        em._preprocess_schedules = staticmethod(preprocess_schedules)


def _has(argv: Sequence[str], *flags: str) -> bool:
    return any(a == f or a.startswith(f + "=") for a in argv for f in flags)


def _value(argv: Sequence[str], *flags: str) -> str | None:
    for i, a in enumerate(argv):
        for f in flags:
            if a == f and i + 1 < len(argv):
                return argv[i + 1]
            if a.startswith(f + "="):
                return a.split("=", 1)[1]
    return None


def prepare_argv(command: str, argv: Sequence[str]) -> list[str]:
    """The zoo command line for ``train`` / ``enjoy``: adds ``--gym-packages``, ``--conf-file``, eval protocol.

    :param command: ``"train"`` or ``"enjoy"``
    :param argv: the user's arguments (without the subcommand)
    :return: the arguments for the zoo (without the program name)
    """
    args = list(argv)
    if _has(args, "--gym-packages"):
        i = args.index("--gym-packages") if "--gym-packages" in args else -1
        if i >= 0 and ENV_PACKAGE not in args[i + 1 :]:
            args[i + 1 : i + 1] = [ENV_PACKAGE]
    else:
        args += ["--gym-packages", ENV_PACKAGE]
    if command == "train":
        algo = _value(args, "--algo")
        if algo and not _has(args, "--conf-file", "-conf"):
            path = find_config(algo)
            if path is not None:
                args += ["--conf-file", str(path)]
        env = _value(args, "--env") or ""
        if env in ONE_PER_PROCESS_ENVS and not _has(args, "--vec-env"):
            # libsumo: one simulation per process, and the zoo builds a train and an eval env -> one subprocess each
            args += ["--vec-env", "subproc"]
        if env.startswith("edsac/") and not _has(args, "-optimize", "--optimize-hyperparameters"):
            if not _has(args, "--eval-freq"):
                args += ["--eval-freq", str(PAPER_EVAL_FREQ)]
            if not _has(args, "--eval-episodes"):
                args += ["--eval-episodes", str(PAPER_EVAL_EPISODES)]
            if not _has(args, "--save-freq"):
                args += ["--save-freq", str(DEFAULT_SAVE_FREQ)]
    return args


@contextlib.contextmanager
def _argv(argv: list[str]) -> Iterator[None]:
    saved = sys.argv
    sys.argv = argv
    try:
        yield
    finally:
        sys.argv = saved


def _pop_option(argv: list[str], flag: str) -> str | None:
    if flag in argv:
        i = argv.index(flag)
        if i + 1 >= len(argv):
            raise SystemExit(f"{flag} needs a value")
        value = argv[i + 1]
        del argv[i : i + 2]
        return value
    return None


def latest_checkpoint(run_dir: str | Path) -> tuple[Path, Path | None, int]:
    """The newest ``rl_model_<N>_steps.zip`` of a run folder and its replay buffer.

    :param run_dir: a zoo run folder (``logs/<algo>/<env>_<N>``)
    :return: ``(model zip, replay buffer pkl or None, N)``
    :raises FileNotFoundError: when the folder has no checkpoint, naming the folder
    """
    run_dir = Path(run_dir)
    found = []
    for path in run_dir.glob("rl_model_*_steps.zip"):
        middle = path.name[len("rl_model_") : -len("_steps.zip")]
        if middle.isdigit():
            found.append((int(middle), path))
    if not found:
        raise FileNotFoundError(f"--resume {run_dir}: no rl_model_<N>_steps.zip checkpoint in that folder")
    steps, path = max(found)
    buffer = run_dir / f"rl_model_replay_buffer_{steps}_steps.pkl"
    return path, buffer if buffer.is_file() else None, steps


def train(argv: Sequence[str]) -> int:
    """``sb3-edsac train``: rl_zoo3's train with our algorithms, configs, envs, schedules and unique run folders.

    Every zoo option works (``--algo --env -n --seed -f -params --eval-freq -optimize --storage ...``). Ours, stored
    in the run record: ``--run-key KEY`` (the grid runner finds finished runs by it) and ``--run-tag TAG`` (a label
    for a hyper-parameter override; analysis groups runs by algo and tag). ``--resume RUN_DIR`` continues the latest
    checkpoint of ``RUN_DIR`` (see the module docstring).

    :param argv: command-line arguments after ``train``
    :return: 0 on success
    """
    args = list(argv)
    run_key = _pop_option(args, "--run-key")
    run_tag = _pop_option(args, "--run-tag")
    resume = _pop_option(args, "--resume")
    state: dict[str, Any] = {}
    if resume is not None:
        if _has(args, "-i", "--trained-agent"):
            raise SystemExit("--resume and -i/--trained-agent are exclusive")
        checkpoint, buffer, _ = latest_checkpoint(resume)
        args += ["-i", str(checkpoint)]
        state = {"resumed_from": str(checkpoint), "resume_buffer": str(buffer) if buffer else None}
    register()
    import rl_zoo3.train

    zoo_args = prepare_argv("train", args)
    _RUN_STATE.clear()
    _RUN_STATE.update(run_key=run_key, tag=run_tag or "", argv=zoo_args, **state)
    saved = rl_zoo3.train.ExperimentManager
    rl_zoo3.train.ExperimentManager = UniqueRunExperimentManager.get()
    try:
        with _argv(["sb3-edsac train", *zoo_args]):
            rl_zoo3.train.train()
    except BaseException as exc:
        if "save_path" in _RUN_STATE:
            _write_record(_RUN_STATE["save_path"], status="failed", error=f"{type(exc).__name__}: {exc}"[:2000])
        raise
    finally:
        rl_zoo3.train.ExperimentManager = saved
    return 0


def enjoy(argv: Sequence[str]) -> int:
    """``sb3-edsac enjoy``: rl_zoo3's enjoy with our algorithms and envs registered.

    :param argv: command-line arguments after ``enjoy`` (e.g. ``--algo edsac --env edsac/Highway-v0 -f logs``)
    :return: 0 on success
    """
    register()
    import rl_zoo3.enjoy

    with _argv(["sb3-edsac enjoy", *prepare_argv("enjoy", argv)]):
        rl_zoo3.enjoy.enjoy()
    return 0
