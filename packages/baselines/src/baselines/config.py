"""What a bench runs: tasks, agents, seeds, budgets and each agent's hyperparameters, as typed presets.

``smoke`` proves the whole pipeline in about a minute, ``default`` is sized for one hour on a 2-core laptop,
``long`` runs for days on one (resumable: stop and restart it at will; ``long-nested-mc`` is the first long
runs' agent), ``paper`` has the paper's budgets
(10,000 episodes on TiltedPushing, 30,000 on the Maze) and is meant for a cluster (``--ray``).
``--set key=value`` changes any field, ``--set agent.planner.iterations=5`` any field of the MPC agents'
:class:`ai_agent.AgentConfig`.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from ai_agent.config import PRESETS as AGENT_PRESETS
from ai_agent.config import AgentConfig, make_config
from ai_agent.overrides import all_keys, apply_overrides, parse_override, unknown_key

__all__ = [
    "AGENTS",
    "EPISODE_BUDGETS",
    "GOAL_SELECTION_STRATEGIES",
    "KNOWN_TASKS",
    "PRESETS",
    "TASKS",
    "V1_TASKS",
    "BenchConfig",
    "HERConfig",
    "SACConfig",
    "agent_config",
    "make_bench_config",
]

EPISODE_BUDGETS = {
    "TiltedPushing-v0": "episodes",
    "TiltedPushingMaze-v0": "maze_episodes",
    "TiltedPushing-v1": "episodes",
    "TiltedPushingMaze-v1": "maze_episodes",
}
"""The :class:`BenchConfig` field that holds each task's training episodes for the MPC agents."""
KNOWN_TASKS = tuple(EPISODE_BUDGETS)
"""Every task a bench can run (``--tasks``): both tasks in both versions (tilted_envs' registration)."""
TASKS = ("TiltedPushing-v0", "TiltedPushingMaze-v0")
"""The tasks a bench runs by default."""
V1_TASKS = ("TiltedPushing-v1", "TiltedPushingMaze-v1")
"""The tasks of the ``long`` preset: both tasks with the finger that holds against the ball."""
AGENTS = ("ai", "non-intrinsic", "sac", "sac-her")
"""``ai``: expected free energy with the information gain; ``non-intrinsic``: the same agent with the
information term off; ``sac``: stable-baselines3's Soft Actor-Critic; ``sac-her``: SAC with Hindsight
Experience Replay on the goal-conditioned form of the task."""
SAC_AGENTS = ("sac", "sac-her")
"""The agents trained by stable-baselines3 (many cheap episodes, no model of the dynamics)."""
GOAL_SELECTION_STRATEGIES = ("future", "final", "episode")


@dataclass
class SACConfig:
    """SAC hyperparameters: SB3's defaults, with rl-baselines3-zoo's MuJoCo ``learning_starts``.

    The zoo's MuJoCo SAC entries keep SB3's defaults except ``learning_starts: 10000``; the laptop
    presets scale that warm-up down to their budget (it would otherwise be the whole run).
    """

    learning_rate: float = 3e-4
    """Adam's step size for the actor, the critics and the entropy coefficient."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity in transitions (capped at the run's length)."""
    learning_starts: int = 10_000
    """Env steps of uniform random actions before the first gradient step (the zoo's 10,000, which the
    ``paper`` preset keeps; the laptop presets scale it to their budgets: ``smoke`` 30, ``default`` and
    ``long`` 1,000)."""
    batch_size: int = 256
    """Transitions per gradient step."""
    tau: float = 0.005
    """Polyak coefficient of the target critics' soft update."""
    gamma: float = 0.99
    """Discount factor."""
    train_freq: int = 1
    """Env steps between gradient phases."""
    gradient_steps: int = 1
    """Gradient steps per phase."""
    ent_coef: str = "auto"
    """Entropy coefficient: ``auto`` (learned toward the target entropy -|A|), ``auto_<init>`` or a number."""
    net_arch: tuple[int, ...] = (256, 256)
    """Hidden widths of the actor and of each critic."""

    SECTION: ClassVar[str] = "sac"
    """The bench's key for this section (errors name ``sac.KEY``)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first bad setting (``sac.KEY``) and its value."""
        section = self.SECTION
        if self.ent_coef != "auto" and not self.ent_coef.startswith("auto_"):
            try:
                float(self.ent_coef)
            except ValueError:
                raise ValueError(
                    f"{section}.ent_coef must be 'auto', 'auto_<init>' or a number, got {self.ent_coef!r}"
                ) from None
        for name in ("buffer_size", "batch_size", "train_freq"):
            if getattr(self, name) < 1:
                raise ValueError(f"{section}.{name} must be >= 1, got {getattr(self, name)}")
        if self.learning_starts < 0:
            raise ValueError(f"{section}.learning_starts must be >= 0, got {self.learning_starts}")
        if not self.learning_rate > 0:
            raise ValueError(f"{section}.learning_rate must be > 0, got {self.learning_rate}")
        if not all(width >= 1 for width in self.net_arch):
            raise ValueError(f"{section}.net_arch must be widths >= 1, got {list(self.net_arch)}")


