"""The agent, its loop, checkpoints and command line, on a tiny toy task."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from ai_agent import Agent, AgentConfig, make_config
from ai_agent.loop import METRIC_FIELDS, RunConfig, read_metrics, run

from .toy_env import ENV_ID

ROOT = Path(__file__).resolve().parents[2]
# Small enough to run in a second or two per episode on a 2-core machine.
SMALL = [
    "planner.horizon=6",
    "planner.candidates=64",
    "planner.elites=8",
    "planner.iterations=3",
    "planner.proposals=16",
    "planner.proposal_neighbors=4",
    "training.window=12",
    "training.multi_step=3",
    "training.max_steps=60",
    "training.steps_per_stored_episode=20",
    "model.dynamics_hidden=[32, 32]",
    "model.reward_hidden=[16]",
    "model.fixed_std=0.01",
    "objective.reward_weight=100.0",
]
TIMING = {"wall_s", "planning_hz", "planning_s", "fit_s"}


def small_config(intrinsic: bool = False, seed: int = 0) -> object:
    config = make_config("paper", SMALL)
    config.objective.intrinsic = intrinsic
    config.seed = seed
    return config


def test_extrinsic_agent_learns_the_toy_task(tmp_path: Path) -> None:
    rows = run(RunConfig(ENV_ID, episodes=5, out=tmp_path, eval_every=2), small_config())
    assert rows[0]["return"] < -6  # the random first episode
    assert max(r["return"] for r in rows[2:]) > -4.0, [round(r["return"], 2) for r in rows]
    assert all(math.isnan(r["information_gain_mean"]) for r in rows)  # the twin never computes it


def test_intrinsic_agent_runs_and_reports_information_gain(tmp_path: Path) -> None:
    config = small_config(intrinsic=True)
    rows = run(RunConfig(ENV_ID, episodes=3, out=tmp_path, eval_every=2), config)
    assert len(rows) == 3 and not math.isnan(rows[1]["eval_return"])
    assert all(math.isfinite(r["return"]) for r in rows)
    assert (tmp_path / "config.json").exists() and list((tmp_path / "tensorboard").iterdir())
    gains = ("information_gain_first", "information_gain_mean", "information_gain_max")
    assert all(math.isnan(rows[0][k]) for k in gains)  # the random first episode plans nothing
    # The leave-one-out estimate of a planned step lies between 0 (members that agree) and what the floor
    # allows: per step and dimension of (state, reward), a member's own log-density at most at its peak
    # -log(sigma sqrt(2 pi)), any other member's at least at the clamp.
    sigma, clamp = config.model.fixed_std, config.objective.log_likelihood_clamp
    assert sigma is not None and clamp is not None
    peak = -math.log(sigma * math.sqrt(2 * math.pi))
    ceiling = config.planner.horizon * (2 + 1) * (peak - clamp)  # the toy's state is (x, v)
    for row in rows[1:]:
        first, mean, top = (row[k] for k in gains)
        assert 0 < first <= top <= ceiling and 0 < mean <= top, row


def _strip(rows: list[dict[str, float]]) -> list[dict[str, float]]:
    # NaN (no evaluation that episode) compares unequal to itself: map it to None.
    return [{k: None if v != v else v for k, v in r.items() if k not in TIMING} for r in rows]


def test_seeded_runs_are_reproducible(tmp_path: Path) -> None:
    a = run(RunConfig(ENV_ID, episodes=3, out=tmp_path / "a", eval_every=2), small_config(True, seed=3))
    b = run(RunConfig(ENV_ID, episodes=3, out=tmp_path / "b", eval_every=2), small_config(True, seed=3))
    assert _strip(a) == _strip(b)
    assert set(a[0]) == set(METRIC_FIELDS)


def _cli(out: Path, episodes: int, env_id: str = ENV_ID) -> list[str]:
    sets = [arg for item in SMALL for arg in ("--set", item)]
    return [
        sys.executable,
        "-m",
        "ai_agent",
        "train",
        "--env",
        env_id,
        "--import",
        "tests.ai_agent.toy_env",
        "--episodes",
        str(episodes),
        "--preset",
        "paper",
        "--seed",
        "1",
        "--out",
        str(out),
        "--eval-every",
        "2",
        "--threads",
        "1",
        *sets,
    ]


@pytest.mark.slow
def test_sigkill_and_resume_gives_the_uninterrupted_metrics(tmp_path: Path) -> None:
    episodes = 6
    reference = tmp_path / "reference"
    subprocess.run(_cli(reference, episodes), check=True, cwd=ROOT, capture_output=True)
    killed = tmp_path / "killed"
    proc = subprocess.Popen(_cli(killed, episodes), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        metrics = killed / "metrics.csv"
        if metrics.exists() and len(metrics.read_text().splitlines()) >= 4:  # header + 3 episodes
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = len(read_metrics(killed / "metrics.csv"))
    assert 3 <= done_before < episodes
    out = subprocess.run(_cli(killed, episodes), check=True, cwd=ROOT, capture_output=True, text=True)
    assert "done: 6 episodes" in out.stdout
    assert _strip(read_metrics(killed / "metrics.csv")) == _strip(read_metrics(reference / "metrics.csv"))


def test_save_and_load_continue_identically(tmp_path: Path) -> None:
    env = gym.make(ENV_ID)
    agent = Agent(env.observation_space, env.action_space, small_config(True))
    for ep in range(2):
        obs, _ = env.reset(seed=ep)
        for _ in range(12):
            a = agent.act(obs)
            nxt, r, *_ = env.step(a)
            agent.observe(obs, a, r, nxt)
            obs = nxt
        agent.end_episode()
    agent.save(tmp_path / "agent.pt")
    clone = Agent.load(tmp_path / "agent.pt")
    obs, _ = env.reset(seed=9)
    np.testing.assert_array_equal(agent.act(obs), clone.act(obs))


def test_bad_spaces_and_configs_get_clear_errors() -> None:
    box = gym.spaces.Box(-1.0, 1.0, (2,))
    with pytest.raises(TypeError, match=r"action_space must be a gymnasium\.spaces\.Box, got Discrete"):
        Agent(box, gym.spaces.Discrete(3))
    with pytest.raises(ValueError, match=r"at least 2 members, got model\.members=1"):
        make_config("paper", ["model.members=1"])
    # A config changed after it was made (no __post_init__ then) is checked again by the Agent.
    config = make_config("paper")
    config.model.members = 1
    with pytest.raises(ValueError, match=r"at least 2 members, got model\.members=1"):
        Agent(box, box, config)
    with pytest.raises(ValueError, match=r"unknown config key 'planner\.itrations'"):
        make_config("paper", ["planner.itrations=3"])
    with pytest.raises(ValueError, match=r"planner\.iterations must be an integer"):
        make_config("paper", ["planner.iterations=many"])
    with pytest.raises(ValueError, match=r"objective\.estimator='kl' is not allowed"):
        make_config("paper", ["objective.estimator=kl"])
    with pytest.raises(ValueError, match=r"unknown preset 'turbo'; allowed: paper, fast"):
        make_config("turbo")
    with pytest.raises(ValueError, match="finite bounds"):
        Agent(box, gym.spaces.Box(-np.inf, np.inf, (1,)))


def test_cli_rejects_bad_input(tmp_path: Path) -> None:
    base = [sys.executable, "-m", "ai_agent", "train", "--out", str(tmp_path)]
    out = subprocess.run([*base, "--env", "NoSuchEnv-v0"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "'NoSuchEnv-v0' is not a registered Gymnasium id" in out.stderr
    out = subprocess.run(
        [*base, "--env", "Pendulum-v1", "--set", "planner.x=1"], capture_output=True, text=True, cwd=ROOT
    )
    assert out.returncode == 2 and "unknown config key 'planner.x'" in out.stderr
    for flag, value in (("--threads", "-1"), ("--eval-every", "0"), ("--max-episode-steps", "0"), ("--episodes", "x")):
        out = subprocess.run([*base, "--env", "Pendulum-v1", flag, value], capture_output=True, text=True, cwd=ROOT)
        assert out.returncode == 2, out.stderr
        assert f"argument {flag}: must be a positive integer, got" in out.stderr.splitlines()[-1], out.stderr
        assert "Traceback" not in out.stderr


def test_cli_errors_for_bad_envs_and_settings_are_one_line_and_leave_no_folder(tmp_path: Path) -> None:
    cases = [
        (["--env", "CartPole-v1"], "action_space must be a gymnasium.spaces.Box, got Discrete"),
        (["--env", "Pendulum-v1", "--set", "planner.horizon=0"], "planner needs horizon >= 1"),
        (["--env", "Pendulum-v1", "--set", "model.members=1"], "at least 2 members, got model.members=1"),
        (
            ["--env", "Pendulum-v1", "--set", "model.fixed_std=-1"],
            "model.fixed_std must be > 0 or null (learned), got -1",
        ),
        (["--env", "TiltedPushing-v0"], "register with --import tilted_envs"),
    ]
    for k, (extra, message) in enumerate(cases):
        out = tmp_path / f"run{k}"
        cmd = [sys.executable, "-m", "ai_agent", "train", "--out", str(out), "--episodes", "1", *extra]
        result = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert result.returncode == 2 and message in result.stderr.splitlines()[-1], result.stderr[-2000:]
        assert "Traceback" not in result.stderr and not out.exists()


def test_agent_and_cli_share_the_default_preset() -> None:
    import inspect

    from ai_agent.cli import DEFAULT_PRESET, _parser

    assert inspect.signature(Agent).parameters["config"].default == DEFAULT_PRESET == "fast"
    args = _parser().parse_args(["train", "--env", "Pendulum-v1", "--out", "x"])
    assert args.preset == DEFAULT_PRESET
    box = gym.spaces.Box(-1.0, 1.0, (2,))
    assert Agent(box, box).config == make_config("fast") == AgentConfig()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_runs_on_cuda(tmp_path: Path) -> None:  # pragma: no cover - needs a GPU
    config = small_config(True)
    config.device = "cuda"
    rows = run(RunConfig(ENV_ID, episodes=2, out=tmp_path, eval_every=1), config)
    assert len(rows) == 2


def test_imagined_observations_start_at_the_planned_state_and_follow_the_members() -> None:
    env = gym.make(ENV_ID)
    config = small_config()
    config.random_episodes = 0  # type: ignore[attr-defined]
    agent = Agent(env.observation_space, env.action_space, config)
    with pytest.raises(RuntimeError, match="needs a planned act"):
        agent.imagined_observations()
    obs, _ = env.reset(seed=0)
    agent.act(obs)
    paths = agent.imagined_observations()
    assert paths.shape == (agent.dynamics.members, config.planner.horizon + 1, 2)  # type: ignore[attr-defined]
    np.testing.assert_allclose(paths[:, 0], np.broadcast_to(obs, paths[:, 0].shape), atol=1e-5)
    # Untrained members disagree about where the plan leads.
    assert np.ptp(paths[:, -1], axis=0).max() > 1e-3


def test_bad_observations_actions_and_rewards_are_refused_before_anything_is_stored() -> None:
    env = gym.make(ENV_ID)
    agent = Agent(env.observation_space, env.action_space, small_config())
    obs, _ = env.reset(seed=0)
    good_action = agent.act(obs)
    with pytest.raises(ValueError, match=r"observation must have shape \(2,\), got \(3,\)"):
        agent.act(np.zeros(3))
    with pytest.raises(ValueError, match=r"observation must be finite, got \[nan, 0\.0\]"):
        agent.act(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match=r"reward must be finite, got nan"):
        agent.observe(obs, good_action, float("nan"), obs)
    with pytest.raises(ValueError, match=r"next_observation must be finite"):
        agent.observe(obs, good_action, 0.0, np.array([0.0, np.inf]))
    with pytest.raises(ValueError, match=r"action must have shape \(1,\), got \(2,\)"):
        agent.observe(obs, np.zeros(2), 0.0, obs)
    assert len(agent._current) == 0 and not agent._current.observations  # nothing was recorded


def test_resuming_with_other_settings_is_refused_and_names_them(tmp_path: Path) -> None:
    run(RunConfig(ENV_ID, episodes=2, out=tmp_path, eval_every=2), small_config())
    other = small_config(intrinsic=True, seed=7)
    with pytest.raises(
        ValueError,
        match=r"holds a run with other settings \(agent\.objective\.intrinsic: False there, "
        r"True now, agent\.seed: 0 there, 7 now\)",
    ):
        run(RunConfig(ENV_ID, episodes=3, out=tmp_path, eval_every=2), other)
    with pytest.raises(ValueError, match=r"run\.seed: 0 there, 1 now"):
        run(RunConfig(ENV_ID, episodes=3, out=tmp_path, eval_every=2, seed=1), small_config())
    # The same settings extend the run.
    rows = run(RunConfig(ENV_ID, episodes=3, out=tmp_path, eval_every=2), small_config())
    assert len(rows) == 3


@pytest.mark.parametrize(
    ("env_id", "limit"),
    [("InvertedPendulum-v5", None), ("Pendulum-v1", 20)],  # terminates early / episodes shorter than the window
)
def test_episodes_shorter_than_the_training_window_train(tmp_path: Path, env_id: str, limit: int | None) -> None:
    config = small_config(intrinsic=True)
    config.training.window = 30  # type: ignore[attr-defined]
    rows = run(RunConfig(env_id, episodes=3, out=tmp_path, eval_every=2, max_episode_steps=limit), config)
    assert len(rows) == 3 and all(r["gradient_steps"] > 0 for r in rows)
    assert all(math.isfinite(r["model_loss"]) for r in rows)
    if limit is not None:
        assert all(r["env_steps"] == limit * (i + 1) for i, r in enumerate(rows))
    else:
        assert rows[0]["env_steps"] < 30  # a random policy drops the pole within a few steps


def test_agent_load_reads_the_loop_checkpoint_and_the_cli_evaluates_it(tmp_path: Path) -> None:
    run(RunConfig(ENV_ID, episodes=2, out=tmp_path, eval_every=5), small_config())
    agent = Agent.load(tmp_path / "checkpoint" / "agent.pt")  # the run folder's agent file, spaces included
    assert agent.episodes_seen == 2 and agent.observation_space.shape == (2,)
    with pytest.raises(ValueError, match="not an agent checkpoint"):
        torch.save({"rows": []}, tmp_path / "other.pt")
        Agent.load(tmp_path / "other.pt")

    out = tmp_path / "pendulum"
    small = [f"--set={item}" for item in SMALL]
    train = [sys.executable, "-m", "ai_agent", "train", "--env", "Pendulum-v1", "--episodes", "1", "--out", str(out)]
    result = subprocess.run([*train, "--max-episode-steps", "15", *small], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "(train step 1)" in result.stderr  # the bar moves inside an episode, not only between them
    evaluate = [sys.executable, "-m", "ai_agent", "eval", "--checkpoint", str(out), "--episodes", "2"]
    result = subprocess.run(evaluate, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Pendulum-v1" in result.stdout and "over 2 episodes (seeds 3000000..3000001)" in result.stdout
    result = subprocess.run([*evaluate[:5], str(tmp_path / "nothing")], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 2 and "does not exist" in result.stderr


def test_evaluations_average_several_seeded_episodes(tmp_path: Path) -> None:
    from ai_agent.loop import evaluation_seeds

    # The first seed is the single-episode evaluation's, the others lie beyond any training episode.
    assert evaluation_seeds(3, 9, 3) == [1_000_012, 11_000_012, 21_000_012]
    rows = run(RunConfig(ENV_ID, episodes=3, out=tmp_path / "three", eval_every=2, eval_episodes=3), small_config())
    evaluated = [r for r in rows if not math.isnan(r["eval_return"])]
    assert len(evaluated) == 1 and evaluated[0]["eval_success"] in (0.0, 1 / 3, 2 / 3, 1.0)
    single = run(RunConfig(ENV_ID, episodes=3, out=tmp_path / "one", eval_every=2, eval_episodes=1), small_config())
    # Evaluations do not disturb training: the training episodes are the same whatever their number.
    assert [r["return"] for r in rows] == [r["return"] for r in single]
    with pytest.raises(ValueError, match=r"run\.eval_episodes: 3 there, 1 now"):
        run(RunConfig(ENV_ID, episodes=4, out=tmp_path / "three", eval_every=2, eval_episodes=1), small_config())


def test_a_run_recorded_before_the_dimension_scale_existed_resumes_without_one(tmp_path: Path) -> None:
    import json

    run(RunConfig(ENV_ID, episodes=2, out=tmp_path, eval_every=5), small_config())
    recorded = json.loads((tmp_path / "config.json").read_text())
    for key in ("dimension_scale", "dimension_scale_gain"):
        del recorded["agent"]["objective"][key]  # as the loop wrote it before
    (tmp_path / "config.json").write_text(json.dumps(recorded))
    other = small_config()
    other.objective.dimension_scale_gain = 0.5
    with pytest.raises(ValueError, match=r"agent\.objective\.dimension_scale_gain: 0\.01 there, 0\.5 now"):
        run(RunConfig(ENV_ID, episodes=3, out=tmp_path, eval_every=5), other)
    assert len(run(RunConfig(ENV_ID, episodes=3, out=tmp_path, eval_every=5), small_config())) == 3


def test_a_run_recorded_before_eval_episodes_existed_resumes_with_one(tmp_path: Path) -> None:
    import json

    run(RunConfig(ENV_ID, episodes=2, out=tmp_path, eval_every=5, eval_episodes=1), small_config())
    recorded = json.loads((tmp_path / "config.json").read_text())
    del recorded["run"]["eval_episodes"]  # as the loop wrote it before
    (tmp_path / "config.json").write_text(json.dumps(recorded))
    with pytest.raises(ValueError, match=r"run\.eval_episodes: 1 there, 5 now"):
        run(RunConfig(ENV_ID, episodes=3, out=tmp_path, eval_every=5), small_config())
    assert len(run(RunConfig(ENV_ID, episodes=3, out=tmp_path, eval_every=5, eval_episodes=1), small_config())) == 3


def test_a_normalized_reward_scale_keeps_the_information_term_alive_under_an_action_cost(tmp_path: Path) -> None:
    from .toy_env import SPARSE_ENV_ID

    def returns(scale: str, weight: float) -> list[float]:
        config = small_config(intrinsic=True, seed=0)
        config.objective.reward_scale, config.objective.reward_weight = scale, weight  # type: ignore[assignment]
        out = tmp_path / f"{scale}-{weight:g}"
        rows = run(RunConfig(SPARSE_ENV_ID, episodes=5, out=out, eval_every=100, eval_episodes=1), config)
        return [r["return"] for r in rows[1:]]  # the planned episodes: -0.1 sum a^2 (the goal is out of reach)

    # In raw units w = 10^6 makes the action cost (0.1 a^2 per step) outweigh any information gain: the
    # agent keeps still (returns near 0). In units of the reward's std the same agent keeps exploring.
    # Measured: raw -0.15 to -0.10 per episode; normalized -1.9, -1.4, -0.2, -0.1 (it pushes to the edge of
    # what it has seen, then the model there is learned).
    raw, normalized = returns("raw", 1e6), returns("normalized", 10.0)
    assert max(abs(r) for r in raw) < 0.25
    assert np.mean(normalized) < 3 * np.mean(raw) and min(normalized) < -1.0


def test_the_normalized_scale_divides_the_expected_return_by_the_reward_std() -> None:
    from ai_agent.objectives import ExpectedFreeEnergy

    config = small_config(intrinsic=False, seed=0)
    agent = Agent(gym.spaces.Box(0.0, 1.0, (1,)), gym.spaces.Box(-1.0, 1.0, (1,)), config)
    rng = np.random.default_rng(0)
    agent.dynamics.update_normalizers(rng.uniform(size=(40, 1)), rng.uniform(-1, 1, (40, 1)), rng.normal(0, 0.3, 40))
    candidates = torch.rand(7, 6, 1, generator=torch.Generator().manual_seed(0)) * 2 - 1
    state = torch.zeros(1)
    values = {}
    for scale in ("raw", "normalized"):
        config.objective.reward_scale = scale  # type: ignore[assignment]
        config.objective.intrinsic = True
        objective = ExpectedFreeEnergy(agent.dynamics, config.objective, torch.tensor([-1.0]), torch.tensor([1.0]))
        value, parts = objective(state, candidates, generator=torch.Generator().manual_seed(1))
        values[scale] = (value - parts["information_gain"], parts["extrinsic"])
    w, std = config.objective.reward_weight, float(agent.dynamics.reward_std)
    # (value - information gain) loses float32 digits to the information term's size: compare to 1e-4.
    torch.testing.assert_close(values["raw"][0], w * values["raw"][1], rtol=1e-4, atol=1e-3)
    torch.testing.assert_close(values["normalized"][0], w * values["normalized"][1] / std, rtol=1e-4, atol=1e-3)
    assert abs(std - 1.0) > 0.2  # the two scales differ here


@pytest.mark.slow
def test_on_a_sparse_goal_behind_an_action_cost_the_ai_agent_finds_it_and_the_non_intrinsic_does_not(
    tmp_path: Path,
) -> None:
    from .toy_env import SPARSE_ENV_ID

    def first_success(intrinsic: bool, seed: int) -> int | None:
        config = small_config(intrinsic=intrinsic, seed=seed)
        config.objective.reward_scale, config.objective.reward_weight = "normalized", 10.0  # type: ignore[assignment]
        config.model.imagined_state_bounds = "space"  # type: ignore[assignment]
        out = tmp_path / f"{intrinsic}-{seed}"
        rows = run(RunConfig(SPARSE_ENV_ID, episodes=4, out=out, eval_every=100, eval_episodes=1), config)
        return next((int(r["episode"]) + 1 for r in rows if r["success"] > 0), None)

    # Measured (benchmarks/toy_sparse_goal.py): the ai agent reaches the far wall in episode 3 on seeds 0-2;
    # the non-intrinsic agent, which only sees the action cost, never leaves the start.
    for seed in (0, 1):
        found = first_success(True, seed)
        assert found is not None and found <= 4, f"seed {seed}: no success in 4 episodes"
        assert first_success(False, seed) is None
