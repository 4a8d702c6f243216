"""The expected-free-energy MPC agent: ``act`` / ``observe`` / ``end_episode`` / ``save`` / ``load``.

It works on any Gymnasium environment with 1-D Box observation and action spaces. Per step it
normalizes the observation, plans an action sequence with CEM on the expected free energy and executes
the first action; after each training episode it stores the episode, updates the normalizers and fits
the ensembles. The first ``random_episodes`` episodes act uniformly at random.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import Tensor

from ai_agent import checkpoint
from ai_agent.actions import ActionScaler
from ai_agent.checkpoint import CHECKPOINT_FORMAT
from ai_agent.config import AgentConfig, make_config
from ai_agent.imagination import Imagination
from ai_agent.models.dynamics import EnsembleDynamics
from ai_agent.objectives.free_energy import ExpectedFreeEnergy
from ai_agent.planning.cem import CrossEntropyPlanner
from ai_agent.planning.replay import replay_proposals
from ai_agent.training import Episode, EpisodeRecorder, ModelFitter, ReplayBuffer

__all__ = ["CHECKPOINT_FORMAT", "Agent"]


def _check_box(space: Any, name: str) -> spaces.Box:
    if not isinstance(space, spaces.Box):
        raise TypeError(f"{name} must be a gymnasium.spaces.Box, got {type(space).__name__}: {space}")
    if len(space.shape) != 1:
        raise ValueError(f"{name} must be 1-D, got shape {space.shape}")
    return space


_POLICY_ONLY = (
    "this agent was loaded from a published agent (save_policy's file, a finished run's final/agent.pt), which "
    "holds no replay buffer, optimizer or training generators: it evaluates only (act(..., evaluation=True), "
    "predict). To train on, load the run's checkpoint/agent.pt"
)
"""Why a published agent refuses to train."""


def _checked_setup(
    observation_space: spaces.Space[Any], action_space: spaces.Space[Any], config: AgentConfig | str
) -> tuple[spaces.Box, spaces.Box, AgentConfig]:
    """The agent's spaces and config, checked (ValueError or TypeError naming what is wrong)."""
    obs_space = _check_box(observation_space, "observation_space")
    act_space = _check_box(action_space, "action_space")
    if not (np.all(np.isfinite(act_space.low)) and np.all(np.isfinite(act_space.high))):
        raise ValueError(f"action_space must have finite bounds, got low={act_space.low}, high={act_space.high}")
    c = make_config(config) if isinstance(config, str) else config
    c.validate()  # a config changed after it was made (its fields are checked at construction)
    if c.device.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device={c.device!r} was asked for but no CUDA device is available")
    return obs_space, act_space, c


def _build_dynamics(
    obs_space: spaces.Box, action_size: int, config: AgentConfig, device: torch.device
) -> EnsembleDynamics:
    """The agent's ensemble, its parameters drawn from ``config.seed``."""
    # torch's layers initialize their parameters from the global generator: seed it for them inside a
    # fork, so that building an agent leaves the caller's global random state as it was. Everything the
    # agent draws afterwards comes from its own generators.
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed)
        dynamics = EnsembleDynamics(obs_space.shape[0], action_size, config.model).to(device)
    if config.model.imagined_state_bounds == "space":
        # Infinite bounds of the space clip nothing.
        space_low = np.asarray(obs_space.low, dtype=np.float64)
        space_high = np.asarray(obs_space.high, dtype=np.float64)
        dynamics.space_bounds = (space_low, space_high)
        dynamics.refresh_normalizers()
    return dynamics


