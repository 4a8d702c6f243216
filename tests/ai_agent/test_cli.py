"""The agent's command line: a failure during training shows its cause and keeps the run; one folder, one run."""

from __future__ import annotations

import subprocess
from pathlib import Path

from ai_agent.files import LOCK_FILE, LOCK_OWNER_FILE
from tests.processes import folder_held_elsewhere

from .test_agent import _cli
from .toy_env import BROKEN_ENV_ID, ENV_ID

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
