"""The bench: every (task, agent, seed) of a preset as independent, resumable jobs, then one report.

``python -m baselines.bench --preset default --out runs/default`` (``make bench``). Re-running with the
same ``--out`` skips finished runs and resumes interrupted ones from their checkpoints.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ai_agent.config import ANY_VALUE, changed_settings, describe_changes
from ai_agent.files import LOCK_FILE, LOCK_OWNER_FILE, atomic_write_text, hold_folder
from baselines.bench.executor import available_cores, execute
from baselines.bench.report import write_report
from baselines.config import BenchConfig, validate
from baselines.runner import DEVICES, Job

__all__ = ["BenchResult", "available_cores", "create_out", "make_jobs", "prepare_out", "run_bench"]

# Seconds per training episode of each agent, evaluations included: the default bench of docs/bench.md
# (2 jobs at a time, 1 torch thread each), its "wall (min)" column per episode, averaged over the two tasks.
# Only the ratios matter: a job's cost (this times its episodes) orders the queue, longest first, and
# weighs the job in the progress bar's ETA.
_COST = {"ai": 19.7, "non-intrinsic": 8.0, "sac": 0.65, "sac-her": 0.62}
# Keys that select jobs rather than change what a job does: a bench folder may be re-run with others.
_SELECTION = ("tasks", "agents", "seeds")
# What a bench writes beside its runs rather than what they do (a map leaves its run as it was): a bench
# may be resumed with others, which its runs apply from then on.
_OUTPUTS = ("information_maps",)
# The episode budgets: a bench may be re-run with larger ones (its runs go on from their last episode, as
# SB3's ``learn(reset_num_timesteps=False)`` does), never with smaller ones.
_BUDGETS = ("episodes", "maze_episodes", "sac_episode_factor")
# Settings added to the bench after benches were recorded without them, with what those benches did:
# ``eval_episodes`` (they evaluated one episode), ``sac_her`` (no run of theirs used it: any value),
# ``information_maps`` (they saved none).
_ADDED_LATER: dict[str, Any] = {"eval_episodes": 1, "sac_her": ANY_VALUE, "information_maps": []}


@dataclass
class BenchResult:
    report: Path | None
    """``out/report.md``, or None where the bench wrote none (``report=False``)."""
    results: dict[str, dict[str, Any]]

    @property
    def failed(self) -> list[str]:
        return [name for name, r in self.results.items() if r["status"] == "failed"]

    @property
    def paused(self) -> list[str]:
        return [name for name, r in self.results.items() if r["status"] == "paused"]


def create_out(out: Path) -> None:
    """Create the bench folder ``out`` if it is missing; a ValueError names it when it cannot be written or
    when it holds files but no bench (no ``bench.json``): the bench would write its report, command and
    figures over them. An empty folder, a missing one and a bench's folder (which resumes) are allowed."""
    if out.is_dir() and not (out / "bench.json").exists():
        # The folder lock is no content: a bench that another process holds gets FolderInUseError instead.
        held = (LOCK_FILE, LOCK_OWNER_FILE)
        found = sorted(p.name for p in out.iterdir() if p.name not in held)
        if found:
            shown = ", ".join(found[:5]) + (f" and {len(found) - 5} more" if len(found) > 5 else "")
            raise ValueError(
                f"the output folder {str(out)!r} holds files but no bench (no bench.json; it holds {shown}): "
                "the bench would write report.md, command.txt and figures/ over them. Choose a missing or empty "
                "folder, or the folder of a bench to resume it"
            )
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"cannot create the output folder {str(out)!r}: {e.strerror}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ValueError(f"the output folder {str(out)!r} is not writable")


def prepare_out(out: Path, config: BenchConfig) -> None:
    """Create ``out`` and record the config; refuse a folder that holds a bench with other settings.

    Raising an episode budget (``episodes``, ``maze_episodes``, ``sac_episode_factor``) is allowed: the
    record takes the new value and the runs go on from where they stopped. So is another selection of jobs
    (``tasks``, ``agents``, ``seeds``) and other ``information_maps``, which are not compared (the record keeps
    the first it was given). A
    setting the recorded bench does not have (added to the bench after the folder was made) counts as what
    that bench did without it (``_ADDED_LATER``: one evaluation episode; any ``sac_her`` section, which none
    of its runs used); once accepted it is added to the record and compared from then on.
    """
    create_out(out)
    recorded = out / "bench.json"
    mine = json.loads(json.dumps(config.to_dict()))  # tuples as the lists they were written as
    if not recorded.exists():
        atomic_write_text(recorded, json.dumps(mine, indent=2, sort_keys=True))
        return
    record = json.loads(recorded.read_text())
    differ = changed_settings(
        _agent_as_settings(record), _agent_as_settings(mine), _ADDED_LATER, ignored=_SELECTION + _OUTPUTS
    )
    budgets = [(k, old, new) for k, old, new in differ if k in _BUDGETS and isinstance(old, int)]
    shorter = [(k, old, new) for k, old, new in budgets if isinstance(new, int) and new < old]
    if shorter:
        shown = ", ".join(f"{k}: {old} there, {new} now" for k, old, new in shorter)
        raise ValueError(
            f"{str(out)!r} holds a bench that trained longer ({shown}): a run can be extended, not shortened; "
            "choose another --out for a shorter bench"
        )
    others = [(k, old, new) for k, old, new in differ if k not in _BUDGETS]
    if others:
        raise ValueError(
            f"{str(out)!r} holds a bench with other settings ({describe_changes(others)}); "
            "resume it with the same preset and --set values, or choose another --out"
        )
    raised = {k: mine[k] for k, _, _ in budgets}
    added = {k: v for k, v in mine.items() if k not in record}
    if added or raised:
        atomic_write_text(recorded, json.dumps({**record, **added, **raised}, indent=2, sort_keys=True))


