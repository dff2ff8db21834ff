"""Acting on a woodward2009 belief: the paper's predictive sampling turned into goals (VI.J).

Layers above the models never see the paper's signal types: the ``sample`` selector asks
the model for :meth:`Woodward2009.sample_goals` and follows them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..inference.enumerate import first_occurrence_key
from ..snapshot import Snapshot
from ..world.controller import Approach, Face, Goal, Hold
from .woodward2009 import ATTENTION, DISTANCE, FINAL, Prediction

__all__ = ["goals_for", "sample_goals"]


def goals_for(pred: Prediction, snap: Snapshot) -> tuple[Goal, ...]:
    """Controller goals that make the world match a sampled next signal (VI.J).

    Pick up or put down balls to match ``H``; then face ``rel`` on attention, approach
    ``rel`` to the sampled ``D(rel)`` on distance, and on final hold Mov at the sampled
    ``D(WRT)`` from WRT (the robot's centre; the model measures D from the robot).
    """
    goals: list[Goal] = []
    if pred.held != snap.held:
        goals.append(Hold(pred.held))
    if pred.type == ATTENTION and pred.rel >= 1:
        goals.append(Face(pred.rel))
    elif pred.type == DISTANCE and pred.rel >= 1:
        goals.append(Approach(pred.rel, float(pred.dist[pred.rel])))
    elif pred.type == FINAL:
        goals.append(Approach(pred.wrt, float(pred.dist[pred.wrt])))
    return tuple(goals)


def sample_goals(model: Any, posterior: Any, context: Any, snap: Snapshot,
                 rng: np.random.Generator) -> tuple[tuple[Goal, ...], str, Prediction]:
    """Sample (Mov, WRT, T^i) from the posterior, then the next signal, and the goals that
    make the world match it (VI.J; model.md "Action selection")."""
    smp = posterior.sample(rng, 1)
    static = int(smp.static[0])
    key = int(first_occurrence_key(smp.types, model.absorbing_type)[0])
    pred = model.sample_next(static, key, context, rng)
    return goals_for(pred, snap), pred.type_name, pred
