"""TAMER (Knox & Stone): learn a model H(s, a) of the human's reward, act greedily on it.

The state and the actions are those of :mod:`.tabular` and :mod:`.primitives`; ``H`` is a
table over (state, primitive), 0 at first. Each decision (one primitive, from one plan to
the next) occupies a time interval ``[t_k, t_{k+1})``. TAMER's *credit assignment*: a press
at time ``t`` was caused by what the robot did ``delay`` seconds earlier, with ``delay ~
Uniform(delay_min_s, delay_max_s)`` (TAMER's uniform 0.2-0.8 s window; the simulated
teachers' lognormal delay has median 0.35 s, 95 % below 0.68 s), so decision ``k``
receives credit

    c_k = |[t_k, t_{k+1}) ∩ [t - delay_max_s, t - delay_min_s]| / (delay_max_s - delay_min_s)

and is updated towards the press's reward 1 by a credit-weighted gradient step::

    H(s_k, a_k) <- H(s_k, a_k) + alpha * c_k * (1 - H(s_k, a_k))

TAMER learns only from feedback; with a single positive button that leaves every action
ever rewarded at ``H > 0`` for good, so ``silence_weight`` (0: TAMER as published) also
trains a decision that received no credit at all, once its window has passed, towards 0
with weight ``silence_weight`` (``H <- H + alpha * w * (0 - H)``). Actions are greedy on
``H`` (ties uniformly at random) with a random primitive with probability ``epsilon``.

TAMER is myopic (it maximises the predicted immediate human reward), so it relies on the
teacher rewarding each step; the learned task is read from its greedy policy run for 60 s
from the start layout (:func:`~.base.task_from_rollout`).

Parameters (:class:`TamerParams`) were chosen by the tuning run recorded in
``EVALUATION.md`` ("Tuning", :mod:`.tuning`): ``state`` in {held, held+faced,
held+faced+bins} x ``epsilon`` in {0.1, 0.3} x ``silence_weight`` in {0, 0.2} (``alpha``
0.5 and the 0.2-0.8 s window fixed), 20 episodes each with the shaping teacher (tuning
seed 99, not the evaluation's), the best three again on 40 more. Chosen: ``state =
"held", epsilon = 0.3, silence_weight = 0.2`` (10/60 successes; TAMER as published,
``silence_weight = 0``: 2/60).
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

__all__ = ["TamerLearner", "TamerParams"]


@dataclass(frozen=True)
class TamerParams:
    """Parameters of :class:`TamerLearner` (tuned: module docstring).

    Parameters
    ----------
    alpha : float, default 0.5
        Step size of the reward model's update, in (0, 1].
    epsilon : float, default 0.3
        Probability of a random primitive, in [0, 1].
    delay_min_s, delay_max_s : float, default 0.2, 0.8
        The credit window: a press at ``t`` credits what happened in
        ``[t - delay_max_s, t - delay_min_s]`` (uniform density), ``0 <= min < max <= 10``.
    silence_weight : float, default 0.2
        Weight of the 0 target for a decision that received no credit (0: learn only from
        presses, as TAMER), in [0, 1].
    state : str, default "held"
        The state encoding (:mod:`.tabular`).
    face_tolerance_deg : float, default 20.0
        "Faced" threshold of the state encodings with F.
    """

    alpha: float = 0.5
    epsilon: float = 0.3
    delay_min_s: float = 0.2
    delay_max_s: float = 0.8
    silence_weight: float = 0.2
    state: str = "held"
    face_tolerance_deg: float = 20.0

    def __post_init__(self) -> None:
        check_params(self, {
            "alpha": ("(]", 0.0, 1.0), "epsilon": ("[]", 0.0, 1.0),
            "delay_min_s": ("[)", 0.0, 10.0), "delay_max_s": ("(]", 0.0, 10.0),
            "silence_weight": ("[]", 0.0, 1.0), "state": ("state", 0, 0),
            "face_tolerance_deg": ("()", 0.0, 180.0)})
        if self.delay_max_s <= self.delay_min_s:
            raise ValueError(f"TamerParams.delay_max_s must be > delay_min_s "
                             f"({self.delay_min_s!r}), got {self.delay_max_s!r}")


@dataclass
class _Decision:
    t0: float
    t1: float          # end (inf while it is the current one)
    state: tuple[int, ...]
    action: int
    credit: float = 0.0


class TamerLearner:
    """TAMER with a tabular reward model (module docstring).

    Parameters
    ----------
    world_params : WorldParams
    params : TamerParams, optional
    """

    name = "tamer"

    def __init__(self, world_params: WorldParams, params: TamerParams | None = None) -> None:
        self.params = params if params is not None else TamerParams()
        if not isinstance(self.params, TamerParams):
            raise TypeError(f"params must be TamerParams, got {type(self.params).__name__}")
        self.table = TabularPolicy(world_params, self.params.state,
                                   self.params.face_tolerance_deg)
        self._open: list[_Decision] = []   # decisions a future press may still credit

    def start(self, snapshot: Snapshot) -> None:
        self.table.start(snapshot)
        self._open = []

    def plan(self, t: float, snapshot: Snapshot, rng: np.random.Generator) -> tuple[Goal, ...]:
        p, tab = self.params, self.table
        if self._open:
            self._open[-1].t1 = t
        self._close(t)
        s = tab.state(snapshot)
        if rng.random() < p.epsilon:
            a = random_primitive(tab.prims, snapshot.held, rng)
        else:
            a = tab.greedy(s, snapshot.held, rng)[0]
        tab.row(s)
        self._open.append(_Decision(t, np.inf, s, a))
        return tab.prims[a].goals(snapshot.held)

    def reward(self, t: float, snapshot: Snapshot) -> None:
        p = self.params
        lo, hi = t - p.delay_max_s, t - p.delay_min_s
        width = p.delay_max_s - p.delay_min_s
        for d in self._open:
            c = max(0.0, min(d.t1, hi) - max(d.t0, lo)) / width
            if c > 0.0:
                # H(s, a) += alpha c (1 - H(s, a))
                h = self.table.row(d.state)
                h[d.action] += p.alpha * c * (1.0 - h[d.action])
                d.credit += c

    def _close(self, t: float) -> None:
        """Decisions whose credit window has passed: no press can reach them any more."""
        p = self.params
        keep: list[_Decision] = []
        for d in self._open:
            if d.t1 + p.delay_max_s < t:
                if d.credit == 0.0 and p.silence_weight > 0.0:
                    h = self.table.row(d.state)
                    h[d.action] += p.alpha * p.silence_weight * (0.0 - h[d.action])
            else:
                keep.append(d)
        self._open = keep

    def policy_goals(self, snapshot: Snapshot) -> tuple[Goal, ...]:
        return self.table.policy_goals(snapshot)

    def learned(self) -> LearnedTask:
        return self.table.learned()
