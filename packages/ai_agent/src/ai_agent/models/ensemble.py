"""Ensemble layers with the member axis first: ``[E, batch, features]``, one batched matmul per layer.

As in the original (docs/agent.md) and mbrl-lib: every member has its own weights, drawn
independently with PyTorch's ``nn.Linear`` default initialization; there is no Python loop over members.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import pairwise

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["EnsembleLinear", "EnsembleMLP"]


class EnsembleLinear(nn.Module):
    """``E`` independent affine maps applied in one ``torch.baddbmm``.

    Args:
        members: ensemble size E.
        in_features, out_features: layer sizes.

    Shapes: input ``[E, B, in]`` (or ``[1, B, in]``, broadcast to every member) -> ``[E, B, out]``.
    """

    def __init__(self, members: int, in_features: int, out_features: int) -> None:
        super().__init__()
        for name, value in (("members", members), ("in_features", in_features), ("out_features", out_features)):
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"EnsembleLinear {name} must be a positive int, got {value!r}")
        self.members, self.in_features, self.out_features = members, in_features, out_features
        self.weight = nn.Parameter(torch.empty(members, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(members, 1, out_features))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        # nn.Linear's default: U(+-1/sqrt(in)) for weights and biases, independently per member.
        bound = 1.0 / math.sqrt(self.in_features)
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: Tensor) -> Tensor:
        if x.dim() != 3 or x.shape[-1] != self.in_features or x.shape[0] not in (1, self.members):
            raise ValueError(
                f"EnsembleLinear expects [E={self.members} or 1, batch, {self.in_features}], got {tuple(x.shape)}"
            )
        if x.shape[0] == 1 and self.members > 1:
            x = x.expand(self.members, -1, -1)
        return torch.baddbmm(self.bias, x, self.weight)

    def extra_repr(self) -> str:
        return f"members={self.members}, in_features={self.in_features}, out_features={self.out_features}"


class EnsembleMLP(nn.Module):
    """An ensemble of Gaussian MLPs: hidden ensemble layers with an activation, a mean head and a std.

    The standard deviation is either fixed (``fixed_std``, the original's 0.001 in normalized units) or
    learned by a head on the last hidden layer, soft-bounded to ``[min_std, max_std]``:
    ``min + (max - min) * sigmoid(h)`` (the original's bounded variant).

    Args:
        members: ensemble size E.
        in_features, out_features: input and output sizes.
        hidden: widths of the hidden layers, e.g. ``(64, 64)``.
        activation: a function name in ``torch.nn.functional`` (the original used ``leaky_relu``).
        fixed_std: the constant std; ``None`` learns it.
        min_std, max_std: bounds of the learned std.

    ``forward(x)`` takes ``[E or 1, B, in]`` and returns ``(mean, std)``, each ``[E, B, out]``.
    """

    def __init__(
        self,
        members: int,
        in_features: int,
        out_features: int,
        hidden: Sequence[int] = (64, 64),
        activation: str = "leaky_relu",
        fixed_std: float | None = 1e-3,
        min_std: float = 1e-3,
        max_std: float = 1.0,
    ) -> None:
        super().__init__()
        if not hasattr(F, activation):
            raise ValueError(f"activation {activation!r} is not a function of torch.nn.functional")
        if fixed_std is not None and not fixed_std > 0:
            raise ValueError(f"fixed_std must be > 0 or None (learned), got {fixed_std!r}")
        if fixed_std is None and not 0 < min_std < max_std:
            raise ValueError(f"learned std needs 0 < min_std < max_std, got {min_std!r}, {max_std!r}")
        sizes = [in_features, *hidden]
        self.hidden = nn.ModuleList(EnsembleLinear(members, a, b) for a, b in pairwise(sizes))
        self.mean_head = EnsembleLinear(members, sizes[-1], out_features)
        self.std_head = None if fixed_std is not None else EnsembleLinear(members, sizes[-1], out_features)
        self.activation = getattr(F, activation)
        inplace = getattr(F, activation + "_", None)
        self._activation_ = inplace if inplace is not None else self.activation
        self.members, self.out_features = members, out_features
        self.fixed_std, self.min_std, self.max_std = fixed_std, min_std, max_std

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        h = x
        for layer in self.hidden:
            # In place: a fresh activation tensor per layer costs more than the activation itself.
            h = self._activation_(layer(h))
        mean = self.mean_head(h)
        if self.std_head is None:
            assert self.fixed_std is not None
            std = torch.full_like(mean, self.fixed_std)
        else:
            std = self.min_std + (self.max_std - self.min_std) * torch.sigmoid(self.std_head(h))
        return mean, std