@dataclass
class HERConfig(SACConfig):
    """SAC + Hindsight Experience Replay: rl-baselines3-zoo's FetchPush settings, sized for a laptop.

    From the zoo's FetchPush entry: HER with ``goal_selection_strategy="future"`` and ``n_sampled_goal=4``,
    ``learning_rate=1e-3``, ``gamma=0.95``, ``tau=0.05``. Not taken on the laptop presets: its 512 x 3
    networks and batches of 2048 (about 30x the cost of a gradient step here; the ``paper`` preset keeps
    them) and its TimeFeatureWrapper (sb3-contrib is not a dependency).
    """

    learning_rate: float = 1e-3
    gamma: float = 0.95
    tau: float = 0.05
    n_sampled_goal: int = 4
    """Relabelled goals per real transition (HER's k: 4 of every 5 samples are relabelled)."""
    goal_selection_strategy: str = "future"
    """Where relabelled goals come from: ``future`` (a later state of the same episode), ``final``, ``episode``."""
    goal: str = "table"
    """The training goals: ``table`` (drawn over the whole table each episode: HER's multi-goal setting) or
    ``target`` (always the task's target). Evaluations always use the task's target."""

    SECTION: ClassVar[str] = "sac_her"

    def validate(self) -> None:
        """Raise ValueError naming the first bad setting (``sac_her.KEY``) and its value."""
        super().validate()
        if self.goal_selection_strategy not in GOAL_SELECTION_STRATEGIES:
            raise ValueError(
                f"sac_her.goal_selection_strategy must be one of {', '.join(GOAL_SELECTION_STRATEGIES)}, "
                f"got {self.goal_selection_strategy!r}"
            )
        if self.n_sampled_goal < 1:
            raise ValueError(f"sac_her.n_sampled_goal must be >= 1, got {self.n_sampled_goal}")
        if self.goal not in ("table", "target"):
            raise ValueError(f"sac_her.goal must be 'table' or 'target', got {self.goal!r}")


