"""Closed-form information gain from the ensemble's Gaussian predictions at shared imagined states.

The nested-Monte-Carlo estimators (:mod:`ai_agent.objectives.nested_monte_carlo`) score every member's sampled
trajectory under every other member: E x E forward passes per candidate step. When all members predict
from the *same* state, their predictions are Gaussians ``p_i = N(mu_i, diag(sigma_i^2))`` over the next
state (and reward), and the information that one observation ``y`` carries about the member,
``I(y; theta) = H(sum_i p_i / E) - sum_i H(p_i) / E``, is the entropy of a Gaussian mixture minus that of its
components. It has no closed form, but tight bounds and proxies need only the E predictions, i.e. the
rollout itself.

Every function takes ``mean`` and ``std`` shaped ``[E, ..., D]`` (member first, the dimensions of one
observation last) and returns ``[...]``: the value for one step. The caller sums over the horizon.

- :func:`pairwise_information` with ``distance="kl"`` is Kolchinsky & Tracey's (2017) upper bound and with
  ``distance="bhattacharyya"`` their lower bound:
  ``I_D = -(1/E) sum_i log (1/E) sum_j exp(-D(p_i, p_j))``. Both are 0 for identical members and log E for
  members far apart, where they are exact.
  ``leave_one_out=True`` drops ``j = i`` from the inner sum (mean over the E - 1 others): the closed-form
  counterpart of the paper's leave-one-out nested-MC estimator, whose expected log-likelihood gap
  ``log p_i(y) - log p_j(y)`` under ``y ~ p_i`` *is* ``KL(p_i || p_j)``. Unbounded, like the paper's, unless
  the per-dimension distance is capped (``cap``, the counterpart of the paper's log-likelihood floor).
- :func:`jensen_renyi_divergence` is MAX's (Shyam et al., 2019) utility: the quadratic-Renyi entropy of the
  mixture minus the mean of the members', in closed form for Gaussians; in ``[0, log E]``.
- :func:`disagreement` is the variance of the member means across the ensemble, summed over dimensions
  and divided by the mean predictive variance (Plan2Explore / CEE-US use the raw variance; dividing by
  sigma^2 makes it the mean pairwise KL for equal variances, so it is in nats like the others).
"""

from __future__ import annotations

import math
from typing import Literal

import torch
from torch import Tensor

from ai_agent.objectives.nested_monte_carlo import inner_log_weights

__all__ = [
    "capped_fraction",
    "disagreement",
    "jensen_renyi_divergence",
    "kl_cap",
    "pairwise_distances",
    "pairwise_information",
]

Distance = Literal["kl", "bhattacharyya"]


def _check(mean: Tensor, std: Tensor) -> int:
    if (
        mean.dim() < 2
        or std.dim() != mean.dim()
        or std.shape[0] not in (1, mean.shape[0])
        or std.shape[1:] != mean.shape[1:]
    ):
        raise ValueError(
            f"mean must be [E, ..., D] and std the same or [1, ..., D] (one std for every member); got "
            f"{tuple(mean.shape)} and {tuple(std.shape)}"
        )
    return mean.shape[0]


def pairwise_distances(
    mean: Tensor, std: Tensor, distance: Distance = "kl", cap: Tensor | float | None = None
) -> Tensor:
    """``D[i, j, ...]`` between the diagonal Gaussians of members i and j, summed over the last dimension.

    ``distance="kl"``: ``KL(p_i || p_j)``; ``"bhattacharyya"``: the Bhattacharyya distance (symmetric).
    ``std`` may be ``[1, ..., D]`` when every member has the same std (a fixed predictive std): then both
    distances are ``|mu_i - mu_j|^2 / (c sigma^2)`` (c = 2 or 8), symmetric, and only the E (E - 1) / 2
    pairs i < j are computed. ``cap`` (scalar or broadcastable to ``[..., D]``) caps each dimension's term
    before the sum.
    """
    return _member_matrix(*_pairs(mean, std, distance, cap), mean.shape[0]).movedim((-2, -1), (0, 1))


def _pairs(
    mean: Tensor,
    std: Tensor,
    distance: Distance,
    cap: Tensor | float | None,
    weights: Tensor | None = None,
    record: list[Tensor] | None = None,
) -> tuple[Tensor, Tensor, Tensor, bool]:
    """The distances of the pairs ``(i[p], j[p])``: ``[P, ...]``, i, j, and whether D is symmetric.

    ``weights`` ``[D]`` multiply each dimension's (capped) term before the sum; ``record`` receives each
    dimension's unweighted mean over the pairs and the batch (``[D]``)."""
    per_dim, i, j, symmetric = _per_dimension(mean, std, distance)
    if isinstance(cap, float | int):
        per_dim = per_dim.clamp_max_(cap)
    elif cap is not None:
        per_dim = torch.minimum(per_dim, cap.to(per_dim.dtype))
    if record is not None:
        record.append(per_dim.mean(dim=tuple(range(per_dim.dim() - 1))))
    if weights is not None:
        per_dim = per_dim * weights.to(per_dim.dtype)
    return per_dim.sum(dim=-1), i, j, symmetric


