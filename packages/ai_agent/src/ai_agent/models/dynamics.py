"""The probabilistic dynamics-and-reward ensemble, in normalized coordinates (docs/agent.md).

``EnsembleDynamics`` holds a transition ensemble f_e(s, a) -> next-state delta and a reward ensemble
g_e(s', a) -> reward, both Gaussian with a fixed (or learned) std, plus the running normalizers of
observations, actions and rewards and the observed bounds that clip imagined states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn

from ai_agent.config import ModelConfig, parse_input_differences
from ai_agent.models.ensemble import EnsembleMLP
from ai_agent.models.normalizer import RunningNormalizer

__all__ = ["EnsembleDynamics", "Rollout", "SharedRollout", "gaussian_log_prob"]

_HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)
DELTA_MIN_STD = 1e-3
"""Floor (raw units) of the std of one-step changes with ``model.standardize_deltas``: a column that barely
changes would otherwise get an unbounded output scale."""


def gaussian_log_prob(x: Tensor, mean: Tensor, std: Tensor) -> Tensor:
    """Elementwise log N(x; mean, std^2)."""
    z = (x - mean) / std
    return -0.5 * z * z - torch.log(std) - _HALF_LOG_2PI


@dataclass
class Rollout:
    """Imagined trajectories, one per member and candidate (normalized units).

    states: ``[E, N, H + 1, S]`` (index 0 is the start state); reward_mean and reward_sample: ``[E, N, H]``.
    """

    states: Tensor
    reward_mean: Tensor
    reward_sample: Tensor


@dataclass
class SharedRollout:
    """One imagined trajectory per candidate and every member's prediction along it (normalized units).

    states: ``[N, H + 1, S]`` (index 0 is the start state); prediction_mean, prediction_std:
    ``[E, N, H, S + 1]``, member e's Gaussian at step t over the next state (the first S entries, from the
    shared state at t) and the reward (the last, on the shared next state).
    """

    states: Tensor
    prediction_mean: Tensor
    prediction_std: Tensor

    @property
    def reward_mean(self) -> Tensor:
        """``[E, N, H]``."""
        return self.prediction_mean[..., -1]


class EnsembleDynamics(nn.Module):
    """Transition and reward ensembles with their normalizers.

    Shapes use E = members, S = observation size, A = action size; all tensors are normalized unless a
    name says ``raw``.
    """

    # Buffers (register_buffer), declared so that type checkers see tensors.
    obs_mean: Tensor
    obs_std: Tensor
    action_mean: Tensor
    action_std: Tensor
    reward_mean: Tensor
    reward_std: Tensor
    state_low: Tensor
    output_map: Tensor  # with model.relative_outputs only
    delta_scale: Tensor  # with model.standardize_deltas only
    state_high: Tensor

    def __init__(self, obs_size: int, action_size: int, config: ModelConfig) -> None:
        super().__init__()
        config.validate()  # a config changed after it was made (its fields are checked at construction)
        self.obs_size, self.action_size, self.members = obs_size, action_size, config.members
        self.config = config
        self.differences = parse_input_differences("model.input_differences", config.input_differences)
        self.relative = parse_input_differences("model.relative_outputs", config.relative_outputs)
        for key, entries in (("input_differences", self.differences), ("relative_outputs", self.relative)):
            for i, j, _ in entries:
                if not (0 <= i < obs_size and 0 <= j < obs_size):
                    raise ValueError(
                        f"model.{key} entry ({i}, {j}) names a column outside the {obs_size}-D observation"
                        f" (allowed: 0 ... {obs_size - 1})"
                    )
        inputs = obs_size + len(self.differences) + action_size
        self.transition = EnsembleMLP(
            config.members, inputs, obs_size, config.dynamics_hidden, config.activation,
            fixed_std=config.fixed_std, min_std=config.min_std, max_std=config.max_std,
        )  # fmt: skip
        self.reward = EnsembleMLP(
            config.members, inputs, 1, config.reward_hidden, config.activation,
            fixed_std=config.fixed_std, min_std=config.min_std, max_std=config.max_std,
        )  # fmt: skip
        self.obs_norm = RunningNormalizer(obs_size, config.obs_min_std)
        self.action_norm = RunningNormalizer(action_size, config.action_min_std)
        self.reward_norm = RunningNormalizer(1, config.reward_min_std)
        # Normalizer statistics as tensors (refreshed by update_normalizers), so the hot paths do no
        # numpy conversions.
        for name, size in (("obs", obs_size), ("action", action_size), ("reward", 1)):
            self.register_buffer(f"{name}_mean", torch.zeros(size))
            self.register_buffer(f"{name}_std", torch.ones(size))
        # Registered only when used, so that checkpoints of models without them load unchanged.
        if self.relative:
            self.register_buffer("output_map", torch.eye(obs_size))
        if config.standardize_deltas:
            self.delta_norm = RunningNormalizer(obs_size, DELTA_MIN_STD)
            self.register_buffer("delta_scale", torch.ones(obs_size))
        self.register_buffer("state_low", torch.full((obs_size,), -torch.inf))
        self.register_buffer("state_high", torch.full((obs_size,), torch.inf))
        self.space_bounds: tuple[np.ndarray, np.ndarray] | None = None
        """Raw (low, high) of the observation space, for ``model.imagined_state_bounds = "space"``."""

    def set_fixed_std(self, std: float) -> None:
        """Change a fixed-std model's predictive std (``model.fixed_std``) in place: what its predictions,
        the information term and the clamp's cap assume. The fitted means do not depend on it (the loss is
        then a scaled squared error, and Adam's steps do not depend on the loss's scale)."""
        if self.config.fixed_std is None:
            raise ValueError("this model learns its std (model.fixed_std = None): there is no fixed std to change")
        if not std > 0:
            raise ValueError(f"model.fixed_std must be > 0, got {std!r}")
        self.config.fixed_std = self.transition.fixed_std = self.reward.fixed_std = float(std)

    # ------------------------------------------------------------------ normalization
    @property
    def normalizer_names(self) -> tuple[str, ...]:
        """The attributes holding running normalizers, which a checkpoint saves."""
        names = ("obs_norm", "action_norm", "reward_norm")
        return (*names, "delta_norm") if self.config.standardize_deltas else names

    def update_normalizers(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray) -> None:
        """Fold one episode's raw data into the statistics and refresh the tensors and state bounds."""
        self.obs_norm.update(obs)
        if self.config.standardize_deltas and len(obs) > 1:
            self.delta_norm.update(self._output_frame(np.diff(np.asarray(obs, dtype=np.float64), axis=0)))
        self.action_norm.update(actions)
        self.reward_norm.update(np.asarray(rewards).reshape(-1, 1))
        self.refresh_normalizers()

    def refresh_normalizers(self) -> None:
        device = self.obs_mean.device
        for name, norm in (("obs", self.obs_norm), ("action", self.action_norm), ("reward", self.reward_norm)):
            mean = norm.mean if norm.count else np.zeros(norm.size)
            getattr(self, f"{name}_mean").copy_(torch.as_tensor(mean, dtype=torch.float32, device=device))
            getattr(self, f"{name}_std").copy_(torch.as_tensor(norm.std, dtype=torch.float32, device=device))
        if self.relative:
            # delta_state = output @ output_map: column i's change is its output plus c times column j's, with
            # c = k * std_j / std_i turning "k times raw column j" into column i's normalized units.
            m = np.eye(self.obs_size)
            for i, j, k in self.relative:
                m[j, i] = k * self.obs_norm.std[j] / self.obs_norm.std[i]
            self.output_map.copy_(torch.as_tensor(m, dtype=torch.float32, device=device))
        if self.config.standardize_deltas:
            scale = self.delta_norm.std / self.obs_norm.std if self.delta_norm.count else np.ones(self.obs_size)
            self.delta_scale.copy_(torch.as_tensor(scale, dtype=torch.float32, device=device))
        bounds = self.config.imagined_state_bounds
        raw: tuple[np.ndarray, np.ndarray] | None = None
        if bounds == "seen" and self.obs_norm.count:
            raw = (self.obs_norm.low, self.obs_norm.high)
        elif bounds == "space" and self.space_bounds is not None:
            raw = self.space_bounds
        if raw is not None:
            mean = self.obs_norm.mean if self.obs_norm.count else np.zeros(self.obs_size)
            low = (raw[0] - mean) / self.obs_norm.std
            high = (raw[1] - mean) / self.obs_norm.std
            self.state_low.copy_(torch.as_tensor(low, dtype=torch.float32, device=device))
            self.state_high.copy_(torch.as_tensor(high, dtype=torch.float32, device=device))

    def _output_frame(self, raw_delta: np.ndarray) -> np.ndarray:
        """Raw one-step changes ``[T, S]`` in the frame the transition predicts (``model.relative_outputs``)."""
        out = raw_delta.copy()
        for i, j, k in self.relative:
            out[:, i] = raw_delta[:, i] - k * raw_delta[:, j]
        return out

    def normalize_obs(self, obs: Tensor) -> Tensor:
        return (obs - self.obs_mean) / self.obs_std

    def normalize_action(self, action: Tensor) -> Tensor:
        return (action - self.action_mean) / self.action_std

    def normalize_reward(self, reward: Tensor) -> Tensor:
        return (reward - self.reward_mean) / self.reward_std

    def denormalize_reward(self, reward: Tensor) -> Tensor:
        return reward * self.reward_std + self.reward_mean

    def clip_state(self, state: Tensor) -> Tensor:
        return torch.clamp(state, self.state_low, self.state_high)

    # ------------------------------------------------------------------ prediction
    def features(self, state: Tensor) -> Tensor:
        """The models' state input: ``state`` plus ``model.input_differences``' columns (``[..., S + D]``)."""
        if not self.differences:
            return state
        raw = state * self.obs_std + self.obs_mean
        extra = [(raw[..., i] - k * raw[..., j]) / self.obs_std[i] for i, j, k in self.differences]
        return torch.cat((state, torch.stack(extra, dim=-1)), dim=-1)

    def predict(self, state: Tensor, action: Tensor) -> tuple[Tensor, Tensor]:
        """Next-state mean and std: ``[E or 1, B, S]`` and ``[E or 1, B, A]`` -> ``[E, B, S]`` each."""
        delta, std = self.transition(_cat_members(self.features(state), action))
        if self.config.standardize_deltas:
            delta, std = delta * self.delta_scale, std * self.delta_scale
        if self.relative:
            # The std stays per observation column (not propagated through the map), so that a fixed std
            # means the same in every column with the option on or off.
            delta = delta @ self.output_map
        return state + delta, std

    def predict_reward(self, next_state: Tensor, action: Tensor) -> tuple[Tensor, Tensor]:
        """Reward mean and std for ``[E or 1, B, S]``, ``[E or 1, B, A]`` -> ``[E, B, 1]`` each."""
        mean_std: tuple[Tensor, Tensor] = self.reward(_cat_members(self.features(next_state), action))
        return mean_std

    def imagine(self, state: Tensor, actions: Tensor, generator: torch.Generator | None = None) -> Rollout:
        """Roll every candidate out with every member, each member on its own sampled trajectory.

        ``state``: ``[S]`` normalized start state; ``actions``: ``[N, H, A]`` normalized actions.
        The next state is a reparametrized sample clipped to the observed bounds; the reward is scored on
        that sampled next state.
        """
        n, horizon, _ = actions.shape
        members = self.members
        eps = torch.randn(horizon, members, n, self.obs_size + 1, generator=generator, device=actions.device)
        s = state.view(1, 1, -1).expand(members, n, -1)
        states, reward_means, reward_samples = [s], [], []
        for t in range(horizon):
            a = actions[:, t].unsqueeze(0)
            mean, std = self.predict(s, a)
            s = self.clip_state(mean + std * eps[t, ..., :-1])
            r_mean, r_std = self.predict_reward(s, a)
            states.append(s)
            reward_means.append(r_mean[..., 0])
            reward_samples.append(r_mean[..., 0] + r_std[..., 0] * eps[t, ..., -1])
        return Rollout(torch.stack(states, dim=2), torch.stack(reward_means, dim=2), torch.stack(reward_samples, dim=2))

    def imagine_shared(
        self, state: Tensor, actions: Tensor, propagation: str = "sample", generator: torch.Generator | None = None
    ) -> SharedRollout:
        """Roll every candidate out along one trajectory, recording all E members' predictions on it.

        ``propagation="sample"`` (PETS' TS1): each step, each candidate's next state is a reparametrized
        sample of a member drawn uniformly at random, so the trajectory spreads as the model's uncertainty
        does; ``"mean"``: the members' mean prediction plus their mean std times noise. The state is
        clipped to the observed bounds. Costs E forward passes per step, like :meth:`imagine`.
        """
        if propagation not in ("sample", "mean"):
            raise ValueError(f"unknown propagation {propagation!r}; allowed: 'sample', 'mean'")
        n, horizon, _ = actions.shape
        members, device, size = self.members, actions.device, self.obs_size
        eps = torch.randn(horizon, n, size, generator=generator, device=device)
        if propagation == "sample":
            pick = torch.randint(members, (horizon, 1, n, 1), generator=generator, device=device)
        # Written in place step by step: stacking H tensors afterwards would copy them all once more.
        pred_mean = torch.empty(members, n, horizon, size + 1, device=device)
        pred_std = torch.empty(members, n, horizon, size + 1, device=device)
        states = torch.empty(n, horizon + 1, size, device=device)
        states[:, 0] = state
        s = state.view(1, 1, -1).expand(1, n, -1)
        for t in range(horizon):
            a = actions[:, t].unsqueeze(0)
            mean, std = self.predict(s, a)  # [E, N, S]
            if propagation == "sample":
                index = pick[t].expand(1, n, size)
                chosen = mean.gather(0, index)[0] + std.gather(0, index)[0] * eps[t]
            else:
                chosen = mean.mean(dim=0) + std.mean(dim=0) * eps[t]
            s = self.clip_state(chosen).unsqueeze(0)
            r_mean, r_std = self.predict_reward(s, a)
            states[:, t + 1] = s[0]
            pred_mean[:, :, t, :size], pred_mean[:, :, t, size:] = mean, r_mean
            pred_std[:, :, t, :size], pred_std[:, :, t, size:] = std, r_std
        return SharedRollout(states, pred_mean, pred_std)


def _cat_members(x: Tensor, y: Tensor) -> Tensor:
    """Concatenate features of two ``[E or 1, B, *]`` tensors, broadcasting the member axis."""
    if x.shape[0] != y.shape[0]:
        members = max(x.shape[0], y.shape[0])
        x, y = x.expand(members, -1, -1), y.expand(members, -1, -1)
    return torch.cat((x, y), dim=-1)
