"""Teaching: simulated teachers, the robot's action selection, and the teaching loop."""

from ..models.woodward2009_acts import goals_for
from .actions import SELECTORS, Plan
from .loop import (
    Execution,
    LoopParams,
    SimulationResult,
    StoreSink,
    TeachingLoop,
    simulate,
)
from .teachers import TEACHERS, Task, Teacher

__all__ = [
    "SELECTORS", "TEACHERS", "Execution", "LoopParams", "Plan", "SimulationResult",
    "StoreSink", "Task", "Teacher", "TeachingLoop", "goals_for", "simulate",
]
