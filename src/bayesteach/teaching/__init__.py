"""Teaching: simulated teachers, the robot's action selection, and the teaching loop."""

from .actions import SELECTORS, Plan, goals_for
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
