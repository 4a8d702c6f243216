"""The expected free energy that the planner minimizes (docs/agent.md).

For a candidate action sequence a: ``G(a) = -(IG(a) + w * R(a))``, with R the expected return of the
imagined rollouts (de-normalized reward means averaged over members, summed over the horizon, no
discount) and IG the information gain about the model parameters. The planner maximizes ``-G``.
In evaluation, and for the non-intrinsic agent, the value is R alone and IG is not computed.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import Tensor

from ai_agent.actions import ActionScaler
from ai_agent.config import NESTED_ESTIMATORS, ObjectiveConfig
from ai_agent.models.dynamics import EnsembleDynamics, Rollout, SharedRollout, gaussian_log_prob
from ai_agent.objectives.closed_form import (
    Distance,
    _per_dimension,
    disagreement,
    jensen_renyi_divergence,
    kl_cap,
    pairwise_information,
)
from ai_agent.objectives.nested_monte_carlo import lautum_information, mutual_information

__all__ = ["NESTED_ESTIMATORS", "ExpectedFreeEnergy", "trajectory_log_likelihoods"]

"""Estimators that need every member's own trajectory (and the E x E likelihood pass)."""


def trajectory_log_likelihoods(
    dynamics: EnsembleDynamics,
    rollout: Rollout,
    actions: Tensor,
    clamp: float | None,
    include_rewards: bool = True,
    chunk: int = 2048,
    dimensions: Tensor | None = None,
) -> Tensor:
    """``log_lik[j, i, n]``: log-likelihood of member i's imagined trajectory for candidate n under member j.

    Every member scores every member's transitions (the E x E matrix of docs/agent.md), teacher-forced on
    member i's sampled states; per-step, per-dimension log-densities are floored at ``clamp`` (None: no
    floor) and summed over dimensions (``dimensions``, a ``[K]`` index of the state's, or all of them) and
    the horizon. The rows (i, n, t) are processed in chunks so
    that each chunk's activations for all members stay in cache: on a CPU this is ~2.5x faster than one
    pass over all rows, which is memory-bound (measured in benchmarks/planner_speed.py's profile).
    """
    members, n, steps, obs = rollout.states.shape
    horizon = steps - 1
    rows = members * n * horizon
    inputs = rollout.states[:, :, :-1].reshape(rows, obs)
    targets = rollout.states[:, :, 1:].reshape(rows, obs)
    acts = actions.reshape(1, n * horizon, -1).expand(members, -1, -1).reshape(rows, -1)
    rewards = rollout.reward_sample.reshape(rows, 1)
    out = torch.empty(members, rows, device=actions.device)
    for start in range(0, rows, chunk):
        sl = slice(start, start + chunk)
        target = targets[sl].unsqueeze(0)
        act = acts[sl].unsqueeze(0)
        mean, std = dynamics.predict(inputs[sl].unsqueeze(0), act)  # [E_j, c, S]
        log_p = gaussian_log_prob(target, mean, std)
        if dimensions is not None:
            log_p = log_p.index_select(-1, dimensions)
        if clamp is not None:
            log_p = log_p.clamp_min_(clamp)
        total = log_p.sum(dim=-1)
        if include_rewards:
            r_mean, r_std = dynamics.predict_reward(target, act)
            r_log_p = gaussian_log_prob(rewards[sl].unsqueeze(0), r_mean, r_std)[..., 0]
            total += r_log_p.clamp_min_(clamp) if clamp is not None else r_log_p
        out[:, sl] = total
    return out.view(members, members, n, horizon).sum(dim=-1)


