"""Run state that outlives the machine: a bench kept under results/ resumes from a fresh clone, and a paused or
finished bench goes on (to its budget, or to a raised one) to the metrics of a bench that never stopped."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from baselines.runner import TIMING_FIELDS, read_metrics, read_segments

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
# Both kinds of learner (a checkpoint kept in the repository, one that is not), on the cheaper task.
# No report: these tests compare the runs' state, and 13 figures per bench would double their time.
SMALL = ["--preset", "smoke", "--agents", "non-intrinsic,sac", "--tasks", "TiltedPushing-v0", "--no-progress"]
SMALL += ["--no-report"]


def _bench(out: Path, *args: str, cwd: Path = ROOT) -> str:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    command = [sys.executable, "-m", "baselines.bench", "--out", str(out), *SMALL, *args]
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=cwd, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout


def _rows(out: Path) -> dict[str, list[dict[str, float]]]:
    """Every run's metrics without the timing columns (NaN as None, so that equal rows compare equal)."""
    runs = sorted(out.glob("*/*/seed*/metrics.csv"))
    assert runs, f"no runs under {out}"
    return {
        str(m.parent.relative_to(out)): [
            {k: None if math.isnan(v) else v for k, v in r.items() if k not in TIMING_FIELDS} for r in read_metrics(m)
        ]
        for m in runs
    }


def _git(*args: str, cwd: Path) -> str:
    env = {
        **os.environ,
        "GIT_AUTHOR_NAME": "t",
        "GIT_AUTHOR_EMAIL": "t@t",
        "GIT_COMMITTER_NAME": "t",
        "GIT_COMMITTER_EMAIL": "t@t",
    }
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True, env=env).stdout


def _untrack_ignored(repo: Path) -> None:
    """What a state commit does after runs finished: their checkpoints, now ignored, leave the tree."""
    ignored = _git("ls-files", "-ci", "--exclude-standard", cwd=repo).split()
    if ignored:
        _git("rm", "-q", "--cached", *ignored, cwd=repo)


