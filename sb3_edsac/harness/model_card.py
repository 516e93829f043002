"""``sb3-edsac bundle``: copy a trained run's final model (or one of its checkpoints) into a folder with its model card.

A checkpoint folder (the main job's ``models/edsac_highway/``) holds ``model.zip``, ``card.json`` (the
machine-readable model card: algo, env, seed, budget, wall time, the command, the machine, the settings, the
fixed-seed evaluation rerun from the zip and the IDM + MOBIL driver on the same seeds), ``MODEL_CARD.md`` and the
run's learning curve ``evaluations.jsonl``. Two kinds of run are bundled:

- ``sb3-edsac train ... --fixed-seed-eval N`` (the zoo layout: run record, ``<EnvName>.zip``, ``<EnvName>/config.yml``);
  the settings are the run's hyper-parameters that are plain keyword arguments of its algorithm;
- ``benchmarks/learning.py run`` seed folders (``config.json``, ``model.zip``).

The card's evaluation is rerun here from the copied zip (deterministic, float32 inference), so
``tests/test_bundled_model.py`` can replay it; the card never holds the training-time numbers of another model.

    sb3-edsac bundle logs/edsac/edsac-Highway-v0_1 --to models/edsac_highway --notes limits.md

``--checkpoint rl_model_<k>_steps.zip`` bundles that checkpoint of the run instead of its final model (the pick of
``sb3-edsac select``): the card's env steps, updates and wall time are the checkpoint's, its learning curve stops at
``k`` env steps, and the card names the file. SB3 saves a checkpoint before the training round of its step, and the
curve's record at ``k`` scores the policy after that round: close to the card's evaluation, not equal to it (for the
final model the two are equal).
"""

from __future__ import annotations

import argparse
import json
import platform
import shlex
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_edsac.harness.evaluation.fixed_seed import (
    EPISODE_STEPS,
    EVAL_SEEDS,
    EVALUATIONS_FILE,
    RUN_CONFIG_FILE,
    evaluate_fixed_seeds,
    read_evaluations,
)
from sb3_edsac.harness.registry import algo_class, init_keywords
from sb3_edsac.harness.zoo.resume import checkpoint_steps, run_checkpoints
from sb3_edsac.harness.zoo.run_folders import saved_hyperparams
from sb3_edsac.harness.zoo.run_record import read_run_record

__all__ = ["CARD_FILE", "CARD_TEXT_FILE", "CONSTANT_RATE_KEYS", "MODEL_FILE", "bundle_run", "main", "run_source"]

MODEL_FILE, CARD_FILE, CARD_TEXT_FILE = "model.zip", "card.json", "MODEL_CARD.md"
"""The files of a checkpoint folder (with the run's ``evaluations.jsonl``)."""
CONSTANT_RATE_KEYS = ("learning_rate", "critic_learning_rate", "actor_learning_rate", "ent_coef_learning_rate")
"""The DSAC / E-DSAC rates a learning-benchmark ``--lr`` constant sets (the encoder follows the critic's)."""


def _scalar(value: Any) -> bool:
    """Whether a hyper-parameter value is a plain JSON scalar or a list of them (a keyword a model card can hold and a
    learner reuse, e.g. ``warmup_noise_std: [0.3, 0.0]``)."""
    if isinstance(value, list | tuple):
        return all(isinstance(v, bool | int | float | str) for v in value)
    return isinstance(value, bool | int | float | str)


def run_source(run_dir: str | Path) -> dict[str, Any]:
    """What a run folder says about its final model: the zip, algo, env, seed, command and settings.

    :param run_dir: a ``sb3-edsac train`` run folder or a ``benchmarks/learning.py run`` seed folder
    :return: ``{"model", "algo", "env", "seed", "command", "settings", "driver"}``; ``settings`` are keyword arguments
        of the algorithm's constructor (what the main job's from-scratch run reuses), ``driver`` the run's
        ``--warmup-driver`` and its ``--driver-kwargs`` (``{"name": ..., "settings": {...}}``, ``None`` without one:
        a learner with a warm-up or driver labels needs it)
    :raises FileNotFoundError: when the folder is neither kind, or lacks its final model or fixed-seed evaluations
    """
    run_dir = Path(run_dir)
    if not read_evaluations(run_dir):
        raise FileNotFoundError(f"{run_dir}: no {EVALUATIONS_FILE} (train with --fixed-seed-eval to get a learning curve)")
    record = read_run_record(run_dir)
    if record is not None:
        saved = saved_hyperparams(run_dir)
        if saved is None or not (run_dir / f"{saved[0].parent.name}.zip").is_file():
            raise FileNotFoundError(f"{run_dir}: no final model <EnvName>.zip with <EnvName>/config.yml (did the run finish?)")
        params, hyper = saved
        accepted = init_keywords(algo_class(record["algo"]))
        skip = {"policy", "env", "seed", "buffer_size", "policy_kwargs", "verbose", "device"}
        settings = {
            k: list(v) if isinstance(v, tuple) else v
            for k, v in hyper.items()
            if k in accepted and k not in skip and _scalar(v)
        }
        command = record.get("command") or ["sb3-edsac", "train", *record.get("argv", [])]
        driver = record.get("warmup_driver")
        return {
            "model": run_dir / f"{params.parent.name}.zip",
            "algo": str(record["algo"]),
            "env": str(record["env"]),
            "seed": int(record["seed"]),
            "command": shlex.join(command),
            "settings": settings,
            "driver": None if driver is None else {"name": str(driver), "settings": dict(record.get("driver_kwargs") or {})},
        }
    config_file = run_dir / RUN_CONFIG_FILE
    if not config_file.is_file():
        raise FileNotFoundError(f"{run_dir}: neither a sb3-edsac train run folder nor a learning-benchmark seed folder")
    cfg = json.loads(config_file.read_text())
    keys = ("variant", "reward_scale", "learning_starts", "batch_size", "train_freq", "gradient_steps", "tau")
    settings = {k: cfg[k] for k in keys}
    settings["n_steps"] = cfg.get("n_steps", 1)
    if cfg["lr"] == "table2":
        raise ValueError(f"{run_dir}: lr 'table2' has per-optimizer cosine schedules; bundle a constant-rate run")
    settings.update(dict.fromkeys(CONSTANT_RATE_KEYS, float(cfg["lr"])))
    return {
        "model": run_dir / MODEL_FILE,
        "algo": str(cfg["algo"]),
        "env": "edsac/Highway-v0",
        "seed": int(cfg["seed"]),
        "command": str(cfg["command"]),
        "settings": settings,
        "driver": None,
    }


