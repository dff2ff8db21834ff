"""Appending the executing primitive to the task at each press ([9]-[12]).

Each press appends ``(primitive executing, snapshot at the press)`` to the task, a list of
primitives; the press is taken at face value, nothing is inferred. The learned task is read
from the list:

- ``Mov``: at the last press, the held ball; with nothing held, the ball of a ``capture``
  primitive being executed, else 0 (the robot itself);
- ``WRT``: the ball of the last ``toward`` primitive appended with ``H = Mov`` (for Mov = 0:
  nothing held), else of the last such ``face``, else the ball nearest to Mov at the last
  press;
- distance: ``dist(Mov, WRT)`` at the last press;
- probability: the fraction of the presses whose reading of Mov (as above) is ``Mov``.

Exploration: with probability ``exploit`` the robot performs the current reading of the
task (``capture Mov`` if it is not held, ``release`` if Mov = 0 and a ball is held, else
``toward WRT`` at the read distance), else a
random primitive (:func:`~.primitives.random_primitive`); before the first press, always
random.

Parameters (:class:`AppendParams`) were chosen by the tuning run recorded in
``EVALUATION.md`` ("Tuning", :mod:`.tuning`): ``exploit`` in {0, 0.3, 0.6, 0.9, 1}, 20
episodes each with the shaping teacher (tuning seed 99, not the evaluation's), the best
three again on 40 more. Chosen: ``exploit = 0.9`` (34/60 successes, median 19 signals to
learn; ``exploit = 0``, pure random exploration, also 34/60 but 45 signals).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import separation
from ..models import LearnedTask
from ..snapshot import Snapshot
from ..world.controller import Goal
from ..world.physics import WorldParams
from ._params import check_params
from .primitives import CAPTURE, FACE, RELEASE, TOWARD, Primitive, primitive_set, random_primitive

__all__ = ["AppendLearner", "AppendParams"]


@dataclass(frozen=True)
class AppendParams:
    """Parameters of :class:`AppendLearner` (tuned: module docstring).

    Parameters
    ----------
    exploit : float, default 0.9
        Probability of performing the current reading instead of a random primitive,
        in [0, 1].
    """

    exploit: float = 0.9

    def __post_init__(self) -> None:
        check_params(self, {"exploit": ("[]", 0.0, 1.0)})


def _mov_of(prim: Primitive | None, snap: Snapshot) -> int:
    if snap.held:
        return snap.held
    return prim.ball if prim is not None and prim.kind == CAPTURE else 0


class AppendLearner:
    """The append baseline (module docstring).

    Parameters
    ----------
    world_params : WorldParams
    params : AppendParams, optional
    """

    name = "append"

    def __init__(self, world_params: WorldParams, params: AppendParams | None = None) -> None:
        self.params = params if params is not None else AppendParams()
        if not isinstance(self.params, AppendParams):
            raise TypeError(f"params must be AppendParams, got {type(self.params).__name__}")
        self.n_balls = world_params.n_balls
        self.prims = primitive_set(self.n_balls)
        self.sequence: list[tuple[Primitive | None, Snapshot]] = []
        self.current: Primitive | None = None   # the primitive being executed (plan sets it)

    def start(self, snapshot: Snapshot) -> None:
        self.sequence = []
        self.current = None

    def plan(self, t: float, snapshot: Snapshot, rng: np.random.Generator) -> tuple[Goal, ...]:
        h = snapshot.held
        prim: Primitive | None = None
        if self.sequence and rng.random() < self.params.exploit:
            lt = self.learned()
            if lt.mov >= 1 and h != lt.mov:
                prim = Primitive(CAPTURE, lt.mov)
            elif lt.mov == 0 and h != 0:
                prim = Primitive(RELEASE)
            elif lt.wrt != h and lt.distance_mm is not None:
                prim = Primitive(TOWARD, lt.wrt, lt.distance_mm)
        if prim is None:
            prim = self.prims[random_primitive(self.prims, h, rng)]
        self.current = prim
        return prim.goals(h)

    def reward(self, t: float, snapshot: Snapshot) -> None:
        self.sequence.append((self.current, snapshot))

    def learned(self) -> LearnedTask:
        if not self.sequence:
            return LearnedTask(mov=0, wrt=1, distance_mm=None, probability=0.0)
        prim, last = self.sequence[-1]
        mov = _mov_of(prim, last)
        wrt = 0
        for kind in (TOWARD, FACE):
            for p, s in reversed(self.sequence):
                if p is not None and p.kind == kind and s.held == mov and p.ball != mov:
                    wrt = p.ball
                    break
            if wrt:
                break
        if wrt == 0:
            others = [j for j in range(1, self.n_balls + 1) if j != mov]
            wrt = min(others, key=lambda j: separation(last, mov, j))
        share = float(np.mean([_mov_of(p, s) == mov for p, s in self.sequence]))
        return LearnedTask(mov=mov, wrt=wrt, distance_mm=separation(last, mov, wrt),
                           probability=share)
