"""The robot's primitive behaviours (paper VI.J): capture, release, face, approach, carry.

Action selection (VI.J; ``spec/model.md``, "Action selection during teaching") drives the
world to a sampled state: "pick up or put down balls to match H, face rel on attention,
approach rel to the sampled distance on distance, and on final hold Mov at the sampled
distance from WRT". Each of those is a *goal* here:

========================  ==============================================================
goal                      reached when (defaults of :class:`Tuning`)
========================  ==============================================================
``Capture(ball)``         ``ball`` is in the ring (a different held ball is put down
                          first)
``Release()``             nothing is held and every ball is more than ``capture_radius +
                          sweep_margin + contact_margin`` (55 mm) from the ring point
``Hold(ball)``            the held ball is ``ball``; ``Hold(0)`` is ``Release()``
``Face(ball)``            ``|Theta(ball)| < face_tolerance`` (5 deg); at once if held
``Approach(ball, d)``     ``|D(ball) - d'| < distance_tolerance`` (5 mm) and facing the
                          ball (5 deg); at once if ``ball`` is the held one
``Approach(ball, d, b)``  as ``Approach(ball, d)``, with the robot's bearing round the
                          ball within ``bearing_tolerance`` (10 deg) of ``b'`` (as for
                          ``Carry(target, s, b)``); fails when there is no such spot
``Carry(target, s)``      ``|dist(held, target) - s'| < separation_tolerance`` (5 mm)
``Carry(target, s, b)``   as ``Carry(target, s)``, with the held ball's bearing round the
                          target within ``bearing_tolerance`` (10 deg) of ``b'``: the free
                          spot nearest ``b``, itself within 10 deg of it; fails when there
                          is no such spot
========================  ==============================================================

``d'`` and ``s'`` (:func:`achievable`) are the targets clamped to the best achievable.
An Approach keeps clear of capturing the ball: with an empty ring ``d' >= ring_distance +
capture_radius + sweep_margin + contact_margin`` (153.5 mm), with a ball in the ring
``d' >= ring_distance + 2 ball_radius + contact_margin`` (183.5 mm); and ``d'`` is at most
the distance from the ball to the farthest corner the robot can reach. A Carry keeps the
two balls apart, ``s' >= 2 ball_radius + contact_margin`` (85 mm), and the robot inside
the room. The one goal that can fail outright is a ``Carry`` with nothing in the ring, or
with the target itself in it: its status is ``GoalStatus.FAILED`` and the robot stops.

How it drives. The controller is a pure, stateless function of what the camera sees (a
:class:`~bayesteach.snapshot.Snapshot`, possibly noisy, or a
:class:`~bayesteach.world.physics.WorldState`) and the goal. Heading and distance are
proportional loops, each capped at the rate from which the robot can still stop within
the remaining error (``v <= sqrt(max_accel * err)``), so it slows down near the goal; it
turns in place when the heading error exceeds ``drive_cone``. A capture approaches the
ball along a corridor clear of other balls, via a staging point on another side when a
ball or a wall is in the way; an approach or a carry goes to the nearest free spot on the
circle round the ball and finishes radially (facing the ball, forwards or backwards);
a carry with a bearing, the held ball already on its circle, takes the ball round on the
circle instead (the ball steered as a point ahead of the axle, the robot trailing it on
the inside), so that its separation from the target holds all the way, where the way is
clear and the target far enough for the trailing robot to pass it (:func:`round_path`);
balls lying across a straight path are passed by a waypoint beside them. With an empty
ring every action goes through a *shield*: if the ring would be swung or driven onto a
ball that is not being captured, the robot first moves away from that ball (this is also
how it backs off after a release). There is no path planner: a ball can still be nudged,
and in a cramped corner the robot can stall, so :func:`execute` has a timeout. Measured
on 150 random layouts x 15 chained random goals (2,250 goals, 60 s timeout each): all
reached in the 3 m room (the slowest in 17.4 s); 3 timeouts with camera noise (3 mm,
0.01 rad), 2 with five balls, 8 in a 1.5 m room. Throughput of controller and physics
together: BENCHMARKS.md ("Simulator").
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from bayesteach.world.physics import (
    STOP,
    Action,
    WorldParams,
    WorldState,
    observe,
    transition,
    wrap_angle,
)

__all__ = [
    "DEFAULT_TUNING",
    "Approach",
    "Capture",
    "Carry",
    "Face",
    "GoalStatus",
    "Hold",
    "Release",
    "Tuning",
    "achievable",
    "bearing_spot",
    "control",
    "execute",
    "plan",
    "reached",
    "round_path",
    "status",
]


# --------------------------------------------------------------------------------------
# Goals, tuning, status
# --------------------------------------------------------------------------------------


def _ball_id(name: str, value, smallest: int = 1) -> int:
    if isinstance(value, bool) or int(value) != value or value < smallest:
        raise ValueError(f"{name} must be an integer >= {smallest}, got {value!r}")
    return int(value)


def _length(name: str, value) -> float:
    if isinstance(value, bool) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0 (mm), got {value!r}")
    return float(value)


def _check_bearing(goal) -> None:
    """Validate a goal's optional ``bearing`` and wrap it to (-pi, pi]."""
    if goal.bearing is not None:
        b = float(goal.bearing)
        if not math.isfinite(b):
            raise ValueError(f"bearing must be a finite angle in radians, got {goal.bearing!r}")
        object.__setattr__(goal, "bearing", float(wrap_angle(b)))


@dataclass(frozen=True)
class Capture:
    """Drive to ``ball`` and take it in the ring (releasing a different held ball first)."""

    ball: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "ball", _ball_id("ball", self.ball))


@dataclass(frozen=True)
class Release:
    """Put down the held ball and back off until it is clear of the ring."""


@dataclass(frozen=True)
class Hold:
    """Make the held ball be ``ball`` (0: hold nothing), releasing a wrong one first."""

    ball: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "ball", _ball_id("ball", self.ball, smallest=0))


@dataclass(frozen=True)
class Face:
    """Turn in place to face ``ball``."""

    ball: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "ball", _ball_id("ball", self.ball))


@dataclass(frozen=True)
class Approach:
    """Put the robot's centre ``distance`` mm from ``ball``'s centre, facing it.

    ``bearing`` (rad, floor frame), when given, is where round the ball the robot must end:
    the direction from the ball to it (as :class:`Carry`'s: the same distance from one ball,
    another from the rest).
    """

    ball: int
    distance: float
    bearing: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "ball", _ball_id("ball", self.ball))
        object.__setattr__(self, "distance", _length("distance", self.distance))
        _check_bearing(self)