@dataclass
class BenchConfig:
    """A bench: which (task, agent, seed) runs, how long, how they are measured, and each agent's settings."""

    tasks: tuple[str, ...] = TASKS
    """The tasks (``--tasks``)."""
    agents: tuple[str, ...] = AGENTS
    """The agents (``--agents``)."""
    seeds: int = 2
    """Seeds 0 .. seeds - 1 of every (task, agent)."""
    episodes: int = 40
    """Training episodes of the MPC agents on TiltedPushing-v0."""
    maze_episodes: int = 40
    """Training episodes of the MPC agents on TiltedPushingMaze-v0."""
    sac_episode_factor: int = 10
    """SAC and SAC + HER train this many times as many episodes (their episodes cost 12-34x less wall time
    than the MPC agents' in the default bench of docs/bench.md)."""
    eval_every: int = 10
    """Evaluate (information term off / deterministic SAC policy) before every eval_every-th episode."""
    eval_episodes: int = 5
    """Episodes per evaluation: ``eval_return`` is their mean return, ``eval_success`` their success rate."""
    snapshots: int = 5
    """Visitation maps saved at this many evenly spaced points of training."""
    grid: int = 50
    """Cells per side of the coverage grid over the table's accessible area (the paper's 50 x 50)."""
    information_maps: tuple[int, ...] = ()
    """Training episodes (counted from 1) after which each MPC run saves its information map in ``maps/``
    (``python -m baselines.information_map``'s figures and table, made inside the run with their own
    generator, so that the run itself is unchanged)."""
    checkpoint_every: int = 1
    """Episodes between checkpoints of the MPC agents (a resumed run redoes at most this many); SAC's and
    SAC + HER's are ``sac_episode_factor`` times as many (as often in training progress)."""
    gif: bool = True
    """Record one evaluation episode of seed 0 of every (task, agent) at the end of training."""
    agent_preset: str = "fast"
    """The ai_agent preset of both MPC agents."""
    agent: list[str] = field(default_factory=list)
    """ai_agent overrides (``key=value``) applied to the preset, e.g. ``planner.iterations=5``."""
    non_intrinsic_actions: Literal["sample", "mean"] = "sample"
    """How the ``non-intrinsic`` agent acts in training (its ``planner.action_selection``): ``sample``, Gaussian
    exploration from the final CEM distribution, the paper's baseline; ``mean``, the deterministic twin of
    ``ai``, whose only exploration is its model's error. The ``ai`` agent always takes the mean."""
    sac: SACConfig = field(default_factory=SACConfig)
    """SAC's hyperparameters (``sac.KEY=VALUE``)."""
    sac_her: HERConfig = field(default_factory=HERConfig)
    """SAC + HER's hyperparameters (``sac_her.KEY=VALUE``)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check everything before any job starts, each MPC job's agent config included (built as the job
        builds it); the errors name the key, the value and what is allowed."""
        for task in self.tasks:
            if task not in KNOWN_TASKS:
                raise ValueError(f"unknown task {task!r}; allowed: {', '.join(KNOWN_TASKS)}")
        for agent in self.agents:
            if agent not in AGENTS:
                raise ValueError(f"unknown agent {agent!r}; allowed: {', '.join(AGENTS)}")
        if not self.tasks or not self.agents:
            raise ValueError("a bench needs at least one task and one agent")
        positive = ("seeds", "episodes", "maze_episodes", "sac_episode_factor", "eval_every", "eval_episodes")
        for name in (*positive, "snapshots", "grid", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if any(e < 1 for e in self.information_maps):
            raise ValueError(f"information_maps must name episodes >= 1, got {list(self.information_maps)}")
        if self.non_intrinsic_actions not in ("sample", "mean"):
            raise ValueError(f"non_intrinsic_actions must be 'sample' or 'mean', got {self.non_intrinsic_actions!r}")
        if self.agent_preset not in AGENT_PRESETS:
            raise ValueError(f"unknown agent_preset {self.agent_preset!r}; allowed: {', '.join(AGENT_PRESETS)}")
        # A bench of SAC agents alone still has its agent.* keys checked, as the permissive non-intrinsic
        # agent's (it needs no second member).
        for agent in [a for a in self.agents if a not in SAC_AGENTS] or ["non-intrinsic"]:
            try:
                agent_config(self, agent, seed=0)
            except ValueError as e:
                raise ValueError(f"the {agent} agent's settings (--set agent.KEY=VALUE): {e}") from None
        self.sac.validate()
        self.sac_her.validate()

    def episodes_for(self, task: str, agent: str, base: int | None = None) -> int:
        """The training episodes of ``agent`` on ``task``: its budget (``EPISODE_BUDGETS`` names the field),
        or with ``base`` the episodes that correspond to ``base`` MPC-agent episodes (SAC's are
        ``sac_episode_factor`` times as many). Raises ValueError for a task the bench does not know."""
        if task not in EPISODE_BUDGETS:
            raise ValueError(f"unknown task {task!r}; allowed: {', '.join(KNOWN_TASKS)}")
        if base is None:
            base = getattr(self, EPISODE_BUDGETS[task])
        return base * self.sac_episode_factor if agent in SAC_AGENTS else base

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BenchConfig:
        data = dict(data)
        sac = SACConfig(**sac_fields(data.pop("sac")))
        # A bench recorded before sac-her existed has no section for it: the defaults.
        her = HERConfig(**sac_fields(data.pop("sac_her", {})))
        data["tasks"], data["agents"] = tuple(data["tasks"]), tuple(data["agents"])
        data["information_maps"] = tuple(data.get("information_maps", ()))
        return cls(**data, sac=sac, sac_her=her)


def sac_fields(data: dict[str, Any]) -> dict[str, Any]:
    """A SAC section read back from JSON: ``net_arch`` as the tuple it was (JSON writes lists)."""
    return {k: tuple(v) if k == "net_arch" else v for k, v in data.items()}


def _smoke() -> BenchConfig:
    # Tiny everything: the point is that every stage of the pipeline runs, not what it learns.
    return BenchConfig(
        seeds=1,
        episodes=3,
        maze_episodes=3,
        sac_episode_factor=2,
        eval_every=2,
        eval_episodes=2,
        snapshots=2,
        agent=[
            "planner.horizon=5",
            "planner.candidates=40",
            "planner.iterations=2",
            "planner.proposals=10",
            "training.max_steps=5",
            "training.batch_episodes=2",
            "training.multi_step=2",
        ],
        sac=SACConfig(learning_starts=30, buffer_size=10_000, batch_size=32, net_arch=(32, 32)),
        sac_her=HERConfig(learning_starts=30, buffer_size=10_000, batch_size=32, net_arch=(32, 32)),
    )


def _default() -> BenchConfig:
    return BenchConfig(
        sac=SACConfig(learning_starts=1_000, buffer_size=100_000),
        sac_her=HERConfig(learning_starts=1_000, buffer_size=100_000),
    )


def _paper() -> BenchConfig:
    return BenchConfig(
        seeds=3,
        episodes=10_000,
        maze_episodes=30_000,
        sac_episode_factor=1,
        eval_every=100,
        checkpoint_every=50,
        agent_preset="paper",
        # The zoo's FetchPush networks and batches in full: the paper preset is meant for a cluster.
        sac_her=HERConfig(batch_size=2048, net_arch=(512, 512, 512)),
    )


def _long() -> BenchConfig:
    """Long enough to see the paper's picture form on a laptop: 1,000 episodes on TiltedPushing-v1 and 3,000 on
    the Maze (v1: the finger that holds against the ball), 3 seeds; SAC trains 3x the MPC agents' episodes.

    The MPC agents' information term is the one results/long-v1 confirmed (docs/agent.md, "Where the agent
    expects information"): the members' fixed std σ = 0.03, at which their disagreement is not cut off by
    the log-likelihood clamp, the reward's weight scaled with it, and the information gain in closed form
    (the pairwise KL bound along one sampled imagined trajectory). ``long-nested-mc`` keeps the settings of
    the first long runs (σ = 0.001 and the paper's nested Monte Carlo estimator, on the v0 tasks).
    """
    return dataclasses.replace(
        _long_nested_mc(),
        tasks=V1_TASKS,
        # Every setting that differs from the fast preset is stated, so that the settings recorded with a
        # long bench pin them: a change of the fast preset's defaults cannot slip into a run that resumes.
        agent=[
            "planner.cache_dtype=uint8",
            "model.fixed_std=0.03",
            "objective.reward_weight=50000",
            "objective.estimator=pairwise_kl",
            "objective.propagation=sample",
        ],
    )


def _long_nested_mc() -> BenchConfig:
    """The first long runs' settings (results/long): the ``long`` budgets on the v0 tasks, with the fast
    preset's σ = 0.001 and the paper's nested Monte Carlo estimator."""
    return BenchConfig(
        seeds=3,
        episodes=1_000,
        maze_episodes=3_000,
        sac_episode_factor=3,
        eval_every=25,
        snapshots=5,
        checkpoint_every=5,
        # The paper's estimator, stated so that the settings recorded with a long bench pin it: a change of
        # the fast preset's defaults cannot slip into a run that resumes.
        # The plan cache in 8 bits: a quarter of its size, so that a checkpoint kept in the repository is
        # about 6 MB at 1,000 episodes (docs/measurements/cache_precision.txt measures what it changes).
        agent=["objective.estimator=mutual_information", "objective.propagation=members", "planner.cache_dtype=uint8"],
        sac=SACConfig(learning_starts=1_000, buffer_size=300_000),
        sac_her=HERConfig(learning_starts=1_000, buffer_size=300_000),
    )


PRESETS = {
    "smoke": _smoke,
    "default": _default,
    "long": _long,
    "long-nested-mc": _long_nested_mc,
    "paper": _paper,
}


def make_bench_config(
    preset: str = "default",
    overrides: list[str] | None = None,
    tasks: tuple[str, ...] | None = None,
    agents: tuple[str, ...] | None = None,
    seeds: int | None = None,
) -> BenchConfig:
    """A preset with ``key=value`` overrides; ``agent.*`` keys go to the MPC agents' config; ``tasks``,
    ``agents`` and ``seeds`` (the command line's ``--tasks``, ``--agents``, ``--seeds``) replace the preset's.

    Raises ValueError naming the bad preset, key or value and what is allowed. The agents are set before
    anything is checked, since what an agent config allows depends on the agent (the ``ai`` agent needs two
    members, the ``non-intrinsic`` one does not).
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; allowed: {', '.join(PRESETS)}")
    config = PRESETS[preset]()
    if tasks is not None:
        config.tasks = tasks
    if agents is not None:
        config.agents = agents
    if seeds is not None:
        config.seeds = seeds
    own: list[tuple[str, str]] = []
    for item in overrides or []:
        key, _ = parse_override(item, example="episodes=20")  # the agent's parsing, its errors included
        if item.startswith("agent."):
            config.agent.append(item[len("agent.") :])
        else:
            own.append((key, item))
    for key, item in own:
        if key in ("tasks", "agents", "agent"):
            raise ValueError(f"{key} is set with --{key if key != 'agent' else 'set agent.KEY=VALUE'}, not --set")
        try:
            apply_overrides(config, [item])
        except ValueError as e:
            if str(e).startswith("unknown config key"):  # a bench key (an agent.* one names its agent first)
                allowed = [k for k in all_keys(config) if k not in ("tasks", "agents", "agent")]
                listed = "agent.KEY for the MPC agents; python -m baselines.bench --help lists every key"
                raise ValueError(unknown_key(key, allowed, "bench key", listed)) from None
            raise
    config.validate()
    return config


def validate(config: BenchConfig) -> None:
    """Check everything before any job starts (:meth:`BenchConfig.validate`): a config changed after it was
    made, such as the command line's ``--tasks``, is checked again."""
    config.validate()


def agent_config(config: BenchConfig, agent: str, seed: int, device: str = "cpu") -> AgentConfig:
    """The ai_agent config of an MPC agent of the bench: identical but for the information term and, with
    ``non_intrinsic_actions="sample"``, the non-intrinsic agent's Gaussian action sampling in training."""
    # The agent's own settings go last, as overrides, so that the config is validated as the agent gets it
    # (the information gain needs two members, the non-intrinsic agent does not).
    own = [f"objective.intrinsic={json.dumps(agent == 'ai')}"]
    if agent == "non-intrinsic":
        own.append(f"planner.action_selection={config.non_intrinsic_actions}")
    result = make_config(config.agent_preset, [*config.agent, *own])
    result.seed, result.device = seed, device
    result.validate()
    return result
