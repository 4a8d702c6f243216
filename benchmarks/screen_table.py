"""Where the ball went in the first N episodes of MPC runs, per seed: the table that compares agent variants.

    python benchmarks/screen_table.py --run "ai, today=results/long/TiltedPushing-v0/ai" \\
        --run "ai, variant=results/screen/VARIANT/TiltedPushing-v0/ai" --episodes 300 \\
        --git results/long/TiltedPushing-v0/ai/seed0=61eca54

Each ``--run LABEL=FOLDER`` names an agent's folder of a bench (``seed<k>/metrics.csv``). The ball's path
of every training episode comes from the seed's replay buffer: its ``checkpoint/agent.pt`` or, with
``--git SEED_FOLDER=COMMIT``, that file as the commit holds it (a finished run keeps no buffer in the tree;
the buffer never drops an episode, so any later checkpoint holds the first N). Prints one Markdown row per
seed: the first success and successes in the first N episodes, coverage at N / 3, 2N / 3 and N, the
highest ball over the N episodes and the median of each episode's highest ball over the last third, the
ball steps high in the centre (y > 0.1 m and |x| <= 0.04 m: where the target is approached from below),
the cells of the table's upper half (y > 0) first visited in each third, and wall seconds per episode.
"""

from __future__ import annotations

import argparse
import io
import math
import subprocess
from pathlib import Path

import numpy as np

from baselines.runner import read_metrics

HALF_EXTENTS = (0.23, 0.265)
"""Accessible half-extents of the tilted table (m): observation rows 0 and 1 are the ball's x and y over them."""
GRID = 50
"""Cells per side of the visitation grid (the bench's)."""


def ball_paths(agent_file: bytes | Path, episodes: int) -> list[np.ndarray]:
    """The ball's table-frame positions ``[T, 2]`` (m) after every step of the first ``episodes`` training
    episodes, from an agent file's replay buffer."""
    import torch

    source = io.BytesIO(agent_file) if isinstance(agent_file, bytes) else agent_file
    state = torch.load(source, map_location="cpu", weights_only=False)
    buffer = state["buffer"]
    lengths = buffer["lengths"].tolist()
    if len(lengths) < episodes:
        raise ValueError(f"the agent file holds {len(lengths)} episodes, fewer than the {episodes} asked for")
    observations = buffer["observations"].numpy()
    paths, start = [], 0
    for t in lengths[:episodes]:
        obs = observations[start : start + t + 1]
        paths.append(obs[1:, :2] * np.asarray(HALF_EXTENTS))  # the positions after each step, as the grid
        start += t + 1
    return paths


def _cells(points: np.ndarray) -> set[tuple[int, int]]:
    hx, hy = HALF_EXTENTS
    col = np.clip(((points[:, 0] + hx) / (2 * hx) * GRID).astype(int), 0, GRID - 1)
    row = np.clip(((points[:, 1] + hy) / (2 * hy) * GRID).astype(int), 0, GRID - 1)
    return set(zip(row.tolist(), col.tolist(), strict=True))


def seed_row(folder: Path, episodes: int, agent_file: bytes | Path) -> dict[str, str]:
    rows = read_metrics(folder / "metrics.csv")
    if len(rows) < episodes:
        raise ValueError(f"{folder} has {len(rows)} episodes, fewer than {episodes}")
    rows = rows[:episodes]
    paths = ball_paths(agent_file, episodes)
    thirds = [round(episodes * k / 3) for k in (1, 2, 3)]
    successes = [r["episode"] for r in rows if r["success"] == 1]
    highest = [float(p[:, 1].max()) for p in paths]
    centre = sum(int(np.sum((p[:, 1] > 0.1) & (np.abs(p[:, 0]) <= 0.04))) for p in paths)
    seen: set[tuple[int, int]] = set()
    new_top = []
    for lo, hi in zip([0, *thirds[:-1]], thirds, strict=True):
        block = set().union(*(_cells(p) for p in paths[lo:hi])) - seen
        new_top.append(sum(1 for r, _ in block if r >= GRID // 2))
        seen |= block
    evals = [r for r in rows if not math.isnan(r["eval_success"])]
    return {
        "first success": str(int(successes[0]) + 1) if successes else f"never in {episodes}",  # counted from 1
        "successes": str(len(successes)),
        "eval successes": f"{sum(r['eval_success'] > 0 for r in evals)} of {len(evals)}",
        **{f"coverage at {n} (%)": f"{100 * rows[n - 1]['coverage']:.1f}" for n in thirds},
        "highest ball (m)": f"{max(highest):+.3f}",
        f"median episode highest, {thirds[1] + 1}-{episodes} (m)": f"{np.median(highest[thirds[1] :]):+.3f}",
        "ball steps y > 0.1, abs(x) <= 0.04": str(centre),
        "new top-half cells per third": " / ".join(map(str, new_top)),
        "s / episode": f"{rows[-1]['wall_s'] / episodes:.1f}",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", action="append", required=True, metavar="LABEL=FOLDER")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--git", action="append", default=[], metavar="SEED_FOLDER=COMMIT")
    parser.add_argument("--seeds", type=int, default=None, help="only seeds 0 .. N-1 of each run (default: all)")
    args = parser.parse_args()
    from_git = {}
    for item in args.git:
        folder, _, commit = item.partition("=")
        from_git[Path(folder).resolve()] = commit
    table: list[tuple[str, str, dict[str, str]]] = []
    for item in args.run:
        label, _, folder = item.partition("=")
        if not folder:
            parser.error(f"--run must look like LABEL=FOLDER, got {item!r}")
        for seed_folder in sorted(Path(folder).glob("seed*")):
            if args.seeds is not None and int(seed_folder.name.removeprefix("seed")) >= args.seeds:
                continue
            if (
                not (seed_folder / "metrics.csv").exists()
                or len(read_metrics(seed_folder / "metrics.csv")) < args.episodes
            ):
                continue  # not that far yet (or not started)
            commit = from_git.get(seed_folder.resolve())
            if commit is not None:
                path = f"{seed_folder.as_posix()}/checkpoint/agent.pt"
                agent_file: bytes | Path = subprocess.run(
                    ["git", "show", f"{commit}:{path}"], capture_output=True, check=True
                ).stdout
            else:
                agent_file = seed_folder / "checkpoint" / "agent.pt"
            table.append((label, seed_folder.name, seed_row(seed_folder, args.episodes, agent_file)))
    if not table:
        parser.error(f"no seed of the runs has {args.episodes} episodes yet")
    header = ["agent", "seed", *table[0][2]]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for label, seed, row in table:
        print("| " + " | ".join([label, seed.removeprefix("seed"), *row.values()]) + " |")


if __name__ == "__main__":
    main()
