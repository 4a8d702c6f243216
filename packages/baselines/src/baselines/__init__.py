"""The bench that compares the active-inference agent with its baselines on the tilted tasks, and its report.

- ``baselines.bench``: presets → jobs, the process-pool / Ray executor, and the report (``report.md`` and
  its figures, rebuilt from the run folders at any time); ``python -m baselines.bench``.
- ``baselines.agents``: the run loop's learners — ``SACLearner`` (SAC, and SAC + HER on the goal-conditioned
  task) and ``MPCLearner``, which wraps ``ai_agent``'s agent on a tilted task (information term on: ``ai``;
  off: the non-intrinsic MPC baseline).
- ``baselines.runner`` (one bench job), ``baselines.learners`` (building and loading a run's learner),
  ``baselines.evaluate``, ``baselines.imagined`` and ``baselines.information_map`` (evaluating, drawing and
  mapping any run), ``baselines.coverage`` and ``baselines.holes`` (the bench's recorders).
"""

__version__ = "0.1.0"
