"""Information gain about the model parameters from a trajectory, by nested Monte Carlo (docs/agent.md).

Every estimator takes the matrix of trajectory log-likelihoods ``log_lik[j, i, n] = log p(tau_i | theta_j)``
for candidate ``n``: trajectory ``tau_i`` was sampled from member ``i`` and is scored by member ``j``.
The members' own samples are reused in the inner (marginal) estimator, so one rollout per member
suffices. The posterior over parameters is the ensemble, uniform over its members (optionally
re-weighted by the within-episode posterior log-weights, added to the rows of ``log_lik``).

Constants (log E, log(E - 1)) are included, so identical members give 0 and the values are proper
estimates; they do not change CEM rankings (the original omitted them).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = ["lautum_information", "mutual_information"]


def _check(log_lik: Tensor) -> int:
    if log_lik.dim() < 2 or log_lik.shape[0] != log_lik.shape[1]:
        raise ValueError(f"log_lik must be [E, E, ...] (scorer, sampler, ...), got {tuple(log_lik.shape)}")
    return log_lik.shape[0]


def mutual_information(log_lik: Tensor, leave_one_out: bool = True) -> Tensor:
    """I(tau; theta) ~= (1/E) sum_i [log p(tau_i | theta_i) - log (1/E') sum_{j in M_i} p(tau_i | theta_j)].

    ``leave_one_out=True`` is the paper's eq. 6: the inner mixture M_i leaves out member i (E' = E - 1).
    It is biased upward and grows without bound as the members separate, unless the log-likelihoods
    are clamped. ``False`` keeps member i in the mixture (E' = E): unbiased for the mutual information
    under the uniform ensemble posterior, and never above log E.
    """
    members = _check(log_lik)
    own = torch.diagonal(log_lik, dim1=0, dim2=1)  # [..., E]: log p(tau_i | theta_i)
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


def lautum_information(log_lik: Tensor) -> Tensor:
    """L(tau; theta) ~= (1/E^2) sum_{i, j} [log (1/E) sum_k p(tau_i | theta_k) - log p(tau_i | theta_j)].

    The Lautum information swaps the arguments of the KL divergence in the mutual information; it is
    driven by all pairwise disagreements rather than the closest member.
    """
    members = _check(log_lik)
    marginal = torch.logsumexp(log_lik, dim=0) - math.log(members)  # [E(i), ...]
    return (marginal.unsqueeze(0) - log_lik).mean(dim=(0, 1))
