"""Cross-entropy method over action sequences in the [-1, 1]-scaled action space (docs/agent.md).

The ``paper`` settings reproduce the original: a fresh N(0, 1) start every step, 12 iterations of
500 clamped Gaussian samples, the 20 best refit with the biased std, no smoothing, the final elite
mean returned, plus iteration-0 proposals drawn around the cached plans of the nearest past states.
Improvements are switches of :class:`~ai_agent.config.PlannerConfig`: warm start from the shifted
previous plan, momentum, keeping elites and colored-noise sampling (iCEM, Pinneri et al. 2020).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from torch import Tensor

from ai_agent.config import PlannerConfig

__all__ = ["CACHE_DTYPES", "CrossEntropyPlanner", "PlanCache", "colored_noise"]

CACHE_DTYPES = ("float32", "uint8")
"""How the plan cache stores the plans' means and stds (``planner.cache_dtype``)."""

Objective = Callable[[Tensor], Tensor]
"""Maps candidates ``[N, H, A]`` in [-1, 1] to values ``[N]`` (higher is better)."""


def colored_noise(
    beta: float, shape: tuple[int, int, int], generator: torch.Generator | None, device: torch.device
) -> Tensor:
    """Gaussian noise ``[N, H, A]`` with power spectrum ~ 1/f^beta along H, unit variance per entry."""
    n, horizon, actions = shape
    if beta == 0.0 or horizon < 2:
        return torch.randn(shape, generator=generator, device=device)
    freqs = torch.fft.rfftfreq(horizon, device=device)
    freqs[0] = freqs[1]
    scale = freqs ** (-beta / 2.0)
    spectrum = torch.randn(n, actions, freqs.numel(), 2, generator=generator, device=device)
    spectrum = torch.view_as_complex(spectrum) * scale
    noise: Tensor = torch.fft.irfft(spectrum, n=horizon, dim=-1)  # [N, A, H]
    noise = noise / noise.std(dim=(0, 2), keepdim=True).clamp_min(1e-8)
    return noise.transpose(1, 2).contiguous()


