"""Three more simulated people with one "good!" button, written blind to the learner.

Provenance
----------
Written without looking at any learner, model, inference engine, simulator or other teacher.
The only project files read were ``src/bayesteach/snapshot.py`` (what a teacher sees),
``src/bayesteach/task.py`` (what it wants), ``src/bayesteach/geometry.py`` (distances) and
the ``Teacher`` protocol block of ``src/bayesteach/teaching/teachers.py`` (the page holding it
also showed the first lines of a private base class, which were not used), plus
``../shared/conventions.md`` for style. The behaviour is built only from published findings
about how people give reward-button feedback; nothing here was tuned against a learner.
The tests (``tests/test_blind3_teachers.py``) drive these people with a scripted robot of
their own.

The findings, and the tags the parameters cite
----------------------------------------------
``SHAPE``
    People shape: they reward progress (facing, approaching the right ball, picking it up,
    carrying it the right way), not only the goal; some reward mainly results.
``SILENT``
    They stay silent on a good share of deserved rewards: 10-80 % (SABL, Loftin et al.).
``ERR``
    They press by mistake or misjudge; B-Pref (Lee et al.) uses 10 % wrong labels.
``DELAY``
    Reaction delay 0.2-0.8 s, longer (~1.5-2 s) when thinking (TAMER, Knox & Stone).
``DOUBLE``
    They double-tap on exciting moments.
``POS``
    Positive bias: they reward near misses and effort, more at the start (Thomaz &
    Breazeal).
``BAR``
    They move the bar as the learner improves: less reward for basics already shown, a
    tighter "close enough".
``WEBER``
    Distance perception follows Weber's law (error a few % of the distance, a personal bias;
    changes below about one Weber fraction go unnoticed); "close enough" is personal.
``LOOK``
    They judge what they see: some glance intermittently, some follow the motion, some wait
    for the robot to stop.
``NOVICE``
    Not a published number but the brief's suggested persona: a first-time user, unsure
    what the button does, tries it, presses late and in hesitant pairs ("did it
    register?"), and learns to time it better with practice.
``BORED``
    They get bored or impatient and give up after a long time with nothing to reward; they
    are satisfied after seeing the task done (once, or held for a bit).

The persons
-----------
:class:`ImprovementCoach` (``"improvement_coach"``)
    Follows the motion closely and rewards each *new best*: a progress score (facing and
    approaching Mov, then holding it, then the separation error) must beat the best so far
    by a margin that grows with every reward, so the same achievement never counts as a
    best twice and each reward asks for more. Early on they also reward near misses; after a
    long dry spell they sometimes encourage any effort. A near-goal exit tightens their
    "close enough". Satisfied once the task is held for a few seconds; gives up after a
    long time without a new best.
:class:`TiringTeacher` (``"tiring_teacher"``)
    An end-of-day teacher who starts attentive and drifts: glances get sparser, lapses of
    attention (phone, talking) longer and more frequent, silences, delays and slips grow
    with fatigue. Rewards steps of progress relative to recent memory (facing, each
    stretch of approach, the pick-up, each stretch carried the right way), rewards basics
    less once they have been shown, and stops as soon as they see the task done once
    (with the robot settled), or when bored.
:class:`FirstTimeUser` (``"first_time_user"``)
    Has never used the button: may try it once at the start, presses late and in hesitant
    pairs ("did it register?"), and learns with every press (shorter delay, fewer pairs,
    fewer silences). Mostly rewards results, judged when the robot stops (or after a long
    stretch of motion), plus the visible pick-up; early on rewards effort. Satisfied when
    the task still looks done on a second look a moment later.

Parameters, with their typical ranges and the finding each comes from
---------------------------------------------------------------------
``improvement_coach``
    ``look_s`` 0.2 to 0.5 [LOOK]: s between looks; follows the motion
    ``delay_s`` 0.25 to 0.6 [DELAY]: median reaction delay, s
    ``think_s`` 0.3 to 1 [DELAY]: extra delay judging the goal, s
    ``silence`` 0.1 to 0.4 [SILENT]: chance a deserved press is withheld
    ``mistake`` 0.03 to 0.1 [ERR]: chance of pressing on a clear setback
    ``weber`` 0.02 to 0.05 [WEBER]: Weber fraction of distance estimates
    ``distance_bias`` -0.04 to 0.04 [WEBER]: relative distance bias
    ``tolerance`` 0.09 to 0.16 [WEBER]: close enough, fraction of distance
    ``tighten`` 0.75 to 0.95 [BAR]: tolerance factor after an early exit
    ``margin`` 0.08 to 0.16 [BAR]: first step over the best, score units
    ``bar_growth`` 1.05 to 1.2 [BAR]: margin factor after each new best
    ``double_tap`` 0.3 to 0.7 [DOUBLE]: chance of a double tap, pick-up/goal
    ``near_miss`` 0.2 to 0.5 [POS]: initial chance to reward a near miss
    ``bias_decay_s`` 60 to 150 [POS]: s for the near-miss bias to fade
    ``encourage_after_s`` 15 to 35 [POS]: dry spell before encouraging
    ``encourage`` 0.4 to 0.8 [POS]: first chance to encourage, then halves
    ``hold_s`` 1.5 to 4 [BORED]: s the goal must be held to satisfy
    ``patience_s`` 70 to 160 [BORED]: s without a new best to give up
``tiring_teacher``
    ``fatigue_s`` 120 to 360 [BORED]: s until fully tired
    ``look_s`` 0.4 to 0.9 [LOOK]: s between glances when fresh
    ``lapses_per_min`` 1 to 4 [LOOK]: attention lapses a minute, fresh
    ``lapse_s`` 1.5 to 5 [LOOK]: mean length of a lapse when fresh, s
    ``silence_start`` 0.1 to 0.3 [SILENT]: chance to withhold, fresh
    ``silence_end`` 0.45 to 0.8 [SILENT]: chance to withhold, tired
    ``delay_s`` 0.3 to 0.6 [DELAY]: median reaction delay when fresh, s
    ``delay_growth`` 0.5 to 1.5 [DELAY]: relative delay increase when tired
    ``mistake`` 0.03 to 0.08 [ERR]: chance to press on a setback, fresh
    ``weber`` 0.03 to 0.06 [WEBER]: Weber fraction of distance estimates
    ``distance_bias`` -0.04 to 0.04 [WEBER]: relative distance bias
    ``tolerance`` 0.1 to 0.2 [WEBER]: close enough, fraction of distance
    ``approach_step`` 0.2 to 0.35 [SHAPE]: approach fraction per reward
    ``carry_step`` 0.15 to 0.3 [SHAPE]: error fraction per carry reward
    ``basic_keep`` 0.2 to 0.5 [BAR]: chance basics still earn a press
    ``double_tap`` 0.15 to 0.4 [DOUBLE]: chance of a double tap
    ``near_miss`` 0.2 to 0.5 [POS]: chance to reward a near miss, fresh
    ``quit_s`` 240 to 540 [BORED]: s after which they stop, bored
    ``patience_s`` 60 to 150 [BORED]: dry spell to give up, fresh, s
``first_time_user``
    ``delay_first`` 0.9 to 2 [DELAY]: median delay of the first press, s
    ``delay_final`` 0.35 to 0.7 [DELAY]: median delay once practised, s
    ``learn_presses`` 3 to 8 [NOVICE]: presses to learn the timing
    ``pair_first`` 0.5 to 0.9 [NOVICE]: chance of a hesitant pair, at first
    ``pair_gap_s`` 0.35 to 0.9 [NOVICE]: gap inside a hesitant pair, s
    ``try_button`` 0.2 to 0.7 [NOVICE]: chance of trying the button at start
    ``silence_first`` 0.4 to 0.7 [SILENT]: chance to withhold, at first
    ``silence_final`` 0.15 to 0.35 [SILENT]: chance to withhold, practised
    ``mistake`` 0.05 to 0.12 [ERR]: chance of an unsure press, no progress
    ``weber`` 0.03 to 0.06 [WEBER]: Weber fraction of distance estimates
    ``distance_bias`` -0.05 to 0.05 [WEBER]: relative distance bias
    ``tolerance`` 0.12 to 0.25 [WEBER]: close enough, fraction of distance
    ``progress_step`` 0.15 to 0.3 [SHAPE]: error fraction that is progress
    ``effort`` 0.3 to 0.7 [POS]: initial chance to reward effort
    ``still_s`` 0.3 to 1 [LOOK]: s of stillness before judging
    ``wait_max_s`` 4 to 9 [LOOK]: s of motion before judging anyway
    ``confirm_s`` 1 to 2.5 [BORED]: s before the confirming look
    ``patience_s`` 80 to 200 [BORED]: s without progress to give up

The few fixed constants below (facing angle, re-estimation interval, fastest repeat press,
delay spread and range, goal hysteresis, the coach's largest margin, the tiring teacher's
linear fatigue) are my own assumptions, chosen to be plausible, not published numbers.

Each constructor is ``Cls(task, rng, params=None)``. The seed picks the individual: every
parameter is drawn from its *typical* range (in the listed order, so a seed gives the same
person whatever is overridden); ``params`` overrides named parameters within the *allowed*
range. All later randomness (perception noise, silences, slips, delays) comes from ``rng``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import ClassVar

import numpy as np

from ..geometry import separation, wrap_angle
from ..snapshot import Snapshot
from ..task import Task

__all__ = [
    "BLIND3_TEACHERS",
    "FirstTimeUser",
    "ImprovementCoach",
    "Knob",
    "TiringTeacher",
]

FETCH = "fetch"  # Mov (a ball) is not held yet: go and get it
CARRY = "carry"  # Mov is held (for Mov = 0: the robot holds nothing) and must be placed
WRONG = "wrong"  # another ball is held

FACING_RAD = math.radians(20.0)  # "it is looking at the ball" (LOOK)
REFRESH_S = 3.0  # a still scene is re-estimated every few seconds (WEBER)
MIN_GAP_S = 0.12  # fastest deliberate repeat of a finger press (DOUBLE)
DELAY_SPREAD = 0.3  # log-normal spread of one reaction around the person's median (DELAY)
DELAY_RANGE_S = (0.15, 4.0)  # physiological floor, and a very slow "thinking" press (DELAY)
GOAL_HYSTERESIS = 1.3  # once "there", a person needs a clear exit to change their mind


@dataclass(frozen=True)
class Knob:
    """One personal parameter: where individuals usually lie and what an override may set.

    Parameters
    ----------
    typical : (float, float)
        The individual's value is drawn uniformly from this range.
    allowed : (float, float)
        An override must lie in this closed range.
    finding : str
        The tag of the finding (module docstring) the parameter comes from.
    doc : str
        What the parameter means, with units.
    """

    typical: tuple[float, float]
    allowed: tuple[float, float]
    finding: str
    doc: str

    def draw(self, rng: np.random.Generator) -> float:
        """One individual's value, uniform over :attr:`typical`."""
        return float(rng.uniform(*self.typical))


