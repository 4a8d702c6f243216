"""Soft Actor-Critic from stable-baselines3, trained by SB3's own ``learn`` loop, episode by episode.

The env is wrapped in SB3's ``Monitor`` (episode return and length) and a wrapper that resets episode
``k`` with ``seed + k``, the convention of the MPC agents. The run is one ``learn`` call, as with plain SB3:
it runs in a thread of its own, and a callback pauses it at the end of every episode (after that episode's
last gradient update) and hands the episode to the runner's ``train_episode``, which evaluates, records
and checkpoints in the pause, as SB3's ``EvalCallback`` would from inside ``learn``. Only one of the two
threads runs at a time, so SB3 draws from its random generators in the same order as in one plain
``learn`` call, and the parameters match it bit for bit. A checkpoint holds the model, its replay buffer and
every random generator SB3 draws from, so a resumed run continues bit for bit.

Given a :class:`~baselines.config.HERConfig`, the same learner is SAC + Hindsight Experience Replay: it
trains on the goal-conditioned form of the task (``tilted_envs.GOAL_TASKS``, goals from ``config.goal``)
with SB3's ``HerReplayBuffer``, and evaluates on the task's own target. Success, in training and in
evaluation, always means the task's target zone (``info["in_target"]``), not the episode's goal.
"""

from __future__ import annotations

import queue
import random
import threading
import weakref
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

from ai_agent.episodes import EpisodeResult, StepCallback, recording_steps, rollout
from ai_agent.files import atomic_write
from baselines.agents.seeding import SeededResets
from baselines.config import HERConfig, SACConfig

__all__ = ["SAC_FILE", "SAC_FORMAT", "SACLearner", "SeededResets", "sac_settings"]

SAC_FILE = "sac.pt"
"""The SAC learner's file in a checkpoint folder."""
SAC_FORMAT = 1
"""The version of ``SACLearner.save``'s file."""
_COUNTERS = (
    "num_timesteps",
    "_total_timesteps",
    "_num_timesteps_at_start",
    "_episode_num",
    "_current_progress_remaining",
    "_n_updates",
)
"""The plain-valued attributes of an SB3 off-policy model that its next ``learn`` steps depend on."""


def _buffer_state(buffer: Any) -> dict[str, Any]:
    """The filled part of an SB3 replay buffer (plain, dict or HER): its arrays as tensors, and its position."""
    filled = buffer.buffer_size if buffer.full else buffer.pos
    arrays: dict[str, Any] = {}
    for name, value in vars(buffer).items():
        if isinstance(value, np.ndarray) and value.dtype == object:
            # HER's per-transition info dicts: kept only with copy_info_dict, which the bench does not use.
            if any(bool(d) for d in value.ravel()[: filled * buffer.n_envs]):
                raise ValueError(f"the replay buffer's {name} holds info dicts, which this format does not store")
        elif isinstance(value, np.ndarray) and value.shape[:1] == (buffer.buffer_size,):
            arrays[name] = torch.from_numpy(value[:filled].copy())
        elif isinstance(value, np.ndarray):
            arrays[name] = torch.from_numpy(value.copy())  # e.g. HER's running episode starts, one per env
        elif isinstance(value, dict) and value and all(isinstance(v, np.ndarray) for v in value.values()):
            arrays[name] = {k: torch.from_numpy(v[:filled].copy()) for k, v in value.items()}
    return {"pos": int(buffer.pos), "full": bool(buffer.full), "arrays": arrays}


def _load_buffer_state(buffer: Any, state: dict[str, Any]) -> None:
    """Restore ``_buffer_state``'s buffer, also into a larger buffer (a run whose budget was raised: the
    buffer is sized to the run's length). A buffer that was exactly filled, never overwritten, then goes on
    filling where a buffer of the larger size from the start would."""
    filled = len(state["arrays"]["actions"])
    pos, full = state["pos"], state["full"]
    if filled > buffer.buffer_size:
        raise ValueError(f"a replay buffer of {filled} transitions does not fit one of {buffer.buffer_size}")
    if full and filled < buffer.buffer_size:
        if pos != 0:
            raise ValueError("a replay buffer that wrapped around cannot be moved into a larger one")
        pos, full = filled, False
    for name, value in state["arrays"].items():
        target = getattr(buffer, name)
        if isinstance(value, dict):
            for key, part in value.items():
                target[key][: len(part)] = part.numpy()
        elif target.shape[:1] == (buffer.buffer_size,):
            target[: len(value)] = value.numpy()
        else:
            target[...] = value.numpy()
    buffer.pos, buffer.full = pos, full


