"""The agent's checkpoint file (``Agent.save`` / ``Agent.load``, a run's ``checkpoint/agent.pt`` and
``final/agent.pt``): what it holds and how it is read back.

Format 2: a dict of tensors and plain Python values only, so that ``torch.load(weights_only=True)`` reads
it and a file from anyone cannot run code here. The keys and their contents must stay as they are: the
committed runs under results/ are loaded by the tests (tests/ai_agent/test_checkpoints.py,
tests/baselines/test_committed_benches.py), and a resumed run continues bit for bit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from gymnasium import spaces
from torch import Tensor

from ai_agent.config import AgentConfig
from ai_agent.files import atomic_write, load_checkpoint, plain_values
from ai_agent.models.dynamics import EnsembleDynamics
from ai_agent.objectives.free_energy import ExpectedFreeEnergy
from ai_agent.planning.cem import CrossEntropyPlanner
from ai_agent.training import ModelFitter, ReplayBuffer

__all__ = [
    "CHECKPOINT_FORMAT",
    "CheckpointedAgent",
    "agent_state",
    "load_agent_state",
    "read_agent_file",
    "write_agent_file",
]

CHECKPOINT_FORMAT = 2
"""The version of ``Agent.save``'s file. 2: tensors and plain values only (``weights_only`` loads)."""


class CheckpointedAgent(Protocol):
    """What the file holds of an :class:`ai_agent.Agent` (a protocol, so that this module does not import the
    agent's, which imports it)."""

    config: AgentConfig
    observation_space: spaces.Box
    action_space: spaces.Box
    obs_size: int
    dynamics: EnsembleDynamics
    fitter: ModelFitter
    planner: CrossEntropyPlanner
    objective: ExpectedFreeEnergy
    buffer: ReplayBuffer
    episodes_seen: int
    policy_only: bool
    generator: torch.Generator
    diagnostics_generator: torch.Generator
    evaluation_generator: torch.Generator
    rng: np.random.Generator


def agent_state(agent: CheckpointedAgent, training_state: bool = True) -> dict[str, Any]:
    """``Agent.state_dict``: everything that :func:`load_agent_state` needs to continue exactly.

    ``training_state=False``: only what acting in evaluation needs (a published agent): the models,
    normalizers, plan cache, objective and evaluation generator, and of the replay buffer only the episodes
    that evaluations replay (``planner.replay_episodes``). No optimizer, no training generators.
    """
    cache = agent.planner.cache.state_dict() if agent.planner.cache is not None else None
    if training_state and cache is not None and torch.equal(cache["states"], _planned_observations(agent)):
        # The cache's states are the observations of the planned training steps, which the buffer holds.
        cache = {**cache, "states": None}
    dynamics = agent.dynamics
    state: dict[str, Any] = {
        "format": CHECKPOINT_FORMAT,
        "policy_only": not training_state,  # as SAC's published file says it
        "config": agent.config.to_dict(),
        "dynamics": dynamics.state_dict(),
        "normalizers": plain_values({n: getattr(dynamics, n).state_dict() for n in dynamics.normalizer_names}),
        "buffer": agent.buffer.state_dict() if training_state else _replayed_episodes(agent).state_dict(),
        "cache": cache,
        "objective": agent.objective.state_dict(),
        "episodes_seen": agent.episodes_seen,
        "evaluation_rng": agent.evaluation_generator.get_state(),
    }
    if training_state:
        state.update(
            optimizer=agent.fitter.optimizer.state_dict(),
            torch_rng=agent.generator.get_state(),
            diagnostics_rng=agent.diagnostics_generator.get_state(),
            numpy_rng=agent.rng.bit_generator.state,
        )
    return state


