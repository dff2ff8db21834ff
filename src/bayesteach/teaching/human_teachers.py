"""Simulated teachers across the range of people who teach with a button (issue 10, item 5).

The teachers of :mod:`bayesteach.teaching.teachers` (``shaping``, ``final-only``,
``noisy``) are tidy: one press per decision, a short reaction delay, nothing pressed for no
reason. People teaching an agent with a single button are not like that. What is known,
and the teacher here that models it:

========================  ====================================================  ================
fact about people         source                                                teacher
========================  ====================================================  ================
they shape: reward        Thomaz & Breazeal (2008); the paper, section VII      every one here
progress, not only the                                                          but
goal                                                                            ``captures-final``
they stay silent on a     SABL (Loftin et al. 2016): P(silence | deserved)      ``sabl``
good share of deserved    mu in 0.1-0.8 across trainers
rewards
they press by mistake     B-Pref (Lee et al. 2021): 10 % mistakes; SABL:        ``sabl``,
                          epsilon in 0.01-0.3                                   ``stray``
their reaction delay is   TAMER (Knox & Stone 2009): credit window 0.2-0.8 s    ``late``
0.2-0.8 s, sometimes
longer
they double-tap           (no published rate we know of: ``p`` is a guess)      ``double-tap``
they change their bar as  Thomaz & Breazeal (2008)                              ``raising-bar``
the learner improves
some reward only the      the paper's ``final`` and capture presses;            ``captures-final``
milestones                Thomaz & Breazeal's "goal-oriented" teachers
========================  ====================================================  ================

References
----------
- R. Loftin, B. Peng, J. MacGlashan, M. L. Littman, M. E. Taylor, J. Huang, D. L. Roberts,
  "Learning behaviors via human-delivered discrete feedback: modeling implicit feedback
  strategies to speed up learning", *Autonomous Agents and Multi-Agent Systems* 30(1),
  2016 (SABL, Strategy-Aware Bayesian Learning; first in RO-MAN 2014).
- K. Lee, L. Smith, A. Dragan, P. Abbeel, "B-Pref: Benchmarking preference-based
  reinforcement learning", NeurIPS Datasets and Benchmarks, 2021 (the "mistake" teacher).
- W. B. Knox, P. Stone, "Interactively shaping agents via human reinforcement: the TAMER
  framework", K-CAP 2009 (credit assignment over a 0.2-0.8 s delay window).
- A. L. Thomaz, C. Breazeal, "Teachable robots: understanding human teaching behavior to
  build more effective robot learners", *Artificial Intelligence* 172(6-7), 2008.

The numbers that the literature gives (mu, epsilon, the delay window) are the defaults or
the documented grid; the others (the double-tap probability, the stray rate, the raising
bar's growth) are plain guesses about people, stated as such. None is tuned toward any
learner.

Every teacher is built as ``TEACHERS[name](task, rng, params=None)`` with a frozen, validated
parameter dataclass (``params_type``), shares the mechanics of the module docstring of
:mod:`~bayesteach.teaching.teachers` (decision, reaction delay, ``min_gap_s``, target
visits, stopping) unless its docstring says otherwise, and is deterministic given its
``rng``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..snapshot import Snapshot
from ..task import Task, _is_int
from .teachers import (
    CAPTURED_MOV,
    ButtonParams,
    NoisyParams,
    NoisyTeacher,
    Press,
    ShapingParams,
    ShapingTeacher,
    _ButtonTeacher,
    _finite,
    _Look,
    _Pending,
    _validate,
)

__all__ = [
    "DOUBLE_TAP",
    "STRAY",
    "CapturesFinalParams",
    "CapturesFinalTeacher",
    "DoubleTapParams",
    "DoubleTapTeacher",
    "LateParams",
    "LateTeacher",
    "RaisingBarParams",
    "RaisingBarTeacher",
    "SablParams",
    "SablTeacher",
    "StrayParams",
    "StrayTeacher",
]

# Reasons of presses that reward nothing the teacher saw (besides teachers.MISTAKE).
DOUBLE_TAP = "double tap"   # the second press of one reward; ``intended``: the first's reason
STRAY = "stray"             # a press at a random time, unrelated to the robot

_RULES: dict[str, tuple[Any, str]] = {
    "p_double": (_finite(0.0, True, 1.0, True), "a probability in [0, 1]"),
    "double_gap_min_s": (_finite(0.0, False), "a finite number > 0"),
    "double_gap_max_s": (_finite(0.0, False), "a finite number > 0"),
    "stray_per_min": (_finite(0.0, True), "a finite number >= 0"),
    "growth": (_finite(1.0, True), "a finite number >= 1"),
    "progress_cap_mm": (_finite(0.0, False), "a finite number > 0"),
    "facing_rewards": (lambda v: _is_int(v) and v >= 0, "an int >= 0"),
}


def _check_params(params: Any, cls: type, owner: str) -> Any:
    """``params`` or ``cls()``; ``TypeError`` naming ``params`` if it is not a ``cls``."""
    params = cls() if params is None else params
    if not isinstance(params, cls):
        raise TypeError(f"params must be {cls.__name__} ({owner}), got {type(params).__name__}")
    return params


# --------------------------------------------------------------------------------------
# sabl: silence and mistakes on SABL's grid
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SablParams(NoisyParams):
    """Parameters of the SABL teacher: those of :class:`NoisyParams`, SABL's defaults.

    Parameters
    ----------
    shaping : ShapingParams, default ShapingParams()
        The underlying shaping teacher.
    epsilon : float, default 0.1
        SABL's error rate: probability that a reward the teacher gives goes to a moment
        that did not deserve one (see :class:`SablTeacher`). SABL's fitted trainers span
        0.01-0.3; B-Pref's "mistake" teacher uses 0.1.
    mu : float, default 0.3
        SABL's mu+: probability that a deserved reward is withheld (silence). SABL's
        trainers span 0.1-0.8.
    mistake_lag_min_s, mistake_lag_max_s : float, default 2.0, 6.0
        The mistaken press lands ``Uniform(min, max)`` seconds after the deserved moment.
    """

    mu: float = 0.3


class SablTeacher(NoisyTeacher):
    """The shaping teacher with SABL's silence ``mu`` and error ``epsilon``.

    SABL (Loftin et al. 2016) models a trainer who, for each action of the learner, judges
    it correct with probability ``1 - epsilon`` and then gives the feedback that judgement
    calls for, or stays silent with probability ``mu``. With a single "good" button, and the
    shaping teacher's decisions as the deserved moments, that is what :class:`NoisyTeacher`
    does, so this class is :class:`NoisyTeacher` under SABL's name and defaults
    (``mu = 0.3``, ``epsilon = 0.1``; the grid of SABL's trainers, ``mu`` in 0.1-0.8,
    ``epsilon`` in 0.01-0.3, is all valid): per deserved decision,

    - silent with probability ``mu``;
    - a mistake with probability ``(1 - mu) epsilon``: the press goes, 2-6 s late, to a
      moment that did not deserve it (reason ``"mistake"``), and the deserved moment gets
      none, as SABL's misjudged correct action gets no reward;
    - otherwise the deserved press, after the reaction delay: ``(1 - mu)(1 - epsilon)``,
      SABL's ``P(reward | correct)``.

    Each mistaken press is paired with one deserved moment (the two are exclusive) where in
    SABL the learner's wrong actions are judged independently; so mistakes here come at
    the rate of deserved rewards, not of the robot's wrong actions, and a robot that does
    nothing rewardable gets no mistaken presses (see ``stray`` for presses out of nothing).

    Parameters
    ----------
    task : Task
        The task being taught.
    rng : numpy.random.Generator
        Source of the delays, silences and mistakes.
    params : SablParams, optional
        Defaults to ``SablParams()``.
    """

    name = "sabl"
    params_type = SablParams

    def __init__(self, task: Task, rng: np.random.Generator,
                 params: SablParams | None = None) -> None:
        super().__init__(task, rng, _check_params(params, SablParams, "sabl"))


# --------------------------------------------------------------------------------------
# double-tap
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DoubleTapParams:
    """Parameters of the double-tapping teacher (:class:`DoubleTapTeacher`).

    Parameters
    ----------
    shaping : ShapingParams, default ShapingParams()
        The underlying shaping teacher.
    p_double : float, default 0.3
        Probability that a press is followed by a second one (a guess: double presses are
        common in button studies, but we know of no published rate).
    double_gap_min_s, double_gap_max_s : float, default 0.1, 0.45
        The second press comes ``Uniform(min, max)`` seconds after the first (the span of
        a person's fast repeated taps, about 2-10 taps/s), landing at the first step at or
        after that time.
    """

    shaping: ShapingParams = ShapingParams()
    p_double: float = 0.3
    double_gap_min_s: float = 0.1
    double_gap_max_s: float = 0.45

    def __post_init__(self) -> None:
        _validate(self, _RULES)
        if self.double_gap_max_s < self.double_gap_min_s:
            raise ValueError(
                f"DoubleTapParams.double_gap_max_s must be >= double_gap_min_s "
                f"({self.double_gap_min_s!r}), got {self.double_gap_max_s!r}")


class DoubleTapTeacher(ShapingTeacher):
    """The shaping teacher, who sometimes presses twice for one reward.

    After each press of the shaping teacher lands (not after a second press), with
    probability ``p_double`` a second press is scheduled ``Uniform(double_gap_min_s,
    double_gap_max_s)`` seconds later, reason ``"double tap"``, ``intended`` the first
    press's reason, ``decided_at`` the first's decision. It is one reward given with two
    presses, so it bypasses ``min_gap_s`` (which spaces *decisions*), nothing is decided
    until it has landed, ``min_gap_s`` then counts from it, and it does not count towards
    ``finals_to_stop``; the teacher becomes satisfied only after the second press of the
    satisfying final. The learner, which sees presses and not intentions, gets two.

    Random draws after each landed press: ``U < p_double`` (only if ``p_double > 0``), then
    the gap if doubled. With ``p_double = 0`` the presses are those of the shaping teacher.

    Parameters
    ----------
    task : Task
        The task being taught.
    rng : numpy.random.Generator
        Source of the delays and double taps.
    params : DoubleTapParams, optional
        Defaults to ``DoubleTapParams()``.
    """

    name = "double-tap"
    params_type = DoubleTapParams

    def __init__(self, task: Task, rng: np.random.Generator,
                 params: DoubleTapParams | None = None) -> None:
        params = _check_params(params, DoubleTapParams, "double-tap")
        super().__init__(task, rng, params.shaping)
        self.params = params
        self._tap = params

    def _landed(self, t: float, press: _Pending) -> None:
        q = self._tap
        if press.reason == DOUBLE_TAP or q.p_double == 0 or self._rng.random() >= q.p_double:
            return
        gap = float(self._rng.uniform(q.double_gap_min_s, q.double_gap_max_s))
        self._pending = _Pending(t + gap, DOUBLE_TAP, press.decided_at, press.reason)


# --------------------------------------------------------------------------------------
# stray
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StrayParams:
    """Parameters of the stray-pressing teacher (:class:`StrayTeacher`).

    Parameters
    ----------
    shaping : ShapingParams, default ShapingParams()
        The underlying shaping teacher.
    stray_per_min : float, default 1.0
        Rate of stray presses, per minute of teaching (0: none). A guess: B-Pref's 10 %
        mistakes of some ten presses in three to seven minutes is of this order.
    """

    shaping: ShapingParams = ShapingParams()
    stray_per_min: float = 1.0

    def __post_init__(self) -> None:
        _validate(self, _RULES)


class StrayTeacher(ShapingTeacher):
    """The shaping teacher, plus presses at random times unrelated to the robot.

    People press by mistake (B-Pref's "mistake" teacher, SABL's ``epsilon``): a twitch, a
    press meant to test the button, attention elsewhere. Here those presses are a Poisson
    process of rate ``stray_per_min`` per minute, independent of what the robot does:
    inter-arrival times ``Exponential(60 / stray_per_min)`` seconds from the first
    observation, each press landing at the first step at or after its time (reason
    ``"stray"``). A stray press ignores ``min_gap_s`` and any pending press (it is not a
    decision); decisions after it keep ``min_gap_s`` from it, as from any press. When a
    shaping press lands at the same step, the stray press lands at the next step. Strays
    stop when the teacher is satisfied or gives up.

    Random draws: the first inter-arrival time at the first observation (only if
    ``stray_per_min > 0``), the next one when a stray press lands, interleaved with the
    shaping teacher's reaction delays. With ``stray_per_min = 0`` the presses are those of
    the shaping teacher.

    Parameters
    ----------
    task : Task
        The task being taught.
    rng : numpy.random.Generator
        Source of the delays and stray times.
    params : StrayParams, optional
        Defaults to ``StrayParams()``.
    """

    name = "stray"
    params_type = StrayParams

    def __init__(self, task: Task, rng: np.random.Generator,
                 params: StrayParams | None = None) -> None:
        params = _check_params(params, StrayParams, "stray")
        super().__init__(task, rng, params.shaping)
        self.params = params
        self._mean_gap = 60.0 / params.stray_per_min if params.stray_per_min > 0 else math.inf
        self._next_stray: float | None = None

    def observe(self, t: float, snap: Snapshot) -> bool:
        first = self._t_prev is None
        landed = super().observe(t, snap)
        if first and math.isfinite(self._mean_gap):
            self._next_stray = self._t_first + float(self._rng.exponential(self._mean_gap))
        due = self._next_stray
        if landed or self._satisfied or due is None or t < due - 1e-9:
            return landed
        self._last_press = t
        self._records.append(Press(t, STRAY, t, STRAY))
        self._next_stray = due + float(self._rng.exponential(self._mean_gap))
        return True


# --------------------------------------------------------------------------------------
# late
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LateParams(ShapingParams):
    """Parameters of the late teacher: those of :class:`ShapingParams`, slower reactions.

    Parameters
    ----------
    delay_median_s : float, default 1.0
        Median reaction delay (s), past TAMER's 0.2-0.8 s window.
    delay_sigma : float, default 0.3
        Log-space standard deviation: most delays fall in 0.6-1.5 s, about 9 % beyond
        1.5 s, 1 % beyond 2.0 s (95th percentile 1.64 s).

    The other fields are those of :class:`ShapingParams`.
    """

    delay_median_s: float = 1.0
    delay_sigma: float = 0.3


class LateTeacher(ShapingTeacher):
    """The shaping teacher with long reaction delays.

    TAMER (Knox & Stone 2009) assigns each press to what the agent did 0.2-0.8 s before;
    people are sometimes slower (distracted, unsure, a robot that moves on quickly). This
    teacher decides like the shaping teacher but presses after ``LogNormal(log(1.0), 0.3)``
    seconds (:class:`LateParams`), so a press often lands when the robot has moved on from
    the moment rewarded: past the capture, away from the facing, or off the target.

    Parameters
    ----------
    task : Task
        The task being taught.
    rng : numpy.random.Generator
        Source of the reaction delays.
    params : LateParams, optional
        Defaults to ``LateParams()``.
    """

    name = "late"
    params_type = LateParams

    def __init__(self, task: Task, rng: np.random.Generator,
                 params: LateParams | None = None) -> None:
        super().__init__(task, rng, _check_params(params, LateParams, "late"))


# --------------------------------------------------------------------------------------
# raising-bar
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RaisingBarParams:
    """Parameters of the bar-raising teacher (:class:`RaisingBarTeacher`).

    Parameters
    ----------
    shaping : ShapingParams, default ShapingParams(progress_mm=50.0)
        The underlying shaping teacher; its ``progress_mm`` is the *first* criterion (small:
        early on, a little progress is praised).
    growth : float, default 1.5
        After each reward decided, the criterion is multiplied by this (1: never raised).
    progress_cap_mm : float, default 300.0
        The criterion never exceeds this (>= ``shaping.progress_mm``).
    facing_rewards : int, default 3
        Facing the right ball is rewarded only while fewer than this many rewards have been
        decided; after that only progress, the capture and the target are.

    ``growth``, the cap and ``facing_rewards`` are guesses about people, not measurements.
    """

    shaping: ShapingParams = ShapingParams(progress_mm=50.0)
    growth: float = 1.5
    progress_cap_mm: float = 300.0
    facing_rewards: int = 3

    def __post_init__(self) -> None:
        _validate(self, _RULES)
        if self.progress_cap_mm < self.shaping.progress_mm:
            raise ValueError(
                f"RaisingBarParams.progress_cap_mm must be >= shaping.progress_mm "
                f"({self.shaping.progress_mm!r}), got {self.progress_cap_mm!r}")


class RaisingBarTeacher(ShapingTeacher):
    """A shaping teacher who asks for more as the robot improves.

    Thomaz & Breazeal (2008) saw people change how they reward as the learner gets better:
    generous at first, more demanding later. Here, after ``n`` rewards decided (any
    reason, silent or not, across phases) the "closer" criterion is

        criterion(n) = min(progress_cap_mm, progress_mm * growth ** n)

    instead of the fixed ``progress_mm`` (lowered further while the robot stalls when
    ``relax_after_s`` is finite, as for the shaping teacher, down to ``progress_min_mm``),
    and facing a ball is rewarded only among the first ``facing_rewards`` rewards. The
    rest is the shaping teacher.

    Parameters
    ----------
    task : Task
        The task being taught.
    rng : numpy.random.Generator
        Source of the reaction delays.
    params : RaisingBarParams, optional
        Defaults to ``RaisingBarParams()``.
    """

    name = "raising-bar"
    params_type = RaisingBarParams

    def __init__(self, task: Task, rng: np.random.Generator,
                 params: RaisingBarParams | None = None) -> None:
        params = _check_params(params, RaisingBarParams, "raising-bar")
        super().__init__(task, rng, params.shaping)
        self.params = params
        self._bar = params
        self._n_rewards = 0

    @property
    def rewards_decided(self) -> int:
        """How many rewards have been decided so far (the ``n`` of the criterion)."""
        return self._n_rewards

    def bar_mm(self) -> float:
        """The raised criterion before any lowering: ``min(cap, progress_mm * growth**n)``."""
        b = self._bar
        return min(b.progress_cap_mm, self._sp.progress_mm * b.growth ** self._n_rewards)

    def criterion_mm(self, t: float) -> float:
        """The progress a "closer" reward needs at ``t``: :meth:`bar_mm`, maybe relaxed."""
        sp, bar = self._sp, self.bar_mm()
        if not math.isfinite(sp.relax_after_s):
            return bar
        halvings = math.floor((t - self._since) / sp.relax_after_s + 1e-9)
        return min(bar, max(sp.progress_min_mm, bar * 0.5**halvings))

    def _track(self, t: float, look: _Look) -> None:
        super()._track(t, look)
        if self._n_rewards >= self._bar.facing_rewards:
            # facing is no longer praised: the per-phase facing budget is spent
            self._facing_presses = self._sp.facing_presses_per_phase

    def _consume(self, t: float, reason: str, look: _Look) -> None:
        super()._consume(t, reason, look)
        self._n_rewards += 1


# --------------------------------------------------------------------------------------
# captures-final
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CapturesFinalParams(ButtonParams):
    """Parameters of the captures-and-final teacher: exactly those of :class:`ButtonParams`."""


class CapturesFinalTeacher(_ButtonTeacher):
    """Rewards only the milestones: capturing Mov, and the finished task.

    A teacher who does not shape the approach but rewards what plainly is progress: the
    moment Mov becomes held ("captured Mov", due from the step ``H`` becomes Mov until it is
    decided, dropped if Mov is let go first; each capture again after a drop) and the
    target ("at target separation", as for every teacher). For Mov = 0 there is nothing to
    capture and this is the final-only teacher. Facing and getting closer, which people
    commonly reward (Thomaz & Breazeal 2008), are never rewarded: this is the sparse end of
    the range, between ``final-only`` and ``shaping``.

    Parameters
    ----------
    task : Task
        The task being taught.
    rng : numpy.random.Generator
        Source of the reaction delays.
    params : CapturesFinalParams, optional
        Defaults to ``CapturesFinalParams()``.
    """

    name = "captures-final"
    params_type = CapturesFinalParams

    def __init__(self, task: Task, rng: np.random.Generator,
                 params: CapturesFinalParams | None = None) -> None:
        params = _check_params(params, CapturesFinalParams, "captures-final")
        super().__init__(task, rng, params)
        self.params = params
        self._held_prev: int | None = None
        self._capture_due = False

    def _track(self, t: float, look: _Look) -> None:
        mov = self._task.mov
        if mov >= 1:
            if look.held == mov and self._held_prev != mov:   # also held from the start
                self._capture_due = True
            elif look.held != mov:
                self._capture_due = False
        self._held_prev = look.held

    def _due(self, t: float, look: _Look) -> str | None:
        return CAPTURED_MOV if self._capture_due else None

    def _consume(self, t: float, reason: str, look: _Look) -> None:
        if reason == CAPTURED_MOV:
            self._capture_due = False


HUMAN_TEACHERS = (SablTeacher, DoubleTapTeacher, StrayTeacher, LateTeacher,
                  RaisingBarTeacher, CapturesFinalTeacher)
"""The teachers of this module, registered in :data:`~.teachers.TEACHERS` in this order."""
