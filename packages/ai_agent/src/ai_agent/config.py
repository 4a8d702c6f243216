"""Typed configuration of the agent and its named presets; each setting is checked beside its field.

Every field has a default that works; ``paper`` is the original's hyperparameters (docs/agent.md),
``fast`` a cheaper preset measured against it (``benchmarks/planner_speed.py``). The ``--set key=value``
machinery (parsing, typed setting of dotted keys, comparing recorded settings, the keys' help) is
:mod:`ai_agent.overrides`, shared with the bench's config; its public names are importable from here too.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from ai_agent.overrides import (
    ANY_VALUE,
    KEYS_LISTED,
    all_keys,
    apply_overrides,
    changed_settings,
    check_literals,
    describe_changes,
    describe_keys,
    field_docs,
    flatten,
    parse_input_differences,
    parse_override,
    require,
    set_key,
    unknown_key,
)

__all__ = [
    "ANY_VALUE",
    "KEYS_LISTED",
    "NESTED_ESTIMATORS",
    "PRESETS",
    "AgentConfig",
    "ModelConfig",
    "ObjectiveConfig",
    "PlannerConfig",
    "TrainingConfig",
    "all_keys",
    "apply_overrides",
    "changed_settings",
    "describe_changes",
    "describe_keys",
    "field_docs",
    "flatten",
    "make_config",
    "parse_input_differences",
    "parse_override",
    "unknown_key",
]


NESTED_ESTIMATORS = ("mutual_information", "lautum")
"""The information-gain estimators that are nested Monte Carlo over the members' own trajectories."""


