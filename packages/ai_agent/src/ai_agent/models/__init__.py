"""Vectorized ensembles (member axis first) and running normalizers."""

from ai_agent.models.ensemble import EnsembleLinear, EnsembleMLP
from ai_agent.models.normalizer import RunningNormalizer

__all__ = ["EnsembleLinear", "EnsembleMLP", "RunningNormalizer"]
