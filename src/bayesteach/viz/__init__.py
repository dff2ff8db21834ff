"""Figures of teaching sessions and their inference (the paper's Figs. 3-6), via matplotlib.

Needs the optional ``sim`` dependency (matplotlib). See :mod:`bayesteach.viz.figures`.
"""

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
    "ROBOT_COLOR",
    "ball_color",
    "convergence_figure",
    "distance_figure",
    "execution_figure",
    "save_figures",
    "trajectory_figure",
]
