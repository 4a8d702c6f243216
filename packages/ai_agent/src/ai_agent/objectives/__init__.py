"""What the planner maximizes: expected reward and the information gain about the model parameters."""

from ai_agent.objectives.free_energy import ExpectedFreeEnergy, trajectory_log_likelihoods
from ai_agent.objectives.information_gain import lautum_information, mutual_information

__all__ = ["ExpectedFreeEnergy", "lautum_information", "mutual_information", "trajectory_log_likelihoods"]
