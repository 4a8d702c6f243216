"""CEM, the E x E trajectory likelihoods and the multi-step loss, against slow references."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ai_agent.config import ModelConfig, PlannerConfig
from ai_agent.models import EnsembleDynamics, gaussian_log_prob
from ai_agent.objectives import trajectory_log_likelihoods
from ai_agent.planning import CrossEntropyPlanner, colored_noise
from ai_agent.training import multi_step_loss


def _dynamics(members: int = 3, obs: int = 3, act: int = 2, std: float | None = 0.05) -> EnsembleDynamics:
    torch.manual_seed(0)
    d = EnsembleDynamics(
        obs, act, ModelConfig(members=members, dynamics_hidden=(16,), reward_hidden=(8,), fixed_std=std)
    )
    rng = np.random.default_rng(0)
    d.update_normalizers(rng.normal(size=(50, obs)), rng.normal(size=(50, act)), rng.normal(size=50))
    return d


@pytest.mark.parametrize(
    "overrides",
    [{}, {"warm_start": True, "momentum": 0.2}, {"keep_elites": 0.3, "noise_beta": 2.0, "population_decay": 1.3}],
)
def test_cem_finds_the_optimum_of_a_known_objective(overrides: dict[str, float]) -> None:
    target = torch.tensor([[0.5, -0.3]]).repeat(5, 1)
    config = PlannerConfig(horizon=5, candidates=200, elites=20, iterations=8, proposals=0, **overrides)
    planner = CrossEntropyPlanner(config, state_size=1, action_size=2, device=torch.device("cpu"))
    g = torch.Generator().manual_seed(0)
    plan, info = planner.plan(lambda c: -((c - target) ** 2).sum(dim=(1, 2)), torch.zeros(1), g)
    assert plan.shape == (5, 2)
    torch.testing.assert_close(plan, target, atol=0.05, rtol=0)
    assert info["best_value"] > -0.05


def test_cem_proposals_come_from_the_nearest_cached_plans() -> None:
    config = PlannerConfig(horizon=3, candidates=20, elites=5, iterations=1, proposals=40, proposal_neighbors=1)
    planner = CrossEntropyPlanner(config, state_size=2, action_size=1, device=torch.device("cpu"))
    assert planner.cache is not None
    planner.cache.add(torch.tensor([0.0, 0.0]), torch.full((3, 1), 0.9), torch.zeros(3, 1))
    planner.cache.add(torch.tensor([5.0, 5.0]), torch.full((3, 1), -0.9), torch.zeros(3, 1))
    seen: list[torch.Tensor] = []

    def objective(c: torch.Tensor) -> torch.Tensor:
        seen.append(c)
        return -(c - 0.9).abs().sum(dim=(1, 2))

    plan, _ = planner.plan(objective, torch.tensor([0.1, -0.1]), torch.Generator().manual_seed(0), remember=False)
    assert seen[0].shape[0] == 60 and torch.all(seen[0][20:] == 0.9)  # 40 proposals of the near plan
    torch.testing.assert_close(plan, torch.full((3, 1), 0.9))


def test_the_plan_cache_compares_raw_states_in_the_current_units() -> None:
    from ai_agent.planning.cem import PlanCache

    cache = PlanCache(10, state_size=2, horizon=1, action_size=1, device=torch.device("cpu"))
    # Dimension 0 ranged over metres when A and B were stored, dimension 1 over millimetres.
    a, b = torch.tensor([0.0, 0.000]), torch.tensor([0.3, 0.004])
    cache.add(a, torch.full((1, 1), 0.5), torch.zeros(1, 1))
    cache.add(b, torch.full((1, 1), -0.5), torch.zeros(1, 1))
    query = torch.tensor([0.2, 0.0])
    # Raw distances: B is nearer (0.10 vs 0.20). In the units of a normalizer that has since learned that
    # dimension 1 varies by millimetres (std 0.001) and dimension 0 by metres (std 1), A is nearer.
    assert float(cache.nearest(query, 1)[0]) == -0.5
    std = torch.tensor([1.0, 0.001])
    cache.normalize = lambda x: x / std
    assert float(cache.nearest(query, 1)[0]) == 0.5


def test_the_agent_s_cache_stores_raw_observations() -> None:
    import gymnasium as gym

    from ai_agent import Agent, make_config

    config = make_config("fast", ["planner.horizon=3", "planner.candidates=20", "planner.elites=4",
                                  "planner.iterations=1", "planner.proposals=4", "random_episodes=0"])  # fmt: skip
    space = gym.spaces.Box(-10.0, 10.0, (2,), np.float32)
    agent = Agent(space, gym.spaces.Box(-1.0, 1.0, (1,), np.float32), config)
    rng = np.random.default_rng(0)
    agent.dynamics.update_normalizers(rng.normal(3.0, 2.0, (50, 2)), rng.normal(size=(50, 1)), rng.normal(size=50))
    observation = np.array([4.0, -1.0], dtype=np.float32)
    agent.act(observation)
    assert agent.planner.cache is not None
    torch.testing.assert_close(agent.planner.cache.states[0], torch.as_tensor(observation))  # raw, not normalized


def test_colored_noise_has_unit_variance_and_long_correlations() -> None:
    g = torch.Generator().manual_seed(0)
    white = colored_noise(0.0, (4000, 20, 1), g, torch.device("cpu"))
    pink = colored_noise(2.0, (4000, 20, 1), g, torch.device("cpu"))
    assert white.std().item() == pytest.approx(1.0, abs=0.02) and pink.std().item() == pytest.approx(1.0, abs=0.02)
    lag1 = lambda x: float(torch.corrcoef(torch.stack([x[:, :-1].flatten(), x[:, 1:].flatten()]))[0, 1])  # noqa: E731
    assert abs(lag1(white)) < 0.05 and lag1(pink) > 0.5


def test_trajectory_log_likelihoods_equal_a_loop_over_member_pairs() -> None:
    d = _dynamics()
    g = torch.Generator().manual_seed(1)
    actions = torch.randn(4, 6, 2, generator=g)
    rollout = d.imagine(torch.zeros(3), actions, g)
    got = trajectory_log_likelihoods(d, rollout, actions, clamp=-30.0, chunk=7)
    want = torch.zeros(3, 3, 4)
    for j in range(3):
        for i in range(3):
            for t in range(6):
                s, s2 = rollout.states[i, :, t], rollout.states[i, :, t + 1]
                x = torch.cat((s, actions[:, t]), dim=-1)
                mean, std = d.transition(x.unsqueeze(0))
                lp = gaussian_log_prob(s2, s + mean[j], std[j]).clamp_min(-30.0).sum(-1)
                r_mean, r_std = d.reward(torch.cat((s2, actions[:, t]), dim=-1).unsqueeze(0))
                lp = lp + gaussian_log_prob(rollout.reward_sample[i, :, t], r_mean[j, :, 0], r_std[j, :, 0]).clamp_min(
                    -30.0
                )
                want[j, i] += lp
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-4)


def test_multi_step_loss_with_one_level_is_the_one_step_nll() -> None:
    d = _dynamics()
    g = torch.Generator().manual_seed(2)
    obs, act, rew = (
        torch.randn(1, 4, 9, 3, generator=g),
        torch.randn(1, 4, 8, 2, generator=g),
        torch.randn(1, 4, 8, generator=g),
    )
    loss = multi_step_loss(d, obs, act, rew, levels=1, generator=torch.Generator().manual_seed(5))
    # Reference, written out: 0.5 x state NLL + 0.5 x reward NLL on the real next states + 0.5 / 1 x reward
    # NLL on the detached sampled predictions (the same noise), summed over time, averaged over windows/members.
    x, a = obs[:, :, :-1].reshape(1, -1, 3), act.reshape(1, -1, 2)
    mean, std = d.predict(x, a)
    states = gaussian_log_prob(obs[:, :, 1:].reshape(1, -1, 3), mean, std).sum(-1)
    r_mean, r_std = d.predict_reward(obs[:, :, 1:].reshape(1, -1, 3), a)
    real_r = gaussian_log_prob(rew.reshape(1, -1), r_mean[..., 0], r_std[..., 0])
    sample = d.clip_state(mean + std * torch.randn(mean.shape, generator=torch.Generator().manual_seed(5)))
    p_mean, p_std = d.predict_reward(sample, a)
    pred_r = gaussian_log_prob(rew.reshape(1, -1), p_mean[..., 0], p_std[..., 0])
    per_window = (0.5 * states + 0.5 * real_r + 0.5 * pred_r).view(3, 4, 8).sum(-1)
    torch.testing.assert_close(loss, -per_window.mean())


def test_padded_steps_do_not_count_in_the_loss() -> None:
    """A window shorter than training.window is padded; whatever the padding holds, the loss is the same."""
    from ai_agent.training import Episode, ReplayBuffer

    torch.manual_seed(0)
    d = EnsembleDynamics(3, 2, ModelConfig(members=3, fixed_std=0.1))
    buffer = ReplayBuffer()
    rng = np.random.default_rng(0)
    buffer.add(
        Episode(
            rng.normal(size=(6, 3)).astype(np.float32),
            rng.normal(size=(5, 2)).astype(np.float32),
            rng.normal(size=5).astype(np.float32),
        )
    )
    buffer.add(
        Episode(
            rng.normal(size=(9, 3)).astype(np.float32),
            rng.normal(size=(8, 2)).astype(np.float32),
            rng.normal(size=8).astype(np.float32),
        )
    )
    obs, act, rew, mask = buffer.sample_windows(2, 8, np.random.default_rng(1))
    assert obs.shape == (2, 9, 3) and mask is not None and sorted(mask.sum(axis=1).tolist()) == [5.0, 8.0]

    def loss(o: np.ndarray, a: np.ndarray, r: np.ndarray) -> float:
        t = lambda x: torch.as_tensor(x).unsqueeze(0)  # noqa: E731
        value = multi_step_loss(d, t(o), t(a), t(r), 3, torch.Generator().manual_seed(2), t(mask))
        return float(value.detach())

    garbage_o, garbage_a, garbage_r = obs.copy(), act.copy(), rew.copy()
    short = int(np.argmin(mask.sum(axis=1)))
    garbage_o[short, 6:] = 100.0
    garbage_a[short, 5:] = -3.0
    garbage_r[short, 5:] = 7.0
    assert loss(obs, act, rew) == loss(garbage_o, garbage_a, garbage_r)
    # Full windows give no mask (the original's loss, unchanged).
    assert buffer.sample_windows(2, 5, np.random.default_rng(1))[3] is None


@pytest.mark.parametrize("bounds", ["seen", "space", "none"])
def test_imagined_states_are_clipped_where_the_config_says(bounds: str) -> None:
    import gymnasium as gym

    from ai_agent import Agent, make_config

    config = make_config("fast", [f"model.imagined_state_bounds={bounds}"])
    space = gym.spaces.Box(np.array([-2.0, -np.inf], np.float32), np.array([3.0, np.inf], np.float32))
    agent = Agent(space, gym.spaces.Box(-1.0, 1.0, (1,), np.float32), config)
    rng = np.random.default_rng(0)
    obs = rng.uniform(-0.5, 0.5, (40, 2))
    agent.dynamics.update_normalizers(obs, rng.uniform(-1, 1, (40, 1)), rng.normal(size=40))
    d = agent.dynamics
    raw_low = {"seen": obs.min(axis=0), "space": np.array([-2.0, -np.inf]), "none": np.full(2, -np.inf)}[bounds]
    raw_high = {"seen": obs.max(axis=0), "space": np.array([3.0, np.inf]), "none": np.full(2, np.inf)}[bounds]
    mean, std = d.obs_mean.numpy().astype(np.float64), d.obs_std.numpy().astype(np.float64)
    np.testing.assert_allclose(d.state_low.numpy(), (raw_low - mean) / std, rtol=1e-5)
    np.testing.assert_allclose(d.state_high.numpy(), (raw_high - mean) / std, rtol=1e-5)


def test_mirror_windows_flip_the_named_columns_of_about_half_the_windows() -> None:
    from ai_agent.training import mirror_windows

    rng = np.random.default_rng(0)
    obs = rng.normal(size=(400, 5, 4))
    actions = rng.normal(size=(400, 4, 2))
    m_obs, m_act = mirror_windows(obs, actions, (0, 2), (1,), np.random.default_rng(1))
    flipped = np.all(m_obs[:, :, 0] == -obs[:, :, 0], axis=1)
    assert 150 < flipped.sum() < 250  # about half
    # A flipped window has exactly the named columns negated; the others are untouched.
    np.testing.assert_array_equal(m_obs[flipped][:, :, [0, 2]], -obs[flipped][:, :, [0, 2]])
    np.testing.assert_array_equal(m_obs[:, :, [1, 3]], obs[:, :, [1, 3]])
    np.testing.assert_array_equal(m_act[flipped][:, :, 1], -actions[flipped][:, :, 1])
    np.testing.assert_array_equal(m_act[~flipped], actions[~flipped])
    np.testing.assert_array_equal(m_act[:, :, 0], actions[:, :, 0])
    np.testing.assert_array_equal(m_obs[~flipped], obs[~flipped])


def test_mirror_columns_outside_the_spaces_are_named() -> None:
    from ai_agent.config import ModelConfig, TrainingConfig
    from ai_agent.models import EnsembleDynamics
    from ai_agent.training import ModelFitter

    dynamics = EnsembleDynamics(4, 2, ModelConfig())
    with pytest.raises(ValueError, match=r"mirror_observations \[0, 7\] names columns \[7\] outside 0 \.\.\. 3"):
        ModelFitter(dynamics, TrainingConfig(mirror_observations=(0, 7)))
    with pytest.raises(ValueError, match=r"mirror_actions \[2\] names columns \[2\] outside 0 \.\.\. 1"):
        ModelFitter(dynamics, TrainingConfig(mirror_observations=(0,), mirror_actions=(2,)))
    with pytest.raises(ValueError, match=r"needs training\.mirror_observations"):
        ModelFitter(dynamics, TrainingConfig(mirror_actions=(0,)))
