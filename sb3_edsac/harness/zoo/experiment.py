"""The zoo's ``ExperimentManager``, subclassed for one ``sb3-edsac train`` call (:func:`experiment_manager_class`).

The subclass reserves ``<log-folder>/<algo>/<env>_<N>/`` with an atomic ``mkdir`` (so concurrent runs never share a
folder, :mod:`~sb3_edsac.harness.zoo.run_folders`), writes the run record (:mod:`~sb3_edsac.harness.zoo.run_record`)
with status ``running`` -> ``done`` (budget reached) or ``interrupted`` (Ctrl-C or SIGTERM: then also a resumable
checkpoint at that step, :mod:`~sb3_edsac.harness.zoo.interruption`), saves the replay buffer with every checkpoint,
renamed into place once complete (keeping only the newest ``--keep-buffers`` of them when given,
:class:`CheckpointReplayBuffer`) and, for ``--resume``, loads the checkpoint's buffer and continues the step counter up
to the ``-n`` total. Dotted ``--hyperparams`` keys (``policy_kwargs.critic_layer_norm:True``) are merged into their
parent entry (:mod:`~sb3_edsac.harness.zoo.nested_keys`). What the call knows before the zoo builds the manager (the
grid key, the tag, the resumed checkpoint) and what :func:`~sb3_edsac.harness.zoo.train` needs back (the run folder)
travel in one :class:`TrainRun`, owned by that call.
"""

from __future__ import annotations

import os
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from sb3_edsac.buffers import grow_replay_buffer
from sb3_edsac.harness.registry import algo_class, init_keywords
from sb3_edsac.harness.warmup_drivers import attach_warmup_driver
from sb3_edsac.harness.zoo.interruption import save_stop_checkpoint, sigterm_as_interrupt
from sb3_edsac.harness.zoo.nested_keys import merge_dotted_keys
from sb3_edsac.harness.zoo.resume import (
    carry_zoo_evaluations,
    check_keep,
    continue_counting,
    prune_replay_buffers,
    replay_buffer_path,
    write_atomically,
)
from sb3_edsac.harness.zoo.run_folders import reserve_run_dir
from sb3_edsac.harness.zoo.run_record import write_run_record

if TYPE_CHECKING:
    from rl_zoo3.exp_manager import ExperimentManager

__all__ = ["CheckpointReplayBuffer", "TrainRun", "adapt_zoo_callbacks", "experiment_manager_class", "keep_every_transition"]


def keep_every_transition(model: BaseAlgorithm) -> None:
    """Grow a resumed model's loaded replay buffer to the model's ``buffer_size`` when that is larger.

    The zoo loads ``-i`` with the run's hyper-parameters, so ``model.buffer_size`` is the size asked for now while the
    loaded buffer keeps the checkpoint's. Without growing, a run resumed with a longer budget would start dropping its
    oldest transitions at the old size, unlike a run started with the longer budget (and unlike
    ``benchmarks/learning.py run --resume``). A buffer that already wrapped around, or a smaller size, is left as loaded.

    :param model: an off-policy model whose replay buffer was just loaded
    """
    buffer = getattr(model, "replay_buffer", None)
    wanted = int(getattr(model, "buffer_size", 0))
    if buffer is None or buffer.full or wanted <= buffer.buffer_size * buffer.n_envs:
        return
    grow_replay_buffer(buffer, wanted)


