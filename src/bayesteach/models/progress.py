"""The ``progress`` model: presses and silences of a teacher who shapes (docs/progress-model.md).

Static hypotheses are the rows of the product grid (task) x (teacher habits):
task = (Mov, WRT, target separation d), habits = (silence rate mu, mistake rate, style,
reaction delay). No per-signal type is absorbing (``absorbing_type = None``): every factor
depends on the static hypothesis only, so the ``collapsed`` engine is exact with one weight
per row. Presses enter through :meth:`prepare` / :meth:`log_open` (the rate of the press
process at the press, split by cause: the press's hidden meaning), the watched trajectory
through :meth:`prepare_watch` / :meth:`log_watch` (the integrated rate between two state
events: silence is evidence).

All per-task work is done on ``(NT,)`` arrays (NT = pairs x separations), all per-hypothesis
work on one ``(NT, mu, mistakes, style, delay)`` broadcast; no loop over hypotheses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar

import numpy as np
from scipy.special import ndtr

from ..geometry import separations, wrap_angle
from ..inference.posterior import Posterior
from ..snapshot import Snapshot
from .base import LearnedTask, describe_task

__all__ = ["Progress", "ProgressMoment", "ProgressRest", "ProgressParams", "Occasions", "KINDS",
           "TYPE_NAMES", "MOMENT_STYLES", "REST_STYLES"]

#: what a press can reward (section 3); the press types add mistake and repeat (section 4)
KINDS = ("facing", "progress", "capture", "target")
TYPE_NAMES = ("mistake", *KINDS, "repeat")
MISTAKE, REPEAT = 0, 5
#: occasion columns: point events (facing, capture, arrival at the target) and rates
#: (progress per ``progress_mm`` of progress, dwelling per ``target_repeat_s`` at the target)
#: and progress on any ground, covered before or not (``RECENT``: the "recent" reference)
#: and the robot coming to rest at the target (``SETTLE``: the arrival as a teacher who judges
#: a movement when it ends sees it) and the progress of a movement as such a teacher sees it
#: when the movement ends (``STOP_PROGRESS``)
FACING, PROGRESS, CAPTURE, ARRIVE, DWELL, RECENT, SETTLE, STOP_PROGRESS = range(8)
#: the columns judged once the robot has come to rest (seen ``rest_seen_s`` later)
AT_REST_OCC = [SETTLE, STOP_PROGRESS]
N_OCC = 8
POINT = np.array([False, False, True, True, False, False, True, True])
KIND_OF_OCC = np.array([0, 1, 2, 3, 3, 1, 3, 1])  # occasion column -> index into KINDS
#: what progress is measured from, and when it is rewarded: new ground since the last press
#: as the robot covers it ("best"), any improvement on a moment ago ("recent"), or new ground
#: judged once a movement has ended ("at rest"; section 3)
PROGRESS_REFS = ("best", "recent", "at rest")
#: when a style rewards the arrival at the target: as the robot gets there ("passing"), or
#: once it has stopped there ("at rest"; section 3)
ARRIVALS = ("passing", "at rest")
REACH, PLACE, OTHER = 1, 2, 0          # stages (section 3)


def _tuple_of_floats(name: str, v: Any, lo: float, hi: float) -> tuple[float, ...]:
    if not isinstance(v, tuple) or not v:
        raise ValueError(f"{name} must be a non-empty tuple, got {v!r}")
    for x in v:
        if isinstance(x, bool) or not isinstance(x, int | float) or not lo <= x <= hi:
            raise ValueError(f"{name} entries must be numbers in [{lo}, {hi}], got {x!r}")
    return tuple(float(x) for x in v)


@dataclass(frozen=True)
class ProgressParams:
    """Every number of docs/progress-model.md (mm, s, degrees). Validated in one place."""

    n_balls: int = 3
    # section 2: the grids of the hidden variables and their priors
    sep_min_mm: float = 150.0
    sep_max_mm: float = 1600.0
    #: the prior on the separation (section 2): flat over the range the tasks are taught in
    #: (to sep_knee_mm), then falling linearly to sep_far_prior times that at sep_max_mm: a
    #: farther target stays learnable, and a far reference ball no longer explains a session
    #: as well as the near one (approaching one ball is receding from another)
    sep_knee_mm: float = 900.0
    sep_far_prior: float = 0.25
    sep_step_mm: float = 25.0
    silence: tuple[float, ...] = (0.15, 0.4, 0.7)
    silence_prior: tuple[float, ...] = (0.35, 0.4, 0.25)
    mistakes_per_s: tuple[float, ...] = (0.003, 0.01, 0.03)
    mistakes_prior: tuple[float, ...] = (0.3, 0.4, 0.3)
    style_names: tuple[str, ...] = ("shaper", "steps", "goal")
    #: per style, the weight w of each occasion kind (facing, progress, capture, target: the
    #: arrival at it)
    style_weights: tuple[tuple[float, ...], ...] = (
        (0.6, 0.8, 0.9, 0.95), (0.0, 0.0, 0.9, 0.95), (0.0, 0.0, 0.0, 0.95))
    #: per style, the presses expected per ``target_repeat_s`` while the task stays done
    #: (before silence; section 4)
    style_dwell: tuple[float, ...] = (0.95, 0.95, 0.95)
    #: per style, what progress is measured from: "best", the best value since the last
    #: press (new ground only), or "recent", the value a moment ago (any improvement, also
    #: making up ground lost since the last press; section 4)
    style_progress_ref: tuple[str, ...] = ("best", "best", "best")
    #: per style, when the arrival at the target is rewarded (:data:`ARRIVALS`): as the robot
    #: gets there, or once it has come to rest there (section 3; :data:`REST_STYLES`)
    style_arrival: tuple[str, ...] = ("passing", "passing", "passing")
    style_prior: tuple[float, ...] = (0.55, 0.25, 0.2)
    delay_median_s: tuple[float, ...] = (0.35, 0.9)
    delay_prior: tuple[float, ...] = (0.65, 0.35)
    delay_sigma: float = 0.5
    delay_min_s: float = 0.1
    delay_max_s: float = 4.0
    # section 3: occasions
    #: turning to face: the last this-many degrees of heading error are "turning toward"
    #: (one expected press for turning through all of them, at w = 1)
    face_window_deg: float = 60.0
    progress_mm: float = 150.0
    #: progress made while not heading the way it goes (more than progress_heading_deg off)
    #: counts this much while reaching for Mov: many people reward the robot *going to* the
    #: ball, not backing up (placing, the ball's separation counts in full)
    progress_heading_deg: float = 45.0
    progress_off_heading: float = 0.25
    target_mm: float = 40.0
    target_exit_mm: float = 55.0
    target_repeat_s: float = 5.0
    #: the robot is "at rest" when it drives slower than this and turns slower than
    #: ``rest_deg_s`` (what a person calls stopped; camera noise is far below it)
    rest_mm_s: float = 25.0
    rest_deg_s: float = 10.0
    #: this long in motion within a visit to the target, and coming to rest there again is a
    #: new occasion (a movement that ends at the target)
    rest_rearm_s: float = 1.0
    #: [choice] what is judged at rest (the target at rest, progress judged at rest) is seen
    #: this much after the first still state: a person must see the robot stay still before
    #: judging that its movement has ended, and their reaction delay starts then (section 3)
    rest_seen_s: float = 0.4
    # section 4: a press this soon after the previous counted one is the same press
    double_tap_s: float = 0.5
    # section 5: confidence
    confident_odds: float = 20.0
    confident_within_mm: float = 50.0
    confident_mass: float = 0.9

    def __post_init__(self) -> None:
        if isinstance(self.n_balls, bool) or not isinstance(self.n_balls, int) \
                or self.n_balls < 2:
            raise ValueError(f"n_balls must be an int >= 2, got {self.n_balls!r}")
        grids = {"silence": (0.0, 0.99), "silence_prior": (0.0, 1.0),
                 "mistakes_per_s": (1e-6, 10.0), "mistakes_prior": (0.0, 1.0),
                 "style_prior": (0.0, 1.0), "style_dwell": (0.0, 100.0),
                 "delay_median_s": (0.05, 10.0),
                 "delay_prior": (0.0, 1.0)}
        for name, (lo, hi) in grids.items():
            object.__setattr__(self, name, _tuple_of_floats(name, getattr(self, name), lo, hi))
        for grid, prior in (("silence", "silence_prior"), ("mistakes_per_s", "mistakes_prior"),
                            ("style_names", "style_prior"), ("delay_median_s", "delay_prior")):
            if len(getattr(self, grid)) != len(getattr(self, prior)):
                raise ValueError(f"{prior} must have one entry per value of {grid}")
            if not math.isclose(sum(getattr(self, prior)), 1.0, abs_tol=1e-9):
                raise ValueError(f"{prior} must sum to 1, got {getattr(self, prior)}")
        if len(self.style_weights) != len(self.style_names):
            raise ValueError("style_weights must have one row per style")
        if len(self.style_dwell) != len(self.style_names):
            raise ValueError("style_dwell must have one entry per style")
        if len(self.style_arrival) != len(self.style_names) or \
                not set(self.style_arrival) <= set(ARRIVALS):
            raise ValueError(f"style_arrival must have one entry per style, each one of "
                             f"{ARRIVALS}, got {self.style_arrival!r}")
        if len(self.style_progress_ref) != len(self.style_names) or \
                not set(self.style_progress_ref) <= set(PROGRESS_REFS):
            raise ValueError(f"style_progress_ref must have one entry per style, each one of "
                             f"{PROGRESS_REFS}, got {self.style_progress_ref!r}")
        for row in self.style_weights:
            _tuple_of_floats("style_weights row", tuple(row), 0.0, 0.999)
            if len(row) != len(KINDS):
                raise ValueError(f"each style_weights row needs {len(KINDS)} weights {KINDS}")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "rest_seen_s":
                if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                    raise ValueError(f"rest_seen_s must be a finite number >= 0, got {v!r}")
            elif isinstance(v, float) and not (math.isfinite(v) and v > 0):
                raise ValueError(f"{f.name} must be a positive finite number, got {v!r}")
        if not self.sep_min_mm < self.sep_max_mm:
            raise ValueError("need sep_min_mm < sep_max_mm")
        if not self.sep_min_mm <= self.sep_knee_mm <= self.sep_max_mm:
            raise ValueError(f"sep_knee_mm must be in [sep_min_mm, sep_max_mm] = "
                             f"[{self.sep_min_mm}, {self.sep_max_mm}], got {self.sep_knee_mm}")
        if not self.sep_far_prior <= 1.0:
            raise ValueError(f"sep_far_prior must be in (0, 1], got {self.sep_far_prior}")
        if not self.delay_min_s < self.delay_max_s:
            raise ValueError("need delay_min_s < delay_max_s")
        if not 0 < self.face_window_deg <= 180:
            raise ValueError(f"face_window_deg must be in (0, 180], got {self.face_window_deg}")
        if not self.target_mm < self.target_exit_mm:
            raise ValueError("need target_mm < target_exit_mm")


#: docs/progress-model.md section 4, "Two ways of judging": the three styles and a shaper who
#: judges the moment (any improvement counts, "good, good!" on and on at the target, a robot
#: only passing through it is not yet done), for ``ProgressParams(**MOMENT_STYLES)``. Not the
#: default: measured, it helps a teacher who judges the moment (``glance``) and costs the
#: teachers who keep a reference (section 7)
MOMENT_STYLES: dict[str, tuple] = {
    "style_names": ("shaper", "steps", "goal", "shaper, in the moment"),
    "style_weights": ((0.6, 0.8, 0.9, 0.95), (0.0, 0.0, 0.9, 0.95), (0.0, 0.0, 0.0, 0.95),
                      (0.6, 0.8, 0.9, 0.3)),
    "style_dwell": (0.95, 0.95, 0.95, 3.0),
    "style_progress_ref": ("best", "best", "best", "recent"),
    "style_arrival": ("passing",) * 4,
    "style_prior": (0.4, 0.2, 0.2, 0.2),
}


@dataclass(frozen=True, eq=False)
class Features:
    """What the model reads off one snapshot; index 0 is the robot."""

    sep: np.ndarray    # (B+1, B+1) dist(a, b); sep[0, j] = D(j)
    theta: np.ndarray  # (B+1,) |Θ(j)| in radians, theta[0] = 0
    held: Any          # int (a batch from :meth:`stack`: (C, 1) ints)

    @classmethod
    def of(cls, snap: Any) -> Features:
        sep = separations(snap)
        rel = snap.balls - snap.robot[:2]
        theta = np.zeros(sep.shape[0])
        theta[1:] = np.abs(wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - snap.robot[2]))
        return cls(sep=sep, theta=theta, held=int(snap.held))

    @classmethod
    def stack(cls, snaps: Sequence[Any]) -> Features:
        """The features of several snapshots at once: ``sep`` (C, B+1, B+1), ``theta``
        (C, B+1), ``held`` (C, 1), each row as :meth:`of` computes it (the batch of
        forecasts the selector scores together)."""
        robot = np.stack([s.robot for s in snaps])
        balls = np.stack([s.balls for s in snaps])
        pts = np.concatenate([robot[:, None, :2], balls], axis=1)
        d = pts[:, :, None, :] - pts[:, None, :, :]
        sep = np.hypot(d[..., 0], d[..., 1])
        rel = balls - robot[:, None, :2]
        theta = np.zeros(sep.shape[:2])
        theta[:, 1:] = np.abs(wrap_angle(np.arctan2(rel[..., 1], rel[..., 0])
                                         - robot[:, 2:3]))
        return cls(sep=sep, theta=theta,
                   held=np.array([int(s.held) for s in snaps])[:, None])


@dataclass(eq=False)
class Memory:
    """Per-task state of the occasion detector (section 3), ``(NT,)`` arrays."""

    stage: np.ndarray
    q: np.ndarray
    q_best: np.ndarray     # the smallest q since the last press or stage change
    a: np.ndarray          # heading error toward the way to go, capped at face_window_deg
    a_best: np.ndarray     # its smallest value since the last press or stage change
    at_target: np.ndarray
    q_low: np.ndarray      # the smallest min(q, target_mm) of this visit to the target
    settle_due: np.ndarray  # this visit began by motion and the robot has not stopped in it
    motion_s: np.ndarray   # seconds of motion in this visit since the robot last stopped
    q_stop: np.ndarray     # the smallest q at a stop since the last press or stage change
    moved: np.ndarray      # the robot was moving at the last state (a stop ends a movement)

    def copy(self) -> Memory:
        return Memory(**{f.name: getattr(self, f.name).copy() for f in fields(self)})

    def take(self, tasks: np.ndarray) -> Memory:
        """The memory of the tasks ``tasks`` only."""
        return Memory(**{f.name: getattr(self, f.name)[tasks] for f in fields(self)})

    def head(self, k: int) -> Memory:
        """The first ``k`` rows of a batch of memories (``(C, NT)`` arrays)."""
        return Memory(**{f.name: getattr(self, f.name)[:k] for f in fields(self)})


@dataclass(frozen=True, eq=False)
class Occasions:
    """Occasions at state events: ``occ[i, task, column]`` (a size) seen at time ``t[i]``.

    Kept in time order, dense per state event (a few hundred tasks x 5 columns), so that
    every sum over them is one matrix product with the delay terms of the event times.
    """

    t: np.ndarray      # (W,)
    occ: np.ndarray    # (W, NT, O)

    @classmethod
    def of(cls, t: float, occ: np.ndarray) -> Occasions:
        return cls(np.array([t]), occ[None])

    @classmethod
    def empty(cls, n_tasks: int = 0) -> Occasions:
        return cls(np.empty(0), np.empty((0, n_tasks, N_OCC)))

    def plus(self, other: Occasions) -> Occasions:
        """Both sets of occasions, in one (new) set; events with no occasion are dropped."""
        keep = other.occ.reshape(other.t.size, -1).any(axis=1)
        if not keep.any():
            return self
        if not self.t.size:
            return Occasions(other.t[keep], other.occ[keep])
        return Occasions(np.concatenate([self.t, other.t[keep]]),
                         np.concatenate([self.occ, other.occ[keep]]))

    def since(self, t: float) -> Occasions:
        """The occasions at times ``>= t``."""
        if not self.t.size or self.t[0] >= t:
            return self
        keep = self.t >= t
        return Occasions(self.t[keep], self.occ[keep])


@dataclass(eq=False)
class Context:
    """What the model keeps of the session (mutable; owned by one engine)."""

    prev: Features
    memory: Memory
    t: float | None = None                  # time of the last watched state
    recent: Occasions = field(default_factory=Occasions.empty)  # the last delay_max_s
    last_press: float = -math.inf
    m: int = 0
    latest_counted: bool = True             # the latest press was not a double tap


@dataclass(frozen=True, eq=False)
class WatchStep:
    log_f: np.ndarray          # (S,) or (1,) log factor
    t: float
    features: Features
    memory: Memory
    found: Occasions


@dataclass(frozen=True, eq=False)
class PressStep:
    open: np.ndarray           # (S, T) log factors by press type
    t: float
    counted: bool              # False for a double tap (type "repeat")


class Progress:
    """The ``progress`` task model (docs/progress-model.md). Implements ``TaskModel``.

    Parameters
    ----------
    params : ProgressParams, optional
    """

    name = "progress"
    static_names = ("mov", "wrt", "separation", "silence", "mistakes", "style", "delay")
    #: the static variables that make up the task (the rest are the teacher's habits)
    task_names = ("mov", "wrt", "separation")
    type_names = TYPE_NAMES
    absorbing_type = None
    signal_kinds = frozenset({"reward"})
    default_selector = "info"

    def __init__(self, params: ProgressParams | None = None) -> None:
        self.params = p = params if params is not None else ProgressParams()
        b = p.n_balls
        pairs = np.array([(m, w) for m in range(b + 1) for w in range(1, b + 1) if m != w])
        n_sep = int(math.floor((p.sep_max_mm - p.sep_min_mm) / p.sep_step_mm + 1e-9)) + 1
        self.separations = p.sep_min_mm + p.sep_step_mm * np.arange(n_sep)
        # tasks: pair-major, then separation
        self.mov_t = np.repeat(pairs[:, 0], n_sep)
        self.wrt_t = np.repeat(pairs[:, 1], n_sep)
        self.sep_t = np.tile(self.separations, len(pairs))
        self.n_tasks = self.mov_t.size
        self.n_pairs = len(pairs)
        self.pairs = pairs
        self.habit_shape = (len(p.silence), len(p.mistakes_per_s), len(p.style_names),
                            len(p.delay_median_s))
        self.n_habits = int(np.prod(self.habit_shape))
        idx = np.indices((self.n_tasks, *self.habit_shape)).reshape(5, -1)
        t_i, mu_i, eps_i, sty_i, del_i = idx
        self.static_values = np.stack([
            self.mov_t[t_i], self.wrt_t[t_i], np.rint(self.sep_t[t_i]).astype(np.int64),
            np.rint(np.asarray(p.silence)[mu_i] * 100).astype(np.int64),
            np.rint(np.asarray(p.mistakes_per_s)[eps_i] * 1000).astype(np.int64),
            sty_i, np.rint(np.asarray(p.delay_median_s)[del_i] * 1000).astype(np.int64),
        ], axis=1)
        self.task_of = t_i
        # the task at the resolution success is judged at (section 7): the pair, and the
        # separation in bins of 2 x confident_within_mm (100 mm), one partition per offset of
        # the bins' edges by a grid step (the information is averaged over them: with one
        # set of edges, a belief 40 mm wide astride an edge looked worth ln 2 of asking)
        per_bin = max(1, int(round(2 * p.confident_within_mm / p.sep_step_mm)))
        n_bins = -(-n_sep // per_bin) + 1
        offsets = np.arange(per_bin)[:, None]
        self.decision_of = (t_i // n_sep) * n_bins + (t_i % n_sep + offsets) // per_bin
        # c[mu, style, column]: a point occasion meets silence w.p. 1 - (1 - mu) w
        # (c = -log(1 - (1 - mu) w)); a rate column expects (1 - mu) w presses per unit
        mu = np.asarray(p.silence)[:, None, None]
        w = np.asarray(p.style_weights)[None, :, KIND_OF_OCC].copy()
        w[..., DWELL] = np.asarray(p.style_dwell)[None, :]
        recent = np.asarray(p.style_progress_ref) == "recent"
        w[..., RECENT] = np.where(recent, w[..., PROGRESS], 0.0)
        judged = np.asarray(p.style_progress_ref) == "at rest"
        w[..., STOP_PROGRESS] = np.where(judged, w[..., PROGRESS], 0.0)
        w[..., PROGRESS] = np.where(recent | judged, 0.0, w[..., PROGRESS])
        at_rest = np.asarray(p.style_arrival) == "at rest"
        #: whether any style rewards something at rest (else the robot's motion is not read)
        self._judges_rest = bool(at_rest.any() or judged.any())
        w[..., SETTLE] = np.where(at_rest, w[..., ARRIVE], 0.0)
        w[..., ARRIVE] = np.where(at_rest, 0.0, w[..., ARRIVE])
        rate = (1.0 - mu) * w
        self._c = np.where(POINT, -np.log1p(-np.where(POINT, rate, 0.0)), rate)  # (MU, STY, O)
        self._eps = np.asarray(p.mistakes_per_s)                        # (EPS,)
        #: the lag of what is judged at rest, where some style weighs it (else nothing to
        #: shift: ``progress``'s own styles reward nothing at rest)
        self._rest_lag = p.rest_seen_s if self._c[..., AT_REST_OCC].any() else 0.0
        lo = self._lognorm_cdf(np.float64(p.delay_min_s))
        hi = self._lognorm_cdf(np.float64(p.delay_max_s))
        self._cdf_lo, self._cdf_mass = lo, hi - lo                      # (D,)
        self._log_prior = self._make_log_prior()
        self._face_window = math.radians(p.face_window_deg)
        self._progress_heading = math.radians(p.progress_heading_deg)

    @classmethod
    def for_balls(cls, n_balls: int) -> Progress:
        return cls(ProgressParams(n_balls=n_balls))

    @property
    def n_balls(self) -> int:
        return self.params.n_balls

    def with_params(self, **changes: Any) -> Progress:
        return type(self)(replace(self.params, **changes))

    # ---- prior (section 2) ----------------------------------------------------------------
    def _make_log_prior(self) -> np.ndarray:
        p = self.params
        knee, top = p.sep_knee_mm, p.sep_max_mm
        far = np.clip((self.sep_t - knee) / max(top - knee, 1e-9), 0.0, 1.0)
        task = 1.0 - (1.0 - p.sep_far_prior) * far
        parts = [task / task.sum(), np.asarray(p.silence_prior),
                 np.asarray(p.mistakes_prior), np.asarray(p.style_prior),
                 np.asarray(p.delay_prior)]
        prior = parts[0]
        for q in parts[1:]:
            prior = np.multiply.outer(prior, q)
        with np.errstate(divide="ignore"):
            return np.log(prior.ravel())

    def log_prior(self) -> np.ndarray:
        return self._log_prior.copy()

    # ---- reaction delay (section 4) -------------------------------------------------------
    def _lognorm_cdf(self, tau: np.ndarray) -> np.ndarray:
        """``(..., D)`` untruncated lognormal CDF at ``tau[..., None]`` for each delay."""
        med = np.asarray(self.params.delay_median_s)
        tau = np.asarray(tau, dtype=np.float64)
        with np.errstate(divide="ignore"):
            z = (np.log(np.maximum(tau, 0.0))[..., None] - np.log(med)) / self.params.delay_sigma
        return ndtr(z)

    def delay_cdf(self, tau: np.ndarray) -> np.ndarray:
        """``(..., D)`` CDF of the truncated delay on [delay_min_s, delay_max_s]."""
        p = self.params
        tau = np.clip(np.asarray(tau, dtype=np.float64), p.delay_min_s, p.delay_max_s)
        return (self._lognorm_cdf(tau) - self._cdf_lo) / self._cdf_mass

    def delay_pdf(self, tau: np.ndarray) -> np.ndarray:
        """``(..., D)`` density of the truncated delay (0 outside the window)."""
        p = self.params
        tau = np.asarray(tau, dtype=np.float64)
        inside = (tau >= p.delay_min_s) & (tau <= p.delay_max_s)
        t = np.where(inside, tau, 1.0)[..., None]
        med = np.asarray(p.delay_median_s)
        z = (np.log(t) - np.log(med)) / p.delay_sigma
        pdf = np.exp(-0.5 * z * z) / (t * p.delay_sigma * math.sqrt(2 * math.pi))
        return np.where(inside[..., None], pdf / self._cdf_mass, 0.0)

    # ---- occasions (section 3) ------------------------------------------------------------
    def _stage_q(self, f: Features, tasks: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per task (or per task of ``tasks``): stage, progress quantity q, the facing error
        (inf: no facing occasion possible) and the heading error of the way to progress."""
        mov, wrt, sep = self.mov_t, self.wrt_t, self.sep_t
        if tasks is not None:
            mov, wrt, sep = mov[tasks], wrt[tasks], sep[tasks]
        held = f.held
        # [interpretation] "the robot itself" is the robot alone, as in model.md (Mov = 0
        # gives H = 0): carrying a ball, it is not doing the task (stage OTHER)
        place = ((mov == 0) & (held == 0)) | ((mov >= 1) & (mov == held))
        # [choice] holding another ball is still reaching for Mov: a person rewards facing and
        # approaching the ball they want moved whatever the robot carries
        reach = (mov >= 1) & (held != mov)
        stage = np.where(place, PLACE, np.where(reach, REACH, OTHER))
        s_now = f.sep[..., mov, wrt]
        q = np.where(place, np.abs(s_now - sep), f.sep[..., 0, mov])
        # [interpretation] attention (model.md's T = attention): looking at Mov while
        # reaching for it, at WRT while placing, too far or too close alike; not at the
        # target, where the task is done (model.md: attention's share falls to 0 there)
        heading = np.where(reach, f.theta[..., mov], f.theta[..., wrt])
        err = np.where((stage == OTHER) | (place & (q <= self.params.target_mm)), np.inf,
                       heading)
        return stage, q, err, heading

    def initial_memory(self, f: Features) -> Memory:
        stage, q, err, _ = self._stage_q(f)
        a = np.minimum(err, self._face_window)
        t_mm = self.params.target_mm
        at_target = (stage == PLACE) & (q <= t_mm)
        return Memory(stage=stage, q=q, q_best=q.copy(), a=a,
                      a_best=np.full_like(a, self._face_window),
                      at_target=at_target, q_low=np.where(at_target, q, t_mm),
                      settle_due=np.zeros(stage.shape, dtype=bool),
                      motion_s=np.zeros(stage.shape), q_stop=q.copy(),
                      moved=np.zeros(stage.shape, dtype=bool))

    def moving(self, prev: Features, f: Features, dt: Any) -> np.ndarray:
        """Whether the robot drove or turned between two states, ``dt`` apart: ``(1,)``, or
        ``(C, 1)`` for batched features (section 3, "at rest").

        Read off the distances and bearings to the balls it does not hold (a held ball keeps
        its place in the ring): any that changed faster than ``rest_mm_s`` / ``rest_deg_s``."""
        p = self.params
        n = f.sep.shape[-1]
        j = np.arange(1, n)
        held_now, held_before = (np.asarray(x.held) for x in (f, prev))
        held_now = held_now[:, 0] if held_now.ndim == 2 else held_now      # a batch: (C, 1)
        held_before = held_before[:, 0] if held_before.ndim == 2 else held_before
        free = (j != held_now[..., None]) & (j != held_before[..., None])
        dt = np.asarray(dt, dtype=float)
        d = np.abs(f.sep[..., 0, 1:] - prev.sep[..., 0, 1:])
        a = np.abs(f.theta[..., 1:] - prev.theta[..., 1:])
        moved = ((d > p.rest_mm_s * dt) | (a > math.radians(p.rest_deg_s) * dt)) & free
        return np.atleast_1d(moved.any(axis=-1))[..., None] if moved.ndim > 1 \
            else np.atleast_1d(moved.any())

    def detect(self, mem: Memory, f: Features, t: float, dt: float,
               tasks: np.ndarray | None = None, moving: Any = True
               ) -> tuple[Memory, np.ndarray]:
        """Occasions at a state seen at ``t``, ``dt`` after the last: memory, ``(NT, O)``.

        With ``tasks``, only for those tasks (``mem`` then holds just them). Batched features
        (:meth:`Features.stack`, ``dt`` then (C, 1)) give a batch of memories and ``(C, NT,
        O)`` occasions, each row as it would be alone. ``moving`` (:meth:`moving`): whether
        the robot moved since the last state (a robot coming to rest at the target is an
        occasion of its own).
        """
        p = self.params
        stage, q, err, heading = self._stage_q(f, tasks)
        occ = np.zeros((*stage.shape, N_OCC))
        changed = stage != mem.stage
        occ[..., CAPTURE] = changed & (stage == PLACE) & (mem.stage == REACH)
        # progress: new ground, how far q fell below its best since the last press (people
        # reward improvement on what they last rewarded), within a stage, per progress_mm
        same = ~changed & (stage != OTHER)
        gain = np.where(same, np.maximum(mem.q_best - q, 0.0), 0.0)
        # reaching, the robot's own way counts (backing up to Mov is not going to it); placing,
        # the ball's separation is what a person watches, however the robot drives it there
        # (it backs away to take the ball farther)
        weight = np.where((stage == REACH) & (heading > self._progress_heading),
                          p.progress_off_heading, 1.0)
        occ[..., PROGRESS] = gain * weight / p.progress_mm
        # [choice] or any improvement since the last state: a person who judges what they
        # see now also rewards making up ground lost since their last press
        drop = np.where(same, np.maximum(mem.q - q, 0.0), 0.0)
        occ[..., RECENT] = drop * weight / p.progress_mm
        q_best = np.where(same, np.minimum(mem.q_best, q), q)
        # facing, a rate too: new angular ground in the last face_window_deg of turning toward
        # Mov (reach) or WRT (place), whatever exact threshold a person uses for "it looks
        # at it now"; [choice] a stage (or the session) begins with no angular ground
        # covered, so a robot already looking at the stage's ball when it begins (WRT when
        # it captures Mov; for the robot itself, WRT when it puts a ball down) has earned
        # that reward: a person judges where it looks, not only the turn
        a = np.minimum(err, self._face_window)
        best = np.where(same, mem.a_best, self._face_window)
        turn = np.where(stage != OTHER, np.maximum(best - a, 0.0), 0.0)
        occ[..., FACING] = turn / self._face_window
        a_best = np.minimum(best, a)
        on = (stage == PLACE) & (q <= p.target_mm)
        was = mem.at_target & ~changed
        # [choice] arrival, spread over the way in: a person's "close enough" is their own
        # threshold r, anywhere in (0, target_mm]; the share of thresholds crossed since the
        # last state is this state's part of the one arrival occasion (sum 1 when q reaches 0).
        # Only motion arrives: a stage change where the robot stands (a capture, putting a
        # ball down) starts the visit where it is (then the dwelling rate), or every capture
        # and release would "arrive" at each separation it happens to be at
        q_in = np.minimum(q, p.target_mm)
        low = np.where(was, mem.q_low, np.where(changed, q_in, p.target_mm))
        occ[..., ARRIVE] = np.where(stage == PLACE, np.maximum(low - q_in, 0.0), 0.0) \
            / p.target_mm
        occ[..., DWELL] = np.where(on & was, dt / p.target_repeat_s, 0.0)
        at_target = on | (was & (stage == PLACE) & (q <= p.target_exit_mm))
        q_low = np.where(at_target, np.minimum(low, q_in), p.target_mm)
        # [choice] coming to rest at the target: the arrival as a teacher who judges a
        # movement once it ends sees it (the first time the robot stops in a visit, by the
        # same share of thresholds as the arrival: a stop at q is "there" for those above q;
        # like the arrival, only a visit begun by motion: a capture at the target does not
        # earn it; and again after rest_rearm_s of motion within the visit, a new movement
        # that ends there, such as going round WRT at the target)
        mv = np.asarray(moving, dtype=bool)
        motion_s = np.where(was, mem.motion_s, 0.0) + np.where(mv, dt, 0.0)
        due = (mem.settle_due & was) | (on & ~was & ~changed) \
            | (was & (motion_s >= p.rest_rearm_s))
        settle = due & on & ~mv
        occ[..., SETTLE] = np.where(settle, (p.target_mm - q_in) / p.target_mm, 0.0)
        # [choice] progress as a teacher who judges each movement once it has ended sees it:
        # at the first still state after motion, the new ground since the last press (or
        # the last such stop), a point occasion of size gain / progress_mm up to 1 (a
        # person's "better" is their own margin, anywhere in (0, progress_mm]); ground
        # covered and lost again within the movement earns nothing
        stop = mem.moved & ~mv & same
        gain_stop = np.maximum(mem.q_stop - q, 0.0)
        occ[..., STOP_PROGRESS] = np.where(
            stop, np.minimum(gain_stop * weight / p.progress_mm, 1.0), 0.0)
        q_stop = np.where(same, np.where(stop, np.minimum(mem.q_stop, q), mem.q_stop), q)
        return Memory(stage=stage, q=q, q_best=q_best, a=a, a_best=a_best,
                      at_target=at_target, q_low=q_low,
                      settle_due=due & ~settle & at_target,
                      motion_s=np.where(settle | ~at_target, 0.0, motion_s),
                      q_stop=q_stop, moved=np.broadcast_to(mv, stage.shape)), occ

    # ---- context --------------------------------------------------------------------------
    def start(self, observation: Any) -> Context:
        snap = self._snapshot(observation)
        f = Features.of(snap)
        t = getattr(observation, "t", None)
        return Context(prev=f, memory=self.initial_memory(f), t=t,
                       recent=Occasions.empty(self.n_tasks))

    def _rates(self, occ: Occasions, values: np.ndarray) -> np.ndarray:
        """``(D, NT, O)``: ``sum_i values[i, d] * occ[i]`` (``values``: (W, D))."""
        if not occ.t.size:
            return np.zeros((values.shape[-1], occ.occ.shape[1], N_OCC))
        return np.tensordot(values, occ.occ, axes=(0, 0))

    def _per_hypothesis(self, m: np.ndarray) -> np.ndarray:
        """``(D, NT, O)`` occasion sums -> ``(NT, MU, STY, D, O)`` rates ``c * m``."""
        return self._c[None, :, :, None, :] * m.transpose(1, 0, 2)[:, None, None, :, :]

    def _integral(self, m: np.ndarray, dt: float) -> np.ndarray:
        """``(S,)`` integrated rate: occasion sums ``(D, NT, O)`` plus mistakes over ``dt``."""
        return self._integrals(m[None], np.array([dt])).ravel()

    def _integrals(self, m: np.ndarray, dt: np.ndarray) -> np.ndarray:
        """``(C, NT, MU, EPS, STY, D)``: :meth:`_integral` of a batch ``(C, D, NT, O)``."""
        n_mu, n_sty = self._c.shape[:2]
        n, n_d, n_t = m.shape[:3]
        # (MU*STY, O) @ (O, C*D*NT) -> (MU, STY, C, D, NT) -> (C, NT, MU, STY, D)
        r = (self._c.reshape(n_mu * n_sty, N_OCC) @ m.transpose(3, 0, 1, 2).reshape(N_OCC, -1))
        r = r.reshape(n_mu, n_sty, n, n_d, n_t).transpose(2, 4, 0, 1, 3)
        return r[:, :, :, None] + self._eps[None, None, None, :, None, None] \
            * np.asarray(dt, dtype=float)[:, None, None, None, None, None]

    def prepare_watch(self, context: Context, observation: Any) -> WatchStep:
        """Silence (or not) between the last watched state and this one (section 4)."""
        snap = self._snapshot(observation)
        t = float(observation.t)
        f = Features.of(snap)
        if context.t is None:
            mem, occ = self.initial_memory(f), np.zeros((self.n_tasks, N_OCC))
            log_f = np.zeros(1)
        else:
            if t < context.t:
                raise ValueError(f"watched states must come in time order: {t} < {context.t}")
            t0 = context.t
            mem, occ = self.detect(context.memory, f, t, t - t0,
                                   moving=self.moving(context.prev, f, t - t0)
                                   if self._judges_rest else True)
        # [choice] what is seen at this state happened somewhere since the last one: on
        # average half-way, which is when the teacher's reaction delay starts
        t_occ = t if context.t is None else 0.5 * (context.t + t)
        found = self._seen(t_occ, occ)
        if context.t is not None:
            # the rate over (t0, t]: earlier occasions, and the new ones from t_occ on (zero
            # at the recording rate, where t - t_occ is below the shortest delay)
            seen = context.recent.plus(found)
            cdf = self._rates(seen, self.delay_cdf(t - seen.t)
                              - self.delay_cdf(np.maximum(t0, seen.t) - seen.t))
            log_f = -self._integral(cdf, t - t0)
        return WatchStep(log_f=log_f, t=t, features=f, memory=mem, found=found)

    def _seen(self, t_occ: float, occ: np.ndarray) -> Occasions:
        """The occasions of one state event, seen at ``t_occ``; those judged at rest
        ``rest_seen_s`` later (section 3)."""
        lag = self._rest_lag
        if lag <= 0.0 or not occ[:, AT_REST_OCC].any():
            return Occasions.of(t_occ, occ)
        now, later = occ.copy(), np.zeros_like(occ)
        now[:, AT_REST_OCC] = 0.0
        later[:, AT_REST_OCC] = occ[:, AT_REST_OCC]
        return Occasions(np.array([t_occ, t_occ + lag]), np.stack([now, later]))

    def log_watch(self, step: WatchStep, static: np.ndarray, key: np.ndarray) -> np.ndarray:
        log_f = step.log_f
        if log_f.size == 1:
            return np.zeros(np.broadcast_shapes(np.shape(static), np.shape(key)))
        return np.broadcast_to(log_f[static], np.broadcast_shapes(np.shape(static),
                                                                  np.shape(key)))

    def accept_watch(self, context: Context, step: WatchStep) -> None:
        context.t, context.prev, context.memory = step.t, step.features, step.memory
        context.recent = context.recent.since(step.t - self.params.delay_max_s).plus(step.found)

    def prepare(self, context: Context, observation: Any) -> PressStep:
        """A press at time t: log of the press rate under every hypothesis, by cause."""
        self._snapshot(observation)
        t = getattr(observation, "t", None)
        if t is None:
            raise TypeError("the progress model needs timed signals (SignalEvent), "
                            "got a bare snapshot")
        t = float(t)
        n_s, n_t = self.static_values.shape[0], len(TYPE_NAMES)
        out = np.full((n_s, n_t), -np.inf)
        if t - context.last_press < self.params.double_tap_s:
            out[:, REPEAT] = 0.0   # [choice] a double tap is one press: factor 1, type repeat
            return PressStep(open=out, t=t, counted=False)
        dens = self._rates(context.recent, self.delay_pdf(t - context.recent.t))
        rate = self._per_hypothesis(dens)                                # (NT, MU, STY, D, O)
        by_kind = np.zeros((*rate.shape[:-1], len(KINDS)))
        for col, kind in enumerate(KIND_OF_OCC):
            by_kind[..., kind] += rate[..., col]
        shape = (self.n_tasks, *self.habit_shape)
        with np.errstate(divide="ignore"):
            kinds = np.log(np.broadcast_to(by_kind[:, :, None], (*shape, len(KINDS))))
        out[:, 1:1 + len(KINDS)] = kinds.reshape(n_s, len(KINDS))
        out[:, MISTAKE] = np.broadcast_to(
            np.log(self._eps)[None, None, :, None, None], shape).ravel()
        return PressStep(open=out, t=t, counted=True)

    def log_open(self, step: PressStep, static: np.ndarray) -> np.ndarray:
        return step.open[static]

    def log_absorbed(self, step: PressStep, static: np.ndarray, key: np.ndarray) -> np.ndarray:
        raise ValueError("the progress model has no absorbing type")

    def accept(self, context: Context, step: PressStep) -> None:
        context.latest_counted = step.counted
        if step.counted:
            context.last_press = step.t
            # the teacher's new reference: progress from here on is new ground
            # (facing is not: turning to the right ball earns its reward once per stage)
            context.memory = replace(context.memory, q_best=context.memory.q.copy(),
                                     q_stop=context.memory.q.copy())
        context.m += 1

    # ---- reading the posterior (sections 5-6) ---------------------------------------------
    def task_probs(self, posterior: Posterior) -> np.ndarray:
        """``(NT,)`` posterior of each task (habits marginalised)."""
        p = posterior.static_probs().reshape(self.n_tasks, self.n_habits).sum(axis=1)
        return p / p.sum()

    def learned_task(self, posterior: Posterior, context: Any = None) -> LearnedTask:
        """The task most probably right to within ``confident_within_mm`` (section 5).

        The most probable pair, then the grid separation d maximising
        ``P(|sep - d| <= w | pair)`` with w = 50 mm (the success criterion's window); the
        distance reported is the posterior mean inside that window. ``probability`` is
        P(pair).
        """
        p = self.params
        pt = self.task_probs(posterior).reshape(self.n_pairs, -1)
        pair_p = pt.sum(axis=1)
        # the most probable pair (what the bars show), then its best separation window; the
        # joint argmax would name a less probable pair whose separation happens to be sharper
        best = _first_max(pair_p)
        d, in_window = self._best_window(pt[best])
        # [choice] confident against the other pairs together, not the strongest one alone:
        # the claim is wrong if any of them is right. Against the runner-up alone a pair
        # passed at P 0.71 when its eight rivals split the rest. Before a capture every
        # "move ball b" pair splits its mass over the WRTs not yet shown, while "the robot
        # itself to d from the ball it approaches" does not: the page told a person "I think
        # you want: the robot itself to 179 mm from ball 3" for 22 s at P 0.92 (runner-up
        # 0.038, all others 0.080; docs/trial/README.md, 2026-12-21 second session, task 2)
        rivals = float(pair_p.sum() - pair_p[best])
        near = float(in_window / pair_p[best])
        confident = (pair_p[best] >= p.confident_odds * rivals
                     and near >= p.confident_mass)
        mov, wrt = (int(v) for v in self.pairs[best])
        return LearnedTask(mov=mov, wrt=wrt, distance_mm=d,
                           probability=float(pair_p[best]), confident=bool(confident))

    def _best_window(self, p_sep: np.ndarray) -> tuple[float, float]:
        """For one pair's (unnormalised) separation probabilities on the grid: the grid value
        d maximising the mass within ``confident_within_mm`` of it, reported as the posterior
        mean inside that window (finer than the grid), and that mass."""
        p = self.params
        half = int(math.floor(p.confident_within_mm / p.sep_step_mm + 1e-9))
        n = self.separations.size
        c = np.concatenate([[0.0], np.cumsum(p_sep)])
        lo = np.clip(np.arange(n) - half, 0, n)
        hi = np.clip(np.arange(n) + half + 1, 0, n)
        j = _first_max(c[hi] - c[lo])
        w = p_sep[lo[j]:hi[j]]
        d = float(w @ self.separations[lo[j]:hi[j]] / w.sum()) if w.sum() > 0 else \
            float(self.separations[j])
        return d, float(c[hi[j]] - c[lo[j]])

    def best_separation(self, posterior: Posterior, mov: int, wrt: int) -> float:
        """The separation (mm) of the task (mov, wrt) most probably right to within
        ``confident_within_mm``, as :meth:`learned_task` reports it for the best pair."""
        _, p_sep = self.separation_curve(posterior, mov, wrt)
        return self._best_window(p_sep)[0]

    def separation_curve(self, posterior: Posterior, mov: int | None = None,
                         wrt: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """P(separation), overall or given a pair: ``(values_mm, probabilities)``."""
        pt = self.task_probs(posterior).reshape(self.n_pairs, -1)
        if mov is None:
            cond = pt.sum(axis=0)
        else:
            row = np.flatnonzero((self.pairs[:, 0] == mov) & (self.pairs[:, 1] == wrt))
            cond = pt[row[0]] / pt[row[0]].sum()
        return self.separations.copy(), cond

    def value_label(self, name: str, value: int) -> str:
        """How a value of a static variable reads to a person."""
        if name == "mov":
            return "the robot itself" if value == 0 else f"ball {value}"
        if name == "wrt":
            return f"ball {value}"
        if name == "separation":
            return f"{value} mm"
        if name == "silence":
            return f"{value} % silent"
        if name == "mistakes":
            return f"{value / 1000:g} mistakes/s"
        if name == "style":
            return self.params.style_names[value]
        if name == "delay":
            return f"{value / 1000:g} s delay"
        raise KeyError(f"unknown variable {name!r}; this model has {', '.join(self.static_names)}")

    def describe(self, lt: LearnedTask) -> str:
        return describe_task(lt.mov, lt.wrt, lt.distance_mm)

    # ---- predicted presses (section 6) ----------------------------------------------------
    def silence_log_prob(self, context: Context, frames: list[tuple[float, Any]],
                         tail_s: float = 2.0, tasks: np.ndarray | None = None) -> np.ndarray:
        """``(S,)`` log P(no press while the world goes through ``frames`` and ``tail_s`` more).

        ``frames`` are ``(t, snapshot-like)`` predictions after ``context.t``. Counts the
        occasions already seen (their remaining delay mass) and those the frames would raise.
        With ``tasks`` (sorted task indices), only hypotheses of those tasks are computed; the
        others get the mistakes-only value.
        """
        return self.silence_log_probs(context, [frames], tail_s, tasks)[0]

    def silence_log_probs(self, context: Context, forecasts: Sequence[list[tuple[float, Any]]],
                          tail_s: float = 2.0, tasks: np.ndarray | None = None) -> np.ndarray:
        """``(C, S)``: :meth:`silence_log_prob` of each of C forecasts, computed together.

        The forecasts run through the occasion detector side by side, one pass per forecast
        step for those still going (longest first, so they are a prefix of the batch); the
        occasions of every step are then weighted by their delay mass in one matrix product.
        """
        mass, duration = self._forecast_mass(context, forecasts, tail_s, tasks)
        n = len(forecasts)
        log_sil = -self._integrals(mass, duration)                   # (C, NT', MU, EPS, ...)
        if tasks is None or tasks.size == self.n_tasks:
            return log_sil.reshape(n, -1)
        # the other tasks: mistakes only
        out = np.empty((n, self.n_tasks, self.n_habits))
        out[:, tasks] = log_sil.reshape(n, tasks.size, -1)
        rest = np.setdiff1d(np.arange(self.n_tasks), tasks, assume_unique=True)
        out[:, rest] = np.broadcast_to(-self._eps[None, None, :, None, None]
                                       * duration[:, None, None, None, None],
                                       (n, *self.habit_shape)).reshape(n, 1, -1)
        return out.reshape(n, -1)

    def _forecast_mass(self, context: Context, forecasts: Sequence[list[tuple[float, Any]]],
                       tail_s: float, tasks: np.ndarray | None
                       ) -> tuple[np.ndarray, np.ndarray]:
        """``(C, D, NT', O)`` the delay mass, within each forecast and its tail, of every
        occasion (those already seen and those the forecast raises) for the tasks ``tasks``
        (all: None), and ``(C,)`` how long each forecast and its tail last (s)."""
        t0 = context.t if context.t is not None else 0.0
        n = len(forecasts)
        lengths = np.array([len(f) for f in forecasts], dtype=int)
        t_end = np.array([(f[-1][0] if f else t0) for f in forecasts]) + tail_s   # (C,)
        recent, mem = context.recent, context.memory
        if tasks is not None:
            recent = Occasions(recent.t, recent.occ[:, tasks])
            mem = mem.take(tasks)
        n_tasks = recent.occ.shape[1]
        n_delay = self._cdf_mass.size

        def window(t_occ: np.ndarray, ends: np.ndarray) -> np.ndarray:
            """(C, ..., D): the delay mass of an occasion at ``t_occ`` inside (t0, ends[c]]."""
            te = ends.reshape(-1, *([1] * (t_occ.ndim - 1)))
            return self.delay_cdf(te - t_occ) - self.delay_cdf(t0 - t_occ)

        # the occasions already seen: their delay mass still to come, (C, D, NT, O)
        if recent.t.size:
            vals = window(np.broadcast_to(recent.t, (n, recent.t.size)), t_end)  # (C, W, D)
            mass = (vals.transpose(0, 2, 1) @ recent.occ.reshape(recent.t.size, -1)
                    ).reshape(n, n_delay, n_tasks, N_OCC)
        else:
            mass = np.zeros((n, n_delay, n_tasks, N_OCC))
        steps = int(lengths.max(initial=0))
        if steps:
            # longest first: the forecasts still going at step i are the first going[i]
            order = np.argsort(-lengths, kind="stable")
            going = (lengths[order][None, :] > np.arange(steps)[:, None]).sum(axis=1)
            start = np.r_[0, np.cumsum(lengths[order])[:-1]]
            frames = [fr for c in order for fr in forecasts[c]]
            feats = Features.stack([s for _, s in frames])
            times = np.array([t for t, _ in frames])
            occ = np.zeros((n, steps, n_tasks, N_OCC))
            t_mid = np.full((n, steps), t0)
            t_prev = np.full(n, t0)
            prev = context.prev
            for i, k in enumerate(going):
                at = start[:k] + i
                t_i = times[at]
                f_i = Features(feats.sep[at], feats.theta[at], feats.held[at])
                dt_i = (t_i - t_prev[:k])[:, None]
                if i and self._judges_rest:
                    prev = Features(feats.sep[at - 1], feats.theta[at - 1], feats.held[at - 1])
                mem, occ[:k, i] = self.detect(
                    mem.head(k) if i else mem, f_i, float(t_i.max()), dt_i, tasks,
                    moving=self.moving(prev, f_i, dt_i) if self._judges_rest else True)
                t_mid[:k, i] = 0.5 * (t_prev[:k] + t_i)
                t_prev[:k] = t_i
            # what the frames raise, each step by its delay mass: (C, D, steps) @ (C, steps,
            # NT * O); the steps after a forecast's end hold no occasions
            lag = self._rest_lag
            if lag > 0.0 and occ[..., AT_REST_OCC].any():   # seen rest_seen_s later
                rest = occ[..., AT_REST_OCC]
                occ[..., AT_REST_OCC] = 0.0
                later = window(t_mid + lag, t_end[order]).transpose(0, 2, 1) \
                    @ rest.reshape(n, steps, -1)
                later = later.reshape(n, n_delay, n_tasks, len(AT_REST_OCC))
                for j, col in enumerate(AT_REST_OCC):
                    mass[order, :, :, col] += later[..., j]
            raised = window(t_mid, t_end[order]).transpose(0, 2, 1) \
                @ occ.reshape(n, steps, -1)
            mass[order] += raised.reshape(n, n_delay, n_tasks, N_OCC)
        return mass, t_end - t0

    @property
    def task_index(self) -> np.ndarray:
        """``(S,)`` the task (mov, wrt, separation) each static hypothesis belongs to."""
        return self.task_of

    @property
    def decision_index(self) -> np.ndarray:
        """``(K, S)`` the task each hypothesis belongs to at the resolution that matters, in
        K partitions: the pair, and the separation in 100 mm bins (``2 *
        confident_within_mm``), the bins' edges shifted by one grid step from one partition
        to the next. The ``info`` selector seeks information about this, averaged over the
        partitions: telling 300 from 325 mm apart is worth nothing when either is within
        50 mm of the truth, telling WRT apart is; and where the edges fall is arbitrary."""
        return self.decision_of

    def behaviours(self, posterior: Posterior, context: Context, snap: Snapshot, *,
                   world_params: Any = None) -> list:
        """Candidate behaviours for the ``info`` selector (section 7); ``world_params`` is
        the room (without it, no candidate needs to know where the walls are)."""
        from .progress_acts import behaviours

        return behaviours(self, posterior, context, snap, world_params=world_params)

    def prompts_decision(self, context: Context) -> bool:
        """Whether the latest press calls for a new decision: not a double tap (section 4:
        one press, so one decision; the robot goes on with what the first press prompted)."""
        return context.latest_counted

    def press_log_silence(self, context: Context, behaviour: Any) -> np.ndarray:
        """``(S,)`` log P(no press | hypothesis) if the robot does ``behaviour``."""
        return self.silence_log_prob(context, behaviour.frames, tasks=behaviour.tasks)

    def press_log_silences(self, context: Context, behaviours: Sequence[Any]) -> np.ndarray:
        """``(C, S)``: :meth:`press_log_silence` of each behaviour, batched where they
        forecast the same tasks (the candidates of one decision do)."""
        out = np.empty((len(behaviours), self.static_values.shape[0]))
        for idx in _same_tasks(behaviours):
            tasks = behaviours[idx[0]].tasks
            out[idx] = self.silence_log_probs(context, [behaviours[i].frames for i in idx],
                                              tasks=tasks)
        return out

    def task_press_probs(self, context: Context, behaviours: Sequence[Any],
                         weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(NT,)`` P(task) and ``(C, NT)`` P(task, a press during behaviour c): the
        teacher's habits marginalised under ``weights`` (``(S,)`` posterior probabilities).

        The same numbers as summing ``weights * (1 - exp(press_log_silences))`` over each
        task's hypotheses, computed without the ``(C, S)`` table (section 6): a press comes
        from the occasions (probability ``1 - exp(-A)``, A their integrated rate, which does
        not depend on the mistake rate) or from a mistake (``1 - exp(-eps T)``, which depends
        on nothing else), ``p = pA + (1 - pA) pE``; tasks the behaviour does not forecast
        get the mistakes only (``pA = 0``)."""
        w = np.asarray(weights, dtype=float).reshape(self.n_tasks, *self.habit_shape)
        w_task = w.reshape(self.n_tasks, -1).sum(axis=1)
        w_eps = w.sum(axis=(1, 3, 4))                                       # (NT, EPS)
        out = np.empty((len(behaviours), self.n_tasks))
        # the weights as (NT, D * MU * STY, EPS), rows in the order of the occasions' rates
        w_by = w.transpose(0, 4, 1, 3, 2).reshape(self.n_tasks, -1, w.shape[2])
        c_t = self._c.reshape(-1, N_OCC).T                                  # (O, MU * STY)
        for idx in _same_tasks(behaviours):
            tasks = behaviours[idx[0]].tasks
            mass, duration = self._forecast_mass(
                context, [behaviours[i].frames for i in idx], 2.0, tasks)   # (C, D, NT', O)
            p_eps = -np.expm1(-duration[:, None] * self._eps[None, :])        # (C, EPS)
            pw = p_eps @ w_eps.T                                               # mistakes
            n, n_d, n_t = mass.shape[:3]
            # P(a press from the occasions) per (task, candidate, delay, mu, style)
            p_occ = -np.expm1(-(mass.transpose(2, 0, 1, 3) @ c_t))        # (NT', C, D, MU*STY)
            ws = w_by if tasks is None else w_by[tasks]                     # (NT', D*MU*STY, EPS)
            # sum over the habits of P(h) P(occasion press) P(no mistake), per mistake rate
            g = p_occ.reshape(n_t, n, -1) @ ws                              # (NT', C, EPS)
            gain = np.einsum("tce,ce->ct", g, 1.0 - p_eps)
            if tasks is None:
                pw += gain
            else:
                pw[:, tasks] += gain
            out[idx] = pw
        return w_task, out

    # ---- internals ------------------------------------------------------------------------
    def _snapshot(self, observation: Any) -> Snapshot:
        snap = getattr(observation, "snapshot", observation)
        if not isinstance(snap, Snapshot):
            raise TypeError(f"progress observes Snapshot objects or events holding one, "
                            f"got {type(observation).__name__}")
        if snap.n_balls != self.n_balls:
            raise ValueError(
                f"the model has {self.n_balls} balls but the snapshot has {snap.n_balls}")
        return snap


def _first_max(x: np.ndarray, rtol: float = 1e-9) -> int:
    """The first index whose value is the maximum to within ``rtol`` (relative).

    [choice] Ties are common and exact in the model: the occasions depend on ``|s - sep|``,
    so two separations equally far either side of where the ball is fit a session equally,
    and before any press every pair does. ``argmax`` would break such a tie by the last
    bits of rounding, which change with the order of a sum (another NumPy build, or a
    normalisation done at another time), and so would the robot's next move; this breaks
    it the same way every time: the smaller separation, the first pair."""
    top = float(np.max(x))
    return int(np.flatnonzero(x >= top - rtol * abs(top))[0])


def _same_tasks(behaviours: Sequence[Any]) -> list[list[int]]:
    """The indices of ``behaviours`` grouped by the tasks they forecast (one batch each;
    the candidates of one decision share them)."""
    groups: dict[Any, list[int]] = {}
    for i, b in enumerate(behaviours):
        groups.setdefault(None if b.tasks is None else b.tasks.tobytes(), []).append(i)
    return list(groups.values())


#: docs/progress-model.md section 3, "target, at rest" and "progress, judged at rest": each
#: of the three styles also as a teacher who rewards the target once the robot has stopped
#: there, not as it passes, and a seventh, a shaper who judges each movement once it has
#: ended (progress and the target at rest; half of the at-rest shaper's prior), for
#: ``ProgressParams(**REST_STYLES)`` or the model ``progress-rest``, the default model
#: (``models.DEFAULT_MODEL``). Measured: the at-rest target helps the teachers written blind
#: to the model (teaching/blind.py, blind2.py: 98 -> 131 of 300) and costs the project's own
#: teachers, who reward the arrival (369 -> 333 of 400, section 7); the seventh style, with
#: the mistakes grid and the separation prior of section 2, 356 -> 397 of 650 paired
#: episodes (section 7, 2026-12-21)
REST_STYLES: dict[str, tuple] = {
    "style_names": ("shaper", "steps", "goal", "shaper, at rest", "steps, at rest",
                    "goal, at rest", "shaper, judges each movement"),
    "style_weights": ((0.6, 0.8, 0.9, 0.95), (0.0, 0.0, 0.9, 0.95), (0.0, 0.0, 0.0, 0.95)) * 2
    + ((0.6, 0.8, 0.9, 0.95),),
    "style_dwell": (0.95,) * 7,
    "style_progress_ref": ("best",) * 6 + ("at rest",),
    "style_arrival": ("passing",) * 3 + ("at rest",) * 4,
    "style_prior": (0.275, 0.125, 0.1, 0.1375, 0.125, 0.1, 0.1375),
}


class _StyleOption(Progress):
    """``progress`` with other teacher styles by default (the ``styles`` of a subclass)."""

    styles: ClassVar[dict[str, tuple]] = {}

    def __init__(self, params: ProgressParams | None = None) -> None:
        super().__init__(params if params is not None else ProgressParams(**self.styles))

    @classmethod
    def for_balls(cls, n_balls: int) -> Progress:
        return cls(ProgressParams(n_balls=n_balls, **cls.styles))


class ProgressRest(_StyleOption):
    """The ``progress-rest`` model, the default: ``progress`` whose teacher may reward the
    target once the robot has come to rest there instead of as it gets there, and may judge
    each movement once it has ended (:data:`REST_STYLES`; docs/progress-model.md, sections 3
    and 7).

    Parameters
    ----------
    params : ProgressParams, optional
        Defaults to ``ProgressParams(**REST_STYLES)``.
    """

    name = "progress-rest"
    styles = REST_STYLES


class ProgressMoment(_StyleOption):
    """The ``progress-moment`` model: ``progress`` with a fourth style, a shaper who judges
    the moment (:data:`MOMENT_STYLES`; docs/progress-model.md, section 4): for teachers who
    reward any improvement on what they saw a moment ago and say "good, good!" on and on at
    the target. Not the default: measured, it helps such a teacher (``glance``: 44 -> 55 of
    60) and costs the teachers who keep a reference (362 -> 345 of 400, section 7).

    Parameters
    ----------
    params : ProgressParams, optional
        Defaults to ``ProgressParams(**MOMENT_STYLES)``.
    """

    name = "progress-moment"
    styles = MOMENT_STYLES
