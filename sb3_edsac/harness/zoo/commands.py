"""``sb3-edsac train`` / ``enjoy`` and :func:`register`: our algorithms, samplers and schedules put into rl_zoo3.

rl_zoo3 has no plugin hook (docs/library_facts.md): :func:`register` mutates ``rl_zoo3.ALGOS`` (and Optuna's
``HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``) in place and patches the zoo's schedule parsing; :func:`train` /
:func:`enjoy` then call ``rl_zoo3.train.train()`` / ``rl_zoo3.enjoy.enjoy()`` with a rewritten ``sys.argv``
(:func:`~sb3_edsac.harness.zoo.argv.prepare_argv`). rl_zoo3 is imported inside these functions only: it is the
optional ``zoo`` extra, and ``import sb3_edsac.harness.zoo`` must work without it.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator, Sequence
from typing import Any

from sb3_edsac.harness.driver_options import parse_driver_kwargs
from sb3_edsac.harness.registry import OUR_ALGORITHMS
from sb3_edsac.harness.warmup_drivers import WARMUP_DRIVERS
from sb3_edsac.harness.zoo import sampling, schedules
from sb3_edsac.harness.zoo.argv import has_flag, pop_option, prepare_argv
from sb3_edsac.harness.zoo.experiment import TrainRun, experiment_manager_class
from sb3_edsac.harness.zoo.resume import latest_checkpoint
from sb3_edsac.harness.zoo.run_record import write_run_record

__all__ = ["enjoy", "register", "train"]


@contextlib.contextmanager
def _replaced(owner: Any, name: str, value: Any) -> Iterator[None]:
    """Set ``owner.name = value`` for the duration of the block (``sys.argv``, ``rl_zoo3.train.ExperimentManager``).

    :param owner: a module or class
    :param name: the attribute
    :param value: its value inside the block (the previous one is restored on exit, also on an exception)
    :return: a context manager
    """
    saved = getattr(owner, name)
    setattr(owner, name, value)
    try:
        yield
    finally:
        setattr(owner, name, saved)


def register() -> None:
    """Register our algorithms, Optuna entries and the ``cos_`` schedules in rl_zoo3 (idempotent).

    :raises ImportError: when rl_zoo3 is missing, with the extra to install
    """
    try:  # optional extra (zoo)
        import rl_zoo3
        import rl_zoo3.exp_manager
        from rl_zoo3 import hyperparams_opt
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(f"the RL-Zoo commands need rl_zoo3: pip install 'sb3-edsac[zoo]' ({exc})") from exc
    rl_zoo3.ALGOS.update(OUR_ALGORITHMS)  # in place: train/enjoy/exp_manager share this dict
    sampling.install(hyperparams_opt.HYPERPARAMS_SAMPLER, hyperparams_opt.HYPERPARAMS_CONVERTER)
    schedules.install(rl_zoo3.exp_manager.ExperimentManager)


def _pop_positive(args: list[str], flag: str, unit: str) -> int | None:
    """Remove ``flag N`` from ``args`` and return ``N``, a positive integer.

    :param args: command-line arguments (modified in place)
    :param flag: the option
    :param unit: what ``N`` counts, for the error
    :return: ``N``, or ``None`` when the option is absent
    :raises SystemExit: naming the option and its value when ``N`` is not a positive integer
    """
    value = pop_option(args, flag)
    if value is None:
        return None
    if not value.isdigit() or int(value) < 1:
        raise SystemExit(f"{flag} {value!r}: expected a positive number of {unit}")
    return int(value)


def train(argv: Sequence[str]) -> int:
    """``sb3-edsac train``: rl_zoo3's train with our algorithms, configs, envs, schedules and unique run folders.

    Every zoo option works (``--algo --env -n --seed -f -params --eval-freq -optimize --storage ...``). Ours, stored
    in the run record: ``--run-key KEY`` (the grid runner finds finished runs by it) and ``--run-tag TAG`` (a label
    for a hyper-parameter override; analysis groups runs by algo and tag). ``--resume RUN_DIR`` continues the latest
    checkpoint of ``RUN_DIR`` (model, replay buffer, step counter and schedules) up to ``-n`` total steps, in a new
    run folder whose record names the checkpoint. ``--fixed-seed-eval EVERY`` evaluates the deterministic policy every
    ``EVERY`` env steps on the fixed-seed 500-step episodes of the learning benchmark (on the training env) and appends
    one line per evaluation to the run folder's ``evaluations.jsonl`` (read by ``sb3-edsac plot --fixed-seed``).
    ``--warmup-driver idm`` lets the IDM + MOBIL driver act for the model's first ``warmup_steps`` env steps (give them
    with ``--hyperparams warmup_steps:N``; :mod:`sb3_edsac.warmup`), and ``--driver-kwargs JSON`` gives that driver
    (and the label driver of ``driver_bc_coef``) other settings (:mod:`sb3_edsac.harness.driver_options`), stored in
    the run record. ``--keep-buffers K`` keeps only the ``K`` newest
    checkpoint replay buffers of the run folder (each holds the whole allocated ``buffer_size``: 260 MB per 100k
    transitions of ``edsac/Highway-v0``); every model checkpoint stays and the newest checkpoint stays resumable.

    :param argv: command-line arguments after ``train``
    :return: 0 on success
    :raises SystemExit: for ``--resume`` with ``-i`` / ``--trained-agent``, one of our options without a value, or a
        ``--fixed-seed-eval`` or ``--keep-buffers`` that is not a positive integer, or a ``--warmup-driver`` that is not one of
        :data:`~sb3_edsac.harness.warmup_drivers.WARMUP_DRIVERS`, or ``--driver-kwargs`` without ``--warmup-driver`` or
        with a bad setting
    """
    args = list(argv)
    command = ["sb3-edsac", "train", *args]
    run_key = pop_option(args, "--run-key")
    run_tag = pop_option(args, "--run-tag")
    resume = pop_option(args, "--resume")
    fixed_seed_every = _pop_positive(args, "--fixed-seed-eval", "env steps")
    keep_buffers = _pop_positive(args, "--keep-buffers", "replay buffers to keep")
    warmup_driver = pop_option(args, "--warmup-driver")
    if warmup_driver is not None and warmup_driver not in WARMUP_DRIVERS:
        raise SystemExit(f"--warmup-driver {warmup_driver!r}: expected one of {list(WARMUP_DRIVERS)}")
    driver_text = pop_option(args, "--driver-kwargs")
    driver_kwargs = None
    if driver_text is not None:
        if warmup_driver is None:
            raise SystemExit("--driver-kwargs: settings of the --warmup-driver, which is not given")
        try:
            driver_kwargs = parse_driver_kwargs(driver_text)
        except ValueError as exc:
            raise SystemExit(str(exc)) from None
    resumed_from = resume_buffer = None
    resumed_steps = 0
    if resume is not None:
        if has_flag(args, "-i", "--trained-agent"):
            raise SystemExit("--resume and -i/--trained-agent are exclusive")
        checkpoint, buffer, resumed_steps = latest_checkpoint(resume)
        args += ["-i", str(checkpoint)]
        resumed_from, resume_buffer = str(checkpoint), str(buffer) if buffer else None
    register()
    import rl_zoo3.train  # optional extra (zoo); register() above reports it missing

    zoo_args = prepare_argv("train", args)
    run = TrainRun(
        run_key=run_key,
        tag=run_tag or "",
        argv=zoo_args,
        command=command,
        resumed_from=resumed_from,
        resume_buffer=resume_buffer,
        resumed_steps=resumed_steps,
        fixed_seed_every=fixed_seed_every,
        warmup_driver=warmup_driver,
        driver_kwargs=driver_kwargs,
        keep_buffers=keep_buffers,
    )
    try:
        with (
            _replaced(rl_zoo3.train, "ExperimentManager", experiment_manager_class(run)),
            _replaced(sys, "argv", ["sb3-edsac train", *zoo_args]),
        ):
            rl_zoo3.train.train()
    except BaseException as exc:
        if run.run_dir is not None:
            write_run_record(run.run_dir, status="failed", error=f"{type(exc).__name__}: {exc}"[:2000])
        raise
    return 0


def enjoy(argv: Sequence[str]) -> int:
    """``sb3-edsac enjoy``: rl_zoo3's enjoy with our algorithms and envs registered.

    :param argv: command-line arguments after ``enjoy`` (e.g. ``--algo edsac --env edsac/Highway-v0 -f logs``)
    :return: 0 on success
    """
    register()
    import rl_zoo3.enjoy  # optional extra (zoo); register() above reports it missing

    with _replaced(sys, "argv", ["sb3-edsac enjoy", *prepare_argv("enjoy", argv)]):
        rl_zoo3.enjoy.enjoy()
    return 0