@dataclass
class ModelConfig:
    """The dynamics and reward ensembles."""

    members: int = 5
    """Ensemble size E."""
    dynamics_hidden: tuple[int, ...] = (64, 64)
    """Hidden widths of the transition MLP (predicts the next state as a delta in normalized space)."""
    reward_hidden: tuple[int, ...] = (32,)
    """Hidden widths of the reward MLP on (next state, action)."""
    activation: str = "leaky_relu"
    """Hidden-layer activation, any function of ``torch.nn.functional`` by name."""
    fixed_std: float | None = 1e-3
    """Constant predictive std in normalized units (the original's 0.001); None learns a bounded std."""
    min_std: float = 1e-3
    """Lower bound of a learned std (``fixed_std=None``), normalized units."""
    max_std: float = 1.0
    """Upper bound of a learned std (``fixed_std=None``), normalized units."""
    obs_min_std: float = 0.01
    """Floor of the observation normalizer's std (raw units), so a constant dimension is not blown up."""
    action_min_std: float = 0.01
    """Floor of the action normalizer's std (raw units)."""
    reward_min_std: float = 0.1
    """Floor of the reward normalizer's std (raw units): the sparse reward is 0 until the first success."""
    input_differences: tuple[tuple[float, ...], ...] = ()
    """Extra model inputs, each ``[i, j, k]``: the observation's column i minus k times column j (k = 1 if
    left out), divided by column i's normalizer std. Whether the tilted tasks' ball rides the finger depends
    on the ball's position relative to the fingertip, which the network otherwise has to compute from two
    differently scaled inputs; ``[[0, 6, 0.652], [1, 7, 0.698]]`` gives it that position directly (the ball's
    and the finger's observation scales are 0.23 / 0.15 m in x, 0.265 / 0.185 m in y). Empty: none (the
    original)."""
    relative_outputs: tuple[tuple[float, ...], ...] = ()
    """Columns the transition predicts in another column's frame, each ``[i, j, k]`` (k = 1 if left out): its
    output for column i is the change of column i minus k times column j, and column j's output is j's own
    change, so a state in which column i follows column j is a fixed point of a zero output. On the tilted
    tasks ``[[0, 6, 0.652], [1, 7, 0.698], [2, 8, 0.75], [3, 9, 0.75]]`` predicts the ball's position and
    velocity relative to the fingertip: a ball the finger carries (held or pushed) then keeps its offset
    unless the network learns otherwise, instead of having to learn the same motion twice in two
    differently scaled columns. Each i must differ from every j. Empty: none (the original)."""
    standardize_deltas: bool = False
    """Predict each state column's change in units of its own running std of one-step changes (and scale the
    predictive std the same way), so that the loss weighs a slow column's errors as much as a fast one's;
    off: changes in the observation normalizer's units (the original)."""
    imagined_state_bounds: Literal["seen", "space", "none"] = "seen"
    """Where imagined states are clipped (a safeguard against a diverging model): ``seen``, the range of every
    state observed so far (the agent then expects information only inside that range, so its frontier moves
    out by about one episode's overshoot; this project's default, which the committed runs used);
    ``space``, the observation space's finite bounds (what the original did: its observed range starts at
    the space's bounds, which the tilted tasks' observations stay within); ``none``, nowhere."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first bad setting (``model.KEY``) and its value. The columns named by
        ``input_differences`` and ``relative_outputs`` are checked against the observation's size by
        :class:`~ai_agent.models.EnsembleDynamics`, which knows it."""
        import torch.nn.functional as F

        check_literals(self, "model")
        require(self.members >= 1, f"model.members must be >= 1, got {self.members}")
        require(
            all(h >= 1 for h in self.dynamics_hidden),
            f"model.dynamics_hidden must be widths >= 1, got {self.dynamics_hidden}",
        )
        require(
            all(h >= 1 for h in self.reward_hidden),
            f"model.reward_hidden must be widths >= 1, got {self.reward_hidden}",
        )
        require(
            hasattr(F, self.activation),
            f"model.activation {self.activation!r} is not a function of torch.nn.functional",
        )
        require(
            self.fixed_std is None or self.fixed_std > 0,
            f"model.fixed_std must be > 0 or null (learned), got {self.fixed_std!r}",
        )
        require(
            self.fixed_std is not None or 0 < self.min_std < self.max_std,
            "a learned std (model.fixed_std=null) needs 0 < model.min_std < model.max_std, got "
            f"{self.min_std!r}, {self.max_std!r}",
        )
        for name in ("obs_min_std", "action_min_std", "reward_min_std"):
            require(getattr(self, name) > 0, f"model.{name} must be > 0, got {getattr(self, name)!r}")
        parse_input_differences("model.input_differences", self.input_differences)
        relative = parse_input_differences("model.relative_outputs", self.relative_outputs)
        followers, leaders = {i for i, _, _ in relative}, {j for _, j, _ in relative}
        require(
            not followers & leaders and len(followers) == len(relative),
            f"model.relative_outputs {self.relative_outputs!r}: each column i may appear once, and never"
            " as another entry's j (a column cannot follow one that itself follows another)",
        )