class CheckpointReplayBuffer(BaseCallback):
    """After each checkpoint of ``checkpoint``, save the model's replay buffer beside it, then prune old buffers.

    SB3's own ``save_replay_buffer=True`` writes the buffer straight under its final name: a run killed during that
    save (seconds for a buffer of hundreds of MB) leaves a truncated file that ``--resume`` would pick as the newest
    checkpoint. This callback writes it under a temporary name and renames it once complete
    (:func:`~sb3_edsac.harness.zoo.resume.write_atomically`); the zip, which SB3 writes first, has no buffer name until
    then and is passed over. It runs after the checkpoint callback in the same step (the zoo's callback list calls them
    in order), so with ``keep`` the buffer just written counts as the newest. Model checkpoints are never deleted, and
    only the run's own folder is pruned (a resumed run's source folder keeps its buffers).

    :param checkpoint: the zoo's checkpoint callback (its ``save_path``, ``save_freq`` and call count), with
        ``save_replay_buffer`` off
    :param keep: keep only this many of the newest replay buffers of the folder (>= 1); ``None``: keep every buffer
    """

    checkpoint: CheckpointCallback
    keep: int | None

    def __init__(self, checkpoint: CheckpointCallback, keep: int | None = None) -> None:
        super().__init__()
        if keep is not None:
            check_keep(keep)  # at construction, not at the first checkpoint hours later
        self.checkpoint = checkpoint
        self.keep = keep

    def _on_step(self) -> bool:
        """Save (and prune) when the checkpoint callback saved at this call.

        :return: ``True`` (never stops training)
        """
        if self.checkpoint.n_calls % self.checkpoint.save_freq == 0:
            if getattr(self.model, "replay_buffer", None) is not None:
                save = cast(OffPolicyAlgorithm, self.model).save_replay_buffer
                write_atomically(save, replay_buffer_path(self.checkpoint.save_path, self.num_timesteps))
            if self.keep is not None:
                prune_replay_buffers(self.checkpoint.save_path, self.keep)
        return True


@dataclass
class TrainRun:
    """One ``sb3-edsac train`` call, as its ExperimentManager sees it.

    :param run_key: the grid point's key (``--run-key``), stored in the run record
    :param tag: hyper-parameter override label (``--run-tag``), stored in the run record
    :param argv: the zoo command line, stored in the run record
    :param command: the user's ``sb3-edsac train`` command line (our options included), stored in the run record
    :param resumed_from: the checkpoint zip given to the zoo as ``-i`` by ``--resume``, else ``None``
    :param resume_buffer: that checkpoint's replay buffer, if it has one
    :param resumed_steps: the env steps of that checkpoint (0 when not resuming); with ``fixed_seed_every``, the
        resumed run's fixed-seed evaluations up to this step are carried into the new run folder, so its learning
        curve and wall time continue the run it resumes
    :param fixed_seed_every: evaluate on the fixed-seed episodes every this many env steps (``--fixed-seed-eval``),
        appending to the run folder's ``evaluations.jsonl`` (the learning benchmark's yardstick); ``None``: not at all
    :param warmup_driver: the driver that acts for the model's first ``warmup_steps`` env steps (``--warmup-driver``,
        one of :data:`~sb3_edsac.harness.warmup_drivers.WARMUP_DRIVERS`), stored in the run record; ``None``: none
    :param driver_kwargs: that driver's settings (``--driver-kwargs``, :mod:`sb3_edsac.harness.driver_options`), also
        for the label driver, stored in the run record; ``None``: the env's
    :param keep_buffers: keep only this many of the newest checkpoint replay buffers (``--keep-buffers``; every model
        checkpoint stays); ``None``: keep every buffer
    :param run_dir: set by the manager once it reserved the run folder (``None`` before, and for ``-optimize``)
    """

    run_key: str | None = None
    tag: str = ""
    argv: list[str] = field(default_factory=list)
    command: list[str] = field(default_factory=list)
    resumed_from: str | None = None
    resume_buffer: str | None = None
    resumed_steps: int = 0
    fixed_seed_every: int | None = None
    warmup_driver: str | None = None
    driver_kwargs: dict[str, float] | None = None
    keep_buffers: int | None = None
    run_dir: str | None = None


