"""``python -m baselines.bench``: the command line of the bench (``make bench`` calls it)."""

from __future__ import annotations

import argparse
import contextlib
import shlex
import sys
from pathlib import Path

from ai_agent.config import describe_keys
from ai_agent.files import FolderInUseError, hold_folder
from baselines.bench import available_cores, create_out, prepare_out, run_bench
from baselines.bench.publish import relative_command
from baselines.config import AGENTS, KNOWN_TASKS, PRESETS, TASKS, V1_TASKS, make_bench_config
from baselines.runner import DEVICES


def _list(text: str) -> tuple[str, ...]:
    return tuple(item.strip() for item in text.split(",") if item.strip())


def parser() -> argparse.ArgumentParser:
    # tasks, agents and agent have their own options (--tasks, --agents, agent.KEY).
    selection = ("  tasks =", "  agents =", "  agent =")
    keys = [line for line in describe_keys(make_bench_config("default")) if not line.startswith(selection)]
    p = argparse.ArgumentParser(
        prog="python -m baselines.bench",
        description="Compare the active-inference agent, the non-intrinsic MPC, SAC and SAC + HER on the tilted tasks.",
        epilog="--set keys (the default preset's values; the other presets in packages/baselines/README.md):\n"
        + "\n".join(keys)
        + "\n  agent.KEY: any key of the MPC agents' config, see python -m ai_agent train --help",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--preset", help=f"one of {', '.join(PRESETS)} (default: default)")
    p.add_argument("--out", type=Path, help="the bench folder (default: runs/<preset>); re-use it to resume")
    p.add_argument(
        "--tasks",
        type=_list,
        help=f"comma-separated, of {', '.join(KNOWN_TASKS)} (default: the preset's, {','.join(TASKS)}; "
        f"long's {','.join(V1_TASKS)})",
    )
    p.add_argument("--agents", type=_list, help=f"comma-separated subset of {', '.join(AGENTS)}")
    p.add_argument("--seeds", type=int, help="number of seeds per (task, agent) (seeds 0 .. N-1)")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a bench value (episodes=20, sac.learning_starts=500) or an MPC agent value "
        "(agent.planner.iterations=5); repeatable",
    )
    p.add_argument(
        "--workers",
        type=int,
        help=f"parallel jobs (default: the cores, {available_cores()}); with --ray, Ray schedules by CPUs instead",
    )
    p.add_argument(
        "--until",
        type=int,
        metavar="EPISODES",
        help="pause every run after this many episodes (SAC's: times sac_episode_factor), short of the budget; "
        "a later bench without it (or with a larger one) goes on as if it had never paused",
    )
    p.add_argument("--threads", type=int, help="torch threads per job (default: cores // workers)")
    p.add_argument(
        "--device",
        default="cpu",
        choices=DEVICES,
        help="where the agents' networks run: the MPC agents' and SAC's (default: %(default)s; cuda needs a "
        "CUDA build of torch, see the README's GPU section)",
    )
    p.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run the jobs on Ray: 'auto' (the cluster of this machine, else a local instance) or an address",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--no-report",
        action="store_true",
        help="train and checkpoint, but do not write report.md and its figures (--report-only writes them later)",
    )
    p.add_argument("--report-only", action="store_true", help="rewrite report.md from the run folders and stop")
    p.add_argument(
        "--publish",
        type=Path,
        metavar="DIR",
        help="rewrite the report, copy it with the runs' metrics, figures and GIFs (no checkpoints) into DIR "
        "(e.g. docs/long) and stop",
    )
    return p


INTERRUPTED = 130
"""The exit status after Ctrl-C (128 + SIGINT, as a shell reports it; ``python -m ai_agent train``'s too)."""