@dataclass
class TrainingConfig:
    """Model fitting after every episode (the defaults are the ``paper`` preset's)."""

    learning_rate: float = 1e-3
    """Adam's step size."""
    batch_episodes: int = 32
    """Episodes (windows) per gradient step, drawn without replacement."""
    window: int = 30
    """Steps per training sequence (a whole 30-step episode on the tilted tasks)."""
    max_steps: int = 600
    """Gradient steps per episode: min(max_steps, steps_per_stored_episode * stored episodes)."""
    steps_per_stored_episode: int = 30
    """Gradient steps per stored episode, until ``max_steps`` (fitting grows with the data, then levels off)."""
    multi_step: int = 20
    """Levels L of the multi-step loss (1 = plain one-step NLL)."""
    bootstrap: bool = False
    """Give every member its own bootstrap resample of the batch (the original: the same batch)."""
    mirror_observations: tuple[int, ...] = ()
    """A mirror symmetry of the task, as the observation columns whose sign it flips (with
    ``mirror_actions``): each training window is mirrored with probability 1/2, so the model sees every
    motion and its mirror image. On the tilted tasks (symmetric about the table's centre line x = 0)
    ``[0, 2, 4, 5, 6, 8]``: the ball's and the finger's x and x-velocity, the finger's yaw and yaw rate.
    Empty: no mirroring (the original)."""
    mirror_actions: tuple[int, ...] = ()
    """The action columns that ``mirror_observations``' symmetry flips (the tilted tasks: ``[0, 2]``, the finger's
    x-velocity and yaw rate)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first bad setting (``training.KEY``) and its value. The mirrored columns
        are checked against the observation's and the action's sizes by :class:`~ai_agent.training.ModelFitter`."""
        require(self.learning_rate > 0, f"training.learning_rate must be > 0, got {self.learning_rate!r}")
        require(
            self.multi_step >= 1 and self.window >= 1 and self.batch_episodes >= 1,
            "training needs multi_step >= 1, window >= 1 and batch_episodes >= 1; got "
            f"{self.multi_step}, {self.window}, {self.batch_episodes}",
        )
        for name in ("max_steps", "steps_per_stored_episode"):
            require(getattr(self, name) >= 0, f"training.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("mirror_observations", "mirror_actions"):
            columns = getattr(self, name)
            require(all(c >= 0 for c in columns), f"training.{name} must name columns >= 0, got {list(columns)}")
        require(
            not self.mirror_actions or bool(self.mirror_observations),
            "training.mirror_actions needs training.mirror_observations (the symmetry's state part)",
        )


@dataclass
class PlannerConfig:
    """Cross-entropy method over action sequences in the [-1, 1]-scaled action space (the defaults are the
    ``paper`` preset's)."""

    horizon: int = 20
    """Planned steps H (5 s at 4 Hz on the tilted tasks)."""
    candidates: int = 500
    """Action sequences sampled per CEM iteration (the first; see ``population_decay``)."""
    elites: int = 20
    """Best candidates whose mean and std become the next sampling distribution."""
    iterations: int = 12
    """CEM iterations per planned step."""
    init_std: float = 1.0
    """Std of the initial sampling distribution (actions in [-1, 1])."""
    min_std: float = 0.0
    """Floor of the sampling std between iterations (0: CEM may collapse onto one sequence)."""
    warm_start: bool = False
    """Start from the previous plan shifted by one step (the original restarts from N(0, 1))."""
    momentum: float = 0.0
    """new = momentum * old + (1 - momentum) * elite statistic."""
    keep_elites: float = 0.0
    """Fraction of the previous iteration's elites carried into the next population (iCEM)."""
    noise_beta: float = 0.0
    """Colored-noise exponent along the horizon (0 = white; iCEM uses 2-3)."""
    population_decay: float = 1.0
    """Iteration i samples candidates / decay^i new candidates (at least 2 * elites; iCEM)."""
    proposals: int = 500
    """Extra iteration-0 candidates sampled around cached plans of the nearest past states (0 = off)."""
    proposal_neighbors: int = 50
    """Past states whose cached plans seed the ``proposals``."""
    cache_size: int = 50_000
    """Planned (state, plan) pairs remembered for the proposals (oldest replaced first)."""
    cache_dtype: Literal["float32", "uint8"] = "float32"
    """How the cache keeps each plan's mean and std: ``float32``, or ``uint8`` (8 bits, steps of 2/255 over
    [-1, 1] for the mean and 1/255 for the std; a quarter of the size, used in memory as on disk, so resuming
    stays exact). The cache is most of a checkpoint after a few hundred episodes."""
    action_selection: Literal["mean", "sample"] = "mean"
    """The action executed in training: ``mean``, the first step of the final CEM mean (the original's
    default); ``sample``, a draw from the first step's final CEM Gaussian N(mean, max(std, min_action_std)),
    clipped to the action space (the original's ``--gaussian-action-noise``: the Gaussian exploration of the
    paper's non-intrinsic baseline). Evaluations always take the mean."""
    min_action_std: float = 0.0
    """Floor of the std that ``action_selection="sample"`` draws with, in [-1, 1] units (the original's 0)."""
    replay_episodes: int = 0
    """Evaluation only (0 = off, the original): the training episodes with the highest returns (this many)
    each propose, at every evaluation step, the actions they executed from their state nearest to the current
    one (the rest of the horizon: the middle of the action space) as extra iteration-0 candidates. Without
    them an evaluation plans from random samples and the plan cache, which hold no sequence that reaches a
    sparse reward the model sees only a few steps away from (docs/agent.md, "Evaluation")."""
    replay_samples: int = 10
    """Candidates per replayed episode: its executed actions and ``replay_samples - 1`` noisy copies."""
    replay_std: float = 0.1
    """Std of the noisy copies of a replayed action sequence, in [-1, 1] units."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first bad setting (``planner.KEY``) and its value."""
        check_literals(self, "planner")
        require(
            self.horizon >= 1 and self.candidates >= 2 and 1 <= self.elites <= self.candidates and self.iterations >= 1,
            "planner needs horizon >= 1, candidates >= 2, 1 <= elites <= candidates and iterations >= 1; got "
            f"horizon={self.horizon}, candidates={self.candidates}, elites={self.elites}, iterations={self.iterations}",
        )
        require(self.population_decay >= 1.0, f"planner.population_decay must be >= 1, got {self.population_decay}")
        require(
            self.min_action_std >= 0.0,
            f"planner.min_action_std must be >= 0, got {self.min_action_std}",
        )
        require(
            self.replay_episodes >= 0 and self.replay_samples >= 1 and self.replay_std >= 0.0,
            "planner.replay_episodes must be >= 0, replay_samples >= 1 and replay_std >= 0; got "
            f"{self.replay_episodes}, {self.replay_samples} and {self.replay_std}",
        )
        require(
            0.0 <= self.momentum < 1.0 and 0.0 <= self.keep_elites <= 1.0,
            f"planner.momentum must be in [0, 1) and keep_elites in [0, 1], got {self.momentum}, {self.keep_elites}",
        )
        for name in ("init_std", "min_std", "proposals"):
            require(getattr(self, name) >= 0, f"planner.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("proposal_neighbors", "cache_size"):
            require(getattr(self, name) >= 1, f"planner.{name} must be >= 1, got {getattr(self, name)}")


@dataclass
class ObjectiveConfig:
    """Expected free energy: -(information gain + reward_weight * expected return)."""

    intrinsic: bool = True
    """False gives the non-intrinsic agent: the extrinsic term only, everything else identical."""
    estimator: Literal[
        "mutual_information", "lautum", "pairwise_kl", "pairwise_bhattacharyya", "jensen_renyi", "disagreement"
    ] = "mutual_information"
    """The information gain: ``mutual_information`` and ``lautum`` are nested Monte Carlo over the members'
    own trajectories (an E x E likelihood pass); the others are closed-form in the E member predictions
    along one shared trajectory per candidate (``propagation``), at the cost of the rollout alone."""
    propagation: Literal["members", "sample", "mean"] = "members"
    """How imagined trajectories are propagated: ``members``, each member along its own sampled trajectory
    (the original; required by the nested-MC estimators); ``sample``, one trajectory per candidate with a
    member drawn at random each step (PETS' TS1); ``mean``, one trajectory along the members' mean."""
    leave_one_out: bool = True
    """Leave each member out of its own inner mixture (paper eq. 6); for the pairwise estimators, the inner
    sum runs over the E - 1 other members."""
    log_likelihood_clamp: float | None = -1000.0
    """Per-step, per-dimension floor of the log-likelihoods (the original's -mll); for the pairwise
    estimators, the matching cap on each dimension's distance (None: no floor, no cap)."""
    reward_weight: float = 1e6
    """w in -(information gain + w * expected return). The original's 10^6 puts the tilted tasks' dense
    reward (at most 0.001 per step: the action term) on the scale of the information gain (10^3-10^5
    nats over the horizon with sigma = 0.001), so that neither term drowns the other; the sparse target
    reward (1 per step) then dominates once it is predicted. A task with another reward scale needs
    another w (docs/agent.md)."""
    reward_scale: Literal["raw", "normalized"] = "raw"
    """The units w multiplies: ``raw``, the expected return in the env's own units (the original; w = 10^6
    is tuned to the tilted tasks' rewards), or ``normalized``, the return divided by the reward normalizer's
    std, so that the balance between information and reward does not depend on the task's reward scale
    (w of order 1-100 there; the sparse-goal toy of docs/agent.md used 10). Use ``normalized`` on tasks other
    than the tilted ones."""
    adaptive_weight: Literal["none", "max", "avg"] = "none"
    """Grow w with the rewards seen: ``max`` (the largest episode return so far) or ``avg`` (a running
    mean of the step rewards), each times ``adaptive_scale``; ``none`` keeps w fixed (the original)."""
    adaptive_scale: float = 0.0
    """Multiplier of the adaptive term: w = reward_weight + adaptive_scale * (max or avg)."""
    adaptive_gain: float = 1e-3
    """Step size of the ``avg`` running mean."""
    posterior: bool = True
    """Add the within-episode posterior log-weights of the members."""
    include_rewards: bool = True
    """Score the predicted rewards as well as the states in the information gain, and count the observed
    rewards in the within-episode posterior (False: the states alone in both)."""
    dimension_scale: Literal["none", "running"] = "none"
    """How the pairwise estimators weigh the observation's dimensions: ``none``, as the distance does (the
    dimensions the members always disagree on most dominate: on the tilted tasks the finger's rows carry
    80-99 % of the information gain); ``running``, each dimension's distance divided by its running mean over
    the planned steps (``dimension_scale_gain``), so that a candidate is worth how much more than usual it
    makes the members disagree, in every dimension alike."""
    dimension_scale_gain: float = 0.01
    """Step size of the ``running`` scale's exponential average, per planned training step."""
    information_dimensions: tuple[int, ...] | None = None
    """The state dimensions (observation indices) the information gain scores, the reward as well with
    ``include_rewards``; None: every dimension. On the tilted tasks ``[0, 1, 2, 3]`` scores the ball alone
    (position and velocity): what the members disagree on about the finger (its workspace's edges, its yaw)
    is then worth nothing, and only the ball's motion is. The posterior (``posterior``) and the diagnostics
    still use every dimension."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first bad setting (``objective.KEY``) and its value. The
        ``information_dimensions`` are checked against the state's size by
        :class:`~ai_agent.objectives.ExpectedFreeEnergy`, which knows it."""
        check_literals(self, "objective")
        nested = self.estimator in NESTED_ESTIMATORS
        require(
            not self.intrinsic or nested == (self.propagation == "members"),
            f"objective.estimator={self.estimator!r} needs "
            + ("objective.propagation='members'" if nested else "objective.propagation='sample' or 'mean'")
            + f", got {self.propagation!r}: the nested-MC estimators ({', '.join(NESTED_ESTIMATORS)}) score the "
            "members' own trajectories, the closed-form ones the members' predictions on a shared trajectory",
        )
        require(
            not self.intrinsic or self.dimension_scale == "none" or self.estimator.startswith("pairwise_"),
            f"objective.dimension_scale={self.dimension_scale!r} needs a pairwise estimator (pairwise_kl, "
            f"pairwise_bhattacharyya), got objective.estimator={self.estimator!r}",
        )
        require(
            0.0 < self.dimension_scale_gain <= 1.0,
            f"objective.dimension_scale_gain must be in (0, 1], got {self.dimension_scale_gain}",
        )
        require(0.0 < self.adaptive_gain <= 1.0, f"objective.adaptive_gain must be in (0, 1], got {self.adaptive_gain}")


def _fast_planner() -> PlannerConfig:
    """The ``fast`` preset's planner: iCEM-style (see ``_fast``)."""
    return PlannerConfig(
        horizon=20,
        candidates=300,
        elites=20,
        iterations=10,
        population_decay=1.3,
        warm_start=True,
        keep_elites=0.3,
        noise_beta=2.0,
        proposals=100,
    )


def _fast_training() -> TrainingConfig:
    """The ``fast`` preset's fitting: 150 gradient steps of 16 windows, a 5-level loss."""
    return TrainingConfig(batch_episodes=16, max_steps=150, multi_step=5)


@dataclass
class AgentConfig:
    """Everything the agent's behaviour depends on: ``--set section.field=value`` sets any of it.

    ``AgentConfig()`` is the ``fast`` preset, as are ``make_config()``, ``Agent(...)`` without a config and
    the command line without ``--preset``; ``make_config("paper")`` gives the original's hyperparameters
    (which are the defaults of :class:`PlannerConfig` and :class:`TrainingConfig` on their own).
    """

    model: ModelConfig = field(default_factory=ModelConfig)
    """The dynamics and reward ensembles."""
    training: TrainingConfig = field(default_factory=_fast_training)
    """Model fitting after every episode."""
    planner: PlannerConfig = field(default_factory=_fast_planner)
    """The cross-entropy planner."""
    objective: ObjectiveConfig = field(default_factory=ObjectiveConfig)
    """The expected free energy the planner minimizes."""
    random_episodes: int = 1
    """Episodes of uniform random actions before planning starts."""
    seed: int = 0
    """Seeds the parameters' initialization and every generator the agent draws from."""
    device: str = "cpu"
    """torch device: ``cpu`` or ``cuda``."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check every section and what depends on two of them; raise ValueError naming the first bad setting
        and its value. What needs the env (the columns a setting names) or the machine (a CUDA device) is
        checked when the :class:`~ai_agent.Agent` is made."""
        for section in (self.model, self.training, self.planner, self.objective):
            section.validate()
        require(self.random_episodes >= 0, f"random_episodes must be >= 0, got {self.random_episodes}")
        require(
            self.device in ("cpu", "cuda") or self.device.startswith("cuda:"),
            f"device must be 'cpu' or 'cuda', got {self.device!r}",
        )
        require(
            not self.objective.intrinsic or self.model.members >= 2,
            f"the information gain needs an ensemble of at least 2 members, got model.members={self.model.members}",
        )

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AgentConfig:
        """A config from ``to_dict``'s (or a recorded run's) values; a key that ``data`` lacks takes
        ``AgentConfig()``'s value, as everywhere else.

        Migration note: records used to be read with the ``paper`` preset's values. The two
        presets differ only in settings every record holds (the planner's population, the fitting's batches,
        steps and levels), and a setting added since then defaults to what runs did before it existed, so
        every committed run loads to the same values either way (checked for each config.json and checkpoint
        under results/ and tests/ when the fill changed). A setting added later must keep that: its default
        is the behaviour of the runs recorded without it.
        """
        config = cls()
        for key, value in flatten(data).items():
            set_key(config, key, value)
        config.validate()
        return config


def _paper() -> AgentConfig:
    """The original's hyperparameters (docs/agent.md, "Presets")."""
    return AgentConfig(training=TrainingConfig(), planner=PlannerConfig())


def _fast() -> AgentConfig:
    """Cheaper planning and fitting, measured against ``paper`` by benchmarks/planner_speed.py.

    iCEM-style: 10 iterations with a population that shrinks by 1.3 per iteration but never below 2 x the
    20 elites (300, 231, 178, ..., 48, 40, 40: 1,222 candidates instead of 6,500), colored noise, 30 % of
    the elites kept, warm start from the shifted previous plan, 100 cached-plan proposals; fitting with 150
    gradient steps of 16 windows and a 5-level loss. It is ``AgentConfig()``.
    """
    return AgentConfig()


PRESETS = {"paper": _paper, "fast": _fast}


def make_config(preset: str = "fast", overrides: list[str] | None = None) -> AgentConfig:
    """A preset's config with ``key=value`` overrides (e.g. ``planner.iterations=6``) applied; ``fast`` by
    default, as ``AgentConfig()``, ``Agent`` and the CLI."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; allowed: {', '.join(PRESETS)}")
    config = PRESETS[preset]()
    apply_overrides(config, overrides or [])
    return config
