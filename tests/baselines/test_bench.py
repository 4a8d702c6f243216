"""The whole bench end to end: the smoke preset's report, skipping, failures, SIGKILL + resume, Ray."""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from baselines.bench.report import collect
from baselines.config import AGENTS, SAC_AGENTS, TASKS
from baselines.runner import METRIC_FIELDS, SATURATED_FIELDS, TIMING_FIELDS, read_metrics

pytestmark = pytest.mark.slow


def _bench(*args: str, out: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run(
        [sys.executable, "-m", "baselines.bench", "--out", str(out), "--no-progress", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
    )


def _png_ok(path: Path) -> None:
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path
    assert path.stat().st_size > 5_000, f"{path} is too small to hold a plot"


@pytest.fixture(scope="module")
def smoke(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess[str], float]:
    out = tmp_path_factory.mktemp("smoke") / "bench"
    start = time.perf_counter()
    result = _bench("--preset", "smoke", out=out)
    return out, result, time.perf_counter() - start


def test_smoke_preset_writes_the_whole_report(smoke: tuple[Path, subprocess.CompletedProcess[str], float]) -> None:
    out, result, seconds = smoke
    assert result.returncode == 0, result.stderr[-3000:]
    assert seconds < 180, f"the smoke preset took {seconds:.0f} s (budget: 3 minutes)"
    report = (out / "report.md").read_text()
    for task in TASKS:
        assert f"## {task}" in report
        assert ("### TiltedPushingMaze-v0: the ball and the holes" in report) and (
            out / "figures" / "holes_TiltedPushingMaze-v0.png"
        ).exists()
        for agent in AGENTS:
            run = out / task / agent / "seed0"
            assert (run / "done.json").exists()
            rows = read_metrics(run / "metrics.csv")
            assert list(rows[0]) == METRIC_FIELDS
            assert len(rows) == (6 if agent in SAC_AGENTS else 3)
            assert [r["episode"] for r in rows] == list(range(len(rows)))
            assert all(r["env_steps"] == 30 * (i + 1) for i, r in enumerate(rows))
            # The run's highest ball is the running maximum of every episode's own.
            highest = [r["episode_max_height"] for r in rows]
            assert [r["max_height"] for r in rows] == pytest.approx(list(np.maximum.accumulate(highest)), abs=1e-5)
            coverage = [r["coverage"] for r in rows]
            assert coverage == sorted(coverage) and 0 < coverage[-1] <= 1
            passed = [r["hole_rows_passed"] for r in rows]  # the Maze's two rows; no holes on TiltedPushing
            assert all(v in (0, 1, 2) for v in passed) if "Maze" in task else all(math.isnan(v) for v in passed)
            assert any(not math.isnan(r["eval_return"]) for r in rows)
            assert len(list((run / "visits").glob("episode_*.npy"))) == 2
            resolved = json.loads((run / "config.json").read_text())
            assert (resolved["task"], resolved["agent"], resolved["episodes"]) == (task, agent, len(rows))
            if agent not in SAC_AGENTS:
                assert resolved["agent_config"]["objective"]["intrinsic"] == (agent == "ai")
                planned = rows[1:]  # episode 0 acts at random
                assert all(0.0 < r["model_error_horizon_m"] < 1.0 and 0.0 < r["model_error_1step_m"] for r in planned)
                assert all(math.isfinite(r["extrinsic_mean"]) and r["value_spread"] >= 0 for r in planned)
                assert all(0.0 <= r["yaw_use"] <= 1.0 for r in rows)  # the finger yaws (rotation on)
                if agent == "ai":
                    assert all(0.0 <= r["saturated_fraction"] <= 1.0 for r in planned)
                    # Per dimension: the 10 observation rows and the reward, whose mean is the overall fraction.
                    per_dim = [[r[f] for f in SATURATED_FIELDS] for r in planned]
                    assert all(len(v) == 11 and all(0.0 <= x <= 1.0 for x in v) for v in per_dim)
                    assert all(
                        np.mean(v) == pytest.approx(r["saturated_fraction"], abs=1e-5)
                        for v, r in zip(per_dim, planned, strict=True)
                    )
                    assert all(r["information_gain_first"] <= r["information_gain_max"] + 1e-6 for r in planned)
                else:
                    assert all(math.isnan(r["information_gain_mean"]) for r in rows)
            else:
                assert all(math.isnan(r["model_error_1step_m"]) and math.isnan(r["value_spread"]) for r in rows)
            assert list((run / "tensorboard").glob("events.out.tfevents.*"))
            gif = run / "eval.gif"
            assert gif.read_bytes()[:6] == b"GIF89a"
            assert f"({gif.relative_to(out)})" in report
    her = json.loads((out / "TiltedPushing-v0" / "sac-her" / "seed0" / "config.json").read_text())
    assert her["agent_config"]["goal"] == "table" and her["agent_config"]["n_sampled_goal"] == 4
    for label in ("active inference", "non-intrinsic MPC", "SAC", "SAC + HER"):
        assert report.count(f"| {label} | 1 |") == 2
    assert report.count("| first success | first eval success |") == len(TASKS)  # the per-seed tables
    assert "## Segments" in report and f"| {TASKS[0]}/ai/seed0 | 1–3 |" in report  # one start, all 3 kept
    # What a researcher needs to trust it: commit, versions, every agent's hyperparameters, links to the data.
    assert "code at commit " in report and "torch 2." in report and "stable_baselines3 2." in report
    assert "## Settings" in report and report.count(": hyperparameters</summary>") == len(AGENTS)
    assert "## Where the agent expects information" not in report  # no information_maps, no such section
    assert '"n_sampled_goal": 4' in report and '"reward_weight"' in report
    for task in TASKS:
        for agent in AGENTS:
            where = f"{task}/{agent}/seed0"
            assert f"| [metrics]({where}/metrics.csv) |" in report
    prose = " ".join(report.split())  # the paragraphs are wrapped: a phrase may span two lines
    assert "95 % Student-t interval" in prose and "the presets' σ = 0.001" in prose
    figures = ["evaluation", "coverage", "coverage_steps", "max_height", "max_height_steps", "train_return"]
    figures += ["information_gain_first", "saturated_fraction", "value_spread", "model_error_horizon_m"]
    for name in (*figures, *(f"visits_{t}" for t in TASKS), *(f"visits_seeds_{t}" for t in TASKS)):
        _png_ok(out / "figures" / f"{name}.png")
        assert f"figures/{name}.png" in report


def test_publishing_copies_the_results_without_checkpoints_and_leaves_no_broken_link(
    smoke: tuple[Path, subprocess.CompletedProcess[str], float], tmp_path: Path
) -> None:
    from tests.links import broken_links

    out, _, _ = smoke
    docs = tmp_path / "docs" / "smoke"
    result = _bench("--publish", str(docs), out=out)
    assert result.returncode == 0, result.stderr[-3000:]
    assert broken_links(docs / "report.md") == []
    assert "[metrics](TiltedPushing-v0/ai/seed0/metrics.csv)" in (docs / "report.md").read_text()
    for metrics in out.glob("*/*/seed*/metrics.csv"):
        assert (docs / metrics.relative_to(out)).read_bytes() == metrics.read_bytes()
    assert (docs / "TiltedPushing-v0" / "ai" / "seed0" / "eval.gif").exists()
    assert not list(docs.rglob("checkpoint*")) and not list(docs.rglob("tensorboard"))


def test_the_visitation_counts_are_the_ball_positions(
    smoke: tuple[Path, subprocess.CompletedProcess[str], float],
) -> None:
    out, _, _ = smoke
    for run in collect(out)[("TiltedPushing-v0", "sac")]:
        final = np.load(run.folder / "visits" / "episode_000006.npy")
        assert final.sum() == 6 * 30  # one count per env step
        assert (final > 0).mean() == pytest.approx(run.last["coverage"], abs=1e-6)


def test_report_only_keeps_the_bench_s_own_title(smoke: tuple[Path, subprocess.CompletedProcess[str], float]) -> None:
    out, _, _ = smoke
    result = _bench("--report-only", out=out)
    assert result.returncode == 0, result.stderr[-3000:]
    assert (out / "report.md").read_text().startswith("# Bench report: smoke\n")


def test_rerunning_a_finished_bench_skips_every_run(
    smoke: tuple[Path, subprocess.CompletedProcess[str], float],
) -> None:
    out, _, _ = smoke
    before = {p: p.stat().st_mtime_ns for p in out.glob("*/*/seed0/metrics.csv")}
    result = _bench("--preset", "smoke", out=out)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stderr.count("skipped ") == len(TASKS) * len(AGENTS)
    assert {p: p.stat().st_mtime_ns for p in before} == before


def test_a_failing_run_is_reported_and_the_others_finish(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    args = ("--preset", "smoke", "--tasks", "TiltedPushing-v0", "--agents", "non-intrinsic,sac", "--set", "gif=false")
    from baselines.bench import prepare_out
    from baselines.config import make_bench_config

    prepare_out(out, make_bench_config("smoke", ["gif=false"]))  # a bench folder, whose one run is broken
    broken = out / "TiltedPushing-v0" / "sac" / "seed0" / "checkpoint"
    broken.mkdir(parents=True)
    (broken / "runner.pt").write_bytes(b"not a checkpoint")
    result = _bench(*args, out=out)
    assert result.returncode == 1
    assert "FAILED TiltedPushing-v0/sac/seed0" in result.stderr and "Traceback" in result.stderr
    assert (out / "TiltedPushing-v0" / "non-intrinsic" / "seed0" / "done.json").exists()
    assert "Traceback" in (out / "TiltedPushing-v0" / "sac" / "seed0" / "error.txt").read_text()
    report = (out / "report.md").read_text()
    assert "## Failed runs" in report and "### TiltedPushing-v0/sac/seed0" in report


def _comparable(out: Path) -> dict[str, list[dict[str, float]]]:
    runs = {}
    for metrics in sorted(out.glob("*/*/seed*/metrics.csv")):
        rows = read_metrics(metrics)
        # NaN (no evaluation this episode) becomes None: NaN never compares equal to itself.
        runs[str(metrics.parent.relative_to(out))] = [
            {k: None if math.isnan(v) else v for k, v in row.items() if k not in TIMING_FIELDS} for row in rows
        ]
    return runs


def _visits(out: Path) -> dict[str, np.ndarray]:
    return {str(p.relative_to(out)): np.load(p) for p in sorted(out.glob("*/*/seed*/visits/episode_*.npy"))}


def test_a_bench_killed_with_sigkill_resumes_to_the_same_metrics(tmp_path: Path) -> None:
    args = [
        "--preset", "smoke", "--tasks", "TiltedPushing-v0", "--agents", "ai,sac", "--workers", "2",
        "--threads", "1", "--set", "episodes=6", "--set", "gif=false", "--no-report",
    ]  # fmt: skip
    reference = tmp_path / "reference"
    assert _bench(*args, out=reference).returncode == 0

    out = tmp_path / "killed"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    command = [sys.executable, "-m", "baselines.bench", "--out", str(out), "--no-progress", *args]
    process = subprocess.Popen(command, env=env, start_new_session=True, stderr=subprocess.DEVNULL)
    run = out / "TiltedPushing-v0" / "ai" / "seed0"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            progress = json.loads((run / "progress.json").read_text())
        except (OSError, ValueError):
            progress = {}
        if progress.get("status") == "running" and progress.get("episode", 0) >= 3:
            break
        time.sleep(0.02)
    os.killpg(process.pid, signal.SIGKILL)  # the bench and its workers, mid-run
    process.wait()
    assert not (run / "done.json").exists(), "the kill came too late to interrupt the run"
    assert (run / "checkpoint" / "runner.pt").exists() or (run / "checkpoint.old" / "runner.pt").exists()

    result = _bench(*args, out=out)
    assert result.returncode == 0, result.stderr[-3000:]
    assert _comparable(out) == _comparable(reference)
    resumed, expected = _visits(out), _visits(reference)
    assert resumed.keys() == expected.keys()
    assert all(np.array_equal(resumed[k], expected[k]) for k in expected)


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux: from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table from /proc")
def test_the_workers_of_a_bench_killed_with_sigkill_stop_too(tmp_path: Path) -> None:
    out = tmp_path / "orphans"
    args = ["--preset", "smoke", "--tasks", "TiltedPushing-v0", "--agents", "ai", "--seeds", "2", "--workers", "2"]
    env = {**os.environ, "MUJOCO_GL": "egl"}
    command = [sys.executable, "-m", "baselines.bench", "--out", str(out), "--no-progress", *args]
    command += ["--set", "episodes=50", "--set", "gif=false"]
    process = subprocess.Popen(command, env=env, start_new_session=True, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not list(out.glob("*/ai/seed*/progress.json")):
            time.sleep(0.1)
        workers = _children(process.pid)
        assert workers, "the bench started no worker within 2 minutes"
        os.kill(process.pid, signal.SIGKILL)  # the bench alone: its workers are left without a parent
        process.wait()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and any(Path(f"/proc/{w}").exists() for w in workers):
            time.sleep(0.2)
        alive = [w for w in workers if Path(f"/proc/{w}/stat").exists() and "Z" not in _state(w)]
        assert not alive, f"workers {alive} went on after their bench was killed"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


def test_the_smoke_preset_runs_on_a_local_ray_instance(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    # One MPC agent and one SAC agent on both tasks: the Ray path of each kind of job (the smoke preset's
    # other agents run the same code in the tests above, on the process pool).
    agents = ("non-intrinsic", "sac")
    result = _bench(
        "--preset", "smoke", "--ray", "auto", "--agents", ",".join(agents), "--no-report", out=out, timeout=600
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert not (out / "report.md").exists()  # the process-pool benches above test the report
    done = sorted(str(p.relative_to(out).parent) for p in out.glob("*/*/seed0/done.json"))
    assert done == sorted(f"{task}/{agent}/seed0" for task in TASKS for agent in agents)


def test_imagined_paths_are_drawn_for_any_mpc_run(
    smoke: tuple[Path, subprocess.CompletedProcess[str], float], tmp_path: Path
) -> None:
    out, _, _ = smoke
    run = out / "TiltedPushing-v0" / "ai" / "seed0"
    cmd = [sys.executable, "-m", "baselines.imagined", str(run), "--out", str(tmp_path / "i.gif"), "--size", "96"]
    result = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "egl"}, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "30 frames" in result.stdout and (tmp_path / "i.gif").read_bytes()[:6] == b"GIF89a"
    sac = [sys.executable, "-m", "baselines.imagined", str(out / "TiltedPushing-v0" / "sac" / "seed0")]
    result = subprocess.run(sac, capture_output=True, text=True, timeout=300)
    assert result.returncode == 2 and "is a sac run: only the MPC agents imagine" in result.stderr


def test_evaluating_in_process_leaves_torchs_thread_setting_as_it_found_it(
    smoke: tuple[Path, subprocess.CompletedProcess[str], float],
) -> None:
    import torch

    from baselines.evaluate import evaluate_run

    out, _, _ = smoke
    run = out / "TiltedPushing-v0" / "non-intrinsic" / "seed0"
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        result = evaluate_run(run, episodes=1, threads=1)
        assert result["episodes"] == 1 and 0.0 <= result["success_rate"] <= 1.0
        assert torch.get_num_threads() == 2  # a library call must not change the caller's process-wide setting
        with pytest.raises(ValueError, match="threads must be a positive integer, got 0"):
            evaluate_run(run, episodes=1, threads=0)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_an_mpc_agent_s_evaluation_repeats_bit_for_bit_on_one_machine(
    smoke: tuple[Path, subprocess.CompletedProcess[str], float],
) -> None:
    from baselines.evaluate import evaluate_run

    out, _, _ = smoke
    run = out / "TiltedPushing-v0" / "ai" / "seed0"
    first, again = (evaluate_run(run, episodes=2, progress=False) for _ in range(2))
    # Seeded resets, a seeded planner reset at each episode, one thread: every return to the last bit (across
    # CPUs the floating point of the kernels differs, and the chaotic contacts let returns drift apart).
    assert first["returns"] == again["returns"] and len(first["returns"]) == 2


def test_every_run_of_the_bench_evaluates_over_seeded_episodes(
    smoke: tuple[Path, subprocess.CompletedProcess[str], float], tmp_path: Path
) -> None:
    out, _, _ = smoke
    env = {**os.environ, "MUJOCO_GL": "egl"}
    for agent in AGENTS:
        run = out / "TiltedPushing-v0" / agent / "seed0"
        gif = tmp_path / f"{agent}.gif"
        cmd = [sys.executable, "-m", "baselines.evaluate", str(run), "--episodes", "2", "--record", str(gif)]
        result = subprocess.run([*cmd, "--size", "64"], capture_output=True, text=True, env=env, timeout=300)
        assert result.returncode == 0, result.stderr[-3000:]
        assert "over 2 episodes (seeds 3000000..3000001)" in result.stdout and "success 0.00" in result.stdout
        assert "evaluate: 100%" in result.stderr and "2/2" in result.stderr  # the progress bar over the episodes
        assert gif.read_bytes()[:6] == b"GIF89a"
    # The same seeds give the same episodes: SAC's deterministic policy twice gives the same return.
    sac = [sys.executable, "-m", "baselines.evaluate", str(out / "TiltedPushing-v0" / "sac" / "seed0")]
    first, again = (subprocess.run(sac, capture_output=True, text=True, env=env, timeout=300) for _ in range(2))
    assert first.stdout.split(":")[-1] == again.stdout.split(":")[-1]
    bad = subprocess.run([*sac[:3], str(tmp_path)], capture_output=True, text=True, env=env, timeout=300)
    assert bad.returncode == 2 and "is not a bench run folder (no config.json)" in bad.stderr