def _agent_as_settings(bench: dict[str, Any]) -> dict[str, Any]:
    """``bench`` with its ``agent`` overrides as the settings they make, the last of each key winning (as
    applying them in order does): a preset that states a setting and a command that adds the same one again
    are the same bench, and a difference names the key (``agent.model.fixed_std``), not a list position."""
    overrides = bench.get("agent")
    if not isinstance(overrides, list):
        return bench
    pairs = (str(entry).partition("=") for entry in overrides)  # validated as key=value when recorded
    return {**bench, "agent": {key.strip(): value.strip() for key, _, value in pairs}}


def make_jobs(
    config: BenchConfig, out: Path, threads: int, device: str = "cpu", until: int | None = None, command: str = ""
) -> list[Job]:
    """Every (task, agent, seed) of ``config`` as a job in ``out``, the most expensive first; ``until``
    pauses them after that many (MPC-agent) episodes (``Job.stop``); ``command`` is recorded with each run's
    segment."""
    if until is not None and until < 1:
        raise ValueError(f"until must be >= 1 (episodes to train before pausing), got {until}")
    jobs = [
        Job(
            task=task,
            agent=agent,
            seed=seed,
            folder=str(out / task / agent / f"seed{seed}"),
            config=config.to_dict(),
            threads=threads,
            device=device,
            record_gif=config.gif and seed == 0,
            cost=_COST[agent] * _stop(config, task, agent, until),
            stop=_stop(config, task, agent, until),
            command=command,
        )
        for task in config.tasks
        for agent in config.agents
        for seed in range(config.seeds)
    ]
    # Longest first, so the pool does not end with one long job running alone.
    return sorted(jobs, key=lambda j: -j.cost)


def _stop(config: BenchConfig, task: str, agent: str, until: int | None) -> int:
    """The episodes a bench trains a run to: its budget, or fewer where ``until`` pauses it."""
    budget = config.episodes_for(task, agent)
    return budget if until is None else min(budget, config.episodes_for(task, agent, until))


def run_bench(
    config: BenchConfig,
    out: Path,
    workers: int | None = None,
    threads: int | None = None,
    ray: str | None = None,
    progress: bool = True,
    title: str = "",
    command: str = "",
    device: str = "cpu",
    until: int | None = None,
    report: bool = True,
) -> BenchResult:
    """Run (or resume) every job of ``config`` into ``out`` and write ``out/report.md``.

    ``report=False`` leaves the report (its tables and figures, several seconds even for a smoke bench) to a
    later ``--report-only``; the runs' metrics, checkpoints and maps are written either way.

    ``until`` pauses every run after that many episodes (SAC's: times ``sac_episode_factor``), short of the
    budget; a later bench without it goes on as if the runs had never paused.

    ``out`` is held for the whole bench (``ai_agent.files.hold_folder``): a second bench on it gets
    ``FolderInUseError`` naming this one. ``device`` is where the agents' networks run (``cpu``, ``cuda``).
    """
    validate(config)
    jobs_total = len(config.tasks) * len(config.agents) * config.seeds
    cores = available_cores()
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if threads is not None and threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    if device not in DEVICES:
        raise ValueError(f"device must be one of {', '.join(DEVICES)}, got {device!r}")
    workers = workers or max(1, min(cores, jobs_total))
    # Divide the cores among the jobs that run at once, so torch does not oversubscribe them.
    threads = threads or max(1, cores // workers)
    with hold_folder(out):
        prepare_out(out, config)
        if command:
            atomic_write_text(out / "command.txt", command + "\n")
        jobs = make_jobs(config, out, threads, device, until, command)
        results = execute(jobs, workers, ray, progress)
        failures = {name: r["traceback"] for name, r in results.items() if r["status"] == "failed"}
        written = write_report(out, title=title, command=command, failures=failures) if report else None
    return BenchResult(written, results)