@dataclass(frozen=True)
class Carry:
    """With a ball in the ring, bring it to ``separation`` mm (centres) from ``target_ball``.

    Executes the learned task "move ball Mov to d from ball WRT" once Mov is held.
    ``bearing`` (rad, floor frame), when given, is where round the target the held ball
    must end: the direction from the target to it. Without it the ball goes the shortest
    way (nearly radially). With it the robot can keep one separation while changing the
    others: the same distance from one ball, another from the rest.
    """

    target_ball: int
    separation: float
    bearing: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "target_ball", _ball_id("target_ball", self.target_ball))
        object.__setattr__(self, "separation", _length("separation", self.separation))
        _check_bearing(self)


Goal = Capture | Release | Hold | Face | Approach | Carry


class GoalStatus(enum.Enum):
    """Where a goal stands: still being worked on, reached, or impossible."""

    RUNNING = "running"
    REACHED = "reached"
    FAILED = "failed"


@dataclass(frozen=True)
class Tuning:
    """Tolerances and gains of the behaviours (validated; all > 0).

    Parameters
    ----------
    face_tolerance : float
        Largest heading error (rad) that counts as facing a ball: 5 degrees.
    distance_tolerance : float
        Largest ``|D - d'|`` (mm) for a reached Approach.
    separation_tolerance : float
        Largest ``|dist(held, target) - s'|`` (mm) for a reached Carry.
    contact_margin : float
        Approach and Carry targets keep this far (mm) beyond touching / sweep reach.
    sweep_margin : float
        With an empty ring, the shield keeps the ring point more than ``capture_radius +
        sweep_margin`` mm from balls it is not after; a ball closer than ``ring_distance +
        capture_radius + sweep_margin`` to the robot's centre is within "sweep reach"
        (a turn in place could capture it).
    obstacle_clearance : float
        Balls whose centre is within ``robot_radius + ball_radius + obstacle_clearance`` mm
        of the robot's straight path are steered round.
    heading_gain : float
        Turn rate per radian of heading error (1/s).
    distance_gain : float
        Speed per mm of distance error (1/s).
    creep_speed : float
        Slowest speed (mm/s) in the last few centimetres of a capture.
    drive_cone : float
        Beyond this heading error (rad) the robot turns in place before driving.
    staging_distance : float
        How far (mm) beyond the ring a capture approach starts when it must change sides.
    backoff_speed : float
        Speed (mm/s) when moving away from a ball within sweep reach.
    speed_limit : float
        Largest driving speed (mm/s) of approaches and carries, below the robot's own
        ``max_speed`` when the robot should move slowly (a sweep the teacher can follow);
        ``inf``: no limit beyond the robot's.
    bearing_tolerance : float
        Largest error (rad) of the held ball's bearing round the target for a reached
        ``Carry`` with a bearing: 10 degrees.
    """

    face_tolerance: float = math.radians(5.0)
    distance_tolerance: float = 5.0
    separation_tolerance: float = 5.0
    contact_margin: float = 15.0
    sweep_margin: float = 15.0
    obstacle_clearance: float = 45.0
    heading_gain: float = 4.0
    distance_gain: float = 1.5
    creep_speed: float = 40.0
    drive_cone: float = math.radians(50.0)
    staging_distance: float = 220.0
    backoff_speed: float = 150.0
    speed_limit: float = math.inf
    bearing_tolerance: float = math.radians(10.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "speed_limit" and value == math.inf:
                continue
            if isinstance(value, bool) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"{f.name} must be a finite number > 0, got {value!r}")


DEFAULT_TUNING = Tuning()

# candidate directions round a ball (1 degree apart, fixed so choices do not flicker)
_GRID = np.column_stack([np.cos(np.deg2rad(np.arange(360))), np.sin(np.deg2rad(np.arange(360)))])
_GRID.flags.writeable = False


# --------------------------------------------------------------------------------------
# Public entry points
# --------------------------------------------------------------------------------------


def plan(world, goal: Goal, params: WorldParams, tuning: Tuning = DEFAULT_TUNING):
    """The goal's status and the action to take now.

    Parameters
    ----------
    world : Snapshot or WorldState
        What the robot sees: ``robot`` (3,), ``balls`` (B, 2), ``held``.
    goal : Capture, Release, Hold, Face, Approach or Carry
    params : WorldParams
    tuning : Tuning, optional

    Returns
    -------
    status : GoalStatus
    action : Action
        ``Action()`` (stop) once the goal is reached or has failed.
    """
    try:
        behaviour = _BEHAVIOURS[type(goal)]
    except KeyError:
        valid = ", ".join(t.__name__ for t in _BEHAVIOURS)
        raise TypeError(f"unknown goal {goal!r}; valid goals: {valid}") from None
    v = _View(world, params)
    status, action = behaviour(v, goal, params, tuning)
    if v.held:
        # a held ball sits ring_distance ahead: turning swings it at turn * ring_distance.
        # It moves no faster than the robot may drive (a teacher can follow it; a passive
        # ring keeps it)
        cap = min(tuning.speed_limit, params.max_speed) / params.ring_distance
        if abs(action.turn) > cap:
            action = dataclasses.replace(action, turn=math.copysign(cap, action.turn))
    return status, action


def control(world, goal: Goal, params: WorldParams, tuning: Tuning = DEFAULT_TUNING) -> Action:
    """The action that moves ``world`` towards ``goal`` (see :func:`plan`)."""
    return plan(world, goal, params, tuning)[1]


def status(world, goal: Goal, params: WorldParams, tuning: Tuning = DEFAULT_TUNING) -> GoalStatus:
    """Whether ``goal`` is running, reached or failed in ``world`` (see :func:`plan`)."""
    return plan(world, goal, params, tuning)[0]


def reached(world, goal: Goal, params: WorldParams, tuning: Tuning = DEFAULT_TUNING) -> bool:
    """True once ``goal`` (with its target clamped to the achievable) holds in ``world``."""
    return status(world, goal, params, tuning) is GoalStatus.REACHED


def achievable(world, goal: Goal, params: WorldParams, tuning: Tuning = DEFAULT_TUNING):
    """The target an Approach or Carry actually aims for (mm), clamped to the feasible.

    Returns None for goals without a distance (and for a Carry that has failed).
    """
    v = _View(world, params)
    target = _TARGETS.get(type(goal))
    return None if target is None else target(v, goal, params, tuning)


