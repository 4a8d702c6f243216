"""Information gain about the model parameters from a trajectory, by nested Monte Carlo (docs/agent.md).

Every estimator takes the matrix of trajectory log-likelihoods ``log_lik[j, i, n] = log p(tau_i | theta_j)``
for candidate ``n``: trajectory ``tau_i`` was sampled from member ``i`` and is scored by member ``j``.
The members' own samples are reused in the inner (marginal) estimator, so one rollout per member
suffices. Without ``log_weights`` the posterior over parameters is the ensemble, uniform over its members,
and the values are estimates of the mutual / Lautum information under it; the constants (log E,
log(E - 1)) are included, so identical members give 0 (the original omitted them: they do not change CEM
rankings).

``log_weights`` (the within-episode posterior's log-weights, any offset) weight the *inner* mixtures, with
weights normalized over each mixture's members; the outer average over the sampling member stays uniform.
The result is then the uniform-outer average of each member's log-ratio to the posterior-weighted mixture,
not the mutual information under the posterior (which would also weight the outer average and, once the
posterior has settled on one member, be near 0). It differs from the original's form (the log-weights
added to the rows of ``log_lik``) by a constant that depends on the weights only, so CEM ranks candidates
identically; identical members still give 0 (docs/agent.md).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = ["inner_log_weights", "lautum_information", "mutual_information"]


def _check(log_lik: Tensor) -> int:
    if log_lik.dim() < 2 or log_lik.shape[0] != log_lik.shape[1]:
        raise ValueError(f"log_lik must be [E, E, ...] (scorer, sampler, ...), got {tuple(log_lik.shape)}")
    return log_lik.shape[0]


def inner_log_weights(log_weights: Tensor, leave_one_out: bool) -> Tensor:
    """``W[i, j] = log pi_j`` normalized over the inner mixture of sampler i (all j, or j != i): ``[E, E]``."""
    members = log_weights.shape[0]
    w = log_weights.view(1, -1).expand(members, members)
    if leave_one_out:
        w = w.masked_fill(torch.eye(members, dtype=torch.bool, device=w.device), -torch.inf)
    return w - torch.logsumexp(w, dim=1, keepdim=True)


def mutual_information(log_lik: Tensor, leave_one_out: bool = True, log_weights: Tensor | None = None) -> Tensor:
    """I(tau; theta) ~= (1/E) sum_i [log p(tau_i | theta_i) - log (1/E') sum_{j in M_i} p(tau_i | theta_j)].

    ``leave_one_out=True`` is the paper's eq. 6: the inner mixture M_i leaves out member i (E' = E - 1).
    It is biased upward and grows without bound as the members separate, unless the log-likelihoods
    are clamped. ``False`` keeps member i in the mixture (E' = E): unbiased for the mutual information
    under the uniform ensemble posterior, and never above log E.
    """
    members = _check(log_lik)
    own = torch.diagonal(log_lik, dim1=0, dim2=1)  # [..., E]: log p(tau_i | theta_i)
    if log_weights is not None:
        if leave_one_out and members < 2:
            raise ValueError("leave-one-out mutual information needs at least 2 ensemble members")
        weights = inner_log_weights(log_weights.to(log_lik.dtype), leave_one_out).T  # [E(j), E(i)]
        weighted = log_lik + weights.view(members, members, *([1] * (log_lik.dim() - 2)))
        return (own - torch.logsumexp(weighted, dim=0).movedim(0, -1)).mean(dim=-1)
    if leave_one_out:
        if members < 2:
            raise ValueError("leave-one-out mutual information needs at least 2 ensemble members")
        eye = torch.eye(members, dtype=torch.bool, device=log_lik.device).view(
            members, members, *([1] * (log_lik.dim() - 2))
        )
        inner = torch.logsumexp(log_lik.masked_fill(eye, -torch.inf), dim=0) - math.log(members - 1)
    else:
        inner = torch.logsumexp(log_lik, dim=0) - math.log(members)
    # inner: [E(i), ...]; own: [..., E(i)]
    return (own - inner.movedim(0, -1)).mean(dim=-1)


def lautum_information(log_lik: Tensor, log_weights: Tensor | None = None) -> Tensor:
    """L(tau; theta) ~= (1/E^2) sum_{i, j} [log (1/E) sum_k p(tau_i | theta_k) - log p(tau_i | theta_j)].

    The Lautum information swaps the arguments of the KL divergence in the mutual information; it is
    driven by all pairwise disagreements rather than the closest member.
    """
    members = _check(log_lik)
    if log_weights is not None:  # the marginal's mixture weighted by the normalized posterior
        pi = torch.log_softmax(log_weights.to(log_lik.dtype), dim=0).view(members, *([1] * (log_lik.dim() - 1)))
        marginal = torch.logsumexp(log_lik + pi, dim=0)
        return (marginal.unsqueeze(0) - log_lik).mean(dim=(0, 1))
    marginal = torch.logsumexp(log_lik, dim=0) - math.log(members)  # [E(i), ...]
    return (marginal.unsqueeze(0) - log_lik).mean(dim=(0, 1))
