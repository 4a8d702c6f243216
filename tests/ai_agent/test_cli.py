"""The agent's command line: a failure during training shows its cause and keeps the run; one folder, one run;
one torch thread unless asked for more."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np
import pytest
import torch

from ai_agent import Agent
from ai_agent.cli import main, torch_threads
from ai_agent.files import LOCK_FILE, LOCK_OWNER_FILE
from tests.processes import folder_held_elsewhere

from .test_agent import _cli, small_config
from .toy_env import BROKEN_ENV_ID, ENV_ID, LineEnv

ROOT = Path(__file__).resolve().parents[2]


def _train(out: Path, env_id: str, *extra: str) -> list[str]:
    return [*_cli(out, 2, env_id), *extra]  # a later --episodes wins


def test_a_failure_in_training_prints_its_cause_and_traceback_file_and_keeps_the_run(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = subprocess.run(_train(out, BROKEN_ENV_ID), capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert result.returncode == 1, result.stderr[-2000:]
    assert "usage:" not in result.stderr  # not an argument error
    error_file = out / "error.txt"
    assert "training failed: ValueError: next_observation must be finite" in result.stderr
    assert f"the full traceback is in {error_file}" in result.stderr
    assert "Traceback (most recent call last)" not in result.stderr  # the traceback is in the file, not the screen
    trace = error_file.read_text()
    assert trace.startswith("Traceback (most recent call last)") and "next_observation must be finite" in trace
    # The failure came before the first checkpoint: what the run wrote stays (its settings at least).
    assert (out / "config.json").exists()
    assert not (out / LOCK_OWNER_FILE).exists()  # the lock was let go


def test_a_successful_attempt_removes_the_previous_attempt_s_error_file(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "error.txt").write_text("Traceback (most recent call last):\nan earlier attempt\n")
    result = subprocess.run(
        _train(out, ENV_ID, "--episodes", "1"), capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert not (out / "error.txt").exists() and (out / "metrics.csv").exists()


def test_a_second_train_on_a_held_folder_is_refused_naming_the_holder(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with folder_held_elsewhere(out) as pid:
        result = subprocess.run(_train(out, ENV_ID), capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert result.returncode == 2, result.stderr[-2000:]
        last = result.stderr.strip().splitlines()[-1]
        assert f"{out} is in use by another run (pid {pid} on host" in last, last
        assert "Traceback" not in result.stderr and not (out / "metrics.csv").exists()
    # Once the holder is gone, the folder is free again.
    assert (out / LOCK_FILE).exists() and not (out / LOCK_OWNER_FILE).exists()


class _ThreadsLineEnv(LineEnv):
    """The line task, noting torch's thread count at every step: what the agent planned that step with."""

    seen: ClassVar[list[int]] = []

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        _ThreadsLineEnv.seen.append(torch.get_num_threads())
        return super().step(action)


THREADS_ENV_ID = "AiAgentTestThreadsLine-v0"
if THREADS_ENV_ID not in gym.registry:
    gym.register(THREADS_ENV_ID, entry_point=_ThreadsLineEnv, max_episode_steps=3)


