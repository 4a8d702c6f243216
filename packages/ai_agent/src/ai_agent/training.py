"""Model fitting: a replay buffer of whole episodes and the multi-step Gaussian NLL (docs/agent.md).

The loss rolls each training window out for L levels: level k predicts o_k..o_W from level k-1's
states, which are the model's own reparametrized samples, *detached* and clipped (no backpropagation
through time; each level trains one step given the model's earlier predictions). Weights: 0.5 for
the one-step terms and 0.5 / (L - 1) for each deeper level (states); 0.5 for the reward on the real next
states and 0.5 / L on each level's predicted states. Terms are summed over time and dimensions,
averaged over the batch and the members. With L = 1 it is the plain one-step NLL.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

from ai_agent.config import TrainingConfig
from ai_agent.models.dynamics import EnsembleDynamics, gaussian_log_prob

__all__ = ["Episode", "ModelFitter", "ReplayBuffer", "mirror_windows", "multi_step_loss"]


@dataclass
class Episode:
    """One episode of raw data: observations ``[T + 1, S]``, actions ``[T, A]``, rewards ``[T]``."""

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray

    def __post_init__(self) -> None:
        t = len(self.actions)
        if self.observations.shape[0] != t + 1 or self.rewards.shape != (t,):
            raise ValueError(
                f"an episode needs T + 1 observations, T actions and T rewards; got {self.observations.shape[0]}, "
                f"{t} and {self.rewards.shape}"
            )


class EpisodeRecorder:
    """The training episode under way, transition by transition, until it ends as an :class:`Episode`."""

    def __init__(self) -> None:
        self.observations: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.rewards: list[np.float32] = []

    def __len__(self) -> int:
        return len(self.actions)

    def add(self, observation: np.ndarray, action: np.ndarray, reward: float, next_observation: np.ndarray) -> None:
        if not self.observations:
            self.observations.append(np.asarray(observation, dtype=np.float32))
        self.observations.append(np.asarray(next_observation, dtype=np.float32))
        self.actions.append(np.asarray(action, dtype=np.float32))
        self.rewards.append(np.float32(reward))

    def finish(self) -> Episode:
        """The recorded episode; the recorder starts empty again. RuntimeError if nothing was recorded."""
        if not self.actions:
            raise RuntimeError("end_episode() without any observe() since the last episode")
        episode = Episode(np.stack(self.observations), np.stack(self.actions), np.array(self.rewards))
        self.observations, self.actions, self.rewards = [], [], []
        return episode


class ReplayBuffer:
    """Whole episodes, kept in insertion order (the original's capacity never wraps)."""

    def __init__(self) -> None:
        self.episodes: list[Episode] = []

    def __len__(self) -> int:
        return len(self.episodes)

    def add(self, episode: Episode) -> None:
        self.episodes.append(episode)

    def highest_returns(self, count: int) -> list[int]:
        """The indices of the ``count`` stored episodes with the highest returns, highest first (ties: the
        earlier stored first); what evaluations replay (``planner.replay_episodes``)."""
        returns = np.array([float(ep.rewards.sum()) for ep in self.episodes])
        return [int(i) for i in np.argsort(-returns, kind="stable")[:count]]

    def sample_windows(
        self, batch: int, window: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """``batch`` windows of ``window`` steps from distinct episodes (without replacement).

        Returns observations ``[B, W + 1, S]``, actions ``[B, W, A]``, rewards ``[B, W]`` and a mask ``[B, W]``
        of the real steps (None when every window is full). A window starts at a uniformly drawn step; an
        episode shorter than the window (one that terminated early, or an env with short episodes) is
        taken whole and padded by repeating its last observation with zero actions and rewards, which the
        mask leaves out of the loss. Windows never cross an episode's end, so nothing is learned across a
        terminal state.
        """
        if not self.episodes:
            raise ValueError("the replay buffer is empty")
        chosen = rng.choice(len(self.episodes), size=min(batch, len(self.episodes)), replace=False)
        picks = []
        for k in chosen:
            steps = len(self.episodes[k].actions)
            picks.append((int(k), int(rng.integers(0, max(1, steps - window + 1)))))
        return self.windows(picks, window)

    def windows(
        self, picks: list[tuple[int, int]], window: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """The windows of ``window`` steps that start at ``(episode index, step)`` of ``picks``, as
        ``sample_windows`` returns them (a window past an episode's end padded and masked)."""
        obs, act, rew, mask = [], [], [], []
        for k, start in picks:
            e = self.episodes[k]
            o, a, r = (
                e.observations[start : start + window + 1],
                e.actions[start : start + window],
                e.rewards[start : start + window],
            )
            real = len(a)
            if real < window:
                o = np.concatenate([o, np.repeat(o[-1:], window - real, axis=0)])
                a = np.concatenate([a, np.zeros((window - real, a.shape[1]), dtype=a.dtype)])
                r = np.concatenate([r, np.zeros(window - real, dtype=r.dtype)])
            obs.append(o)
            act.append(a)
            rew.append(r)
            mask.append(np.arange(window) < real)
        valid = np.stack(mask)
        return np.stack(obs), np.stack(act), np.stack(rew), None if valid.all() else valid.astype(np.float32)

    def state_dict(self) -> dict[str, Any]:
        """The episodes as four tensors (every episode's observations, actions and rewards one after the
        other, and their lengths): plain tensors load with ``torch.load(weights_only=True)``, and a buffer that
        grows only appends to them, which keeps the difference between two checkpoints small."""
        if not self.episodes:
            return {
                "observations": torch.zeros(0),
                "actions": torch.zeros(0),
                "rewards": torch.zeros(0),
                "lengths": torch.zeros(0, dtype=torch.int64),
            }
        return {
            "observations": torch.from_numpy(np.concatenate([e.observations for e in self.episodes])),
            "actions": torch.from_numpy(np.concatenate([e.actions for e in self.episodes])),
            "rewards": torch.from_numpy(np.concatenate([e.rewards for e in self.episodes])),
            "lengths": torch.tensor([len(e.actions) for e in self.episodes], dtype=torch.int64),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        lengths = state["lengths"].tolist()
        observations, actions, rewards = (state[k].numpy() for k in ("observations", "actions", "rewards"))
        self.episodes = []
        o = a = 0
        for t in lengths:
            self.episodes.append(Episode(observations[o : o + t + 1], actions[a : a + t], rewards[a : a + t]))
            o, a = o + t + 1, a + t


def multi_step_loss(
    dynamics: EnsembleDynamics,
    obs: Tensor,
    actions: Tensor,
    rewards: Tensor,
    levels: int,
    generator: torch.Generator | None = None,
    mask: Tensor | None = None,
) -> Tensor:
    """The multi-step NLL of normalized windows: obs ``[E or 1, B, W + 1, S]``, actions ``[E or 1, B, W, A]``,
    rewards ``[E or 1, B, W]``, and optionally ``mask`` ``[E or 1, B, W]`` (1 for real steps, 0 for padding:
    a term counts only if the action it predicts from is real). Returns a scalar (mean over members and
    batch)."""
    members = dynamics.members
    obs = obs.expand(members, -1, -1, -1)
    actions = actions.expand(members, -1, -1, -1)
    rewards = rewards.expand(members, -1, -1)
    e, b, w1, s = obs.shape
    w = w1 - 1
    levels = min(levels, w)
    total = torch.zeros(e, b, device=obs.device)
    # Reward on the real next states.
    r_mean, r_std = dynamics.predict_reward(obs[:, :, 1:].reshape(e, -1, s), actions.reshape(e, b * w, -1))
    if mask is not None:
        mask = mask.expand(members, -1, -1)
    reward_terms = gaussian_log_prob(rewards.reshape(e, -1), r_mean[..., 0], r_std[..., 0]).view(e, b, w)
    total = total + 0.5 * (reward_terms if mask is None else reward_terms * mask).sum(-1)
    inputs = obs[:, :, :-1]  # level 0: the real o_0 .. o_{W-1}
    for k in range(1, levels + 1):
        acts = actions[:, :, k - 1 :]  # a_{k-1} .. a_{W-1}
        n = acts.shape[2]
        mean, std = dynamics.predict(inputs.reshape(e, b * n, s), acts.reshape(e, b * n, -1))
        target = obs[:, :, k:].reshape(e, b * n, s)
        state_weight = 0.5 if k == 1 else 0.5 / (levels - 1)
        valid = None if mask is None else mask[:, :, k - 1 :]
        state_terms = gaussian_log_prob(target, mean, std).sum(-1).view(e, b, n)
        total = total + state_weight * (state_terms if valid is None else state_terms * valid).sum(-1)
        sample = mean + std * torch.randn(mean.shape, generator=generator, device=mean.device)
        predicted = dynamics.clip_state(sample.detach())
        r_mean, r_std = dynamics.predict_reward(predicted, acts.reshape(e, b * n, -1))
        r_log_p = gaussian_log_prob(rewards[:, :, k - 1 :].reshape(e, -1), r_mean[..., 0], r_std[..., 0])
        r_terms = r_log_p.view(e, b, n)
        total = total + (0.5 / levels) * (r_terms if valid is None else r_terms * valid).sum(-1)
        inputs = predicted.view(e, b, n, s)[:, :, :-1]
    return -total.mean()


def mirror_windows(
    obs: np.ndarray,
    actions: np.ndarray,
    obs_columns: tuple[int, ...],
    action_columns: tuple[int, ...],
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Windows ``[B, W + 1, S]``, ``[B, W, A]`` with each one, with probability 1/2, mirrored: the sign of
    ``obs_columns`` and ``action_columns`` flipped (a symmetry of the task)."""
    flip = rng.random(obs.shape[0]) < 0.5
    obs_sign = np.ones(obs.shape[-1], dtype=obs.dtype)
    obs_sign[list(obs_columns)] = -1
    action_sign = np.ones(actions.shape[-1], dtype=actions.dtype)
    action_sign[list(action_columns)] = -1
    obs, actions = obs.copy(), actions.copy()
    obs[flip] *= obs_sign
    actions[flip] *= action_sign
    return obs, actions


class ModelFitter:
    """Adam on the multi-step loss; every member on the same batch unless ``bootstrap``."""

    def __init__(self, dynamics: EnsembleDynamics, config: TrainingConfig) -> None:
        config.validate()  # a config changed after it was made (its fields are checked at construction)
        for key, columns, size in (
            ("mirror_observations", config.mirror_observations, dynamics.obs_size),
            ("mirror_actions", config.mirror_actions, dynamics.action_size),
        ):
            bad = [c for c in columns if not 0 <= c < size]
            if bad:
                raise ValueError(f"training.{key} {list(columns)} names columns {bad} outside 0 ... {size - 1}")
        self.dynamics, self.config = dynamics, config
        self.optimizer = torch.optim.Adam(dynamics.parameters(), lr=config.learning_rate)

    def fit(
        self, buffer: ReplayBuffer, rng: np.random.Generator, generator: torch.Generator | None
    ) -> dict[str, float]:
        """Gradient steps after an episode: min(max_steps, steps_per_stored_episode * |buffer|); returns their
        number and mean loss (``gradient_steps``, ``model_loss``)."""
        c, d = self.config, self.dynamics
        steps = min(c.max_steps, c.steps_per_stored_episode * len(buffer))
        device = d.obs_mean.device
        losses = []
        for _ in range(steps):
            obs, act, rew, mask = buffer.sample_windows(c.batch_episodes, c.window, rng)
            if c.mirror_observations:
                obs, act = mirror_windows(obs, act, c.mirror_observations, c.mirror_actions, rng)
            obs_t = d.normalize_obs(torch.as_tensor(obs, dtype=torch.float32, device=device))
            act_t = d.normalize_action(torch.as_tensor(act, dtype=torch.float32, device=device))
            rew_t = d.normalize_reward(torch.as_tensor(rew, dtype=torch.float32, device=device).unsqueeze(-1))[..., 0]
            mask_t = None if mask is None else torch.as_tensor(mask, device=device)
            if c.bootstrap:
                index = torch.as_tensor(rng.integers(0, obs.shape[0], size=(d.members, obs.shape[0])), device=device)
                obs_t, act_t, rew_t = obs_t[index], act_t[index], rew_t[index]
                mask_t = None if mask_t is None else mask_t[index]
            else:
                obs_t, act_t, rew_t = obs_t.unsqueeze(0), act_t.unsqueeze(0), rew_t.unsqueeze(0)
                mask_t = None if mask_t is None else mask_t.unsqueeze(0)
            loss = multi_step_loss(d, obs_t, act_t, rew_t, c.multi_step, generator, mask_t)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
            losses.append(float(loss.detach()))
        return {
            "gradient_steps": float(steps),
            "model_loss": float(np.mean(losses)) if losses else float("nan"),
        }
