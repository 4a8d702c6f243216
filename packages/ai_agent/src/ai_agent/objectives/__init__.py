"""What the planner maximizes: expected reward and the information gain about the model parameters."""

from ai_agent.objectives.closed_form import (
    disagreement,
    jensen_renyi_divergence,
    pairwise_distances,
    pairwise_information,
)
from ai_agent.objectives.free_energy import NESTED_ESTIMATORS, ExpectedFreeEnergy, trajectory_log_likelihoods
from ai_agent.objectives.nested_monte_carlo import lautum_information, mutual_information

__all__ = [
    "NESTED_ESTIMATORS",
    "ExpectedFreeEnergy",
    "disagreement",
    "jensen_renyi_divergence",
    "lautum_information",
    "mutual_information",
    "pairwise_distances",
    "pairwise_information",
    "trajectory_log_likelihoods",
]