def _individual(
    knobs: Mapping[str, Knob], rng: np.random.Generator, params: object, who: str
) -> dict[str, float]:
    """Draw every knob (fixed order), then apply validated overrides from ``params``."""
    values = {key: knob.draw(rng) for key, knob in knobs.items()}
    if params is None:
        return values
    if not isinstance(params, Mapping):
        raise TypeError(f"{who}: params must be a mapping or None, got {type(params).__name__}")
    for key, value in params.items():
        if key not in knobs:
            raise ValueError(
                f"{who}: unknown parameter {key!r}; valid parameters: {', '.join(knobs)}"
            )
        real = isinstance(value, int | float | np.integer | np.floating)
        if not real or isinstance(value, bool | np.bool_) or not math.isfinite(value):
            raise ValueError(f"{who}: parameter {key!r} must be a finite number, got {value!r}")
        low, high = knobs[key].allowed
        if not low <= value <= high:
            raise ValueError(
                f"{who}: parameter {key!r} must be in [{low}, {high}], got {value!r}"
            )
        values[key] = float(value)
    return values


@dataclass(frozen=True)
class _View:
    """What a person makes of one look at the scene.

    ``stage`` is FETCH, CARRY or WRONG; ``reach_mm`` the perceived robot-to-Mov distance
    (FETCH only, else NaN); ``facing`` whether the robot looks at Mov (FETCH only);
    ``error_mm`` the perceived ``|dist(Mov, WRT) - distance_mm|``.
    """

    stage: str
    reach_mm: float
    facing: bool
    error_mm: float


