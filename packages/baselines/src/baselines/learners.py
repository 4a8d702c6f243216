"""The bench's learners: built for a (task, agent) by ``make_learner``, the one factory for training,
publishing and evaluation alike, and loaded back from a run folder (``read_run_config``, ``agent_folder``,
``load_learner``).

It sits below ``runner`` (which trains them), ``evaluate``, ``imagined`` and ``information_map`` (which load
them), and imports none of those: what a run folder holds and how to build its learner is what they share.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ai_agent.loop import ENV_MODULE, PUBLISHED, find_checkpoint, import_env_module
from baselines.config import SAC_AGENTS

__all__ = ["agent_folder", "load_learner", "make_learner", "read_run_config"]


def make_learner(
    task: str,
    agent: str,
    own_config: dict[str, Any],
    seed: int,
    episodes: int,
    device: str = "cpu",
    render_size: int = 320,
) -> Any:
    """The one place a bench's learner is built, for training, publishing and evaluation alike: a
    ``SACLearner`` (SAC's or SAC + HER's ``own_config``, as a run's ``config.json`` records it under
    ``agent_config``) sized for ``episodes``, or an ``MPCLearner`` (an ``AgentConfig`` as a dict)."""
    import gymnasium as gym

    import tilted_envs  # noqa: F401  (registers the tasks)
    from baselines.config import HERConfig, SACConfig, sac_fields

    if agent in SAC_AGENTS:
        from baselines.agents.sac import SACLearner

        own = sac_fields(own_config)
        sac_config = HERConfig(**own) if agent == "sac-her" else SACConfig(**own)
        steps = episodes * (gym.spec(task).max_episode_steps or 1000)
        return SACLearner(task, sac_config, seed, total_steps=steps, render_size=render_size, device=device)
    from ai_agent.config import AgentConfig
    from baselines.agents.mpc import MPCLearner

    return MPCLearner(task, AgentConfig.from_dict(own_config), render_size=render_size)


def agent_folder(run: str | Path) -> Path | None:
    """Where to load a run's trained agent from: its latest checkpoint, else its published ``final/`` agent
    (a finished run in a clone of a repository keeps only that); None without either."""
    run = Path(run)
    checkpoint = find_checkpoint(run)
    if checkpoint is not None:
        return checkpoint
    final = run / PUBLISHED
    return final if final.is_dir() and any(final.iterdir()) else None


def read_run_config(run_folder: Path) -> dict[str, Any]:
    """The ``config.json`` of a bench run folder, with the module its env needs imported
    (``ai_agent.loop.import_env_module``), as every loader of a run needs it; a ValueError names the folder
    when it does not exist or holds no ``config.json``."""
    if not run_folder.exists():
        raise ValueError(f"{run_folder} does not exist (expected a bench run folder: <bench>/<task>/<agent>/seed<k>)")
    config_path = run_folder / "config.json"
    if not config_path.exists():
        raise ValueError(f"{run_folder} is not a bench run folder (no config.json)")
    config: dict[str, Any] = json.loads(config_path.read_text())
    import_env_module(str(config.get("task", "")), config.get(ENV_MODULE))
    return config


def load_learner(run_folder: Path, render_size: int = 480) -> Any:
    """The run's learner (``MPCLearner`` or ``SACLearner``) with its latest checkpoint loaded, or a finished
    run's published agent (``final/``) where the checkpoint is not there, for evaluation."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    config = read_run_config(run_folder)
    task, agent = config["task"], config["agent"]
    checkpoint = agent_folder(run_folder)  # the latest checkpoint, else the published agent (final/)
    if checkpoint is None:
        raise ValueError(
            f"{run_folder} holds no complete checkpoint yet (checkpoint/runner.pt) and no published agent "
            f"({PUBLISHED}/)"
        )
    learner = make_learner(
        task, agent, config["agent_config"], config["seed"], config["episodes"], render_size=render_size
    )
    if agent in SAC_AGENTS:
        learner.load(checkpoint, replay_buffer=False)
    else:
        learner.load(checkpoint)
    return learner