def main(argv: list[str] | None = None) -> int:
    """Run the bench's command line; bad arguments (and a folder another bench holds) are one-line errors, and
    Ctrl-C exits with ``INTERRUPTED`` and one line saying that the same command resumes the bench."""
    p = parser()
    args = p.parse_args(argv)
    holding = contextlib.ExitStack()  # the lock on --out, held from the check of its settings to the report
    try:
        preset = args.preset or "default"
        config = make_bench_config(preset, args.overrides, args.tasks, args.agents, args.seeds)
        out: Path = args.out or Path("runs") / preset
        if args.no_report and (args.report_only or args.publish is not None):
            raise ValueError("--no-report contradicts --report-only and --publish, which only write the report")
        if args.report_only or args.publish is not None:
            from baselines.bench.publish import publish
            from baselines.bench.report import write_report

            if not out.is_dir():
                raise ValueError(f"--out {out} does not exist: there is no bench to report on")
            if not (out / "bench.json").exists():
                raise ValueError(
                    f"--out {out} holds no bench (no bench.json): --report-only and --publish rewrite the report "
                    "of a bench's folder (the --out of python -m baselines.bench)"
                )
            # Without --preset, the title of the bench's own command (a smoke bench stays "smoke").
            report = write_report(out, title=args.preset or _recorded_preset(out))
            print(report if args.publish is None else publish(out, args.publish))
            return 0
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        if args.threads is not None and args.threads < 1:
            raise ValueError(f"--threads must be >= 1, got {args.threads}")
        if args.until is not None and args.until < 1:
            raise ValueError(f"--until must be >= 1 (episodes to train before pausing), got {args.until}")
        _check_device(args.device)
        from baselines.config import validate

        validate(config)
        create_out(out)
        holding.enter_context(hold_folder(out))
        prepare_out(out, config)
    except (ValueError, FolderInUseError) as e:
        holding.close()
        p.error(str(e))
    command = relative_command("python -m baselines.bench " + shlex.join(sys.argv[1:] if argv is None else argv))
    try:
        with holding:
            result = run_bench(
                config,
                out,
                workers=args.workers,
                threads=args.threads,
                ray=args.ray,
                progress=not args.no_progress,
                title=preset,
                command=command,
                device=args.device,
                until=args.until,
                report=not args.no_report,
            )
    except KeyboardInterrupt:
        # Ctrl-C stops every job (run_job lets it through): one line instead of the tracebacks of the pool.
        print(interrupted_message(out), file=sys.stderr)
        return INTERRUPTED
    if result.report is None:
        print(f"no report written (--no-report): python -m baselines.bench --out {out} --report-only writes it")
    else:
        print(f"report: {result.report}")
    if result.paused:
        print(f"{len(result.paused)} run(s) paused at --until {args.until}: re-run without it to go on")
    if result.failed:
        print(f"{len(result.failed)} run(s) failed: {', '.join(result.failed)}", file=sys.stderr)
        return 1
    return 0


def interrupted_message(out: Path) -> str:
    """The line Ctrl-C leaves: where the runs' checkpoints are and that the same command resumes the bench."""
    return (
        f"interrupted: each run's checkpoint is in its folder under {out} (<task>/<agent>/seed<k>/checkpoint); "
        "rerun the same command to resume them"
    )


def _check_device(device: str) -> None:
    """Refuse ``--device cuda`` where torch sees no CUDA device, before any job starts (ValueError)."""
    if device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise ValueError(
                f"--device cuda was asked for but no CUDA device is available (torch {torch.__version__}); "
                "use --device cpu, or install a CUDA build of torch (README, GPU)"
            )


def _recorded_preset(out: Path) -> str:
    """The ``--preset`` of the command recorded in ``out/command.txt`` (``default`` if it named none)."""
    recorded = out / "command.txt"
    if not recorded.exists():
        return ""
    words = shlex.split(recorded.read_text())
    for i, word in enumerate(words):
        if word == "--preset" and i + 1 < len(words):
            return words[i + 1]
        if word.startswith("--preset="):
            return word.split("=", 1)[1]
    return "default"
