"""The planner's action units and the env's: one scaler, shared by the agent and the objective.

The planner samples action sequences in [-1, 1] per dimension, whatever the env's bounds; the env, the
replay buffer and the model's action normalizer work in the env's units.
"""

from __future__ import annotations

import torch
from gymnasium import spaces
from torch import Tensor

__all__ = ["ActionScaler"]


class ActionScaler:
    """Maps actions between [-1, 1] (the planner's units) and the env's finite Box bounds, both ways.

    Args:
        low, high: the env's action bounds ``[A]``.
    """

    def __init__(self, low: Tensor, high: Tensor) -> None:
        self.low, self.high = low, high

    @classmethod
    def from_space(cls, space: spaces.Box, device: torch.device) -> ActionScaler:
        """The scaler of a Box action space, its bounds as float32 tensors on ``device``."""
        low = torch.as_tensor(space.low, dtype=torch.float32, device=device)
        high = torch.as_tensor(space.high, dtype=torch.float32, device=device)
        return cls(low, high)

    def to_env(self, scaled: Tensor) -> Tensor:
        """Actions in [-1, 1] (any leading shape) in the env's units."""
        return self.low + (scaled + 1.0) * 0.5 * (self.high - self.low)

    def from_env(self, actions: Tensor) -> Tensor:
        """Env actions (any leading shape) in [-1, 1], the inverse of :meth:`to_env`."""
        return 2.0 * (actions - self.low) / (self.high - self.low) - 1.0
