"""Running mean / variance normalizer over all data ever seen (parallel Welford), as in the original.

The std is max(sqrt(M2 / n), min_std) (min_std 0.01 for observations and actions, 0.1
for the reward); the identity while nothing has been seen; also tracks the observed min / max per
dimension, which bound imagined states.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["RunningNormalizer"]


class RunningNormalizer:
    """Per-dimension running statistics of a stream of vectors: mean, std and the min / max seen.

    The dynamics model reads them (``mean``, ``std``; ``low`` / ``high`` bound imagined states) and keeps
    its own tensors of them on the device, so this class holds only the numpy statistics.

    Args:
        size: the vector size.
        min_std: floor of the standard deviation.
    """

    def __init__(self, size: int, min_std: float = 0.01) -> None:
        if not (isinstance(size, int) and size >= 1):
            raise ValueError(f"RunningNormalizer size must be a positive int, got {size!r}")
        if not min_std > 0:
            raise ValueError(f"min_std must be > 0, got {min_std!r}")
        self.size, self.min_std = size, float(min_std)
        self.count = 0
        self.mean = np.zeros(size)
        self.m2 = np.zeros(size)
        self.low = np.full(size, np.inf)
        """The smallest value seen per dimension (inf before any)."""
        self.high = np.full(size, -np.inf)
        """The largest value seen per dimension (-inf before any)."""

    def update(self, batch: ArrayLike) -> None:
        """Fold a batch ``[N, size]`` into the statistics (Chan et al.'s parallel update)."""
        x = np.asarray(batch, dtype=np.float64).reshape(-1, self.size)
        n = x.shape[0]
        if n == 0:
            return
        if not np.all(np.isfinite(x)):
            raise ValueError("RunningNormalizer.update got a non-finite value")
        mean_b = x.mean(axis=0)
        m2_b = ((x - mean_b) ** 2).sum(axis=0)
        total = self.count + n
        delta = mean_b - self.mean
        self.mean = self.mean + delta * (n / total)
        self.m2 = self.m2 + m2_b + delta**2 * (self.count * n / total)
        self.count = total
        self.low = np.minimum(self.low, x.min(axis=0))
        self.high = np.maximum(self.high, x.max(axis=0))

    @property
    def std(self) -> np.ndarray:
        if self.count == 0:
            return np.ones(self.size)
        return np.maximum(np.sqrt(self.m2 / self.count), self.min_std)

    def state_dict(self) -> dict[str, Any]:
        return {
            "count": self.count,
            "mean": self.mean.copy(),
            "m2": self.m2.copy(),
            "low": self.low.copy(),
            "high": self.high.copy(),
            "min_std": self.min_std,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.count = int(state["count"])
        for key in ("mean", "m2", "low", "high"):
            setattr(self, key, np.array(state[key], dtype=np.float64))
        self.min_std = float(state["min_std"])
