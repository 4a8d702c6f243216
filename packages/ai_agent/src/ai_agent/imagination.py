"""What the ensemble's members expect: every member's mean rollout, written once (mbrl-lib's ``ModelEnv``).

The planner's objective imagines *sampled* trajectories (``EnsembleDynamics.imagine`` and
``imagine_shared``, beside the model, since the information gain needs the samples); everything that asks
what each member expects a sequence of actions to do (the agent's ``imagine_plan``, the imagined paths
drawn by ``baselines``, the open-loop model error of every training episode, the benchmarks) follows each
member's own mean prediction, clipped like the imagined states, through :meth:`Imagination.member_means`.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from ai_agent.actions import ActionScaler
from ai_agent.models.dynamics import EnsembleDynamics
from ai_agent.training import Episode

__all__ = ["Imagination"]


class Imagination:
    """Each member's mean open-loop prediction of the ensemble ``dynamics``.

    Args:
        dynamics: the ensemble (its normalizers give the units).
        actions: the scaler between the planner's [-1, 1] actions and the env's.
    """

    def __init__(self, dynamics: EnsembleDynamics, actions: ActionScaler) -> None:
        self.dynamics, self.actions = dynamics, actions

    @torch.no_grad()
    def member_means(self, states: Tensor, actions: Tensor) -> Tensor:
        """Normalized start states ``[B, S]`` and normalized actions ``[B, H, A]`` -> each member's mean
        trajectory ``[E, B, H + 1, S]`` (normalized, the starts included), each step clipped like the imagined
        states."""
        d = self.dynamics
        s = states.unsqueeze(0).expand(d.members, -1, -1)
        trajectory = [s]
        for t in range(actions.shape[1]):
            s = d.clip_state(d.predict(s, actions[:, t].unsqueeze(0))[0])
            trajectory.append(s)
        return torch.stack(trajectory, dim=2)

    def raw(self, states: Tensor) -> Tensor:
        """Normalized observations in raw units."""
        return states * self.dynamics.obs_std + self.dynamics.obs_mean

    @torch.no_grad()
    def plan(self, state: Tensor, plan: Tensor) -> np.ndarray:
        """What each member expects ``plan`` (``[H, A]`` in [-1, 1]) to do from the normalized ``state``
        ``[S]``: ``[E, H + 1, S]`` raw observations."""
        actions = self.dynamics.normalize_action(self.actions.to_env(plan))
        means = self.member_means(state.view(1, -1), actions.unsqueeze(0))[:, 0]
        return self.raw(means).cpu().numpy()

    @torch.no_grad()
    def plan_from(self, observation: np.ndarray, plan: np.ndarray | Tensor) -> np.ndarray:
        """:meth:`plan` from a raw ``observation`` ``[S]`` (``plan`` as an array or tensor)."""
        device = self.dynamics.obs_std.device
        state = self.dynamics.normalize_obs(torch.as_tensor(observation, dtype=torch.float32, device=device))
        return self.plan(state, torch.as_tensor(plan, dtype=torch.float32, device=device))

    @torch.no_grad()
    def prediction_mse(self, episode: Episode, horizon: int) -> dict[str, np.ndarray]:
        """Per-dimension mean squared errors (raw units) of the ensemble-mean predictions on ``episode``.

        ``one_step``: from every real state with the real action. ``horizon``: open loop from every start
        state over ``horizon`` steps (at most the episode's length), each member on its own mean trajectory
        with the executed actions; the error is that of the members' mean at the last step.
        """
        d = self.dynamics
        device = d.obs_std.device

        def t(x: np.ndarray) -> Tensor:
            return torch.as_tensor(x, dtype=torch.float32, device=device)

        obs, act = d.normalize_obs(t(episode.observations)), d.normalize_action(t(episode.actions))
        std = d.obs_std

        def raw_error(predicted: Tensor, target: Tensor) -> np.ndarray:
            diff = (predicted - target) * std
            return diff.square().mean(dim=0).double().cpu().numpy()

        one_step = d.predict(obs[:-1].unsqueeze(0), act.unsqueeze(0))[0].mean(dim=0)
        steps = len(episode.actions)
        h = min(horizon, steps)
        starts = steps - h + 1
        # Start i's k-th action is the episode's action i + k.
        windows = torch.stack([act[k : k + starts] for k in range(h)], dim=1)  # [starts, h, A]
        # The last step as its own contiguous tensor, so that the mean over members adds in the same order.
        last = self.member_means(obs[:starts], windows)[:, :, -1].contiguous()  # [E, starts, S]
        return {"one_step": raw_error(one_step, obs[1:]), "horizon": raw_error(last.mean(dim=0), obs[h : h + starts])}

    def normalized_rmse(self, mse: np.ndarray) -> float:
        """A per-dimension raw mean squared error as one root mean square error in normalized units."""
        variance = np.square(self.dynamics.obs_std.cpu().numpy().astype(np.float64))
        return float(np.sqrt(np.mean(mse / variance)))