def execute(
    state: WorldState,
    goal: Goal,
    params: WorldParams,
    *,
    timeout: float = 60.0,
    tuning: Tuning = DEFAULT_TUNING,
    rng: np.random.Generator | None = None,
    on_step: Callable[[WorldState], None] | None = None,
) -> tuple[WorldState, GoalStatus]:
    """Simulate the controller on ``goal`` until it is reached, fails, or time runs out.

    Parameters
    ----------
    state : WorldState
    goal : Goal
    params : WorldParams
    timeout : float
        Simulated seconds allowed.
    tuning : Tuning, optional
    rng : numpy.random.Generator, optional
        If given (and ``params`` has camera noise), the controller sees noisy snapshots.
    on_step : callable, optional
        Called with every new state.

    Returns
    -------
    state : WorldState
        The first state in which the goal is reached or failed, or the state at the
        timeout (the robot may still be moving: ``state.speed``, ``state.turn_rate``).
    status : GoalStatus
        REACHED or FAILED, or RUNNING on timeout.
    """
    t_end = state.t + timeout
    while True:
        seen = observe(state, params, rng) if rng is not None else state
        st, action = plan(seen, goal, params, tuning)
        if st is not GoalStatus.RUNNING or state.t >= t_end - 1e-9:
            return state, st
        state = transition(state, action, params)
        if on_step is not None:
            on_step(state)


# --------------------------------------------------------------------------------------
# Shared geometry
# --------------------------------------------------------------------------------------


class _View:
    """Quantities every behaviour needs, computed once per decision."""

    __slots__ = ("balls", "bear", "dist", "h", "held", "n", "pos", "released", "ring", "u")

    def __init__(self, world, params: WorldParams) -> None:
        robot = np.asarray(world.robot, dtype=np.float64)
        self.pos = robot[:2]
        self.h = float(robot[2])
        self.u = np.array([math.cos(self.h), math.sin(self.h)])
        self.balls = np.asarray(world.balls, dtype=np.float64)
        self.n = self.balls.shape[0]
        self.held = int(world.held)
        released = getattr(world, "released", None)  # a WorldState knows; a Snapshot not
        self.released = None if released is None else int(released)
        self.ring = self.pos + params.ring_distance * self.u
        rel = self.balls - self.pos
        self.dist = np.hypot(rel[:, 0], rel[:, 1])
        self.bear = wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - self.h)

    def index(self, ball: int) -> int:
        if not 1 <= ball <= self.n:
            raise ValueError(f"ball {ball} is not in 1..{self.n}")
        return ball - 1

    def others(self, *exclude: int) -> np.ndarray:
        """(B,) bool: balls other than the given ids (0 entries are ignored) and the held."""
        mask = np.ones(self.n, dtype=bool)
        for j in (*exclude, self.held):
            if j:
                mask[j - 1] = False
        return mask


def _inside(points: np.ndarray, params: WorldParams, margin: float) -> np.ndarray:
    """(N,) bool: robot centres ``points`` (N, 2) at least ``margin`` mm inside the room."""
    lo = params.robot_radius + margin
    return (
        (points[:, 0] >= lo)
        & (points[:, 0] <= params.room_width - lo)
        & (points[:, 1] >= lo)
        & (points[:, 1] <= params.room_height - lo)
    )


def _far_corner(centre: np.ndarray, params: WorldParams, margin: float = 5.0) -> float:
    """Largest distance from ``centre`` to a robot position inside the room."""
    lo = params.robot_radius + margin
    xs = (lo, params.room_width - lo)
    ys = (lo, params.room_height - lo)
    return max(math.hypot(x - centre[0], y - centre[1]) for x in xs for y in ys)


def _sweep_reach(params: WorldParams, tuning: Tuning) -> float:
    """Balls with centres closer than this to the robot's centre could be captured by a turn.

    Turning in place sweeps the ring point round a circle of radius ``ring_distance``; a
    ball within ``capture_radius`` of that circle can be caught (plus ``sweep_margin``).
    """
    return params.ring_distance + params.capture_radius + tuning.sweep_margin


def _segment_blocked(start, end, points, mask, clearance) -> np.ndarray:
    """(N,) bool: ``points`` (N, 2) with ``mask`` within ``clearance`` of start -> end."""
    seg = end - start
    length = math.hypot(seg[0], seg[1])
    if length < 1e-9:
        return np.zeros(len(points), dtype=bool)
    u = seg / length
    rel = points - start
    t = rel @ u
    perp = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
    return mask & (t > 0.0) & (t < length) & (perp < clearance)


def _detour(v: _View, point: np.ndarray, avoid: np.ndarray, params, tuning) -> np.ndarray:
    """``point``, or a waypoint beside the first ball in ``avoid`` lying across the path."""
    clear = params.ring_distance + tuning.obstacle_clearance
    blocked = _segment_blocked(v.pos, point, v.balls, avoid, clear)
    if not blocked.any():
        return point
    seg = point - v.pos
    t = np.where(blocked, (v.balls - v.pos) @ seg, np.inf)
    k = int(np.argmin(t))
    n = np.array([-seg[1], seg[0]]) / math.hypot(seg[0], seg[1])
    side = -1.0 if (v.balls[k] - v.pos) @ n > 0 else 1.0  # pass on the far side of it
    for s in (side, -side):
        waypoint = v.balls[k] + s * (clear + 10.0) * n
        if _inside(waypoint[None], params, 5.0)[0]:
            return waypoint
    return point


# --------------------------------------------------------------------------------------
# Motion primitives: an action and the rotation (rad, signed) it means to make
# --------------------------------------------------------------------------------------


class _Move(NamedTuple):
    action: Action
    sweep: float  # heading change the primitive is nulling: the ring's intended sweep


def _turn(err: float, params: WorldParams, tuning: Tuning) -> float:
    """Turn rate for heading error ``err``: proportional, capped so it can stop in time."""
    mag = min(tuning.heading_gain * abs(err), params.max_turn_rate)
    if params.max_turn_accel is not None:
        mag = min(mag, math.sqrt(params.max_turn_accel * abs(err)))  # stop at half the decel
    return math.copysign(mag, err)


def _speed(err: float, params: WorldParams, tuning: Tuning) -> float:
    """Signed speed for distance error ``err`` (mm): proportional, capped to stop in time."""
    mag = min(tuning.distance_gain * abs(err), params.max_speed, tuning.speed_limit)
    if params.max_accel is not None:
        mag = min(mag, math.sqrt(params.max_accel * abs(err)))
    return math.copysign(mag, err)