def capped_fraction(mean: Tensor, std: Tensor, cap: Tensor | float, distance: Distance = "kl") -> float:
    """The fraction of per-dimension pair distances (i != j) at or above ``cap``: where the cap saturates."""
    per_dim = _per_dimension(mean, std, distance)[0]
    return float((per_dim >= torch.as_tensor(cap, dtype=per_dim.dtype, device=per_dim.device)).float().mean())


def _per_dimension(mean: Tensor, std: Tensor, distance: Distance) -> tuple[Tensor, Tensor, Tensor, bool]:
    """Per-dimension distances of the pairs ``(i[p], j[p])``: ``[P, ..., D]``, i, j, and whether symmetric."""
    members = _check(mean, std)
    if distance not in ("kl", "bhattacharyya"):
        raise ValueError(f"unknown distance {distance!r}; allowed: 'kl', 'bhattacharyya'")
    shared = std.shape[0] == 1 and members > 1
    symmetric = shared or distance == "bhattacharyya"
    i, j = (torch.triu_indices(members, members, 1) if symmetric else _ordered_pairs(members)).to(mean.device)
    # Member-first index_select and in-place arithmetic: these tensors are [pairs, N, H, D] in the planner.
    var = std * std
    if shared:
        # |mu_i - mu_j|^2 / (c sigma^2) = |m_i - m_j|^2 with m = mu / (sqrt(c) sigma): one scaling of the
        # E means instead of one of the E (E - 1) / 2 pair differences.
        scaled = mean / (std * math.sqrt(2.0 if distance == "kl" else 8.0))
        per_dim = (scaled.index_select(0, i) - scaled.index_select(0, j)).square_()
    else:
        diff2 = (mean.index_select(0, i) - mean.index_select(0, j)).square_()
        var_i, var_j = var.index_select(0, i), var.index_select(0, j)
        if distance == "kl":
            per_dim = 0.5 * (torch.log(var_j / var_i) + (var_i + diff2) / var_j - 1.0)
        else:
            avg = 0.5 * (var_i + var_j)
            per_dim = 0.125 * diff2 / avg + 0.5 * torch.log(avg / torch.sqrt(var_i * var_j))
    return per_dim, i, j, symmetric


def _member_matrix(pairs: Tensor, i: Tensor, j: Tensor, symmetric: bool, members: int) -> Tensor:
    """``[P, ...]`` pair values -> ``[..., E, E]`` (member axes last, so reductions over j are contiguous)."""
    values = pairs.movedim(0, -1)
    out = values.new_zeros(*values.shape[:-1], members, members)
    out[..., i, j] = values
    if symmetric:
        out[..., j, i] = values
    return out


def _ordered_pairs(members: int) -> Tensor:
    index = torch.arange(members)
    i, j = torch.meshgrid(index, index, indexing="ij")
    off = i != j
    return torch.stack((i[off], j[off]))


def pairwise_information(
    mean: Tensor,
    std: Tensor,
    distance: Distance = "kl",
    leave_one_out: bool = False,
    log_weights: Tensor | None = None,
    cap: Tensor | float | None = None,
    dimension_weights: Tensor | None = None,
    record: list[Tensor] | None = None,
) -> Tensor:
    """``-(1/E) sum_i log (1/E') sum_{j in M_i} exp(-D_ij + w_j - w_i)`` per step: ``[E, ..., D] -> [...]``.

    ``M_i`` is every member (E' = E) or, with ``leave_one_out``, the others (E' = E - 1). ``log_weights``
    ``[E]`` (the within-episode posterior log-weights) weight the inner mixtures as the nested-MC estimator
    does: ``-(1/E) sum_i log sum_{j in M_i} pi^(i)_j exp(-D_ij)`` with ``pi^(i)`` normalized over ``M_i``.
    ``dimension_weights`` ``[D]`` weigh each dimension's share of ``D_ij``; ``record`` (a list) receives each
    dimension's unweighted mean share over the pairs and the batch.
    """
    members = mean.shape[0]
    if leave_one_out and members < 2:
        raise ValueError("leave-one-out needs at least 2 ensemble members")
    pairs = _pairs(mean, std, distance, cap, dimension_weights, record)
    logits = _member_matrix(*pairs, members).neg_()  # [..., E(i), E(j)]
    if log_weights is not None:
        # + log pi^(i)_j + log E' (the log-mean-exp below divides by E').
        e_inner = members - 1 if leave_one_out else members
        weights = inner_log_weights(log_weights.to(logits.dtype), leave_one_out).nan_to_num(neginf=0.0)
        logits = logits + weights + math.log(e_inner)
    return -_log_mean_exp(logits, leave_one_out).mean(dim=-1)


