"""Analysis of zoo logs: a tidy table, learning curves with 95% CIs, final-return tables, the paper's comparisons.

- :func:`load_runs`: ``<root>/<algo>/<env>_<N>/evaluations.npz`` -> one row per (run, evaluation) with columns
  algo, env, seed, tag, run, step, eval_return, eval_return_std, episode_length, n_episodes;
- :func:`load_fixed_seed_study`: the learning benchmark's ``<study>/seed_<k>/evaluations.jsonl`` -> the same columns;
- :func:`load_study`: a study file's comparisons, each at its budget;
- :func:`learning_curves`: mean over seeds and a two-sided 95% Student-t interval per step;
- :func:`final_table`: mean +- std over seeds and IQM with a 95% percentile-bootstrap interval;
- :func:`write_report` / ``sb3-edsac plot``: PNG/SVG figures and ``final_returns.md``.

Needs pandas and matplotlib (the ``zoo`` and ``notebooks`` extras); ``import sb3_edsac`` does not import this.
"""

from sb3_edsac.harness.analysis.loading import (
    TIDY_COLUMNS,
    final_returns,
    find_runs,
    load_fixed_seed_study,
    load_run,
    load_runs,
    load_study,
)
from sb3_edsac.harness.analysis.plot import COMPARISONS, LABELS, final_table, learning_curves, to_markdown, write_report
from sb3_edsac.harness.analysis.stats import bootstrap_ci, iqm, mean_ci, t_quantile

__all__ = [
    "COMPARISONS",
    "LABELS",
    "TIDY_COLUMNS",
    "bootstrap_ci",
    "final_returns",
    "final_table",
    "find_runs",
    "iqm",
    "learning_curves",
    "load_fixed_seed_study",
    "load_run",
    "load_runs",
    "load_study",
    "mean_ci",
    "t_quantile",
    "to_markdown",
    "write_report",
]