def _numpy_legacy_state(state: tuple[Any, ...]) -> dict[str, Any]:
    """``np.random.get_state()`` (a tuple holding a uint32 array) as tensors and plain values."""
    name, keys, pos, has_gauss, cached = state
    return {
        "name": name,
        "keys": torch.from_numpy(keys.astype(np.int64)),
        "pos": int(pos),
        "has_gauss": int(has_gauss),
        "cached_gaussian": float(cached),
    }


def _numpy_legacy_tuple(state: dict[str, Any]) -> tuple[Any, ...]:
    keys = state["keys"].numpy().astype(np.uint32)
    return (state["name"], keys, state["pos"], state["has_gauss"], state["cached_gaussian"])


class _EpisodeHandoff(BaseCallback):
    """Runs inside SB3's ``learn`` (in the learner's training thread) and hands each finished episode to the
    runner, pausing ``learn`` until the runner asks for the next one.

    An episode is handed over at the start of the rollout after its last step, not at that step's
    ``on_step``: SB3 stores a step's transition and makes its gradient update only after ``on_step``, so at
    the next ``on_rollout_start`` (or at the end of training) the model, its replay buffer and its counters
    are exactly those after the episode, and a checkpoint taken in the pause is the state a resumed run
    needs. While paused, nothing in SB3 runs, so the runner may evaluate, save and record.

    On the goal-conditioned env the Monitor's return is the *goal's* (HER's training reward); the bench
    reports the *task's* return for every agent, summed here from each step's info.
    """

    def __init__(self) -> None:
        super().__init__()
        # runner -> training thread: ("go", the next episode's step callback) or ("stop", None)
        self.to_learn: queue.SimpleQueue[tuple[str, StepCallback | None]] = queue.SimpleQueue()
        # training thread -> runner: ("episode", ...), ("ended", None) or ("error", the exception)
        self.to_runner: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self.started = False
        self._start(None)

    def _start(self, on_step: StepCallback | None) -> None:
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

    def _finished(self) -> tuple[str, Any]:
        assert self.episode is not None
        return "episode", (self.episode, self.infos, self.success, self.task_return)

    def _on_rollout_start(self) -> None:
        # With train_freq = 1 every step is a rollout: pause only before the first and after an episode's end.
        if self.started and self.episode is None:
            return
        if self.started:
            self.to_runner.put(self._finished())
        self.started = True
        command, on_step = self.to_learn.get()
        if command == "stop":
            raise _Stop
        self._start(on_step)

    def _on_training_end(self) -> None:
        if self.episode is not None:
            self.to_runner.put(self._finished())


class _Stop(Exception):
    """Raised inside ``learn`` to end the training thread while it is paused between episodes."""


def _learn(model: SAC, steps: int, handoff: _EpisodeHandoff) -> None:
    """The training thread: one ``learn`` call for the rest of the run's steps."""
    try:
        model.learn(total_timesteps=steps, reset_num_timesteps=False, callback=handoff, progress_bar=False)
        handoff.to_runner.put(("ended", None))
    except _Stop:
        pass
    except BaseException as e:  # handed to the runner's thread, which raises it
        handoff.to_runner.put(("error", e))


def _in_target(info: dict[str, Any]) -> bool:
    """The ball lies in the task's target zone (the goal-conditioned env's ``is_success`` is its own goal)."""
    return bool(info.get("in_target", info.get("is_success", False)))


def sac_settings(config: SACConfig, total_steps: int) -> dict[str, Any]:
    """``SAC(...)``'s keyword arguments for ``config`` in a run of ``total_steps`` env steps."""
    return {
        "learning_rate": config.learning_rate,
        # A buffer larger than the whole run only costs memory and checkpoint time.
        "buffer_size": max(1, min(config.buffer_size, total_steps)),
        "learning_starts": config.learning_starts,
        "batch_size": config.batch_size,
        "tau": config.tau,
        "gamma": config.gamma,
        "train_freq": config.train_freq,
        "gradient_steps": config.gradient_steps,
        "ent_coef": config.ent_coef if config.ent_coef.startswith("auto") else float(config.ent_coef),
        "policy_kwargs": {"net_arch": list(config.net_arch)},
        "verbose": 0,
    }