def _log_mean_exp(logits: Tensor, leave_one_out: bool) -> Tensor:
    """``log (1/E') sum_j exp(logits[..., j])`` over the last axis; with ``leave_one_out`` the logits are
    ``[..., E, E]`` and row i leaves out j = i (E' = E - 1).

    Not torch.logsumexp: on the CPU, exp of arguments below about -88 (where float32 underflows, and every
    far-apart pair lands with sigma = 0.001) takes a slow path, 35x the normal cost. Arguments are shifted
    by the row maximum and floored at -80, which changes the sum by less than exp(-80) relative: nothing in
    float32.
    """
    size = logits.shape[-1]
    diagonal = torch.arange(size, device=logits.device)
    if leave_one_out:
        logits = logits.clone()
        logits[..., diagonal, diagonal] = -torch.inf
    top = logits.amax(dim=-1, keepdim=True)
    weights = (logits - top).clamp_min_(-80.0).exp_()
    if leave_one_out:
        weights[..., diagonal, diagonal] = 0.0
    norm = math.log(size - 1 if leave_one_out else size)
    return weights.sum(dim=-1).log_().add_(top[..., 0]).sub_(norm)


def jensen_renyi_divergence(mean: Tensor, std: Tensor) -> Tensor:
    """Quadratic-Renyi entropy of the uniform mixture minus the members' mean, per step: ``[...]``.

    For Gaussians ``int p_i p_j = N(mu_i; mu_j, S_i + S_j)`` and ``H_2(N(mu, S)) = (D/2) log 4 pi + (1/2) log|S|``.
    """
    members = _check(mean, std)
    if std.shape[0] == 1:
        # One std for all: the overlaps are exp(-|mu_i - mu_j|^2 / (4 sigma^2)) = exp(-2 D_B) up to a constant
        # that cancels with the members' own entropies.
        log_overlap = _member_matrix(*_pairs(mean, std, "bhattacharyya", None), members).mul_(-2.0)
        return -_log_mean_exp(log_overlap.flatten(-2), False)
    var = std * std
    var_ij = var.unsqueeze(1) + var.unsqueeze(0)  # [E, E, ..., D]
    diff2 = (mean.unsqueeze(1) - mean.unsqueeze(0)) ** 2
    # log N(mu_i; mu_j, S_i + S_j) without the common -(D/2) log 2 pi, which cancels below.
    log_overlap = -0.5 * (diff2 / var_ij + torch.log(var_ij)).sum(dim=-1)
    mixture = -(torch.logsumexp(log_overlap.flatten(0, 1), dim=0) - 2.0 * math.log(members))
    # H_2(p_i) = -log int p_i^2 = -log N(mu_i; mu_i, 2 S_i), the same convention.
    own = 0.5 * torch.log(2.0 * var).sum(dim=-1)
    return mixture - own.mean(dim=0)


def disagreement(mean: Tensor, std: Tensor) -> Tensor:
    """``sum_d Var_i(mu_i,d) / mean_i(sigma_i,d^2)`` per step (population variance over members): ``[...]``."""
    _check(mean, std)
    # Not Tensor.var(dim=0): on the CPU a reduction over the outer dimension through var is ~10x slower.
    centred = mean - mean.mean(dim=0, keepdim=True)
    return (centred.square_().mean(dim=0) / (std * std).mean(dim=0)).sum(dim=-1)


def kl_cap(std: Tensor | float, clamp: float) -> Tensor | float:
    """The per-dimension cap on a distance that matches a floor ``clamp`` on the log-likelihoods.

    The nested-MC estimator floors each dimension's log-density at ``clamp``, so a log-likelihood gap
    ``log p_i(y) - log p_j(y)`` under ``y ~ p_i`` is at most ``E[log p_i(y)] - clamp =
    -log sigma - log(2 pi) / 2 - 1/2 - clamp`` (1005.5 nats for sigma = 0.001 and clamp = -1000), and never
    below 0: where a (learned) sigma is so wide that its own mean log-density lies under the floor, both sides
    of the gap are floored and it is 0, as a distance must be.
    """
    if isinstance(std, float):
        return max(0.0, -math.log(std) - 0.5 * math.log(2.0 * math.pi) - 0.5 - clamp)
    return (-torch.log(std) - 0.5 * math.log(2.0 * math.pi) - 0.5 - clamp).clamp_min(0.0)
