"""Three simulated people who teach the robot with one "good!" button, written blind.

Provenance: this module was written blind to the learner. Its author read only
``bayesteach/snapshot.py``, ``bayesteach/task.py`` and ``bayesteach/geometry.py`` (the world
snapshot, the task and the distance helpers) and a short list of findings about how people
give reward-button feedback (cited per parameter below). No learner, model, other teacher,
test, document or benchmark of the project was opened, and no learner was run against these
people while they were being written. Run them by import path, e.g.
``bayesteach.teaching.blind2:GlancingParent``, ``bayesteach.teaching.blind2:MethodicalEngineer``
and ``bayesteach.teaching.blind2:EagerKid``; :data:`BLIND2_TEACHERS` lists the three.

Each class is a type of person; the seed picks one individual of that type: how often they
stay silent, how biased their eye is and what they call "close enough" are drawn from the
generator at construction. Every random choice comes from the generator passed in, so a
session is reproducible.

The personas
------------
:class:`GlancingParent` (``glancing_parent``)
    A warm but distracted person who watches for a while, looks away (phone, another child),
    and looks back. While watching she glances at the robot about once a second and rewards
    *progress during motion*: the robot getting closer to the ball she wants moved, carrying
    it the right way, near misses (it got right up to the ball but did not take it), and,
    at the moment it happens, the pickup. When she looks back and the scene is further
    along than she remembers she presses then, late relative to what happened. Her rewards
    thin out as they are repeated and she stops rewarding approaches once she has seen a few
    pickups; after a long dry spell she goes back to encouraging the basics. Medium reaction
    delay with a long tail, silent on a quarter to a half of what she likes, occasional
    double taps on exciting moments, rare misjudged and accidental presses. She is satisfied
    when she has watched the robot keep the task done for a few seconds; she gives up after
    twenty minutes without anything she would reward.

:class:`MethodicalEngineer` (``methodical_engineer``)
    A careful, slow person who never rewards motion: she waits until a movement has ended
    (the robot has come to rest), looks at the result, thinks, and then presses if the result
    beats her current bar; she also rewards the one clear event of the task, the pickup of
    the right ball. Her bar is a ladder: stop at the ball facing it, pick it up, then each
    resting placement must be clearly better than the last rewarded one, down to her own
    (tight) "close enough". She re-looks at a robot that stays at rest, relaxes the bar after
    a long dry spell, rarely stays silent, rarely errs, almost never double taps. When it
    rests at the right distance she presses, looks again a few seconds later, and if it is
    still right presses once more and is done; she gives up after forty minutes without a
    deserved reward.

:class:`EagerKid` (``eager_kid``)
    An impatient, excitable child who watches the motion itself and *anticipates*: he
    presses while the robot drives toward the right ball (before it gets there: "gonna get
    it!") and while it carries the ball the right way, in bursts of several quick taps, with
    a short reaction delay. He rewards the pickup with a bigger burst and cheers with a
    last burst, then stops, as soon as he sees the robot hold the task roughly done for a
    moment (his "close enough" is generous and his eye is noisy). He gets bored of rewarding
    the same thing again and again (his interest in each kind of reward decays, and recovers
    slowly), sometimes presses just because the robot moved, fidgets onto the button, and
    gives up after ten minutes without anything new to cheer.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import separation, wrap_angle
from ..snapshot import Snapshot
from ..task import Task

__all__ = ["GlancingParent", "MethodicalEngineer", "EagerKid", "BLIND2_TEACHERS"]

_RATE_TAU_S = 0.3  # smoothing of the motion a person sees (speed, closing rates)
_APPROACH_SCALE_MM = 2500.0  # room-sized distances for the "how far along" score
_PLACE_SCALE_MM = 1500.0


@dataclass(frozen=True, slots=True)
class _View:
    """What is plainly visible at one instant (true values; the eye's errors come later)."""

    x: float
    y: float
    heading: float
    held: int
    sep: float  # dist(Mov, WRT), centre to centre
    err: float  # |sep - distance_mm|
    d_mov: float  # robot centre to ball Mov (nan for Mov = 0)
    bear_mov: float  # how far the robot must turn to face ball Mov (0 for Mov = 0)


@dataclass(eq=False)
class _Person:
    """Shared machinery: seeing, the eye's distance errors, press timing, patience.

    Subclasses call :meth:`_begin` from ``__post_init__`` and implement :meth:`_react`.
    """

    task: Task
    rng: np.random.Generator

    # ------------------------------------------------------------------ set-up
    def _begin(
        self,
        *,
        weber: float,
        bias_sd: float,
        tol_frac: tuple[float, float],
        tol_floor_mm: float,
        accident_rate_hz: float,
        patience_s: float,
        noise_tau_s: float = 2.0,
    ) -> None:
        r = self.rng
        self._presses: list[float] = []
        self._log: list[tuple[float, str]] = []
        self._pending: list[tuple[float, int, str]] = []
        self._seq = 0
        self._satisfied = False
        self._gave_up = False
        self._closing = False
        self._weber = float(weber)
        # a person's fixed misjudgement of distances (some over-, some underestimate)
        self._bias = float(np.clip(r.normal(0.0, bias_sd), -2.0 * bias_sd, 2.0 * bias_sd))
        # a slowly wandering judgement error (re-looking gives a slightly different estimate)
        self._noise = float(r.normal(0.0, weber))
        self._noise_tau = float(noise_tau_s)
        self._tol = max(float(tol_floor_mm), float(r.uniform(*tol_frac)) * self.task.distance_mm)
        self._accident_rate = float(accident_rate_hz)
        self._patience = float(patience_s)
        self._prev: _View | None = None
        self._prev_t: float | None = None
        self._t0: float | None = None
        self._dt = 0.0
        self._speed = 0.0  # mm/s, smoothed
        self._turn = 0.0  # rad/s, smoothed
        self._derr = 0.0  # d err / dt, mm/s, smoothed (negative: getting right)
        self._dmov = 0.0  # d d_mov / dt, mm/s, smoothed (negative: approaching Mov)
        self._last_deserved = 0.0

    # ------------------------------------------------------------------ protocol
    @property
    def satisfied(self) -> bool:
        return self._satisfied

    @property
    def gave_up(self) -> bool:
        return self._gave_up

    @property
    def presses(self) -> list[float]:
        return list(self._presses)

    @property
    def log(self) -> list[tuple[float, str]]:
        return list(self._log)

    def observe(self, t: float, snap: Snapshot) -> bool:
        """Watch the world at time ``t``; True when a press lands at this step."""
        if self._satisfied:
            return False
        t = float(t)
        v = self._sense(t, snap)
        if self._t0 is None:
            self._t0 = t
            self._last_deserved = t
        if not self._closing:
            self._react(t, v)
        if not self._closing:
            if self._dt > 0 and self.rng.random() < self._accident_rate * self._dt:
                self._push(t, "accidental press")
            if t - self._last_deserved > self._patience:
                self._pending.clear()
                self._gave_up = True
                self._satisfied = True
                return False
        landed = False
        if self._pending and self._pending[0][0] <= t + 1e-9:
            _, _, reason = heapq.heappop(self._pending)
            self._presses.append(t)
            self._log.append((t, reason))
            landed = True
        if self._closing and not self._pending:
            self._satisfied = True
        return landed

    # ------------------------------------------------------------------ to override
    def _react(self, t: float, v: _View) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    # ------------------------------------------------------------------ seeing
    def _look(self, snap: Snapshot) -> _View:
        task = self.task
        if self._prev is None:
            task.check_fits(snap)
        rx, ry, rh = (float(c) for c in snap.robot)
        sep = separation(snap, task.mov, task.wrt)
        if task.mov > 0:
            bx, by = (float(c) for c in snap.balls[task.mov - 1])
            d_mov = math.hypot(bx - rx, by - ry)
            bear = wrap_angle(math.atan2(by - ry, bx - rx) - rh)
        else:
            d_mov, bear = math.nan, 0.0
        return _View(rx, ry, rh, int(snap.held), sep, abs(sep - task.distance_mm), d_mov, bear)

    def _sense(self, t: float, snap: Snapshot) -> _View:
        v = self._look(snap)
        p = self._prev
        dt = 0.0 if self._prev_t is None else t - self._prev_t
        if p is not None and dt > 0:
            a = 1.0 - math.exp(-dt / _RATE_TAU_S)
            self._speed += a * (math.hypot(v.x - p.x, v.y - p.y) / dt - self._speed)
            self._turn += a * (wrap_angle(v.heading - p.heading) / dt - self._turn)
            if v.held == p.held:
                self._derr += a * ((v.err - p.err) / dt - self._derr)
                if self.task.mov > 0:
                    self._dmov += a * ((v.d_mov - p.d_mov) / dt - self._dmov)
            else:  # the ball jumped into or out of the ring: no motion to read for a moment
                self._derr = 0.0
                self._dmov = 0.0
            k = math.exp(-dt / self._noise_tau)
            self._noise = k * self._noise + math.sqrt(1.0 - k * k) * self._weber * float(
                self.rng.standard_normal()
            )
        self._dt = max(dt, 0.0)
        self._prev = v
        self._prev_t = t
        return v

    def _gain(self) -> float:
        return 1.0 + self._bias + self._noise

    def _perr(self, v: _View) -> float:
        """The separation error as this person judges it by eye (Weber-like, biased)."""
        return abs(v.sep * self._gain() - self.task.distance_mm)

    def _pdmov(self, v: _View) -> float:
        return v.d_mov * self._gain()

    def _right_in_hand(self, v: _View) -> bool:
        """Mov is in the ring (for Mov = 0: nothing is), as :meth:`Task.achieved` asks."""
        return v.held == self.task.mov

    def _score(self, v: _View) -> float:
        """How far along the task looks, 0..2 (approach 0..1, placing 1..2)."""
        if self._right_in_hand(v):
            return 2.0 - min(v.err, _PLACE_SCALE_MM) / _PLACE_SCALE_MM
        if self.task.mov > 0 and v.held == 0:
            return 1.0 - min(v.d_mov, _APPROACH_SCALE_MM) / _APPROACH_SCALE_MM
        return 0.0

    def _moving(self, speed_mm_s: float = 30.0, turn_rad_s: float = 0.3) -> bool:
        return self._speed > speed_mm_s or abs(self._turn) > turn_rad_s

    # ------------------------------------------------------------------ pressing
    def _deserve(self, t: float) -> None:
        """Saw something worth rewarding (pressed or not): keeps patience from running out."""
        self._last_deserved = t

    def _push(self, at: float, reason: str) -> None:
        heapq.heappush(self._pending, (at, self._seq, reason))
        self._seq += 1

    def _taps(
        self, t: float, reason: str, delay: float, taps: int, gap: tuple[float, float]
    ) -> None:
        at = t + delay
        for i in range(taps):
            self._push(at, reason if i == 0 else f"{reason} (tap {i + 1})")
            at += float(self.rng.uniform(*gap))

    def _lognormal(self, median: float, sigma: float, lo_hi: tuple[float, float]) -> float:
        d = median * math.exp(sigma * float(self.rng.standard_normal()))
        return min(lo_hi[1], max(lo_hi[0], d))


# ====================================================================== persona A
@dataclass(eq=False)
class GlancingParent(_Person):
    """A warm, distracted person who rewards progress as she sees it, when she is looking.

    Parameters (the finding each comes from in brackets)

    watch_mean_s, away_mean_s
        Mean lengths (exponential) of her watching and looking-away spells; while away she
        sees nothing [people are distracted and look away; withheld rewards, Loftin et al.].
    glance_s
        About how often, while watching, she judges whether the robot made progress since
        her last glance; she presses *during* motion [shaping: people reward progress toward
        the goal, not only the goal, Thomaz & Breazeal 2008].
    withhold
        Range from which this individual's probability of staying silent on a deserved
        reward is drawn [SABL, Loftin et al.: 10-80 % withheld, trainers differ];
        ``event_withhold_scale`` makes salient events (pickup, arrival) less often missed.
    delay_median_s, delay_sigma, delay_range_s
        Log-normal reaction delay from seeing to the press landing [TAMER, Knox & Stone:
        0.2-0.8 s, sometimes longer]; ``comeback_extra_s`` is added when she has just looked
        back (re-orienting takes time).
    double_tap_p
        Chance a press is a double tap (doubled for exciting events) [people double-tap].
    mistake_p
        Chance, per glance at a robot that moves without progress, that she presses anyway
        because she misjudged it [B-Pref: ~10 % wrong labels]; ``accident_rate_hz`` is the
        rate of presses by sheer accident.
    weber, bias_sd, tol_frac, tol_floor_mm, jnd_floor_mm
        Her eye: relative judgement error (AR(1), a few %), a personal fixed bias, her own
        "close enough" (a fraction of the wanted distance, with a floor), and the smallest
        change of distance she notices as progress [Weber fraction a few %; "close enough"
        is one's own].
    near_miss_mm, near_miss_p
        Rewarding a near miss: the robot got within ``near_miss_mm`` of the ball and went
        away without it; rewarded with this extra probability [positive bias: people reward
        intentions and near misses].
    thin, thin_floor, raise_after, relax_s
        Each repeated progress reward of a kind lowers her chance to press for it again
        (factor ``thin``, not below ``thin_floor``); after ``raise_after`` pickups she no
        longer rewards mere approaches; after ``relax_s`` without anything to reward she goes
        back to encouraging the basics [people change their bar as the learner improves:
        rewards thin out or the bar rises].
    praise_every_s, praise_p, convince_s
        While the task is done she praises now and then; having watched it stay done for
        ``convince_s`` she gives a last press and is satisfied [people stop once satisfied].
    patience_s
        She gives up after this long without seeing anything she would reward [people get
        bored and stop].
    """

    name: str = field(default="glancing_parent", init=False)
    watch_mean_s: float = 14.0
    away_mean_s: float = 4.0
    glance_s: float = 1.2
    withhold: tuple[float, float] = (0.25, 0.5)
    event_withhold_scale: float = 0.5
    delay_median_s: float = 0.55
    delay_sigma: float = 0.45
    delay_range_s: tuple[float, float] = (0.2, 3.0)
    comeback_extra_s: float = 0.5
    comeback_margin: float = 0.08
    double_tap_p: float = 0.12
    mistake_p: float = 0.01
    accident_rate_hz: float = 1.0 / 600.0
    weber: float = 0.05
    bias_sd: float = 0.04
    tol_frac: tuple[float, float] = (0.08, 0.14)
    tol_floor_mm: float = 40.0
    jnd_floor_mm: float = 30.0
    near_miss_mm: float = 320.0
    near_miss_p: float = 0.5
    thin: float = 0.9
    thin_floor: float = 0.3
    raise_after: int = 3
    relax_s: float = 180.0
    praise_every_s: float = 2.0
    praise_p: float = 0.6
    convince_s: float = 4.0
    patience_s: float = 1200.0

    def __post_init__(self) -> None:
        self._begin(
            weber=self.weber,
            bias_sd=self.bias_sd,
            tol_frac=self.tol_frac,
            tol_floor_mm=self.tol_floor_mm,
            accident_rate_hz=self.accident_rate_hz,
            patience_s=self.patience_s,
        )
        r = self.rng
        self._withhold = float(r.uniform(*self.withhold))
        self._watching = True
        self._switch_at: float | None = None
        self._memory = 0.0
        self._seen_held: int | None = None
        self._ref: _View | None = None
        self._min_dmov = math.inf
        self._next_glance = 0.0
        self._pickups = 0
        self._thinned = {"approach": 1.0, "near": 1.0, "carry": 1.0}
        self._last_relax = 0.0
        self._at_goal = False
        self._goal_watched = 0.0
        self._next_praise = 0.0

    def _glance_gap(self) -> float:
        return self.glance_s * float(self.rng.uniform(0.6, 1.4))

    def _decide(
        self,
        t: float,
        reason: str,
        withhold: float,
        double: float | None = None,
        extra_delay: float = 0.0,
    ) -> None:
        r = self.rng
        if r.random() < withhold:
            return
        delay = self._lognormal(self.delay_median_s, self.delay_sigma, self.delay_range_s)
        taps = 2 if r.random() < (self.double_tap_p if double is None else double) else 1
        self._taps(t, reason, delay + extra_delay, taps, (0.12, 0.3))

    def _restart_view(self, t: float, v: _View) -> None:
        self._seen_held = v.held
        self._ref = v
        self._min_dmov = v.d_mov if self.task.mov > 0 else math.inf
        self._next_glance = t + self._glance_gap()

    def _react(self, t: float, v: _View) -> None:
        r = self.rng
        mov = self.task.mov
        w = self._withhold
        if self._switch_at is None:  # first look
            self._switch_at = t + float(r.exponential(self.watch_mean_s))
            self._restart_view(t, v)
            self._last_relax = t
        # attention comes and goes
        if t >= self._switch_at:
            if self._watching:
                self._watching = False
                self._memory = self._score(v)
                self._switch_at = t + float(r.exponential(self.away_mean_s))
                return
            self._watching = True
            self._switch_at = t + float(r.exponential(self.watch_mean_s))
            self._restart_view(t, v)
            if self._score(v) > self._memory + self.comeback_margin and not (
                mov > 0 and v.held == 0 and self._pickups >= self.raise_after
            ):
                self._deserve(t)
                self._decide(t, "looked back: it got further", w, extra_delay=self.comeback_extra_s)
            return
        if not self._watching:
            return
        # after a long dry spell she lowers her expectations again
        if t - max(self._last_deserved, self._last_relax) > self.relax_s:
            self._last_relax = t
            self._pickups = 0
            self._thinned = dict.fromkeys(self._thinned, 1.0)
        # the one clear event: the right ball goes into the ring
        if v.held != self._seen_held:
            if mov > 0 and v.held == mov:
                self._pickups += 1
                self._deserve(t)
                self._decide(
                    t,
                    f"picked up ball {mov}",
                    w * self.event_withhold_scale,
                    double=2 * self.double_tap_p,
                )
            self._restart_view(t, v)
            self._at_goal = False
            return
        # the goal, as she judges it by eye (hysteresis: once there, a little slack)
        if self._right_in_hand(v) and self._perr(v) <= self._tol * (1.3 if self._at_goal else 1.0):
            if not self._at_goal:
                self._at_goal = True
                self._goal_watched = 0.0
                self._deserve(t)
                self._decide(
                    t, "that's it!", w * self.event_withhold_scale, double=2 * self.double_tap_p
                )
                self._next_praise = t + self.praise_every_s * float(r.uniform(0.7, 1.3))
                return
            self._goal_watched += self._dt
            if self._goal_watched >= self.convince_s:
                self._deserve(t)
                self._decide(t, "well done, that's what I wanted", w * self.event_withhold_scale)
                self._closing = True
                return
            if t >= self._next_praise:
                self._deserve(t)
                self._decide(t, "good, keep it there", 1.0 - (1.0 - w) * self.praise_p)
                self._next_praise = t + self.praise_every_s * float(r.uniform(0.7, 1.3))
            return
        self._at_goal = False
        # glancing: progress since the last glance
        if mov > 0 and v.d_mov < self._min_dmov:
            self._min_dmov = v.d_mov
        if t < self._next_glance:
            return
        ref = self._ref
        assert ref is not None
        self._ref = v
        self._next_glance = t + self._glance_gap()
        good: tuple[str, str, float] | None = None
        basics = self._pickups < self.raise_after
        if mov > 0 and v.held == 0 and ref.held == 0:
            if ref.d_mov - v.d_mov > max(self.jnd_floor_mm, self.weber * ref.d_mov):
                if basics:
                    good = ("approach", f"heading for ball {mov}", 1.0)
            elif (
                basics
                and self._min_dmov < self.near_miss_mm
                and v.d_mov > self._min_dmov + self.jnd_floor_mm
            ):
                good = ("near", "almost had it", self.near_miss_p)
        elif self._right_in_hand(v) and ref.held == v.held:
            if ref.err - v.err > max(self.jnd_floor_mm, self.weber * ref.sep):
                what = "carrying it the right way" if mov > 0 else "going the right way"
                good = ("carry", what, 1.0)
        if mov > 0:
            self._min_dmov = v.d_mov
        if good is not None:
            kind, reason, extra = good
            self._deserve(t)
            p = self._thinned[kind]
            self._thinned[kind] = max(self.thin_floor, p * self.thin)
            self._decide(t, reason, 1.0 - (1.0 - w) * p * extra)
        elif self._moving() and r.random() < self.mistake_p:
            self._decide(t, "misjudged: looked like progress", 0.0)


# ====================================================================== persona B
@dataclass(eq=False)
class MethodicalEngineer(_Person):
    """A careful, slow person who judges only finished movements and clear events.

    Parameters (the finding each comes from in brackets)

    settle_speed_mm_s, settle_turn_rad_s, settle_s, rejudge_s, rejudge_max_s
        She waits until the robot has been at rest (below these speeds) for ``settle_s``,
        then judges the result; at a robot that stays at rest she looks again after
        ``rejudge_s``, then ever less often (the gap doubles, up to ``rejudge_max_s``)
        [people time presses differently: some only after a movement ends; some only reward
        clear events].
    think_median_s, think_sigma, think_range_s
        Log-normal delay from judging to the press landing: she deliberates [TAMER, Knox &
        Stone: 0.2-0.8 s and sometimes longer; some people are slow].
    withhold
        Range from which her (low) probability of staying silent is drawn [SABL, Loftin et
        al.: 10-80 % withheld, trainers differ].
    mistake_p, accident_rate_hz, double_tap_p
        Chance she presses a resting result that does not deserve it (misjudged), rate of
        accidental presses, chance of a double tap, all small [B-Pref ~10 % wrong labels;
        accidental presses; double taps happen].
    weber, bias_sd, tol_frac, tol_floor_mm
        A good eye (small Weber fraction and bias) and a tight, personal "close enough"
        [Weber fraction a few %; "close enough" is one's own].
    approach_mm, face_rad, approach_repeat, pickup_repeat
        Her first rung: the robot stops within ``approach_mm`` of the ball, facing it
        (rewarded at most ``approach_repeat`` times); then the pickup (at most
        ``pickup_repeat`` times) [shaping, Thomaz & Breazeal 2008; the bar rises].
    shrink
        After a reward the next resting result must be better by this factor (the error, or
        the distance to the ball, times ``shrink``) [the bar rises as the learner improves].
    relax_s, relax_factor
        After ``relax_s`` without anything to reward she loosens her bars by
        ``relax_factor`` and accepts the early rungs again [people adapt their bar].
    verify_s, verify_slack
        When it rests at the right distance she presses, looks again ``verify_s`` later and,
        if it is still right (within ``verify_slack`` times her tolerance), presses once more
        and is satisfied [people stop once satisfied].
    patience_s
        She gives up after this long without a deserved reward [people get bored].
    """

    name: str = field(default="methodical_engineer", init=False)
    settle_speed_mm_s: float = 20.0
    settle_turn_rad_s: float = 0.15
    settle_s: float = 0.8
    rejudge_s: float = 4.0
    rejudge_max_s: float = 60.0
    think_median_s: float = 0.9
    think_sigma: float = 0.35
    think_range_s: tuple[float, float] = (0.4, 4.0)
    withhold: tuple[float, float] = (0.08, 0.2)
    mistake_p: float = 0.04
    accident_rate_hz: float = 1.0 / 3000.0
    double_tap_p: float = 0.03
    weber: float = 0.03
    bias_sd: float = 0.015
    tol_frac: tuple[float, float] = (0.05, 0.08)
    tol_floor_mm: float = 25.0
    approach_mm: float = 350.0
    face_rad: float = 0.6
    approach_repeat: int = 2
    pickup_repeat: int = 4
    shrink: float = 0.75
    relax_s: float = 150.0
    relax_factor: float = 1.35
    verify_s: float = 3.0
    verify_slack: float = 1.25
    patience_s: float = 2400.0

    def __post_init__(self) -> None:
        self._begin(
            weber=self.weber,
            bias_sd=self.bias_sd,
            tol_frac=self.tol_frac,
            tol_floor_mm=self.tol_floor_mm,
            accident_rate_hz=self.accident_rate_hz,
            patience_s=self.patience_s,
        )
        self._withhold = float(self.rng.uniform(*self.withhold))
        self._still_since: float | None = None
        self._next_judge: float | None = None
        self._rejudge_gap = self.rejudge_s
        self._last_held: int | None = None
        self._approaches = 0
        self._pickups = 0
        self._bar: dict[str, float] = {}
        self._bar_loosest: dict[str, float] = {}
        self._verify_at: float | None = None
        self._last_relax: float | None = None

    def _decide(self, t: float, reason: str, withhold: float | None = None) -> None:
        r = self.rng
        if r.random() < (self._withhold if withhold is None else withhold):
            return
        delay = self._lognormal(self.think_median_s, self.think_sigma, self.think_range_s)
        taps = 2 if r.random() < self.double_tap_p else 1
        self._taps(t, reason, delay, taps, (0.15, 0.35))

    def _react(self, t: float, v: _View) -> None:
        mov = self.task.mov
        if self._last_relax is None:
            self._last_relax = t
            self._last_held = v.held
        # a long dry spell: loosen the bars, accept the early rungs again
        if t - max(self._last_deserved, self._last_relax) > self.relax_s:
            self._last_relax = t
            self._approaches = 0
            self._pickups = 0
            for k, b in self._bar.items():
                self._bar[k] = min(self._bar_loosest[k], b * self.relax_factor)
        # the clear event: the right ball goes into the ring
        if v.held != self._last_held:
            if mov > 0 and v.held == mov:
                self._pickups += 1
                if self._pickups <= self.pickup_repeat:
                    self._deserve(t)
                    self._decide(t, f"picked up ball {mov}")
            self._last_held = v.held
        # confirming look at a result she already rewarded
        if self._verify_at is not None:
            if t < self._verify_at:
                return
            self._verify_at = None
            if self._right_in_hand(v) and self._perr(v) <= self._tol * self.verify_slack:
                self._deserve(t)
                self._decide(t, "still right: done", withhold=0.0)
                self._closing = True
                return
        # is the movement over?
        if self._moving(self.settle_speed_mm_s, self.settle_turn_rad_s):
            self._still_since = None
            self._next_judge = None
            self._rejudge_gap = self.rejudge_s
            return
        if self._still_since is None:
            self._still_since = t
            self._next_judge = t + self.settle_s
        assert self._next_judge is not None
        if t < self._next_judge:
            return
        self._next_judge = t + self._rejudge_gap
        self._rejudge_gap = min(self.rejudge_max_s, 2.0 * self._rejudge_gap)
        self._judge_rest(t, v)

    def _judge_rest(self, t: float, v: _View) -> None:
        mov = self.task.mov
        if self._right_in_hand(v):
            q = self._perr(v)
            if q <= self._tol:
                self._deserve(t)
                self._decide(t, "stopped at the right distance")
                self._verify_at = t + self.verify_s
                return
            stage, floor, what = "place", self._tol, "placed closer than before"
        elif mov > 0 and v.held == 0:
            if self._approaches >= self.approach_repeat:
                self._maybe_mistake(t)  # she now expects it to take the ball
                return
            q = self._pdmov(v)
            if q <= self.approach_mm and abs(v.bear_mov) <= self.face_rad:
                self._approaches += 1
                self._deserve(t)
                self._decide(t, f"stopped at ball {mov}, facing it")
                return
            stage, floor, what = "approach", self.approach_mm, f"stopped nearer ball {mov}"
        else:
            self._maybe_mistake(t)
            return
        bar = self._bar.get(stage)
        if bar is None:  # first look at this stage: that is her baseline
            self._bar[stage] = self._bar_loosest[stage] = max(floor, q * self.shrink)
            return
        if q < bar:
            self._deserve(t)
            self._decide(t, what)
            self._bar[stage] = max(floor, q * self.shrink)
        else:
            self._maybe_mistake(t)

    def _maybe_mistake(self, t: float) -> None:
        if self.rng.random() < self.mistake_p:
            self._decide(t, "misjudged the result", withhold=0.0)


# ====================================================================== persona C
@dataclass(eq=False)
class EagerKid(_Person):
    """An impatient, excitable child who anticipates and rewards motion in bursts.

    Parameters (the finding each comes from in brackets)

    look_s
        How often he checks what the robot is doing; he presses *during* motion toward the
        right thing [shaping: rewarding progress and intentions, Thomaz & Breazeal 2008].
    anticipate_mm, closing_mm_s, face_rad, anticipate_delay_s
        When the robot drives at the ball (closing faster than ``closing_mm_s``, facing it
        within ``face_rad``) and is nearer than ``anticipate_mm`` he presses ahead of the
        pickup, with almost no delay [people anticipate; positive bias for intentions].
    withhold
        Range of his probability of staying silent [SABL, Loftin et al.: trainers differ].
    delay_median_s, delay_sigma, delay_range_s
        A fast log-normal reaction delay [TAMER, Knox & Stone: 0.2-0.8 s].
    burst_taps, event_taps, win_taps, tap_gap_s, burst_gap_s
        He presses in bursts of several taps (more for the pickup and the win), taps
        ``tap_gap_s`` apart, and waits ``burst_gap_s`` before the next burst [people reward
        in bursts and double-tap].
    habituate_after, habituate_decay, bored_below, recover_s
        After ``habituate_after`` rewards of one kind his interest in it decays by
        ``habituate_decay`` per reward; below ``bored_below`` that kind no longer excites
        him at all; interest recovers with time constant ``recover_s`` [rewards thin out /
        the bar rises as the learner improves; people get bored].
    excited_rate_hz, accident_rate_hz
        Rate of presses just because the robot moves (a wrong label), and of fidgety
        accidental presses [B-Pref ~10 % wrong labels; accidental presses].
    weber, bias_sd, tol_frac, tol_floor_mm
        A noisy eye and a generous "close enough" [Weber; "close enough" is one's own].
    goal_s, goal_speed_mm_s
        Seeing it roughly right and (nearly) still for ``goal_s`` is enough: a last burst
        and he is done [people stop once satisfied].
    patience_s
        He gives up after this long without anything that excites him [people get bored].
    """

    name: str = field(default="eager_kid", init=False)
    look_s: float = 0.25
    anticipate_mm: float = 380.0
    closing_mm_s: float = 40.0
    face_rad: float = 0.5
    anticipate_delay_s: tuple[float, float] = (0.0, 0.15)
    withhold: tuple[float, float] = (0.15, 0.35)
    delay_median_s: float = 0.3
    delay_sigma: float = 0.3
    delay_range_s: tuple[float, float] = (0.15, 1.2)
    burst_taps: tuple[int, int] = (1, 3)
    event_taps: tuple[int, int] = (2, 4)
    win_taps: tuple[int, int] = (3, 5)
    tap_gap_s: tuple[float, float] = (0.1, 0.25)
    burst_gap_s: float = 1.0
    habituate_after: int = 5
    habituate_decay: float = 0.7
    bored_below: float = 0.15
    recover_s: float = 120.0
    excited_rate_hz: float = 0.02
    accident_rate_hz: float = 1.0 / 150.0
    weber: float = 0.06
    bias_sd: float = 0.05
    tol_frac: tuple[float, float] = (0.1, 0.18)
    tol_floor_mm: float = 45.0
    goal_s: float = 0.6
    goal_speed_mm_s: float = 60.0
    patience_s: float = 600.0

    def __post_init__(self) -> None:
        self._begin(
            weber=self.weber,
            bias_sd=self.bias_sd,
            tol_frac=self.tol_frac,
            tol_floor_mm=self.tol_floor_mm,
            accident_rate_hz=self.accident_rate_hz,
            patience_s=self.patience_s,
        )
        self._withhold = float(self.rng.uniform(*self.withhold))
        self._interest = {"approach": 1.0, "pickup": 1.0, "carry": 1.0}
        self._count = dict.fromkeys(self._interest, 0)
        self._last_held: int | None = None
        self._goal_seen = 0.0
        self._next_look = 0.0
        self._last_look: float | None = None
        self._refractory = -math.inf

    def _burst(self, t: float, reason: str, taps: tuple[int, int], delay: float) -> None:
        n = int(self.rng.integers(taps[0], taps[1] + 1))
        self._taps(t, reason, delay, n, self.tap_gap_s)
        self._refractory = t + delay + self.burst_gap_s

    def _cheer(
        self, t: float, kind: str, reason: str, taps: tuple[int, int], delay: float | None = None
    ) -> None:
        p = self._interest[kind]
        if p < self.bored_below:
            return  # seen it too often: not exciting any more
        self._deserve(t)
        self._count[kind] += 1
        if self._count[kind] > self.habituate_after:
            self._interest[kind] = p * self.habituate_decay
        if self.rng.random() >= p * (1.0 - self._withhold):
            return
        if delay is None:
            delay = self._lognormal(self.delay_median_s, self.delay_sigma, self.delay_range_s)
        self._burst(t, reason, taps, delay)

    def _react(self, t: float, v: _View) -> None:
        r = self.rng
        mov = self.task.mov
        if self._last_held is None:
            self._last_held = v.held
        if self._dt > 0:  # interest comes back slowly
            k = 1.0 - math.exp(-self._dt / self.recover_s)
            for kind, p in self._interest.items():
                self._interest[kind] = p + (1.0 - p) * k
        # the win: roughly right and holding still for a moment
        right = self._right_in_hand(v)
        if right and self._speed < self.goal_speed_mm_s and self._perr(v) <= self._tol:
            self._goal_seen += self._dt
            if self._goal_seen >= self.goal_s:
                self._deserve(t)
                delay = self._lognormal(self.delay_median_s, self.delay_sigma, self.delay_range_s)
                self._burst(t, "YES! you did it!", self.win_taps, delay)
                self._closing = True
                return
        else:
            self._goal_seen = 0.0
        # the pickup
        if v.held != self._last_held:
            if mov > 0 and v.held == mov and t >= self._refractory:
                self._cheer(t, "pickup", f"got ball {mov}!", self.event_taps)
            self._last_held = v.held
        if t < self._next_look:
            return
        look_dt = self.look_s if self._last_look is None else t - self._last_look
        self._last_look = t
        self._next_look = t + self.look_s * float(r.uniform(0.7, 1.3))
        if t < self._refractory:
            return
        if mov > 0 and v.held == 0:
            if -self._dmov > self.closing_mm_s and abs(v.bear_mov) <= self.face_rad:
                if v.d_mov < self.anticipate_mm:
                    self._cheer(
                        t,
                        "approach",
                        "gonna get it!",
                        self.burst_taps,
                        delay=float(r.uniform(*self.anticipate_delay_s)),
                    )
                else:
                    self._cheer(t, "approach", f"go for ball {mov}!", self.burst_taps)
                return
        elif right and -self._derr > self.closing_mm_s:
            self._cheer(t, "carry", "that way, that way!", self.burst_taps)
            return
        if self._moving(50.0, 0.6) and r.random() < self.excited_rate_hz * look_dt:
            self._burst(
                t,
                "ooh, it moved",
                (1, 1),
                self._lognormal(self.delay_median_s, self.delay_sigma, self.delay_range_s),
            )


BLIND2_TEACHERS = (GlancingParent, MethodicalEngineer, EagerKid)
