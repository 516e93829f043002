"""RL Baselines3 Zoo integration: our algorithms, configs, env package and schedules inside ``rl_zoo3``.

rl_zoo3 has no plugin hook (docs/library_facts.md): we mutate ``rl_zoo3.ALGOS`` (and Optuna's
``HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``) in place, then call ``rl_zoo3.train.train()`` or
``rl_zoo3.enjoy.enjoy()`` with a rewritten ``sys.argv``. rl_zoo3 is imported inside the functions that need it only,
so ``import sb3_edsac.harness.zoo`` never needs it.

What :func:`train` / :func:`enjoy` add to the zoo's own command line:

- algorithm keys ``dsac``, ``edsac``, ``edsac_m6`` (E-DSAC, M = 6), ``esac``, ``etd3``, ``eddpg`` (:data:`ALGO_CLASSES`,
  from :mod:`sb3_edsac.harness.registry`);
- ``--gym-packages edsac_envs`` (registers ``edsac/Highway-v0`` and ``edsac/SumoHighway-v0``);
- ``--conf-file zoo_configs/<algo>.yml`` when none is given and that file exists (:func:`find_config`);
- ``cos_<start>_<end>`` learning rates: the zoo turns any ``xxx_<float>`` into a linear schedule (and crashes on two
  numbers), :func:`preprocess_schedules` makes ``cos_`` a real cosine (paper, Table II) and parses the
  per-optimizer keys of DSAC/E-DSAC (``actor_learning_rate`` ...) the same way;
- unique run folders: the zoo picks ``<env>_<N>`` as 1 + the largest existing N, so two runs started together can
  write into one folder; :func:`reserve_run_dir` reserves the folder with an atomic ``mkdir`` and moves to the next N
  when it already exists, keeping the zoo layout ``<log-folder>/<algo>/<env>_<N>/``;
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
  names the one it resumed (the newest checkpoint that has its buffer: one killed mid-save is passed over); a larger
  ``--hyperparams buffer_size:N`` grows the loaded buffer (no transition is dropped), and the new folder's
  ``evaluations.npz`` (and, with ``--fixed-seed-eval``, its fixed-seed log) starts with the resumed run's evaluations
  up to the checkpoint, so its curve continues from step 0; ``--keep-buffers K`` keeps only the K newest replay
  buffers of the run folder (:class:`~sb3_edsac.harness.zoo.experiment.CheckpointReplayBuffer`).

Modules (none holds state of its own; the only state is what :func:`register` puts into rl_zoo3):

- :mod:`~sb3_edsac.harness.zoo.configs`: where ``zoo_configs/<algo>.yml`` is;
- :mod:`~sb3_edsac.harness.zoo.schedules`: ``cos_`` schedules and per-optimizer rates in the zoo's parsing;
- :mod:`~sb3_edsac.harness.zoo.sampling`: the Optuna samplers of our algorithms;
- :mod:`~sb3_edsac.harness.zoo.run_record`: the run record (file name, writer, readers);
- :mod:`~sb3_edsac.harness.zoo.run_folders`: atomic reservation of a run folder;
- :mod:`~sb3_edsac.harness.zoo.resume`: the latest checkpoint of a run, continuing its step counter;
- :mod:`~sb3_edsac.harness.zoo.interruption`: SIGTERM handled as Ctrl-C, and a resumable checkpoint where a run stopped;
- :mod:`~sb3_edsac.harness.zoo.argv`: the zoo command line we build;
- :mod:`~sb3_edsac.harness.zoo.experiment`: the zoo's ExperimentManager subclassed for one training call;
- :mod:`~sb3_edsac.harness.zoo.commands`: :func:`register`, :func:`train`, :func:`enjoy`.
"""

from __future__ import annotations

from sb3_edsac.harness.registry import OUR_ALGORITHMS as ALGO_CLASSES
from sb3_edsac.harness.zoo.argv import (
    DEFAULT_SAVE_FREQ,
    ENV_PACKAGE,
    ONE_PER_PROCESS_ENVS,
    PAPER_EVAL_EPISODES,
    PAPER_EVAL_FREQ,
    prepare_argv,
)
from sb3_edsac.harness.zoo.commands import enjoy, register, train
from sb3_edsac.harness.zoo.configs import find_config, zoo_configs_dir
from sb3_edsac.harness.zoo.experiment import TrainRun, experiment_manager_class
from sb3_edsac.harness.zoo.resume import ZOO_EVALUATIONS, carry_zoo_evaluations, latest_checkpoint
from sb3_edsac.harness.zoo.run_folders import reserve_run_dir
from sb3_edsac.harness.zoo.run_record import RUN_RECORD, iter_run_records, read_run_record, write_run_record
from sb3_edsac.harness.zoo.sampling import convert_dsac_params, sample_dsac_params
from sb3_edsac.harness.zoo.schedules import LR_KEYS, preprocess_schedules

__all__ = [
    "ALGO_CLASSES",
    "DEFAULT_SAVE_FREQ",
    "ENV_PACKAGE",
    "LR_KEYS",
    "ONE_PER_PROCESS_ENVS",
    "PAPER_EVAL_EPISODES",
    "PAPER_EVAL_FREQ",
    "RUN_RECORD",
    "ZOO_EVALUATIONS",
    "TrainRun",
    "carry_zoo_evaluations",
    "convert_dsac_params",
    "enjoy",
    "experiment_manager_class",
    "find_config",
    "iter_run_records",
    "latest_checkpoint",
    "prepare_argv",
    "preprocess_schedules",
    "read_run_record",
    "register",
    "reserve_run_dir",
    "sample_dsac_params",
    "train",
    "write_run_record",
    "zoo_configs_dir",
]
