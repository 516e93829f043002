"""``sb3-edsac`` console script (also ``python -m sb3_edsac``).

Subcommands::

    sb3-edsac train    ...   # rl_zoo3 train + our algorithms/configs/envs/cos_ schedules (sb3_edsac.harness.zoo.train)
    sb3-edsac enjoy    ...   # rl_zoo3 enjoy + our algorithms/envs (sb3_edsac.harness.zoo.enjoy)
    sb3-edsac grid     ...   # algos x envs x seeds as independent zoo runs on Ray (sb3_edsac.harness.grid.main)
    sb3-edsac plot     ...   # learning curves, final-return tables from zoo logs (sb3_edsac.harness.analysis.plot.main)
    sb3-edsac evaluate ...   # sb3_edsac.harness.evaluation.cli.main
    sb3-edsac export   ...   # sb3_edsac.harness.export.main
    sb3-edsac select   ...   # a run's checkpoint chosen by protocol episodes on held-out seeds (...evaluation.selection)
    sb3-edsac bundle   ...   # a run's final model (or --checkpoint) + model card into a checkpoint folder (...model_card)

Everything after the subcommand is passed on unchanged; ``sb3-edsac <cmd> --help`` shows that command's options.
Every target is imported only when its subcommand runs, so ``sb3-edsac --help`` needs neither rl_zoo3 nor Ray.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

__all__ = ["COMMANDS", "main"]

#: subcommand -> (``module:function`` taking ``argv`` and returning an exit code, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "train": ("sb3_edsac.harness.zoo:train", "train with rl_zoo3 (all zoo options; configs from zoo_configs/)"),
    "enjoy": ("sb3_edsac.harness.zoo:enjoy", "run a trained agent with rl_zoo3's enjoy"),
    "grid": ("sb3_edsac.harness.grid:main", "algos x envs x seeds as zoo runs on Ray, resumable, tidy results table"),
    "plot": ("sb3_edsac.harness.analysis.plot:main", "learning curves (mean, 95% CI) and final-return tables from zoo logs"),
    "evaluate": ("sb3_edsac.harness.evaluation.cli:main", "evaluate trained policies (sb3_edsac.harness.evaluation)"),
    "export": ("sb3_edsac.harness.export:main", "export a trained policy (sb3_edsac.harness.export)"),
    "select": (
        "sb3_edsac.harness.evaluation.selection:main",
        "choose a run's checkpoint by behaviour-protocol episodes on held-out seeds",
    ),
    "bundle": ("sb3_edsac.harness.model_card:main", "a run's final model (or a checkpoint) with its model card into a folder"),
}


def _usage() -> str:
    """:return: the top-level usage text (one line per subcommand)"""
    lines = ["usage: sb3-edsac <command> [options]", "", "commands:"]
    lines += [f"  {name:<9} {help_}" for name, (_, help_) in COMMANDS.items()]
    lines += ["", "sb3-edsac <command> --help shows the options of one command."]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Dispatch to a subcommand.

    :param argv: arguments without the program name (default: ``sys.argv[1:]``)
    :return: the exit code (0 success, 2 usage error or missing module)
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0 if args else 2
    command, rest = args[0], args[1:]
    if command not in COMMANDS:
        print(f"sb3-edsac: unknown command {command!r}; expected one of {', '.join(COMMANDS)}\n\n{_usage()}", file=sys.stderr)
        return 2
    target = COMMANDS[command][0]
    module_name, func_name = target.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        # Only a missing target module is a "not available" error; a missing dependency inside it is re-raised.
        if exc.name is not None and (module_name == exc.name or module_name.startswith(exc.name + ".")):
            print(f"sb3-edsac {command}: {module_name} is not available in this installation ({exc})", file=sys.stderr)
            return 2
        raise
    result = getattr(module, func_name)(rest)
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
