"""Q-learning with the human's reward (Thomaz & Breazeal [16]; Watkins' Q-learning [17]).

The room is discretised as in :mod:`.tabular` (state: the held ball, optionally the faced
ball and separation bins; actions: the 40 controller primitives of :mod:`.primitives`).
One *decision* is one primitive, from one plan to the next (the runner re-plans on every
press, ``replan_wait_s`` after the primitive is done, or on a failed / timed-out goal).
The reward of a decision is the number of presses that arrived during it (0 or 1: the runner
re-plans at a press), so a press is credited to the action executing when it arrived, and
a decision without a press has reward 0. At the start of every decision the previous one
is learned from::

    Q(s, a) <- Q(s, a) + alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))

with ``a'`` over the primitives valid in ``s'``. Actions are epsilon-greedy: a random
primitive (:func:`~.primitives.random_primitive`) with probability ``epsilon``, else the
best valid one (ties uniformly at random). Q starts at 0.

The learned task is read from the greedy policy run for 60 s from the start layout: which
ball it ends up holding (Mov), which ball it last approached or carried to (WRT), and the
separation where it stops (:func:`~.base.task_from_rollout`).

Parameters (:class:`QLearningParams`) were chosen by the tuning run recorded in
``EVALUATION.md`` ("Tuning", :mod:`.tuning`): ``state`` in {held, held+faced,
held+faced+bins} x ``epsilon`` in {0.1, 0.3} x ``gamma`` in {0, 0.25, 0.75} (``alpha``
0.3 fixed), 20 episodes each with the shaping teacher (tuning seed 99, not the
evaluation's), the best three again on 40 more. Chosen: ``state = "held", epsilon = 0.3,
gamma = 0`` (16/60 successes; ``gamma = 0.25``: 10/60). Why ``gamma = 0`` wins: the shaping
teacher rewards every re-capture of Mov, so with any discount the capture-release loop is
worth more than carrying Mov to WRT (a positive reward cycle; the greedy policy then
shuttles between capturing and releasing and never completes the task). The larger states
spread ~150 decisions over too many table rows to learn anything in 15 minutes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..models import LearnedTask
from ..snapshot import Snapshot
from ..world.controller import Goal
from ..world.physics import WorldParams
from ._params import check_params
from .primitives import random_primitive
from .tabular import TabularPolicy

__all__ = ["QLearner", "QLearningParams"]


@dataclass(frozen=True)
class QLearningParams:
    """Parameters of :class:`QLearner` (tuned: module docstring).

    Parameters
    ----------
    alpha : float, default 0.3
        Learning rate, in (0, 1].
    gamma : float, default 0.0
        Discount per decision, in [0, 1).
    epsilon : float, default 0.3
        Probability of a random primitive, in [0, 1].
    state : str, default "held"
        The state encoding (:mod:`.tabular`).
    face_tolerance_deg : float, default 20.0
        "Faced" threshold of the state encodings with F.
    """

    alpha: float = 0.3
    gamma: float = 0.0
    epsilon: float = 0.3
    state: str = "held"
    face_tolerance_deg: float = 20.0

    def __post_init__(self) -> None:
        check_params(self, {
            "alpha": ("(]", 0.0, 1.0), "gamma": ("[)", 0.0, 1.0),
            "epsilon": ("[]", 0.0, 1.0), "state": ("state", 0, 0),
            "face_tolerance_deg": ("()", 0.0, 180.0)})


class QLearner:
    """Tabular Q-learning from presses (module docstring).

    Parameters
    ----------
    world_params : WorldParams
    params : QLearningParams, optional
    """

    name = "qlearning"

    def __init__(self, world_params: WorldParams, params: QLearningParams | None = None) -> None:
        self.params = params if params is not None else QLearningParams()
        if not isinstance(self.params, QLearningParams):
            raise TypeError(f"params must be QLearningParams, got {type(self.params).__name__}")
        self.table = TabularPolicy(world_params, self.params.state,
                                   self.params.face_tolerance_deg)
        self._last: tuple[tuple[int, ...], int] | None = None
        self._r = 0.0

    def start(self, snapshot: Snapshot) -> None:
        self.table.start(snapshot)
        self._last, self._r = None, 0.0

    def plan(self, t: float, snapshot: Snapshot, rng: np.random.Generator) -> tuple[Goal, ...]:
        p, tab = self.params, self.table
        s2 = tab.state(snapshot)
        if self._last is not None:
            s, a = self._last
            # Q(s, a) += alpha (r + gamma max_a' Q(s', a') - Q(s, a))
            q = tab.row(s)
            q[a] += p.alpha * (self._r + p.gamma * tab.best_value(s2, snapshot.held) - q[a])
        self._r = 0.0
        if rng.random() < p.epsilon:
            a2 = random_primitive(tab.prims, snapshot.held, rng)
        else:
            a2 = tab.greedy(s2, snapshot.held, rng)[0]
        tab.row(s2)
        self._last = (s2, a2)
        return tab.prims[a2].goals(snapshot.held)

    def reward(self, t: float, snapshot: Snapshot) -> None:
        self._r += 1.0

    def policy_goals(self, snapshot: Snapshot) -> tuple[Goal, ...]:
        return self.table.policy_goals(snapshot)

    def learned(self) -> LearnedTask:
        return self.table.learned()
