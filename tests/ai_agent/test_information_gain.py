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


def _reference(log_lik: np.ndarray, estimator: str, w: np.ndarray | None = None) -> np.ndarray:
    """The same formulas, one double loop per candidate, in float64; ``w``: posterior log-weights of the
    inner mixtures, normalized over each mixture (uniform when absent)."""
    e, _, n = log_lik.shape
    w = np.zeros(e) if w is None else w
    out = np.zeros(n)
    for c in range(n):
        total = 0.0
        for i in range(e):
            if estimator == "lautum":
                z = sum(math.exp(w[k]) for k in range(e))
                marginal = math.log(sum(math.exp(w[k]) / z * math.exp(log_lik[k, i, c]) for k in range(e)))
                for j in range(e):
                    total += (marginal - log_lik[j, i, c]) / e
            else:
                others = [j for j in range(e) if estimator == "mi_own" or j != i]
                z = sum(math.exp(w[j]) for j in others)
                inner = math.log(sum(math.exp(w[j]) / z * math.exp(log_lik[j, i, c]) for j in others))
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


@pytest.mark.parametrize("estimator", ["mi_loo", "mi_own", "lautum"])
def test_posterior_weighted_estimators_equal_a_double_loop_and_rank_as_the_original(estimator: str) -> None:
    gen = torch.Generator().manual_seed(4)
    means = torch.randn(5, 3, generator=gen, dtype=torch.float64)
    ll = _log_lik(_draw(means, 0.7, 16, gen), means, 0.7)
    w = torch.tensor([0.0, -0.5, -3.0, -0.2, -40.0], dtype=torch.float64)  # one member all but ruled out
    if estimator == "lautum":
        got, original = lautum_information(ll, w), lautum_information(ll + w.view(-1, 1, 1))
    else:
        loo = estimator == "mi_loo"
        got, original = mutual_information(ll, loo, w), mutual_information(ll + w.view(-1, 1, 1), loo)
    np.testing.assert_allclose(got.numpy(), _reference(ll.numpy(), estimator, w.numpy()), rtol=1e-10)
    # The original's form (weights added to the rows) differs by a constant: the same ranking for CEM.
    shift = (original - got).numpy()
    np.testing.assert_allclose(shift, shift[0], rtol=0, atol=1e-9)
    # Any offset of the log-weights gives the same values; uniform weights give the unweighted estimator.
    np.testing.assert_allclose(
        (lautum_information(ll, w + 7.0) if estimator == "lautum" else mutual_information(ll, loo, w + 7.0)).numpy(),
        got.numpy(),
        rtol=1e-12,
    )
    zero = torch.zeros(5, dtype=torch.float64)
    plain = lautum_information(ll) if estimator == "lautum" else mutual_information(ll, loo)
    weighted = lautum_information(ll, zero) if estimator == "lautum" else mutual_information(ll, loo, zero)
    np.testing.assert_allclose(weighted.numpy(), plain.numpy(), rtol=1e-12)


def test_identical_members_give_zero_whatever_the_posterior() -> None:
    means = torch.zeros(4, 2, dtype=torch.float64)
    ll = _log_lik(_draw(means, 0.5, 8, torch.Generator().manual_seed(0)), means, 0.5)
    w = torch.tensor([0.0, -1.0, -5.0, -0.3], dtype=torch.float64)
    for loo in (False, True):
        torch.testing.assert_close(mutual_information(ll, loo, w), torch.zeros(8, dtype=torch.float64))
    torch.testing.assert_close(lautum_information(ll, w), torch.zeros(8, dtype=torch.float64))


