"""The closed-form information-gain estimators against brute force, on synthetic Gaussian ensembles.

Member e predicts ``p_e = N(mu_e, diag(sigma_e^2))`` for one observation; the member is uniform over the
ensemble. The true mutual information ``I(y; theta) = (1/E) sum_i E_{y ~ p_i}[log p_i(y) - log (1/E) sum_j p_j(y)]``
is computed by a large Monte Carlo in float64.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ai_agent.objectives import disagreement, jensen_renyi_divergence, pairwise_distances, pairwise_information
from ai_agent.objectives.closed_form import kl_cap


def _true_mutual_information(mean: torch.Tensor, std: torch.Tensor, n: int = 200_000) -> tuple[float, float]:
    """(estimate, standard error) for ``mean``, ``std`` of shape [E, D]."""
    gen = torch.Generator().manual_seed(7)
    e = mean.shape[0]
    y = mean.unsqueeze(1) + std.unsqueeze(1) * torch.randn(e, n, mean.shape[1], generator=gen, dtype=mean.dtype)
    z = (y.unsqueeze(0) - mean.view(e, 1, 1, -1)) / std.view(e, 1, 1, -1)  # [j, i, n, D]
    log_p = (-0.5 * z**2 - torch.log(std).view(e, 1, 1, -1) - 0.5 * math.log(2 * math.pi)).sum(-1)
    own = torch.diagonal(log_p).T  # [E(i), n]
    samples = own - (torch.logsumexp(log_p, dim=0) - math.log(e))
    return float(samples.mean()), float(samples.std() / math.sqrt(samples.numel()))


def _reference_distance(
    mu_i: np.ndarray, sd_i: np.ndarray, mu_j: np.ndarray, sd_j: np.ndarray, kind: str
) -> np.ndarray:
    """Per-dimension distance between two diagonal Gaussians, written out from the textbook formulas."""
    vi, vj = sd_i**2, sd_j**2
    if kind == "kl":
        return np.log(sd_j / sd_i) + (vi + (mu_i - mu_j) ** 2) / (2 * vj) - 0.5
    avg = (vi + vj) / 2
    return (mu_i - mu_j) ** 2 / (8 * avg) + 0.5 * np.log(avg / (sd_i * sd_j))


def _reference_information(
    mean: np.ndarray, std: np.ndarray, kind: str, loo: bool, w: np.ndarray, cap: float | None
) -> np.ndarray:
    """The pairwise estimator with explicit loops over candidates and members (float64)."""
    e, n, _ = mean.shape
    out = np.zeros(n)
    for c in range(n):
        total = 0.0
        for i in range(e):
            inner = [j for j in range(e) if not (loo and j == i)]
            norm = sum(math.exp(w[j]) for j in inner)  # the posterior weights, normalized over the mixture
            terms = []
            for j in inner:
                per_dim = _reference_distance(mean[i, c], std[i, c], mean[j, c], std[j, c], kind)
                if cap is not None:
                    per_dim = np.minimum(per_dim, cap)
                terms.append(math.exp(w[j]) / norm * math.exp(-per_dim.sum()))
            total -= math.log(sum(terms))
        out[c] = total / e
    return out


def _reference_jensen_renyi(mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    e, n, _ = mean.shape
    out = np.zeros(n)
    for c in range(n):
        overlap = 0.0
        for i in range(e):
            for j in range(e):
                v = std[i, c] ** 2 + std[j, c] ** 2
                overlap += np.prod(np.exp(-0.5 * (mean[i, c] - mean[j, c]) ** 2 / v) / np.sqrt(2 * math.pi * v))
        mixture = -math.log(overlap / e**2)
        own = np.mean([np.sum(0.5 * np.log(4 * math.pi * std[i, c] ** 2)) for i in range(e)])
        out[c] = mixture - own
    return out


def _ensemble(
    seed: int, e: int = 4, n: int = 6, d: int = 3, shared_std: bool = False
) -> tuple[torch.Tensor, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    mean = torch.randn(e, n, d, generator=gen, dtype=torch.float64)
    if shared_std:
        std = 0.3 + torch.rand(1, n, d, generator=gen, dtype=torch.float64)
    else:
        std = 0.3 + torch.rand(e, n, d, generator=gen, dtype=torch.float64)
    return mean, std


@pytest.mark.parametrize("kind", ["kl", "bhattacharyya"])
@pytest.mark.parametrize("loo", [False, True])
@pytest.mark.parametrize("shared_std", [False, True])
def test_pairwise_information_equals_a_loop_over_members(kind: str, loo: bool, shared_std: bool) -> None:
    mean, std = _ensemble(0, shared_std=shared_std)
    weights = torch.tensor([0.0, -0.7, -2.0, -0.1], dtype=torch.float64)
    for w, cap in ((None, None), (weights, 0.9)):
        got = pairwise_information(mean, std, kind, loo, w, cap)  # type: ignore[arg-type]
        ref = _reference_information(
            mean.numpy(), std.expand_as(mean).numpy(), kind, loo, np.zeros(4) if w is None else w.numpy(), cap
        )
        np.testing.assert_allclose(got.numpy(), ref, rtol=1e-10, atol=1e-10)


def test_shared_std_path_equals_the_general_path() -> None:
    mean, std = _ensemble(1, shared_std=True)
    for kind in ("kl", "bhattacharyya"):
        fast = pairwise_distances(mean, std, kind)  # type: ignore[arg-type]
        slow = pairwise_distances(mean, std.expand_as(mean).contiguous(), kind)  # type: ignore[arg-type]
        torch.testing.assert_close(fast, slow)
    torch.testing.assert_close(jensen_renyi_divergence(mean, std), jensen_renyi_divergence(mean, std.expand_as(mean)))


@pytest.mark.parametrize("shared_std", [False, True])
def test_jensen_renyi_and_disagreement_equal_their_formulas(shared_std: bool) -> None:
    mean, std = _ensemble(2, shared_std=shared_std)
    full_std = std.expand_as(mean)
    np.testing.assert_allclose(
        jensen_renyi_divergence(mean, std).numpy(), _reference_jensen_renyi(mean.numpy(), full_std.numpy()), rtol=1e-10
    )
    m, s = mean.numpy(), full_std.numpy()
    expected = (m.var(axis=0) / (s**2).mean(axis=0)).sum(-1)
    np.testing.assert_allclose(disagreement(mean, std).numpy(), expected, rtol=1e-10)


@pytest.mark.parametrize("separation", [0.2, 0.7, 1.5, 4.0])
def test_bhattacharyya_and_kl_bracket_the_true_mutual_information(separation: float) -> None:
    gen = torch.Generator().manual_seed(int(separation * 10))
    e, d = 5, 2
    mean = separation * torch.randn(e, d, generator=gen, dtype=torch.float64)
    std = 0.6 + 0.8 * torch.rand(e, d, generator=gen, dtype=torch.float64)  # unequal members
    truth, se = _true_mutual_information(mean, std)
    lower = float(pairwise_information(mean.unsqueeze(1), std.unsqueeze(1), "bhattacharyya")[0])
    upper = float(pairwise_information(mean.unsqueeze(1), std.unsqueeze(1), "kl")[0])
    assert lower <= truth + 4 * se, (lower, truth, se)
    assert truth <= upper + 4 * se, (truth, upper, se)
    assert 0.0 <= lower <= upper <= math.log(e) + 1e-12
    # Neither bound is trivial: each is within the gap the other leaves (tight at the extremes).
    assert upper - lower < math.log(e)


def test_identical_members_give_zero_and_separated_members_log_e() -> None:
    e, n, d = 5, 3, 4
    mean = torch.randn(1, n, d, dtype=torch.float64).expand(e, -1, -1)
    std = torch.full((e, n, d), 0.5, dtype=torch.float64)
    zero = torch.zeros(n, dtype=torch.float64)
    for kind in ("kl", "bhattacharyya"):
        for loo in (False, True):
            torch.testing.assert_close(pairwise_information(mean, std, kind, loo), zero)  # type: ignore[arg-type]
    torch.testing.assert_close(jensen_renyi_divergence(mean, std), zero)
    torch.testing.assert_close(disagreement(mean, std), zero)

    far = 1e3 * torch.arange(e, dtype=torch.float64).view(e, 1, 1).expand(e, n, d)
    log_e = torch.full((n,), math.log(e), dtype=torch.float64)
    for kind in ("kl", "bhattacharyya"):
        torch.testing.assert_close(pairwise_information(far, std, kind), log_e)  # type: ignore[arg-type]
    torch.testing.assert_close(jensen_renyi_divergence(far, std), log_e)
    # Leave-one-out is unbounded as members separate, unless each dimension's distance is capped.
    loo = pairwise_information(far, std, "kl", leave_one_out=True)
    assert torch.all(loo > 1e5)
    capped = pairwise_information(far, std, "kl", leave_one_out=True, cap=10.0)
    torch.testing.assert_close(capped, torch.full((n,), d * 10.0, dtype=torch.float64))  # every gap is d * cap


def test_float32_with_a_tiny_std_agrees_with_float64() -> None:
    """The planner's regime: sigma = 0.001, most pairs far past exp's float32 underflow."""
    gen = torch.Generator().manual_seed(5)
    mean = 0.002 * torch.randn(5, 50, 9, generator=gen, dtype=torch.float64)
    std = torch.full((1, 50, 9), 1e-3, dtype=torch.float64)
    cap = float(kl_cap(1e-3, -1000.0))
    assert cap == pytest.approx(1005.489, abs=1e-3)
    for kind in ("kl", "bhattacharyya"):
        for loo in (False, True):
            ref = pairwise_information(mean, std, kind, loo, cap=cap)  # type: ignore[arg-type]
            got = pairwise_information(mean.float(), std.float(), kind, loo, cap=cap)  # type: ignore[arg-type]
            np.testing.assert_allclose(got.double().numpy(), ref.numpy(), rtol=1e-4, atol=1e-4)


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match=r"mean must be \[E, ..., D\]"):
        pairwise_information(torch.zeros(3, 4), torch.ones(2, 4))
    with pytest.raises(ValueError, match="unknown distance 'l2'"):
        pairwise_distances(torch.zeros(3, 4), torch.ones(3, 4), "l2")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="at least 2 ensemble members"):
        pairwise_information(torch.zeros(1, 4), torch.ones(1, 4), leave_one_out=True)


# ---------------------------------------------------------------------------------- in the agent
CLOSED_FORM = ["pairwise_kl", "pairwise_bhattacharyya", "jensen_renyi", "disagreement"]


def _run_toy(estimator: str, episodes: int, tmp_path: object) -> list[dict[str, float]]:
    from pathlib import Path

    from ai_agent.loop import RunConfig, run

    from .test_agent import small_config
    from .toy_env import ENV_ID

    config = small_config(intrinsic=True)
    config.objective.estimator = estimator  # type: ignore[attr-defined]
    config.objective.propagation = "sample"  # type: ignore[attr-defined]
    return run(RunConfig(ENV_ID, episodes=episodes, out=Path(str(tmp_path)), eval_every=2), config)  # type: ignore[arg-type]


@pytest.mark.parametrize("estimator", CLOSED_FORM)
def test_agent_with_a_closed_form_estimator_plans_with_a_finite_positive_information_gain(
    estimator: str, tmp_path: object
) -> None:
    # Episode 0 acts at random; episode 1 plans with the fitted ensemble and this estimator.
    rows = _run_toy(estimator, 2, tmp_path)
    assert all(math.isfinite(r["return"]) for r in rows)
    planned = rows[-1]
    assert math.isfinite(planned["information_gain_first"]) and planned["information_gain_first"] > 0
    assert math.isfinite(planned["information_gain_mean"]) and planned["information_gain_mean"] > 0


def test_agent_with_the_pairwise_kl_estimator_learns_the_toy_task(tmp_path: object) -> None:
    # The evaluation (information term off) drives to the goal: the reward term is intact. Evaluations plan
    # without the information term, so one estimator shows it; the others' planning is checked above.
    rows = _run_toy("pairwise_kl", 4, tmp_path)
    assert all(math.isfinite(r["return"]) for r in rows)
    assert rows[-1]["eval_return"] > -4.0, [round(r["eval_return"], 2) for r in rows]


def test_estimator_and_propagation_must_match() -> None:
    import gymnasium as gym

    from ai_agent import Agent, make_config

    box = gym.spaces.Box(-1.0, 1.0, (2,))
    with pytest.raises(ValueError, match=r"estimator='pairwise_kl' needs objective\.propagation='sample' or 'mean'"):
        Agent(box, box, make_config("paper", ["objective.estimator=pairwise_kl"]))
    with pytest.raises(ValueError, match=r"estimator='mutual_information' needs objective\.propagation='members'"):
        Agent(box, box, make_config("paper", ["objective.propagation=sample"]))
    # The non-intrinsic agent has no estimator: any propagation goes.
    Agent(box, box, make_config("paper", ["objective.propagation=mean", "objective.intrinsic=false"]))


@pytest.mark.parametrize("propagation", ["sample", "mean"])
def test_shared_rollout_follows_the_members_predictions(propagation: str) -> None:
    """Every member's prediction is taken at the shared state; the next shared state is one member's
    sample (``sample``) or the members' mean plus noise (``mean``)."""
    from ai_agent.config import ModelConfig
    from ai_agent.models.dynamics import EnsembleDynamics

    torch.manual_seed(0)
    dynamics = EnsembleDynamics(3, 2, ModelConfig(members=4, fixed_std=1e-6))
    state, actions = torch.randn(3), torch.randn(7, 5, 2)
    shared = dynamics.imagine_shared(state, actions, propagation, torch.Generator().manual_seed(1))
    assert shared.states.shape == (7, 6, 3) and shared.prediction_mean.shape == (4, 7, 5, 4)
    for t in range(5):
        s = shared.states[:, t].unsqueeze(0)
        mean, _ = dynamics.predict(s, actions[:, t].unsqueeze(0))
        torch.testing.assert_close(shared.prediction_mean[..., t, :3], mean)
        r_mean, _ = dynamics.predict_reward(shared.states[:, t + 1].unsqueeze(0), actions[:, t].unsqueeze(0))
        torch.testing.assert_close(shared.prediction_mean[..., t, 3], r_mean[..., 0])
        nxt = shared.states[:, t + 1]
        if propagation == "sample":  # within the tiny noise of one member's mean, for every candidate
            gap = (mean - nxt.unsqueeze(0)).abs().amax(dim=-1).amin(dim=0)
            assert torch.all(gap < 1e-4)
        else:
            torch.testing.assert_close(nxt, mean.mean(dim=0), atol=1e-4, rtol=0)
