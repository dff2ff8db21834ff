"""The discretised room shared by the tabular policy learners (Q-learning, TAMER).

States (``state`` parameter, from a :class:`~bayesteach.snapshot.Snapshot`):

``"held"``            ``(H,)``: the held ball (0: none). 4 states with 3 balls.
``"held+faced"``      ``(H, F)``: also the free ball faced within ``face_tolerance_deg``
                      (0: none). 16 states.
``"held+faced+bins"`` ``(H, F, b_1..b_B)``: also, for every ball ``j``, the bin of the
                      separation of the moved thing (the held ball, else the robot) from
                      ``j``: ``< 250``, ``< 500``, ``< 800``, ``>= 800`` mm (-1 for the held
                      ball itself). 1,024 states.

Actions are the primitives of :mod:`.primitives` (40 with 3 balls), masked to the valid
ones. Values live in a dict ``state -> (A,) ndarray`` created at zero on first visit.

:class:`TabularPolicy` is what both learners share: the table, greedy choice (random tie
breaks while teaching, the first best while reading the policy), and the reading of the
learned task from a greedy rollout from the start layout
(:func:`~bayesteach.baselines.base.rollout_policy`, :func:`~.base.task_from_rollout`),
cached while the greedy choice of every visited state is unchanged.
"""

from __future__ import annotations

import numpy as np

from ..models import LearnedTask
from ..snapshot import Snapshot
from ..world.controller import Goal
from ..world.physics import WorldParams, WorldState
from .base import rollout_policy, task_from_rollout
from .primitives import faced_ball, mover_separations, primitive_set, valid_mask

__all__ = ["BIN_EDGES_MM", "TabularPolicy", "encode_state"]

#: separation bin edges (mm) of the ``held+faced+bins`` state
BIN_EDGES_MM = (250.0, 500.0, 800.0)


def encode_state(snap: Snapshot, features: str, face_tolerance_deg: float) -> tuple[int, ...]:
    """The discrete state of ``snap`` (module docstring)."""
    if features == "held":
        return (snap.held,)
    f = faced_ball(snap, face_tolerance_deg)
    if features == "held+faced":
        return (snap.held, f)
    seps = mover_separations(snap)[1:]
    bins = np.searchsorted(BIN_EDGES_MM, seps, side="right")
    if snap.held:
        bins[snap.held - 1] = -1
    return (snap.held, f, *(int(b) for b in bins))


class TabularPolicy:
    """A value table over (discrete state, primitive) and the policy it implies.

    Parameters
    ----------
    world_params : WorldParams
    features : str
        The state encoding (module docstring).
    face_tolerance_deg : float
        "Faced" threshold of the state encoding.
    policy_horizon_s : float
        How long the greedy rollout that reads the learned task runs (s).
    """

    def __init__(self, world_params: WorldParams, features: str, face_tolerance_deg: float,
                 policy_horizon_s: float = 60.0) -> None:
        self.world_params = world_params
        self.features = features
        self.face_tolerance_deg = face_tolerance_deg
        self.policy_horizon_s = policy_horizon_s
        self.prims = primitive_set(world_params.n_balls)
        self._masks = {h: valid_mask(self.prims, h) for h in range(world_params.n_balls + 1)}
        self.values: dict[tuple[int, ...], np.ndarray] = {}
        self._start: WorldState | None = None
        self._cache: tuple[object, LearnedTask] | None = None

    # -- the table -------------------------------------------------------------------------
    def state(self, snap: Snapshot) -> tuple[int, ...]:
        return encode_state(snap, self.features, self.face_tolerance_deg)

    def row(self, s: tuple[int, ...]) -> np.ndarray:
        """The values of state ``s`` (created at zero), to read and update in place."""
        v = self.values.get(s)
        if v is None:
            v = self.values[s] = np.zeros(len(self.prims))
        return v

    def mask(self, held: int) -> np.ndarray:
        return self._masks[held]

    def best_value(self, s: tuple[int, ...], held: int) -> float:
        """``max_a V(s, a)`` over the valid primitives (0 for an unvisited state)."""
        v = self.values.get(s)
        return 0.0 if v is None else float(v[self._masks[held]].max())

    def greedy(self, s: tuple[int, ...], held: int,
               rng: np.random.Generator | None = None) -> tuple[int, bool]:
        """``(index, informed)``: the best valid primitive; ties broken by ``rng`` (uniformly)
        or, without one, by the fixed order. ``informed``: the best value beats some other
        valid one (the choice is not a tie among all)."""
        ok = self._masks[held]
        v = self.values.get(s)
        if v is None:
            idx = np.flatnonzero(ok)
            informed = False
        else:
            vv = np.where(ok, v, -np.inf)
            m = vv.max()
            idx = np.flatnonzero(vv == m)
            informed = bool(len(idx) < ok.sum())
        if rng is None or len(idx) == 1:
            return int(idx[0]), informed
        return int(idx[int(rng.integers(len(idx)))]), informed

    # -- the greedy policy -----------------------------------------------------------------
    def start(self, snap: Snapshot) -> None:
        self._start = WorldState(robot=snap.robot, balls=snap.balls, held=snap.held)
        self._cache = None

    def policy_step(self, snap: Snapshot) -> tuple[tuple[Goal, ...], bool]:
        a, informed = self.greedy(self.state(snap), snap.held)
        return self.prims[a].goals(snap.held), informed

    def policy_goals(self, snap: Snapshot) -> tuple[Goal, ...]:
        return self.policy_step(snap)[0]

    def _signature(self) -> object:
        return tuple(sorted((s, self.greedy(s, s[0])) for s in self.values))

    def learned(self) -> LearnedTask:
        """The task the greedy policy performs from the start layout (cached)."""
        if self._start is None:
            raise RuntimeError("start() was not called")
        sig = self._signature()
        if self._cache is not None and self._cache[0] == sig:
            return self._cache[1]
        ro = rollout_policy(self.policy_step, self._start, self.world_params,
                            horizon_s=self.policy_horizon_s)
        lt = task_from_rollout(ro)
        self._cache = (sig, lt)
        return lt
