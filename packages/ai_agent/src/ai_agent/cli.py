"""Command line: ``python -m ai_agent train --env Pendulum-v1 --episodes 15 --preset fast --out runs/demo``."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import shutil
import sys
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import gymnasium as gym
import torch

from ai_agent.config import PRESETS, AgentConfig, describe_keys, make_config
from ai_agent.episodes import AGENT_FILE, HELD_OUT_SEED
from ai_agent.files import FolderInUseError, atomic_write_text, hold_folder
from ai_agent.gif import render_fps
from ai_agent.loop import (
    ENV_MODULE,
    PUBLISHED,
    RUN_STATE,
    RunConfig,
    check_same_run,
    find_checkpoint,
    import_env_module,
    run,
)

if TYPE_CHECKING:
    from ai_agent.agent import Agent

AGENTS = ("ai", "non-intrinsic")
ERROR_FILE = "error.txt"
"""Where a failed training writes its traceback, in its ``--out`` folder (the bench's run folders use the same)."""
DEFAULT_PRESET = "fast"
"""The CLI's preset, the same as ``Agent``'s default."""


def positive_int(text: str) -> int:
    """argparse type: a positive integer, or the parser's one-line error naming the value."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


THREADS_HELP = "torch CPU threads (default: %(default)s; more pay only for large batches on an idle machine)"
"""The help of every command's ``--threads``: one thread by default, as the bench's jobs."""


@contextlib.contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """Run the block with torch on ``threads`` CPU threads, then restore the caller's setting.

    torch's thread count is process-wide: a library call that changed it and left it would change every
    later computation of its caller. Raises ValueError for a ``threads`` below 1, naming it.
    """
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be a positive integer, got {threads!r}")
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ai_agent", description="Active-inference MPC agent")
    sub = parser.add_subparsers(dest="command", required=True)
    epilog = f"--set keys (the {DEFAULT_PRESET!r} preset's values; docs/agent.md explains them):\n"
    epilog += "\n".join(describe_keys(make_config(DEFAULT_PRESET)))
    train = sub.add_parser(
        "train",
        help="train an agent on a Gymnasium env (resumes if --out has a checkpoint)",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    train.add_argument(
        "--env",
        required=True,
        help="any registered id with Box spaces, e.g. Pendulum-v1, or module:Id, e.g. tilted_envs:TiltedPushing-v0",
    )
    train.add_argument("--episodes", type=positive_int, default=15)
    train.add_argument("--preset", default=DEFAULT_PRESET, choices=sorted(PRESETS), help="default: %(default)s")
    train.add_argument("--agent", default="ai", choices=AGENTS, help="non-intrinsic: information term off")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--out", type=Path, required=True)
    train.add_argument("--eval-every", type=positive_int, default=5)
    train.add_argument(
        "--eval-episodes", type=positive_int, default=5, help="episodes per evaluation (default: %(default)s)"
    )
    train.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    train.add_argument("--threads", type=positive_int, default=1, help=THREADS_HELP)
    train.add_argument("--max-episode-steps", type=positive_int, default=None)
    train.add_argument(
        "--import",
        dest="imports",
        action="append",
        default=[],
        help="a module to import first (registers envs), e.g. tilted_envs",
    )
    train.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value, e.g. --set planner.iterations=6 (repeatable)",
    )
    evaluate = sub.add_parser("eval", help="evaluate a trained agent over seeded episodes (information term off)")
    evaluate.add_argument(
        "--checkpoint",
        type=Path,
        required=True,
        help="a run folder of `train` or of the bench, or an agent file (checkpoint/agent.pt)",
    )
    evaluate.add_argument("--env", help="the env id (default: the one recorded in the run's config.json)")
    evaluate.add_argument("--episodes", type=positive_int, default=10)
    evaluate.add_argument("--seed", type=int, default=HELD_OUT_SEED, help="episode k resets with seed + k")
    evaluate.add_argument("--record", type=Path, help="write the first episode as a GIF")
    evaluate.add_argument("--human", action="store_true", help="watch in the env's viewer (needs a display)")
    evaluate.add_argument("--threads", type=positive_int, default=1, help=THREADS_HELP)
    evaluate.add_argument("--no-progress", action="store_true", help="no progress bar")
    evaluate.add_argument("--import", dest="imports", action="append", default=[], help="a module to import first")
    return parser


def has_display() -> bool:
    """Whether a window can be opened: an X (``DISPLAY``) or Wayland (``WAYLAND_DISPLAY``) display is set, the
    test the tilted envs' ``render_mode="human"`` makes."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _checkpoint_and_env(path: Path) -> tuple[Path, str | None, str | None]:
    """The agent file that ``--checkpoint path`` names, the env id its run recorded and the module its env
    needs imported (``ai_agent.loop.ENV_MODULE``; None where the run recorded none).

    ``path`` is a run folder (of ``train`` or of the bench: its latest complete checkpoint, the loop's
    ``find_checkpoint``, else a finished bench run's published agent, ``final/``, as ``python -m
    baselines.evaluate`` loads it) or an agent file (``checkpoint/agent.pt``). Raises ValueError saying what is
    missing.
    """
    import json

    if path.is_dir():
        checkpoint = find_checkpoint(path)
        if checkpoint is None and (path / PUBLISHED / AGENT_FILE).exists():
            checkpoint = path / PUBLISHED
        if checkpoint is None:
            raise ValueError(
                f"--checkpoint {path} holds no complete checkpoint (checkpoint/{RUN_STATE}) and no published agent "
                f"({PUBLISHED}/{AGENT_FILE})"
            )
        agent_file, run_folder = checkpoint / AGENT_FILE, path
        if not agent_file.exists():
            raise ValueError(
                f"--checkpoint {path}: its checkpoint holds no {AGENT_FILE}, so it is not a run of this agent "
                "(a SAC run of the bench is evaluated by python -m baselines.evaluate)"
            )
    elif path.exists():
        agent_file, run_folder = path, path.parent.parent  # <run>/checkpoint/agent.pt
    else:
        raise ValueError(f"--checkpoint {path} does not exist")
    env_id = module = None
    for config in (run_folder / "config.json", agent_file.parent / "config.json"):
        if config.exists():
            data = json.loads(config.read_text())
            # The bench records its task at the top, train records the run's settings under "run".
            env_id = data.get("task") or data.get("run", {}).get("env_id")
            module = data.get(ENV_MODULE)
            break
    return agent_file, env_id, module


def env_spec(env_id: str) -> gym.envs.registration.EnvSpec:
    """The spec of ``env_id`` as ``gym.make`` finds it: a registered id, or Gymnasium's ``module:EnvId`` form
    (``tilted_envs:TiltedPushing-v0``), whose module is imported first to register the env.

    Raises ValueError naming the id, and the module where it cannot be imported.
    """
    module, _, name = env_id.rpartition(":")
    if module:
        try:
            importlib.import_module(module)
        except ImportError as e:
            raise ValueError(f"{env_id!r}: its module {module!r} cannot be imported ({e})") from None
    try:
        return gym.spec(name)
    except gym.error.Error as e:
        hint = " (the tilted tasks register with --import tilted_envs)" if env_id.startswith("Tilted") else ""
        raise ValueError(f"{env_id!r} is not a registered Gymnasium id{hint} ({e})") from None


def _import_modules(parser: argparse.ArgumentParser, modules: list[str]) -> None:
    """Import each ``--import`` module (they register envs), or the parser's one-line error naming it."""
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError as e:
            parser.error(f"--import {module}: {e}")


def _evaluate(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    from ai_agent.agent import Agent

    try:
        checkpoint, recorded, module = _checkpoint_and_env(args.checkpoint)
    except ValueError as e:
        parser.error(str(e))
    env_id = args.env or recorded
    if env_id is None:
        parser.error(f"no env recorded beside {checkpoint}: pass --env")
    _import_modules(parser, args.imports)
    try:
        import_env_module(env_id, module)  # what the run recorded registers its env: no --import needed
    except ImportError as e:
        parser.error(f"the run's env module {module!r} cannot be imported ({e}); install its package")
    try:
        env_spec(env_id)
    except ValueError as e:
        parser.error(f"env {e}")
    if args.human and not has_display():
        parser.error("--human needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); use --record out.gif")
    with torch_threads(args.threads):
        try:
            agent = Agent.load(checkpoint)
            if args.record is not None:
                import PIL  # noqa: F401  (checked before any episode runs: write_gif needs it)
        except ImportError:
            parser.error("--record needs pillow: pip install pillow")
        except (ValueError, TypeError, gym.error.Error) as e:
            parser.error(str(e))
        return _evaluate_episodes(args, agent, checkpoint, env_id)


def _evaluate_episodes(args: argparse.Namespace, agent: Agent, checkpoint: Path, env_id: str) -> int:
    """``eval``'s episodes, with a progress bar (rate and time left), and its one-line summary."""
    import numpy as np
    from tqdm import tqdm

    from ai_agent.episodes import run_episode

    frames: list[np.ndarray] = []
    fps = 0.0  # the recording env's metadata["render_fps"], read when it is made
    returns, successes = [], []
    for k in tqdm(range(args.episodes), desc="evaluate", unit="ep", disable=args.no_progress, dynamic_ncols=True):
        mode = "human" if args.human else "rgb_array" if args.record is not None and k == 0 else None
        env = gym.make(env_id, render_mode=mode) if mode else gym.make(env_id)
        on_step = (lambda info, env=env: frames.append(env.render())) if mode == "rgb_array" else None
        if mode == "rgb_array":
            fps = render_fps(env)
        ret, success, _, _ = run_episode(env, agent, args.seed + k, evaluation=True, on_step=on_step)
        env.close()
        returns.append(ret)
        successes.append(success)
    if args.record is not None and frames:
        from ai_agent.gif import write_gif

        write_gif(frames, args.record, fps=fps)
    std = float(np.std(returns, ddof=1)) if len(returns) > 1 else 0.0
    last_seed = args.seed + len(returns) - 1
    print(
        f"{env_id}, {checkpoint} ({agent.episodes_seen} episodes trained): return {np.mean(returns):.3f} ± {std:.3f}, "
        f"success {np.mean(successes):.2f} over {len(returns)} episodes (seeds {args.seed}..{last_seed})"
    )
    return 0


INTERRUPTED = 130
"""The exit status after Ctrl-C: 128 + SIGINT, what a shell reports for a process the signal ended."""


def main(argv: list[str] | None = None) -> int:
    """Run the command line; bad arguments exit with the parser's one-line usage error (status 2). Ctrl-C
    exits with ``INTERRUPTED`` and one line instead of a traceback: for ``train``, where the run's checkpoint
    is, from which the same command resumes."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "eval":
            return _evaluate(parser, args)
        return _train_command(parser, args)
    except KeyboardInterrupt:
        print(interrupted_message(args), file=sys.stderr)
        return INTERRUPTED


def interrupted_message(args: argparse.Namespace) -> str:
    """The line Ctrl-C leaves: for ``train``, the checkpoint the run's ``--out`` holds (each one is complete:
    a checkpoint is swapped in whole) and that the same command resumes from it."""
    if args.command != "train":
        return "interrupted: nothing was written"
    out: Path = args.out
    checkpoint = find_checkpoint(out) if out.is_dir() else None
    if checkpoint is None:
        return f"interrupted before the run's first checkpoint ({out} holds none): rerun the same command to start it"
    return f"interrupted: the checkpoint is at {checkpoint}; rerun the same command to resume it"


def _train_command(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``train``: check the arguments (usage errors), then train in ``--out``, which this process holds."""
    _import_modules(parser, args.imports)
    try:
        env_spec(args.env)
    except ValueError as e:
        parser.error(f"--env {e}")
    try:
        config = make_config(args.preset, args.overrides)
    except ValueError as e:
        parser.error(str(e))
    config.seed, config.device = args.seed, args.device
    if args.agent == "non-intrinsic":
        config.objective.intrinsic = False
    if args.device == "cuda" and not torch.cuda.is_available():
        parser.error("--device cuda was asked for but no CUDA device is available")
    out: Path = args.out
    run_config = RunConfig(
        env_id=args.env,
        episodes=args.episodes,
        out=out,
        seed=args.seed,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        max_episode_steps=args.max_episode_steps,
    )
    fresh = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        parser.error(f"cannot create --out {out}: {e}")
    if not os.access(out, os.W_OK):
        parser.error(f"--out {out} is not writable")
    try:
        with hold_folder(out), torch_threads(args.threads):
            problem = _setup_problem(run_config, config)
            if problem is None:
                return _train(args, run_config, config)
    except FolderInUseError as e:
        parser.error(str(e))
    if fresh:
        shutil.rmtree(out, ignore_errors=True)  # it holds nothing but the lock: leave no half-made run folder
    parser.error(problem)


def _setup_problem(run_config: RunConfig, config: AgentConfig) -> str | None:
    """What is wrong with the run's settings, found by building its env and agent once before any training
    (unsupported spaces, a setting the agent refuses, a resume with other settings); None if nothing is.

    These are the user's arguments, so the command line reports them as usage errors; whatever goes wrong
    once training has started is a failure of the run, reported with its traceback (``_train``).
    """
    from ai_agent.agent import Agent

    try:
        if find_checkpoint(run_config.out) is not None:
            check_same_run(run_config.out, run_config, config)
        kwargs = dict(run_config.env_kwargs)
        if run_config.max_episode_steps is not None:
            kwargs["max_episode_steps"] = run_config.max_episode_steps
        env = gym.make(run_config.env_id, **kwargs)
        try:
            Agent(env.observation_space, env.action_space, config)
        finally:
            env.close()
    except (ValueError, TypeError, gym.error.Error) as e:
        return str(e)
    return None


def _train(args: argparse.Namespace, run_config: RunConfig, config: AgentConfig) -> int:
    """Train with a progress bar. A failure prints its cause and the file that holds its traceback, returns 1
    and leaves everything the run wrote in place (its metrics and checkpoint, to look at or resume from)."""
    from tqdm import tqdm

    out = run_config.out
    error_file = out / ERROR_FILE
    error_file.unlink(missing_ok=True)  # a previous attempt's failure: this attempt writes its own
    title = f"{args.agent} {args.env}"
    bar = tqdm(total=args.episodes, unit="ep", dynamic_ncols=True, desc=title)
    shown = [0.0]

    def on_step(phase: str, step: int) -> None:
        # Inside an episode (a planning episode can take minutes): the step, at most twice a second.
        now = time.monotonic()
        if step == 1 or now - shown[0] >= 0.5:
            shown[0] = now
            bar.set_description(f"{title} ({phase} step {step})", refresh=True)

    existing = out / "metrics.csv"
    done = max(0, sum(1 for _ in existing.open()) - 1) if existing.exists() else 0
    bar.update(min(done, args.episodes))

    def progress(row: dict[str, float]) -> None:
        bar.set_postfix(
            ret=f"{row['return']:.1f}",
            eval=f"{row['eval_return']:.1f}",
            plan_hz=f"{row['planning_hz']:.1f}",
            refresh=False,
        )
        bar.update(1)

    try:
        rows = run(run_config, config, progress, on_step)
    except KeyboardInterrupt:
        bar.close()  # main's line about the checkpoint then starts a line of its own
        raise
    except Exception as e:  # interrupts and exits pass through: they are not failures of the run
        bar.close()
        atomic_write_text(error_file, traceback.format_exc())
        print(
            f"training failed: {type(e).__name__}: {e}\n"
            f"the full traceback is in {error_file}; what the run wrote so far is kept in {out}",
            file=sys.stderr,
        )
        return 1
    bar.close()
    if done >= args.episodes:
        print(f"{out} is complete: it holds {done} episodes (asked for {args.episodes}); nothing to train")
    last = rows[-1]
    print(f"done: {len(rows)} episodes, last return {last['return']:.2f}; metrics in {out / 'metrics.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