def _turn_by(err: float, params, tuning) -> _Move:
    """Turn in place by ``err`` radians."""
    return _Move(Action(0.0, _turn(err, params, tuning)), err)


def _drive_to(v: _View, point: np.ndarray, params, tuning) -> _Move:
    """Drive to ``point``, turning in place first if it is far off the heading.

    Forwards; with a ball in the ring, backwards when arriving nose-first would push the
    held ball into a wall, or when both ways work and reversing needs less turning.
    """
    d = point - v.pos
    toward = math.atan2(d[1], d[0])
    sign = 1.0
    if v.held:
        L, r = params.ring_distance, params.ball_radius
        W, H = params.room_width, params.room_height
        u = np.array([math.cos(toward), math.sin(toward)])
        fwd, rev = point + L * u, point - L * u  # where the held ball would end up
        fwd_ok = r <= fwd[0] <= W - r and r <= fwd[1] <= H - r
        rev_ok = r <= rev[0] <= W - r and r <= rev[1] <= H - r
        facing = abs(wrap_angle(toward - v.h)) <= math.pi / 2
        if (rev_ok and not fwd_ok) or (rev_ok and fwd_ok and not facing):
            toward, sign = toward + math.pi, -1.0
    err = wrap_angle(toward - v.h)
    if abs(err) > tuning.drive_cone:
        return _turn_by(err, params, tuning)
    speed = sign * _speed(math.hypot(d[0], d[1]), params, tuning) * math.cos(err)
    return _Move(Action(speed, _turn(err, params, tuning)), err)


# --------------------------------------------------------------------------------------
# The shield: an empty ring must not catch a ball it is not after
# --------------------------------------------------------------------------------------

_HORIZON = np.linspace(0.0, 0.4, 9)  # s: how far ahead the ring's path is checked


def _hazard(v: _View, move: _Move, avoid: np.ndarray, params, tuning) -> int:
    """Index of the ball in ``avoid`` that ``move`` would bring the empty ring onto, or -1.

    Two checks, "onto" meaning within ``danger = capture_radius + sweep_margin`` and
    getting closer:

    - the sweep: turning by ``move.sweep`` swings the ring point round the robot's centre;
      a ball within sweep reach whose bearing lies in that swing (widened by the angle at
      which the ring is within ``danger`` of it) is hit;
    - the path: the ring point over the next 0.4 s under the action (unicycle, the turn
      stopping once ``move.sweep`` is done, no acceleration limits).
    """
    L = params.ring_distance
    danger = params.capture_radius + tuning.sweep_margin
    # only balls the ring can get near within the horizon matter
    avoid = avoid & (v.dist < L + danger + abs(move.action.speed) * _HORIZON[-1])
    if v.held or not avoid.any():
        return -1
    idx = np.flatnonzero(avoid)
    rho, phi, balls = v.dist[idx], v.bear[idx], v.balls[idx]
    hit = np.zeros(idx.size, dtype=bool)
    sweep = move.sweep
    if abs(sweep) > 1e-3:
        # ring within danger of a ball at (rho, phi) when |angle - phi| < half:
        # L^2 + rho^2 - 2 L rho cos(half) = danger^2
        c = (L * L + rho * rho - danger * danger) / (2.0 * L * np.maximum(rho, 1e-9))
        half = np.arccos(np.clip(c, -1.0, 1.0))
        ahead = wrap_angle(math.copysign(1.0, sweep) * phi)  # angle to it, turning that way
        # (a ball dead ahead of the ring, as just released, is left by either turn)
        hit |= (c < 1.0) & (ahead > 0.02) & (ahead - half < abs(sweep))
    a = move.action
    t = _HORIZON
    dh = np.clip(a.turn * t, -abs(sweep), abs(sweep))
    mid = v.h + 0.5 * dh
    rx = v.pos[0] + a.speed * t * np.cos(mid) + L * np.cos(v.h + dh)
    ry = v.pos[1] + a.speed * t * np.sin(mid) + L * np.sin(v.h + dh)
    d = np.hypot(rx[:, None] - balls[:, 0], ry[:, None] - balls[:, 1])  # (T, K)
    closest = d.min(axis=0)
    hit |= (closest < danger) & (closest < d[0] - 0.5)
    if not hit.any():
        return -1
    return int(idx[np.argmin(np.where(hit, rho, np.inf))])


_ESCAPE_TURNS = np.deg2rad(np.ravel([[a, -a] for a in range(15, 181, 15)]))


def _escape(v: _View, k: int, avoid: np.ndarray, params, tuning) -> Action:
    """A safe way to get the robot away from ball index ``k`` (Action() if there is none).

    Straight away from it (reverse if it is ahead, forwards if it is beside or behind),
    else turn in place towards the nearest heading (15-degree steps) from which that
    straight move has room. "Room" is at least 10 of 20 mm of travel (walls let the robot
    slide along them) without touching another ball; failing both, touching (pushing)
    other balls is allowed. Every candidate must pass :func:`_hazard`.
    """
    busy = v.others(k + 1)
    step = 20.0
    lo = params.robot_radius
    hi = (params.room_width - lo, params.room_height - lo)

    def room(heading: float, sign: float, push: bool) -> bool:
        spot = v.pos + sign * step * np.array([math.cos(heading), math.sin(heading)])
        spot = np.clip(spot, lo, hi)
        if math.hypot(*(spot - v.pos)) < 0.5 * step:
            return False
        return push or not (
            busy & (np.hypot(*(v.balls - spot).T) < params.ring_distance + 2.0)
        ).any()

    def away(bearing: float) -> float:  # -1: reverse, +1: forwards
        return -1.0 if math.cos(bearing) > 0.5 else 1.0

    for push in (False, True):
        sign = away(v.bear[k])
        move = _Move(Action(sign * tuning.backoff_speed, 0.0), 0.0)
        if room(v.h, sign, push) and _hazard(v, move, avoid, params, tuning) < 0:
            return move.action
        for delta in _ESCAPE_TURNS:
            if room(v.h + delta, away(v.bear[k] - delta), push):
                move = _turn_by(float(delta), params, tuning)
                if _hazard(v, move, avoid, params, tuning) < 0:
                    return move.action
    return STOP


def _shield(v: _View, move: _Move, avoid: np.ndarray, params, tuning) -> Action:
    """``move.action``, or an escape if it would bring the empty ring onto a ball in ``avoid``."""
    k = _hazard(v, move, avoid, params, tuning)
    return move.action if k < 0 else _escape(v, k, avoid, params, tuning)