class PlanCache:
    """A ring buffer of (state, plan mean, plan std) from past planning steps, queried by exact L2 kNN.

    The agent stores *raw* observations and sets ``normalize`` to its current normalizer, applied to the
    stored states and the query alike at every query: the normalizer's statistics change after every
    episode, so states normalized when they were stored would be compared in units that no longer hold.

    ``dtype="uint8"`` keeps each plan's mean and std in 8 bits (steps of 2/255 over [-1, 1] and 1/255 over
    [0, 1]) instead of 32: a quarter of the memory and of a checkpoint's size (the cache is most of an agent's
    checkpoint after a few hundred episodes), at the price of proposals drawn around the rounded plans. The
    rounded values are what the planner uses, in memory as on disk, so a resumed run is exact either way.
    """

    def __init__(
        self,
        capacity: int,
        state_size: int,
        horizon: int,
        action_size: int,
        device: torch.device,
        dtype: str = "float32",
    ) -> None:
        if dtype not in CACHE_DTYPES:
            raise ValueError(f"planner.cache_dtype must be one of {', '.join(CACHE_DTYPES)}, got {dtype!r}")
        self.capacity, self.dtype = capacity, dtype
        self.normalize: Callable[[Tensor], Tensor] | None = None
        """Maps stored states and the query to the units distances are measured in (None: as stored)."""
        storage = torch.float32 if dtype == "float32" else torch.uint8
        self.states = torch.zeros(capacity, state_size, device=device)
        self.means = torch.zeros(capacity, horizon, action_size, device=device, dtype=storage)
        self.stds = torch.zeros(capacity, horizon, action_size, device=device, dtype=storage)
        self.size = 0
        self._next = 0

    def _encode(self, mean: Tensor, std: Tensor) -> tuple[Tensor, Tensor]:
        if self.dtype == "float32":
            return mean, std
        q_mean = ((mean.clamp(-1.0, 1.0) + 1.0) * 127.5).round().to(torch.uint8)
        return q_mean, (std.clamp(0.0, 1.0) * 255.0).round().to(torch.uint8)

    def _decode(self, mean: Tensor, std: Tensor) -> tuple[Tensor, Tensor]:
        return PlanCache._decoded(self.dtype, mean, std)

    def add(self, state: Tensor, mean: Tensor, std: Tensor) -> None:
        k = self._next
        self.states[k] = state
        self.means[k], self.stds[k] = self._encode(mean, std)
        self._next = (k + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def nearest(self, state: Tensor, k: int) -> tuple[Tensor, Tensor]:
        stored, query = self.states[: self.size], state.view(1, -1)
        if self.normalize is not None:
            stored, query = self.normalize(stored), self.normalize(query)
        distances = torch.cdist(query, stored).view(-1)
        index = torch.topk(distances, min(k, self.size), largest=False).indices
        return self._decode(self.means[index], self.stds[index])

    def state_dict(self) -> dict[str, Any]:
        return {
            "states": self.states[: self.size].clone(),
            "means": self.means[: self.size].clone(),
            "stds": self.stds[: self.size].clone(),
            "next": self._next,
            "dtype": self.dtype,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore ``state_dict``'s cache; one of the other dtype is converted (to 8 bits: rounded)."""
        states, means, stds = state["states"], state["means"], state["stds"]
        if state["dtype"] != self.dtype:
            means, stds = self._encode(*PlanCache._decoded(state["dtype"], means, stds))
        n = states.shape[0]
        self.states[:n], self.means[:n], self.stds[:n] = states, means, stds
        self.size, self._next = n, int(state["next"])

    @staticmethod
    def _decoded(dtype: str, mean: Tensor, std: Tensor) -> tuple[Tensor, Tensor]:
        if dtype == "float32":
            return mean, std
        return mean.float() / 127.5 - 1.0, std.float() / 255.0


class CrossEntropyPlanner:
    """CEM that returns an H x A plan; the agent executes its first action (MPC).

    Args:
        config: the planner's settings.
        state_size, action_size: for the plan cache and the plan shape.
        device: where samples live.
    """

    def __init__(self, config: PlannerConfig, state_size: int, action_size: int, device: torch.device) -> None:
        c = config
        c.validate()  # a config changed after it was made (its fields are checked at construction)
        self.config, self.action_size, self.device = c, action_size, device
        self.cache = (
            PlanCache(c.cache_size, state_size, c.horizon, action_size, device, c.cache_dtype)
            if c.proposals > 0
            else None
        )
        self._previous: Tensor | None = None
        self.last_std: Tensor | None = None
        """The std ``[H, A]`` of the final sampling distribution of the last ``plan`` (its mean is the plan)."""

    def sample_first_action(self, mean: Tensor, generator: torch.Generator) -> Tensor:
        """``planner.action_selection="sample"``: a draw around the last plan's first action ``mean`` from the
        final CEM Gaussian, its std floored at ``min_action_std``, clipped to [-1, 1]."""
        assert self.last_std is not None, "sample_first_action needs a plan first"
        std = self.last_std[0].clamp_min(self.config.min_action_std)
        noise = torch.randn(mean.shape, generator=generator, device=self.device)
        return (mean + std * noise).clamp(-1.0, 1.0)

    def reset(self) -> None:
        """Forget the previous plan (call at episode start)."""
        self._previous = None

    def plan(
        self,
        objective: Objective,
        state: Tensor,
        generator: torch.Generator | None = None,
        remember: bool = True,
        cache_key: Tensor | None = None,
        extra: Tensor | None = None,
    ) -> tuple[Tensor, dict[str, float]]:
        """Optimize an action sequence ``[H, A]`` for ``objective`` from ``state``.

        ``cache_key`` is what the plan cache stores and looks up for this step (default: ``state``; the agent
        passes the raw observation, see :class:`PlanCache`); ``remember=False`` leaves the cache unchanged.
        ``extra``: more iteration-0 candidates ``[M, H, A]`` in [-1, 1] (the agent's evaluation replays).
        """
        key = state if cache_key is None else cache_key
        c, shape = self.config, (self.config.horizon, self.action_size)
        mean = torch.zeros(shape, device=self.device)
        if c.warm_start and self._previous is not None:
            mean = torch.cat((self._previous[1:], torch.zeros(1, self.action_size, device=self.device)))
        std = torch.full(shape, c.init_std, device=self.device)
        kept: Tensor | None = None
        best_value = -torch.inf
        for it in range(c.iterations):
            population = max(2 * c.elites, round(c.candidates / c.population_decay**it))
            noise = colored_noise(c.noise_beta, (population, *shape), generator, self.device)
            samples = [mean + std * noise]
            if it == 0 and self.cache is not None and self.cache.size > 0:
                samples.append(self._proposals(key, generator))
            if it == 0 and extra is not None:
                samples.append(extra)
            if kept is not None:
                samples.append(kept)
            candidates = torch.cat(samples).clamp(-1.0, 1.0)
            values = objective(candidates)
            values = torch.nan_to_num(values, nan=-torch.inf)
            top = torch.topk(values, c.elites).indices
            elites = candidates[top]
            best_value = max(best_value, float(values[top[0]]))
            new_mean, new_std = elites.mean(dim=0), elites.std(dim=0, unbiased=False)
            mean = c.momentum * mean + (1.0 - c.momentum) * new_mean
            std = (c.momentum * std + (1.0 - c.momentum) * new_std).clamp_min(c.min_std)
            if c.keep_elites > 0:
                kept = elites[: max(1, round(c.keep_elites * c.elites))]
        plan = mean.clamp(-1.0, 1.0)
        self._previous, self.last_std = plan, std
        if remember and self.cache is not None:
            self.cache.add(key, plan, std)
        finite = values[torch.isfinite(values)]
        # The spread of the last iteration's values: near 0, CEM has nothing left to tell candidates apart.
        spread = float(finite.std()) if finite.numel() > 1 else float("nan")
        return plan, {"best_value": best_value, "elite_std": float(std.mean()), "value_spread": spread}

    def _proposals(self, state: Tensor, generator: torch.Generator | None) -> Tensor:
        assert self.cache is not None
        c = self.config
        means, stds = self.cache.nearest(state, c.proposal_neighbors)
        repeat = -(-c.proposals // means.shape[0])
        means = means.repeat(repeat, 1, 1)[: c.proposals]
        stds = stds.repeat(repeat, 1, 1)[: c.proposals]
        return means + stds * torch.randn(means.shape, generator=generator, device=self.device)
