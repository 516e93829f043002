"""Statistics over seeds: t-interval confidence bands, IQM with a percentile-bootstrap interval (numpy only).

Conventions (docs/library_facts.md):

- learning curves: mean over seeds with a two-sided 95% **Student-t interval** ``mean +- t(0.975, n-1) * sd / sqrt(n)``
  (``sd`` with ``ddof=1``); with n = 2 the multiplier is 12.7, so use >= 5 seeds for published curves;
- final-return tables: mean +- std over seeds (``ddof=1``) and the interquartile mean (IQM, the mean of the middle
  50% of the runs, Agarwal et al. 2021) with a 95% **percentile bootstrap** interval over seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["bootstrap_ci", "iqm", "mean_ci", "t_quantile"]


def _t_cdf(x: float, df: float) -> float:
    """Student-t CDF by Simpson integration of the density on [0, |x|] (accurate to ~1e-9 for the quantiles used)."""
    if x == 0.0:
        return 0.5
    log_c = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    n = 4000  # even
    grid = np.linspace(0.0, abs(x), n + 1)
    pdf = np.exp(log_c - (df + 1) / 2 * np.log1p(grid**2 / df))
    weights = np.ones(n + 1)
    weights[1:-1:2] = 4.0
    weights[2:-1:2] = 2.0
    area = float(np.dot(weights, pdf)) * (grid[1] - grid[0]) / 3.0
    return 0.5 + math.copysign(area, x)


def t_quantile(p: float, df: float) -> float:
    """Quantile of Student's t distribution (bisection on the CDF; exact forms for df = 1, 2).

    :param p: probability in (0, 1), e.g. 0.975 for a two-sided 95% interval
    :param df: degrees of freedom (> 0)
    :return: ``t`` with ``P(T <= t) = p``
    :raises ValueError: for ``p`` outside (0, 1) or ``df <= 0``
    """
    if not 0.0 < p < 1.0:
        raise ValueError(f"p={p!r}: expected a probability in (0, 1)")
    if df <= 0:
        raise ValueError(f"df={df!r}: expected > 0")
    if df == 1:
        return math.tan(math.pi * (p - 0.5))
    if df == 2:
        return (2 * p - 1) / math.sqrt(2 * p * (1 - p))
    if p < 0.5:
        return -t_quantile(1 - p, df)
    lo, hi = 0.0, 1.0
    while _t_cdf(hi, df) < p:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _t_cdf(mid, df) < p else (lo, mid)
    return 0.5 * (lo + hi)


def mean_ci(values: Sequence[float] | np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean and two-sided Student-t confidence interval over independent runs (seeds).

    :param values: one value per seed (NaNs are dropped)
    :param confidence: coverage of the interval (0.95: a 95% CI)
    :return: ``(mean, low, high)``; the bounds equal the mean for a single run and are NaN for none
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if x.size == 1:
        return mean, mean, mean
    half = t_quantile(0.5 + confidence / 2, x.size - 1) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return mean, mean - half, mean + half


def iqm(values: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50% of the values (25% trimmed from each end, as rliable).

    With n values, ``floor(0.25 n)`` are dropped from each side (n < 4: the plain mean).

    :param values: one value per run
    :return: the IQM (NaN for no finite value)
    """
    x = np.sort(np.asarray(values, dtype=float)[np.isfinite(np.asarray(values, dtype=float))])
    if x.size == 0:
        return math.nan
    cut = math.floor(0.25 * x.size)
    return float(x[cut : x.size - cut].mean())


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    statistic: str = "iqm",
    confidence: float = 0.95,
    n_boot: int = 2000,
    seed: int = 0,
) -> tuple[float, float, float]:
    """A statistic over runs and its percentile-bootstrap confidence interval (resampling runs with replacement).

    :param values: one value per run (seed)
    :param statistic: ``"iqm"`` or ``"mean"``
    :param confidence: coverage of the interval
    :param n_boot: bootstrap resamples
    :param seed: seed of the resampling generator (results are reproducible)
    :return: ``(estimate, low, high)``
    :raises ValueError: for an unknown ``statistic``
    """
    funcs = {"iqm": iqm, "mean": lambda v: float(np.mean(v))}
    if statistic not in funcs:
        raise ValueError(f"statistic={statistic!r}: expected one of {sorted(funcs)}")
    f = funcs[statistic]
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    estimate = f(x)
    rng = np.random.default_rng(seed)
    samples = x[rng.integers(0, x.size, size=(n_boot, x.size))]
    stats = np.array([f(row) for row in samples])
    alpha = (1.0 - confidence) / 2
    return estimate, float(np.quantile(stats, alpha)), float(np.quantile(stats, 1 - alpha))
