"""Counting what the robot was doing at each press ([13]-[15]: counts, no inference).

At every press the learner notes, in the snapshot at the press:

- ``H``, the held ball;
- the *faced* ball (:func:`~.primitives.faced_ball`, ``face_tolerance_deg``);
- the *approached* ball: the ball (other than ``H``) whose separation from the moved thing
  (the held ball, else the robot) changed most since the previous press, if by at least
  ``min_change_mm`` and ``H`` is the same as then (getting "closer to the target
  separation" can mean moving away from WRT, so the size of the change counts, not its
  sign);
- the ball the executing primitive is about (``face j`` / ``capture j`` / ``toward j``);
- the separations of the moved thing from every ball.

Each press is one unit of *votes*, split equally among the balls it is about (faced,
approached, the primitive's ball; a ball named twice gets two shares):

- a press with nothing held votes 1 for ``Mov = 0`` (the robot itself is being moved) and
  its unit among ``Mov = j`` for the balls it is about, and likewise for ``WRT`` under
  ``Mov = 0``;
- a press holding ball ``h`` votes ``held_weight`` for ``Mov = h``, and its unit for
  ``WRT`` under ``Mov = h`` among the balls it is about.

The task is the argmax of the counts: ``Mov*`` with the most votes (ties: the smaller id,
so 0 wins a tie: until some press comes with a ball held the robot reads "move yourself"),
``WRT*`` with the most votes under ``Mov*`` (no votes: the ball nearest to Mov), and the
distance from the separations ``dist(Mov*, WRT*)`` at the presses with ``H = Mov*``:
a histogram of ``bin_mm`` bins, the fullest bin (ties: the one of the latest press), the
mean of its separations. ``probability`` is the vote share of ``Mov*`` times that of
``WRT*``.

Exploration: *proportional to counts*. Every press also counts the primitive executing
when it arrived, per held ball: ``n[H, a]``. A plan is a random primitive
(:func:`~.primitives.random_primitive`) with probability ``epsilon``, else primitive
``a`` with probability proportional to ``n[H, a] + pseudo_count`` over the valid ones.

Parameters (:class:`CountingParams`) were chosen by the tuning run recorded in
``EVALUATION.md`` ("Tuning", :mod:`.tuning`): ``epsilon`` in {0.1, 0.3, 0.6, 0.9} x
``pseudo_count`` in {0.1, 1} x ``held_weight`` in {1, 2}, 20 episodes each with the shaping
teacher (tuning seed 99, not the evaluation's), the best three again on 40 more. Chosen:
``epsilon = 0.1, pseudo_count = 0.1, held_weight = 2`` (45/60 successes; runner-up
``epsilon = 0.6, pseudo_count = 1``: 44/60, slower).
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
from .primitives import (
    RELEASE,
    Primitive,
    faced_ball,
    mover_separations,
    primitive_set,
    random_primitive,
    valid_mask,
)

__all__ = ["CountingLearner", "CountingParams"]


@dataclass(frozen=True)
class CountingParams:
    """Parameters of :class:`CountingLearner` (tuned: module docstring).

    Parameters
    ----------
    epsilon : float, default 0.1
        Probability of a random primitive instead of one drawn by counts, in [0, 1].
    pseudo_count : float, default 0.1
        Added to every valid primitive's count when drawing by counts, in (0, 100].
    held_weight : float, default 2.0
        Votes for ``Mov = h`` of one press while holding ``h``, in (0, 100].
    face_tolerance_deg : float, default 20.0
        A ball is *faced* when ``|Θ| <`` this, in (0, 180).
    min_change_mm : float, default 30.0
        Smallest change of separation that makes a ball *approached*, in (0, 10000).
    bin_mm : float, default 50.0
        Width of the distance histogram's bins, in (0, 10000).
    """

    epsilon: float = 0.1
    pseudo_count: float = 0.1
    held_weight: float = 2.0
    face_tolerance_deg: float = 20.0
    min_change_mm: float = 30.0
    bin_mm: float = 50.0

    def __post_init__(self) -> None:
        check_params(self, {
            "epsilon": ("[]", 0.0, 1.0), "pseudo_count": ("(]", 0.0, 100.0),
            "held_weight": ("(]", 0.0, 100.0), "face_tolerance_deg": ("()", 0.0, 180.0),
            "min_change_mm": ("()", 0.0, 1e4), "bin_mm": ("()", 0.0, 1e4)})


class CountingLearner:
    """The counting baseline (module docstring).

    Parameters
    ----------
    world_params : WorldParams
    params : CountingParams, optional
    """

    name = "counting"

    def __init__(self, world_params: WorldParams, params: CountingParams | None = None) -> None:
        self.params = params if params is not None else CountingParams()
        if not isinstance(self.params, CountingParams):
            raise TypeError(f"params must be CountingParams, got {type(self.params).__name__}")
        b = world_params.n_balls
        self.n_balls = b
        self.prims = primitive_set(b)
        self._masks = {h: valid_mask(self.prims, h) for h in range(b + 1)}
        self._index = {p: i for i, p in enumerate(self.prims)}
        self.reset()

    def reset(self) -> None:
        b = self.n_balls
        self.mov_votes = np.zeros(b + 1)               # (B+1,) votes for Mov = 0..B
        self.wrt_votes = np.zeros((b + 1, b + 1))      # (B+1, B+1) [Mov, WRT]
        self.prim_counts = np.zeros((b + 1, len(self.prims)))  # n[H, a]
        self.press_snaps: list[Snapshot] = []
        self._prev: Snapshot | None = None
        self.current: Primitive | None = None   # the primitive being executed (plan sets it)

    # -- the learner protocol -------------------------------------------------------------
    def start(self, snapshot: Snapshot) -> None:
        self.reset()
        self._prev = snapshot

    def plan(self, t: float, snapshot: Snapshot, rng: np.random.Generator) -> tuple[Goal, ...]:
        p, h = self.params, snapshot.held
        if rng.random() < p.epsilon:
            a = random_primitive(self.prims, h, rng)
        else:
            w = np.where(self._masks[h], self.prim_counts[h] + p.pseudo_count, 0.0)
            a = int(rng.choice(len(w), p=w / w.sum()))
        self.current = self.prims[a]
        return self.prims[a].goals(h)

    def reward(self, t: float, snapshot: Snapshot) -> None:
        p, h = self.params, snapshot.held
        about = self._about(snapshot)
        if h == 0:
            self.mov_votes[0] += 1.0
            for j in about:
                self.mov_votes[j] += 1.0 / len(about)
                self.wrt_votes[0, j] += 1.0 / len(about)
        else:
            self.mov_votes[h] += p.held_weight
            for j in about:
                self.wrt_votes[h, j] += 1.0 / len(about)
        a = self._index.get(self.current)
        if a is not None:
            self.prim_counts[h, a] += 1.0
        self.press_snaps.append(snapshot)
        self._prev = snapshot

    def _about(self, snap: Snapshot) -> list[int]:
        """The balls a press is about (faced, approached, the primitive's), with repeats."""
        p, h = self.params, snap.held
        out = []
        f = faced_ball(snap, p.face_tolerance_deg)
        if f:
            out.append(f)
        prev = self._prev
        if prev is not None and prev.held == h:
            change = np.abs(mover_separations(snap) - mover_separations(prev))
            change[0] = 0.0
            if h:
                change[h] = 0.0
            j = int(np.argmax(change))
            if change[j] >= p.min_change_mm:
                out.append(j)
        cur = self.current
        if cur is not None and cur.kind != RELEASE and cur.ball != h:
            out.append(cur.ball)
        return out

    def learned(self) -> LearnedTask:
        votes = self.mov_votes
        if not self.press_snaps:
            return LearnedTask(mov=0, wrt=1, distance_mm=None, probability=0.0)
        mov = int(np.argmax(votes))        # ties: the smaller id
        w = self.wrt_votes[mov].copy()
        w[mov] = -np.inf
        last = self.press_snaps[-1]
        if w.max() > 0:
            w[0] = -np.inf
            wrt = int(np.argmax(w))
        else:
            others = [j for j in range(1, self.n_balls + 1) if j != mov]
            wrt = min(others, key=lambda j: separation(last, mov, j))
        seps = [separation(s, mov, wrt) for s in self.press_snaps if s.held == mov]
        d = self._mode_distance(seps)
        total_w = float(self.wrt_votes[mov].sum())
        share_wrt = self.wrt_votes[mov, wrt] / total_w if total_w > 0 else 0.0
        prob = float(votes[mov] / votes.sum() * share_wrt)
        return LearnedTask(mov=mov, wrt=wrt, distance_mm=d, probability=prob)

    def _mode_distance(self, seps: list[float]) -> float | None:
        """Mean of the fullest ``bin_mm`` bin (ties: the bin of the latest separation)."""
        if not seps:
            return None
        bins = np.floor(np.asarray(seps) / self.params.bin_mm).astype(int)
        vals, counts = np.unique(bins, return_counts=True)
        full = set(vals[counts == counts.max()].tolist())
        pick = next(b for b in bins[::-1] if b in full)
        return float(np.mean(np.asarray(seps)[bins == pick]))
