"""DSAC critic losses as pure tensor functions (docs/dsac.md), so their gradients can be tested directly.

Shapes: ``mu``, ``sigma`` are ``(batch, n_critics)``; targets broadcast against them (``(batch, 1)``); ``bound`` and
``sigma_bar`` are scalars or ``(n_critics,)``. Returns are in the reward's units.
"""

from __future__ import annotations

import math

import torch as th

__all__ = ["bounded_target", "critic_objective", "gaussian_nll", "risk_adjusted_value"]

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def risk_adjusted_value(mu: th.Tensor, sigma: th.Tensor, risk_coef: float) -> th.Tensor:
    """The score the policy climbs, ``min_i (mu_i - risk_coef sigma_i)``, ``(batch, 1)``.

    ``risk_coef`` 0 is the papers' risk-neutral ``min_i mu_i`` (sigma is then not read, so it stays exact); k > 0 is the
    Gaussian return's quantile k standard deviations below its mean, the minimum over the twin critics.

    :param mu: critic means, ``(batch, n_critics)``
    :param sigma: critic standard deviations, same shape
    :param risk_coef: k >= 0, in critic standard deviations
    """
    value = mu - risk_coef * sigma if risk_coef else mu
    return value.min(dim=1, keepdim=True).values


def bounded_target(y_z: th.Tensor, mu: th.Tensor, bound: th.Tensor | float) -> tuple[th.Tensor, th.Tensor]:
    """The TD-bounded target ``y_b = sg(mu) + clip(y_z - sg(mu), -b, b)`` and the mask of clipped entries.

    :param y_z: sampled soft-return target, ``(batch, 1)``
    :param mu: current critic means, ``(batch, n_critics)``
    :param bound: TD bound ``b`` (> 0), scalar or per critic
    :return: ``(y_b, clipped)`` with ``clipped`` a boolean tensor of where ``|y_z - mu| > b``
    """
    mu_d = mu.detach()
    b = th.as_tensor(bound, dtype=mu_d.dtype, device=mu_d.device)
    diff = y_z - mu_d
    return mu_d + th.clamp(diff, -b, b), diff.abs() > b


def critic_objective(
    mu: th.Tensor,
    sigma: th.Tensor,
    y_q: th.Tensor,
    y_b: th.Tensor,
    grad_scaling: bool = False,
    sigma_bar: th.Tensor | None = None,
    eps: float = 0.1,
) -> th.Tensor:
    """The critic objective minimised by DSAC, summed over critics and averaged over the batch.

    Without ``grad_scaling`` (DSAC-v1): ``mean[(mu - y_q)^2 / (2 sg(sigma)^2) + (sg(mu) - y_b)^2 / (2 sigma^2) + log sigma]``.

    With ``grad_scaling`` (DSAC-T, variance-based gradient adjustment) a surrogate whose gradients are
    ``dL/dmu = -(sigma_bar^2 + eps)(y_q - mu) / (sigma^2 + eps)`` and
    ``dL/dsigma = -(sigma_bar^2 + eps)((mu - y_b)^2 - sigma^2) / (sigma^3 + eps)`` (each divided by the batch size).

    :param mu: critic means with gradient, ``(batch, n_critics)``
    :param sigma: critic standard deviations with gradient, ``(batch, n_critics)``
    :param y_q: target of the mean (sampled in v1, expected in DSAC-T), ``(batch, 1)``
    :param y_b: TD-bounded target of the std term, ``(batch, n_critics)``
    :param grad_scaling: use DSAC-T's gradient adjustment
    :param sigma_bar: running mean sigma per critic ``(n_critics,)``, required with ``grad_scaling``
    :param eps: the adjustment's epsilon
    :return: scalar objective
    """
    mu_d, sigma_d = mu.detach(), sigma.detach()
    if grad_scaling:
        if sigma_bar is None:
            raise ValueError("grad_scaling=True needs sigma_bar (the running mean sigma per critic)")
        weight = sigma_bar.detach() ** 2 + eps
        g_mu = (y_q - mu_d) / (sigma_d**2 + eps)
        g_sigma = ((mu_d - y_b) ** 2 - sigma_d**2) / (sigma_d**3 + eps)
        return (weight * (-g_mu * mu - g_sigma * sigma)).mean(dim=0).sum()
    per_sample = (mu - y_q) ** 2 / (2 * sigma_d**2) + (mu_d - y_b) ** 2 / (2 * sigma**2) + th.log(sigma)
    return per_sample.mean(dim=0).sum()


def gaussian_nll(y: th.Tensor, mu: th.Tensor, sigma: th.Tensor) -> th.Tensor:
    """Mean negative log-likelihood of ``y`` under ``N(mu, sigma^2)`` (nats), for logging.

    :param y: observed targets, broadcastable to ``mu``
    :param mu: means
    :param sigma: standard deviations (> 0)
    :return: scalar NLL
    """
    return (_HALF_LOG_2PI + th.log(sigma) + (y - mu) ** 2 / (2 * sigma**2)).mean()
