"""Blind teachers: simulated people with one "good!" button, written blind to the learner.

Provenance: written by a helper that read only ``snapshot.py``, ``task.py`` and
``geometry.py`` and was told what is known about people who teach (below), never the
learner's model, its teachers or its documents: a stand-in for the teachers written
independently of this project that the learner is judged on. They are not registered by
name: run them as any outside teacher is run, by import path, e.g. ``bayesteach evaluate
--teachers bayesteach.teaching.blind:EagerShaper`` (``EVALUATION-blind.md``). Once used to
find a failure (docs/progress-model.md, section 3: coming to rest at the target), they are no
longer blind to the learner; the next probe has to be written anew.

Three personas, each a plausible person watching a wheeled robot (~330 mm across) in a
~3 m x 3 m room with three balls, who wants it to learn "move ball ``mov`` to
``distance_mm`` from ball ``wrt``" (``mov == 0``: the robot's centre).

Interface (all three): ``Cls(task, rng)``; attributes ``name``, ``task``, ``satisfied``,
``gave_up``, ``presses`` (times the button landed), ``log`` ((time, reason) per press);
``observe(t, snap) -> bool`` is called every 0.05 s and returns True iff a press lands at
this step. Extra diagnostics: ``silent`` ((time, reason) of deserved rewards the person
chose not to give), ``delays`` (reaction delays drawn), ``finish_reason``.

Behaviour shared by all personas (numbers are per-persona dataclass defaults):

* **Reaction delay** (Knox & Stone, TAMER: credit assignment over ~0.2-0.8 s, with a
  longer tail): a press lands ``lo + (hi - lo) * Beta(2, 3)`` after the event the person
  reacts to, or with probability ``p_long_delay`` ``Uniform(long_lo, long_hi)``.
* **Double taps**: with probability ``p_double_tap`` a second press follows the first
  after ``Uniform(0.1, 0.4)`` s. Two different reasons landing within ``merge_window_s``
  of each other become one press (a person does not press twice for two things seen at
  once).
* **Silence on deserved rewards** (Loftin et al., SABL: 10-80 % of deserved feedback
  withheld): each deserved reward is withheld with a per-kind probability.
* **Mistakes** (Lee et al., B-Pref: 10 % wrong labels): at every "wrong" thing the person
  notices (facing / picking up the wrong ball, moving the ball away from the goal, a
  movement that made things worse) they press anyway with probability ``p_wrong``; plus
  accidental slips, a Poisson process of ``slip_rate_per_min``.
* **Judging by eye**: the person perceives a separation ``s`` as ``s * (1 + b0 + b(t))``:
  ``b0 ~ N(0, percept_bias_sd)`` a systematic misjudgement fixed for the session, ``b`` a
  small slowly varying AR(1) jitter (sd ``percept_sd``, time constant ``percept_tau_s``);
  together ~2-4 %, the Weber fraction for judged distances. "At the target" means
  perceived ``|s - d| <= tol`` with ``tol = max(tol_floor_mm, f * d)``, ``f`` drawn once
  per session from ``Uniform(tol_frac_lo, tol_frac_hi)``; after the first success the
  eye tightens by ``tol_tighten`` (the bar rises as the learner improves, Thomaz &
  Breazeal), but not below 1.2 x the error it has just accepted.
  For ``mov > 0`` the ball counts as presented when the robot holds it, or has put it
  down (it was the last ball held) less than ``present_s`` ago or is still within
  ``present_near_mm`` of it (robot centre to ball centre); a ball that happens to lie at
  the right distance without the robot having touched it is not rewarded.
* **Stopping**: satisfied after ``target_presses_to_finish`` pressed rewards at the target
  (after the last press, and its double tap, has landed); gives up (``gave_up``) at
  ``max_time_s`` or after ``patience_s`` without anything worth rewarding.
* Nothing is rewarded in the first ``warmup_s`` (the person is still settling).

All randomness comes from the ``rng`` passed in, so a session is reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from bayesteach.geometry import bearings, distances, separation, wrap_angle
from bayesteach.snapshot import Snapshot
from bayesteach.task import Task

__all__ = ["EagerShaper", "StrictSparse", "ChunkJudge", "BLIND_TEACHERS"]

_EPS = 1e-9


@dataclass
class _View:
    """What the person perceives at one step (derived from the snapshot)."""

    t: float
    snap: Snapshot
    held: int
    prev_held: int
    dist: np.ndarray  # (B,) robot centre -> ball j-1
    brg: np.ndarray  # (B,) bearing to ball j-1, rad
    abs_perr: float  # perceived |separation - distance_mm|
    mov_moved_mm: float  # displacement of ball mov (or the robot if mov == 0) this step
    resting: bool
    rest_time: float
    rest_episode: int
    presenting: bool  # the thing to be placed is "in play" (held / just placed / robot)


@dataclass(eq=False)
class _HumanBase:
    task: Task
    rng: np.random.Generator

    name: ClassVar[str] = "human_base"

    # reaction delay (TAMER)
    delay_lo_s: float = 0.2
    delay_hi_s: float = 0.8
    p_long_delay: float = 0.1
    long_delay_lo_s: float = 0.8
    long_delay_hi_s: float = 1.6
    # double taps
    p_double_tap: float = 0.1
    double_gap_lo_s: float = 0.1
    double_gap_hi_s: float = 0.4
    merge_window_s: float = 0.35
    # mistakes (B-Pref) and slips
    p_wrong: float = 0.10
    slip_rate_per_min: float = 0.3
    # by-eye judgement
    tol_frac_lo: float = 0.05
    tol_frac_hi: float = 0.09
    tol_floor_mm: float = 30.0
    tol_tighten: float = 0.85
    percept_bias_sd: float = 0.02
    percept_sd: float = 0.01
    percept_tau_s: float = 4.0
    present_s: float = 3.0
    present_near_mm: float = 400.0
    mov0_requires_empty: bool = False
    # motion perception: "at rest" = below both over a 0.3 s window
    rest_speed_mm_s: float = 25.0
    rest_turn_rad_s: float = 0.15
    rest_window_s: float = 0.3
    # facing another object: enter below face_in_deg, leave above face_out_deg
    face_in_deg: float = 15.0
    face_out_deg: float = 35.0
    # stopping
    target_presses_to_finish: int = 2
    max_time_s: float = 420.0
    patience_s: float = 180.0
    warmup_s: float = 0.5

    def __post_init__(self) -> None:
        self.satisfied: bool = False
        self.gave_up: bool = False
        self.presses: list[float] = []
        self.log: list[tuple[float, str]] = []
        self.silent: list[tuple[float, str]] = []
        self.delays: list[float] = []  # drawn reaction delays (diagnostic)
        self.finish_reason: str = ""
        self._pending: list[dict] = []
        self._finishing = False
        self._n_target_pressed = 0
        self._n_target_deserved = 0
        self._last_deserved_t = 0.0
        self._tol_frac = float(self.rng.uniform(self.tol_frac_lo, self.tol_frac_hi))
        self._tol_scale = 1.0
        self._bias0 = float(self.rng.normal(0.0, self.percept_bias_sd))
        self._bias = float(self.rng.normal(0.0, self.percept_sd))
        self._prev_t: float | None = None
        self._prev_snap: Snapshot | None = None
        self._hist: list[tuple[float, float, float, float]] = []
        self._rest_since: float | None = None
        self._rest_episode = 0
        self._t_release_mov = -math.inf
        self._touched_mov = False
        self._last_held = 0
        self._facing: set[int] = set()
        self._in_visit = False
        self._visit_reward_t = -math.inf

    # ------------------------------------------------------------------ helpers
    @property
    def tol_mm(self) -> float:
        return max(self.tol_floor_mm, self._tol_frac * self.task.distance_mm) * self._tol_scale

    def _draw_delay(self) -> float:
        if self.rng.random() < self.p_long_delay:
            return float(self.rng.uniform(self.long_delay_lo_s, self.long_delay_hi_s))
        return self.delay_lo_s + (self.delay_hi_s - self.delay_lo_s) * float(self.rng.beta(2, 3))

    def _schedule(self, t: float, reason: str, kind: str) -> None:
        tl = t + self._draw_delay()
        for p in self._pending:
            if not p["double"] and abs(p["t"] - tl) < self.merge_window_s:
                p["reason"] += "; " + reason
                if kind == "target":
                    p["kind"] = "target"
                return
        self._pending.append(dict(t=tl, reason=reason, kind=kind, double=False))
        self.delays.append(tl - t)
        if self.rng.random() < self.p_double_tap:
            gap = float(self.rng.uniform(self.double_gap_lo_s, self.double_gap_hi_s))
            self._pending.append(
                dict(t=tl + gap, reason=f"double tap ({reason})", kind="double", double=True)
            )

    def _deserved(
        self, t: float, reason: str, kind: str, p_silent: float, perr: float = 0.0
    ) -> bool:
        """A reward the person thinks is deserved; pressed unless they stay silent.

        ``perr``: for a target reward, the perceived error just accepted; the eye tightens
        after the first success, but never below 1.2 x that error (what was just
        accepted stays acceptable).
        """
        if t < self.warmup_s or self._finishing:
            return False
        self._last_deserved_t = t
        if kind == "target":
            self._n_target_deserved += 1
            if self._n_target_deserved == 1:
                base = self.tol_mm
                self._tol_scale = min(1.0, max(self.tol_tighten, 1.2 * perr / base))
        if self.rng.random() < p_silent:
            self.silent.append((t, reason))
            return False
        self._schedule(t, reason, kind)
        return True

    def _wrong(self, t: float, reason: str) -> None:
        """Something not worth rewarding that the person noticed: a p_wrong mistaken press."""
        if t < self.warmup_s or self._finishing:
            return
        if self.rng.random() < self.p_wrong:
            self._schedule(t, "MISTAKE: " + reason, "mistake")

    def _ball_word(self) -> str:
        return "the robot" if self.task.mov == 0 else f"ball {self.task.mov}"

    # ------------------------------------------------------------------ perception
    def _perceive(self, t: float, snap: Snapshot) -> _View:
        dt = 0.05 if self._prev_t is None else max(t - self._prev_t, 0.0)
        a = math.exp(-dt / self.percept_tau_s)
        self._bias = a * self._bias + math.sqrt(max(1.0 - a * a, 0.0)) * self.percept_sd * float(
            self.rng.normal()
        )
        x, y, h = (float(v) for v in snap.robot)
        self._hist.append((t, x, y, h))
        while len(self._hist) > 1 and t - self._hist[1][0] >= self.rest_window_s - _EPS:
            self._hist.pop(0)
        t0, x0, y0, h0 = self._hist[0]
        span = t - t0
        if span >= 0.5 * self.rest_window_s:
            speed = math.hypot(x - x0, y - y0) / span
            turn = abs(wrap_angle(h - h0)) / span
            moving = speed > self.rest_speed_mm_s or turn > self.rest_turn_rad_s
        else:
            moving = False
        if moving:
            self._rest_since = None
        elif self._rest_since is None:
            self._rest_since = t
            self._rest_episode += 1
        rest_time = 0.0 if self._rest_since is None else t - self._rest_since

        held = snap.held
        prev_held = held if self._prev_snap is None else self._prev_snap.held
        mov, wrt = self.task.mov, self.task.wrt
        if mov > 0:
            if held == mov:
                self._touched_mov = True
            if prev_held == mov and held != mov:
                self._t_release_mov = t
        sep = separation(snap, mov, wrt)
        abs_perr = abs(sep * (1.0 + self._bias0 + self._bias) - self.task.distance_mm)
        if self._prev_snap is None:
            moved = 0.0
        elif mov == 0:
            moved = float(math.hypot(*(snap.robot[:2] - self._prev_snap.robot[:2])))
        else:
            moved = float(math.hypot(*(snap.balls[mov - 1] - self._prev_snap.balls[mov - 1])))
        if mov == 0:
            presenting = held == 0 or not self.mov0_requires_empty
        else:
            presenting = held == mov or (
                held == 0 and self._touched_mov and self._last_held == mov
                and (t - self._t_release_mov <= self.present_s
                     or math.hypot(*(snap.balls[mov - 1] - snap.robot[:2]))
                     <= self.present_near_mm)
            )
        if held != 0:
            self._last_held = held
        v = _View(
            t=t, snap=snap, held=held, prev_held=prev_held, dist=distances(snap),
            brg=bearings(snap), abs_perr=abs_perr, mov_moved_mm=moved, resting=not moving,
            rest_time=rest_time, rest_episode=self._rest_episode, presenting=presenting,
        )
        self._prev_t, self._prev_snap = t, snap
        return v

    def _facing_entries(self, v: _View) -> list[int]:
        """Balls the robot has just turned to face (hysteresis face_in/face_out)."""
        fin, fout = math.radians(self.face_in_deg), math.radians(self.face_out_deg)
        new = []
        for j in range(1, v.snap.n_balls + 1):
            if j == v.held:
                self._facing.discard(j)
                continue
            b = abs(float(v.brg[j - 1]))
            if j in self._facing:
                if b > fout:
                    self._facing.discard(j)
            elif b < fin:
                self._facing.add(j)
                new.append(j)
        return new

    def _target_check(self, v: _View, dwell_s: float, restay_s: float) -> str | None:
        """'new' on arriving (resting >= dwell_s) at the target, 'stay' every restay_s there."""
        tol = self.tol_mm
        if self._in_visit and (not v.presenting or v.abs_perr > 1.6 * tol):
            self._in_visit = False
        if v.presenting and v.abs_perr <= tol and v.resting and v.rest_time >= dwell_s:
            if not self._in_visit:
                self._in_visit = True
                self._visit_reward_t = v.t
                return "new"
            if v.t - self._visit_reward_t >= restay_s:
                self._visit_reward_t = v.t
                return "stay"
        return None

    def _watch(self, v: _View) -> None:  # persona-specific
        raise NotImplementedError

    # ------------------------------------------------------------------ main entry
    def observe(self, t: float, snap: Snapshot) -> bool:
        if self.satisfied:
            return False
        t = float(t)
        v = self._perceive(t, snap)
        if not self._finishing:
            self._watch(v)
            dt = 0.05 if len(self._hist) < 2 else t - self._hist[-2][0]
            if t >= self.warmup_s and self.rng.random() < self.slip_rate_per_min / 60.0 * dt:
                self._schedule(t, "MISTAKE: accidental slip", "mistake")
        due = [p for p in self._pending if p["t"] <= t + _EPS]
        landed = bool(due)
        if landed:
            self._pending = [p for p in self._pending if p["t"] > t + _EPS]
            self.presses.append(t)
            self.log.append((t, " | ".join(p["reason"] for p in due)))
            if any(p["kind"] == "target" for p in due):
                self._n_target_pressed += 1
        if not self._finishing and self._n_target_pressed >= self.target_presses_to_finish:
            self._finishing = True
            self.finish_reason = f"rewarded it at the target {self._n_target_pressed} times"
            self._pending = [p for p in self._pending if p["double"]]
        if self._finishing:
            if not self._pending:
                self.satisfied = True
        elif t >= self.max_time_s or t - self._last_deserved_t >= self.patience_s:
            self.satisfied = True
            self.gave_up = True
            self._pending = []
            self.finish_reason = (
                "time limit" if t >= self.max_time_s else "lost patience (nothing to reward)"
            )
        return landed


@dataclass(eq=False)
class EagerShaper(_HumanBase):
    """(A) An eager, generous shaper with a loose eye.

    Models the "shaping" teacher of Thomaz & Breazeal (2008): lots of positive,
    anticipatory/guidance rewards for steps toward the goal, given more freely early on.

    * Rewards, for ``mov > 0``: the robot turning to face ball ``mov`` (bearing < 15 deg,
      hysteresis 35 deg), every 150 mm it gets closer to ball ``mov``, picking ball ``mov``
      up, every 70 mm the ball ``mov`` moves toward the right separation (held or pushed);
      for ``mov == 0``: turning to face ball ``wrt`` and every 70 mm the robot moves toward
      the right distance. Same-type rewards are at least 1.5 s apart. A shaping reward of a
      kind already given n times is considered deserved with prob ``max(0.2, 0.75**n)``,
      times 0.3 once the robot has been rewarded for picking up the right ball (stage
      passed) -- positive feedback thins out as the learner improves.
    * At the target (loose eye: tol = max(40 mm, U(9 %, 13 %) * d), tightening to 75 % of
      that after the first success; perception bias sd 2.5 % + jitter 1.5 %) once the
      robot has rested 0.3 s, and again every 3 s it stays there. Positive bias: before
      the first success, a resting near-miss (within 2 x tol) is rewarded with prob 0.4
      (once per stop).
    * Silent on 25 % of shaping, 10 % of pick-up and 10 % of target rewards; reacts in
      0.2-0.8 s (10 %: 0.8-1.6 s); double-taps 30 % of presses; 10 % wrong presses on
      noticed wrong things (faces/picks up the wrong ball, ball moved 70 mm the wrong way)
      and 0.5 slips/min. Done after 2 pressed target rewards; gives up at 5 min, or after
      2 min with nothing to reward.
    """

    name: ClassVar[str] = "eager_shaper"

    delay_lo_s: float = 0.2
    delay_hi_s: float = 0.8
    p_long_delay: float = 0.1
    long_delay_lo_s: float = 0.8
    long_delay_hi_s: float = 1.6
    p_double_tap: float = 0.3
    p_wrong: float = 0.10
    slip_rate_per_min: float = 0.5
    tol_frac_lo: float = 0.09
    tol_frac_hi: float = 0.13
    tol_floor_mm: float = 40.0
    tol_tighten: float = 0.75
    percept_bias_sd: float = 0.025
    percept_sd: float = 0.015
    mov0_requires_empty: bool = False
    target_presses_to_finish: int = 2
    max_time_s: float = 300.0
    patience_s: float = 120.0

    p_silent_shape: float = 0.25
    p_silent_capture: float = 0.10
    p_silent_target: float = 0.10
    approach_step_mm: float = 150.0
    progress_step_mm: float = 70.0
    shape_decay: float = 0.75
    shape_floor: float = 0.2
    stage_passed_factor: float = 0.3
    same_kind_cooldown_s: float = 1.5
    dwell_s: float = 0.3
    restay_s: float = 3.0
    p_near_miss: float = 0.4
    near_miss_k: float = 2.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._n_given: dict[str, int] = {}
        self._last_kind_t: dict[str, float] = {}
        self._approach_anchor: float | None = None
        self._progress_anchor: float | None = None
        self._capture_rewarded = False
        self._near_episode = -1

    def _shape(self, t: float, key: str, reason: str, early_stage: bool) -> None:
        if t - self._last_kind_t.get(key, -math.inf) < self.same_kind_cooldown_s:
            return
        self._last_kind_t[key] = t
        n = self._n_given.get(key, 0)
        p = max(self.shape_floor, self.shape_decay**n)
        if early_stage and self._capture_rewarded:
            p *= self.stage_passed_factor
        if self.rng.random() < p:
            self._n_given[key] = n + 1
            self._deserved(t, reason, "shape", self.p_silent_shape)

    def _watch(self, v: _View) -> None:
        t, mov, wrt = v.t, self.task.mov, self.task.wrt
        who = self._ball_word()
        # attention: turning to the right ball
        attend = mov if mov > 0 else wrt
        for j in self._facing_entries(v):
            if v.held != 0 and mov > 0:
                continue  # carrying: facing is not what matters now
            if j == attend:
                self._shape(t, "face", f"turns to face ball {j}", early_stage=True)
            else:
                self._wrong(t, f"turns to face ball {j} (wrong ball)")
        # approach the ball to fetch
        if mov > 0 and v.held != mov:
            d = float(v.dist[mov - 1])
            if self._approach_anchor is None or d > self._approach_anchor + self.approach_step_mm:
                self._approach_anchor = d
            elif d < self._approach_anchor - self.approach_step_mm:
                self._approach_anchor = d
                self._shape(t, "approach", f"gets closer to ball {mov}", early_stage=True)
        else:
            self._approach_anchor = None
        # pick-ups
        if v.held != v.prev_held and v.held != 0:
            if v.held == mov:
                self._capture_rewarded = True
                self._deserved(t, f"picks up ball {mov}", "capture", self.p_silent_capture)
            else:
                self._wrong(t, f"picks up ball {v.held} (wrong ball)")
        # visible movement toward the right separation
        if self._progress_anchor is None:
            self._progress_anchor = v.abs_perr
        elif v.mov_moved_mm > 0.5:
            if v.abs_perr < self._progress_anchor - self.progress_step_mm:
                self._progress_anchor = v.abs_perr
                self._shape(t, "progress", f"{who} moves toward the right distance from "
                            f"ball {wrt}", early_stage=False)
            elif v.abs_perr > self._progress_anchor + self.progress_step_mm:
                self._progress_anchor = v.abs_perr
                if v.presenting:
                    self._wrong(t, f"{who} moves away from the right distance")
        # at the target
        hit = self._target_check(v, self.dwell_s, self.restay_s)
        if hit is not None:
            word = "reaches" if hit == "new" else "still at"
            self._deserved(t, f"{word} the target: {who} ~{self.task.distance_mm:.0f} mm "
                           f"from ball {wrt}", "target", self.p_silent_target,
                           perr=v.abs_perr)
        elif (
            self._n_target_deserved == 0 and v.presenting and v.resting
            and v.rest_time >= self.dwell_s and v.rest_episode != self._near_episode
            and self.tol_mm < v.abs_perr <= self.near_miss_k * self.tol_mm
        ):
            self._near_episode = v.rest_episode
            if self.rng.random() < self.p_near_miss:
                self._deserved(t, f"near miss ({v.abs_perr:.0f} mm off), generous",
                               "shape", self.p_silent_shape)


@dataclass(eq=False)
class StrictSparse(_HumanBase):
    """(B) A sparse, strict, slow teacher.

    Models the low-feedback end of Loftin et al. (SABL: up to ~80 % of deserved feedback
    withheld) with slow reactions (the long tail of TAMER delays) and a tight eye.

    * Rewards only: picking up ball ``mov`` (silent 50 %); a big step of progress while
      carrying it (every 250 mm closer to the right separation; for ``mov == 0`` the
      robot's own progress; silent 80 %); being at the target (silent 35 %).
    * At the target: tight eye, tol = max(25 mm, U(4 %, 6 %) * d), tightening to 90 %
      after the first success, perception bias sd 1.5 % + jitter 0.8 %; the robot must be
      at rest for 1.0 s; for ``mov > 0`` the ball must be held or just put down, for
      ``mov == 0`` the robot must hold nothing. While it stays there, rewarded again
      every 8 s.
    * Reacts in 0.5-1.5 s (15 %: 1.5-2.5 s); double-taps 3 %; 5 % wrong presses on
      noticed wrong things (picks up the wrong ball, carries the ball 250 mm the wrong
      way), 0.2 slips/min. Done after 2 pressed target rewards; gives up at 8 min, or
      after 4 min with nothing to reward.
    """

    name: ClassVar[str] = "strict_sparse"

    delay_lo_s: float = 0.5
    delay_hi_s: float = 1.5
    p_long_delay: float = 0.15
    long_delay_lo_s: float = 1.5
    long_delay_hi_s: float = 2.5
    p_double_tap: float = 0.03
    p_wrong: float = 0.05
    slip_rate_per_min: float = 0.2
    tol_frac_lo: float = 0.04
    tol_frac_hi: float = 0.06
    tol_floor_mm: float = 25.0
    tol_tighten: float = 0.9
    percept_bias_sd: float = 0.015
    percept_sd: float = 0.008
    mov0_requires_empty: bool = True
    target_presses_to_finish: int = 2
    max_time_s: float = 480.0
    patience_s: float = 240.0

    p_silent_shape: float = 0.80
    p_silent_capture: float = 0.50
    p_silent_target: float = 0.35
    big_step_mm: float = 250.0
    dwell_s: float = 1.0
    restay_s: float = 8.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._anchor: float | None = None

    def _watch(self, v: _View) -> None:
        t, mov, wrt = v.t, self.task.mov, self.task.wrt
        who = self._ball_word()
        if v.held != v.prev_held and v.held != 0:
            if v.held == mov:
                self._deserved(t, f"picks up ball {mov}", "capture", self.p_silent_capture)
            else:
                self._wrong(t, f"picks up ball {v.held} (wrong ball)")
        carrying = (mov > 0 and v.held == mov) or (mov == 0 and v.presenting)
        if not carrying:
            self._anchor = None
        elif self._anchor is None:
            self._anchor = v.abs_perr
        elif v.mov_moved_mm > 0.5:
            if v.abs_perr < self._anchor - self.big_step_mm:
                self._anchor = v.abs_perr
                self._deserved(t, f"{who} a lot closer to the right distance",
                               "shape", self.p_silent_shape)
            elif v.abs_perr > self._anchor + self.big_step_mm:
                self._anchor = v.abs_perr
                self._wrong(t, f"{who} carried the wrong way")
        hit = self._target_check(v, self.dwell_s, self.restay_s)
        if hit is not None:
            word = "at" if hit == "new" else "still at"
            self._deserved(t, f"{word} the target ({who} {self.task.distance_mm:.0f} mm from "
                           f"ball {wrt})", "target", self.p_silent_target,
                           perr=v.abs_perr)


@dataclass(eq=False)
class ChunkJudge(_HumanBase):
    """(C) Judges the robot's behaviour in chunks, against the state at the last reward.

    Models people segmenting behaviour into completed actions and rewarding outcomes
    relative to what they approved before (Thomaz & Breazeal: rewards reflect the
    teacher's changing expectations; Knox & Stone: feedback follows the observed event).

    * A chunk ends when the robot comes to rest for 0.4 s after having moved >= 40 mm or
      turned >= 0.25 rad, when it picks up or puts down a ball, or after 6 s of
      continuous motion; a robot resting at the target is re-judged every 5 s. A chunk
      only "ends at the target" if the robot is at rest (else it is judged as progress).
    * At each chunk end the person scores the state in mm ("how close to done"):
      ``mov > 0`` holding / just having put down ball ``mov``: ``2000 - |s - d|``;
      otherwise ``1000 - dist(robot, ball mov) - 300 * |bearing to ball mov| / pi``,
      minus 400 if holding a wrong ball; ``mov == 0``: ``2000 - |s - d|`` minus 400 if
      holding a ball. It rewards a chunk that ends at the target (tol =
      max(30 mm, U(5 %, 9 %) * d), tightening to 85 % after the first success;
      perception bias sd 2 % + jitter 1 %), or whose score beats the score at the last
      approved chunk by >= 50 mm. Evolving bar: after the first success, progress-only
      chunks are rewarded with prob 0.25 only; and after 45 s without approval the
      reference relaxes to the last chunk's score (the person lowers their hopes).
    * Silent on 35 % of progress and 20 % of target rewards; reacts 0.3-0.9 s after the
      chunk end (10 %: 0.9-1.5 s); double-taps 12 %; 10 % wrong presses on chunks that
      were not better, 0.3 slips/min. Done after 2 pressed target rewards; gives up at
      7 min, or after 3 min with nothing to reward.
    """

    name: ClassVar[str] = "chunk_judge"

    delay_lo_s: float = 0.3
    delay_hi_s: float = 0.9
    p_long_delay: float = 0.1
    long_delay_lo_s: float = 0.9
    long_delay_hi_s: float = 1.5
    p_double_tap: float = 0.12
    p_wrong: float = 0.10
    slip_rate_per_min: float = 0.3
    tol_frac_lo: float = 0.05
    tol_frac_hi: float = 0.09
    tol_floor_mm: float = 30.0
    tol_tighten: float = 0.85
    percept_bias_sd: float = 0.02
    percept_sd: float = 0.01
    mov0_requires_empty: bool = False
    target_presses_to_finish: int = 2
    max_time_s: float = 420.0
    patience_s: float = 180.0

    p_silent_progress: float = 0.35
    p_silent_target: float = 0.20
    chunk_rest_s: float = 0.4
    chunk_min_move_mm: float = 40.0
    chunk_min_turn_rad: float = 0.25
    chunk_max_s: float = 6.0
    still_rechunk_s: float = 5.0
    margin_mm: float = 50.0
    bearing_weight_mm: float = 300.0
    wrong_held_penalty_mm: float = 400.0
    p_progress_after_success: float = 0.25
    relax_after_s: float = 45.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._chunk_start: tuple[float, float, float, float] | None = None
        self._motion_t0 = 0.0
        self._path = 0.0
        self._turned = 0.0
        self._last_pose: tuple[float, float, float] | None = None
        self._ref: float | None = None
        self._last_chunk_score: float | None = None
        self._last_approved_t = 0.0
        self._last_chunk_t = 0.0
        self._last_chunk_at_target = False
        self._initial_score: float | None = None

    def _score(self, v: _View) -> float:
        mov = self.task.mov
        if mov == 0:
            return 2000.0 - v.abs_perr - (self.wrong_held_penalty_mm if v.held else 0.0)
        if v.presenting:
            return 2000.0 - v.abs_perr
        s = 1000.0 - float(v.dist[mov - 1]) - self.bearing_weight_mm * abs(
            float(v.brg[mov - 1])) / math.pi
        if v.held not in (0, mov):
            s -= self.wrong_held_penalty_mm
        return s

    def _watch(self, v: _View) -> None:
        t = v.t
        x, y, h = (float(c) for c in v.snap.robot)
        if self._last_pose is not None:
            self._path += math.hypot(x - self._last_pose[0], y - self._last_pose[1])
            self._turned += abs(wrap_angle(h - self._last_pose[2]))
        self._last_pose = (x, y, h)
        if self._chunk_start is None:
            self._chunk_start = (t, x, y, h)
            self._ref = self._score(v)  # the starting state is the first reference
            return
        moved = self._path >= self.chunk_min_move_mm or self._turned >= self.chunk_min_turn_rad
        if not moved:
            self._motion_t0 = t  # the chunk's movement has not begun yet
        # a result is only judged "at the target" once the robot is at rest there
        at_target = v.presenting and v.abs_perr <= self.tol_mm and v.resting
        end = None
        if v.held != v.prev_held:
            end = f"{'picks up' if v.held else 'puts down'} a ball"
        elif moved and v.resting and v.rest_time >= self.chunk_rest_s:
            end = "movement finished"
        elif moved and not v.resting and t - self._motion_t0 >= self.chunk_max_s:
            end = "still moving"
        elif (
            v.resting and at_target and self._last_chunk_at_target
            and t - self._last_chunk_t >= self.still_rechunk_s
        ):
            end = "stays there"
        if end is None:
            return
        self._judge(v, end, at_target)
        self._chunk_start = (t, x, y, h)
        self._path = 0.0
        self._turned = 0.0
        self._last_chunk_t = t
        self._last_chunk_at_target = at_target

    def _judge(self, v: _View, end: str, at_target: bool) -> None:
        t, wrt = v.t, self.task.wrt
        score = self._score(v)
        if (
            self._last_chunk_score is not None
            and t - self._last_approved_t > self.relax_after_s
        ):
            self._ref = min(self._ref, self._last_chunk_score)
        self._last_chunk_score = score
        who = self._ball_word()
        if at_target:
            self._ref = score
            self._last_approved_t = t
            self._deserved(t, f"{end}: ends at the target ({who} ~{self.task.distance_mm:.0f}"
                           f" mm from ball {wrt})", "target", self.p_silent_target,
                           perr=v.abs_perr)
        elif score >= self._ref + self.margin_mm:
            gain = score - self._ref
            self._ref = score
            self._last_approved_t = t
            if self._n_target_deserved == 0 or self.rng.random() < self.p_progress_after_success:
                self._deserved(t, f"{end}: better than at the last reward (+{gain:.0f})",
                               "shape", self.p_silent_progress)
        else:
            self._wrong(t, f"{end}: not better ({score - self._ref:+.0f})")


BLIND_TEACHERS = (EagerShaper, StrictSparse, ChunkJudge)
