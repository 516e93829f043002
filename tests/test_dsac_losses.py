"""The critic objective's gradients equal the closed forms of docs/dsac.md, for both variants."""

import pytest
import torch as th

from sb3_edsac.dsac.losses import bounded_target, critic_objective, gaussian_nll


def _tensors(n_critics: int, seed: int = 0):
    g = th.Generator().manual_seed(seed)
    batch = 7
    mu = (th.randn(batch, n_critics, generator=g, dtype=th.float64) * 3).requires_grad_(True)
    sigma = (th.rand(batch, n_critics, generator=g, dtype=th.float64) * 2 + 0.2).requires_grad_(True)
    y_q = th.randn(batch, 1, generator=g, dtype=th.float64) * 3
    y_z = y_q + th.randn(batch, 1, generator=g, dtype=th.float64) * 4
    return mu, sigma, y_q, y_z


def test_v1_gradients_match_closed_form():
    mu, sigma, y_q, y_z = _tensors(1)
    y_b, _ = bounded_target(y_z, mu, 2.0)
    loss = critic_objective(mu, sigma, y_q, y_b, grad_scaling=False)
    g_mu, g_sigma = th.autograd.grad(loss, [mu, sigma])
    n = mu.shape[0]
    m, s = mu.detach(), sigma.detach()
    # d/dmu (mu - y_q)^2 / (2 sg(sigma)^2) = (mu - y_q) / sigma^2
    assert th.allclose(g_mu, (m - y_q) / s**2 / n)
    # d/dsigma [(sg(mu) - y_b)^2 / (2 sigma^2) + log sigma] = -(mu - y_b)^2 / sigma^3 + 1 / sigma
    assert th.allclose(g_sigma, (-((m - y_b) ** 2) / s**3 + 1 / s) / n)


@pytest.mark.parametrize("eps", [0.1, 0.0])
def test_dsac_t_gradients_match_closed_form(eps):
    mu, sigma, y_q, y_z = _tensors(2, seed=1)
    sigma_bar = th.tensor([0.7, 1.9], dtype=th.float64)
    y_b, _ = bounded_target(y_z, mu, 3 * sigma_bar)
    loss = critic_objective(mu, sigma, y_q, y_b, grad_scaling=True, sigma_bar=sigma_bar, eps=eps)
    g_mu, g_sigma = th.autograd.grad(loss, [mu, sigma])
    n = mu.shape[0]
    m, s = mu.detach(), sigma.detach()
    w = sigma_bar**2 + eps
    assert th.allclose(g_mu, -w * (y_q - m) / (s**2 + eps) / n)
    assert th.allclose(g_sigma, -w * ((m - y_b) ** 2 - s**2) / (s**3 + eps) / n)


def test_dsac_t_needs_sigma_bar():
    mu, sigma, y_q, _ = _tensors(2)
    with pytest.raises(ValueError, match="sigma_bar"):
        critic_objective(mu, sigma, y_q, y_q.expand(-1, 2), grad_scaling=True)


def test_td_bound_clips_exactly_what_it_should():
    mu = th.tensor([[0.0, 1.0], [5.0, -2.0], [0.0, 0.0]])
    y_z = th.tensor([[12.0], [4.0], [-20.0]])
    bound = th.tensor([10.0, 3.0])  # per critic
    y_b, clipped = bounded_target(y_z, mu, bound)
    expected = th.tensor([[10.0, 4.0], [4.0, 1.0], [-10.0, -3.0]])
    assert th.equal(y_b, expected)
    assert clipped.tolist() == [[True, True], [False, True], [True, True]]
    # inside the bound the target is untouched
    y_b_wide, clipped_wide = bounded_target(y_z, mu, 100.0)
    assert th.equal(y_b_wide, y_z.expand(-1, 2))
    assert not clipped_wide.any()


def test_bounded_target_has_no_gradient_to_mu():
    mu = th.zeros(4, 1, requires_grad=True)
    y_b, _ = bounded_target(th.ones(4, 1) * 50, mu, 10.0)
    assert not y_b.requires_grad


def test_gaussian_nll_matches_torch_distribution():
    y, mu, sigma = th.randn(5, 1), th.randn(5, 2), th.rand(5, 2) + 0.5
    ref = -th.distributions.Normal(mu, sigma).log_prob(y).mean()
    assert th.allclose(gaussian_nll(y, mu, sigma), ref, atol=1e-6)
