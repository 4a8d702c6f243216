"""The report's statistics over seeds and episodes, and the table cells that state them."""

from __future__ import annotations

import itertools
import math

import numpy as np

# Two-sided 97.5 % quantiles of Student's t for 1..30 degrees of freedom (the normal's 1.96 beyond).
# fmt: off
_T975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
    2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)
# fmt: on


def confidence_interval(values: list[float]) -> tuple[float, float]:
    """The 95 % Student-t interval of the mean over seeds (NaN for fewer than 2 values)."""
    n = len(values)
    if n < 2:
        return math.nan, math.nan
    t = _T975[n - 2] if n - 1 <= len(_T975) else 1.96
    mean, half = float(np.mean(values)), t * float(np.std(values, ddof=1)) / math.sqrt(n)
    return mean - half, mean + half


def stat_cell(values: list[float], fmt: str, scale: float = 1.0) -> str:
    """Mean ± std over seeds (ddof = 1), and the 95 % interval of the mean from 3 seeds on."""
    finite = [v * scale for v in values if not math.isnan(v)]
    if not finite:
        return "—"
    text = format(np.mean(finite), fmt)
    if len(finite) > 1:
        text += " ± " + format(np.std(finite, ddof=1), fmt)
    if len(finite) >= 3:
        lo, hi = confidence_interval(finite)
        text += f" [{lo:{fmt}}, {hi:{fmt}}]"
    return text


def per_seed_cell(values: list[float], fmt: str) -> str:
    """The mean over seeds, then each seed's value: for a return whose spread over 2-3 seeds (one seed that
    reaches the target, two that do not) makes a t interval say nothing ([-5.5, 8.8] for returns in 0-10)."""
    finite = [v for v in values if not math.isnan(v)]
    if not finite:
        return "—"
    text = format(np.mean(finite), fmt)
    if len(values) > 1:
        text += " (" + " / ".join("—" if math.isnan(v) else format(v, fmt) for v in values) + ")"
    return text


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson's score interval of a binomial rate (95 % for z = 1.96): within [0, 1] even at 0 or n successes,
    where the Student-t interval of a mean over 2-3 seeds can go below 0 (NaN for no trials)."""
    if trials <= 0:
        return math.nan, math.nan
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return max(0.0, centre - half), min(1.0, centre + half)


def pooled_rate_cell(counts: list[tuple[int, int]]) -> str:
    """A success rate pooled over the seeds' episodes (successes, episodes per seed) with its Wilson interval,
    then each seed's rate."""
    k, n = sum(c[0] for c in counts), sum(c[1] for c in counts)
    if n == 0:
        return "—"
    text = f"{k / n:.2f}"
    if len(counts) > 1:
        lo, hi = wilson_interval(k, n)
        text += f" [{lo:.2f}, {hi:.2f}] (" + " / ".join(f"{a / b:.2f}" if b else "—" for a, b in counts) + ")"
    return text


def binned_fractions(
    flags: list[tuple[np.ndarray, np.ndarray]], episodes: int, bin_episodes: int
) -> tuple[list[float], list[float]]:
    """Per bin of ``bin_episodes`` over the first ``episodes`` episodes (the last bin may be shorter): its centre
    and the fraction of the seeds' episodes in it whose flag is set; ``flags`` holds each seed's (episode
    indices, flags). Cut at the episodes every seed has, as the other curves are, so that every point is over
    all the seeds the legend counts."""
    edges = np.append(np.arange(0, episodes, bin_episodes), episodes)
    centres, fractions = [], []
    for lo, hi in itertools.pairwise(edges):
        hits = [flag[(index >= lo) & (index < hi)] for index, flag in flags]
        n = sum(len(h) for h in hits)
        if n:
            centres.append(0.5 * (lo + hi))
            fractions.append(sum(int(h.sum()) for h in hits) / n)
    return centres, fractions
