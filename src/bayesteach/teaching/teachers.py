"""Simulated teachers: when a person watching the robot presses the spacebar, and why.

The paper's teachers (section VII) *shaped* the task: roughly, the first presses showed the
robot that it should move ball 1 (facing it, getting closer, capturing it), the next ones
that it should move ball 1 to ball 2, and the last ones refined the distance; nine presses
over three to seven minutes. ``shared/spec/model.md`` names what a press can mean: *final*
(the task is done), *attention* (the robot faces the relevant ball) and *distance* (it got
closer to it). The teachers here produce exactly those kinds of presses, from the true
:class:`Task`, watching the world one :class:`~bayesteach.snapshot.Snapshot` at a time.

Three teachers, picked by name from :data:`TEACHERS`:

``"shaping"`` (:class:`ShapingTeacher`, :class:`ShapingParams`)
    Rewards facing, approaching and capturing Mov, then facing WRT and carrying Mov towards
    the target separation, then (repeatedly) the finished task.
``"final-only"`` (:class:`FinalOnlyTeacher`, :class:`FinalOnlyParams`)
    Rewards only the finished task.
``"noisy"`` (:class:`NoisyTeacher`, :class:`NoisyParams`)
    The shaping teacher with silence (probability ``mu``) and mistaken presses
    (probability ``epsilon``), after the simulated teachers of B-Pref ("mistake") and
    SABL (epsilon/mu).

Six more teachers, modelled on what people teaching with a button do (silence, mistakes,
double taps, stray presses, late presses, a rising bar, milestones only), are in
:mod:`bayesteach.teaching.human_teachers` (``HUMAN_TEACHERS``), built on these classes.

Every teacher is a small state machine driven by :meth:`Teacher.observe`, called once per
simulation step with increasing times. Common mechanics (class :class:`ButtonParams`):

*Decision and press.* At a step ``t0`` where a reward is due, the teacher *decides* to
press; the press *lands* at the first step ``t >= t0 + delay``, with a human reaction delay
``delay ~ LogNormal(log(delay_median_s), delay_sigma)`` drawn per press from the ``rng``.
:meth:`Teacher.observe` returns ``True`` at the step where the press lands; that step's
time is the press time. While a press is pending nothing new is decided, and no decision
is taken within ``min_gap_s`` of the previous press, so two presses are always more than
``min_gap_s`` apart.

*Target visits (the final reward).* The robot is *at the target* when the task is achieved
(:meth:`Task.achieved` with ``tolerance_mm``). A *visit* begins when it becomes at the
target and ends when Mov is no longer held (for Mov = 0: something is held) or
``|separation - distance_mm| > tolerance_mm + target_hysteresis_mm``. A final reward
("at target separation") is due when the robot is at the target and either no final
reward has been decided during this visit or ``final_refractory_s`` have passed since the
last one. Each final press is therefore a separate *occasion*: the robot arrived (or came
back), or it stayed there across the refractory period. During a visit no other reward is
given (the robot is not praised for "getting closer" while it waits at the target).

*Stopping.* The teacher is :attr:`~Teacher.satisfied` once ``finals_to_stop`` final presses
have landed. At the first step with ``t - t_first >= patience_s`` (``t_first``: the time
of the first :meth:`~Teacher.observe` call) it gives up: ``satisfied`` and ``gave_up``
both become ``True`` and a press still pending is dropped. A satisfied teacher never
presses again.

All teachers are deterministic given the ``rng`` they are built with; every random draw
goes through it.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ..geometry import bearings, distances, separation
from ..registry import Registry
from ..snapshot import Snapshot
from ..task import Task, _is_int, _is_real

__all__ = [
    "ButtonParams",
    "Decision",
    "FinalOnlyParams",
    "FinalOnlyTeacher",
    "NoisyParams",
    "NoisyTeacher",
    "Press",
    "REASONS",
    "ShapingParams",
    "ShapingTeacher",
    "TEACHERS",
    "Task",
    "Teacher",
]

log = logging.getLogger(__name__)

# Why a press was given (the ``reason`` of :class:`Press`); model.md's signal types in [].
FACED_MOV = "faced Mov"                      # [attention] rel = Mov
CLOSER_TO_MOV = "closer to Mov"              # [distance]  rel = Mov
CAPTURED_MOV = "captured Mov"                # the moment H becomes Mov
FACED_WRT = "faced WRT"                      # [attention] rel = WRT
CLOSER_TO_TARGET = "closer to target separation"  # |dist(Mov, WRT) - d| went down
AT_TARGET = "at target separation"           # [final]
MISTAKE = "mistake"                          # noisy teacher: a press at a wrong moment
REASONS = (FACED_MOV, CLOSER_TO_MOV, CAPTURED_MOV, FACED_WRT, CLOSER_TO_TARGET, AT_TARGET,
           MISTAKE)

# Time comparisons allow this much rounding (s): with t = k * dt, ``t - t'`` is inexact.
_T_EPS = 1e-9

# Outcomes of a decision (:class:`Decision`).
PRESSED, SILENT, MISTAKEN = "press", "silent", "mistake"


# --------------------------------------------------------------------------------------
# Parameters, validated in one place
# --------------------------------------------------------------------------------------


def _finite(lo: float, lo_ok: bool, hi: float = math.inf, hi_ok: bool = False):
    def check(v: object) -> bool:
        if not _is_real(v) or math.isnan(v):
            return False
        above = v >= lo if lo_ok else v > lo
        below = v <= hi if hi_ok else v < hi
        return bool(above and below)
    return check


_RULES = {
    # name: (check, what it must be)
    "tolerance_mm": (_finite(0.0, False), "a finite number > 0"),
    "target_hysteresis_mm": (_finite(0.0, True), "a finite number >= 0"),
    "final_refractory_s": (_finite(0.0, True), "a finite number >= 0"),
    "finals_to_stop": (lambda v: _is_int(v) and v >= 1, "an int >= 1"),
    "patience_s": (lambda v: _is_real(v) and v > 0, "a number > 0 (inf: never give up)"),
    "min_gap_s": (_finite(0.0, True), "a finite number >= 0"),
    "delay_median_s": (_finite(0.0, False), "a finite number > 0"),
    "delay_sigma": (_finite(0.0, True), "a finite number >= 0"),
    "face_tolerance_deg": (_finite(0.0, False, 180.0, False), "a number in (0, 180)"),
    "face_hysteresis_deg": (_finite(0.0, True, 180.0, False), "a number in [0, 180)"),
    "facing_presses_per_phase": (lambda v: _is_int(v) and v >= 0, "an int >= 0"),
    "progress_mm": (_finite(0.0, False), "a finite number > 0"),
    "progress_min_mm": (_finite(0.0, False), "a finite number > 0"),
    "closer_heading_deg": (_finite(0.0, False, 180.0, True), "a number in (0, 180]"),
    "relax_after_s": (lambda v: _is_real(v) and v > 0, "a number > 0 (inf: never relax)"),
    "reshape_after_drop": (lambda v: isinstance(v, bool), "a bool"),
    "shaping": (lambda v: isinstance(v, ShapingParams), "a ShapingParams"),
    "epsilon": (_finite(0.0, True, 1.0, True), "a probability in [0, 1]"),
    "mu": (_finite(0.0, True, 1.0, True), "a probability in [0, 1]"),
    "mistake_lag_min_s": (_finite(0.0, False), "a finite number > 0"),
    "mistake_lag_max_s": (_finite(0.0, False), "a finite number > 0"),
}


def _validate(params: Any, rules: Mapping[str, tuple[Any, str]] | None = None) -> None:
    """Check every field of a parameters dataclass against ``_RULES`` and the cross rules.

    ``rules`` adds rules (same form as ``_RULES``) for the fields of parameter classes
    defined elsewhere (``human_teachers``). Raises ``ValueError`` naming the first bad
    parameter.
    """
    cls = type(params).__name__
    table = _RULES if rules is None else {**_RULES, **rules}
    for f in fields(params):
        value = getattr(params, f.name)
        check, must = table[f.name]
        if not check(value):
            raise ValueError(f"{cls}.{f.name} must be {must}, got {value!r}")
    names = {f.name for f in fields(params)}
    if "face_hysteresis_deg" in names and \
            params.face_tolerance_deg + params.face_hysteresis_deg >= 180.0:
        raise ValueError(
            f"{cls}.face_hysteresis_deg: face_tolerance_deg + face_hysteresis_deg must be < 180,"
            f" got {params.face_tolerance_deg!r} + {params.face_hysteresis_deg!r}"
        )
    if "mistake_lag_max_s" in names and params.mistake_lag_max_s < params.mistake_lag_min_s:
        raise ValueError(
            f"{cls}.mistake_lag_max_s must be >= mistake_lag_min_s "
            f"({params.mistake_lag_min_s!r}), got {params.mistake_lag_max_s!r}"
        )


@dataclass(frozen=True)
class ButtonParams:
    """What every simulated teacher shares: the final reward, stopping, and the press.

    Parameters
    ----------
    tolerance_mm : float, default 30.0
        The task counts as done when ``|dist(Mov, WRT) - distance_mm| <= tolerance_mm``
        with Mov held.
    target_hysteresis_mm : float, default 10.0
        A visit to the target ends only when the error exceeds
        ``tolerance_mm + target_hysteresis_mm`` (or Mov is no longer held), so a robot
        sitting on the boundary is not "coming back" at every camera jitter.
    final_refractory_s : float, default 5.0
        While the robot stays at the target, the final reward is repeated at most every
        this many seconds (measured between decisions).
    finals_to_stop : int, default 2
        The teacher is satisfied once this many final presses have landed.
    patience_s : float, default 900.0
        The teacher gives up this many seconds after its first observation (``inf``:
        never).
    min_gap_s : float, default 1.5
        No decision within this many seconds of the previous press, so presses are always
        more than ``min_gap_s`` apart.
    delay_median_s : float, default 0.35
        Median of the reaction delay between deciding and pressing (s).
    delay_sigma : float, default 0.4
        Log-space standard deviation of the lognormal reaction delay (0: always the
        median). The defaults give a mean of 0.38 s and a 95th percentile of 0.68 s.
    """

    tolerance_mm: float = 30.0
    target_hysteresis_mm: float = 10.0
    final_refractory_s: float = 5.0
    finals_to_stop: int = 2
    patience_s: float = 900.0
    min_gap_s: float = 1.5
    delay_median_s: float = 0.35
    delay_sigma: float = 0.4

    def __post_init__(self) -> None:
        _validate(self)


@dataclass(frozen=True)
class FinalOnlyParams(ButtonParams):
    """Parameters of the final-only teacher: exactly those of :class:`ButtonParams`."""


@dataclass(frozen=True)
class ShapingParams(ButtonParams):
    """Parameters of the shaping teacher (:class:`ShapingTeacher`).

    Those of :class:`ButtonParams` (tolerance, refractory period, stopping, reaction delay),
    and:

    Parameters
    ----------
    face_tolerance_deg : float, default 15.0
        The robot *faces* a ball when ``|Θ(ball)| < face_tolerance_deg``.
    face_hysteresis_deg : float, default 5.0
        An episode of facing ends when ``|Θ(ball)|`` exceeds
        ``face_tolerance_deg + face_hysteresis_deg``; facing is rewarded once per episode.
    facing_presses_per_phase : int, default 1
        At most this many "faced" rewards per phase: a person rewards the robot for first
        looking at the right ball, then for progress, not for every glance from the same
        spot (with no limit, a robot turning in place collects a press per glance).
    progress_mm : float, default 150.0
        A "closer" reward is due when the distance being shaped has dropped by at least
        this much below its reference (see :class:`ShapingTeacher`).
    relax_after_s : float, default inf
        *Lowering the criterion* (standard shaping practice: when the learner stalls, ask
        for less). Every ``relax_after_s`` seconds without a reward decided in the current
        phase, the progress a "closer" reward needs is halved, from ``progress_mm`` down
        to ``progress_min_mm``; any reward restores ``progress_mm``. ``inf``: never (the
        fixed criterion ``progress_mm``).
    closer_heading_deg : float, default 45.0
        A "closer" reward also needs ``|Θ(ball)| < closer_heading_deg`` for the phase's
        ball: with e.g. 45 the teacher rewards the robot *going to* the ball (front
        towards it), not passing it or backing up to it. 180: no condition.
    progress_min_mm : float, default 30.0
        The smallest criterion the teacher lowers to: about the smallest approach a person
        watching from beside the arena can see (an inch), and the step the model's
        "distance" signal expects (model.md: mean ``D_{i-1} - 30`` mm).
    reshape_after_drop : bool, default False
        After a press was given while Mov was held, if the robot lets go of Mov, whether the
        teacher shapes the approach again (facing / closer presses with Mov not held). The
        default, ``False``, only rewards the re-capture: model.md's measurement model for
        ``H`` gives a press without Mov held probability 0 under the true task once a
        press came with Mov held.
    """

    face_tolerance_deg: float = 15.0
    face_hysteresis_deg: float = 5.0
    facing_presses_per_phase: int = 1
    progress_mm: float = 150.0
    reshape_after_drop: bool = False
    relax_after_s: float = math.inf
    progress_min_mm: float = 30.0
    closer_heading_deg: float = 45.0


@dataclass(frozen=True)
class NoisyParams:
    """Parameters of the noisy teacher (:class:`NoisyTeacher`).

    Parameters
    ----------
    shaping : ShapingParams, default ShapingParams()
        The underlying shaping teacher.
    epsilon : float, default 0.1
        Probability that a press the teacher gives is a *mistake*: instead of the intended
        press (after ``delay``) it lands ``mistake_lag`` later, when the robot is doing
        something else, logged with reason ``"mistake"``.
    mu : float, default 0.0
        Probability that a reward the teacher decided on is never given (silence).
    mistake_lag_min_s, mistake_lag_max_s : float, default 2.0, 6.0
        A mistaken press lands ``Uniform(mistake_lag_min_s, mistake_lag_max_s)`` seconds
        after the decision it replaces.
    """

    shaping: ShapingParams = ShapingParams()
    epsilon: float = 0.1
    mu: float = 0.0
    mistake_lag_min_s: float = 2.0
    mistake_lag_max_s: float = 6.0

    def __post_init__(self) -> None:
        _validate(self)


# --------------------------------------------------------------------------------------
# Records
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Press:
    """One press that landed.

    Parameters
    ----------
    t : float
        The step at which it landed (what :meth:`Teacher.observe` returned ``True`` for).
    reason : str
        One of :data:`REASONS`.
    decided_at : float
        The step at which the teacher decided to press (``t - decided_at`` is the reaction
        delay rounded up to a step, or the mistake lag).
    intended : str
        What the teacher meant to reward; differs from ``reason`` only for mistakes.
    """

    t: float
    reason: str
    decided_at: float
    intended: str


@dataclass(frozen=True)
class Decision:
    """One moment the teacher meant to reward the robot, and what came of it.

    ``outcome`` is ``"press"`` (the intended press was scheduled), ``"silent"`` (withheld)
    or ``"mistake"`` (replaced by a press at a wrong moment).
    """

    t: float
    intended: str
    outcome: str


@dataclass
class _Pending:
    due: float
    reason: str
    decided_at: float
    intended: str


@dataclass(frozen=True, eq=False)
class _Look:
    """What the teacher sees in one snapshot, computed once (geometry.py)."""

    held: int
    d: np.ndarray          # (B+1,) D(j), index 0 unused (0.0)
    theta: np.ndarray      # (B+1,) Θ(j), index 0 unused (0.0)
    error: float           # |dist(Mov, WRT) - distance_mm|

    @classmethod
    def of(cls, snap: Snapshot, task: Task) -> _Look:
        b = snap.balls.shape[0]
        d, theta = np.zeros(b + 1), np.zeros(b + 1)
        d[1:] = distances(snap)
        theta[1:] = bearings(snap)
        sep = separation(snap, task.mov, task.wrt)
        return cls(held=snap.held, d=d, theta=theta, error=abs(sep - task.distance_mm))


# --------------------------------------------------------------------------------------
# The protocol and the shared machinery
# --------------------------------------------------------------------------------------


@runtime_checkable
class Teacher(Protocol):
    """What the teaching loop needs from a teacher (simulated here; a person in the web app).

    Attributes
    ----------
    name : str
        The registry name.
    task : Task
        The task being taught.
    satisfied : bool
        The teacher is done teaching (also after giving up).
    gave_up : bool
        The teacher stopped because its patience ran out.
    presses : list of float
        Times of the presses so far.
    log : list of (float, str)
        ``(time, reason)`` of each press so far.
    """

    name: str

    @property
    def task(self) -> Task: ...

    @property
    def satisfied(self) -> bool: ...

    @property
    def gave_up(self) -> bool: ...

    @property
    def presses(self) -> list[float]: ...

    @property
    def log(self) -> list[tuple[float, str]]: ...

    def observe(self, t: float, snap: Snapshot) -> bool:
        """Watch the world at time ``t``; ``True`` when a press lands at this step."""
        ...


class _Teacher:
    """What every teacher here keeps: its task and ``rng``, the presses that landed, whether
    it is done, and the clock checks of :meth:`Teacher.observe` (:meth:`_tick`)."""

    name: ClassVar[str]
    params_type: ClassVar[type]

    def __init__(self, task: Task, rng: np.random.Generator) -> None:
        if not isinstance(task, Task):
            raise TypeError(f"task must be a Task, got {type(task).__name__}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self._task = task
        self._rng = rng
        self._t_prev: float | None = None
        self._t_first = 0.0
        self._records: list[Press] = []
        self._satisfied = False
        self._gave_up = False
        self._finished_at: float | None = None

    # -- public state ------------------------------------------------------------------

    @property
    def task(self) -> Task:
        return self._task

    @property
    def satisfied(self) -> bool:
        return self._satisfied

    @property
    def gave_up(self) -> bool:
        return self._gave_up

    @property
    def finished_at(self) -> float | None:
        """The step at which the teacher became satisfied (or gave up), else ``None``."""
        return self._finished_at

    @property
    def presses(self) -> list[float]:
        return [p.t for p in self._records]

    @property
    def log(self) -> list[tuple[float, str]]:
        return [(p.t, p.reason) for p in self._records]

    @property
    def records(self) -> list[Press]:
        """Every press that landed, with its decision time and intended reason."""
        return list(self._records)

    def _tick(self, t: float, snap: Snapshot) -> float:
        """``t`` as a float, finite and later than the last step's (the first step checks
        that the task fits the world)."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t must be finite, got {t!r}")
        if self._t_prev is None:
            self._task.check_fits(snap)
            self._t_first = t
        elif not t > self._t_prev:
            raise ValueError(f"t must increase from call to call: {t!r} after {self._t_prev!r}")
        self._t_prev = t
        return t


