"""Where the members disagree, per dimension: ExpectedFreeEnergy.dimensions against values worked by hand."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch

from ai_agent.config import ModelConfig, ObjectiveConfig
from ai_agent.models.dynamics import EnsembleDynamics
from ai_agent.objectives.closed_form import kl_cap
from ai_agent.objectives.free_energy import ExpectedFreeEnergy

SIGMA = 0.1
OFFSETS = (0.0, 0.5, 1.0)
"""Member e predicts the next state's dimension 1 as the state's plus OFFSETS[e]; every other output is the
state's own value (delta 0) and the reward 0, whatever the input."""


def _objective(
    estimator: str, propagation: str, clamp: float | None, dimensions: tuple[int, ...] | None = None
) -> ExpectedFreeEnergy:
    config = ModelConfig(members=3, dynamics_hidden=(4,), reward_hidden=(4,), fixed_std=SIGMA)
    dynamics = EnsembleDynamics(3, 1, config)
    with torch.no_grad():
        for p in dynamics.parameters():
            p.zero_()
        for member, offset in enumerate(OFFSETS):
            dynamics.transition.mean_head.bias[member, 0, 1] = offset
    objective = ObjectiveConfig(
        estimator=estimator,  # type: ignore[arg-type]
        propagation=propagation,  # type: ignore[arg-type]
        log_likelihood_clamp=clamp,
        information_dimensions=dimensions,
    )
    return ExpectedFreeEnergy(dynamics, objective, torch.tensor([-1.0]), torch.tensor([1.0]))


def test_closed_form_divergence_is_the_pair_kl_of_the_one_dimension_that_differs() -> None:
    objective = _objective("pairwise_kl", "sample", clamp=None)
    plan = torch.zeros(6, 1)
    parts = objective.dimensions(torch.zeros(3), plan, torch.Generator().manual_seed(0))
    # Ordered pairs of offsets differ by 0.5 (4 pairs) or 1.0 (2 pairs): KL = d^2 / (2 sigma^2).
    expected = (4 * 0.25 + 2 * 1.0) / 6 / (2 * SIGMA**2)
    assert parts["divergence"].shape == (4,)  # 3 state dimensions and the reward
    assert parts["divergence"][1].item() == pytest.approx(expected, rel=1e-5)
    assert parts["divergence"][[0, 2, 3]].abs().max().item() < 1e-6
    assert parts["saturated_fraction"].abs().max().item() == 0.0


def test_closed_form_cap_saturates_only_the_far_pairs() -> None:
    clamp = -30.0
    objective = _objective("pairwise_kl", "sample", clamp=clamp)
    parts = objective.dimensions(torch.zeros(3), torch.zeros(6, 1), torch.Generator().manual_seed(0))
    cap = kl_cap(SIGMA, clamp)
    near, far = 0.25 / (2 * SIGMA**2), 1.0 / (2 * SIGMA**2)
    assert near < cap < far  # 12.5 < 30.9 < 50
    assert parts["saturated_fraction"][1].item() == pytest.approx(2 / 6)
    assert parts["divergence"][1].item() == pytest.approx((4 * near + 2 * cap) / 6, rel=1e-5)
    assert parts["saturated_fraction"][[0, 2, 3]].abs().max().item() == 0.0


def test_nested_divergence_is_the_mean_log_likelihood_gap_and_only_where_members_differ() -> None:
    objective = _objective("mutual_information", "members", clamp=None)
    plan = torch.zeros(40, 1)
    parts = objective.dimensions(torch.zeros(3), plan, torch.Generator().manual_seed(0))
    # E over y ~ p_i of log p_i(y) - log p_j(y) is KL(p_i || p_j); 40 steps x 6 pairs of samples.
    expected = (4 * 0.25 + 2 * 1.0) / 6 / (2 * SIGMA**2)
    assert parts["divergence"][1].item() == pytest.approx(expected, rel=0.1)
    # Elsewhere every member predicts the same density of the same sample: the gap is exactly 0.
    assert parts["divergence"][[0, 2, 3]].abs().max().item() < 1e-4
    assert parts["saturated_fraction"].abs().max().item() == 0.0


def test_nested_clamp_fraction_counts_the_floored_cross_entries_per_dimension() -> None:
    # The floor at the log-density of a 7.5-sigma miss: the pairs 1.0 apart (10 sigma) reach it nearly always,
    # the pairs 0.5 apart (5 sigma) only when the noise adds 2.5 sigma (0.6 %).
    clamp = -0.5 * 7.5**2 - math.log(SIGMA) - 0.5 * math.log(2 * math.pi)
    objective = _objective("mutual_information", "members", clamp=clamp)
    diagnosis = objective.diagnose(torch.zeros(3), torch.zeros(40, 1), torch.Generator().manual_seed(0))
    assert diagnosis["saturated_fraction_1"] == pytest.approx(2 / 6, abs=0.03)
    for d in (0, 2, 3):
        assert diagnosis[f"saturated_fraction_{d}"] == 0.0
    per_dim = [diagnosis[f"saturated_fraction_{d}"] for d in range(4)]
    assert diagnosis["saturated_fraction"] == pytest.approx(sum(per_dim) / 4)


