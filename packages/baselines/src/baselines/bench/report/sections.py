"""The report's Markdown sections, in the order ``write_report`` puts them: each returns its lines (drawing its
figures into ``figures/`` on the way), and an empty list where the bench has nothing for it."""

from __future__ import annotations

import json
import math
import platform
import textwrap
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from baselines.bench.executor import available_cores
from baselines.bench.publish import relative_command
from baselines.bench.report.figures import (
    curves,
    evaluation_figure,
    hole_panels,
    holes_figure,
    successes_figure,
    visits_by_seed_figure,
    visits_figure,
)
from baselines.bench.report.runs import LABELS, Runs, hole_flags, identical_across_tasks, task_hole_rows
from baselines.bench.report.tables import progress_table, seed_table, table
from baselines.config import AGENTS, KNOWN_TASKS
from baselines.runner import code_commit, read_segments


def header_section(bench: Path, title: str, command: str, runs: Runs | None = None) -> list[str]:
    """The title, where and from what code the report was written, the commands that trained the runs, how
    to read it."""
    now = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [f"# Bench report{': ' + title if title else ''}", ""]
    lines.append(f"Written {now} on {platform.node()} ({platform.processor() or platform.machine()}, ")
    lines[-1] += f"{available_cores()} cores, Python {platform.python_version()}), code at commit {code_commit()}; "
    lines[-1] += f"{_versions()}. Each agent's hyperparameters are under *Settings* at the end."
    recorded = bench / "command.txt"
    if not command and recorded.exists():
        command = recorded.read_text().strip()
    trained, unrecorded = _segment_commands(runs or {})
    if trained:
        lines += ["", "Commands that trained the runs (each segment's is under *Segments*):", ""]
        lines += [f"- `{relative_command(c)}`" for c in trained]
    if unrecorded and command:
        last = relative_command(command)
        lines += ["", f"Segments recorded before commands were: not recorded; the folder's last command: `{last}`"]
    elif command and not trained:
        lines += ["", f"Command: `{relative_command(command)}`"]
    return [*lines, "", _READING, ""]


def _versions() -> str:
    from importlib.metadata import PackageNotFoundError, version

    names = ("tilted-envs", "ai-agent", "baselines", "torch", "gymnasium", "mujoco", "stable_baselines3", "numpy")
    found = []
    for name in names:
        try:
            found.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            continue
    return ", ".join(found)


def _segment_commands(runs: Runs) -> tuple[list[str], bool]:
    """The distinct commands the runs' segments record, in the order they first started, and whether some
    segment records none (it was trained before segments recorded their command)."""
    segments = [s for group in runs.values() for run in group for s in read_segments(run.folder)]
    segments.sort(key=lambda s: s["started"])
    commands = list(dict.fromkeys(s["command"] for s in segments if s.get("command")))
    return commands, any(not s.get("command") for s in segments)


_READING = (
    "Mean ± std over seeds. *Success*: the ball was in the target zone at some step of a training episode. "
    "*Final eval return*: the mean return of the evaluation episodes after the last training episode "
    "(information term off / deterministic SAC policy; a run cut short: its last evaluation), the mean over "
    "seeds and then each seed's in (parentheses). "
    "*Coverage*: fraction of the 50 × 50 grid over the table's accessible area the ball ever visited in "
    "training. *Max ball height*: the highest ball y (table frame; the target zone spans 0.135–0.185 m). "
    "*env steps/s*: training env steps over the run's wall time (planning, fitting and evaluations included). "
    "From 3 seeds on, [brackets] give the 95 % Student-t interval of the mean over seeds (rliable's "
    "bootstrap intervals and IQM, Agarwal et al. 2021, aggregate over many runs and tasks; with 2-3 seeds "
    "per task a bootstrap over seeds only resamples those few values, so the plain t interval is stated). "
    "*Success, last 10 %* is a rate: pooled over the seeds' episodes, with Wilson's 95 % score interval in "
    "[brackets] (it stays within [0, 1]), then each seed's rate in (parentheses). "
    "Every run's TensorBoard logs are in its `tensorboard/` folder (`tensorboard --logdir` the bench folder). "
    "*model_loss* in the metrics is the members' Gaussian negative log-likelihood with their fixed std σ "
    "(`model.fixed_std`, normalized units; *Settings*): with the presets' σ = 0.001 an error of 0.01 costs 50 "
    "nats per dimension and the loss is of order 10^6-10^7; it scales as 1 / σ², so with the `long` bench's "
    "σ = 0.03 it is of order 10^3-10^4."
)
"""How to read the tables: the paragraph under the report's header."""


NOTES = "notes.md"
"""A bench folder's own text (what its results show, written by whoever ran it), put under the header."""


