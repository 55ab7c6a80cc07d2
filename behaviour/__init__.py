"""offnao: behaviour. The report's goalie state machine (§4.1, §4.3) and a striker skill.

Pure steps (no I/O, clock, globals or randomness): see docs/behaviour.md.
"""

from behaviour.config import BehaviourConfig, behaviour_preset
from behaviour.goalie import GoalieMemory, goalie_step
from behaviour.striker import StrikerCommand, StrikerMemory, striker_step

__all__ = ["BehaviourConfig", "behaviour_preset", "GoalieMemory", "goalie_step",
           "StrikerCommand", "StrikerMemory", "striker_step"]