def adapt_zoo_callbacks(callbacks: list[BaseCallback], run: TrainRun) -> None:
    """Adapt the zoo's callbacks to one training call, in place.

    Each ``CheckpointCallback`` is followed by a :class:`CheckpointReplayBuffer` that saves the replay buffer too
    (pruned to the newest ``--keep-buffers``); for ``--resume`` the ``EvalCallback`` starts with the resumed run's
    evaluations up to the checkpoint (:func:`~sb3_edsac.harness.zoo.resume.carry_zoo_evaluations`).

    :param callbacks: the zoo's callback list
    :param run: the call's options
    """
    for callback in list(callbacks):
        if isinstance(callback, EvalCallback) and run.resumed_from:
            carry_zoo_evaluations(callback, os.path.dirname(run.resumed_from), run.resumed_steps)
        if isinstance(callback, CheckpointCallback):
            # a checkpoint of an off-policy run is useless without its buffer: saved by the next callback, atomically
            callback.save_replay_buffer = False
            callbacks.insert(callbacks.index(callback) + 1, CheckpointReplayBuffer(callback, run.keep_buffers))


def experiment_manager_class(run: TrainRun) -> type[ExperimentManager]:
    """The zoo's ExperimentManager subclass for one training call (built on call: rl_zoo3 is an optional extra).

    :param run: the call's options; the manager sets ``run.run_dir``
    :return: the subclass, to put in place of ``rl_zoo3.train.ExperimentManager``
    """
    from rl_zoo3.exp_manager import ExperimentManager  # optional extra (zoo): the base class exists only with it

    class UniqueRunExperimentManager(ExperimentManager):
        """The zoo's ExperimentManager with an atomically reserved run folder and a run record."""

        def __init__(self, args: Any, algo: str, env_id: str, log_folder: str, *rest: Any, **kwargs: Any) -> None:
            """The zoo's manager, then (unless ``-optimize``) the reserved run folder and a ``running`` record.

            :param args: the zoo's parsed arguments
            :param algo: zoo algorithm key
            :param env_id: gymnasium env id
            :param log_folder: the zoo's ``-f`` folder
            :param rest: the zoo's further positional arguments
            :param kwargs: the zoo's keyword arguments (``uuid_str`` is the run folder's suffix)
            """
            super().__init__(args, algo, env_id, log_folder, *rest, **kwargs)
            self._completed = False
            self._final_timesteps: int | None = None
            if self.optimize_hyperparameters:
                return  # the zoo writes trials under the study's own folders, no run folder
            self.save_path = reserve_run_dir(self.log_path, str(self.env_name), kwargs.get("uuid_str", ""))
            self.params_path = f"{self.save_path}/{self.env_name}"
            run.run_dir = self.save_path
            write_run_record(
                self.save_path,
                algo=algo,
                env=env_id,
                seed=int(self.seed),
                run_key=run.run_key,
                tag=run.tag,
                status="running",
                n_timesteps=None,
                started=time.time(),
                pid=os.getpid(),
                argv=run.argv,
                command=run.command,
                resumed_from=run.resumed_from,
                warmup_driver=run.warmup_driver,
                driver_kwargs=run.driver_kwargs,
            )

        def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
            """The zoo's YAML entry with the command line's ``--hyperparams``, dotted keys merged into their parent.

            (:func:`~sb3_edsac.harness.zoo.nested_keys.merge_dotted_keys`: ``policy_kwargs.critic_layer_norm:True``
            changes that entry of the YAML's ``policy_kwargs`` and keeps the others.) The saved ``config.yml`` gets
            the merged entry.

            :return: the hyper-parameters and their key-sorted copy that the zoo saves
            :raises SystemExit: naming a dotted key that cannot be merged
            """
            hyperparams, _ = super().read_hyperparameters()
            try:
                merge_dotted_keys(hyperparams)
            except ValueError as exc:
                raise SystemExit(str(exc)) from None
            return hyperparams, OrderedDict((key, hyperparams[key]) for key in sorted(hyperparams))

        def create_callbacks(self) -> None:
            """The zoo's callbacks, its checkpoints saving the replay buffer too, and the fixed-seed evaluation.

            For ``--resume`` both evaluation logs start with the resumed run's evaluations up to the checkpoint.
            """
            super().create_callbacks()
            if not self.optimize_hyperparameters:
                adapt_zoo_callbacks(self.callbacks, run)
            if run.fixed_seed_every is not None and not self.optimize_hyperparameters:
                # optional extra (envs): the fixed-seed episodes run on edsac_envs, which a zoo-only install lacks
                from sb3_edsac.harness.evaluation.fixed_seed import FixedSeedEvalCallback, carry_evaluations

                if run.resumed_from:
                    carry_evaluations(os.path.dirname(run.resumed_from), self.save_path, run.resumed_steps)
                self.callbacks.append(
                    FixedSeedEvalCallback(
                        self.save_path,
                        run.fixed_seed_every,
                        int(self.n_timesteps),
                        label=os.path.basename(self.save_path),
                        env_id=self.env_name.gym_id,
                        save_model=False,  # the zoo's checkpoints and final save keep the models
                        verbose=max(int(self.verbose), 1),
                    )
                )

        def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: VecEnv) -> BaseAlgorithm:
            """The zoo's ``-i`` model, with the resumed checkpoint's replay buffer when there is one.

            A ``buffer_size`` larger than the checkpoint's (``--hyperparams buffer_size:N`` for a longer ``-n``) grows
            the loaded buffer, so the resumed run keeps every transition as a run started with that budget would
            (:func:`keep_every_transition`).

            SB3's ``load`` sets every other keyword as an attribute without the constructor's checks, so a key the
            algorithm's constructor does not take (a misspelt ``--hyperparams`` key) is refused here, by name, instead
            of being set and ignored.

            :param hyperparams: the run's hyper-parameters
            :param env: the training env
            :return: the model
            :raises SystemExit: naming the keys the algorithm does not take
            """
            accepted = init_keywords(algo_class(self.algo))
            unknown = sorted(key for key in hyperparams if key not in accepted)
            if unknown:
                raise SystemExit(
                    f"--resume: {self.algo} takes no hyper-parameter {', '.join(map(repr, unknown))} (a resumed model "
                    "would hold it and never read it)"
                )
            model = super()._load_pretrained_agent(hyperparams, env)
            if run.resume_buffer and hasattr(model, "load_replay_buffer"):
                model.load_replay_buffer(run.resume_buffer)
                keep_every_transition(model)
            return model

        def learn(self, model: BaseAlgorithm) -> None:
            """Train up to ``-n`` total steps (a resumed model continues its counter) and note whether it got there.

            With ``--warmup-driver`` the driver is attached to the model first (it acts while ``num_timesteps <
            warmup_steps``, also in a resumed run that stopped within its warm-up).

            :param model: the model built (or loaded) by the zoo
            """
            target = int(self.n_timesteps)
            if run.warmup_driver is not None:
                attach_warmup_driver(model, run.warmup_driver, run.driver_kwargs)
            with sigterm_as_interrupt():  # a SIGTERM stops training as Ctrl-C does: the model is saved, not lost
                if run.resumed_from:
                    # Continue the step counter (and so every schedule) up to the -n total instead of restarting at 0.
                    self.n_timesteps = max(target - int(model.num_timesteps), 0)
                    with continue_counting(type(model)):
                        super().learn(model)
                else:
                    super().learn(model)  # the zoo swallows KeyboardInterrupt: check that the budget was reached
            self._final_timesteps = int(model.num_timesteps)
            self._completed = model.num_timesteps >= target

        def save_trained_model(self, model: BaseAlgorithm) -> None:
            """The zoo's save, then the record's final status: ``done`` when the budget was reached, else ``interrupted``.

            An interrupted run (Ctrl-C, SIGTERM) also gets a checkpoint with its replay buffer at the step where it
            stopped (:func:`~sb3_edsac.harness.zoo.interruption.save_stop_checkpoint`), so ``--resume`` continues from
            that step; ``--keep-buffers`` then applies to it as to the periodic ones.

            :param model: the trained model
            """
            super().save_trained_model(model)
            if not self.optimize_hyperparameters and not self._completed:
                save_stop_checkpoint(model, self.save_path, run.keep_buffers)
            if not self.optimize_hyperparameters:
                write_run_record(
                    self.save_path,
                    status="done" if self._completed else "interrupted",
                    n_timesteps=int(self.n_timesteps),
                    num_timesteps=self._final_timesteps,
                    finished=time.time(),
                )

    return UniqueRunExperimentManager