def notes_section(bench: Path) -> list[str]:
    """The bench folder's ``notes.md`` verbatim, under its own headings; empty without one."""
    path = bench / NOTES
    return [path.read_text().rstrip(), ""] if path.exists() else []


def identical_note(runs: Runs) -> list[str]:
    """A note for each agent whose runs came out identical on both tasks (so that no one takes it for a bug)."""
    lines: list[str] = []
    for agent in identical_across_tasks(runs):
        lines += [
            f"*{LABELS[agent]}: its runs are identical on both tasks* (same seeds, and the same physics until "
            "the ball reaches a hole, which it never did): not a bug of the report.",
            "",
        ]
    return lines


def task_tables(bench: Path, runs: Runs) -> list[str]:
    """One section per task that has runs: the table over seeds, then the one per seed."""
    lines: list[str] = []
    for task in KNOWN_TASKS:
        if any(k[0] == task for k in runs):
            lines += [f"## {task}", "", table(task, runs), "", "Per seed:", "", seed_table(task, runs, bench)]
            factor = _sac_episode_factor(bench)
            lines += [_PROGRESS.format(factor=factor), "", progress_table(task, runs, factor)]
    return lines


_PROGRESS = (
    "At the same training progress: after N episodes of the MPC agents and N × {factor} of SAC's and SAC + "
    "HER's (the bench's `sac_episode_factor`), over the seeds that got there. Coverage: the mean over those "
    "seeds, then each seed's in (parentheses). On a task with holes, the training episodes in which the ball "
    "got above each row of holes (their top edges) and in which it fell into one, counted over those seeds' "
    "first N episodes (SAC's: N × {factor}, so a count of theirs comes from {factor}x as many episodes); the "
    "ratios divide active inference's mean coverage and its count above the upper row by the agent's."
)


def _sac_episode_factor(bench: Path) -> int:
    """The bench's ``sac_episode_factor`` from its ``bench.json`` (1 where the folder records none)."""
    recorded = bench / "bench.json"
    if not recorded.exists():
        return 1
    return int(json.loads(recorded.read_text()).get("sac_episode_factor", 1))


def curve_section(runs: Runs, figures: Path) -> list[str]:
    """The learning curves (evaluation return, coverage, highest ball, training return), drawn and linked."""
    evaluation_figure(runs, figures / "evaluation.png")
    curves(runs, "coverage", "coverage of the table (%)", figures / "coverage.png", scale=100.0)
    curves(runs, "coverage", "coverage (%)", figures / "coverage_steps.png", scale=100.0, against_steps=True)
    curves(runs, "max_height", "highest ball y so far (m)", figures / "max_height.png", zone=True)
    curves(runs, "max_height", "highest ball y (m)", figures / "max_height_steps.png", against_steps=True, zone=True)
    curves(runs, "return", "training return", figures / "train_return.png")
    successes_figure(runs, figures / "successes.png")
    lines = ["## Curves", "", "Evaluation return and success rate (the information term off, the deterministic SAC "]
    lines[-1] += "policy) against training episodes and env steps: the mean over seeds and its 95 % Student-t "
    lines[-1] += "interval, at the evaluations every seed has (the last point, where a run has finished, is the "
    lines[-1] += "evaluation after its last episode). The other curves: mean ± std over seeds; the red band is "
    lines[-1] += "the target zone's heights."
    lines += ["", "![evaluation return and success](figures/evaluation.png)", ""]
    lines += ["![coverage](figures/coverage.png)", "", "![coverage over env steps](figures/coverage_steps.png)", ""]
    lines += ["![highest ball](figures/max_height.png)", ""]
    lines += ["![highest ball over env steps](figures/max_height_steps.png)", ""]
    lines += ["![training return](figures/train_return.png)", ""]
    lines += ["Training episodes that reached the target, counted over the run, one line per seed:", ""]
    lines += ["![successes per seed](figures/successes.png)", ""]
    return lines


_DIAGNOSTICS = [
    ("information_gain_first", "information gain of the first plan (nats)", True),
    ("saturated_fraction", "entries at the clamp (fraction)", False),
    ("value_spread", "std of the last CEM iteration's values", True),
    ("model_error_horizon_m", "open-loop ball error over the horizon (m)", False),
    ("model_error_1step_m", "one-step ball error (m)", False),
]
"""The MPC agents' per-episode diagnostics the report draws: (metrics column, axis label, symlog axis)."""


def diagnostics_section(runs: Runs, figures: Path) -> list[str]:
    """The MPC agents' diagnostics (information gain, clamping, CEM spread, model error); empty without any."""
    drawn = [
        (key, label)
        for key, label, symlog in _DIAGNOSTICS
        if curves(runs, key, label, figures / f"{key}.png", symlog=symlog)
    ]
    if not drawn:
        return []
    lines = [
        "## What the MPC agents see",
        "",
        "Per training episode: the information gain of the executed plan at the episode's first step (where "
        "the within-episode posterior is still uniform), the fraction of the information term's per-step, "
        "per-dimension entries at the clamp, the spread of the last CEM iteration's candidate values, and "
        "the model's error in the ball position on the episode before it was trained on (one step, and open "
        "loop over the planning horizon).",
        "",
    ]
    return lines + [line for key, label in drawn for line in (f"![{label}](figures/{key}.png)", "")]


