"""A teacher with other mechanics than every other one here: ``glance``.

Every teacher of :mod:`.teachers` and :mod:`.human_teachers` shares one press mechanic
(decide at the first step a reward is due, a final on entering the target and then every
``final_refractory_s``, progress measured from the last reward). The teachers a model is
judged on are written by other people, who will not share it. This one is a probe of that:
the same facts about people, put together differently.

- It **glances** at the robot every ``glance_s`` and judges what it sees then (a person does
  not judge every 50 ms step): its presses come later after the moment than the reaction
  delay alone.
- It rewards **improvement over the last** ``window_s`` (``improve_mm`` or more, for the
  shaped quantity: the robot's distance to Mov while reaching, ``|dist(Mov, WRT) - d|``
  otherwise), not progress beyond the best so far: a robot that backs off and comes back is
  rewarded for coming back (Thomaz & Breazeal: people reward what looks like improvement).
- While the task is done it presses **again and again** (``p_target`` per glance: "good,
  good!"), instead of once per visit and then every few seconds.
- It rewards facing Mov while reaching for it, not facing WRT while placing (``face_wrt``).
- It presses for nothing now and then (``stray_per_glance``), double-taps (``p_double``),
  and stays silent on a share of deserved rewards (``1 - p_improve``, ``1 - p_face``, ...).
- It stops after ``finals_to_stop`` presses at the target, or when its patience runs out.

The numbers are plain guesses about people in the ranges of the module docstring of
:mod:`.human_teachers` (silence 0.1-0.4, a stray press about every 25 s, a tolerance of
45 mm), none chosen with any learner in view. The teacher is deterministic given its
``rng`` and records each landed press as :class:`~.teachers.Press`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import bearings, distances, separation
from ..snapshot import Snapshot
from ..task import Task, _is_int
from .teachers import (
    AT_TARGET,
    CAPTURED_MOV,
    CLOSER_TO_MOV,
    CLOSER_TO_TARGET,
    FACED_MOV,
    FACED_WRT,
    Press,
    _finite,
    _Teacher,
    _validate,
)

__all__ = ["GlanceParams", "GlanceTeacher"]

STRAY = "stray"             # as human_teachers.STRAY: a press unrelated to the robot
DOUBLE_TAP = "double tap"   # as human_teachers.DOUBLE_TAP

_P = (_finite(0.0, True, 1.0, True), "a probability in [0, 1]")
_POS = (_finite(0.0, False), "a finite number > 0")
_RULES: dict[str, tuple[Any, str]] = {
    "glance_s": _POS, "window_s": _POS, "improve_mm": _POS, "tolerance_mm": _POS,
    "face_on_deg": (_finite(0.0, False, 180.0, False), "a number in (0, 180)"),
    "face_off_deg": (_finite(0.0, False, 180.0, False), "a number in (0, 180)"),
    "p_improve": _P, "p_face": _P, "p_capture": _P, "p_target": _P,
    "stray_per_glance": _P, "p_double": _P,
    "double_gap_min_s": _POS, "double_gap_max_s": _POS,
    "delay_median_s": _POS, "delay_sigma": (_finite(0.0, True), "a finite number >= 0"),
    "delay_min_s": _POS, "delay_max_s": _POS, "min_gap_s": (_finite(0.0, True),
                                                           "a finite number >= 0"),
    "finals_to_stop": (lambda v: _is_int(v) and v >= 1, "an int >= 1"),
    "patience_s": _POS,
    "face_wrt": (lambda v: isinstance(v, bool), "True or False"),
}


@dataclass(frozen=True)
class GlanceParams:
    """Parameters of :class:`GlanceTeacher` (module docstring).

    Parameters
    ----------
    glance_s : float, default 0.5
        How often the teacher judges what the robot is doing (s).
    window_s : float, default 1.5
        Improvement is judged against the shaped quantity this long ago.
    improve_mm : float, default 60.0
        The improvement over ``window_s`` that deserves a reward.
    tolerance_mm : float, default 45.0
        The task is done when ``|dist(Mov, WRT) - distance_mm| <= tolerance_mm`` (Mov held,
        or nothing held for the robot itself).
    face_on_deg, face_off_deg : float, default 20.0, 35.0
        The robot faces a ball at ``|bearing| < face_on_deg``; it has to look away past
        ``face_off_deg`` before facing deserves a reward again.
    face_wrt : bool, default False
        Also reward facing WRT while placing.
    p_improve, p_face, p_capture, p_target : float, default 0.7, 0.6, 0.9, 0.35
        Probability of a press when a reward is deserved (per glance at the target).
    stray_per_glance : float, default 0.02
        Probability of a press for nothing, per glance.
    p_double : float, default 0.1
        Probability that a press is followed by a second one
        ``Uniform(double_gap_min_s, double_gap_max_s)`` later.
    delay_median_s, delay_sigma : float, default 0.35, 0.4
        Lognormal reaction delay from a glance's decision to the press, clipped to
        ``[delay_min_s, delay_max_s]`` (default 0.15, 3.0).
    min_gap_s : float, default 0.1
        A press due sooner than this after the last one is not pressed.
    finals_to_stop : int, default 3
        Satisfied after this many presses at the target.
    patience_s : float, default 900.0
        Gives up after this long.
    """

    glance_s: float = 0.5
    window_s: float = 1.5
    improve_mm: float = 60.0
    tolerance_mm: float = 45.0
    face_on_deg: float = 20.0
    face_off_deg: float = 35.0
    face_wrt: bool = False
    p_improve: float = 0.7
    p_face: float = 0.6
    p_capture: float = 0.9
    p_target: float = 0.35
    stray_per_glance: float = 0.02
    p_double: float = 0.1
    double_gap_min_s: float = 0.12
    double_gap_max_s: float = 0.35
    delay_median_s: float = 0.35
    delay_sigma: float = 0.4
    delay_min_s: float = 0.15
    delay_max_s: float = 3.0
    min_gap_s: float = 0.1
    finals_to_stop: int = 3
    patience_s: float = 900.0

    def __post_init__(self) -> None:
        _validate(self, _RULES)
        for lo, hi in (("face_on_deg", "face_off_deg"), ("double_gap_min_s", "double_gap_max_s"),
                       ("delay_min_s", "delay_max_s")):
            if not getattr(self, lo) < getattr(self, hi):
                raise ValueError(f"GlanceParams.{lo} must be < {hi}, got "
                                 f"{getattr(self, lo)!r} and {getattr(self, hi)!r}")


_REACH, _PLACE, _WRONG = "reach", "place", "wrong"


class GlanceTeacher(_Teacher):
    """A person who glances, rewards recent improvement and repeats "good" at the target.

    See the module docstring. Implements :class:`~.teachers.Teacher`.

    Parameters
    ----------
    task : Task
        The task being taught.
    rng : numpy.random.Generator
        Source of every random choice (delays, silences, stray presses, double taps).
    params : GlanceParams, optional
        Defaults to ``GlanceParams()``.
    """

    name = "glance"
    params_type = GlanceParams

    def __init__(self, task: Task, rng: np.random.Generator,
                 params: GlanceParams | None = None) -> None:
        params = GlanceParams() if params is None else params
        if not isinstance(params, GlanceParams):
            raise TypeError(f"params must be GlanceParams, got {type(params).__name__}")
        super().__init__(task, rng)
        self.params = params
        self._next_glance = -math.inf
        self._history: list[tuple[float, str, float]] = []   # (t, phase, value) per glance
        self._queue: list[tuple[float, str, float]] = []     # (due, reason, decided_at)
        self._finals = 0
        self._phase: str | None = None
        self._looked_away = True
        self._held: int | None = None

    def observe(self, t: float, snap: Snapshot) -> bool:
        """Watch the world at time ``t`` (s); ``True`` if a press lands now."""
        t = self._tick(t, snap)
        if self._satisfied:
            return False
        p = self.params
        if t - self._t_first >= p.patience_s:
            self._queue.clear()
            self._gave_up = self._satisfied = True
            self._finished_at = t
            return False
        landed = self._land(t)
        if self._satisfied:
            return landed
        self._watch_capture(t, snap)
        if t >= self._next_glance:
            self._next_glance = t + p.glance_s
            self._glance(t, snap)
        return landed

    # -- internals -------------------------------------------------------------------------
    def _land(self, t: float) -> bool:
        due = [q for q in self._queue if q[0] <= t]
        if not due:
            return False
        self._queue = [q for q in self._queue if q[0] > t]
        landed = False
        for _, reason, decided in due:
            last = self._records[-1].t if self._records else -math.inf
            if landed or t - last < self.params.min_gap_s:
                continue
            self._records.append(Press(t, reason, decided, reason))
            landed = True
            self._finals += reason == AT_TARGET
        if self._finals >= self.params.finals_to_stop:
            self._queue.clear()
            self._satisfied = True
            self._finished_at = t
        return landed

    def _press(self, t: float, reason: str) -> None:
        p, rng = self.params, self._rng
        delay = float(np.clip(rng.lognormal(math.log(p.delay_median_s), p.delay_sigma),
                              p.delay_min_s, p.delay_max_s))
        self._queue.append((t + delay, reason, t))
        if rng.random() < p.p_double:
            gap = rng.uniform(p.double_gap_min_s, p.double_gap_max_s)
            self._queue.append((t + delay + gap, DOUBLE_TAP, t))

    def _watch_capture(self, t: float, snap: Snapshot) -> None:
        mov = self._task.mov
        if self._held is not None and mov >= 1 and snap.held == mov != self._held \
                and self._rng.random() < self.params.p_capture:
            self._press(t, CAPTURED_MOV)
        self._held = snap.held

    def _glance(self, t: float, snap: Snapshot) -> None:
        p, task, rng = self.params, self._task, self._rng
        if task.mov >= 1 and snap.held != task.mov:
            # reaching for Mov, whatever else the robot carries
            phase, value = _REACH, float(distances(snap)[task.mov - 1])
            face = task.mov
        elif task.mov == 0 and snap.held != 0:
            phase, value, face = _WRONG, 0.0, 0
        else:
            phase = _PLACE
            value = abs(separation(snap, task.mov, task.wrt) - task.distance_mm)
            face = task.wrt if p.face_wrt else 0
        if phase != self._phase:
            self._phase, self._looked_away = phase, True
        if face:
            theta = abs(float(bearings(snap)[face - 1]))
            if theta < math.radians(p.face_on_deg) and self._looked_away:
                self._looked_away = False
                if rng.random() < p.p_face:
                    self._press(t, FACED_MOV if phase == _REACH else FACED_WRT)
            elif theta > math.radians(p.face_off_deg):
                self._looked_away = True
        self._history.append((t, phase, value))
        if phase == _PLACE and value <= p.tolerance_mm:
            if rng.random() < p.p_target:
                self._press(t, AT_TARGET)
        elif phase != _WRONG:
            # the glance about window_s ago (within half a glance), in the same phase
            then = [h for h in self._history
                    if abs(t - p.window_s - h[0]) <= 0.5 * p.glance_s + 1e-9 and h[1] == phase]
            if then and then[0][2] - value >= p.improve_mm and rng.random() < p.p_improve:
                self._press(t, CLOSER_TO_MOV if phase == _REACH else CLOSER_TO_TARGET)
                # the improvement is rewarded: the next one is judged from here on
                self._history = [(t, phase, value)]
        self._history = [h for h in self._history if h[0] >= t - p.window_s - p.glance_s]
        if rng.random() < p.stray_per_glance:
            self._press(t, STRAY)

    def __repr__(self) -> str:
        return f"GlanceTeacher(task={self._task!r}, presses={len(self._records)})"