class SACLearner:
    """SAC (or SAC + HER, given a ``HERConfig``) on a tilted task, as a learner of ``ai_agent.loop.run_loop``."""

    random_episodes = 0
    """SAC's warm-up is ``learning_starts`` steps of random actions; its deterministic policy is evaluated
    from the start (as SB3's ``EvalCallback`` does)."""

    def __init__(
        self,
        task: str,
        config: SACConfig,
        seed: int,
        total_steps: int,
        render_size: int = 320,
        device: str = "cpu",
    ) -> None:
        self.task, self.config, self.seed, self.render_size = task, config, seed, render_size
        self.total_steps = total_steps
        self._handoff: _EpisodeHandoff | None = None
        self._thread: threading.Thread | None = None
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
        policy = "MultiInputPolicy" if self.her else "MlpPolicy"
        self.model = SAC(policy, self.vec_env, **sac_settings(config, total_steps), seed=seed, device=device, **extra)
        self.model.set_logger(configure(None, []))  # no stdout tables; the runner writes the metrics

    def train_episode(self, seed: int, on_step: StepCallback | None = None) -> EpisodeResult:
        """Train one episode: ``learn`` goes on in the training thread until the episode's last step and
        its gradient update are done, then pauses there until the next call."""
        expected = self._wrapper.base_seed + self._wrapper.resets - 1
        if self.model._last_obs is not None and seed != expected:
            raise RuntimeError(f"SAC's env was reset with seed {expected}, the runner expected {seed}")
        if self._thread is None:
            self._start_learning()
        assert self._handoff is not None
        self._handoff.to_learn.put(("go", on_step))
        kind, value = self._handoff.to_runner.get()
        if kind == "error":
            raise value
        if kind == "ended":
            raise RuntimeError(
                f"SAC has trained the {self.total_steps} steps it was built for (total_steps); "
                "a longer run needs a learner built with more"
            )
        episode, infos, success, task_return = value
        ret = task_return if self.her else float(episode["r"])
        return EpisodeResult(ret, success, int(episode["l"]), infos=infos)

    def _start_learning(self) -> None:
        """One ``learn`` call for the rest of the run, in a thread that pauses at every episode's end."""
        remaining = self.total_steps - self.model.num_timesteps
        if remaining < 1:
            raise RuntimeError(f"SAC has already trained the {self.total_steps} steps it was built for")
        self._handoff = _EpisodeHandoff()
        self._thread = threading.Thread(
            target=_learn, args=(self.model, remaining, self._handoff), name="sac-learn", daemon=True
        )
        self._thread.start()
        # A learner dropped without close() still ends its thread (which holds the model, not the learner).
        weakref.finalize(self, self._handoff.to_learn.put, ("stop", None))

    def evaluate(self, seed: int, render: bool = False, on_step: StepCallback | None = None) -> EpisodeResult:
        size = self.render_size
        env = gym.make(self.eval_task, render_mode="rgb_array", width=size, height=size) if render else self.env
        each_step, infos, frames = recording_steps(env, render, on_step)

        def policy(obs: Any) -> Any:
            return self.model.predict(obs, deterministic=True)[0]

        total, _, steps = rollout(env, policy, seed, each_step)
        if render:
            env.close()
        # The task's target, also when the env's goal is another.
        reached = any(_in_target(info) for info in infos)
        return EpisodeResult(total, reached, steps, infos=infos, frames=frames)

    def save(self, folder: Path, replay_buffer: bool = True) -> None:
        """``sac.pt``: the networks, optimizers, counters, replay buffer and every random generator SB3 draws
        from, as tensors and plain values (read back with ``weights_only=True``; SB3's own zip format
        unpickles arbitrary objects). ``replay_buffer=False`` leaves the buffer out."""
        model = self.model
        state: dict[str, Any] = {
            "format": SAC_FORMAT,
            "policy": model.policy.state_dict(),
            "actor_optimizer": model.actor.optimizer.state_dict(),
            "critic_optimizer": model.critic.optimizer.state_dict(),
            "log_ent_coef": model.log_ent_coef.detach().clone() if model.log_ent_coef is not None else None,
            "ent_coef_optimizer": model.ent_coef_optimizer.state_dict() if model.ent_coef_optimizer else None,
            "counters": {k: getattr(model, k) for k in _COUNTERS},
            "replay_buffer": _buffer_state(model.replay_buffer) if replay_buffer else None,
            "resets": self._wrapper.resets,
            "torch_rng": torch.get_rng_state(),
            "numpy_rng": _numpy_legacy_state(tuple(np.random.get_state(legacy=True))),
            "python_rng": random.getstate(),
            "action_space_rng": model.action_space.np_random.bit_generator.state,
        }
        atomic_write(folder / SAC_FILE, lambda tmp: torch.save(state, tmp))

    def save_policy(self, folder: Path) -> None:
        """``sac.pt`` with the actor alone (0.3 MB instead of 10-15 MB with the buffer): a published agent,
        enough to act and evaluate (``load(folder, replay_buffer=False)``), not to train on."""
        state = {"format": SAC_FORMAT, "actor": self.model.actor.state_dict(), "policy_only": True}
        atomic_write(folder / SAC_FILE, lambda tmp: torch.save(state, tmp))

    def load(self, folder: Path, replay_buffer: bool = True) -> None:
        """Continue from ``save``'s file; ``replay_buffer=False`` skips the buffer (enough to evaluate) and
        also reads ``save_policy``'s file."""
        from ai_agent.files import load_checkpoint

        state = load_checkpoint(folder / SAC_FILE, "a SAC", map_location=str(self.model.device))
        if state.get("format") != SAC_FORMAT:
            raise ValueError(
                f"{folder / SAC_FILE} is not a SAC checkpoint of format {SAC_FORMAT} (found {state.get('format')})"
            )
        if self._thread is not None:
            raise RuntimeError("load a checkpoint into a learner that has not trained yet")
        model = self.model  # built by __init__ with the run's settings: only its state is loaded
        if state.get("policy_only", False):
            if replay_buffer:
                raise ValueError(f"{folder / SAC_FILE} holds the policy alone (a published agent): it cannot resume")
            model.actor.load_state_dict(state["actor"])
            return
        model.policy.load_state_dict(state["policy"])
        model.actor.optimizer.load_state_dict(state["actor_optimizer"])
        model.critic.optimizer.load_state_dict(state["critic_optimizer"])
        if model.ent_coef_optimizer is not None and model.log_ent_coef is not None:
            with torch.no_grad():
                model.log_ent_coef.copy_(state["log_ent_coef"])  # in place: the optimizer holds this tensor
            model.ent_coef_optimizer.load_state_dict(state["ent_coef_optimizer"])
        for key, value in state["counters"].items():
            setattr(model, key, value)
        if replay_buffer:
            if state["replay_buffer"] is None:
                raise ValueError(f"{folder / SAC_FILE} holds no replay buffer (a published agent): it cannot resume")
            _load_buffer_state(model.replay_buffer, state["replay_buffer"])
        # Recreate the observation the interrupted run had after its last auto-reset (same seed).
        self._wrapper.resets = state["resets"] - 1
        # SAC(seed=...) queued its seed for the next reset; this reset continues the checkpoint's sequence.
        self.vec_env._reset_seeds()
        model._last_obs = self.vec_env.reset()  # type: ignore[assignment]  # SB3 annotates it narrower than VecEnv.reset's return
        model._last_episode_starts = np.ones((1,), dtype=bool)
        # Put back the generators' states at checkpoint time (building the model seeded them afresh).
        torch.set_rng_state(state["torch_rng"])
        np.random.set_state(_numpy_legacy_tuple(state["numpy_rng"]))
        random.setstate(state["python_rng"])
        model.action_space.np_random.bit_generator.state = state["action_space_rng"]

    def close(self) -> None:
        if self._thread is not None and self._handoff is not None:
            self._handoff.to_learn.put(("stop", None))
            self._thread.join()
            self._thread = None
        self.vec_env.close()
        self.env.close()
