"""Autonomous action selection during teaching (paper VI.J; model.md "Action selection").

A *selector* turns the current posterior into a plan: a short sequence of controller goals
that moves the world to the state where the robot expects its next reward. Selectors are
picked by name from :data:`SELECTORS`; ``sample`` is the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..inference import Posterior
from ..inference.enumerate import first_occurrence_key
from ..models.woodward2009 import ATTENTION, DISTANCE, FINAL, Prediction
from ..registry import Registry
from ..snapshot import Snapshot
from ..world.controller import Approach, Face, Goal, Hold

__all__ = ["Plan", "Selector", "SampleSelector", "SELECTORS", "goals_for"]


@dataclass(frozen=True)
class Plan:
    """What the robot does until the next reward (or until it has waited 3 s)."""

    goals: tuple[Goal, ...]
    static: int                  # the posterior sample's static hypothesis
    key: int                     # ... and its merge key (first final signal, 0 if none)
    prediction: Prediction       # the sampled next signal the goals aim for


class Selector(Protocol):
    name: str

    def select(self, posterior: Posterior, model: Any, context: Any, snap: Snapshot,
               rng: np.random.Generator) -> Plan:
        """A plan for the world seen in ``snap``."""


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


class SampleSelector:
    """The paper's selector: sample (Mov, WRT, T^i) from the posterior, then the next signal.

    ``T_{i+1}, H_{i+1}, D_{i+1}, Θ_{i+1}`` are sampled from the model in that order and the
    world is driven toward them (VI.J).
    """

    name = "sample"

    def select(self, posterior: Posterior, model: Any, context: Any, snap: Snapshot,
               rng: np.random.Generator) -> Plan:
        smp = posterior.sample(rng, 1)
        static = int(smp.static[0])
        key = int(first_occurrence_key(smp.types, model.absorbing_type)[0])
        pred = model.sample_next(static, key, context, rng)
        return Plan(goals=goals_for(pred, snap), static=static, key=key, prediction=pred)


#: action selectors by name: ``SELECTORS["sample"]()``
SELECTORS: Registry[type] = Registry("action selector", {"sample": SampleSelector})