class _ButtonTeacher(_Teacher):
    """Timing, the final reward and stopping, shared by every teacher (module docstring).

    Subclasses say what reward is due now (:meth:`_due`), what giving it changes
    (:meth:`_consume`) and what they track from step to step (:meth:`_track`).
    """

    def __init__(self, task: Task, rng: np.random.Generator, params: ButtonParams) -> None:
        super().__init__(task, rng)
        self._p = params
        self._pending: _Pending | None = None
        self._last_press: float | None = None
        self._decisions: list[Decision] = []
        self._finals = 0
        # the current visit to the target (module docstring, "Target visits")
        self._visit = False
        self._visit_last_final: float | None = None
        self._last_look: tuple[np.ndarray, np.ndarray, _Look] | None = None

    @property
    def decisions(self) -> list[Decision]:
        """Every decision to reward, including silent and mistaken ones."""
        return list(self._decisions)

    # -- the step ----------------------------------------------------------------------

    def observe(self, t: float, snap: Snapshot) -> bool:
        """Watch the world at time ``t`` (s); return ``True`` if a press lands now.

        Parameters
        ----------
        t : float
            Simulation time, strictly increasing from call to call.
        snap : Snapshot
            The world at ``t``.

        Returns
        -------
        bool
            Whether the teacher's press lands at this step.
        """
        t = self._tick(t, snap)
        if self._satisfied:
            return False
        if t - self._t_first >= self._p.patience_s - _T_EPS:
            self._pending = None
            self._gave_up = self._satisfied = True
            self._finished_at = t
            log.debug("%s teacher gave up at t=%.2f after %d presses", self.name, t,
                      len(self._records))
            return False

        # a simulator at rest hands over the same read-only arrays: nothing to look at again
        last = self._last_look
        if last is not None and last[0] is snap.robot and last[1] is snap.balls \
                and last[2].held == snap.held and not snap.robot.flags.writeable:
            look = last[2]
        else:
            look = _Look.of(snap, self._task)
            self._last_look = (snap.robot, snap.balls, look)
        self._track_visit(look)
        self._track(t, look)

        landed = False
        pend = self._pending
        if pend is not None and t >= pend.due - _T_EPS:
            self._pending = None
            self._last_press = t
            self._records.append(Press(t, pend.reason, pend.decided_at, pend.intended))
            log.debug("%s teacher pressed at t=%.2f (%s)", self.name, t, pend.reason)
            landed = True
            if pend.reason == AT_TARGET:
                self._finals += 1
            self._landed(t, pend)
            # a press scheduled by _landed (a double tap) still lands before stopping
            if self._finals >= self._p.finals_to_stop and self._pending is None:
                self._satisfied = True
                self._finished_at = t
                return True

        if self._pending is None and (
            self._last_press is None or t - self._last_press >= self._p.min_gap_s - _T_EPS
        ):
            # during a visit to the target only the final reward is given
            reason = self._final_due(t, look) if self._visit else self._due(t, look)
            if reason is not None:
                self._decide(t, reason, look)
        return landed

    def _decide(self, t: float, reason: str, look: _Look) -> None:
        """Consume the opportunity, then schedule the press (or not: :meth:`_outcome`)."""
        if reason == AT_TARGET:
            self._visit_last_final = t
        self._consume(t, reason, look)
        outcome, lag = self._outcome()
        self._decisions.append(Decision(t, reason, outcome))
        if outcome == PRESSED:
            self._pending = _Pending(t + lag, reason, t, reason)
        elif outcome == MISTAKEN:
            self._pending = _Pending(t + lag, MISTAKE, t, reason)

    def _outcome(self) -> tuple[str, float]:
        """``(outcome, lag)`` of one decision; here always pressed after a reaction delay."""
        return PRESSED, self._reaction_delay()

    def _reaction_delay(self) -> float:
        # delay ~ LogNormal(log(median), sigma): median delay_median_s
        return float(self._rng.lognormal(math.log(self._p.delay_median_s), self._p.delay_sigma))

    # -- the final reward --------------------------------------------------------------

    def _holding(self, look: _Look) -> bool:
        # H == Mov; for Mov = 0 that is "nothing held"
        return look.held == self._task.mov

    def _track_visit(self, look: _Look) -> None:
        if self._visit:
            tol = self._p.tolerance_mm + self._p.target_hysteresis_mm
            if not self._holding(look) or look.error > tol:
                self._visit = False
                self._visit_last_final = None
        elif self._holding(look) and look.error <= self._p.tolerance_mm:
            self._visit = True

    def _final_due(self, t: float, look: _Look) -> str | None:
        if not (self._visit and self._holding(look) and look.error <= self._p.tolerance_mm):
            return None
        last = self._visit_last_final
        if last is None or t - last >= self._p.final_refractory_s - _T_EPS:
            return AT_TARGET
        return None

    # -- hooks -------------------------------------------------------------------------

    def _track(self, t: float, look: _Look) -> None:
        """Update what the teacher follows between steps (nothing here)."""

    def _due(self, t: float, look: _Look) -> str | None:
        """The non-final reward due now, if any (none here)."""
        return None

    def _consume(self, t: float, reason: str, look: _Look) -> None:
        """Record that the reward ``reason`` was decided at ``t`` (nothing more here)."""

    def _landed(self, t: float, press: _Pending) -> None:
        """A press just landed at ``t``; may schedule another in ``_pending`` (none here)."""

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(task={self._task!r}, presses={len(self._records)}, "
                f"satisfied={self._satisfied}, gave_up={self._gave_up})")