class _Person:
    """The bookkeeping every person here shares: clock, perception, the button, the ending.

    Subclasses define ``name``, ``KNOBS``, :meth:`_start` (first snapshot) and
    :meth:`_watch` (every later step while still teaching). Decisions are scheduled as
    presses that land after a reaction delay; :meth:`observe` lands at most one per step.
    """

    name: ClassVar[str]
    KNOBS: ClassVar[dict[str, Knob]]

    def __init__(
        self, task: Task, rng: np.random.Generator, params: Mapping[str, float] | None = None
    ) -> None:
        if not isinstance(task, Task):
            raise TypeError(f"{self.name}: task must be a Task, got {type(task).__name__}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(
                f"{self.name}: rng must be a numpy.random.Generator, got {type(rng).__name__}"
            )
        self._task = task
        self._rng = rng
        self.params: Mapping[str, float] = MappingProxyType(
            _individual(self.KNOBS, rng, params, self.name)
        )
        self._presses: list[float] = []
        self._log: list[tuple[float, str]] = []
        self.withheld: list[tuple[float, str]] = []  # deserved rewards left silent (SILENT)
        self._queue: list[tuple[float, str]] = []  # (landing time, reason), in landing order
        self._percepts: dict[str, tuple[float, float, float]] = {}
        self._done = False
        self._gave_up = False
        self._t0 = 0.0
        self._t_prev: float | None = None
        self._pose_prev: np.ndarray | None = None
        self._held_prev = 0
        self._speed = 0.0  # mm/s of the robot's centre over the last step
        self._turn = 0.0  # rad/s of the robot's heading over the last step
        self._last_decision_t = 0.0  # when the person last decided to press

    # --- the Teacher protocol ------------------------------------------------------------

    @property
    def task(self) -> Task:
        return self._task

    @property
    def satisfied(self) -> bool:
        """Done teaching (also after giving up), once every decided press has landed."""
        return self._done and not self._queue

    @property
    def gave_up(self) -> bool:
        return self._gave_up

    @property
    def presses(self) -> list[float]:
        return self._presses

    @property
    def log(self) -> list[tuple[float, str]]:
        return self._log

    def observe(self, t: float, snap: Snapshot) -> bool:
        """Watch the world at time ``t``; ``True`` when a press lands at this step.

        Parameters
        ----------
        t : float
            Simulated time in seconds; must not decrease between calls.
        snap : Snapshot
            The world at ``t``.
        """
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"{self.name}: t must be finite, got {t!r}")
        if not isinstance(snap, Snapshot):
            raise TypeError(f"{self.name}: snap must be a Snapshot, got {type(snap).__name__}")
        if self._t_prev is None:
            self._task.check_fits(snap)
            self._t0 = t
            self._last_decision_t = t
            self._held_prev = snap.held
            self._pose_prev = snap.robot
            self._t_prev = t
            self._start(t, snap)
        else:
            if t < self._t_prev:
                raise ValueError(f"{self.name}: time went backwards ({t} < {self._t_prev})")
            dt = t - self._t_prev
            if dt > 0.0:
                r, q = snap.robot, self._pose_prev
                self._speed = math.hypot(r[0] - q[0], r[1] - q[1]) / dt
                self._turn = abs(wrap_angle(float(r[2] - q[2]))) / dt
            self._t_prev = t
            if not self._done:
                self._watch(t, snap)
            self._pose_prev = snap.robot
            self._held_prev = snap.held
        return self._land(t)

    # --- for the persons -----------------------------------------------------------------

    def _start(self, t: float, snap: Snapshot) -> None:
        raise NotImplementedError

    def _watch(self, t: float, snap: Snapshot) -> None:
        raise NotImplementedError

    def _land(self, t: float) -> bool:
        if self._queue and self._queue[0][0] <= t:
            _, reason = self._queue.pop(0)
            self._presses.append(t)
            self._log.append((t, reason))
            return True
        return False

    def _what(self) -> str:
        return "the robot" if self._task.mov == 0 else f"ball {self._task.mov}"

    def _seen(self, key: str, true_mm: float, t: float) -> float:
        """A perceived distance: Weber noise and a personal bias (WEBER).

        A change smaller than one Weber fraction since the last estimate of ``key`` goes
        unnoticed (the old estimate is kept), except that a still scene is re-estimated
        every ``REFRESH_S`` seconds.
        """
        weber = self.params["weber"]
        old = self._percepts.get(key)
        if old is not None:
            true0, seen0, t_seen = old
            if abs(true_mm - true0) <= weber * true0 and t - t_seen < REFRESH_S:
                return seen0
        noise = 1.0 + weber * float(self._rng.standard_normal())
        seen = max(true_mm * (1.0 + self.params["distance_bias"]) * noise, 0.0)
        self._percepts[key] = (true_mm, seen, t)
        return seen

    def _view(self, t: float, snap: Snapshot) -> _View:
        """Look at the scene: the stage of the task and the perceived distances."""
        task = self._task
        mov, held = task.mov, snap.held
        if mov == 0:
            stage = CARRY if held == 0 else WRONG
        elif held == mov:
            stage = CARRY
        else:
            stage = FETCH if held == 0 else WRONG
        sep = self._seen("separation", separation(snap, mov, task.wrt), t)
        error = abs(sep - task.distance_mm)
        reach, facing = math.nan, False
        if stage == FETCH:
            reach = self._seen("reach", separation(snap, 0, mov), t)
            bx, by = snap.balls[mov - 1]
            x, y, heading = snap.robot
            facing = abs(wrap_angle(math.atan2(by - y, bx - x) - heading)) <= FACING_RAD
        return _View(stage, reach, facing, error)

    def _reaction(self, median_s: float) -> float:
        """One reaction delay around the person's median, log-normal (DELAY)."""
        if median_s <= 0.0:
            return 0.0
        delay = median_s * math.exp(DELAY_SPREAD * float(self._rng.standard_normal()))
        return min(max(delay, DELAY_RANGE_S[0]), DELAY_RANGE_S[1])

    def _press(self, t: float, reason: str, delay_s: float) -> None:
        """Decide at ``t`` to press; it lands ``delay_s`` later (after any earlier press)."""
        land = t + delay_s
        if self._queue:
            land = max(land, self._queue[-1][0] + MIN_GAP_S)
        self._queue.append((land, reason))
        self._last_decision_t = t

    def _press_again(self, reason: str, gap_s: float) -> None:
        """A second press ``gap_s`` after the last decided one (double tap, hesitant pair)."""
        self._queue.append((self._queue[-1][0] + max(gap_s, MIN_GAP_S), reason))

    def _deserved(
        self,
        t: float,
        reason: str,
        *,
        silence: float,
        delay_s: float,
        double: float = 0.0,
        double_gap_s: tuple[float, float] = (0.12, 0.25),
        double_reason: str = "double tap",
    ) -> bool:
        """A reward the person means to give: maybe withheld (SILENT), maybe doubled."""
        if self._rng.random() < silence:
            self.withheld.append((t, reason))
            return False
        self._press(t, reason, self._reaction(delay_s))
        if double > 0.0 and self._rng.random() < double:
            gap = float(self._rng.uniform(*double_gap_s))
            self._press_again(f"{reason} ({double_reason})", gap)
        return True

    def _finish(self, gave_up: bool = False) -> None:
        """Stop teaching; a person giving up presses no more (BORED)."""
        self._done = True
        if gave_up:
            self._gave_up = True
            self._queue.clear()