def test_the_cap_matching_a_floor_is_never_negative() -> None:
    # sigma = 1: its own mean log-density, -1.42, lies under a floor at 0, so the capped distance is 0.
    assert kl_cap(1.0, 0.0) == 0.0
    assert kl_cap(torch.tensor([1.0, 0.001]), 0.0).tolist() == pytest.approx([0.0, 5.489], abs=1e-3)
    assert kl_cap(0.001, -1000.0) == pytest.approx(1005.489, abs=1e-3)


def test_dimension_weights_weigh_each_dimension_s_distance_and_the_record_holds_their_means() -> None:
    from ai_agent.objectives.closed_form import pairwise_information

    gen = torch.Generator().manual_seed(0)
    mean = torch.randn(4, 6, 3, 2, generator=gen)  # [E, N, H, D]
    std = torch.full((1, 6, 3, 2), 0.5)  # one std for every member: KL = |mu_i - mu_j|^2 / (2 sigma^2)
    weights = torch.tensor([3.0, 0.5])
    record: list[torch.Tensor] = []
    weighted = pairwise_information(mean, std, "kl", leave_one_out=True, dimension_weights=weights, record=record)
    # By hand: the per-dimension KL of every ordered pair, weighted, then the leave-one-out log-mean-exp.
    kl = (mean.unsqueeze(1) - mean.unsqueeze(0)).square() / (2 * 0.25)  # [E(i), E(j), N, H, D]
    total = (kl * weights).sum(-1)
    off = ~torch.eye(4, dtype=torch.bool)
    by_hand = torch.stack([-(torch.logsumexp(-total[i][off[i]], dim=0) - math.log(3)) for i in range(4)]).mean(0)
    torch.testing.assert_close(weighted, by_hand, rtol=1e-4, atol=1e-5)
    pairs = kl[torch.triu(torch.ones(4, 4, dtype=torch.bool), 1)]  # the symmetric path keeps i < j only
    torch.testing.assert_close(record[0], pairs.mean(dim=(0, 1, 2)), rtol=1e-5, atol=1e-6)


def test_the_running_dimension_scale_follows_the_planned_steps_and_is_checkpointed(tmp_path: Path) -> None:
    import gymnasium as gym

    from ai_agent import Agent
    from ai_agent.episodes import run_episode

    from .test_agent import small_config
    from .toy_env import ENV_ID

    env = gym.make(ENV_ID)
    config = small_config(intrinsic=True)
    config.objective.estimator, config.objective.propagation = "pairwise_kl", "sample"  # type: ignore[assignment]
    config.objective.dimension_scale = "running"  # type: ignore[assignment]
    agent = Agent(env.observation_space, env.action_space, config)
    run_episode(env, agent, 0)  # random actions: no planned step, no scale yet
    assert agent.objective.dimension_scale is None
    run_episode(env, agent, 1)
    scale = agent.objective.dimension_scale
    assert scale is not None and scale.shape == (env.observation_space.shape[0] + 1,) and bool((scale > 0).all())
    agent.save(tmp_path / "agent.pt")
    clone = Agent.load(tmp_path / "agent.pt")
    assert clone.objective.dimension_scale is not None
    torch.testing.assert_close(clone.objective.dimension_scale, scale, rtol=0, atol=0)
    a, b = (run_episode(env, x, 5) for x in (agent, clone))
    assert a[:3] == b[:3]  # the same actions, so the same return, from the restored scale on
    assert not torch.equal(agent.objective.dimension_scale, scale)  # it moved with the new steps


def test_dimension_scale_needs_a_pairwise_estimator() -> None:
    config = ModelConfig(members=3, dynamics_hidden=(4,), reward_hidden=(4,), fixed_std=SIGMA)
    with pytest.raises(ValueError, match="dimension_scale='running' needs a pairwise estimator"):
        ExpectedFreeEnergy(
            EnsembleDynamics(3, 1, config),
            ObjectiveConfig(dimension_scale="running"),
            torch.tensor([-1.0]),
            torch.tensor([1.0]),
        )


@pytest.mark.parametrize(("estimator", "propagation"), [("pairwise_kl", "sample"), ("mutual_information", "members")])
def test_information_dimensions_score_only_the_dimensions_named(estimator: str, propagation: str) -> None:
    def information(dimensions: tuple[int, ...] | None) -> float:
        objective = _objective(estimator, propagation, clamp=None, dimensions=dimensions)
        value = objective(torch.zeros(3), torch.zeros(1, 6, 1), generator=torch.Generator().manual_seed(0))[0]
        return float(value[0])

    everything = information(None)
    assert everything > 1.0  # the members' offsets in dimension 1 are 5 and 10 sigma apart
    # Dimension 1 alone carries all of it: elsewhere every member predicts the same (the same sample, in nested MC).
    assert information((1,)) == pytest.approx(everything, rel=1e-5)
    assert information((0, 2)) == pytest.approx(0.0, abs=1e-4)


def test_information_dimensions_must_be_distinct_state_indices() -> None:
    for bad in ((), (3,), (-1,), (1, 1)):
        with pytest.raises(ValueError, match=r"information_dimensions must be distinct state indices in 0 \.\. 2"):
            _objective("pairwise_kl", "sample", clamp=None, dimensions=bad)