def load_agent_state(agent: CheckpointedAgent, state: dict[str, Any]) -> None:
    """``Agent.load_state_dict``: restore :func:`agent_state`'s state; one without the training state (a
    published agent) leaves an agent that evaluates only (``policy_only``)."""
    training_state = not state.get("policy_only", False)
    agent.dynamics.load_state_dict(state["dynamics"])
    for name, value in state["normalizers"].items():
        getattr(agent.dynamics, name).load_state_dict(_arrays(value))
    agent.dynamics.refresh_normalizers()
    if training_state:
        agent.fitter.optimizer.load_state_dict(state["optimizer"])
    agent.buffer.load_state_dict(state["buffer"])
    if agent.planner.cache is not None and state["cache"] is not None:
        cache = dict(state["cache"])
        if cache["states"] is None:
            cache["states"] = _planned_observations(agent)
        agent.planner.cache.load_state_dict(cache)
    agent.objective.load_state_dict(state["objective"])
    agent.episodes_seen = int(state["episodes_seen"])
    if training_state:
        agent.generator.set_state(state["torch_rng"])
        agent.diagnostics_generator.set_state(state["diagnostics_rng"])
        agent.rng.bit_generator.state = state["numpy_rng"]
    agent.evaluation_generator.set_state(state["evaluation_rng"])
    agent.policy_only = not training_state


def write_agent_file(agent: CheckpointedAgent, path: str | Path, training_state: bool = True) -> None:
    """``Agent.save``: the spaces and :func:`agent_state`, written atomically."""
    spaces_ = {
        "observation_space": _box_state(agent.observation_space),
        "action_space": _box_state(agent.action_space),
    }
    state = {**spaces_, **agent_state(agent, training_state)}
    atomic_write(path, lambda tmp: torch.save(state, tmp))


def read_agent_file(
    path: str | Path, device: str | None = None
) -> tuple[spaces.Box, spaces.Box, AgentConfig, dict[str, Any]]:
    """The observation space, action space, config (on ``device`` if given) and state of an agent file,
    read with ``weights_only=True``; a file of another format is refused with a ValueError that says so."""
    state = load_checkpoint(path, "an agent", map_location=device or "cpu")
    if state.get("format") != CHECKPOINT_FORMAT or "config" not in state:
        raise ValueError(
            f"{path} is not an agent checkpoint of format {CHECKPOINT_FORMAT} (found format "
            f"{state.get('format', 'none')}): it was written by another version of ai_agent or is not an agent's"
        )
    config = AgentConfig.from_dict(state["config"])
    if device is not None:
        config.device = device
    return _box(state["observation_space"]), _box(state["action_space"]), config, state


def _replayed_episodes(agent: CheckpointedAgent) -> ReplayBuffer:
    """The stored episodes that evaluations replay (the ``replay_episodes`` highest returns), in their
    stored order, so that the replay picks and orders them in a published agent as in the full one."""
    buffer = ReplayBuffer()
    k = agent.config.planner.replay_episodes
    if k and agent.buffer.episodes:
        for index in sorted(agent.buffer.highest_returns(k)):
            buffer.add(agent.buffer.episodes[index])
    return buffer


def _planned_observations(agent: CheckpointedAgent) -> Tensor:
    """The observations the planner was called on in training, in order: every step of every stored
    episode after the random ones (what the plan cache stores while it has not wrapped around)."""
    episodes = agent.buffer.episodes[agent.config.random_episodes :]
    if not episodes:
        return torch.zeros(0, agent.obs_size)
    return torch.from_numpy(np.concatenate([e.observations[:-1] for e in episodes])).float()


def _arrays(state: dict[str, Any]) -> dict[str, Any]:
    """numpy arrays back from ``plain_values``' tensors (what the normalizers keep)."""
    return {k: v.numpy() if isinstance(v, Tensor) else v for k, v in state.items()}


def _box_state(space: spaces.Box) -> dict[str, Any]:
    return {
        "low": torch.from_numpy(np.array(space.low)),
        "high": torch.from_numpy(np.array(space.high)),
        "dtype": str(space.dtype),
    }


def _box(state: dict[str, Any]) -> spaces.Box:
    dtype = np.dtype(state["dtype"])
    return spaces.Box(state["low"].numpy().astype(dtype), state["high"].numpy().astype(dtype), dtype=dtype)