def _knobs(**knobs: Knob) -> dict[str, Knob]:
    return dict(knobs)


class ImprovementCoach(_Person):
    """A coach who rewards each new best and then expects more.

    Every look (they follow the motion) turns the scene into a progress score: in
    ``[0, 1)`` while fetching (a quarter for facing Mov, the rest for closing in on it), in
    ``[1, 2]`` once Mov is held (or, for Mov = 0, from the start), rising as the perceived
    separation error falls. A press needs the score to beat the best so far by the current
    margin, and the margin grows after each reward (BAR). Early on a step in the right
    direction that falls short is sometimes rewarded anyway (POS); a long silence with the
    robot still trying may earn an encouragement (POS). Satisfied when the task is held
    within their tolerance for ``hold_s``; leaving the goal early tightens that tolerance
    (BAR). Gives up after ``patience_s`` without a new best (BORED).

    Parameters
    ----------
    task : Task
    rng : numpy.random.Generator
    params : mapping of str to float, optional
        Overrides of :attr:`KNOBS`.
    """

    name: ClassVar[str] = "improvement_coach"
    KNOBS: ClassVar[dict[str, Knob]] = _knobs(
        look_s=Knob((0.2, 0.5), (0.05, 10.0), "LOOK", "s between looks; follows the motion"),
        delay_s=Knob((0.25, 0.6), (0.0, 3.0), "DELAY", "median reaction delay, s"),
        think_s=Knob((0.3, 1.0), (0.0, 3.0), "DELAY", "extra delay judging the goal, s"),
        silence=Knob((0.1, 0.4), (0.0, 0.95), "SILENT", "chance a deserved press is withheld"),
        mistake=Knob((0.03, 0.1), (0.0, 0.5), "ERR", "chance of pressing on a clear setback"),
        weber=Knob((0.02, 0.05), (0.0, 0.2), "WEBER", "Weber fraction of distance estimates"),
        distance_bias=Knob((-0.04, 0.04), (-0.3, 0.3), "WEBER", "relative distance bias"),
        tolerance=Knob((0.09, 0.16), (0.01, 0.5), "WEBER", "close enough, fraction of distance"),
        tighten=Knob((0.75, 0.95), (0.3, 1.0), "BAR", "tolerance factor after an early exit"),
        margin=Knob((0.08, 0.16), (0.01, 0.5), "BAR", "first step over the best, score units"),
        bar_growth=Knob((1.05, 1.2), (1.0, 2.0), "BAR", "margin factor after each new best"),
        double_tap=Knob((0.3, 0.7), (0.0, 1.0), "DOUBLE", "chance of a double tap, pick-up/goal"),
        near_miss=Knob((0.2, 0.5), (0.0, 1.0), "POS", "initial chance to reward a near miss"),
        bias_decay_s=Knob((60.0, 150.0), (1.0, 1e4), "POS", "s for the near-miss bias to fade"),
        encourage_after_s=Knob((15.0, 35.0), (1.0, 1e4), "POS", "dry spell before encouraging"),
        encourage=Knob((0.4, 0.8), (0.0, 1.0), "POS", "first chance to encourage, then halves"),
        hold_s=Knob((1.5, 4.0), (0.0, 60.0), "BORED", "s the goal must be held to satisfy"),
        patience_s=Knob((70.0, 160.0), (5.0, 1e4), "BORED", "s without a new best to give up"),
    )
    MAX_MARGIN: ClassVar[float] = 0.45  # the bar stops rising: a whole stage is never asked

    def _start(self, t: float, snap: Snapshot) -> None:
        p = self.params
        self._tol = p["tolerance"] * self._task.distance_mm
        self._tol_floor = max(0.5 * self._tol, 2.0 * p["weber"] * self._task.distance_mm)
        self._margin = p["margin"]
        self._best = -math.inf
        self._prev_score: float | None = None
        self._reach_ref: float | None = None
        self._err_ref: float | None = None
        self._next_look = t
        self._last_best_t = t
        self._last_effort_t = -math.inf
        self._n_near_misses = 0
        self._dry_from = t
        self._n_encouraged = 0
        self._goal_since: float | None = None
        self._look_pose = snap.robot
        self._watch(t, snap)

    def _score(self, view: _View) -> float:
        """Progress in score units: ``[0, 1)`` fetching, ``[1, 2]`` placing (SHAPE)."""
        if view.stage == FETCH:
            if self._reach_ref is None:
                self._reach_ref = max(view.reach_mm, 400.0)
            closeness = 1.0 - min(view.reach_mm / self._reach_ref, 1.0)
            return 0.25 * view.facing + 0.75 * closeness
        if view.stage == CARRY:
            if self._err_ref is None:
                self._err_ref = max(view.error_mm, 300.0)
            return 2.0 - min(view.error_mm / self._err_ref, 1.0)
        return 0.0

    def _watch(self, t: float, snap: Snapshot) -> None:
        p = self.params
        if t - self._last_best_t > p["patience_s"]:
            self._finish(gave_up=True)
            return
        if t < self._next_look:
            return
        self._next_look = t + p["look_s"] * math.exp(0.3 * float(self._rng.standard_normal()))
        r, q = snap.robot, self._look_pose
        drove = math.hypot(r[0] - q[0], r[1] - q[1]) > 20.0  # effort is driving somewhere
        moved = drove or abs(wrap_angle(float(r[2] - q[2]))) > 0.1
        self._look_pose = r
        view = self._view(t, snap)
        score = self._score(view)
        prev, self._prev_score = self._prev_score, score
        if prev is None:  # the starting position is the baseline, nothing to reward yet
            self._best = score
            return
        what, elapsed = self._what(), t - self._t0
        tol = self._tol * (GOAL_HYSTERESIS if self._goal_since is not None else 1.0)
        if view.stage == CARRY and view.error_mm <= tol:
            self._last_best_t = t
            if self._goal_since is None:
                self._goal_since = t
                self._best = max(self._best, score)
                self._deserved(
                    t, f"goal: {what} at {view.error_mm:.0f} mm from the wanted distance",
                    silence=0.5 * p["silence"], delay_s=p["delay_s"] + p["think_s"],
                    double=p["double_tap"],
                )
            elif t - self._goal_since >= p["hold_s"]:
                self._deserved(t, "held it: well done", silence=p["silence"],
                               delay_s=p["delay_s"])
                self._finish()
            return
        if self._goal_since is not None:  # left the goal too soon: be more precise (BAR)
            self._goal_since = None
            self._tol = max(self._tol * p["tighten"], self._tol_floor)
        if score > self._best + self._margin:
            picked_up = self._best < 1.0 <= score
            self._best = score
            self._margin = min(self._margin * p["bar_growth"], self.MAX_MARGIN)
            self._last_best_t = t
            if picked_up:
                reason = f"new best: picked up {what}"
            elif view.stage == FETCH:
                reason = f"new best: closer to {what} ({view.reach_mm:.0f} mm)"
            else:
                reason = f"new best: {what} {view.error_mm:.0f} mm from the wanted distance"
            self._deserved(t, reason, silence=p["silence"], delay_s=p["delay_s"],
                           double=p["double_tap"] if picked_up else 0.0)
        elif drove and score > prev + 0.02 and score > self._best - self._margin:
            chance = p["near_miss"] * math.exp(-elapsed / p["bias_decay_s"])
            chance *= 0.6**self._n_near_misses  # a good try, once again, is less news
            if t - self._last_effort_t > 3.0 and self._rng.random() < chance:
                self._last_effort_t = t
                self._n_near_misses += 1
                self._press(t, "near miss: good try", self._reaction(p["delay_s"]))
        elif score < prev - self._margin and self._rng.random() < p["mistake"]:
            self._press(t, "misjudged a setback as progress", self._reaction(p["delay_s"]))
        if t - max(self._last_decision_t, self._dry_from) > p["encourage_after_s"] and moved:
            self._dry_from = t
            if self._rng.random() < p["encourage"] * 0.5**self._n_encouraged:
                self._n_encouraged += 1
                self._press(t, "encouragement after a dry spell", self._reaction(p["delay_s"]))