@pytest.mark.parametrize("include_rewards", [True, False])
def test_observe_accumulates_each_member_s_log_likelihood_and_an_episode_resets_it(include_rewards: bool) -> None:
    from ai_agent.config import ModelConfig, ObjectiveConfig
    from ai_agent.models import EnsembleDynamics, gaussian_log_prob
    from ai_agent.objectives import ExpectedFreeEnergy

    torch.manual_seed(0)
    dynamics = EnsembleDynamics(2, 1, ModelConfig(members=3, dynamics_hidden=(8,), reward_hidden=(4,), fixed_std=0.1))
    config = ObjectiveConfig(include_rewards=include_rewards)
    objective = ExpectedFreeEnergy(dynamics, config, torch.tensor([-1.0]), torch.tensor([1.0]))
    state, action, reward = torch.tensor([0.1, -0.2]), torch.tensor([0.5]), torch.tensor([0.0])
    mean, std = dynamics.predict(state.view(1, 1, -1), action.view(1, 1, -1))
    r_mean, _ = dynamics.predict_reward(mean[1:2], action.view(1, 1, -1))
    next_state = mean[1, 0]  # exactly what member 1 predicts
    expected = torch.zeros(3)
    for _ in range(2):
        objective.observe(state, action, reward, next_state)
        r_m, r_s = dynamics.predict_reward(next_state.view(1, 1, -1), action.view(1, 1, -1))
        step = gaussian_log_prob(next_state.view(1, 1, -1), mean, std).sum(dim=(-1, -2))
        reward_term = gaussian_log_prob(reward.view(1, 1, -1), r_m, r_s).sum(dim=(-1, -2))
        # The reward is evidence about the members only where the information gain counts it.
        assert float((reward_term.max() - reward_term.min()).detach()) > 0.1  # the members' reward heads disagree
        if include_rewards:
            step = step + reward_term
        expected = expected + step.view(-1)
    # Shifted so that the best member sits at 0; the others lie below by their log-likelihood gaps.
    torch.testing.assert_close(objective.posterior_log_weights, expected - expected.max())
    assert float(objective.posterior_log_weights.max()) == 0.0 and r_mean.shape[-1] == 1
    objective.start_episode()
    assert torch.equal(objective.posterior_log_weights, torch.zeros(3))


@pytest.mark.parametrize(
    ("mode", "episodes", "expected"),
    [
        ("none", [[0.0, 1.0], [5.0]], 10.0),
        ("max", [[0.0, 1.0], [0.5, 3.0], [2.0]], 10.0 + 2.0 * 3.0),  # the largest step reward so far
        ("avg", [[1.0, 1.0]], 10.0 + 2.0 * (1 - (1 - 0.5) ** 2)),  # a running mean with gain 0.5
    ],
)
def test_the_adaptive_reward_weight(mode: str, episodes: list[list[float]], expected: float) -> None:
    from ai_agent.config import ModelConfig, ObjectiveConfig
    from ai_agent.models import EnsembleDynamics
    from ai_agent.objectives import ExpectedFreeEnergy

    dynamics = EnsembleDynamics(2, 1, ModelConfig(members=2, dynamics_hidden=(4,), reward_hidden=(4,)))
    config = ObjectiveConfig(reward_weight=10.0, adaptive_weight=mode, adaptive_scale=2.0, adaptive_gain=0.5)  # type: ignore[arg-type]
    objective = ExpectedFreeEnergy(dynamics, config, torch.tensor([-1.0]), torch.tensor([1.0]))
    for rewards in episodes:
        objective.update_reward_weight(rewards)
    assert objective.reward_weight == pytest.approx(expected)


@pytest.mark.parametrize("mode", ["max", "avg"])
def test_the_adaptive_weight_s_statistics_go_on_from_a_saved_state(mode: str) -> None:
    from ai_agent.config import ModelConfig, ObjectiveConfig
    from ai_agent.models import EnsembleDynamics
    from ai_agent.objectives import ExpectedFreeEnergy

    dynamics = EnsembleDynamics(2, 1, ModelConfig(members=2, dynamics_hidden=(4,), reward_hidden=(4,)))
    config = ObjectiveConfig(reward_weight=10.0, adaptive_weight=mode, adaptive_scale=2.0, adaptive_gain=0.5)  # type: ignore[arg-type]

    def objective() -> ExpectedFreeEnergy:
        return ExpectedFreeEnergy(dynamics, config, torch.tensor([-1.0]), torch.tensor([1.0]))

    straight, saved = objective(), objective()
    for episode in ([0.0, 3.0], [1.0]):
        straight.update_reward_weight(episode)
    saved.update_reward_weight([0.0, 3.0])
    state = saved.state_dict()
    # A checkpoint written before the running dimension scale existed has no entry for it.
    del state["dimension_scale"]
    restored = objective()
    restored.load_state_dict(state)
    assert restored.reward_weight == saved.reward_weight != 10.0 and restored.dimension_scale is None
    restored.update_reward_weight([1.0])  # only the statistics make the next weight what it would have been
    assert restored.reward_weight == straight.reward_weight
    assert restored.state_dict() == straight.state_dict()