# --------------------------------------------------------------------------------------
# Behaviours: each returns (GoalStatus, Action)
# --------------------------------------------------------------------------------------


def _let_go(v: _View, params, tuning) -> Action:
    """Put the held ball down and back away from it at once.

    A camera cannot tell a released ball from a held one while it still lies in the ring
    (``camera.md``: ``held`` is where the ball is), and a passive ring lets go only when the
    robot backs off; so releasing is backing off, with the ``release`` flag for a ring that
    can let go itself (the simulator's)."""
    a = _escape(v, v.held - 1, v.others(), params, tuning)
    return Action(a.speed, a.turn, release=True)


def _release(v: _View, goal: Release, params, tuning):
    if v.held:
        return GoalStatus.RUNNING, _let_go(v, params, tuning)
    gap = np.hypot(*(v.balls - v.ring).T)
    near = gap < params.capture_radius + tuning.sweep_margin + tuning.contact_margin
    if near.any():  # back off until the ring is clear
        k = int(np.argmin(gap))
        return GoalStatus.RUNNING, _escape(v, k, v.others(), params, tuning)
    return GoalStatus.REACHED, STOP


def _capture_corridor_ok(v, j, U, length, params, tuning, margin) -> np.ndarray:
    """(K,) bool: capturing ball ``j`` (index) from directions ``U`` (K, 2) is feasible.

    The robot's capture pose ``ball + ring_distance * u`` must lie inside the room, and
    no other ball may lie in the corridor from beside the ball out to ``length`` along
    ``u`` (the robot would push it).
    """
    L = params.ring_distance
    ball = v.balls[j]
    ok = _inside(ball + L * U, params, margin)
    others = v.others(j + 1)
    if others.any():
        rel = v.balls[others] - ball  # (M, 2)
        t = rel @ U.T  # (M, K)
        perp = np.abs(rel[:, :1] * U[:, 1] - rel[:, 1:] * U[:, 0])
        width = L + tuning.sweep_margin  # the robot's body would touch it
        ok &= ~((t > -2 * params.ball_radius) & (t < length) & (perp < width)).any(axis=0)
    return ok


def _capture(v: _View, goal: Capture, params, tuning):
    j = v.index(goal.ball)
    if v.held == goal.ball:
        return GoalStatus.REACHED, STOP
    if v.held:  # the ring holds a different ball: put it down first
        return GoalStatus.RUNNING, _let_go(v, params, tuning)
    # the target cannot be recaptured before it has left the ring (a WorldState knows; in
    # a Snapshot, a ball deep in an empty ring must have been just released)
    if v.released is None:
        stuck = math.hypot(*(v.balls[j] - v.ring)) < 0.5 * params.capture_radius
    else:
        stuck = v.released == goal.ball
    if stuck:
        return GoalStatus.RUNNING, _escape(v, j, v.others(), params, tuning)
    move = _capture_move(v, j, params, tuning)
    return GoalStatus.RUNNING, _shield(v, move, v.others(goal.ball), params, tuning)


def _capture_move(v: _View, j: int, params, tuning) -> _Move:
    L, cr = params.ring_distance, params.capture_radius
    D = max(v.dist[j], 1e-9)
    err = float(v.bear[j])
    close = D < L + cr + 60.0
    u_cur = (v.pos - v.balls[j]) / D
    reach = min(D, L + tuning.staging_distance)
    direct = _capture_corridor_ok(v, j, u_cur[None], reach, params, tuning, 0.0)[0]
    if not direct and close:  # committed: only a wall can rule out this side
        direct = _inside((v.balls[j] + L * u_cur)[None], params, 0.0)[0]
    if not direct:
        # change sides: the nearest staging point from which the corridor is clear
        # (on the ray from the ball, pulled in where a wall is nearer than staging_distance)
        lo = params.robot_radius + 5.0
        hi = np.array([params.room_width - lo, params.room_height - lo])
        with np.errstate(divide="ignore", invalid="ignore"):
            wall = np.where(_GRID > 0, (hi - v.balls[j]) / _GRID,
                            np.where(_GRID < 0, (lo - v.balls[j]) / _GRID, np.inf))  # fmt: skip
        reach = np.minimum(wall.min(axis=1), L + tuning.staging_distance)
        ok = _capture_corridor_ok(v, j, _GRID, L + tuning.staging_distance, params, tuning, 3.0)
        ok &= reach >= L + cr + 40.0
        if ok.any():
            staging = v.balls[j] + reach[:, None] * _GRID
            cost = np.where(ok, np.hypot(*(staging - v.pos).T), np.inf)
            point = _detour(v, staging[int(np.argmin(cost))], v.others(), params, tuning)
            return _drive_to(v, point, params, tuning)

    # final approach: aim the ring at the ball's centre (lateral error < cr / 2), creep in
    aim = math.asin(min(1.0, 0.5 * cr / D))
    if abs(err) > (aim if close else tuning.drive_cone):
        return _turn_by(err, params, tuning)
    if not close:
        point = _detour(v, v.balls[j], v.others(j + 1), params, tuning)
        if point is not v.balls[j]:
            return _drive_to(v, point, params, tuning)
    speed = max(tuning.creep_speed, _speed(D - L, params, tuning)) * math.cos(err)
    return _Move(Action(speed, _turn(err, params, tuning)), err)


def _hold(v: _View, goal: Hold, params, tuning):
    if goal.ball == 0:
        return _release(v, Release(), params, tuning)
    return _capture(v, Capture(goal.ball), params, tuning)


def _face(v: _View, goal: Face, params, tuning):
    j = v.index(goal.ball)
    if v.held == goal.ball:
        return GoalStatus.REACHED, STOP
    err = float(v.bear[j])
    if abs(err) < tuning.face_tolerance:
        return GoalStatus.REACHED, STOP
    return GoalStatus.RUNNING, _shield(v, _turn_by(err, params, tuning), v.others(), params,
                                       tuning)  # fmt: skip


def _approach_target(v: _View, ball: int, distance: float, params, tuning) -> float:
    j = v.index(ball)
    if v.held == ball:
        return params.ring_distance
    L, r, m = params.ring_distance, params.ball_radius, tuning.contact_margin
    lowest = L + 2 * r + m if v.held else _sweep_reach(params, tuning) + m
    return float(np.clip(distance, lowest, max(lowest, _far_corner(v.balls[j], params) - 1.0)))


