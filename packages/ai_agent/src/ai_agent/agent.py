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

from ai_agent.config import AgentConfig, make_config
from ai_agent.files import atomic_write, load_checkpoint, plain_values
from ai_agent.models.dynamics import EnsembleDynamics
from ai_agent.objectives.free_energy import ExpectedFreeEnergy
from ai_agent.planning.cem import CrossEntropyPlanner
from ai_agent.training import Episode, ModelFitter, ReplayBuffer

__all__ = ["Agent"]


def _check_box(space: Any, name: str) -> spaces.Box:
    if not isinstance(space, spaces.Box):
        raise TypeError(f"{name} must be a gymnasium.spaces.Box, got {type(space).__name__}: {space}")
    if len(space.shape) != 1:
        raise ValueError(f"{name} must be 1-D, got shape {space.shape}")
    return space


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
        obs_space = _check_box(observation_space, "observation_space")
        act_space = _check_box(action_space, "action_space")
        if not (np.all(np.isfinite(act_space.low)) and np.all(np.isfinite(act_space.high))):
            raise ValueError(f"action_space must have finite bounds, got low={act_space.low}, high={act_space.high}")
        self.config = make_config(config) if isinstance(config, str) else config
        c = self.config
        c.validate()  # a config changed after it was made (its fields are checked at construction)
        if c.device.startswith("cuda") and not torch.cuda.is_available():
            raise ValueError(f"device={c.device!r} was asked for but no CUDA device is available")
        self.observation_space, self.action_space = obs_space, act_space
        self.device = torch.device(c.device)
        self.obs_size, self.action_size = obs_space.shape[0], act_space.shape[0]
        self.generator = torch.Generator(device=self.device).manual_seed(c.seed)
        self.rng = np.random.default_rng(c.seed)

        # torch's layers initialize their parameters from the global generator: seed it for them inside a
        # fork, so that building an agent leaves the caller's global random state as it was. Everything the
        # agent draws afterwards comes from its own generators.
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(c.seed)
            self.dynamics = EnsembleDynamics(self.obs_size, self.action_size, c.model).to(self.device)
        if c.model.imagined_state_bounds == "space":
            # Infinite bounds of the space clip nothing.
            space_low = np.asarray(obs_space.low, dtype=np.float64)
            space_high = np.asarray(obs_space.high, dtype=np.float64)
            self.dynamics.space_bounds = (space_low, space_high)
            self.dynamics.refresh_normalizers()
        self.fitter = ModelFitter(self.dynamics, c.training)
        self.planner = CrossEntropyPlanner(c.planner, self.obs_size, self.action_size, self.device)
        if self.planner.cache is not None:
            # The cache keeps raw observations and compares them in today's normalized units.
            self.planner.cache.normalize = self.dynamics.normalize_obs
        low = torch.as_tensor(act_space.low, dtype=torch.float32, device=self.device)
        high = torch.as_tensor(act_space.high, dtype=torch.float32, device=self.device)
        self.objective = ExpectedFreeEnergy(self.dynamics, c.objective, low, high)
        self.buffer = ReplayBuffer()
        self.episodes_seen = 0
        self.policy_only = False
        """Loaded from a published agent (``save_policy``): it evaluates, and refuses to train."""
        self._current: dict[str, list[Any]] = {"obs": [], "act": [], "rew": []}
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

    # ------------------------------------------------------------------ acting
    @property
    def exploring_randomly(self) -> bool:
        return self.episodes_seen < self.config.random_episodes

    def _check_trainable(self, call: str) -> None:
        if self.policy_only:
            raise ValueError(
                f"{call}: this agent was loaded from a published agent (save_policy's file, a finished run's "
                "final/agent.pt), which holds no replay buffer, optimizer or training generators: it evaluates "
                "only (act(..., evaluation=True), predict). To train on, load the run's checkpoint/agent.pt"
            )

    def _checked(self, value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
        """``value`` as float32 of ``shape``, or a ValueError naming it; before anything is stored."""
        array = np.asarray(value, dtype=np.float32)
        if array.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} must be finite, got {array.tolist()}")
        return array

    def act(self, observation: np.ndarray, evaluation: bool = False) -> np.ndarray:
        """The action for ``observation`` in env units (float32, within the action space)."""
        if not evaluation:
            self._check_trainable("act(evaluation=False)")
        observation = self._checked(observation, "observation", (self.obs_size,))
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
            replays = self._replay_proposals(state, generator) if evaluation else None
            plan, info = self.planner.plan(
                objective, state, generator, remember=not evaluation, cache_key=raw, extra=replays
            )
            self.last_plan, self._last_state = plan, state
            scaled = plan[0]
            if not evaluation:
                self.objective.update_dimension_scale()  # before the diagnosis scores the plan once more
                diagnosis = self.objective.diagnose(state, plan, self.diagnostics_generator)
                for key, value in {**diagnosis, "value_spread": info["value_spread"]}.items():
                    self._diagnostics.setdefault(key, []).append(value)
                if self.config.planner.action_selection == "sample":
                    assert self.planner.last_std is not None
                    std = self.planner.last_std[0].clamp_min(self.config.planner.min_action_std)
                    noise = torch.randn(scaled.shape, generator=self.generator, device=self.device)
                    scaled = (scaled + std * noise).clamp(-1.0, 1.0)
        first = self.objective.to_env_actions(scaled).cpu().numpy()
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

    def _replay_proposals(self, state: Tensor, generator: torch.Generator) -> Tensor | None:
        """``planner.replay_episodes``: candidates ``[M, H, A]`` in [-1, 1] from the best training episodes.

        Each of the highest-return stored episodes contributes the actions it executed from its state
        nearest (in today's normalized units) to ``state``, padded with the middle of the action space to
        the horizon, and ``replay_samples - 1`` copies with Gaussian noise of std ``replay_std``.
        """
        c = self.config.planner
        episodes = self.buffer.episodes
        if c.replay_episodes == 0 or not episodes:
            return None
        returns = np.array([float(ep.rewards.sum()) for ep in episodes])
        best = np.argsort(-returns, kind="stable")[: c.replay_episodes]
        low = torch.as_tensor(self.action_space.low, dtype=torch.float32, device=self.device)
        high = torch.as_tensor(self.action_space.high, dtype=torch.float32, device=self.device)
        sequences = []
        for index in best:
            episode = episodes[int(index)]
            observations = torch.as_tensor(episode.observations[:-1], dtype=torch.float32, device=self.device)
            nearest = int(torch.cdist(state.view(1, -1), self.dynamics.normalize_obs(observations)).argmin())
            actions = torch.as_tensor(episode.actions[nearest : nearest + c.horizon], device=self.device)
            sequence = torch.zeros(c.horizon, self.action_size, device=self.device)
            sequence[: len(actions)] = 2.0 * (actions - low) / (high - low) - 1.0
            sequences.append(sequence)
        replayed = torch.stack(sequences).repeat_interleave(c.replay_samples, dim=0)  # [k * samples, H, A]
        noise = c.replay_std * torch.randn(replayed.shape, generator=generator, device=self.device)
        noise[:: c.replay_samples] = 0.0  # the first of each episode's copies is exactly what it executed
        return (replayed + noise).clamp(-1.0, 1.0)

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
        observation = self._checked(observation, "observation", (self.obs_size,))
        next_observation = self._checked(next_observation, "next_observation", (self.obs_size,))
        action = self._checked(action, "action", (self.action_size,))
        reward = float(self._checked(reward, "reward", ()))
        if not evaluation:
            if not self._current["obs"]:
                self._current["obs"].append(np.asarray(observation, dtype=np.float32))
            self._current["obs"].append(np.asarray(next_observation, dtype=np.float32))
            self._current["act"].append(np.asarray(action, dtype=np.float32))
            self._current["rew"].append(np.float32(reward))
        if self.config.objective.intrinsic and self.config.objective.posterior and not self.exploring_randomly:
            d = self.dynamics
            with torch.no_grad():

                def t(x: Any) -> Tensor:
                    return torch.as_tensor(np.asarray(x, dtype=np.float32), device=self.device)

                self.objective.observe(
                    d.normalize_obs(t(observation)),
                    d.normalize_action(t(action)),
                    d.normalize_reward(t([reward])),
                    d.normalize_obs(t(next_observation)),
                )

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
        stats.update(self._diagnostics_summary())
        if not self._current["act"]:
            raise RuntimeError("end_episode() without any observe() since the last episode")
        episode = Episode(
            np.stack(self._current["obs"]), np.stack(self._current["act"]), np.array(self._current["rew"])
        )
        self._current = {"obs": [], "act": [], "rew": []}
        if self.episodes_seen > 0:  # a fitted model (and normalizers) to judge
            self.last_prediction_mse = self.prediction_mse(episode)
            stats.update(
                {
                    f"model_rmse_{k}": float(np.sqrt(np.mean(v / self._obs_var())))
                    for k, v in self.last_prediction_mse.items()
                }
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

    @torch.no_grad()
    def imagined_observations(self) -> np.ndarray:
        """What each member expects the last plan to do: ``[E, H + 1, S]`` raw observations (see
        :meth:`imagine_plan`), from the state the plan was made in."""
        if self.last_plan is None or self._last_state is None:
            raise RuntimeError("imagined_observations() needs a planned act() first (not a random-action step)")
        return self._imagine_normalized(self._last_state, self.last_plan)

    @torch.no_grad()
    def imagine_plan(self, observation: np.ndarray, plan: np.ndarray | Tensor) -> np.ndarray:
        """What each member expects ``plan`` (``[H, A]`` in [-1, 1]) to do from the raw ``observation``:
        ``[E, H + 1, S]`` raw observations. Each member follows its own mean prediction (no sampling noise),
        clipped like the imagined states."""
        state = self.dynamics.normalize_obs(torch.as_tensor(observation, dtype=torch.float32, device=self.device))
        return self._imagine_normalized(state, torch.as_tensor(plan, dtype=torch.float32, device=self.device))

    def _imagine_normalized(self, state: Tensor, plan: Tensor) -> np.ndarray:
        d = self.dynamics
        actions = d.normalize_action(self.objective.to_env_actions(plan))
        s = state.view(1, 1, -1).expand(d.members, 1, -1)
        states = [s]
        for t in range(actions.shape[0]):
            s = d.clip_state(d.predict(s, actions[t].view(1, 1, -1))[0])
            states.append(s)
        normalized = torch.cat(states, dim=1)  # [E, H + 1, S]
        return (normalized * d.obs_std + d.obs_mean).cpu().numpy()

    def _diagnostics_summary(self) -> dict[str, float]:
        """Per-episode summaries of the executed plans' diagnostics (empty after a random episode)."""
        d, self._diagnostics = self._diagnostics, {}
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

    def _obs_var(self) -> np.ndarray:
        """The observation normalizer's variance (raw units), to express errors in normalized units."""
        return np.square(self.dynamics.obs_std.cpu().numpy().astype(np.float64))

    @torch.no_grad()
    def prediction_mse(self, episode: Episode, horizon: int | None = None) -> dict[str, np.ndarray]:
        """Per-dimension mean squared errors (raw units) of the ensemble-mean predictions on ``episode``.

        ``one_step``: from every real state with the real action. ``horizon``: open loop from every start
        state over ``horizon`` steps (default: the planning horizon, at most the episode's length), each
        member on its own mean trajectory with the executed actions, clipped like the imagined states;
        the error is that of the members' mean at the last step.
        """
        d = self.dynamics

        def t(x: np.ndarray) -> Tensor:
            return torch.as_tensor(x, dtype=torch.float32, device=self.device)

        obs, act = d.normalize_obs(t(episode.observations)), d.normalize_action(t(episode.actions))
        std = d.obs_std

        def raw_error(predicted: Tensor, target: Tensor) -> np.ndarray:
            diff = (predicted - target) * std
            return diff.square().mean(dim=0).double().cpu().numpy()

        one_step = d.predict(obs[:-1].unsqueeze(0), act.unsqueeze(0))[0].mean(dim=0)
        steps = len(episode.actions)
        h = min(horizon or self.config.planner.horizon, steps)
        starts = steps - h + 1
        s = obs[:starts].unsqueeze(0).expand(d.members, -1, -1)
        for k in range(h):
            s = d.clip_state(d.predict(s, act[k : k + starts].unsqueeze(0))[0])
        return {"one_step": raw_error(one_step, obs[1:]), "horizon": raw_error(s.mean(dim=0), obs[h : h + starts])}

    # ------------------------------------------------------------------ persistence
    def state_dict(self, training_state: bool = True) -> dict[str, Any]:
        """Everything that ``load_state_dict`` needs to continue exactly, as tensors and plain Python values
        only (what ``torch.load(weights_only=True)`` reads).

        ``training_state=False``: only what acting in evaluation needs (``save_policy``'s published agent):
        the models, normalizers, plan cache, objective and evaluation generator, and of the replay buffer
        only the episodes that evaluations replay (``planner.replay_episodes``). No optimizer, no training
        generators: such an agent evaluates exactly as the full one does, but cannot train on.
        """
        cache = self.planner.cache.state_dict() if self.planner.cache is not None else None
        if training_state and cache is not None and torch.equal(cache["states"], self._planned_observations()):
            # The cache's states are the observations of the planned training steps, which the buffer holds.
            cache = {**cache, "states": None}
        state: dict[str, Any] = {
            "format": CHECKPOINT_FORMAT,
            "policy_only": not training_state,  # as SAC's published file says it
            "config": self.config.to_dict(),
            "dynamics": self.dynamics.state_dict(),
            "normalizers": plain_values(
                {n: getattr(self.dynamics, n).state_dict() for n in self.dynamics.normalizer_names}
            ),
            "buffer": self.buffer.state_dict() if training_state else self._replayed_episodes().state_dict(),
            "cache": cache,
            "objective": self.objective.state_dict(),
            "episodes_seen": self.episodes_seen,
            "evaluation_rng": self.evaluation_generator.get_state(),
        }
        if training_state:
            state.update(
                optimizer=self.fitter.optimizer.state_dict(),
                torch_rng=self.generator.get_state(),
                diagnostics_rng=self.diagnostics_generator.get_state(),
                numpy_rng=self.rng.bit_generator.state,
            )
        return state

    def _replayed_episodes(self) -> ReplayBuffer:
        """The stored episodes ``_replay_proposals`` draws from (the ``replay_episodes`` highest returns), in
        their stored order, so that it picks and orders them in a published agent as in the full one."""
        buffer = ReplayBuffer()
        k = self.config.planner.replay_episodes
        if k and self.buffer.episodes:
            returns = np.array([float(ep.rewards.sum()) for ep in self.buffer.episodes])
            for index in sorted(int(i) for i in np.argsort(-returns, kind="stable")[:k]):
                buffer.add(self.buffer.episodes[index])
        return buffer

    def _planned_observations(self) -> Tensor:
        """The observations the planner was called on in training, in order: every step of every stored
        episode after the random ones (what the plan cache stores while it has not wrapped around)."""
        episodes = self.buffer.episodes[self.config.random_episodes :]
        if not episodes:
            return torch.zeros(0, self.obs_size)
        return torch.from_numpy(np.concatenate([e.observations[:-1] for e in episodes])).float()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore ``state_dict``'s state; one without the training state (a published agent) leaves an
        agent that evaluates only (``policy_only``)."""
        training_state = not state.get("policy_only", False)
        self.dynamics.load_state_dict(state["dynamics"])
        for name, value in state["normalizers"].items():
            getattr(self.dynamics, name).load_state_dict(_arrays(value))
        self.dynamics.refresh_normalizers()
        if training_state:
            self.fitter.optimizer.load_state_dict(state["optimizer"])
        self.buffer.load_state_dict(state["buffer"])
        if self.planner.cache is not None and state["cache"] is not None:
            cache = dict(state["cache"])
            if cache["states"] is None:
                cache["states"] = self._planned_observations()
            self.planner.cache.load_state_dict(cache)
        self.objective.load_state_dict(state["objective"])
        self.episodes_seen = int(state["episodes_seen"])
        if training_state:
            self.generator.set_state(state["torch_rng"])
            self.diagnostics_generator.set_state(state["diagnostics_rng"])
            self.rng.bit_generator.state = state["numpy_rng"]
        self.evaluation_generator.set_state(state["evaluation_rng"])
        self.policy_only = not training_state

    def save(self, path: str | Path, training_state: bool = True) -> None:
        """Write everything needed to continue exactly where the agent is (atomically); with
        ``training_state=False``, only what evaluating needs (``save_policy``)."""
        spaces_ = {
            "observation_space": _box_state(self.observation_space),
            "action_space": _box_state(self.action_space),
        }
        state = {**spaces_, **self.state_dict(training_state)}
        atomic_write(path, lambda tmp: torch.save(state, tmp))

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
        state = load_checkpoint(path, "an agent", map_location=device or "cpu")
        if state.get("format") != CHECKPOINT_FORMAT or "config" not in state:
            raise ValueError(
                f"{path} is not an agent checkpoint of format {CHECKPOINT_FORMAT} (found format "
                f"{state.get('format', 'none')}): it was written by another version of ai_agent or is not an agent's"
            )
        config = AgentConfig.from_dict(state["config"])
        if device is not None:
            config.device = device
        agent = cls(_box(state["observation_space"]), _box(state["action_space"]), config)
        agent.load_state_dict(state)
        return agent


CHECKPOINT_FORMAT = 2
"""The version of ``Agent.save``'s file. 2: tensors and plain values only (``weights_only`` loads)."""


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