class TiringTeacher(_Person):
    """An end-of-day teacher whose attention and consistency drift over the session.

    Fatigue ``f`` rises linearly from 0 to 1 over ``fatigue_s``. Attention alternates
    between glancing (every ``look_s * (1 + f)`` seconds) and lapses whose rate and length
    grow with ``f``; during a lapse nothing is seen (LOOK). Silence, reaction delay and
    slips grow with ``f`` (SILENT, DELAY, ERR). Rewards steps relative to what they last
    took note of (SHAPE): turning to face Mov, each ``approach_step`` of the way to it, the
    pick-up, each ``carry_step`` of the separation error; facing and approach are rewarded
    only with chance ``basic_keep`` once a pick-up has been seen or ``BASICS_SHOWN`` of them
    have been rewarded (BAR). Early on a near miss
    of the goal may be rewarded (POS). Satisfied on first seeing the task done with the
    robot settled; gives up when bored (``quit_s``) or after a dry spell that shortens with
    fatigue (BORED).

    Parameters
    ----------
    task : Task
    rng : numpy.random.Generator
    params : mapping of str to float, optional
        Overrides of :attr:`KNOBS`.
    """

    name: ClassVar[str] = "tiring_teacher"
    KNOBS: ClassVar[dict[str, Knob]] = _knobs(
        fatigue_s=Knob((120.0, 360.0), (1.0, 1e4), "BORED", "s until fully tired"),
        look_s=Knob((0.4, 0.9), (0.05, 10.0), "LOOK", "s between glances when fresh"),
        lapses_per_min=Knob((1.0, 4.0), (0.0, 60.0), "LOOK", "attention lapses a minute, fresh"),
        lapse_s=Knob((1.5, 5.0), (0.1, 60.0), "LOOK", "mean length of a lapse when fresh, s"),
        silence_start=Knob((0.1, 0.3), (0.0, 0.95), "SILENT", "chance to withhold, fresh"),
        silence_end=Knob((0.45, 0.8), (0.0, 0.95), "SILENT", "chance to withhold, tired"),
        delay_s=Knob((0.3, 0.6), (0.0, 3.0), "DELAY", "median reaction delay when fresh, s"),
        delay_growth=Knob((0.5, 1.5), (0.0, 5.0), "DELAY", "relative delay increase when tired"),
        mistake=Knob((0.03, 0.08), (0.0, 0.5), "ERR", "chance to press on a setback, fresh"),
        weber=Knob((0.03, 0.06), (0.0, 0.2), "WEBER", "Weber fraction of distance estimates"),
        distance_bias=Knob((-0.04, 0.04), (-0.3, 0.3), "WEBER", "relative distance bias"),
        tolerance=Knob((0.1, 0.2), (0.01, 0.5), "WEBER", "close enough, fraction of distance"),
        approach_step=Knob((0.2, 0.35), (0.02, 1.0), "SHAPE", "approach fraction per reward"),
        carry_step=Knob((0.15, 0.3), (0.02, 1.0), "SHAPE", "error fraction per carry reward"),
        basic_keep=Knob((0.2, 0.5), (0.0, 1.0), "BAR", "chance basics still earn a press"),
        double_tap=Knob((0.15, 0.4), (0.0, 1.0), "DOUBLE", "chance of a double tap"),
        near_miss=Knob((0.2, 0.5), (0.0, 1.0), "POS", "chance to reward a near miss, fresh"),
        quit_s=Knob((240.0, 540.0), (1.0, 1e4), "BORED", "s after which they stop, bored"),
        patience_s=Knob((60.0, 150.0), (5.0, 1e4), "BORED", "dry spell to give up, fresh, s"),
    )
    MAX_FACING_REWARDS: ClassVar[int] = 3  # after a few, turning to the ball is old news (BAR)
    BASICS_SHOWN: ClassVar[int] = 4  # facing/approach steps after which they are "shown" (BAR)

    def _start(self, t: float, snap: Snapshot) -> None:
        self._next_look = t
        self._lapse_until: float | None = None
        self._next_lapse = t + self._lapse_gap(0.0)
        self._last_progress_t = t
        self._near_miss_seen = False
        self._stage: str | None = None
        self._facing = False
        self._n_facing = 0
        self._n_basics = 0
        self._n_pickups = 0
        self._reach_ref = self._reach_anchor = 0.0
        self._err_ref = self._err_anchor = 0.0
        self._watch(t, snap)

    def _fatigue(self, t: float) -> float:
        return min((t - self._t0) / self.params["fatigue_s"], 1.0)

    def _lapse_gap(self, f: float) -> float:
        rate = self.params["lapses_per_min"] * (1.0 + 2.0 * f) / 60.0
        return math.inf if rate <= 0.0 else float(self._rng.exponential(1.0 / rate))

    def _watch(self, t: float, snap: Snapshot) -> None:
        p = self.params
        f = self._fatigue(t)
        if t - self._t0 > p["quit_s"]:
            self._finish(gave_up=True)
            return
        if t - self._last_progress_t > p["patience_s"] * (1.0 - 0.4 * f):
            self._finish(gave_up=True)
            return
        if self._lapse_until is not None:  # looking elsewhere (LOOK)
            if t < self._lapse_until:
                return
            self._lapse_until = None
            self._next_lapse = t + self._lapse_gap(f)
            self._next_look = t
        elif t >= self._next_lapse:
            mean = p["lapse_s"] * (1.0 + 2.0 * f)
            self._lapse_until = t + float(self._rng.exponential(mean))
            return
        if t < self._next_look:
            return
        jitter = math.exp(0.3 * float(self._rng.standard_normal()))
        self._next_look = t + p["look_s"] * (1.0 + f) * jitter
        self._judge(t, self._view(t, snap), f)

    def _judge(self, t: float, view: _View, f: float) -> None:
        p = self.params
        what = self._what()
        silence = p["silence_start"] + (p["silence_end"] - p["silence_start"]) * f
        delay = p["delay_s"] * (1.0 + p["delay_growth"] * f)
        mistake = p["mistake"] * (1.0 + f)
        first, was, self._stage = self._stage is None, self._stage, view.stage
        if view.stage == FETCH and was != FETCH:  # start, or the ball was dropped
            self._reach_ref = self._reach_anchor = max(view.reach_mm, 300.0)
        if view.stage == CARRY and was != CARRY:
            self._err_ref = self._err_anchor = max(view.error_mm, 200.0)
        was_facing, self._facing = self._facing, view.facing
        if first:
            return
        shown = self._n_pickups > 0 or self._n_basics >= self.BASICS_SHOWN
        basics = p["basic_keep"] if shown else 1.0
        tol = p["tolerance"] * self._task.distance_mm
        if view.stage == CARRY and view.error_mm <= tol and self._speed < 100.0:
            self._last_progress_t = t
            self._deserved(t, f"done: {what} at the right distance", silence=0.5 * silence,
                           delay_s=delay, double=p["double_tap"])
            self._finish()
        elif view.stage == CARRY and was == FETCH:
            self._n_pickups += 1
            self._last_progress_t = t
            self._deserved(t, f"picked up {what}", silence=silence, delay_s=delay,
                           double=p["double_tap"])
        elif view.stage == FETCH:
            step = p["approach_step"] * self._reach_ref
            if view.facing and not was_facing and self._n_facing < self.MAX_FACING_REWARDS:
                self._n_facing += 1
                self._last_progress_t = t
                if self._rng.random() < basics:
                    self._n_basics += 1
                    self._deserved(t, f"facing {what}", silence=silence, delay_s=delay)
            elif view.reach_mm <= self._reach_anchor - step:
                self._reach_anchor = view.reach_mm
                self._last_progress_t = t
                if self._rng.random() < basics:
                    self._n_basics += 1
                    self._deserved(t, f"getting closer to {what} ({view.reach_mm:.0f} mm)",
                                   silence=silence, delay_s=delay)
            elif view.reach_mm >= self._reach_anchor + step or (was_facing and not view.facing):
                self._reach_anchor = max(self._reach_anchor, view.reach_mm)
                if self._rng.random() < mistake:
                    self._press(t, "slip: pressed as it turned or moved away",
                                self._reaction(delay))
        elif view.stage == CARRY:
            step = p["carry_step"] * self._err_ref
            if view.error_mm <= self._err_anchor - step:
                self._err_anchor = view.error_mm
                self._last_progress_t = t
                self._deserved(t, f"moving {what} the right way ({view.error_mm:.0f} mm off)",
                               silence=silence, delay_s=delay)
            elif view.error_mm >= self._err_anchor + step:
                self._err_anchor = view.error_mm
                if self._rng.random() < mistake:
                    self._press(t, "slip: pressed as it went the wrong way",
                                self._reaction(delay))
            elif view.error_mm <= 2.0 * tol and not self._near_miss_seen:
                self._near_miss_seen = True  # once per approach to the goal
                if self._rng.random() < p["near_miss"] * (1.0 - f):
                    self._press(t, "almost there (near miss)", self._reaction(delay))
            if view.error_mm > 2.0 * tol:
                self._near_miss_seen = False