def _carry_target(v: _View, target: int, separation: float, params, tuning) -> float:
    j = v.index(target)
    lowest = 2 * params.ball_radius + tuning.contact_margin
    highest = _far_corner(v.balls[j], params) - params.ring_distance - 1.0
    return float(np.clip(separation, lowest, max(lowest, highest)))


def _approach(v: _View, goal: Approach, params, tuning):
    j = v.index(goal.ball)
    if v.held == goal.ball:  # its distance is the ring's, whatever the goal asked
        return GoalStatus.REACHED, STOP
    d = _approach_target(v, goal.ball, goal.distance, params, tuning)
    err = v.dist[j] - d
    facing = abs(v.bear[j]) < tuning.face_tolerance
    if goal.bearing is None:
        if abs(err) < tuning.distance_tolerance and facing:
            return GoalStatus.REACHED, STOP
        move = _stand_off(v, j, d, err, params, tuning)
        return GoalStatus.RUNNING, _shield(v, move, v.others(), params, tuning)
    spot = _bearing_spot(v, j, d, goal.bearing, params, tuning)
    if spot is None:
        return GoalStatus.FAILED, STOP
    rel, there = v.pos - v.balls[j], spot - v.balls[j]
    off = abs(float(wrap_angle(math.atan2(rel[1], rel[0]) - math.atan2(there[1], there[0]))))
    if off < tuning.bearing_tolerance and abs(err) < tuning.distance_tolerance and facing:
        return GoalStatus.REACHED, STOP
    if math.hypot(*(spot - v.pos)) < 30.0:
        move = _stand_off(v, j, d, err, params, tuning)   # at the spot: finish radially
    elif not v.held and _round_self_clear(v, j, d, _bearing_of(spot, v.balls[j]), params,
                                          tuning):
        # the way round on the circle is clear: the robot keeps its distance all the way
        move = _round_self_move(v.pos, v.h, v.balls[j], d, _bearing_of(spot, v.balls[j]),
                                params, tuning)
    else:
        move = _drive_to(v, _detour(v, spot, v.others(), params, tuning), params, tuning)
    return GoalStatus.RUNNING, _shield(v, move, v.others(), params, tuning)


def _carry(v: _View, goal: Carry, params, tuning):
    j = v.index(goal.target_ball)
    if v.held in (0, goal.target_ball):
        return GoalStatus.FAILED, STOP
    s = _carry_target(v, goal.target_ball, goal.separation, params, tuning)
    rel = v.balls[v.held - 1] - v.balls[j]
    err = math.hypot(*rel) - s
    if goal.bearing is None:
        if abs(err) < tuning.separation_tolerance:
            return GoalStatus.REACHED, STOP
        move = _stand_off(v, j, s + params.ring_distance, err, params, tuning)
        return GoalStatus.RUNNING, move.action  # the ring is full: nothing to shield
    # the achievable bearing: the free spot nearest the asked one, within the tolerance
    spot = _bearing_spot(v, j, s + params.ring_distance, goal.bearing, params, tuning)
    if spot is None:
        return GoalStatus.FAILED, STOP
    there = spot - v.balls[j]
    off = abs(float(wrap_angle(math.atan2(rel[1], rel[0]) - math.atan2(there[1], there[0]))))
    if off < tuning.bearing_tolerance and abs(err) < tuning.separation_tolerance:
        return GoalStatus.REACHED, STOP
    way = math.atan2(there[1], there[0])
    if _round_clear(v, j, s, way, params):
        # the way round on the circle is clear: the ball keeps its separation all the way
        return GoalStatus.RUNNING, _round_move(v.pos, v.h, v.balls[j], s, way, params, tuning)
    if math.hypot(*(spot - v.pos)) < 30.0:
        # at the spot: face the target (the ball swings onto the bearing), finish radially
        move = _stand_off(v, j, s + params.ring_distance, err, params, tuning)
        return GoalStatus.RUNNING, move.action
    point = _detour(v, spot, v.others(), params, tuning)  # the target too: go round it
    return GoalStatus.RUNNING, _drive_to(v, point, params, tuning).action


# --------------------------------------------------------------------------------------
# Going round: the held ball kept on its circle
# --------------------------------------------------------------------------------------

#: a held ball goes round on its circle only when it is this close to the circle already
_ROUND_START_MM = 30.0


def _arc(centre: np.ndarray, rel: np.ndarray, radius: float, way: float) -> np.ndarray:
    """(N, 2) points every 3° or less on the circle of ``radius`` round ``centre``, from
    the bearing of ``rel`` (a point's offset from ``centre``) to the bearing ``way``."""
    phi = math.atan2(rel[1], rel[0])
    arc = float(wrap_angle(way - phi))
    n = max(2, int(math.ceil(abs(arc) / math.radians(3.0))) + 1)
    a = phi + np.linspace(0.0, arc, n)
    return centre + radius * np.column_stack([np.cos(a), np.sin(a)])


def _round_clear(v: _View, j: int, s: float, way: float, params) -> bool:
    """Whether the held ball can be taken round ball ``j`` on its circle of radius ``s`` to
    the bearing ``way``: it is on the circle now (within 30 mm); the robot, trailing the ball
    on the inside (its centre ``sqrt(s^2 - L^2)`` from the target, ``L`` the ring distance),
    stays clear of the target; and every other ball and wall is far enough from the ball's
    arc that the robot, never more than ``L`` from the ball, cannot touch it."""
    L = params.ring_distance
    rel = v.ring - v.balls[j]
    if abs(math.hypot(*rel) - s) > _ROUND_START_MM or s * s < (L + 5.0) ** 2 + L * L:
        return False
    points = _arc(v.balls[j], rel, s, way)
    lo = L + params.robot_radius + 2.0
    if not ((points >= lo) & (points <= (params.room_width - lo,
                                         params.room_height - lo))).all():
        return False
    for k in np.flatnonzero(v.others(j + 1)):
        if np.hypot(*(points - v.balls[k]).T).min() < 2 * L + 5.0:
            return False
    return True


def _tangent(point, centre) -> tuple[float, float]:
    """The unit vector along the circle round ``centre`` through ``point`` (anticlockwise)."""
    phi = math.atan2(point[1] - centre[1], point[0] - centre[0])
    return -math.sin(phi), math.cos(phi)