# --------------------------------------------------------------------------------------
# The teachers
# --------------------------------------------------------------------------------------


class FinalOnlyTeacher(_ButtonTeacher):
    """Rewards only the finished task ("at target separation"), see the module docstring.

    Parameters
    ----------
    task : Task
        The task being taught.
    rng : numpy.random.Generator
        Source of the reaction delays.
    params : FinalOnlyParams, optional
        Defaults to ``FinalOnlyParams()``.
    """

    name = "final-only"
    params_type = FinalOnlyParams

    def __init__(self, task: Task, rng: np.random.Generator,
                 params: FinalOnlyParams | None = None) -> None:
        params = FinalOnlyParams() if params is None else params
        if not isinstance(params, FinalOnlyParams):
            raise TypeError(f"params must be FinalOnlyParams, got {type(params).__name__}")
        super().__init__(task, rng, params)
        self.params = params


_APPROACH, _CARRY, _TOWARD_WRT, _WRONG = "approach Mov", "carry Mov", "toward WRT", "wrong"


class ShapingTeacher(_ButtonTeacher):
    """The paper's kind of teacher: rewards each step towards the task (section VII).

    The phase follows the held ball ``H`` (model.md's "relevant ball" ``rel``):

    ========================  ================  ==========================================
    phase                     when              rewards (in priority order)
    ========================  ================  ==========================================
    approach Mov (Mov >= 1)   ``H == 0``        "faced Mov", "closer to Mov"
    carry Mov (Mov >= 1)      ``H == Mov``      "at target separation", "captured Mov",
                                                "faced WRT", "closer to target separation"
    toward WRT (Mov = 0)      ``H == 0``        "at target separation", "faced WRT",
                                                "closer to target separation"
    wrong                     any other ``H``   nothing (the robot holds the wrong ball)
    ========================  ================  ==========================================

    - *Facing* the phase's ball (Mov when approaching, WRT otherwise): an episode begins
      when ``|Θ| < face_tolerance_deg`` and ends when ``|Θ| > face_tolerance_deg +
      face_hysteresis_deg``; the reward is due while ``|Θ| < face_tolerance_deg`` in an
      episode not yet rewarded (so a robot that starts out facing Mov gets one press).
    - *Closer*: the shaped quantity is ``D(Mov)`` when approaching and
      ``|dist(Mov, WRT) - distance_mm|`` otherwise. The reward is due when it is at least
      ``progress_mm`` below its reference: its value at the last reward decided in this
      phase (of any reason) or, before the first one, the largest value seen since the
      phase began (so a robot that backs away and comes back is rewarded for coming back).
      The needed progress (:meth:`criterion_mm`) is ``progress_mm`` halved for every
      ``relax_after_s`` without a reward in this phase, down to ``progress_min_mm``.
    - *Captured Mov*: due from the step ``H`` becomes Mov until any reward is decided with
      Mov held.
    - *Going back*: every change of phase restarts the facing episode and the "closer"
      reference. Dropping Mov returns to "approach Mov"; holding the wrong ball gives
      nothing until it is let go. After any reward decided with Mov held, the approach
      phase gives only the re-capture unless ``reshape_after_drop``.

    The final reward, the reaction delay, the minimum gap, stopping and giving up are those
    of the module docstring.

    Parameters
    ----------
    task : Task
        The task being taught.
    rng : numpy.random.Generator
        Source of the reaction delays.
    params : ShapingParams, optional
        Defaults to ``ShapingParams()``.
    """

    name = "shaping"
    params_type = ShapingParams

    def __init__(self, task: Task, rng: np.random.Generator,
                 params: ShapingParams | None = None) -> None:
        params = ShapingParams() if params is None else params
        if not isinstance(params, ShapingParams):
            raise TypeError(f"params must be ShapingParams, got {type(params).__name__}")
        super().__init__(task, rng, params)
        self.params: ShapingParams | NoisyParams = params
        self._sp = params
        self._face_tol = math.radians(params.face_tolerance_deg)
        self._face_off = math.radians(params.face_tolerance_deg + params.face_hysteresis_deg)
        self._phase: str | None = None
        self._facing = False
        self._facing_rewarded = False
        self._facing_presses = 0
        self._ref = 0.0
        self._ref_from_press = False
        self._capture_due = False
        self._rewarded_holding = False
        self._since = 0.0            # phase start or last reward decided in it (criterion)

    @property
    def phase(self) -> str | None:
        """The current phase (see the class docstring); ``None`` before the first step."""
        return self._phase

    def _phase_of(self, look: _Look) -> str:
        mov = self._task.mov
        if mov == 0:
            return _TOWARD_WRT if look.held == 0 else _WRONG
        if look.held == mov:
            return _CARRY
        return _APPROACH if look.held == 0 else _WRONG

    def _shaped(self, look: _Look) -> tuple[int, float]:
        """The ball to face and the quantity to bring down, in the current phase."""
        if self._phase == _APPROACH:
            return self._task.mov, float(look.d[self._task.mov])
        return self._task.wrt, look.error

    def _track(self, t: float, look: _Look) -> None:
        phase = self._phase_of(look)
        if phase != self._phase:
            self._phase = phase
            self._facing = self._facing_rewarded = False
            self._facing_presses = 0
            self._ref_from_press = False
            self._ref = -math.inf
            self._capture_due = phase == _CARRY
            self._since = t
        if phase == _WRONG:
            return
        ball, value = self._shaped(look)
        if not self._ref_from_press:
            self._ref = max(self._ref, value)
        theta = abs(float(look.theta[ball]))
        if self._facing and theta > self._face_off:
            self._facing = self._facing_rewarded = False
        elif not self._facing and theta < self._face_tol:
            self._facing = True

    def _due(self, t: float, look: _Look) -> str | None:
        phase = self._phase
        if phase == _WRONG:
            return None
        if phase == _CARRY and self._capture_due:
            return CAPTURED_MOV
        if phase == _APPROACH and self._rewarded_holding and not self._sp.reshape_after_drop:
            return None
        ball, value = self._shaped(look)
        if (self._facing and not self._facing_rewarded
                and self._facing_presses < self._sp.facing_presses_per_phase
                and abs(look.theta[ball]) < self._face_tol):
            return FACED_MOV if phase == _APPROACH else FACED_WRT
        if value <= self._ref - self.criterion_mm(t) and (
                self._sp.closer_heading_deg >= 180.0
                or abs(look.theta[ball]) < math.radians(self._sp.closer_heading_deg)):
            return CLOSER_TO_MOV if phase == _APPROACH else CLOSER_TO_TARGET
        return None

    def criterion_mm(self, t: float) -> float:
        """The progress a "closer" reward needs at ``t`` (``relax_after_s``)."""
        sp = self._sp
        if not math.isfinite(sp.relax_after_s):
            return sp.progress_mm
        halvings = math.floor((t - self._since) / sp.relax_after_s + _T_EPS)
        return min(sp.progress_mm, max(sp.progress_min_mm, sp.progress_mm * 0.5**halvings))

    def _consume(self, t: float, reason: str, look: _Look) -> None:
        self._since = t
        if self._phase == _CARRY:
            self._capture_due = False
            self._rewarded_holding = True
        if reason in (FACED_MOV, FACED_WRT):
            self._facing_rewarded = True
            self._facing_presses += 1
        # progress is measured from where the robot was at the last reward of this phase,
        # whatever it was for: a person rewards getting closer than when last rewarded
        self._ref = self._shaped(look)[1]
        self._ref_from_press = True