def _card_text(card: dict[str, Any], notes: str) -> str:
    """``MODEL_CARD.md`` of a card (the evaluation table next to the driver's, then ``notes``)."""
    ev, ref = card["evaluation"], card["reference_idm"]
    rows = "\n".join(
        f"| {s} | {r:.0f} | {f or '-'} | {v:.1f} | {n} | {rr:.0f} | {rf or '-'} |"
        for s, r, f, v, n, rr, rf in zip(
            *(ev[k] for k in ("seeds", "returns", "failures", "speed_kmh", "lengths")),
            ref["returns"],
            ref["failures"],
            strict=True,
        )
    )
    fails = sum(f is not None for f in ev["failures"])
    ref_fails = sum(f is not None for f in ref["failures"])
    driver = _driver_line(card)
    return f"""# Model card: {card["algo"]} on {card["env"]} (bundled checkpoint)

Trained by this project (`sb3_edsac`, {card["algo"]}: {card["algo_class"]}) on the calibrated `{card["env"]}` task.

- command: `{card["command"]}`
- seed {card["seed"]}, {card["env_steps"]} env steps, {card["updates"]} gradient updates, {card["wall_minutes"]:.0f} min wall
  time on {card["machine"]}
- settings (the paper-silent knobs of the learning benchmark, see BENCHMARKS.md): {json.dumps(card["settings"])}{driver}
- {_provenance(card)}; its learning curve is `{EVALUATIONS_FILE}`

## Evaluation (deterministic policy, {card["evaluation"]["episode_steps"]}-step episodes, fixed seeds; rerun from this zip)

| seed | return | failure | mean speed km/h | steps | IDM + MOBIL return | IDM + MOBIL failure |
|---|---|---|---|---|---|---|
{rows}

Mean return {np.mean(ev["returns"]):.0f} (IDM + MOBIL driver {np.mean(ref["returns"]):.0f}),
failures {fails}/{len(ev["seeds"])} (driver {ref_fails}), mean speed {np.mean(ev["speed_kmh"]):.1f} km/h
(driver {np.mean(ref["speed_kmh"]):.1f}).

`tests/test_bundled_model.py` replays the first episode of this table; `make run` evaluates the checkpoint with the
paper's behaviour protocol on both backends.
{notes}"""


def _driver_line(card: dict[str, Any]) -> str:
    """The card's line on the rule driver of the run's warm-up and driver labels (empty without one)."""
    driver = card.get("driver")
    if not driver:
        return ""
    tuned = f" with {json.dumps(driver['settings'], sort_keys=True)}" if driver["settings"] else " with the env's settings"
    flags = "(`--warmup-driver`, `--driver-kwargs`)"
    return f"\n- rule driver of the warm-up and the driver labels: `{driver['name']}`{tuned} {flags}"


def _provenance(card: dict[str, Any]) -> str:
    """The card's line on which weights of the run these are."""
    if card.get("checkpoint"):
        return f"the run's checkpoint `{card['checkpoint']}` (not its final model; the notes say how it was chosen)"
    return "the final model of the run (no checkpoint picking)"