def _round_velocity(point, centre, s: float, way: float, params, tuning
                    ) -> tuple[float, float, float]:
    """``(vx, vy, |v|)``: the velocity wanted for ``point`` going round ``centre`` on the
    circle of radius ``s`` toward the bearing ``way``: along the circle, slowing to stop at
    ``way``, plus a radial correction, capped at the top speed."""
    px, py = point[0] - centre[0], point[1] - centre[1]
    r = math.hypot(px, py)
    phi = math.atan2(py, px)
    along = _speed(float(wrap_angle(way - phi)) * s, params, tuning)
    out = _speed(s - r, params, tuning)
    er, et = (math.cos(phi), math.sin(phi)), (-math.sin(phi), math.cos(phi))
    vx, vy = along * et[0] + out * er[0], along * et[1] + out * er[1]
    top = min(params.max_speed, tuning.speed_limit)
    norm = math.hypot(vx, vy)
    if norm > top:
        vx, vy, norm = vx * top / norm, vy * top / norm, top
    return vx, vy, norm


def _round_move(pos, h: float, centre, s: float, way: float, params, tuning) -> Action:
    """Take the ring point (the held ball) round ``centre`` on the circle of radius ``s``
    toward the bearing ``way``: the point's velocity is chosen (along the circle, slowing to
    stop at ``way``, plus a radial correction) and the wheels follow from it. A point ahead
    of the axle can be moved in any direction: speed ``v`` carries it along the heading,
    turning ``w`` sideways at ``w L``; the robot trails it, its heading turning toward the
    way the ball goes."""
    L = params.ring_distance
    c, si = math.cos(h), math.sin(h)
    vx, vy, _ = _round_velocity((pos[0] + L * c, pos[1] + L * si), centre, s, way, params,
                                tuning)
    speed, turn = vx * c + vy * si, (-vx * si + vy * c) / L
    if abs(turn) > params.max_turn_rate:
        speed, turn = speed * params.max_turn_rate / abs(turn), \
            math.copysign(params.max_turn_rate, turn)
    return Action(speed, turn)


def _bearing_of(point: np.ndarray, centre: np.ndarray) -> float:
    return math.atan2(point[1] - centre[1], point[0] - centre[0])


#: the robot itself turns in place onto the way round until this close to it (rad): driving
#: further off it would take it off the circle
_ROUND_SELF_CONE = math.radians(8.0)


def _round_self_clear(v: _View, j: int, d: float, way: float, params, tuning) -> bool:
    """Whether the robot itself (an empty ring) can go round ball ``j`` on its circle of
    radius ``d`` to the bearing ``way``: it is on the circle now (within 30 mm), and every
    point of the arc is inside the room and out of sweep reach of every other ball."""
    rel = v.pos - v.balls[j]
    reach = _sweep_reach(params, tuning) + 5.0
    if abs(math.hypot(*rel) - d) > _ROUND_START_MM or d < reach:
        return False
    points = _arc(v.balls[j], rel, d, way)
    if not _inside(points, params, 5.0).all():
        return False
    for k in np.flatnonzero(v.others(j + 1)):
        if np.hypot(*(points - v.balls[k]).T).min() < reach:
            return False
    return True


def _round_self_move(pos, h: float, centre, d: float, way: float, params, tuning) -> _Move:
    """Take the robot's centre round ``centre`` on the circle of radius ``d`` toward the
    bearing ``way``: the velocity wanted along the circle (slowing to stop at ``way``) plus a
    radial correction; the robot turns onto it (in place when it is far off the heading,
    which keeps the distance) and drives, turning with the circle as it goes."""
    vx, vy, norm = _round_velocity(pos, centre, d, way, params, tuning)
    et = _tangent(pos, centre)
    if norm < 1e-6:
        return _Move(STOP, 0.0)
    err = float(wrap_angle(math.atan2(vy, vx) - h))
    if abs(err) > _ROUND_SELF_CONE:
        return _turn_by(err, params, tuning)
    speed = norm * math.cos(err)
    # the circle turns under the robot: its heading follows at (tangential speed) / d
    tangential = speed * (math.cos(h) * et[0] + math.sin(h) * et[1])
    turn = _turn(err, params, tuning) + tangential / d
    turn = max(-params.max_turn_rate, min(params.max_turn_rate, turn))
    return _Move(Action(speed, turn), err)


def round_path(world, goal: Carry | Approach, params: WorldParams,
               tuning: Tuning = DEFAULT_TUNING, dt: float = 0.1,
               duration: float = 6.0) -> np.ndarray | None:
    """The robot's poses (N, 3) every ``dt`` s while the controller goes round on a circle
    for ``goal``, as a unicycle without acceleration limits, until the goal is reached or
    ``duration`` has passed: a Carry with a bearing takes the held ball round its target;
    an Approach with a bearing and an empty ring takes the robot itself round the ball,
    then turns in place to face it. None when the controller would not go round on the
    circle from ``world`` (it drives to the spot instead, or the goal is reached or fails).
    What a forecast of the way round needs."""
    if not isinstance(goal, Carry | Approach) or goal.bearing is None:
        raise ValueError(f"round_path needs a Carry or Approach with a bearing, got {goal!r}")
    v = _View(world, params)
    L = params.ring_distance
    if isinstance(goal, Carry):
        j = v.index(goal.target_ball)
        if v.held in (0, goal.target_ball):
            return None
        s = _carry_target(v, goal.target_ball, goal.separation, params, tuning)
        spot = _bearing_spot(v, j, s + L, goal.bearing, params, tuning)
    else:
        j = v.index(goal.ball)
        if v.held:
            return None
        s = _approach_target(v, goal.ball, goal.distance, params, tuning)
        spot = _bearing_spot(v, j, s, goal.bearing, params, tuning)
    if spot is None:
        return None
    way = _bearing_of(spot, v.balls[j])
    centre = v.balls[j]
    if isinstance(goal, Carry):
        if not _round_clear(v, j, s, way, params):
            return None
    elif math.hypot(*(spot - v.pos)) < 30.0 \
            or not _round_self_clear(v, j, s, way, params, tuning):
        return None
    x, y, h = float(v.pos[0]), float(v.pos[1]), v.h
    out = []
    for _ in range(int(round(duration / dt))):
        if isinstance(goal, Carry):
            px, py = x + L * math.cos(h) - centre[0], y + L * math.sin(h) - centre[1]
            off = abs(float(wrap_angle(math.atan2(py, px) - way)))
            if off < tuning.bearing_tolerance and abs(math.hypot(px, py) - s) \
                    < tuning.separation_tolerance:
                break
            # (the ball's speed is capped, so plan()'s cap on turning with a ball never bites)
            a = _round_move((x, y), h, centre, s, way, params, tuning)
        else:
            if math.hypot(spot[0] - x, spot[1] - y) < 30.0:
                # at the spot: the controller turns to face the ball (_stand_off), in place
                face = math.atan2(centre[1] - y, centre[0] - x)
                err = float(wrap_angle(face - h))
                if abs(err) < tuning.face_tolerance:
                    break
                a = _turn_by(err, params, tuning).action
            else:
                a = _round_self_move((x, y), h, centre, s, way, params, tuning).action
        mid = h + 0.5 * a.turn * dt
        x, y, h = x + a.speed * math.cos(mid) * dt, y + a.speed * math.sin(mid) * dt, \
            h + a.turn * dt
        out.append((x, y, h))
    return np.array(out, dtype=np.float64).reshape(-1, 3) if out else None