def visits_section(runs: Runs, figures: Path) -> list[str]:
    """The visitation maps of each task, drawn and linked."""
    lines = ["## Where the ball went", ""]
    for task in KNOWN_TASKS:
        if visits_figure(task, runs, figures / f"visits_{task}.png"):
            lines += [f"![{task} visitation](figures/visits_{task}.png)", ""]
        if visits_by_seed_figure(task, runs, figures / f"visits_seeds_{task}.png"):
            lines += [f"![{task} visitation, every seed](figures/visits_seeds_{task}.png)", ""]
    return lines


def holes_section(runs: Runs, figures: Path, bin_episodes: int = 50) -> list[str]:
    """For a task with holes: per agent, the fraction of episodes in which the ball got above each row of
    holes and in which it fell into one, over training (pooled over seeds, per ``bin_episodes``, up to the
    episodes every seed has, drawn by ``holes_figure``), and a table of the same over the whole run with the
    median step of the fall; empty where no run has those columns."""
    lines: list[str] = []
    for task in KNOWN_TASKS:
        groups = {a: runs.get((task, a), []) for a in AGENTS}
        groups = {
            a: g
            for a, g in groups.items()
            if g and any(not math.isnan(r.get("hole_rows_passed", math.nan)) for run in g for r in run.rows)
        }
        rows = task_hole_rows(task) if groups else ()  # (making a task's env only where it has runs)
        if not rows:
            continue
        panels = hole_panels(rows)
        cells = [
            "| agent | episodes | seeds | " + " | ".join(panels) + " | median step of the fall |",
            "|---|---|---|" + "---|" * (len(panels) + 1),
        ]
        for agent, group in groups.items():
            flags = [hole_flags(run, len(rows)) for run in group]  # per run: episodes x panels
            episodes = sum(len(f[0]) for f in flags)
            overall = [sum(int(f[1][:, p].sum()) for f in flags) / max(1, episodes) for p in range(len(panels))]
            falls = np.concatenate([f[2][~np.isnan(f[2])] for f in flags]) if flags else np.array([])
            median = f"{np.median(falls):.0f}" if len(falls) else "—"
            cells.append(
                f"| {LABELS[agent]} | {episodes} | {len(group)} | "
                + " | ".join(f"{v:.3f}" for v in overall)
                + f" | {median} |"
            )
        name = f"holes_{task}.png"
        holes_figure(task, groups, rows, figures / name, bin_episodes)
        lines += [
            f"### {task}: the ball and the holes",
            "",
            "Per agent, pooled over its seeds: the fraction of training episodes in which the ball got above "
            "each row of holes (their top edges; the wall pits, which reach the top, form no row) and in which "
            "it fell into a hole, with the median step of the fall (counted from 1).",
            "",
            *cells,
            "",
            f"![{task}: the ball and the holes](figures/{name})",
            "",
        ]
    return lines


def information_map_section(bench: Path, runs: Runs) -> list[str]:
    """The MPC runs' information maps (``maps/episode_N/``, made at the episodes ``information_maps`` names): a
    table of their summaries per seed and episode, and seed 0's figures; empty where no run made any."""
    rows, figures = [], []
    for (task, agent), group in runs.items():
        for run in group:
            for folder in sorted(run.folder.glob("maps/episode_*")):
                summary_path = folder / "information_map.json"
                if not summary_path.exists():
                    continue
                m = json.loads(summary_path.read_text())
                rows.append(
                    f"| {task} | {LABELS[agent]} | {run.folder.name.removeprefix('seed')} | {int(m['episodes'])} | "
                    f"{m['information_gain_start_row']:.4g} | {m['information_gain_never_visited']:.4g} | "
                    f"{int(m['never_visited_cells'])} | {m['ratio_never_to_start']:.2f} | "
                    f"{m['spearman_visits_information']:+.2f} |"
                )
                if run.folder.name == "seed0" and (folder / "information_map.png").exists():
                    figures += [
                        f"![{task} {agent} {folder.name}]({(folder / 'information_map.png').relative_to(bench)})",
                        "",
                    ]
    if not rows:
        return []
    lines = ["## Where the agent expects information", ""]
    lines.append(
        "From a grid of ball starts over the table (every 5 cm), the information gain of the plan the agent "
        "chooses with the information term on (`python -m baselines.information_map`): its mean in the start "
        "row, in the cells the ball had never visited, their ratio, and Spearman's rank correlation between "
        "visits and information gain over the grid (below 0: more information expected where the ball has "
        "been less). On the Maze the starts that lie on a hole are left out."
    )
    header = "| task | agent | seed | after episodes | start row (nats) | never visited (nats) | never-visited cells "
    header += "| ratio | rank correlation |"
    lines += ["", header, "|---|---|---|---|---|---|---|---|---|", *rows, "", *figures]
    return lines


