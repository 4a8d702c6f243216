"""Copy a bench's results (not its checkpoints) into a folder that is committed, e.g. ``docs/long``.

    python -m baselines.bench --out runs/long --publish docs/long

writes the report afresh and copies ``report.md``, ``figures/``, ``bench.json``, ``command.txt`` and, per
run, ``metrics.csv``, ``config.json``, ``done.json`` and ``eval.gif`` (the same layout, so the report's
links hold). A link of the report whose target was not copied (TensorBoard logs) becomes plain text, so
the published report has no broken link. Checkpoints, TensorBoard logs and visitation counts stay behind:
they are large, and the figures show the counts.
"""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

from ai_agent.files import atomic_write_text

__all__ = ["RUN_FILES", "publish", "relative_command"]

BENCH_FILES = ("report.md", "bench.json", "command.txt")
RUN_FILES = ("metrics.csv", "config.json", "done.json", "final_eval.json", "eval.gif")
_LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s]+)\)")


def relative_command(command: str, root: Path | None = None) -> str:
    """``command`` with every absolute path under ``root`` (default: the working directory, the repository's
    root for ``make bench``) written relative to it, so a recorded command reads the same on every machine.

    Both ``--out /abs/runs/x`` and ``--out=/abs/runs/x`` are rewritten; paths elsewhere are left as they are.
    """
    base = (root or Path.cwd()).resolve()

    def relative(word: str) -> str:
        flag, eq, value = word.partition("=") if word.startswith("--") else ("", "", word)
        if not value.startswith("/"):
            return word
        try:
            shown = str(Path(value).resolve().relative_to(base))
        except ValueError:
            return word
        return f"{flag}{eq}{shown}" if eq else shown

    return shlex.join(relative(word) for word in shlex.split(command))


def publish(bench: Path, dest: Path) -> Path:
    """Copy ``bench``'s report and the runs' small files into ``dest``; returns the published report."""
    bench, dest = Path(bench), Path(dest)
    if not (bench / "report.md").exists():
        raise ValueError(f"{bench} holds no report.md: write it first (--report-only)")
    if dest.resolve() == bench.resolve():
        raise ValueError(f"--publish {dest} is the bench folder itself")
    dest.mkdir(parents=True, exist_ok=True)
    for name in BENCH_FILES:
        if (bench / name).exists():
            shutil.copy2(bench / name, dest / name)
    if (dest / "command.txt").exists():  # commands recorded before they were made relative
        atomic_write_text(dest / "command.txt", relative_command((dest / "command.txt").read_text().strip()) + "\n")
    if (bench / "figures").is_dir():
        shutil.copytree(bench / "figures", dest / "figures", dirs_exist_ok=True)
    for metrics in sorted(bench.glob("*/*/seed*/metrics.csv")):
        run = metrics.parent
        target = dest / run.relative_to(bench)
        target.mkdir(parents=True, exist_ok=True)
        for name in RUN_FILES:
            if (run / name).exists():
                shutil.copy2(run / name, target / name)
    report = dest / "report.md"

    def keep_or_unlink(match: re.Match[str]) -> str:
        image, text, target = match.groups()
        if target.startswith(("http://", "https://", "#")) or (dest / target.split("#")[0]).exists():
            return match.group(0)
        return "" if image else text

    text = _LINK.sub(keep_or_unlink, report.read_text())
    atomic_write_text(report, text)
    return report
