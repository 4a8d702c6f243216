"""Soft Actor-Critic from stable-baselines3, trained by SB3's own ``learn`` loop, episode by episode.

The env is wrapped in SB3's ``Monitor`` (episode return and length) and a wrapper that resets episode
``k`` with ``seed + k``, the convention of the MPC agents. ``train_episode`` calls ``learn`` one step at a
time until the episode ends, so SB3 does exactly what one long ``learn`` call would do (one gradient step
per env step after ``learning_starts``) while the runner gets the episode boundaries it needs for
evaluations, metrics and checkpoints. A checkpoint holds the model, its replay buffer and every random
generator SB3 draws from, so a resumed run continues bit for bit.

Given a :class:`~baselines.config.HERConfig`, the same trainer is SAC + Hindsight Experience Replay: it
trains on the goal-conditioned form of the task (``tilted_envs.GOAL_TASKS``, goals from ``config.goal``)
with SB3's ``HerReplayBuffer``, and evaluates on the task's own target. Success, in training and in
evaluation, always means the task's target zone (``info["in_target"]``), not the episode's goal.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import SAC, HerReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from ai_agent.episodes import EpisodeResult, StepCallback, rollout
from baselines.config import HERConfig, SACConfig

__all__ = ["SACTrainer", "SeededResets"]


class SeededResets(gym.Wrapper):
    """Reset number ``k`` uses ``seed + k`` whatever seed the caller passes (SB3 passes none after the first)."""

    def __init__(self, env: gym.Env, seed: int) -> None:
        super().__init__(env)
        self.base_seed, self.resets = seed, 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        seed = self.base_seed + self.resets
        self.resets += 1
        return self.env.reset(seed=seed, options=options)


class _EpisodeRecorder(BaseCallback):
    """Collects the step infos, success and task return of the running episode, and the Monitor's summary
    at its end (and tells ``on_step`` of every step).

    On the goal-conditioned env the Monitor's return is the *goal's* (HER's training reward); the bench
    reports the *task's* return for every agent, summed here from each step's info.
    """

    def __init__(self, on_step: StepCallback | None = None) -> None:
        super().__init__()
        self.step_callback = on_step
        self.infos: list[dict[str, Any]] = []
        self.success = False
        self.task_return = 0.0
        self.episode: dict[str, float] | None = None

    def _on_step(self) -> bool:
        info = self.locals["infos"][0]
        self.infos.append(info)
        if self.step_callback is not None:
            self.step_callback(info)
        self.success |= _in_target(info)
        if "in_target" in info:
            self.task_return += float(info["in_target"]) + float(info["action_reward"])
        if self.locals["dones"][0]:
            self.episode = info["episode"]  # written by Monitor: r (return), l (length), t
        return True


def _in_target(info: dict[str, Any]) -> bool:
    """The ball lies in the task's target zone (the goal-conditioned env's ``is_success`` is its own goal)."""
    return bool(info.get("in_target", info.get("is_success", False)))


class SACTrainer:
    """SAC (or SAC + HER, given a ``HERConfig``) on a tilted task, as a learner of ``ai_agent.loop.run_loop``."""

    random_episodes = 0
    """SAC's warm-up is ``learning_starts`` steps of random actions; its deterministic policy is evaluated
    from the start (as SB3's ``EvalCallback`` does)."""

    def __init__(self, task: str, config: SACConfig, seed: int, total_steps: int, render_size: int = 320) -> None:
        self.task, self.config, self.seed, self.render_size = task, config, seed, render_size
        self.her = isinstance(config, HERConfig)
        if isinstance(config, HERConfig):
            from tilted_envs import GOAL_TASKS

            if task not in GOAL_TASKS:
                raise ValueError(f"sac-her needs a task with a goal-conditioned form ({', '.join(GOAL_TASKS)})")
            self.eval_task, train_env = GOAL_TASKS[task], gym.make(GOAL_TASKS[task], goal=config.goal)
            extra: dict[str, Any] = {
                "replay_buffer_class": HerReplayBuffer,
                "replay_buffer_kwargs": {
                    "n_sampled_goal": config.n_sampled_goal,
                    "goal_selection_strategy": config.goal_selection_strategy,
                },
            }
        else:
            self.eval_task, train_env, extra = task, gym.make(task), {}
        self._wrapper = SeededResets(Monitor(train_env, info_keywords=("is_success",)), seed)
        self.vec_env = DummyVecEnv([lambda: self._wrapper])
        # Evaluation episodes run here: for HER, the goal-conditioned env with the task's target as goal.
        self.env = gym.make(self.eval_task)
        self.model = SAC(
            "MultiInputPolicy" if self.her else "MlpPolicy",
            self.vec_env,
            learning_rate=config.learning_rate,
            # A buffer larger than the whole run only costs memory and checkpoint time.
            buffer_size=max(1, min(config.buffer_size, total_steps)),
            learning_starts=config.learning_starts,
            batch_size=config.batch_size,
            tau=config.tau,
            gamma=config.gamma,
            train_freq=config.train_freq,
            gradient_steps=config.gradient_steps,
            ent_coef=config.ent_coef if config.ent_coef.startswith("auto") else float(config.ent_coef),
            policy_kwargs={"net_arch": list(config.net_arch)},
            seed=seed,
            device="cpu",
            verbose=0,
            **extra,
        )
        self.model.set_logger(configure(None, []))  # no stdout tables; the runner writes the metrics

    def train_episode(self, seed: int, on_step: StepCallback | None = None) -> EpisodeResult:
        expected = self._wrapper.base_seed + self._wrapper.resets - 1
        if self.model._last_obs is not None and seed != expected:
            raise RuntimeError(f"SAC's env was reset with seed {expected}, the runner expected {seed}")
        recorder = _EpisodeRecorder(on_step)
        while recorder.episode is None:
            self.model.learn(total_timesteps=1, reset_num_timesteps=False, callback=recorder, progress_bar=False)
        ep = recorder.episode
        ret = recorder.task_return if self.her else float(ep["r"])
        return EpisodeResult(ret, recorder.success, int(ep["l"]), infos=recorder.infos)

    def evaluate(self, seed: int, render: bool = False, on_step: StepCallback | None = None) -> EpisodeResult:
        size = self.render_size
        env = gym.make(self.eval_task, render_mode="rgb_array", width=size, height=size) if render else self.env
        infos: list[dict[str, Any]] = []
        frames: list[np.ndarray] = []

        def each_step(info: dict[str, Any]) -> None:
            infos.append(info)
            if render:
                frames.append(np.asarray(env.render()))
            if on_step is not None:
                on_step(info)

        def policy(obs: Any) -> Any:
            return self.model.predict(obs, deterministic=True)[0]

        total, _, steps = rollout(env, policy, seed, each_step)
        if render:
            env.close()
        # The task's target, also when the env's goal is another.
        reached = any(_in_target(info) for info in infos)
        return EpisodeResult(total, reached, steps, infos=infos, frames=frames)

    def save(self, folder: Path) -> None:
        self.model.save(folder / "sac.zip")
        self.model.save_replay_buffer(folder / "replay_buffer.pkl")
        torch.save(
            {
                "resets": self._wrapper.resets,
                "torch_rng": torch.get_rng_state(),
                "numpy_rng": np.random.get_state(),
                "python_rng": random.getstate(),
                "action_space_rng": self.model.action_space.np_random.bit_generator.state,
            },
            folder / "sac_state.pt",
        )

    def load(self, folder: Path, replay_buffer: bool = True) -> None:
        """Continue from ``save``'s files; ``replay_buffer=False`` skips the buffer (enough to evaluate)."""
        state = torch.load(folder / "sac_state.pt", weights_only=False)
        self.model = SAC.load(folder / "sac.zip", env=self.vec_env, device="cpu")
        if replay_buffer:
            self.model.load_replay_buffer(folder / "replay_buffer.pkl")
        self.model.set_logger(configure(None, []))
        # Recreate the observation the interrupted run had after its last auto-reset (same seed).
        self._wrapper.resets = state["resets"] - 1
        self.model._last_obs = self.vec_env.reset()  # type: ignore[assignment]  # SB3 annotates it narrower than VecEnv.reset's return
        self.model._last_episode_starts = np.ones((1,), dtype=bool)
        # SAC.load reseeds everything; put back the generators' states at checkpoint time.
        torch.set_rng_state(state["torch_rng"])
        np.random.set_state(state["numpy_rng"])
        random.setstate(state["python_rng"])
        self.model.action_space.np_random.bit_generator.state = state["action_space_rng"]

    def close(self) -> None:
        self.vec_env.close()
        self.env.close()
