"""Does the agent learn? Pendulum-v1 with the ``fast`` preset, 15 episodes (PETS reaches about -300 there).

    python benchmarks/agent_pendulum.py [--episodes 15] [--preset fast] [--agent ai] [--out runs/pendulum]

One random episode, then planned episodes; an evaluation episode (intrinsic term off) before every 5th
training episode. Prints each episode, then the mean evaluation return over the last 3 evaluations.
The last line is one JSON object: {"last3_eval_mean": ..., "evaluations": [...], "wall_s": ...}.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import time
from pathlib import Path

import torch

from ai_agent import make_config
from ai_agent.loop import RunConfig, run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=15)
    parser.add_argument("--preset", default="fast")
    parser.add_argument("--agent", default="ai", choices=("ai", "non-intrinsic"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("runs/bench_pendulum"))
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    shutil.rmtree(args.out, ignore_errors=True)  # a fresh run, not a resume
    config = make_config(args.preset, args.overrides)
    config.seed = args.seed
    config.objective.intrinsic = args.agent == "ai"
    start = time.perf_counter()

    def progress(row: dict[str, float]) -> None:
        print(
            f"episode {int(row['episode']):3d}  return {row['return']:9.1f}  eval {row['eval_return']:9.1f}  "
            f"planning {row['planning_hz']:5.1f} Hz  fit {row['fit_s']:5.1f} s",
            flush=True,
        )

    rows = run(RunConfig("Pendulum-v1", args.episodes, args.out, seed=args.seed, eval_every=5), config, progress)
    evaluations = [r["eval_return"] for r in rows if not math.isnan(r["eval_return"])]
    last3 = sum(evaluations[-3:]) / len(evaluations[-3:])
    wall = time.perf_counter() - start
    print(f"mean evaluation return over the last 3 evaluations: {last3:.1f} (goal >= -300); {wall:.0f} s")
    print(
        json.dumps(
            {
                "last3_eval_mean": round(last3, 2),
                "evaluations": [round(e, 2) for e in evaluations],
                "wall_s": round(wall, 1),
            }
        )
    )


if __name__ == "__main__":
    main()
