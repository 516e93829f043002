"""The zoo command line: what ``sb3-edsac train`` / ``enjoy`` add to the user's arguments, and the flag helpers.

:func:`prepare_argv` adds ``--gym-packages edsac_envs``, our ``--conf-file``, ``--vec-env subproc`` for the envs that
allow one instance per process, and on the ``edsac/`` envs the paper's evaluation protocol and a checkpoint period,
each only when the user did not give that option.
"""

from __future__ import annotations

from collections.abc import Sequence

from sb3_edsac.harness.zoo.configs import find_config

__all__ = [
    "DEFAULT_SAVE_FREQ",
    "ENV_PACKAGE",
    "ONE_PER_PROCESS_ENVS",
    "PAPER_EVAL_EPISODES",
    "PAPER_EVAL_FREQ",
    "flag_value",
    "has_flag",
    "pop_option",
    "prepare_argv",
]

#: The gymnasium package the zoo must import (``--gym-packages``).
ENV_PACKAGE = "edsac_envs"
#: Env ids that allow one instance per process (libsumo): ``train`` runs them in ``SubprocVecEnv`` by default.
ONE_PER_PROCESS_ENVS: tuple[str, ...] = ("edsac/SumoHighway-v0",)
#: The paper's evaluation protocol (Sec. V-D): every 20000 iterations, mean return of 5 episodes.
PAPER_EVAL_FREQ = 20000
PAPER_EVAL_EPISODES = 5
#: Checkpoint period (env steps) on the ``edsac/`` envs when ``--save-freq`` is not given.
DEFAULT_SAVE_FREQ = 100_000


def has_flag(argv: Sequence[str], *flags: str) -> bool:
    """Whether one of ``flags`` is given, as ``--flag value`` or ``--flag=value``.

    :param argv: command-line arguments
    :param flags: spellings of one option (``"-optimize", "--optimize-hyperparameters"``)
    :return: ``True`` when present
    """
    return any(a == f or a.startswith(f + "=") for a in argv for f in flags)


def flag_value(argv: Sequence[str], *flags: str) -> str | None:
    """The value of the first occurrence of one of ``flags``.

    :param argv: command-line arguments
    :param flags: spellings of one option
    :return: the value after ``--flag`` or after ``--flag=``; ``None`` when absent (or last without a value)
    """
    for i, a in enumerate(argv):
        for f in flags:
            if a == f and i + 1 < len(argv):
                return argv[i + 1]
            if a.startswith(f + "="):
                return a.split("=", 1)[1]
    return None


def pop_option(argv: list[str], flag: str) -> str | None:
    """Remove ``flag VALUE`` from ``argv`` (our options, which the zoo's parser does not know).

    :param argv: command-line arguments (modified in place)
    :param flag: the option, written ``flag VALUE``
    :return: the value, or ``None`` when the option is absent
    :raises SystemExit: when the flag is last, without a value
    """
    if flag in argv:
        i = argv.index(flag)
        if i + 1 >= len(argv):
            raise SystemExit(f"{flag} needs a value")
        value = argv[i + 1]
        del argv[i : i + 2]
        return value
    return None


def prepare_argv(command: str, argv: Sequence[str]) -> list[str]:
    """The zoo command line for ``train`` / ``enjoy``: adds ``--gym-packages``, ``--conf-file``, eval protocol.

    :param command: ``"train"`` or ``"enjoy"``
    :param argv: the user's arguments (without the subcommand)
    :return: the arguments for the zoo (without the program name)
    """
    args = list(argv)
    if has_flag(args, "--gym-packages"):
        i = args.index("--gym-packages") if "--gym-packages" in args else -1
        if i >= 0 and ENV_PACKAGE not in args[i + 1 :]:
            args[i + 1 : i + 1] = [ENV_PACKAGE]
    else:
        args += ["--gym-packages", ENV_PACKAGE]
    if command == "train":
        algo = flag_value(args, "--algo")
        if algo and not has_flag(args, "--conf-file", "-conf"):
            path = find_config(algo)
            if path is not None:
                args += ["--conf-file", str(path)]
        env = flag_value(args, "--env") or ""
        if env in ONE_PER_PROCESS_ENVS and not has_flag(args, "--vec-env"):
            # libsumo: one simulation per process, and the zoo builds a train and an eval env -> one subprocess each
            args += ["--vec-env", "subproc"]
        if env.startswith("edsac/") and not has_flag(args, "-optimize", "--optimize-hyperparameters"):
            if not has_flag(args, "--eval-freq"):
                args += ["--eval-freq", str(PAPER_EVAL_FREQ)]
            if not has_flag(args, "--eval-episodes"):
                args += ["--eval-episodes", str(PAPER_EVAL_EPISODES)]
            if not has_flag(args, "--save-freq"):
                args += ["--save-freq", str(DEFAULT_SAVE_FREQ)]
    return args
