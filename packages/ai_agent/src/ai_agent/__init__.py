"""Active-inference MPC for any Gymnasium environment with Box spaces.

from ai_agent import Agent
agent = Agent(env.observation_space, env.action_space, "fast")
"""

from ai_agent.agent import Agent
from ai_agent.config import PRESETS, AgentConfig, make_config

__all__ = ["PRESETS", "Agent", "AgentConfig", "make_config"]
__version__ = "0.1.0"