def _checked(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as float32 of ``shape``, or a ValueError naming it; before anything is stored."""
    array = np.asarray(value, dtype=np.float32)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


def _summarize_diagnostics(d: dict[str, list[float]]) -> dict[str, float]:
    """Per-episode summaries of the executed plans' diagnostics (empty after a random episode)."""
    out: dict[str, float] = {}
    if "information_gain" in d:
        # The first planned step's plan is scored under a uniform posterior (the within-episode posterior
        # log-weights start at 0); later ones carry the weights' differences, which grow with every step.
        out["information_gain_first"] = float(d["information_gain"][0])
        out["information_gain_mean"] = float(np.mean(d["information_gain"]))
        out["information_gain_max"] = float(np.max(d["information_gain"]))
    for key in ("extrinsic", "saturated_fraction", "value_spread"):
        if key in d:
            out[f"{key}_mean" if key == "extrinsic" else key] = float(np.nanmean(d[key]))
    # Per dimension (saturated_fraction_<d>): which observation dimensions' entries sit at the clamp.
    for key in d:
        if key.startswith("saturated_fraction_"):
            out[key] = float(np.nanmean(d[key]))
    return out


class Agent:
    """Active-inference MPC (or its non-intrinsic twin with ``config.objective.intrinsic = False``).

    Args:
        observation_space: a 1-D Box.
        action_space: a 1-D Box with finite bounds.
        config: an :class:`AgentConfig` or the name of a preset (``"paper"``, ``"fast"``); default ``"fast"``,
            the same as ``AgentConfig()``, ``make_config()`` and the command line's.
    """

    def __init__(
        self, observation_space: spaces.Space[Any], action_space: spaces.Space[Any], config: AgentConfig | str = "fast"
    ) -> None:
        obs_space, act_space, c = _checked_setup(observation_space, action_space, config)
        self.config, self.observation_space, self.action_space = c, obs_space, act_space
        self.device = torch.device(c.device)
        self.obs_size, self.action_size = obs_space.shape[0], act_space.shape[0]
        self.generator = torch.Generator(device=self.device).manual_seed(c.seed)
        self.rng = np.random.default_rng(c.seed)

        self.dynamics = _build_dynamics(obs_space, self.action_size, c, self.device)
        self.fitter = ModelFitter(self.dynamics, c.training)
        self.planner = CrossEntropyPlanner(c.planner, self.obs_size, self.action_size, self.device)
        if self.planner.cache is not None:
            # The cache keeps raw observations and compares them in today's normalized units.
            self.planner.cache.normalize = self.dynamics.normalize_obs
        scaler = ActionScaler.from_space(act_space, self.device)
        self.objective = ExpectedFreeEnergy(self.dynamics, c.objective, scaler.low, scaler.high)
        self.actions = self.objective.actions
        """The scaler between the planner's [-1, 1] actions and the env's (the objective's own)."""
        self.imagination = Imagination(self.dynamics, self.actions)
        self.buffer = ReplayBuffer()
        self.episodes_seen = 0
        self.policy_only = False
        """Loaded from a published agent (``save_policy``): it evaluates, and refuses to train."""
        self._current = EpisodeRecorder()
        self._planning_time = 0.0
        self._planning_steps = 0
        # Diagnostics of the executed plans draw from their own generator, so that switching them off (or
        # changing them) leaves the agent's behaviour unchanged.
        self.diagnostics_generator = torch.Generator(device=self.device).manual_seed(c.seed + 1)
        # Evaluation episodes plan with their own generator too: how often and how many evaluations run
        # does not change what the agent does in training.
        self.evaluation_generator = torch.Generator(device=self.device).manual_seed(c.seed + 2)
        self._diagnostics: dict[str, list[float]] = {}
        self.last_plan: Tensor | None = None
        """The last planned action sequence ``[H, A]`` in [-1, 1] (its first action was executed)."""
        self._last_state: Tensor | None = None
        self.last_prediction_mse: dict[str, np.ndarray] = {}
        """Per-dimension mean squared errors (raw units) of the model's predictions on the last training
        episode, before it was trained on: ``one_step`` and ``horizon`` (open loop over the planning horizon)."""

    @property
    def exploring_randomly(self) -> bool:
        return self.episodes_seen < self.config.random_episodes

    def _check_trainable(self, call: str) -> None:
        if self.policy_only:
            raise ValueError(f"{call}: {_POLICY_ONLY}")

    def act(self, observation: np.ndarray, evaluation: bool = False) -> np.ndarray:
        """The action for ``observation`` in env units (float32, within the action space)."""
        if not evaluation:
            self._check_trainable("act(evaluation=False)")
        observation = _checked(observation, "observation", (self.obs_size,))
        low, high = self.action_space.low, self.action_space.high
        if self.exploring_randomly and not evaluation:
            return self.rng.uniform(low, high).astype(np.float32)
        start = time.perf_counter()
        with torch.no_grad():
            state = self.dynamics.normalize_obs(torch.as_tensor(observation, dtype=torch.float32, device=self.device))

            generator = self.evaluation_generator if evaluation else self.generator

            def objective(candidates: torch.Tensor) -> torch.Tensor:
                return self.objective(state, candidates, evaluation=evaluation, generator=generator)[0]

            raw = torch.as_tensor(observation, dtype=torch.float32, device=self.device)
            replays = None  # evaluations also plan from the best training episodes' actions (replay_episodes)
            if evaluation:
                replays = replay_proposals(
                    self.buffer, state, self.config.planner, self.dynamics, self.actions, generator
                )
            plan, info = self.planner.plan(objective, state, generator, not evaluation, cache_key=raw, extra=replays)
            self.last_plan, self._last_state = plan, state
            scaled = plan[0]
            if not evaluation:
                self.objective.update_dimension_scale()  # before the diagnosis scores the plan once more
                diagnosis = self.objective.diagnose(state, plan, self.diagnostics_generator)
                for key, value in {**diagnosis, "value_spread": info["value_spread"]}.items():
                    self._diagnostics.setdefault(key, []).append(value)
                if self.config.planner.action_selection == "sample":
                    scaled = self.planner.sample_first_action(scaled, self.generator)
        first = self.actions.to_env(scaled).cpu().numpy()
        self._planning_time += time.perf_counter() - start
        self._planning_steps += 1
        action: np.ndarray = np.clip(first, low, high).astype(np.float32)
        return action

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """stable-baselines3's policy interface: the evaluation action (information term off) and no
        recurrent state, so that ``evaluate_policy(agent, env)`` and rl-zoo-style scripts work unchanged.

        ``observation`` is one observation or a batch of one (a ``VecEnv`` of one env); the actions come
        back in the same shape. ``episode_start`` (SB3 passes it every step) starts a new plan where it is
        true: the planner's warm start does not carry over from another episode. Planning is sequential
        and stateful, so a batch of several envs is refused. ``deterministic=False`` is refused too: the
        exploring actions are those of training (``act`` followed by ``observe``), which change the agent.
        """
        if not deterministic:
            raise ValueError(
                "predict(deterministic=False) is not offered: the agent explores only while it trains "
                "(act + observe + end_episode); predict gives its evaluation action"
            )
        obs = np.asarray(observation, dtype=np.float32)
        batched = obs.ndim == 2
        if batched and obs.shape[0] != 1:
            raise ValueError(f"predict plans for one env at a time, got a batch of {obs.shape[0]} observations")
        if episode_start is not None and bool(np.any(episode_start)):
            self.planner.reset()
            self.objective.start_episode()
        action = self.act(obs[0] if batched else obs, evaluation=True)
        self._planning_time, self._planning_steps = 0.0, 0  # predict keeps no episode statistics
        return (action[None] if batched else action), None

    def reset(self) -> None:
        """Forget the plan of the last call: the next ``act`` or ``predict`` plans afresh, as at an episode's start.

        With ``planner.warm_start`` (the ``fast`` preset's) each plan starts from the previous one shifted by a
        step, so two calls on the same observation differ; ``end_episode`` and ``predict``'s
        ``episode_start`` forget it too. The objective's episode state (the members' posterior weights) is
        cleared with it. The generators go on where they are: ``evaluation_generator.manual_seed(k)`` after
        a reset repeats an evaluation action exactly.
        """
        self.planner.reset()
        self.objective.start_episode()

    def observe(
        self,
        observation: np.ndarray,
        action: np.ndarray,
        reward: float,
        next_observation: np.ndarray,
        evaluation: bool = False,
    ) -> None:
        """Record a transition; evaluation transitions are not stored. Non-finite or wrong-shaped values are
        refused with a ValueError before anything is recorded."""
        if not evaluation:
            self._check_trainable("observe(evaluation=False)")
        observation = _checked(observation, "observation", (self.obs_size,))
        next_observation = _checked(next_observation, "next_observation", (self.obs_size,))
        action = _checked(action, "action", (self.action_size,))
        reward = float(_checked(reward, "reward", ()))
        if not evaluation:
            self._current.add(observation, action, reward, next_observation)
        if self.config.objective.intrinsic and self.config.objective.posterior and not self.exploring_randomly:
            self.objective.observe_env(observation, action, reward, next_observation)

    def end_episode(self, evaluation: bool = False) -> dict[str, float]:
        """Close the episode; after a training episode store it and fit the models. Returns statistics."""
        if not evaluation:
            self._check_trainable("end_episode(evaluation=False)")
        stats = {
            "planning_hz": self._planning_steps / self._planning_time if self._planning_time > 0 else float("nan"),
            "planning_s": self._planning_time,
        }
        self._planning_time, self._planning_steps = 0.0, 0
        self.planner.reset()
        self.objective.start_episode()
        if evaluation:
            return stats
        stats.update(_summarize_diagnostics(self._diagnostics))
        self._diagnostics.clear()
        stats.update(self.update(self._current.finish()))
        return stats

    def update(self, episode: Episode) -> dict[str, float]:
        """Learn from a finished training episode: judge the model on it (``model_rmse_*``, before it has
        seen it), store it, update the normalizers and the adaptive reward weight, and fit the ensembles
        (``ModelFitter``). Returns the statistics. ``end_episode`` calls it; the one place the model learns."""
        stats: dict[str, float] = {}
        if self.episodes_seen > 0:  # a fitted model (and normalizers) to judge
            self.last_prediction_mse = self.imagination.prediction_mse(episode, self.config.planner.horizon)
            stats.update(
                {f"model_rmse_{k}": self.imagination.normalized_rmse(v) for k, v in self.last_prediction_mse.items()}
            )
        self.buffer.add(episode)
        self.dynamics.update_normalizers(episode.observations, episode.actions, episode.rewards)
        if not self.exploring_randomly:
            self.objective.update_reward_weight(episode.rewards.tolist())
        self.episodes_seen += 1
        start = time.perf_counter()
        fit = self.fitter.fit(self.buffer, self.rng, self.generator)
        stats.update(fit, fit_s=time.perf_counter() - start, reward_weight=float(self.objective.reward_weight))
        return stats

    def imagined_observations(self) -> np.ndarray:
        """What each member expects the last plan to do: ``[E, H + 1, S]`` raw observations (see
        :meth:`imagine_plan`), from the state the plan was made in."""
        if self.last_plan is None or self._last_state is None:
            raise RuntimeError("imagined_observations() needs a planned act() first (not a random-action step)")
        return self.imagination.plan(self._last_state, self.last_plan)

    def imagine_plan(self, observation: np.ndarray, plan: np.ndarray | Tensor) -> np.ndarray:
        """What each member expects ``plan`` (``[H, A]`` in [-1, 1]) to do from the raw ``observation``:
        ``[E, H + 1, S]`` raw observations. Each member follows its own mean prediction (no sampling noise),
        clipped like the imagined states."""
        return self.imagination.plan_from(observation, plan)

    def state_dict(self, training_state: bool = True) -> dict[str, Any]:
        """Everything that ``load_state_dict`` needs to continue exactly, as tensors and plain Python values
        only (``torch.load(weights_only=True)`` reads it); ``training_state=False``: what evaluating needs
        (``save_policy``). The format is :mod:`ai_agent.checkpoint`'s."""
        return checkpoint.agent_state(self, training_state)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore ``state_dict``'s state; one without the training state (a published agent) leaves an
        agent that evaluates only (``policy_only``)."""
        checkpoint.load_agent_state(self, state)

    def save(self, path: str | Path, training_state: bool = True) -> None:
        """Write everything needed to continue exactly where the agent is (atomically); with
        ``training_state=False``, only what evaluating needs (``save_policy``)."""
        checkpoint.write_agent_file(self, path, training_state)

    def save_policy(self, path: str | Path) -> None:
        """Write the agent as it evaluates, without its training state (``state_dict(training_state=False)``):
        a run's published agent. ``load`` reads it back into an agent that evaluates exactly as this one
        (``act(..., evaluation=True)``, ``predict``) and refuses to train."""
        self.save(path, training_state=False)

    @classmethod
    def load(cls, path: str | Path, device: str | None = None) -> Agent:
        """An agent from ``save``'s file (a run's ``checkpoint/agent.pt``) or ``save_policy``'s (a finished
        run's ``final/agent.pt``: an agent that evaluates only).

        The file is read with ``torch.load(weights_only=True)``: tensors and plain values only, so a file from
        anyone cannot run code here. A file that needs more (another program's pickle, or an agent file of
        another format) is refused with a ValueError that says so.
        """
        observation_space, action_space, config, state = checkpoint.read_agent_file(path, device)
        agent = cls(observation_space, action_space, config)
        agent.load_state_dict(state)
        return agent
