"""Figures of teaching sessions and their inference (the paper's Figs. 3-6, and for any
model its task variables, target separation and press types), via matplotlib.

Needs the optional ``sim`` dependency (matplotlib). See :mod:`bayesteach.viz.figures`.
"""

from bayesteach.viz.belief import (
    BeliefHistory,
    belief_history,
    comparison_figure,
    press_types_figure,
    separation_figure,
)
from bayesteach.viz.figures import (
    ROBOT_COLOR,
    ball_color,
    convergence_figure,
    distance_figure,
    execution_figure,
    save_figures,
    trajectory_figure,
)

__all__ = [
    "BeliefHistory",
    "ROBOT_COLOR",
    "belief_history",
    "comparison_figure",
    "press_types_figure",
    "separation_figure",
    "ball_color",
    "convergence_figure",
    "distance_figure",
    "execution_figure",
    "save_figures",
    "trajectory_figure",
]
