"""Bad input is refused before any job starts, with an error that names the value and what is allowed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from baselines.config import AGENTS, PRESETS, TASKS, BenchConfig, HERConfig, agent_config, make_bench_config


def test_presets_build_and_differ_only_where_documented() -> None:
    for name in PRESETS:
        make_bench_config(name)
    paper = make_bench_config("paper")
    assert (paper.episodes, paper.maze_episodes, paper.agent_preset) == (10_000, 30_000, "paper")
    smoke = make_bench_config("smoke")
    assert smoke.tasks == TASKS and smoke.agents == AGENTS


def test_mpc_agents_differ_only_in_the_information_term_and_the_baseline_s_action_sampling() -> None:
    config = make_bench_config("default", ["agent.planner.iterations=4"])
    ai, plain = agent_config(config, "ai", 3), agent_config(config, "non-intrinsic", 3)
    assert ai.objective.intrinsic and not plain.objective.intrinsic
    # The paper's non-intrinsic baseline explores with Gaussian action noise; the ai agent takes the mean.
    assert ai.planner.action_selection == "mean" and plain.planner.action_selection == "sample"
    plain.objective.intrinsic, plain.planner.action_selection = True, "mean"
    assert ai.to_dict() == plain.to_dict()
    assert ai.planner.iterations == 4 and ai.seed == 3
    twin = agent_config(make_bench_config("default", ["non_intrinsic_actions=mean"]), "non-intrinsic", 3)
    assert twin.planner.action_selection == "mean"  # the deterministic twin
    with pytest.raises(ValueError, match=r"non_intrinsic_actions='noise' is not allowed; choose one of 'sample'"):
        make_bench_config("default", ["non_intrinsic_actions=noise"])


def test_each_task_trains_for_its_own_budget_and_an_unknown_task_is_named() -> None:
    config = make_bench_config("default", ["episodes=7", "maze_episodes=11", "sac_episode_factor=3"])
    assert config.episodes_for("TiltedPushing-v0", "ai") == 7
    assert config.episodes_for("TiltedPushingMaze-v0", "non-intrinsic") == 11
    assert config.episodes_for("TiltedPushingMaze-v0", "sac") == 33
    assert config.episodes_for("TiltedPushingMaze-v0", "sac-her", base=5) == 15  # --until 5
    assert config.episodes_for("TiltedPushing-v1", "ai") == 7  # both versions of a task share its budget
    assert config.episodes_for("TiltedPushingMaze-v1", "sac") == 33
    # A task whose id merely contains "Maze" is not the Maze: no budget is guessed from a name.
    for task in ("TiltedPushingMazeGoal-v0", "Pendulum-v1"):
        with pytest.raises(ValueError, match=f"unknown task '{task}'; allowed: TiltedPushing-v0, TiltedPushingMaze-v0"):
            config.episodes_for(task, "ai")


def test_config_round_trips_through_a_dict() -> None:
    config = make_bench_config("smoke", ["sac.net_arch=[16, 16]", "episodes=7"])
    again = BenchConfig.from_dict(config.to_dict())
    assert again == config


@pytest.mark.parametrize(
    ("preset", "overrides", "message"),
    [
        ("fastest", [], "unknown preset 'fastest'; allowed: smoke, default, long, long-nested-mc, paper"),
        ("smoke", ["episode=3"], "unknown bench key 'episode'; did you mean 'episodes'? The keys: seeds, episodes"),
        ("smoke", ["sac.gama=0.9"], "did you mean 'sac.gamma'? The keys of sac: sac.{learning_rate, buffer_size"),
        ("smoke", ["episodes=three"], "episodes must be an integer, got 'three'"),
        ("smoke", ["episodes=0"], "episodes must be >= 1, got 0"),
        ("smoke", ["agent.planner.iteration=3"], "unknown config key 'planner.iteration'"),
        ("smoke", ["sac.ent_coef=lots"], "sac.ent_coef must be 'auto', 'auto_<init>' or a number, got 'lots'"),
        ("smoke", ["agent_preset=slow"], "unknown agent_preset 'slow'; allowed: paper, fast"),
        ("smoke", ["episodes"], "override 'episodes' must look like key=value"),
        ("smoke", ["sac_her.goal=anywhere"], "sac_her.goal must be 'table' or 'target', got 'anywhere'"),
        ("smoke", ["sac_her.goal_selection_strategy=past"], "must be one of future, final, episode, got 'past'"),
        ("smoke", ["sac_her.n_sampled_goal=0"], "sac_her.n_sampled_goal must be >= 1, got 0"),
        ("smoke", ["sac_her.batch_size=0"], "sac_her.batch_size must be >= 1, got 0"),
        ("smoke", ["agent.model.fixed_std=-1"], "ai agent's settings (--set agent.KEY=VALUE): model.fixed_std must be"),
        ("smoke", ["agent.training.multi_step=0"], "training needs multi_step >= 1"),
        ("smoke", ["agent.planner.horizon=0"], "planner needs horizon >= 1"),
    ],
)
def test_bad_settings_name_the_value(preset: str, overrides: list[str], message: str) -> None:
    with pytest.raises(ValueError) as info:
        make_bench_config(preset, overrides)
    assert message in str(info.value)


def test_each_mpc_agent_s_config_is_checked_as_its_jobs_get_it() -> None:
    # One member leaves no information gain: the ai agent refuses it, the non-intrinsic agent needs none.
    with pytest.raises(ValueError, match=r"the ai agent's settings .*at least 2 members, got model\.members=1"):
        make_bench_config("smoke", ["agent.model.members=1"])
    config = make_bench_config("smoke", ["agent.model.members=1"], agents=("non-intrinsic", "sac"))
    assert agent_config(config, "non-intrinsic", 0).model.members == 1
    # A config changed after it was made is checked again (the command line validates before any job).
    config.agents = ("ai",)
    with pytest.raises(ValueError, match="at least 2 members"):
        config.validate()


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run(
        [sys.executable, "-m", "baselines.bench", *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=120
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--tasks", "TiltedPushing-v9"], "unknown task 'TiltedPushing-v9'; allowed: TiltedPushing-v0, Tilted"),
        (["--agents", "ai,ppo"], "unknown agent 'ppo'; allowed: ai, non-intrinsic, sac, sac-her"),
        (["--preset", "huge"], "unknown preset 'huge'; allowed: smoke, default, long, long-nested-mc, paper"),
        (["--set", "sac.gamma=high"], "sac.gamma must be a number, got 'high'"),
        (["--seeds", "0"], "seeds must be >= 1, got 0"),
        # Checked as each MPC job's agent config, before the SAC jobs could start.
        (["--set", "agent.model.fixed_std=-1"], "model.fixed_std must be > 0 or null (learned), got -1.0"),
        # The ai agent needs two members, the non-intrinsic one does not: each job's own config is checked.
        (["--agents", "ai", "--set", "agent.model.members=1"], "ai agent's settings (--set agent.KEY=VALUE): the"),
        (["--workers", "0"], "--workers must be >= 1, got 0"),
    ],
)
def test_cli_refuses_bad_input_before_any_job(tmp_path: Path, args: list[str], message: str) -> None:
    out = tmp_path / "bench"
    result = _cli("--preset", "smoke", "--out", str(out), *args, cwd=tmp_path)  # a later --preset wins
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert not out.exists(), "nothing may be written for a refused bench"


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root can write anywhere")
def test_cli_refuses_an_unwritable_output_folder(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        result = _cli("--preset", "smoke", "--out", str(locked / "bench"), cwd=tmp_path)
    finally:
        locked.chmod(0o700)
    assert result.returncode == 2
    assert "cannot create the output folder" in result.stderr and "Permission denied" in result.stderr


def test_cli_refuses_an_output_folder_that_is_a_file(tmp_path: Path) -> None:
    target = tmp_path / "file"
    target.write_text("x")
    result = _cli("--preset", "smoke", "--out", str(target / "bench"), cwd=tmp_path)
    assert result.returncode == 2
    assert "cannot create the output folder" in result.stderr


def test_a_folder_of_another_bench_is_refused(tmp_path: Path) -> None:
    from baselines.bench import prepare_out

    prepare_out(tmp_path, make_bench_config("smoke"))
    prepare_out(tmp_path, make_bench_config("smoke", ["seeds=3"]))  # selecting more jobs is fine
    prepare_out(tmp_path, make_bench_config("smoke", ["information_maps=[2]"]))  # maps leave the runs as they are
    with pytest.raises(ValueError, match="holds a bench with other settings \\(eval_every: 2 there, 3 now\\)"):
        prepare_out(tmp_path, make_bench_config("smoke", ["eval_every=3"]))
    prepare_out(tmp_path, make_bench_config("smoke", ["episodes=9"]))  # a raised budget goes on
    with pytest.raises(ValueError, match="trained longer \\(episodes: 9 there, 3 now\\)"):
        prepare_out(tmp_path, make_bench_config("smoke"))


def test_a_bench_recorded_before_a_new_section_resumes_and_records_it(tmp_path: Path) -> None:
    import json

    from baselines.bench import prepare_out

    old = make_bench_config("long").to_dict()
    del old["sac_her"]  # as a long bench started before sac-her existed wrote it
    (tmp_path / "bench.json").write_text(json.dumps(old))
    assert BenchConfig.from_dict(old).sac_her == HERConfig()  # an old record reads with the section's defaults
    prepare_out(tmp_path, make_bench_config("long"))
    recorded = json.loads((tmp_path / "bench.json").read_text())
    assert recorded["sac_her"]["buffer_size"] == 300_000
    # Once recorded, the new section is compared like any other.
    with pytest.raises(ValueError, match=r"\(sac_her\.gamma: 0\.95 there, 0\.99 now\)"):
        prepare_out(tmp_path, make_bench_config("long", ["sac_her.gamma=0.99"]))


def test_agent_overrides_compare_as_the_settings_they_make(tmp_path: Path) -> None:
    from baselines.bench import prepare_out

    # results/long-v1 was started as the first long preset plus four agent settings; the long preset now
    # states those settings itself, and the two must be the same bench.
    confirmed = ["model.fixed_std=0.03", "objective.reward_weight=50000"]
    confirmed += ["objective.estimator=pairwise_kl", "objective.propagation=sample"]
    prepare_out(tmp_path, make_bench_config("long-nested-mc", [f"agent.{s}" for s in confirmed]))
    prepare_out(tmp_path, make_bench_config("long"))
    prepare_out(tmp_path, make_bench_config("long", ["agent.model.fixed_std = 0.03"]))  # stated again
    with pytest.raises(ValueError, match=r"agent\.model\.fixed_std: '0\.03' there, '0\.01' now"):
        prepare_out(tmp_path, make_bench_config("long", ["agent.model.fixed_std=0.01"]))
    with pytest.raises(ValueError, match=r"agent\.objective\.estimator: 'pairwise_kl' there, 'mutual_information' now"):
        prepare_out(tmp_path, make_bench_config("long-nested-mc"))


def test_the_long_preset_runs_the_v1_tasks_and_the_first_long_runs_stay_reproducible() -> None:
    from baselines.config import V1_TASKS

    long, first = make_bench_config("long"), make_bench_config("long-nested-mc")
    assert long.tasks == V1_TASKS and first.tasks == ("TiltedPushing-v0", "TiltedPushingMaze-v0")
    ai_long, ai_first = agent_config(long, "ai", 0), agent_config(first, "ai", 0)
    assert (ai_long.model.fixed_std, ai_long.objective.estimator) == (0.03, "pairwise_kl")
    assert (ai_first.model.fixed_std, ai_first.objective.estimator) == (0.001, "mutual_information")
    # The twins differ only in the information term, in both presets.
    twin = agent_config(long, "non-intrinsic", 0)
    assert (twin.model, twin.objective.reward_weight) == (ai_long.model, ai_long.objective.reward_weight)
    assert (long.episodes, long.maze_episodes, long.seeds) == (first.episodes, first.maze_episodes, first.seeds)


def test_a_bench_recorded_with_single_episode_evaluations_resumes_only_with_them(tmp_path: Path) -> None:
    import json

    from baselines.bench import prepare_out

    old = make_bench_config("long").to_dict()
    del old["eval_episodes"], old["sac_her"]
    (tmp_path / "bench.json").write_text(json.dumps(old))
    with pytest.raises(ValueError, match="eval_episodes: 1 there, 5 now"):
        prepare_out(tmp_path, make_bench_config("long"))
    prepare_out(tmp_path, make_bench_config("long", ["eval_episodes=1"]))
    assert json.loads((tmp_path / "bench.json").read_text())["eval_episodes"] == 1