def _cross_log_densities(
    dynamics: EnsembleDynamics, rollout: Rollout, actions: Tensor, include_rewards: bool
) -> Tensor:
    """Unclamped per-step, per-dimension log-densities of member i's trajectory under member j != i.

    ``[E (E - 1), N, H, S (+ 1)]``; for diagnostics on a few candidates (it materializes every entry).
    """
    members, n, steps, obs = rollout.states.shape
    inputs = rollout.states[:, :, :-1].reshape(members * n * (steps - 1), obs)
    targets = rollout.states[:, :, 1:].reshape(1, -1, obs)
    acts = actions.reshape(1, n * (steps - 1), -1).expand(members, -1, -1).reshape(1, -1, actions.shape[-1])
    mean, std = dynamics.predict(inputs.unsqueeze(0), acts)  # [E_j, E_i * N * H, S]
    log_p = gaussian_log_prob(targets, mean, std)
    if include_rewards:
        r_mean, r_std = dynamics.predict_reward(targets, acts)
        log_p = torch.cat((log_p, gaussian_log_prob(rollout.reward_sample.reshape(1, -1, 1), r_mean, r_std)), dim=-1)
    log_p = log_p.view(members, members, n, steps - 1, -1)
    off = ~torch.eye(members, dtype=torch.bool, device=log_p.device)
    return log_p[off]


def _own_log_densities(dynamics: EnsembleDynamics, rollout: Rollout, actions: Tensor, include_rewards: bool) -> Tensor:
    """Per-step, per-dimension log-densities of member i's trajectory under member i: ``[E, N, H, S (+ 1)]``."""
    members, n, steps, obs = rollout.states.shape
    inputs = rollout.states[:, :, :-1].reshape(members, n * (steps - 1), obs)
    targets = rollout.states[:, :, 1:].reshape(members, n * (steps - 1), obs)
    acts = actions.reshape(1, n * (steps - 1), -1)
    mean, std = dynamics.predict(inputs, acts)
    log_p = gaussian_log_prob(targets, mean, std)
    if include_rewards:
        r_mean, r_std = dynamics.predict_reward(targets, acts)
        rewards = rollout.reward_sample.reshape(members, -1, 1)
        log_p = torch.cat((log_p, gaussian_log_prob(rewards, r_mean, r_std)), dim=-1)
    return log_p.view(members, n, steps - 1, -1)