def bearing_spot(world, goal: Carry | Approach, params: WorldParams,
                 tuning: Tuning = DEFAULT_TUNING) -> np.ndarray | None:
    """Where the robot will stand at the end of ``goal`` (a Carry or Approach with a
    bearing) from ``world``: (2,) mm, or None when no free spot lies within the bearing
    tolerance (the goal would fail)."""
    if not isinstance(goal, Carry | Approach) or goal.bearing is None:
        raise ValueError(f"bearing_spot needs a Carry or Approach with a bearing, got {goal!r}")
    v = _View(world, params)
    if isinstance(goal, Approach):
        j = v.index(goal.ball)
        d = _approach_target(v, goal.ball, goal.distance, params, tuning)
    else:
        j = v.index(goal.target_ball)
        d = _carry_target(v, goal.target_ball, goal.separation, params, tuning) \
            + params.ring_distance
    return _bearing_spot(v, j, d, goal.bearing, params, tuning)


def _bearing_spot(v: _View, j: int, d: float, bearing: float, params, tuning):
    """Where the robot stands, ``d`` mm from ball ``j`` and facing it, at ``bearing`` round
    it (its held ball, if any, between them): the free spot on that circle nearest the
    bearing, within ``bearing_tolerance``; None if there is none."""
    angles = np.deg2rad(np.arange(360))
    near = np.abs(wrap_angle(angles - bearing)) < tuning.bearing_tolerance
    U = _GRID[near]
    points = v.balls[j] + d * U
    L, r = params.ring_distance, params.ball_radius
    ok = _inside(points, params, 2.0)
    ring = points - L * U
    if v.held:
        ok &= np.all((ring >= r) & (ring <= (params.room_width - r, params.room_height - r)),
                     axis=1)
    for k in np.flatnonzero(v.others(j + 1)):
        if v.held:
            ok &= np.hypot(*(points - v.balls[k]).T) >= L + 5.0
            ok &= np.hypot(*(ring - v.balls[k]).T) >= 2 * r + 5.0
        else:   # an empty ring standing there must not be able to sweep a ball in
            ok &= np.hypot(*(points - v.balls[k]).T) >= _sweep_reach(params, tuning) + 5.0
    if not ok.any():
        return None
    miss = np.abs(wrap_angle(angles[near] - bearing))
    return points[int(np.argmin(np.where(ok, miss, np.inf)))]


def _stand_off(v: _View, j: int, d: float, err: float, params, tuning) -> _Move:
    """Bring the robot to ``d`` mm from ball ``j``, facing it; ``err`` is the error to null.

    Radially (face the ball, then drive forwards or backwards along the line) when nearly
    there, or when already roughly facing the ball with the spot on that line free and the
    way to it clear; otherwise drive to the nearest free spot on the circle of radius ``d``
    round the ball, and finish radially.
    """
    ball, L, r = v.balls[j], params.ring_distance, params.ball_radius
    D = max(v.dist[j], 1e-9)
    others = v.others(j + 1)

    # a free spot: with a ball in the ring, neither the robot nor the held ball (between
    # the robot and the target) touches another ball; with an empty ring, no other ball is
    # within sweep reach, so the robot can turn there without capturing one
    keep = L + 5.0 if v.held else _sweep_reach(params, tuning) + 5.0

    def free(points: np.ndarray, U: np.ndarray) -> np.ndarray:
        ok = _inside(points, params, 2.0)
        for k in np.flatnonzero(others):
            ok &= np.hypot(*(points - v.balls[k]).T) >= keep
            if v.held:
                ok &= np.hypot(*(points - L * U - v.balls[k]).T) >= 2 * r + 5.0
        return ok

    u_cur = (v.pos - ball) / D
    spot = ball + d * u_cur
    radial = abs(D - d) < 40.0 or (
        abs(v.bear[j]) < tuning.drive_cone
        and free(spot[None], u_cur[None])[0]
        and not _segment_blocked(v.pos, spot, v.balls, others,
                                 L + tuning.obstacle_clearance).any()  # fmt: skip
    )
    if radial:
        e_h = float(v.bear[j])
        if abs(e_h) > math.radians(30.0):
            return _turn_by(e_h, params, tuning)
        speed = _speed(err, params, tuning) * math.cos(e_h)
        return _Move(Action(speed, _turn(e_h, params, tuning)), e_h)
    # the nearest free spot on the circle (clipped into the room: where the circle barely
    # meets it, d near a far corner, the clipped spots nearly on it are the candidates);
    # failing that, the spot that misses d least
    lo = params.robot_radius + 2.0
    points = np.clip(ball + d * _GRID, lo, (params.room_width - lo, params.room_height - lo))
    miss = np.abs(np.hypot(*(points - ball).T) - d) + np.where(free(points, _GRID), 0, 1e6)
    good = miss < 0.5 * tuning.distance_tolerance
    if good.any():
        k = int(np.argmin(np.where(good, np.hypot(*(points - v.pos).T), np.inf)))
    else:
        k = int(np.argmin(miss))
    point = _detour(v, points[k], v.others(), params, tuning)
    return _drive_to(v, point, params, tuning)


_TARGETS = {
    Approach: lambda v, g, p, t: _approach_target(v, g.ball, g.distance, p, t),
    Carry: lambda v, g, p, t: (
        None if v.held in (0, g.target_ball)
        else _carry_target(v, g.target_ball, g.separation, p, t)
    ),
}  # fmt: skip

_BEHAVIOURS = {
    Capture: _capture,
    Release: _release,
    Hold: _hold,
    Face: _face,
    Approach: _approach,
    Carry: _carry,
}
