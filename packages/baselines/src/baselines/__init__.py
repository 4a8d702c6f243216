"""Baselines and the benchmark that compares them with the active-inference agent (work in progress)."""

__version__ = "0.1.0"
