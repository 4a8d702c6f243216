"""Would bfloat16 make the paper preset's E x E likelihood pass fast enough, and accurately enough?

    python benchmarks/bf16_likelihood.py

Times the pass's matrix products (5 members x 100,000 rows = 5 sampled trajectories x 1,000 candidates x
H = 20, through the 10 -> 64 -> 64 -> 8 dynamics MLP) in fp32 and bf16, alternating 3 times in one run
(best of each kept), and measures the bf16 error against fp32 on the same inputs in units of the model's
fixed predictive std, 0.001: the likelihoods the information gain is built from are Gaussians of that width.
"""

from __future__ import annotations

import argparse
import time

import torch

MEMBERS, ROWS = 5, 5 * 1000 * 20
LAYERS = [(10, 64), (64, 64), (64, 8)]
SIGMA = 1e-3


def make(dtype: torch.dtype, generator: torch.Generator) -> tuple[list[torch.Tensor], list[torch.Tensor], torch.Tensor]:
    weights = [torch.randn(MEMBERS, i, o, generator=generator).to(dtype) * 0.1 for i, o in LAYERS]
    biases = [torch.randn(MEMBERS, 1, o, generator=generator).to(dtype) * 0.1 for _, o in LAYERS]
    x = torch.randn(MEMBERS, ROWS, LAYERS[0][0], generator=generator).to(dtype)
    return weights, biases, x


def forward(weights: list[torch.Tensor], biases: list[torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    h = x
    for k, (w, b) in enumerate(zip(weights, biases, strict=True)):
        h = torch.baddbmm(b, h, w)
        if k < len(weights) - 1:
            torch.nn.functional.leaky_relu_(h)
    return h


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    times: dict[torch.dtype, list[float]] = {torch.float32: [], torch.bfloat16: []}
    for _ in range(3):
        for dtype in times:
            weights, biases, x = make(dtype, torch.Generator().manual_seed(0))
            forward(weights, biases, x)
            start = time.perf_counter()
            for _ in range(5):
                forward(weights, biases, x)
            times[dtype].append((time.perf_counter() - start) / 5)
    fp32, bf16 = min(times[torch.float32]), min(times[torch.bfloat16])
    flop = 2 * MEMBERS * ROWS * sum(i * o for i, o in LAYERS)
    print(f"fp32 {fp32 * 1e3:.1f} ms ({flop / fp32 / 1e9:.0f} GFLOP/s)")
    print(f"bf16 {bf16 * 1e3:.1f} ms ({flop / bf16 / 1e9:.0f} GFLOP/s), speed-up {fp32 / bf16:.2f}x")
    weights, biases, x = make(torch.float32, torch.Generator().manual_seed(0))
    reference = forward(weights, biases, x)
    low = forward([w.bfloat16() for w in weights], [b.bfloat16() for b in biases], x.bfloat16()).float()
    error = ((low - reference).abs() / SIGMA).flatten()[::97]  # a subsample: quantile() caps its input size
    print(
        f"bf16 error in units of sigma = {SIGMA}: median {error.median().item():.2f}, "
        f"99th percentile {error.quantile(0.99).item():.2f} (outputs' median magnitude "
        f"{reference.abs().median().item():.3f})"
    )


if __name__ == "__main__":
    main()
