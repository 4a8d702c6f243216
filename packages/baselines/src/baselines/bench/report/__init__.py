"""``report.md`` of a bench folder: a table per task, curves, visitation maps and GIFs.

Everything is read back from the run folders (``<task>/<agent>/seed<k>/``), so a report can be rebuilt
at any time, also of a bench that is still running or was interrupted. ``write_report`` composes the
sections (``sections``), which draw on the runs as read back (``runs``), the statistics over seeds
(``statistics``), the tables (``tables``) and the figures (``figures``).
"""

from __future__ import annotations

from pathlib import Path

from ai_agent.files import atomic_write_text
from baselines.bench.report.runs import RunSummary, collect
from baselines.bench.report.sections import (
    curve_section,
    diagnostics_section,
    failures_section,
    gif_section,
    header_section,
    holes_section,
    identical_note,
    information_map_section,
    notes_section,
    segments_section,
    settings_section,
    task_tables,
    visits_section,
    wrap_prose,
)

__all__ = ["RunSummary", "collect", "write_report"]


def write_report(bench: Path, title: str = "", command: str = "", failures: dict[str, str] | None = None) -> Path:
    """Write ``bench/report.md`` and ``bench/figures/*.png``; returns the report's path.

    The report's sections, in order: the header (machine, commit, command) and how to read the tables,
    one table per task, the curves, what the MPC agents see, where the ball went, the GIFs, the settings
    and the failed runs; each is a function of ``sections``.
    """
    import matplotlib

    matplotlib.use("Agg")
    runs = collect(bench)
    figures = bench / "figures"
    figures.mkdir(exist_ok=True)
    lines = header_section(bench, title, command, runs)
    lines += notes_section(bench)
    lines += identical_note(runs)
    if not runs:
        lines.append("No run has written any metrics yet.")
    lines += task_tables(bench, runs)
    if runs:
        lines += curve_section(runs, figures)
        lines += diagnostics_section(runs, figures)
        lines += visits_section(runs, figures)
        lines += holes_section(runs, figures)
        lines += information_map_section(bench, runs)
        lines += gif_section(bench, runs)
        lines += settings_section(bench, runs)
        lines += segments_section(bench, runs)
    lines += failures_section(failures or {})
    path = bench / "report.md"
    atomic_write_text(path, wrap_prose("\n".join(lines)) + "\n")
    return path
