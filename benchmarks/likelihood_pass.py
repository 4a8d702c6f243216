"""The paper estimator's E x E likelihood pass: achieved GFLOP/s against the machine's measured matmul peak,
and torch.compile on it.

    python benchmarks/likelihood_pass.py [--threads 2] [--candidates 1000] [--compile]

Shapes are the paper preset's on TiltedPushing-v0 with rotation off: E = 5 members, horizon 20, an 8-D state
and 2-D action (dynamics MLP 10 -> 64 -> 64 -> 8, reward MLP 10 -> 32 -> 1), and ``--candidates`` candidates
(iteration 0 of the paper's CEM scores 500 samples + 500 cached-plan proposals, later iterations 500). The
pass scores E * N * H transitions under every member: FLOPs = 2 * E * (E * N * H) * (MACs of both MLPs).

It prints, in one run:
- the pass's time and achieved GFLOP/s (matmul FLOPs only; activations, exp and the clamp not counted);
- the peak of the same matmuls alone (``baddbmm`` of the chunk shapes the pass uses, with nothing between
  them), and of one large square matmul: the limits the pass is judged against;
- with ``--compile``: the same pass under ``torch.compile`` (inductor's CPU backend), its time, and the
  largest difference from the eager result.
The last line is one JSON object with the figures.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable

import torch

from ai_agent.config import ModelConfig
from ai_agent.models.dynamics import EnsembleDynamics
from ai_agent.objectives.free_energy import trajectory_log_likelihoods


def timed(fn: Callable[[], object], repeats: int) -> float:
    """Median seconds of ``fn`` over ``repeats`` calls after two warm-up calls."""
    fn()
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    times.sort()
    return times[len(times) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--candidates", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--compile", action="store_true", help="also time the pass under torch.compile")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    members, horizon, obs, act = 5, 20, 8, 2
    dynamics = EnsembleDynamics(obs, act, ModelConfig(members=members)).eval()
    n = args.candidates
    actions = torch.randn(n, horizon, act).clamp(-2, 2)
    rollout = dynamics.imagine(torch.zeros(obs), actions, torch.Generator().manual_seed(1))

    def eager() -> torch.Tensor:
        with torch.no_grad():
            return trajectory_log_likelihoods(dynamics, rollout, actions, -1000.0, True)

    seconds = timed(eager, args.repeats)
    rows = members * n * horizon
    dims = [(obs + act, 64), (64, 64), (64, obs)], [(obs + act, 32), (32, 1)]
    macs_per_row = sum(i * o for layers in dims for i, o in layers)
    flop = 2.0 * members * rows * macs_per_row
    result: dict[str, float] = {
        "candidates": n,
        "pass_ms": round(seconds * 1000, 2),
        "pass_gflop": round(flop / 1e9, 3),
        "pass_gflops_per_s": round(flop / seconds / 1e9, 2),
    }
    print(
        f"E x E pass, {n} candidates: {seconds * 1000:.1f} ms for {flop / 1e9:.2f} GFLOP "
        f"= {flop / seconds / 1e9:.1f} GFLOP/s ({args.threads} threads)"
    )

    # The same matmuls alone: chunks of 2,048 rows through every member, layer by layer.
    chunk = 2048
    inputs = {i: torch.randn(members, chunk, i) for layers in dims for i, _ in layers}
    weights = [(torch.randn(members, i, o), torch.randn(members, 1, o)) for layers in dims for i, o in layers]

    def matmuls() -> None:
        for w, b in weights:
            torch.baddbmm(b, inputs[w.shape[1]], w)

    chunk_flop = 2.0 * members * chunk * macs_per_row
    mm_seconds = timed(matmuls, 50)
    peak_shapes = chunk_flop / mm_seconds / 1e9
    big = torch.randn(2048, 2048)
    square = timed(lambda: big @ big, 9)
    peak_square = 2.0 * 2048**3 / square / 1e9
    result.update(matmul_same_shapes_gflops=round(peak_shapes, 2), matmul_2048_gflops=round(peak_square, 2))
    print(f"peak of the same matmul shapes alone: {peak_shapes:.1f} GFLOP/s; 2048 x 2048 matmul: {peak_square:.1f}")
    print(
        f"the pass reaches {100 * result['pass_gflops_per_s'] / peak_shapes:.0f} % of its shapes' matmul peak "
        f"and {100 * result['pass_gflops_per_s'] / peak_square:.0f} % of the square matmul's"
    )
    # A paper planning step: iteration 0 scores 1,000 candidates, iterations 1-11 score 500 each.
    step_flop = flop / n * (1000 + 11 * 500)
    result["paper_step_gflop"] = round(step_flop / 1e9, 2)
    result["paper_hz_bound_at_shape_peak"] = round(peak_shapes * 1e9 / step_flop, 2)
    print(
        f"a paper planning step is {step_flop / 1e9:.1f} GFLOP in the E x E pass alone: at most "
        f"{result['paper_hz_bound_at_shape_peak']:.2f} Hz at the measured peak of its shapes"
    )

    if args.compile:
        compiled_fn = torch.compile(trajectory_log_likelihoods, dynamic=False)

        def compiled() -> torch.Tensor:
            with torch.no_grad():
                return compiled_fn(dynamics, rollout, actions, -1000.0, True)

        start = time.perf_counter()
        compiled()
        compile_s = time.perf_counter() - start
        c_seconds = timed(compiled, args.repeats)
        diff = float((compiled() - eager()).abs().max())
        result.update(
            compiled_ms=round(c_seconds * 1000, 2),
            compile_s=round(compile_s, 1),
            compiled_max_abs_diff=diff,
            compiled_speedup=round(seconds / c_seconds, 3),
        )
        print(
            f"torch.compile: {c_seconds * 1000:.1f} ms ({seconds / c_seconds:.2f}x eager), "
            f"first call {compile_s:.0f} s, largest difference {diff:.3g} nats"
        )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
