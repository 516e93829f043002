"""Learning curves and final-return tables from zoo logs; the ``sb3-edsac plot`` command.

- curves: at each evaluation step, the mean over seeds of the per-evaluation mean return, with a two-sided 95%
  Student-t interval over seeds (:func:`sb3_edsac.harness.analysis.stats.mean_ci`); only steps that every seed of a group
  reached are drawn, so the band never mixes different seed counts;
- tables: per (env, algo), the final return of each run (mean of its last ``--last-k`` evaluations), then
  mean +- std over seeds and the IQM with a 95% percentile-bootstrap interval over seeds;
- comparisons (arXiv 2109.05540): ``paper`` = E-DSAC (M in [1, N]) vs E-DSAC (M = 6) vs DSAC on U_FP (Sec. V,
  Fig. of returns); ``extension`` = E-DSAC vs E-SAC / E-TD3 / E-DDPG (Appendix); ``baselines`` = E-DSAC vs DSAC,
  SAC, TQC; ``all`` = every algorithm found.

Usage::

    sb3-edsac plot -f logs -o figures                       # every comparison with >= 1 algorithm in the logs
    sb3-edsac plot -f logs -o figures --comparison paper --env edsac/Highway-v0 --format png svg --last-k 3
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import pandas as pd

from sb3_edsac.harness.analysis.loading import TIDY_COLUMNS, final_returns, load_fixed_seed_study, load_runs, load_study
from sb3_edsac.harness.analysis.stats import bootstrap_ci, mean_ci

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure, SubFigure

__all__ = [
    "CI_LABEL",
    "COMPARISONS",
    "LABELS",
    "final_table",
    "learning_curves",
    "main",
    "plot_comparison",
    "to_markdown",
    "write_report",
]

#: Display names of the zoo algorithm keys (the paper's names).
LABELS: dict[str, str] = {
    "edsac": "E-DSAC (M in [1, N])",
    "edsac_m6": "E-DSAC (M = 6)",
    "dsac": "DSAC",
    "esac": "E-SAC",
    "etd3": "E-TD3",
    "eddpg": "E-DDPG",
    "sac": "SAC",
    "tqc": "TQC",
}
#: The paper's comparisons: name -> algorithm keys (drawn with whichever are present).
COMPARISONS: dict[str, list[str]] = {
    "paper": ["edsac", "edsac_m6", "dsac"],
    "extension": ["edsac", "esac", "etd3", "eddpg"],
    "baselines": ["edsac", "dsac", "sac", "tqc"],
}
#: What the band is, for captions and legends.
CI_LABEL = "mean over seeds, band: 95% Student-t CI"
_GROUP = ["env", "algo", "tag"]


def _label(algo: str, tag: str) -> str:
    name = LABELS.get(algo, algo)
    return f"{name} [{tag}]" if tag else name


def learning_curves(table: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """Mean return over seeds per evaluation step with a Student-t interval.

    :param table: tidy table (:func:`sb3_edsac.harness.analysis.loading.load_runs`)
    :param confidence: interval coverage
    :return: columns env, algo, tag, step, n (seeds), mean, ci_low, ci_high
    """
    rows = []
    for (env, algo, tag), group in table.groupby(_GROUP, sort=True, dropna=False):
        n_runs = group["run"].nunique()
        for step, at_step in group.groupby("step", sort=True):
            if at_step["run"].nunique() < n_runs:
                continue  # a step not every seed reached
            mean, low, high = mean_ci(at_step["eval_return"].to_numpy(), confidence)
            rows.append(
                {
                    "env": env,
                    "algo": algo,
                    "tag": tag,
                    "step": int(cast(int, step)),  # a groupby key: pandas-stubs types it as any Scalar
                    "n": int(n_runs),
                    "mean": mean,
                    "ci_low": low,
                    "ci_high": high,
                }
            )
    return pd.DataFrame(rows, columns=["env", "algo", "tag", "step", "n", "mean", "ci_low", "ci_high"])


def final_table(finals: pd.DataFrame, n_boot: int = 2000, seed: int = 0) -> pd.DataFrame:
    """Final-return statistics per (env, algo, tag): mean +- std over seeds, IQM with a bootstrap 95% CI.

    :param finals: one row per run (:func:`sb3_edsac.harness.analysis.loading.final_returns`)
    :param n_boot: bootstrap resamples for the IQM interval
    :param seed: bootstrap seed
    :return: columns env, algo, tag, n, mean, std, iqm, iqm_low, iqm_high
    """
    rows = []
    for (env, algo, tag), group in finals.groupby(_GROUP, sort=True, dropna=False):
        x = group["final_return"].to_numpy(dtype=float)
        est, low, high = bootstrap_ci(x, "iqm", n_boot=n_boot, seed=seed)
        rows.append(
            {
                "env": env,
                "algo": algo,
                "tag": tag,
                "n": int(x.size),
                "mean": float(x.mean()),
                "std": float(x.std(ddof=1)) if x.size > 1 else math.nan,
                "iqm": est,
                "iqm_low": low,
                "iqm_high": high,
            }
        )
    return pd.DataFrame(rows, columns=["env", "algo", "tag", "n", "mean", "std", "iqm", "iqm_low", "iqm_high"])


def to_markdown(stats: pd.DataFrame) -> str:
    """A Markdown table of :func:`final_table` (no extra dependency).

    :param stats: output of :func:`final_table`
    :return: the table text
    """
    lines = ["| env | algorithm | seeds | final return (mean +- std) | IQM [95% bootstrap CI] |", "|---|---|---|---|---|"]
    row: Any  # a final_table row: pandas-stubs types its fields as any Scalar, not the columns' str/int/float
    for row in stats.itertuples(index=False):
        std = "n/a" if math.isnan(row.std) else f"{row.std:.2f}"
        lines.append(
            f"| {row.env} | {_label(row.algo, row.tag)} | {row.n} | {row.mean:.2f} +- {std} | "
            f"{row.iqm:.2f} [{row.iqm_low:.2f}, {row.iqm_high:.2f}] |"
        )
    return "\n".join(lines) + "\n"


def plot_comparison(
    curves: pd.DataFrame,
    env: str,
    algos: Sequence[str],
    title: str,
    ax: Axes | None = None,
    ylim: tuple[float, float] | None = None,
) -> Figure | SubFigure:
    """Draw the learning curves of ``algos`` on ``env``: mean line, 95% CI band, legend with the seed count.

    :param curves: output of :func:`learning_curves`
    :param env: env id to draw
    :param algos: algorithm keys, in legend order (missing ones are skipped)
    :param title: axes title
    :param ax: a matplotlib axes (default: a new figure)
    :param ylim: return axis limits (e.g. to look past a deep early dip); ``None``: matplotlib's
    :return: the matplotlib figure (the axes' figure or subfigure when ``ax`` is given)
    """
    import matplotlib.pyplot as plt  # optional (notebooks/eval extra): only plotting needs it

    fig: Figure | SubFigure
    if ax is None:
        fig, ax = plt.subplots(figsize=(7.0, 4.2), constrained_layout=True)
    else:
        fig = ax.figure
    sub = curves[curves["env"] == env]
    for algo in algos:
        for tag, group in sub[sub["algo"] == algo].groupby("tag", sort=True, dropna=False):
            group = group.sort_values("step")
            label = f"{_label(algo, tag)} (n={int(group['n'].max())})"
            (line,) = ax.plot(group["step"], group["mean"], label=label, lw=1.8)
            ax.fill_between(
                group["step"],
                group["ci_low"],
                group["ci_high"],
                color=line.get_color(),
                alpha=0.2,
                lw=0,
            )
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation return (sum of rewards per episode)")
    ax.set_title(f"{title} on {env}\n{CI_LABEL}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    if ylim is not None:
        ax.set_ylim(*ylim)
    return fig


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "-" for c in text)


def write_report(
    table: pd.DataFrame,
    out_dir: str | Path,
    comparisons: Sequence[str] = ("paper", "extension", "baselines", "all"),
    formats: Sequence[str] = ("png", "svg"),
    last_k: int = 1,
    n_boot: int = 2000,
    ylim: tuple[float, float] | None = None,
) -> list[Path]:
    """Write figures (one per comparison and env), ``final_returns.md``, ``curves.csv`` and ``results.csv``.

    :param table: tidy table
    :param out_dir: output folder (created)
    :param comparisons: names from :data:`COMPARISONS` or ``"all"``; comparisons with no algorithm present are skipped
    :param formats: figure formats for matplotlib (``png``, ``svg``, ``pdf``)
    :param last_k: evaluations averaged per run for the final return
    :param n_boot: bootstrap resamples
    :param ylim: return axis limits of the figures (``None``: automatic)
    :return: the files written
    :raises ValueError: for an empty table or an unknown comparison
    """
    import matplotlib  # optional (notebooks/eval extra): only plotting needs it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if table.empty:
        raise ValueError("no evaluations found: run training with --eval-freq > 0 (evaluations.npz) first")
    unknown = [c for c in comparisons if c not in COMPARISONS and c != "all"]
    if unknown:
        raise ValueError(f"unknown comparison(s) {unknown}; expected some of {[*COMPARISONS, 'all']}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    curves = learning_curves(table)
    stats = final_table(final_returns(table, last_k), n_boot=n_boot)
    present = sorted(table["algo"].unique(), key=lambda a: (list(LABELS).index(a) if a in LABELS else len(LABELS), a))
    for env in sorted(table["env"].dropna().unique()):
        env_algos = [a for a in present if ((table["env"] == env) & (table["algo"] == a)).any()]
        for name in comparisons:
            algos = env_algos if name == "all" else [a for a in COMPARISONS[name] if a in env_algos]
            if not algos or (name != "all" and len(algos) < 2 and len(comparisons) > 1):
                continue  # nothing to compare in this log set
            title = {
                "paper": "E-DSAC vs DSAC (fixed permutation)",
                "extension": "Encoding RL algorithms",
                "baselines": "E-DSAC vs baselines",
                "all": "All algorithms",
            }[name]
            fig = cast("Figure", plot_comparison(curves, env, algos, title, ylim=ylim))  # no ax given: a new Figure
            for fmt in formats:
                path = out / f"curves_{name}_{_slug(env)}.{fmt}"
                fig.savefig(path, dpi=150)
                written.append(path)
            plt.close(fig)
    md = out / "final_returns.md"
    md.write_text(
        f"Final return per run = mean of its last {last_k} evaluation(s) (each the mean of the evaluation episodes); "
        "mean +- std over seeds (ddof=1); IQM = mean of the middle 50% of runs, 95% percentile bootstrap over seeds "
        f"({n_boot} resamples).\n\n" + to_markdown(stats)
    )
    curves.to_csv(out / "curves.csv", index=False)
    table.to_csv(out / "results.csv", index=False)
    written += [md, out / "curves.csv", out / "results.csv"]
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """``sb3-edsac plot``: figures and a Markdown table from zoo log folders.

    :param argv: command-line arguments (see ``sb3-edsac plot --help``)
    :return: 0 on success, 1 when no evaluation was found
    """
    parser = argparse.ArgumentParser(
        prog="sb3-edsac plot", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("-f", "--folder", nargs="*", default=["logs"], help="zoo log folder(s) (the -f of train)")
    parser.add_argument("-o", "--output", default="figures", help="output folder")
    parser.add_argument("--algo", nargs="+", default=None, help="only these algorithm keys")
    parser.add_argument("--env", nargs="+", default=None, help="only these env ids")
    parser.add_argument(
        "--comparison",
        nargs="+",
        default=["paper", "extension", "baselines", "all"],
        choices=[*COMPARISONS, "all"],
        help="which comparisons to draw",
    )
    parser.add_argument("--format", nargs="+", default=["png", "svg"], help="figure formats")
    parser.add_argument("--last-k", type=int, default=1, help="evaluations averaged per run for the final return")
    parser.add_argument("--n-boot", type=int, default=2000, help="bootstrap resamples for the IQM interval")
    parser.add_argument("--include-unfinished", action="store_true", help="also use failed/interrupted runs")
    parser.add_argument(
        "--fixed-seed",
        nargs="+",
        default=[],
        metavar="[TAG=]FOLDER",
        help="also learning-benchmark studies (benchmarks/learning.py run --out FOLDER); TAG labels the curve",
    )
    parser.add_argument(
        "--max-step", type=int, default=None, help="drop evaluations after this env step (compare runs at one budget)"
    )
    parser.add_argument(
        "--study", default=None, help="a study file (runs.json): each of its comparisons into <output>/<name>/"
    )
    parser.add_argument(
        "--ylim", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"), help="return axis limits of the figures"
    )
    args = parser.parse_args(list(argv) if argv is not None else None)
    ylim = tuple(args.ylim) if args.ylim else None
    if args.study is not None:
        for name, study_table in load_study(args.study).items():
            out = Path(args.output) / name
            drawn = [name] if name in COMPARISONS else ["all"]  # a study's own comparison: every algorithm it holds
            files = write_report(study_table, out, drawn, args.format, args.last_k, args.n_boot, ylim)
            print(f"## {name}\n\n" + (out / "final_returns.md").read_text())
            print("wrote:\n  " + "\n  ".join(str(f) for f in files))
        return 0
    frames = [load_runs(args.folder, args.algo, args.env, include_unfinished=args.include_unfinished)]
    for spec in args.fixed_seed:
        tag, _, folder = spec.rpartition("=")
        frames.append(load_fixed_seed_study(folder, tag=tag))
    frames = [f for f in frames if len(f)]
    table = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=TIDY_COLUMNS)
    if args.algo is not None:
        table = table[table["algo"].isin(args.algo)].reset_index(drop=True)
    if args.max_step is not None:
        table = table[table["step"] <= args.max_step].reset_index(drop=True)
    if table.empty:
        print(f"sb3-edsac plot: no evaluations.npz under {args.folder} (train with --eval-freq > 0)")
        return 1
    files = write_report(table, args.output, args.comparison, args.format, args.last_k, args.n_boot, ylim)
    print((Path(args.output) / "final_returns.md").read_text())
    print("wrote:\n  " + "\n  ".join(str(f) for f in files))
    return 0
