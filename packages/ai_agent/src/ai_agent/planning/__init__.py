"""Planning: the cross-entropy method over action sequences, with its plan cache."""

from ai_agent.planning.cem import CrossEntropyPlanner, PlanCache, colored_noise

__all__ = ["CrossEntropyPlanner", "PlanCache", "colored_noise"]
