"""What every agent of the bench offers the runner: train one episode, evaluate one, save, load."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import gymnasium as gym
import numpy as np

__all__ = ["EpisodeResult", "Trainer"]


@dataclass
class EpisodeResult:
    """One episode as the runner records it.

    ``success`` is true when the ball was in the target zone at any step (``info["is_success"]``);
    ``positions`` holds the ball's table-frame position after every step (``info["ball_position"]``).
    """

    ret: float
    success: bool
    steps: int
    positions: list[np.ndarray]
    stats: dict[str, float] = field(default_factory=dict)
    frames: list[np.ndarray] = field(default_factory=list)


class Trainer(Protocol):
    """An agent learning on one task; the runner owns episodes, metrics and checkpoints."""

    env: gym.Env
    """An env of the task (the runner reads its table layout for the visitation grid)."""

    def train_episode(self, seed: int) -> EpisodeResult:
        """Run one training episode from ``reset(seed=seed)`` and learn from it."""
        ...

    def evaluate(self, seed: int, render: bool = False) -> EpisodeResult:
        """One evaluation episode (no exploration bonus / deterministic policy); frames if ``render``."""
        ...

    def save(self, folder: Path) -> None: ...

    def load(self, folder: Path) -> None: ...

    def close(self) -> None: ...