class NoisyTeacher(ShapingTeacher):
    """The shaping teacher, with silence and mistaken presses.

    Each decision of the shaping teacher (each moment it means to reward, including the
    final reward) is, independently:

    - with probability ``mu``: *silent*, no press;
    - otherwise, with probability ``epsilon``: a *mistake*, the intended press is replaced
      by one landing ``Uniform(mistake_lag_min_s, mistake_lag_max_s)`` seconds after the
      decision, when the robot is doing something else, with reason ``"mistake"``;
    - otherwise: the intended press, after the usual reaction delay.

    Silent and mistaken decisions use up the opportunity exactly as a press would (the
    facing episode counts as rewarded, the "closer" reference moves, the final refractory
    period restarts) but a mistaken or withheld final does not count towards
    ``finals_to_stop``. A mistaken press is pending like any other (nothing is decided
    meanwhile) and respects ``min_gap_s``. So among decisions a fraction ``mu`` is silent,
    and among presses a fraction ``epsilon`` are mistakes (this is SABL's epsilon/mu teacher
    and B-Pref's "mistake" teacher, for a single button). Mistakes happen only where a
    reward was due; a teacher facing an idle robot never presses.

    Random draws per decision, in order: ``U < mu`` (only if ``mu > 0``), ``U < epsilon``
    (only if ``epsilon > 0``), then the mistake lag or the reaction delay. With
    ``epsilon = mu = 0`` the draws, hence the presses, are those of the shaping teacher.

    Parameters
    ----------
    task : Task
        The task being taught.
    rng : numpy.random.Generator
        Source of the delays, silences and mistakes.
    params : NoisyParams, optional
        Defaults to ``NoisyParams()``.
    """

    name = "noisy"
    params_type = NoisyParams

    def __init__(self, task: Task, rng: np.random.Generator,
                 params: NoisyParams | None = None) -> None:
        params = NoisyParams() if params is None else params
        if not isinstance(params, NoisyParams):
            raise TypeError(f"params must be NoisyParams, got {type(params).__name__}")
        super().__init__(task, rng, params.shaping)
        self.params = params
        self._noise = params

    def _outcome(self) -> tuple[str, float]:
        q = self._noise
        if q.mu > 0 and self._rng.random() < q.mu:
            return SILENT, 0.0
        if q.epsilon > 0 and self._rng.random() < q.epsilon:
            return MISTAKEN, float(self._rng.uniform(q.mistake_lag_min_s, q.mistake_lag_max_s))
        return PRESSED, self._reaction_delay()


# the teachers modelled on people (human_teachers.py builds on the classes above)
from .glance import GlanceTeacher  # noqa: E402
from .human_teachers import HUMAN_TEACHERS  # noqa: E402

TEACHERS: Registry[type[_Teacher]] = Registry(
    "teacher",
    {t.name: t for t in (ShapingTeacher, FinalOnlyTeacher, NoisyTeacher, *HUMAN_TEACHERS,
                         GlanceTeacher)},
)
"""Teachers by name: ``TEACHERS[name](task, rng, params=...)``; each has ``params_type``.

``shaping``, ``final-only``, ``noisy`` (this module), then ``sabl``, ``double-tap``,
``stray``, ``late``, ``raising-bar``, ``captures-final`` (:mod:`.human_teachers`), then
``glance`` (:mod:`.glance`: other press mechanics than all of these).
"""