def test_eval_plans_on_one_thread_by_default_shows_its_progress_and_restores_the_callers_setting(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    box = gym.make(THREADS_ENV_ID)
    agent_file = tmp_path / "checkpoint" / "agent.pt"
    agent_file.parent.mkdir()
    Agent(box.observation_space, box.action_space, small_config()).save(agent_file)
    before = torch.get_num_threads()
    try:
        for extra, planned_on in (([], 1), (["--threads", "2"], 2)):
            torch.set_num_threads(3)
            _ThreadsLineEnv.seen.clear()
            argv = ["eval", "--checkpoint", str(agent_file), "--env", THREADS_ENV_ID, "--episodes", "2", *extra]
            assert main(argv) == 0
            assert _ThreadsLineEnv.seen == [planned_on] * 6  # 2 episodes of 3 steps
            assert torch.get_num_threads() == 3  # the caller's setting is back
            err = capsys.readouterr().err
            assert "evaluate: 100%" in err and "2/2" in err and "ep/s" in err  # a bar with its rate
        assert main([*argv, "--no-progress"]) == 0 and "evaluate:" not in capsys.readouterr().err
    finally:
        torch.set_num_threads(before)


def test_train_plans_on_one_thread_by_default() -> None:
    from ai_agent.cli import _parser

    for command in (["train", "--env", "Pendulum-v1", "--out", "x"], ["eval", "--checkpoint", "x"]):
        assert _parser().parse_args(command).threads == 1


def test_torch_threads_restores_the_setting_after_an_error_and_names_a_bad_count() -> None:
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        with pytest.raises(RuntimeError, match="inside"), torch_threads(1):
            assert torch.get_num_threads() == 1
            raise RuntimeError("inside")
        assert torch.get_num_threads() == 2
        for bad in (0, -1, 1.5):
            with pytest.raises(ValueError, match=f"threads must be a positive integer, got {bad}"), torch_threads(bad):  # type: ignore[arg-type]
                pass
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_an_unknown_set_key_gets_the_closest_key_and_its_section_s_keys_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = ["train", "--env", "Pendulum-v1", "--out", str(tmp_path / "run")]
    with pytest.raises(SystemExit) as stopped:
        main([*base, "--set", "planner.iteration=3"])
    assert stopped.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "unknown config key 'planner.iteration'; did you mean 'planner.iterations'?" in last, last
    assert "The keys of planner: planner.{horizon, candidates, elites, iterations," in last, last
    assert "model." not in last and "objective." not in last  # the other sections' keys are not listed
    assert "(python -m ai_agent train --help lists every key with its default)" in last
    # An unknown section: the closest key, if one is close, then the top-level keys and the sections.
    for key, expected in (
        ("plannr.iterations", "unknown config key 'plannr.iterations'; did you mean 'planner.iterations'? The keys:"),
        ("xyz", "unknown config key 'xyz'; the keys: random_episodes, seed, device, model.*, training.*, planner.*"),
    ):
        with pytest.raises(SystemExit):
            main([*base, "--set", f"{key}=3"])
        last = capsys.readouterr().err.strip().splitlines()[-1]
        assert expected in last, last
    assert not (tmp_path / "run").exists()


def test_an_env_given_as_module_colon_id_imports_its_module_and_resolves(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import ai_agent.cli
    from ai_agent.cli import env_spec

    (tmp_path / "registers_a_line.py").write_text(
        "import gymnasium as gym\n"
        "from tests.ai_agent.toy_env import LineEnv\n"
        "gym.register('AiAgentTestColonLine-v0', entry_point=LineEnv, max_episode_steps=5)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "AiAgentTestColonLine-v0" not in gym.registry
    try:
        assert env_spec("registers_a_line:AiAgentTestColonLine-v0").id == "AiAgentTestColonLine-v0"
    finally:
        gym.registry.pop("AiAgentTestColonLine-v0", None)
    # The tilted task in the same form: train accepts it, builds its env and agent once, and would train on it.
    trained: list[str] = []
    monkeypatch.setattr(ai_agent.cli, "_train", lambda args, run_config, config: trained.append(run_config.env_id) or 0)
    argv = ["train", "--env", "tilted_envs:TiltedPushing-v0", "--out", str(tmp_path / "run"), "--episodes", "1"]
    assert main(argv) == 0 and trained == ["tilted_envs:TiltedPushing-v0"]
    with pytest.raises(SystemExit):
        main(["train", "--env", "no_such_module:Line-v0", "--out", str(tmp_path / "bad")])
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--env 'no_such_module:Line-v0': its module 'no_such_module' cannot be imported" in last, last
    with pytest.raises(ValueError, match="'tilted_envs:NoSuchTask-v0' is not a registered Gymnasium id"):
        env_spec("tilted_envs:NoSuchTask-v0")


def _main_after_ctrl_c(argv: list[str]) -> int:
    """``main(argv)``, failing the test (not ending the session, as a KeyboardInterrupt in pytest would) if
    Ctrl-C gets out of it: Python would then print its traceback."""
    try:
        return main(argv)
    except KeyboardInterrupt:
        pytest.fail("KeyboardInterrupt escaped main: Python would print its traceback")


def test_ctrl_c_in_train_exits_130_with_one_line_naming_the_checkpoint_and_the_same_command_resumes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import ai_agent.cli
    from ai_agent.loop import read_metrics, run

    out = tmp_path / "run"
    argv = _train(out, ENV_ID, "--episodes", "2")[3:]  # main's arguments: after "python -m ai_agent"

    def interrupted_after_one_episode(run_config: object, config: object, progress: object, on_step: object) -> None:
        def then_ctrl_c(row: dict[str, float]) -> None:  # called once the episode is checkpointed
            raise KeyboardInterrupt

        run(run_config, config, then_ctrl_c, on_step)  # type: ignore[arg-type]

    monkeypatch.setattr(ai_agent.cli, "run", interrupted_after_one_episode)
    capsys.readouterr()
    assert _main_after_ctrl_c(argv) == 130
    err = capsys.readouterr().err
    line = err.strip().splitlines()[-1]
    assert line == f"interrupted: the checkpoint is at {out / 'checkpoint'}; rerun the same command to resume it"
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    monkeypatch.setattr(ai_agent.cli, "run", run)
    assert main(argv) == 0  # the same command goes on from that checkpoint
    assert [row["episode"] for row in read_metrics(out / "metrics.csv")] == [0, 1]


def test_ctrl_c_before_the_first_checkpoint_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import ai_agent.cli

    def ctrl_c(*args: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(ai_agent.cli, "run", ctrl_c)
    out = tmp_path / "run"
    assert _main_after_ctrl_c(_train(out, ENV_ID)[3:]) == 130
    line = capsys.readouterr().err.strip().splitlines()[-1]
    expected = f"interrupted before the run's first checkpoint ({out} holds none): rerun the same command to start it"
    assert line == expected


def test_a_run_records_the_module_of_its_env_and_eval_imports_it_without_import(tmp_path: Path) -> None:
    out = tmp_path / "run"
    trained = subprocess.run(_train(out, ENV_ID, "--episodes", "1"), capture_output=True, text=True, cwd=ROOT)
    assert trained.returncode == 0, trained.stderr[-2000:]
    config_path = out / "config.json"
    recorded = json.loads(config_path.read_text())
    assert recorded["env_module"] == "tests.ai_agent.toy_env"  # where LineEnv is, which registers ENV_ID
    evaluate = [sys.executable, "-m", "ai_agent", "eval", "--checkpoint", str(out), "--episodes", "1"]
    result = subprocess.run([*evaluate, "--no-progress"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.startswith(f"{ENV_ID}, ")
    # Without the record (a run written before it existed, of an env that is not a tilted task) the same
    # command cannot find the env: what the record is for.
    del recorded["env_module"]
    config_path.write_text(json.dumps(recorded))
    result = subprocess.run([*evaluate, "--no-progress"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert result.returncode == 2 and "is not a registered Gymnasium id" in result.stderr, result.stderr[-2000:]
