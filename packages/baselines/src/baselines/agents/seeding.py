"""Seeded resets: reset number ``k`` of an env uses ``seed + k``, the reset convention of every bench agent."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

__all__ = ["SeededResets"]


class SeededResets(gym.Wrapper):
    """Reset ``k`` uses ``base_seed + k``, so that SAC's training episodes reset as the MPC agents' do.

    A seed the caller passes is honoured as Gymnasium defines a reset seed: that reset uses it, and the
    sequence goes on from it (``reset(seed=s)`` makes ``base_seed = s`` and counts the resets from 0 again).
    SB3 passes the model's seed at its first reset and none after it, which is the sequence the wrapper was
    built with; a caller that resumes the sequence (a checkpoint's ``resets``) must reset without a seed.
    """

    def __init__(self, env: gym.Env, seed: int) -> None:
        super().__init__(env)
        self.base_seed, self.resets = int(seed), 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            self.base_seed, self.resets = int(seed), 0
        used = self.base_seed + self.resets
        self.resets += 1
        return self.env.reset(seed=used, options=options)
