"""Coverage and highest ball at equal episodes, per seed and mean ± std, for runs of several benches.

    python benchmarks/exploration_table.py --run "ai, nested MC=runs/nmc100/TiltedPushing-v0/ai" \\
        --run "ai, pairwise_kl=runs/pkl100/TiltedPushing-v0/ai" --at 50 100

Each ``--run LABEL=FOLDER`` names an agent's folder of a bench (holding ``seed<k>/metrics.csv``). Prints a
Markdown table: for each label, coverage (%) and highest ball y (m) after each ``--at`` episode count (mean ±
std over seeds, ddof = 1, then each seed's value), the first successful episode of each seed, and the mean
wall seconds per episode (machine-dependent).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from baselines.runner import read_metrics


def _mean_std(values: list[float], fmt: str) -> str:
    finite = [v for v in values if not math.isnan(v)]
    if not finite:
        return "—"
    if len(finite) == 1:
        return format(finite[0], fmt)
    return f"{format(np.mean(finite), fmt)} ± {format(np.std(finite, ddof=1), fmt.lstrip('+'))}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", action="append", required=True, metavar="LABEL=FOLDER")
    parser.add_argument("--at", type=int, nargs="+", default=[50, 100])
    args = parser.parse_args()
    header = ["agent", "seeds"]
    for m in args.at:
        header += [f"coverage at {m} (%)", f"highest ball at {m} (m)"]
    header += ["first success per seed", "s / episode"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for item in args.run:
        if "=" not in item:
            parser.error(f"--run {item!r} must look like LABEL=FOLDER")
        label, folder = item.split("=", 1)
        seeds = sorted(Path(folder).glob("seed*/metrics.csv"), key=lambda p: int(p.parent.name[4:]))
        if not seeds:
            parser.error(f"{folder} holds no seed*/metrics.csv")
        runs = [(int(p.parent.name[4:]), read_metrics(p)) for p in seeds]
        cells = [label, ",".join(str(s) for s, _ in runs)]
        for m in args.at:
            cov = [100 * rows[m - 1]["coverage"] if len(rows) >= m else math.nan for _, rows in runs]
            top = [rows[m - 1]["max_height"] if len(rows) >= m else math.nan for _, rows in runs]
            cells += [
                f"{_mean_std(cov, '.1f')} ({' / '.join(f'{c:.1f}' for c in cov)})",
                f"{_mean_std(top, '+.3f')} ({' / '.join(f'{t:+.3f}' for t in top)})",
            ]
        firsts = []
        for _, rows in runs:
            hits = [int(r["episode"]) + 1 for r in rows if r["success"] > 0]
            firsts.append(str(hits[0]) if hits else f"never in {len(rows)}")
        cells.append(" / ".join(firsts))
        cells.append(_mean_std([rows[-1]["wall_s"] / len(rows) for _, rows in runs], ".1f"))
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