class FirstTimeUser(_Person):
    """Someone who has never used the button, and learns to use it while teaching.

    Experience is the number of presses landed so far, ``n``; with
    ``x = exp(-n / learn_presses)`` the median delay is
    ``delay_final + (delay_first - delay_final) * x`` (DELAY), the chance of a hesitant
    second press is ``pair_first * x`` and the silence rate falls from ``silence_first``
    towards ``silence_final`` (SILENT). They may try the button once near the start (ERR).
    They watch closely but judge when the robot has stood still for ``still_s`` (or after
    ``wait_max_s`` of motion) (LOOK), comparing with their previous judgment: results
    first (a separation clearly closer to the wanted one, SHAPE), approach and facing only
    as effort with a chance ``effort * x`` that fades as they get the hang of it (POS, BAR).
    The visible pick-up of Mov is exciting: a press, often a pair (DOUBLE). When the task
    looks done they press and look again ``confirm_s`` later; still done means satisfied.
    A no-progress judgment may still earn an unsure press (ERR). Gives up after
    ``patience_s`` without progress (BORED).

    Parameters
    ----------
    task : Task
    rng : numpy.random.Generator
    params : mapping of str to float, optional
        Overrides of :attr:`KNOBS`; ``delay_final`` may not exceed ``delay_first`` and
        ``silence_final`` may not exceed ``silence_first``.
    """

    name: ClassVar[str] = "first_time_user"
    KNOBS: ClassVar[dict[str, Knob]] = _knobs(
        delay_first=Knob((0.9, 2.0), (0.0, 4.0), "DELAY", "median delay of the first press, s"),
        delay_final=Knob((0.35, 0.7), (0.0, 4.0), "DELAY", "median delay once practised, s"),
        learn_presses=Knob((3.0, 8.0), (0.1, 1e3), "NOVICE", "presses to learn the timing"),
        pair_first=Knob((0.5, 0.9), (0.0, 1.0), "NOVICE", "chance of a hesitant pair, at first"),
        pair_gap_s=Knob((0.35, 0.9), (0.12, 5.0), "NOVICE", "gap inside a hesitant pair, s"),
        try_button=Knob((0.2, 0.7), (0.0, 1.0), "NOVICE", "chance of trying the button at start"),
        silence_first=Knob((0.4, 0.7), (0.0, 0.95), "SILENT", "chance to withhold, at first"),
        silence_final=Knob((0.15, 0.35), (0.0, 0.95), "SILENT", "chance to withhold, practised"),
        mistake=Knob((0.05, 0.12), (0.0, 0.5), "ERR", "chance of an unsure press, no progress"),
        weber=Knob((0.03, 0.06), (0.0, 0.2), "WEBER", "Weber fraction of distance estimates"),
        distance_bias=Knob((-0.05, 0.05), (-0.3, 0.3), "WEBER", "relative distance bias"),
        tolerance=Knob((0.12, 0.25), (0.01, 0.5), "WEBER", "close enough, fraction of distance"),
        progress_step=Knob((0.15, 0.3), (0.02, 1.0), "SHAPE", "error fraction that is progress"),
        effort=Knob((0.3, 0.7), (0.0, 1.0), "POS", "initial chance to reward effort"),
        still_s=Knob((0.3, 1.0), (0.0, 10.0), "LOOK", "s of stillness before judging"),
        wait_max_s=Knob((4.0, 9.0), (0.5, 120.0), "LOOK", "s of motion before judging anyway"),
        confirm_s=Knob((1.0, 2.5), (0.0, 30.0), "BORED", "s before the confirming look"),
        patience_s=Knob((80.0, 200.0), (5.0, 1e4), "BORED", "s without progress to give up"),
    )

    def __init__(
        self, task: Task, rng: np.random.Generator, params: Mapping[str, float] | None = None
    ) -> None:
        super().__init__(task, rng, params)
        p = self.params
        if p["delay_final"] > p["delay_first"]:
            raise ValueError(f"{self.name}: parameter 'delay_final' ({p['delay_final']}) "
                             f"must not exceed 'delay_first' ({p['delay_first']})")
        if p["silence_final"] > p["silence_first"]:
            raise ValueError(f"{self.name}: parameter 'silence_final' ({p['silence_final']}) "
                             f"must not exceed 'silence_first' ({p['silence_first']})")

    def _start(self, t: float, snap: Snapshot) -> None:
        p = self.params
        self._try_at = t + float(self._rng.uniform(1.0, 6.0))
        self._will_try = bool(self._rng.random() < p["try_button"])
        self._still_since: float | None = t
        self._judged_stop = True  # the starting scene is the baseline, judged just below
        self._last_progress_t = t
        self._goal_seen_t: float | None = None
        self._rewarded_facing = False
        self._reach_ref = self._reach_last = math.nan
        self._err_ref = self._err_last = math.nan
        self._stage_last: str | None = None
        self._judge(t, self._view(t, snap), still=True)

    def _inexperience(self) -> float:
        return math.exp(-len(self._presses) / self.params["learn_presses"])

    def _reward(self, t: float, reason: str, excited: bool = False) -> None:
        p, x = self.params, self._inexperience()
        silence = p["silence_final"] + (p["silence_first"] - p["silence_final"]) * x
        pair = min(p["pair_first"] * x + (0.3 if excited else 0.0), 1.0)
        gap = p["pair_gap_s"]
        self._deserved(t, reason, silence=0.5 * silence if excited else silence,
                       delay_s=p["delay_final"] + (p["delay_first"] - p["delay_final"]) * x,
                       double=pair, double_gap_s=(0.7 * gap, 1.3 * gap),
                       double_reason="again, unsure it registered")

    def _unsure(self, t: float, reason: str) -> None:
        p, x = self.params, self._inexperience()
        self._press(t, reason, self._reaction(
            p["delay_final"] + (p["delay_first"] - p["delay_final"]) * x))

    def _watch(self, t: float, snap: Snapshot) -> None:
        p = self.params
        if t - self._last_progress_t > p["patience_s"]:
            self._finish(gave_up=True)
            return
        if self._will_try and t >= self._try_at:
            self._will_try = False
            self._unsure(t, "trying out the button")
        mov = self._task.mov
        if snap.held != self._held_prev and snap.held != 0:  # the grab is plain to see
            if snap.held == mov:
                self._last_progress_t = t
                self._reward(t, f"it grabbed {self._what()}!", excited=True)
            elif self._rng.random() < p["mistake"]:
                self._unsure(t, f"pressed when it grabbed ball {snap.held} (not the one)")
        if self._speed < 20.0 and self._turn < 0.1:
            if self._still_since is None:
                self._still_since, self._judged_stop = t, False
        else:
            self._still_since = None
        if self._goal_seen_t is not None:
            if t - self._goal_seen_t >= p["confirm_s"]:
                self._confirm(t, snap)
            return
        stopped = self._still_since is not None and t - self._still_since >= p["still_s"]
        if stopped and not self._judged_stop:
            self._judged_stop = True
            self._judge(t, self._view(t, snap), still=True)
        elif self._still_since is None and t - self._last_judgment_t >= p["wait_max_s"]:
            self._judge(t, self._view(t, snap), still=False)

    def _confirm(self, t: float, snap: Snapshot) -> None:
        view = self._view(t, snap)
        tol = GOAL_HYSTERESIS * self.params["tolerance"] * self._task.distance_mm
        if view.stage == CARRY and view.error_mm <= tol:
            self._last_progress_t = t
            self._finish()
        else:
            self._goal_seen_t = None
            self._last_judgment_t = t

    def _judge(self, t: float, view: _View, *, still: bool) -> None:
        p, what = self.params, self._what()
        self._last_judgment_t = t
        first = self._stage_last is None
        new_stage, self._stage_last = view.stage != self._stage_last, view.stage
        if view.stage == FETCH and new_stage:  # the start, or the ball was dropped
            self._reach_ref = self._reach_last = max(view.reach_mm, 300.0)
            return
        if view.stage == CARRY and new_stage:  # the start (Mov = 0), or the pick-up
            self._err_ref = max(view.error_mm, 200.0)
            self._err_last = view.error_mm
            if first:  # the starting position is the baseline
                return
        tol = p["tolerance"] * self._task.distance_mm
        effort = p["effort"] * self._inexperience()
        if view.stage == CARRY and view.error_mm <= tol:
            self._last_progress_t = t
            self._goal_seen_t = t
            self._reward(t, f"that's it: {what} at the right distance", excited=True)
        elif view.stage == CARRY and view.error_mm <= self._err_last - max(
                p["progress_step"] * self._err_ref, 0.5 * tol):
            self._err_last = view.error_mm
            self._last_progress_t = t
            self._reward(t, f"{what} stopped closer to the right distance")
        elif view.stage == FETCH and view.reach_mm <= self._reach_last - (
                p["progress_step"] * self._reach_ref):
            self._reach_last = view.reach_mm
            self._last_progress_t = t
            if self._rng.random() < effort:
                self._reward(t, f"it went towards {what} (effort)")
        elif view.stage == FETCH and still and view.facing and not self._rewarded_facing:
            self._rewarded_facing = True
            self._last_progress_t = t
            if self._rng.random() < effort:
                self._reward(t, f"it is looking at {what} (effort)")
        else:
            if view.stage == CARRY:  # moved away: coming back will count again
                self._err_last = min(max(self._err_last, view.error_mm), self._err_ref)
            elif view.stage == FETCH:
                self._reach_last = min(max(self._reach_last, view.reach_mm), self._reach_ref)
            if self._rng.random() < p["mistake"]:
                self._unsure(t, "unsure press: thought that might be good")


BLIND3_TEACHERS: dict[str, type[_Person]] = {
    cls.name: cls for cls in (ImprovementCoach, TiringTeacher, FirstTimeUser)
}
