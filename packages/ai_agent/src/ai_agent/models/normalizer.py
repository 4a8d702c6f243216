"""Running mean / variance normalizer over all data ever seen (parallel Welford), as in the original.

The std is max(sqrt(M2 / n), min_std) (min_std 0.01 for observations and actions, 0.1
for the reward); the identity while nothing has been seen; also tracks the observed min / max per
dimension, which bound imagined states.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike
from torch import Tensor

__all__ = ["RunningNormalizer"]


class RunningNormalizer:
    """Per-dimension running statistics of a stream of vectors.

    Args:
        size: the vector size.
        min_std: floor of the standard deviation.
        low, high: initial min / max (e.g. the observation space's bounds); default: none seen yet.
    """

    def __init__(self, size: int, min_std: float = 0.01, low: ArrayLike | None = None, high: ArrayLike | None = None):
        if not (isinstance(size, int) and size >= 1):
            raise ValueError(f"RunningNormalizer size must be a positive int, got {size!r}")
        if not min_std > 0:
            raise ValueError(f"min_std must be > 0, got {min_std!r}")
        self.size, self.min_std = size, float(min_std)
        self.count = 0
        self.mean = np.zeros(size)
        self.m2 = np.zeros(size)
        self.low = np.full(size, np.inf) if low is None else np.array(low, dtype=np.float64).reshape(size)
        self.high = np.full(size, -np.inf) if high is None else np.array(high, dtype=np.float64).reshape(size)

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

    def _stats(self, like: Tensor) -> tuple[Tensor, Tensor]:
        mean = self.mean if self.count else np.zeros(self.size)
        return (
            torch.as_tensor(mean, dtype=like.dtype, device=like.device),
            torch.as_tensor(self.std, dtype=like.dtype, device=like.device),
        )

    def normalize(self, x: Tensor) -> Tensor:
        mean, std = self._stats(x)
        return (x - mean) / std

    def denormalize(self, x: Tensor) -> Tensor:
        mean, std = self._stats(x)
        return x * std + mean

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