def gif_section(bench: Path, runs: Runs) -> list[str]:
    """A table of the end-of-training GIFs (seed 0 of each task and agent); empty without any."""
    gifs = [
        (task, agent, group[0].folder / "eval.gif")
        for (task, agent), group in runs.items()
        if (group[0].folder / "eval.gif").exists()
    ]
    if not gifs:
        return []
    lines = ["## One evaluation episode per agent at the end of training (seed 0)", ""]
    lines += ["| task | agent | episode |", "|---|---|---|"]
    lines += [f"| {task} | {LABELS[agent]} | ![{agent}]({gif.relative_to(bench)}) |" for task, agent, gif in gifs]
    return [*lines, ""]


def settings_section(bench: Path, runs: Runs) -> list[str]:
    """The bench's recorded settings and each agent's resolved hyperparameters (seed 0's config.json)."""
    lines = ["## Settings", ""]
    recorded = bench / "bench.json"
    if recorded.exists():
        lines += ["<details><summary>bench settings (bench.json)</summary>", "", "```json"]
        lines += [recorded.read_text().strip(), "```", "", "</details>", ""]
    shown: set[str] = set()
    for (_, agent), group in runs.items():
        config = group[0].folder / "config.json"
        if agent in shown or not config.exists():
            continue
        shown.add(agent)
        hyper = json.loads(config.read_text()).get("agent_config", {})
        lines += [f"<details><summary>{LABELS[agent]}: hyperparameters</summary>", "", "```json"]
        lines += [json.dumps(hyper, indent=2, sort_keys=True), "```", "", "</details>", ""]
    return lines


def segments_section(bench: Path, runs: Runs) -> list[str]:
    """Which code trained which episodes of each run (its ``segments.json``); empty if no run records any."""
    rows = []
    for group in runs.values():
        for run in group:
            segments = read_segments(run.folder)
            ends = [s["from_episode"] for s in segments[1:]] + [len(run.rows)]
            name = run.folder.relative_to(bench)
            rows += [
                f"| {name} | {_span(s['from_episode'], end)} | {s['commit']} | {s['started']} | "
                + (f"`{relative_command(s['command'])}`" if s.get("command") else "not recorded")
                + " |"
                for s, end in zip(segments, ends, strict=True)
            ]
    if not rows:
        return []
    lines = ["## Segments", "", "Each start or resume of a run, with the commit of its code, and the training "]
    lines[-1] += "episodes (1-based) it contributed: up to the next segment's start (episodes after the last "
    lines[-1] += "checkpoint of a machine that stopped are trained again by the next segment)."
    header = ["| run | episodes | commit | started (UTC) | command |", "|---|---|---|---|---|"]
    return [*lines, "", *header, *rows, ""]


def _span(start: int, end: int) -> str:
    return f"{start + 1}–{end}" if end > start else "none kept"


def failures_section(failures: dict[str, str]) -> list[str]:
    """The last 3,000 characters of each failed run's traceback; empty without failures."""
    lines: list[str] = []
    if failures:
        lines += ["## Failed runs", ""]
    for name, text in failures.items():
        lines += [f"### {name}", "", "```", text.rstrip()[-3000:], "```", ""]
    return lines


PROSE_WIDTH = 110
"""The report's paragraphs are wrapped at this width (tables, headings, images and code stay as they are)."""


def wrap_prose(text: str, width: int = PROSE_WIDTH) -> str:
    """Wrap the paragraphs and list items of a Markdown text at ``width``, leaving tables, headings, images,
    HTML and fenced code alone: the text renders the same and reads in an editor. Words (links, paths) are
    never broken."""
    out: list[str] = []
    fenced = False
    for line in text.split("\n"):
        if line.startswith("```"):
            fenced = not fenced
        if fenced or line.startswith("```") or len(line) <= width or line.lstrip()[:1] in ("|", "#", "!", "<"):
            out.append(line)
            continue
        indent = len(line) - len(line.lstrip())
        bullet = line.lstrip()[:2] if line.lstrip()[:2] in ("- ", "* ") else ""
        out.append(
            textwrap.fill(
                line.strip(),
                width,
                initial_indent=" " * indent,
                subsequent_indent=" " * (indent + len(bullet)),
                break_long_words=False,
                break_on_hyphens=False,
            )
        )
    return "\n".join(out)
