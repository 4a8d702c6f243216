"""The agent's command line: a failure during training shows its cause and keeps the run; one folder, one run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from ai_agent.files import LOCK_FILE, LOCK_OWNER_FILE

from .test_agent import SMALL
from .toy_env import BROKEN_ENV_ID, ENV_ID

ROOT = Path(__file__).resolve().parents[2]


def _train(out: Path, env_id: str, *extra: str) -> list[str]:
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
        "2",
        "--preset",
        "paper",
        "--threads",
        "1",
        "--out",
        str(out),
        *sets,
        *extra,
    ]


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
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\n"
            "from ai_agent.files import hold_folder\n"
            f"with hold_folder({str(out)!r}):\n"
            "    print('held', flush=True)\n"
            "    sys.stdin.readline()\n",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        result = subprocess.run(_train(out, ENV_ID), capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert result.returncode == 2, result.stderr[-2000:]
        last = result.stderr.strip().splitlines()[-1]
        assert f"{out} is in use by another run (pid {holder.pid} on host" in last, last
        assert "Traceback" not in result.stderr and not (out / "metrics.csv").exists()
    finally:
        assert holder.stdin is not None
        holder.stdin.close()
        holder.wait(timeout=30)
    # Once the holder is gone, the folder is free again.
    assert (out / LOCK_FILE).exists() and not (out / LOCK_OWNER_FILE).exists()