@pytest.fixture(scope="module")
def straight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A bench that trained its 4 episodes without a stop: what every interrupted bench here must equal."""
    out = tmp_path_factory.mktemp("straight")
    _bench(out, "--set", "episodes=4")
    return out


def test_a_bench_under_results_resumes_from_a_fresh_clone_and_publishes_its_finished_agents(
    tmp_path: Path, straight: Path
) -> None:
    from baselines.evaluate import evaluate_run

    repo = tmp_path / "repo"
    repo.mkdir()
    shutil.copy(ROOT / ".gitignore", repo / ".gitignore")  # the project's rules decide what is kept
    _git("init", "-q", cwd=repo)
    _bench(repo / "results" / "long", "--set", "episodes=4", "--until", "2")
    _git("add", "-A", cwd=repo)
    _git("commit", "-qm", "state", cwd=repo)
    tracked = _git("ls-files", cwd=repo).split()
    mpc, sac = "results/long/TiltedPushing-v0/non-intrinsic/seed0", "results/long/TiltedPushing-v0/sac/seed0"
    assert f"{mpc}/checkpoint/agent.pt" in tracked and f"{mpc}/segments.json" in tracked  # a paused run resumes
    assert not [f for f in tracked if "tensorboard" in f or "progress.json" in f or f.startswith(f"{sac}/checkpoint/")]

    clone = tmp_path / "clone"
    _git("clone", "-q", str(repo), str(clone), cwd=tmp_path)
    _bench(clone / "results" / "long", "--set", "episodes=4")
    assert _rows(clone / "results" / "long") == _rows(straight)
    bench = json.loads((clone / "results" / "long" / "bench.json").read_text())
    assert bench["episodes"] == 4  # the record holds the raised budget

    # Finished: the runs publish their agents (final/), and their full checkpoints leave the tree.
    _git("add", "-A", cwd=clone)
    _untrack_ignored(clone)
    _git("commit", "-qm", "finished", cwd=clone)
    tracked = _git("ls-files", cwd=clone).split()
    assert f"{mpc}/final/agent.pt" in tracked and f"{sac}/final/sac.pt" in tracked
    assert not [f for f in tracked if "/checkpoint/" in f]
    published = tmp_path / "published"
    _git("clone", "-q", str(clone), str(published), cwd=tmp_path)
    for run in (mpc, sac):  # the published agent evaluates as the checkpoint it was made from
        assert not (published / run / "checkpoint").exists()
        assert evaluate_run(published / run, episodes=1) == evaluate_run(clone / run, episodes=1)


def test_a_paused_then_extended_bench_equals_one_that_had_the_longer_budget(tmp_path: Path, straight: Path) -> None:
    extended = tmp_path / "extended"
    for _ in range(2):  # the second time, the runs are already at their pause: nothing trains
        shown = _bench(extended, "--set", "episodes=2", "--until", "1")
        assert "2 run(s) paused at --until 1" in shown
    for run, paused_at in (("non-intrinsic", 1), ("sac", 2)):  # SAC's: times the smoke preset's factor 2
        folder = extended / "TiltedPushing-v0" / run / "seed0"
        assert len(read_metrics(folder / "metrics.csv")) == paused_at
        assert not (folder / "done.json").exists() and not (folder / "final_eval.json").exists()
        assert json.loads((folder / "progress.json").read_text())["status"] == "paused"
    _bench(extended, "--set", "episodes=2")
    final = json.loads((extended / "TiltedPushing-v0" / "non-intrinsic" / "seed0" / "final_eval.json").read_text())
    assert final["episodes"] == 2 and len(final["returns"]) == 2  # the smoke preset's 2 evaluation episodes
    mpc = extended / "TiltedPushing-v0" / "non-intrinsic" / "seed0"
    assert (mpc / ".gitignore").exists()  # finished: its checkpoint leaves a repository's tree
    _bench(extended, "--set", "episodes=4", "--until", "2")  # a raised budget, paused where it was: unfinished
    assert not (mpc / ".gitignore").exists() and not (mpc / "done.json").exists()
    _bench(extended, "--set", "episodes=4")
    assert _rows(extended) == _rows(straight)
    for run in ("non-intrinsic", "sac"):
        done = json.loads((extended / "TiltedPushing-v0" / run / "seed0" / "done.json").read_text())
        assert done["episodes"] == (4 if run == "non-intrinsic" else 8)
        moved_on = json.loads((extended / "TiltedPushing-v0" / run / "seed0" / "final_eval.json").read_text())
        again = json.loads((straight / "TiltedPushing-v0" / run / "seed0" / "final_eval.json").read_text())
        assert moved_on == again  # the final model is evaluated afresh at the new end
        # One segment per start that trained: the pause, the budget of 2, the raised budget of 4.
        segments = read_segments(extended / "TiltedPushing-v0" / run / "seed0")
        assert [s["from_episode"] for s in segments] == ([0, 1, 2] if run == "non-intrinsic" else [0, 2, 4])
        assert all(s["commit"] == segments[0]["commit"] != "" for s in segments)
    # A run finished by a bench that published no MPC agent gets its final/ when the bench next sees it.
    assert (mpc / "final" / "agent.pt").exists() and (mpc / ".gitignore").exists()
    shutil.rmtree(mpc / "final")
    (mpc / ".gitignore").unlink()
    _bench(extended, "--set", "episodes=4")
    assert (mpc / "final" / "agent.pt").exists() and "/checkpoint/" in (mpc / ".gitignore").read_text()
    # --no-report left the report to --report-only, which writes it from the finished runs.
    assert not (extended / "report.md").exists() and not (extended / "figures").exists()
    report = subprocess.run(
        [sys.executable, "-m", "baselines.bench", "--out", str(extended), "--report-only"],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )  # fmt: skip
    assert report.returncode == 0, report.stderr[-3000:]
    assert "| non-intrinsic MPC | 1 |" in (extended / "report.md").read_text()


def test_a_bench_cannot_be_shortened_and_other_settings_are_still_refused(tmp_path: Path, straight: Path) -> None:
    out = tmp_path / "bench"
    shutil.copytree(straight, out)  # a finished bench of 4 episodes
    env = {**os.environ, "MUJOCO_GL": "egl"}
    for args, message in (
        (["--set", "episodes=1"], "trained longer (episodes: 4 there, 1 now)"),
        (["--set", "episodes=5", "--set", "eval_every=3"], "eval_every: 2 there, 3 now"),
    ):
        command = [sys.executable, "-m", "baselines.bench", "--out", str(out), *SMALL, *args]
        result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
        assert result.returncode != 0 and message in result.stderr, result.stderr[-2000:]
