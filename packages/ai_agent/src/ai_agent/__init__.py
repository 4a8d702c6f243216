"""Active-inference MPC for any Gymnasium environment with Box spaces (work in progress)."""

__version__ = "0.1.0"
