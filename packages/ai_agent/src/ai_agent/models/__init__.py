"""Vectorized ensembles (member axis first), the dynamics-and-reward ensemble and running normalizers."""

from ai_agent.models.dynamics import EnsembleDynamics, gaussian_log_prob
from ai_agent.models.ensemble import EnsembleLinear, EnsembleMLP
from ai_agent.models.normalizer import RunningNormalizer

__all__ = ["EnsembleDynamics", "EnsembleLinear", "EnsembleMLP", "RunningNormalizer", "gaussian_log_prob"]
