"""The information-gain estimators against brute force, on synthetic ensembles of Gaussians.

Each member e is a Gaussian over trajectories, N(mu_e, sigma^2 I) in D dimensions; the posterior over
members is uniform (the ensemble itself). Then the true mutual information is
I = (1/E) sum_i E_{tau ~ p_i}[log p_i(tau) - log (1/E) sum_j p_j(tau)], computed by a large Monte Carlo.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ai_agent.objectives import lautum_information, mutual_information


def _log_lik(samples: torch.Tensor, means: torch.Tensor, sigma: float, clamp: float | None = None) -> torch.Tensor:
    """log_lik[j, i, n] = sum_d log N(samples[i, n, d]; means[j, d], sigma^2), per-dimension floor ``clamp``."""
    z = (samples.unsqueeze(0) - means.view(means.shape[0], 1, 1, -1)) / sigma
    log_p = -0.5 * z**2 - math.log(sigma) - 0.5 * math.log(2 * math.pi)
    if clamp is not None:
        log_p = log_p.clamp_min(clamp)
    return log_p.sum(-1)


def _draw(means: torch.Tensor, sigma: float, n: int, gen: torch.Generator) -> torch.Tensor:
    """n draws of one sample per member: [E, n, D]."""
    return means.unsqueeze(1) + sigma * torch.randn(means.shape[0], n, means.shape[1], generator=gen, dtype=means.dtype)


def _reference(log_lik: np.ndarray, estimator: str) -> np.ndarray:
    """The same formulas, one double loop per candidate, in float64."""
    e, _, n = log_lik.shape
    out = np.zeros(n)
    for c in range(n):
        total = 0.0
        for i in range(e):
            if estimator == "lautum":
                marginal = math.log(sum(math.exp(log_lik[k, i, c]) for k in range(e)) / e)
                for j in range(e):
                    total += (marginal - log_lik[j, i, c]) / e
            else:
                others = [j for j in range(e) if estimator == "mi_own" or j != i]
                inner = math.log(sum(math.exp(log_lik[j, i, c]) for j in others) / len(others))
                total += log_lik[i, i, c] - inner
        out[c] = total / e
    return out


def _true_mutual_information(means: torch.Tensor, sigma: float, n: int = 200_000) -> float:
    gen = torch.Generator().manual_seed(123)
    ll = _log_lik(_draw(means, sigma, n, gen), means, sigma)
    own = torch.diagonal(ll).T  # [E, n]
    marginal = torch.logsumexp(ll, dim=0) - math.log(means.shape[0])
    return float((own - marginal).mean())


@pytest.mark.parametrize("estimator", ["mi_loo", "mi_own", "lautum"])
def test_vectorized_equals_double_loop_reference(estimator: str) -> None:
    gen = torch.Generator().manual_seed(0)
    means = torch.randn(5, 3, generator=gen, dtype=torch.float64)
    ll = _log_lik(_draw(means, 0.7, 16, gen), means, 0.7)
    if estimator == "lautum":
        got = lautum_information(ll)
    else:
        got = mutual_information(ll, leave_one_out=estimator == "mi_loo")
    np.testing.assert_allclose(got.numpy(), _reference(ll.numpy(), estimator), rtol=1e-12, atol=1e-12)
    # float32 agrees to float32 precision.
    got32 = (
        lautum_information(ll.float())
        if estimator == "lautum"
        else mutual_information(ll.float(), leave_one_out=estimator == "mi_loo")
    )
    np.testing.assert_allclose(got32.numpy(), got.numpy(), rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("separation", [0.3, 1.0, 3.0])
def test_own_included_estimator_is_unbiased_and_bounded(separation: float) -> None:
    e, sigma = 5, 1.0
    gen = torch.Generator().manual_seed(1)
    means = separation * torch.randn(e, 2, generator=gen, dtype=torch.float64)
    truth = _true_mutual_information(means, sigma)
    assert 0.0 <= truth <= math.log(e)
    draws = mutual_information(_log_lik(_draw(means, sigma, 20_000, gen), means, sigma), leave_one_out=False)
    assert torch.all(draws <= math.log(e) + 1e-9)  # each draw: p_i / (sum_j p_j / E) <= E
    mean, se = float(draws.mean()), float(draws.std() / math.sqrt(draws.numel()))
    assert abs(mean - truth) < 4 * se + 1e-3, (mean, truth, se)
    assert 0.0 <= mean <= math.log(e)


def test_leave_one_out_is_biased_upward_and_unbounded_unless_clamped() -> None:
    e, sigma, d = 5, 1.0, 2
    gen = torch.Generator().manual_seed(2)
    direction = torch.randn(e, d, generator=gen, dtype=torch.float64)
    means = 1.0 * direction
    truth = _true_mutual_information(means, sigma)
    draws = mutual_information(_log_lik(_draw(means, sigma, 20_000, gen), means, sigma), leave_one_out=True)
    se = float(draws.std() / math.sqrt(draws.numel()))
    assert float(draws.mean()) > truth + 4 * se
    values, clamped = [], []
    for scale in (3.0, 10.0, 30.0, 100.0, 300.0, 1000.0):
        sample = _draw(scale * direction, sigma, 200, gen)
        values.append(float(mutual_information(_log_lik(sample, scale * direction, sigma)).mean()))
        clamped.append(float(mutual_information(_log_lik(sample, scale * direction, sigma, clamp=-50.0)).mean()))
    assert values == sorted(values) and values[-1] > 100 * math.log(e)  # far past log E: unbounded
    # The per-dimension floor bounds it: at most d * (|floor| + max log-density) + log(E - 1).
    bound = d * (50.0 - math.log(sigma) - 0.5 * math.log(2 * math.pi)) + math.log(e - 1)
    assert max(clamped) <= bound and clamped[-1] == pytest.approx(clamped[-2], rel=0.05)


def test_identical_members_give_the_estimators_constant() -> None:
    gen = torch.Generator().manual_seed(3)
    means = torch.zeros(5, 4, dtype=torch.float64)
    ll = _log_lik(_draw(means, 1.0, 100, gen), means, 1.0)
    for value in (mutual_information(ll, False), mutual_information(ll, True), lautum_information(ll)):
        torch.testing.assert_close(value, torch.zeros(100, dtype=torch.float64))


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="at least 2 ensemble members"):
        mutual_information(torch.zeros(1, 1, 3))
    with pytest.raises(ValueError, match=r"must be \[E, E, ...\]"):
        mutual_information(torch.zeros(2, 3, 3))
