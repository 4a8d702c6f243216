"""The bench's command line and runner around the runs: failures and exits, the folder lock, the device."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import baselines.runner
from baselines.bench import make_jobs
from baselines.bench.cli import main
from baselines.bench.publish import relative_command
from baselines.config import make_bench_config
from baselines.runner import Job, run_job
from tests.processes import folder_held_elsewhere

ROOT = Path(__file__).resolve().parents[2]


def _job(tmp_path: Path) -> Job:
    config = make_bench_config("smoke")
    return Job("TiltedPushing-v0", "ai", 0, str(tmp_path / "run"), config.to_dict())


def test_a_failing_job_is_reported_but_interrupts_and_exits_pass_through(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def fail(job: Job, folder: Path) -> dict[str, object]:
        raise ValueError("observation must be finite")

    monkeypatch.setattr(baselines.runner, "_run", fail)
    result = run_job(_job(tmp_path))
    assert result["status"] == "failed" and "ValueError: observation must be finite" in result["traceback"]
    assert "observation must be finite" in (tmp_path / "run" / "error.txt").read_text()
    for stop in (SystemExit(3), KeyboardInterrupt()):

        def stopped(job: Job, folder: Path, stop: BaseException = stop) -> dict[str, object]:
            raise stop

        monkeypatch.setattr(baselines.runner, "_run", stopped)
        with pytest.raises(type(stop)):
            run_job(_job(tmp_path))


def test_a_second_bench_on_a_held_folder_is_refused_naming_the_holder(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    with folder_held_elsewhere(out) as pid:
        cmd = [sys.executable, "-m", "baselines.bench", "--preset", "smoke", "--out", str(out), "--no-progress"]
        result = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert result.returncode == 2, result.stderr[-2000:]
        last = result.stderr.strip().splitlines()[-1]
        assert f"{out} is in use by another run (pid {pid} on host" in last, last
        assert "Traceback" not in result.stderr
        assert not (out / "bench.json").exists()  # the settings are checked and recorded under the lock only


def test_device_cuda_without_cuda_is_a_one_line_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    out = tmp_path / "bench"
    with pytest.raises(SystemExit) as exit_info:
        main(["--preset", "smoke", "--out", str(out), "--device", "cuda", "--no-progress"])
    assert exit_info.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("python -m baselines.bench: error: --device cuda was asked for but no CUDA device"), last
    assert not out.exists()
    with pytest.raises(SystemExit):
        main(["--device", "tpu"])
    assert "argument --device: invalid choice: 'tpu'" in capsys.readouterr().err


def test_every_job_carries_the_device_to_its_agent(tmp_path: Path) -> None:
    from baselines.config import agent_config

    config = make_bench_config("smoke")
    jobs = make_jobs(config, tmp_path, threads=1, device="cuda")
    assert jobs and all(job.device == "cuda" for job in jobs)
    assert all(job.device == "cpu" for job in make_jobs(config, tmp_path, threads=1))
    assert agent_config(config, "ai", 0, jobs[0].device).device == "cuda"


def test_recorded_commands_are_relative_to_the_repository() -> None:
    root = Path("/home/me/repo")
    command = "python -m baselines.bench --preset long --out /home/me/repo/runs/long --set 'agent.x=[32, 32]'"
    assert relative_command(command, root) == (
        "python -m baselines.bench --preset long --out runs/long --set 'agent.x=[32, 32]'"
    )
    assert relative_command("python -m baselines.bench --out=/home/me/repo/runs/a", root).endswith("--out=runs/a")
    elsewhere = "python -m baselines.bench --out /scratch/runs/a"
    assert relative_command(elsewhere, root) == elsewhere


def test_the_progress_bar_counts_only_the_work_of_this_bench(tmp_path: Path) -> None:
    import json
    import os
    import time

    from baselines.bench.executor import _Progress

    jobs = make_jobs(make_bench_config("smoke", ["episodes=10"]), tmp_path, threads=1, until=4)
    assert {(j.agent, j.stop) for j in jobs if j.task == "TiltedPushing-v0"} == {
        ("ai", 4),
        ("non-intrinsic", 4),
        ("sac", 8),  # the smoke preset's SAC factor 2
        ("sac-her", 8),
    }
    ai, twin, sac = (
        next(j for j in jobs if j.agent == a and j.task == "TiltedPushing-v0") for a in ("ai", "non-intrinsic", "sac")
    )

    def progress(job: Job, age_s: float = 0.0, **record: object) -> None:
        path = Path(job.folder) / "progress.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(record))
        if age_s:  # written by an earlier bench
            os.utime(path, (time.time() - age_s, time.time() - age_s))

    # An earlier bench on this machine left ai running at 2 episodes (from 0) and SAC paused.
    progress(ai, 60, status="running", episode=2, episodes=10, from_episode=0)
    progress(sac, 60, status="paused", episode=8, episodes=20, from_episode=0)
    bar = _Progress(jobs, enabled=True)
    # Half of ai's way to its pause, and the paused SAC run (a run counts as done once its result is back):
    # none of it this bench's work.
    assert bar.bar.initial == pytest.approx(0.5 * ai.cost + 0.99 * sac.cost) == bar.bar.n
    # ai resumes from its checkpoint at 1 episode, before the 2 its progress said: the bar starts from there.
    progress(ai, status="running", episode=1, episodes=10, from_episode=1)
    bar.update()
    assert bar.bar.initial == pytest.approx(0.25 * ai.cost + 0.99 * sac.cost) == bar.bar.n
    progress(ai, status="running", episode=3, episodes=10, from_episode=1)
    # On a fresh machine no progress.json tells where a resumed run stands: the twin is first seen at 0,
    # then at its checkpoint's 3 episodes, which it did not train in this bench.
    progress(twin, status="running", episode=3, episodes=10, from_episode=3)
    bar.update()
    assert bar.bar.n - bar.bar.initial == pytest.approx(0.5 * ai.cost)
    rate = bar.bar.format_dict["rate"] or (bar.bar.n - bar.bar.initial) / bar.bar.format_dict["elapsed"]
    assert rate > 0
    # Paused at its --until, ai keeps the work it did here.
    progress(ai, status="paused", episode=4, episodes=10, until=4, from_episode=1)
    bar.finish(ai, {"status": "paused"})
    assert bar.bar.n - bar.bar.initial == pytest.approx(0.75 * ai.cost)
    bar.close()
    quiet = _Progress(jobs, enabled=False)  # --no-progress: the same bookkeeping on a disabled bar
    quiet.update()
    quiet.close()


def test_a_folder_that_holds_files_but_no_bench_is_refused_and_left_untouched(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from baselines.bench import prepare_out

    out = tmp_path / "docs"
    out.mkdir()
    (out / "report.md").write_text("# my notes\n")
    allowed = "Choose a missing or empty folder, or the folder of a bench to resume it"
    with pytest.raises(ValueError, match=f"'{out}' holds files but no bench \\(no bench.json; it holds report.md\\)"):
        prepare_out(out, make_bench_config("smoke"))
    with pytest.raises(SystemExit) as exit_info:
        main(["--preset", "smoke", "--out", str(out), "--no-progress"])
    assert exit_info.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"the output folder '{out}' holds files but no bench" in last and allowed in last, last
    for flag in ("--report-only", "--publish"):
        with pytest.raises(SystemExit):
            main(["--out", str(out), flag, *([str(tmp_path / "published")] if flag == "--publish" else [])])
        assert f"--out {out} holds no bench (no bench.json)" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["report.md"]  # no lock, no bench.json, no figures
    assert (out / "report.md").read_text() == "# my notes\n"
    assert not (tmp_path / "published").exists()
    # What is allowed: an empty folder, a missing one, and a bench's folder with its runs (it resumes).
    (tmp_path / "empty").mkdir()
    for folder in (tmp_path / "empty", tmp_path / "missing"):
        prepare_out(folder, make_bench_config("smoke"))
        assert (folder / "bench.json").exists()
        (folder / "report.md").write_text("the bench's report\n")
        prepare_out(folder, make_bench_config("smoke"))


def test_jobs_are_weighed_by_the_per_episode_wall_time_docs_bench_md_measured(tmp_path: Path) -> None:
    import re

    # docs/bench.md's tables (one per task): agent, episodes, ..., wall (min) as the last column.
    names = {"active inference": "ai", "non-intrinsic MPC": "non-intrinsic", "SAC": "sac", "SAC + HER": "sac-her"}
    measured: dict[str, list[float]] = {}
    for row in re.findall(r"^\| (.+?) \| (\d+) \|.*\| ([\d.]+) \|$", (ROOT / "docs" / "bench.md").read_text(), re.M):
        if row[0] in names:
            measured.setdefault(names[row[0]], []).append(float(row[2]) * 60 / int(row[1]))
    assert {len(v) for v in measured.values()} == {2} and len(measured) == 4  # both tasks, every agent
    jobs = make_jobs(make_bench_config("default"), tmp_path, threads=1)
    for job in jobs:
        per_episode = sum(measured[job.agent]) / 2
        assert job.cost / job.stop == pytest.approx(per_episode, rel=0.02), (job.agent, per_episode)
    assert [j.cost for j in jobs] == sorted((j.cost for j in jobs), reverse=True)  # the longest first


def test_ctrl_c_in_the_bench_exits_130_with_one_line_and_lets_the_folder_go(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import baselines.bench.cli
    from ai_agent.files import LOCK_OWNER_FILE

    def ctrl_c(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(baselines.bench.cli, "run_bench", ctrl_c)
    out = tmp_path / "bench"
    try:
        status = main(["--preset", "smoke", "--out", str(out), "--no-progress"])
    except KeyboardInterrupt:
        pytest.fail("KeyboardInterrupt escaped main: Python would print its traceback")
    assert status == 130
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert line == (
        f"interrupted: each run's checkpoint is in its folder under {out} (<task>/<agent>/seed<k>/checkpoint); "
        "rerun the same command to resume them"
    )
    assert not (out / LOCK_OWNER_FILE).exists()  # the lock was let go: the same command can start at once