class ExpectedFreeEnergy:
    """Scores candidate action sequences for the planner (higher is better: ``-G``).

    Args:
        dynamics: the ensemble.
        config: the objective's settings.
        action_low, action_high: the env's action bounds (candidates come in [-1, 1]).
    """

    def __init__(
        self, dynamics: EnsembleDynamics, config: ObjectiveConfig, action_low: Tensor, action_high: Tensor
    ) -> None:
        if config.intrinsic and dynamics.members < 2:
            raise ValueError(
                f"the information gain needs an ensemble of at least 2 members, got model.members={dynamics.members}"
            )
        config.validate()  # a config changed after it was made (its fields are checked at construction)
        self.information_dimensions = _dimension_index(config.information_dimensions, dynamics, action_low.device)
        """``[K]`` state dimensions the information gain scores (None: all)."""
        self._scored_columns = self.information_dimensions
        """The prediction columns the closed-form estimators score: those dimensions, then the reward column
        (the last, index ``obs_size``) if ``include_rewards``. Built once: ``_closed_form`` runs every CEM step."""
        if self.information_dimensions is not None and config.include_rewards:
            reward_column = self.information_dimensions.new_tensor([dynamics.obs_size])
            self._scored_columns = torch.cat((self.information_dimensions, reward_column))
        self.dynamics, self.config = dynamics, config
        self.dimension_scale: Tensor | None = None
        """The ``running`` scale of each dimension's distance ``[D]`` (None until the first planned step)."""
        self._dimension_means: Tensor | None = None
        self.action_low, self.action_high = action_low, action_high
        self.actions = ActionScaler(action_low, action_high)
        """Candidates in [-1, 1] to the env's units (the agent shares this scaler)."""
        self.reward_weight = config.reward_weight
        self._reward_max = -float("inf")
        self._reward_avg = 0.0
        self.posterior_log_weights = torch.zeros(dynamics.members, device=action_low.device)

    # ------------------------------------------------------------------ weights and posterior
    def start_episode(self) -> None:
        self.posterior_log_weights.zero_()

    def update_reward_weight(self, episode_rewards: list[float]) -> None:
        """The adaptive extrinsic weight, updated once per training episode."""
        c = self.config
        if c.adaptive_weight == "max" and episode_rewards:
            self._reward_max = max(self._reward_max, max(episode_rewards))
            self.reward_weight = c.reward_weight + c.adaptive_scale * self._reward_max
        elif c.adaptive_weight == "avg":
            for r in episode_rewards:
                self._reward_avg += c.adaptive_gain * (r - self._reward_avg)
            self.reward_weight = c.reward_weight + c.adaptive_scale * self._reward_avg

    def state_dict(self) -> dict[str, Any]:
        """What the objective carries from episode to episode, as plain values and tensors (a checkpoint's
        ``objective`` entry): the reward weight w, the adaptive weight's statistics (``reward_max``, the
        largest reward so far, -inf before any; ``reward_avg``, the running mean) and the ``running``
        dimension scale (None before the first planned step). The within-episode posterior is not part of it:
        it restarts with every episode."""
        return {
            "reward_weight": float(self.reward_weight),
            "reward_max": float(self._reward_max),
            "reward_avg": float(self._reward_avg),
            "dimension_scale": self.dimension_scale,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore ``state_dict``'s values; a state without ``dimension_scale`` (a checkpoint written before
        the scale existed) leaves it unset, as such a run had it."""
        self.reward_weight = float(state["reward_weight"])
        self._reward_max = float(state["reward_max"])
        self._reward_avg = float(state["reward_avg"])
        scale = state.get("dimension_scale")
        self.dimension_scale = None if scale is None else scale.to(self.action_low.device)

    @torch.no_grad()
    def observe(self, state: Tensor, action: Tensor, reward: Tensor, next_state: Tensor) -> None:
        """Accumulate the real transition's (unclamped) log-likelihood under each member.

        The reward counts as the information gain counts it: with ``include_rewards=False`` the information
        is about the transition ensemble alone, so the posterior over which member is right is conditioned
        on the observed states alone too (the reward ensemble is a separate network per member, and its fit
        to the observed rewards says nothing about which transition model is right)."""
        s, a, s2, r = (x.view(1, 1, -1) for x in (state, action, next_state, reward))
        mean, std = self.dynamics.predict(s, a)
        log_lik = gaussian_log_prob(s2, mean, std).sum(dim=(-1, -2))
        if self.config.include_rewards:
            r_mean, r_std = self.dynamics.predict_reward(s2, a)
            log_lik = log_lik + gaussian_log_prob(r, r_mean, r_std).sum(dim=(-1, -2))
        self.posterior_log_weights += log_lik.view(-1)
        self.posterior_log_weights -= self.posterior_log_weights.max()

    @torch.no_grad()
    def observe_env(self, observation: Any, action: Any, reward: float, next_observation: Any) -> None:
        """:meth:`observe` for a transition in the env's units (the agent's): normalized by the dynamics'
        normalizers first."""
        d = self.dynamics

        def t(x: Any) -> Tensor:
            return torch.as_tensor(np.asarray(x, dtype=np.float32), device=self.action_low.device)

        self.observe(
            d.normalize_obs(t(observation)),
            d.normalize_action(t(action)),
            d.normalize_reward(t([reward])),
            d.normalize_obs(t(next_observation)),
        )

    # ------------------------------------------------------------------ scoring
    @torch.no_grad()
    def __call__(
        self, state: Tensor, candidates: Tensor, evaluation: bool = False, generator: torch.Generator | None = None
    ) -> tuple[Tensor, dict[str, Tensor]]:
        """Values ``[N]`` of candidates ``[N, H, A]`` in [-1, 1] from the normalized state ``[S]``."""
        dynamics, c = self.dynamics, self.config
        actions = dynamics.normalize_action(self.actions.to_env(candidates))
        with_information = c.intrinsic and not evaluation
        if c.propagation != "members":
            shared = dynamics.imagine_shared(state, actions, c.propagation, generator)
            extrinsic = self._extrinsic(shared.reward_mean)
            if not with_information:
                return extrinsic, {"extrinsic": extrinsic}
            info = self._closed_form(shared)
        else:
            rollout = dynamics.imagine(state, actions, generator)
            extrinsic = self._extrinsic(rollout.reward_mean)
            if not with_information:
                return extrinsic, {"extrinsic": extrinsic}
            log_lik = trajectory_log_likelihoods(
                dynamics,
                rollout,
                actions,
                c.log_likelihood_clamp,
                c.include_rewards,
                dimensions=self.information_dimensions,
            )
            weights = self.posterior_log_weights if c.posterior else None
            if c.estimator == "lautum":
                info = lautum_information(log_lik, weights)
            else:
                info = mutual_information(log_lik, c.leave_one_out, weights)
        return info + self.reward_weight * self._scaled(extrinsic), {"extrinsic": extrinsic, "information_gain": info}

    @torch.no_grad()
    def diagnose(self, state: Tensor, plan: Tensor, generator: torch.Generator | None = None) -> dict[str, float]:
        """What the objective sees in one plan ``[H, A]``: its information gain, expected return and the
        fraction of the information term's per-step, per-dimension entries that sit at the clamp (nested
        MC: cross-member log-likelihoods at the floor; closed form: pair distances at the cap), overall
        (``saturated_fraction``) and per dimension (``saturated_fraction_<d>``, d = 0 .. S - 1 for the state
        and S for the reward). When nearly all entries are clamped, the information gain no longer tells
        candidates apart."""
        _, parts = self(state, plan.unsqueeze(0), generator=generator)
        out = {"extrinsic": float(parts["extrinsic"][0])}
        if "information_gain" not in parts:
            return out
        out["information_gain"] = float(parts["information_gain"][0])
        breakdown = self.dimensions(state, plan, generator)
        saturated = breakdown["saturated_fraction"]
        out["saturated_fraction"] = float(saturated.mean())
        out.update({f"saturated_fraction_{d}": float(v) for d, v in enumerate(saturated)})
        return out

    @torch.no_grad()
    def dimensions(self, state: Tensor, plan: Tensor, generator: torch.Generator | None = None) -> dict[str, Tensor]:
        """Where in one plan ``[H, A]`` the members disagree, per dimension of an observation (``[D]``, the
        state's S dimensions, then the reward when ``include_rewards``):

        - ``divergence``: the mean over member pairs and steps of each dimension's share of the information
          term: nested MC, the clamped log-likelihood gap ``log p_i(y_i) - max(log p_j(y_i), clamp)`` of member
          i's sample under member j (both floored); closed form, the (capped) pair distance.
        - ``saturated_fraction``: the fraction of those entries at the clamp (0 without one).
        """
        c, dynamics = self.config, self.dynamics
        clamp = c.log_likelihood_clamp
        actions = dynamics.normalize_action(self.actions.to_env(plan.unsqueeze(0)))
        if c.propagation == "members":
            rollout = dynamics.imagine(state, actions, generator)
            cross = _cross_log_densities(dynamics, rollout, actions, c.include_rewards)  # [E(E-1), 1, H, D]
            own = _own_log_densities(dynamics, rollout, actions, c.include_rewards)  # [E, 1, H, D]
            members = dynamics.members
            # Row order of cross: scorer j major, sampler i minor, i != j (a boolean mask over [j, i]).
            sampler = torch.arange(members).view(1, -1).expand(members, -1)
            sampler = sampler[~torch.eye(members, dtype=torch.bool)]
            if clamp is not None:  # as the estimator floors them, the members' own densities included
                own, floored = own.clamp_min(clamp), cross.clamp_min(clamp)
            else:
                floored = cross
            divergence = (own[sampler] - floored).mean(dim=(0, 1, 2))
            saturated = torch.zeros_like(divergence) if clamp is None else (cross <= clamp).float().mean(dim=(0, 1, 2))
            return {"divergence": divergence, "saturated_fraction": saturated}
        shared = dynamics.imagine_shared(state, actions, c.propagation, generator)
        mean, std = shared.prediction_mean, shared.prediction_std
        if not c.include_rewards:
            mean, std = mean[..., :-1], std[..., :-1]
        distance: Distance = "bhattacharyya" if c.estimator == "pairwise_bhattacharyya" else "kl"
        per_dim = _per_dimension(mean, std, distance)[0]  # [P, 1, H, D]
        if clamp is None:
            return {"divergence": per_dim.mean(dim=(0, 1, 2)), "saturated_fraction": torch.zeros(per_dim.shape[-1])}
        cap = kl_cap(std, clamp)
        cap_mean = cap.mean(dim=0) if isinstance(cap, Tensor) else torch.as_tensor(cap)
        capped = per_dim >= cap_mean.to(per_dim.dtype)
        divergence = torch.minimum(per_dim, cap_mean.to(per_dim.dtype)).mean(dim=(0, 1, 2))
        return {"divergence": divergence, "saturated_fraction": capped.float().mean(dim=(0, 1, 2))}

    def update_dimension_scale(self) -> None:
        """Fold the last scored batch's per-dimension mean distances into the ``running`` scale (the agent calls
        it after planning each training step: the last CEM iteration's candidates, around the chosen plan)."""
        if self.config.dimension_scale != "running" or self._dimension_means is None:
            return
        means = self._dimension_means.clamp_min(1e-6)
        if self.dimension_scale is None:
            self.dimension_scale = means.clone()
        else:
            gain = self.config.dimension_scale_gain
            self.dimension_scale = (1.0 - gain) * self.dimension_scale + gain * means

    def _scaled(self, extrinsic: Tensor) -> Tensor:
        """The expected return in the units w multiplies (``objective.reward_scale``)."""
        if self.config.reward_scale == "normalized":
            return extrinsic / self.dynamics.reward_std
        return extrinsic

    def _extrinsic(self, reward_mean: Tensor) -> Tensor:
        """De-normalized reward means ``[E, N, H]``, averaged over members and summed over the horizon."""
        return self.dynamics.denormalize_reward(reward_mean.unsqueeze(-1))[..., 0].mean(dim=0).sum(dim=-1)

    def _closed_form(self, shared: SharedRollout) -> Tensor:
        """A closed-form estimator on the members' predictions along the shared trajectory, summed over H."""
        c = self.config
        mean, std = shared.prediction_mean, shared.prediction_std  # [E, N, H, S + 1]
        if self._scored_columns is not None:
            mean, std = mean.index_select(-1, self._scored_columns), std.index_select(-1, self._scored_columns)
        elif not c.include_rewards:
            mean, std = mean[..., :-1], std[..., :-1]
        fixed_std = self.dynamics.config.fixed_std
        if fixed_std is not None:
            std = std[:1]  # one std for every member: the estimators take their cheaper symmetric path
        if c.estimator == "jensen_renyi":
            per_step = jensen_renyi_divergence(mean, std)
        elif c.estimator == "disagreement":
            per_step = disagreement(mean, std)
        else:
            distance: Distance = "kl" if c.estimator == "pairwise_kl" else "bhattacharyya"
            cap = None
            if c.log_likelihood_clamp is not None:
                cap = kl_cap(fixed_std if fixed_std is not None else std.mean(dim=0), c.log_likelihood_clamp)
            weights = self.posterior_log_weights if c.posterior else None
            scale = 1.0 / self.dimension_scale if self.dimension_scale is not None else None
            record: list[Tensor] | None = [] if c.dimension_scale == "running" else None
            per_step = pairwise_information(mean, std, distance, c.leave_one_out, weights, cap, scale, record)
            if record:
                self._dimension_means = record[0]
        return per_step.sum(dim=-1)


def _dimension_index(
    dimensions: tuple[int, ...] | None, dynamics: EnsembleDynamics, device: torch.device
) -> Tensor | None:
    """``objective.information_dimensions`` as an index tensor, checked against the state's size."""
    if dimensions is None:
        return None
    size = dynamics.obs_size
    dims = list(dimensions)
    if not dims or len(set(dims)) != len(dims) or any(not isinstance(d, int) or not 0 <= d < size for d in dims):
        raise ValueError(
            f"objective.information_dimensions must be distinct state indices in 0 .. {size - 1} (or null for "
            f"all), got {dimensions!r}"
        )
    return torch.tensor(sorted(dims), dtype=torch.long, device=device)
