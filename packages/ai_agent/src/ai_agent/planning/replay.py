"""Evaluation candidates replayed from the best training episodes (``planner.replay_episodes``).

Without them an evaluation plans from random samples and the plan cache, which hold no sequence that
reaches a sparse reward the model sees only a few steps away from (docs/agent.md, "Evaluation").
"""

from __future__ import annotations

import torch
from torch import Tensor

from ai_agent.actions import ActionScaler
from ai_agent.config import PlannerConfig
from ai_agent.models.dynamics import EnsembleDynamics
from ai_agent.training import ReplayBuffer

__all__ = ["replay_proposals"]


def replay_proposals(
    buffer: ReplayBuffer,
    state: Tensor,
    config: PlannerConfig,
    dynamics: EnsembleDynamics,
    actions: ActionScaler,
    generator: torch.Generator,
) -> Tensor | None:
    """Candidates ``[M, H, A]`` in [-1, 1] from the ``replay_episodes`` highest-return stored episodes (None
    when off or nothing is stored).

    Each contributes the actions it executed from its state nearest (in today's normalized units) to the
    normalized ``state``, padded with the middle of the action space to the horizon, and
    ``replay_samples - 1`` copies with Gaussian noise of std ``replay_std``.
    """
    c = config
    if c.replay_episodes == 0 or not buffer.episodes:
        return None
    device = state.device
    sequences = []
    for index in buffer.highest_returns(c.replay_episodes):
        episode = buffer.episodes[index]
        observations = torch.as_tensor(episode.observations[:-1], dtype=torch.float32, device=device)
        nearest = int(torch.cdist(state.view(1, -1), dynamics.normalize_obs(observations)).argmin())
        executed = torch.as_tensor(episode.actions[nearest : nearest + c.horizon], device=device)
        sequence = torch.zeros(c.horizon, dynamics.action_size, device=device)
        sequence[: len(executed)] = actions.from_env(executed)
        sequences.append(sequence)
    replayed = torch.stack(sequences).repeat_interleave(c.replay_samples, dim=0)  # [k * samples, H, A]
    noise = c.replay_std * torch.randn(replayed.shape, generator=generator, device=device)
    noise[:: c.replay_samples] = 0.0  # the first of each episode's copies is exactly what it executed
    return (replayed + noise).clamp(-1.0, 1.0)