def checkpoint_file(run_dir: str | Path, checkpoint: str | Path) -> Path:
    """The ``rl_model_<k>_steps.zip`` of a run that ``--checkpoint`` names (a file name in the run or a path to it).

    :param run_dir: the run folder
    :param checkpoint: the checkpoint's file name, or its path
    :return: the checkpoint's path
    :raises FileNotFoundError: when the run has no such checkpoint, naming the ones it has
    """
    run_dir, name = Path(run_dir), Path(checkpoint)
    path = name if name.is_file() else run_dir / name.name
    if not path.is_file() or path.resolve().parent != run_dir.resolve() or checkpoint_steps(path) is None:
        have = [p.name for _, p in run_checkpoints(run_dir)]
        raise FileNotFoundError(f"--checkpoint {checkpoint}: not a rl_model_<k>_steps.zip of {run_dir} (it has {have})")
    return path


def bundle_run(
    run_dir: str | Path,
    to: str | Path,
    notes: str = "",
    machine: str | None = None,
    checkpoint: str | Path | None = None,
) -> dict[str, Any]:
    """Copy ``run_dir``'s final model (or ``checkpoint``) and learning curve into ``to`` and write its model card.

    :param run_dir: a ``sb3-edsac train --fixed-seed-eval`` run folder or a learning-benchmark seed folder
    :param to: the checkpoint folder (created; its files are replaced)
    :param notes: markdown appended to ``MODEL_CARD.md`` (e.g. the behaviour-protocol limits)
    :param machine: what trained it (default: this machine's CPU, one torch thread of 2 shared vCPUs)
    :param checkpoint: a ``rl_model_<k>_steps.zip`` of the run to bundle instead of the final model (see
        :func:`checkpoint_file`); the learning curve and wall time stop at its ``k`` env steps
    :return: the card (also written to ``card.json``)
    """
    src = run_source(run_dir)
    model_file = src["model"] if checkpoint is None else checkpoint_file(run_dir, checkpoint)
    dst = Path(to)
    dst.mkdir(parents=True, exist_ok=True)
    shutil.copy(model_file, dst / MODEL_FILE)
    cls = algo_class(src["algo"])
    model = cls.load(dst / MODEL_FILE, device="cpu")
    # the run's own lines, cut at the bundled model (for the final model: the whole file, byte for byte)
    lines = (Path(run_dir) / EVALUATIONS_FILE).read_text().splitlines(keepends=True)
    kept = [x for x in lines if x.strip() and int(json.loads(x)["steps"]) <= model.num_timesteps]
    if not kept:
        raise ValueError(f"{run_dir}: no evaluation record at or before the bundled model's {model.num_timesteps} env steps")
    (dst / EVALUATIONS_FILE).write_text("".join(kept))
    records = [json.loads(x) for x in kept]
    if machine is None:
        with open("/proc/cpuinfo") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), platform.machine())
        machine = f"{cpu}, 1 torch thread of 2 shared vCPUs"
    card = {
        "algo": src["algo"],
        "algo_class": f"{cls.__module__}.{cls.__name__}",
        "env": src["env"],
        "seed": src["seed"],
        "env_steps": int(model.num_timesteps),
        "updates": int(getattr(model, "_n_updates", 0)),
        "wall_minutes": float(records[-1]["wall_s"]) / 60.0,
        "command": src["command"],
        "machine": machine,
        "settings": src["settings"],
        "driver": src["driver"],
        "evaluation": {"seeds": list(EVAL_SEEDS), "episode_steps": EPISODE_STEPS, **evaluate_fixed_seeds(model, EVAL_SEEDS)},
        "reference_idm": evaluate_fixed_seeds("idm", EVAL_SEEDS),
        "python": platform.python_version(),
        "torch": __import__("torch").__version__,
        "source": str(run_dir),
        "checkpoint": None if checkpoint is None else model_file.name,
    }
    (dst / CARD_FILE).write_text(json.dumps(card, indent=1))
    (dst / CARD_TEXT_FILE).write_text(_card_text(card, notes))
    return card


def main(argv: Sequence[str] | None = None) -> int:
    """``sb3-edsac bundle RUN_DIR --to DIR [--notes FILE] [--checkpoint ZIP]``.

    :param argv: command-line arguments after ``bundle``
    :return: 0 on success
    """
    ap = argparse.ArgumentParser(
        prog="sb3-edsac bundle", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("run_dir", help="a sb3-edsac train --fixed-seed-eval run folder (or a learning-benchmark seed folder)")
    ap.add_argument("--to", required=True, help="checkpoint folder, e.g. models/edsac_highway")
    ap.add_argument("--notes", help="markdown file appended to MODEL_CARD.md")
    ap.add_argument(
        "--checkpoint", help="bundle this rl_model_<k>_steps.zip of the run instead of its final model (sb3-edsac select)"
    )
    args = ap.parse_args(argv)
    notes = Path(args.notes).read_text() if args.notes else ""
    try:
        card = bundle_run(args.run_dir, args.to, notes=notes, checkpoint=args.checkpoint)
    except FileNotFoundError as exc:
        ap.error(str(exc))
    ev = card["evaluation"]
    print(
        f"bundled {card['algo']} ({card['env_steps']} env steps, seed {card['seed']}) into {args.to}: mean return "
        f"{np.mean(ev['returns']):.0f}, failures {sum(f is not None for f in ev['failures'])}/{len(ev['seeds'])}"
    )
    return 0
