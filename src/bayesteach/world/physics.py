"""The ball room: a disc robot with a capture ring, balls, walls (paper VI.A).

The simulation is written once, as pure functions over immutable values:

- :func:`initial` draws (or validates) a starting layout,
- :func:`transition` advances the world by one time step ``params.dt`` under an
  :class:`Action`,
- :func:`observe` is the overhead camera: it returns the shared
  :class:`~bayesteach.snapshot.Snapshot`, with optional Gaussian noise.

:class:`bayesteach.world.env.BallRoomEnv` is a thin ``gymnasium.Env`` over these; the
controller (:mod:`bayesteach.world.controller`) and the teachers call them directly.

Units are millimetres, seconds and radians; headings are measured from +x,
counter-clockwise, and kept in (-pi, pi]. The room is ``[0, room_width] x [0, room_height]``.

Model
-----
*Robot.* A disc of radius ``robot_radius`` driven as a unicycle: wheel speed ``v`` (mm/s,
negative is reverse) and turn rate ``w`` (rad/s), both clipped to their limits and, when
``max_accel`` / ``max_turn_accel`` are set, slewed towards the command at that
acceleration. The pose is integrated with the mid-point heading over ``dt``.

*Ring.* The acrylic ring sits in front of the robot: its centre, the *ring point*, is at
``ring_distance = robot_radius + ball_radius`` ahead of the robot's centre, so a ball held
there just touches the robot. A free ball whose centre comes within ``capture_radius`` of
the ring point is captured (if nothing is held and it is not the ball just released); from
then on its centre *is* the ring point. A release leaves the ball where it is (at the ring
point) and marks it ``released``: it cannot be captured again until its centre has been
farther than ``capture_radius`` from the ring point.

*Contacts.* Free balls are pushed, never pushing: a free ball the robot's body or the held
ball would overlap is projected out of it (radially), balls pushed into other balls push
those in turn, and balls are clipped to the walls. If that cannot be resolved exactly
(a ball jammed between the robot and a wall or a cluster), the robot's motion for the step
is cut to 1/2, then 1/4, and finally cancelled: the robot stalls, at most a quarter step
short of the jam, and its wheel speeds are set to what it actually achieved. Hence every
reachable state satisfies, to 1e-7 mm: the robot disc and every ball inside the room, no
two discs overlapping, the held ball at the ring point.

*Walls.* The robot is clipped to the room; while it holds a ball, the held ball must stay
inside too, so a held ball swung into a wall pushes the robot away from that wall (the only
way the robot moves by more than ``max_speed * dt`` in one step).

Speed
-----
BENCHMARKS.md ("Simulator"); ``tests/world/test_physics.py::test_throughput`` logs the steps
per second driving or carrying in the 3 m room and in a 0.6 m room where balls are pushed
and jammed almost every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np

from bayesteach.geometry import bearings, distances, wrap_angle
from bayesteach.snapshot import Snapshot, pose_and_balls

__all__ = [
    "STOP",
    "Action",
    "WorldParams",
    "WorldState",
    "at_time",
    "bearings",
    "distances",
    "initial",
    "observe",
    "ring_point",
    "transition",
    "wrap_angle",
]

_TWO_PI = 2.0 * math.pi
_TOL = 1e-7  # mm: largest overlap a resolved contact may leave (float rounding is ~1e-12)
_TRIGGER = 1e-9  # mm: closer than contact distance minus this starts contact resolution
_FRACTIONS = (1.0, 0.5, 0.25)  # tried in turn when contacts cannot be resolved


# --------------------------------------------------------------------------------------
# Parameters, state, action
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class WorldParams:
    """Physical parameters of the ball room, validated on construction.

    Parameters
    ----------
    room_width, room_height : float
        Size of the room in mm (x and y extent).
    n_balls : int
        Number of balls B (>= 2).
    robot_radius : float
        Radius of the robot's disc in mm (the paper's robot is five inches across).
    ball_radius : float
        Radius of a ball in mm.
    max_speed : float
        Largest wheel speed in mm/s, forwards or in reverse.
    max_turn_rate : float
        Largest turn rate in rad/s.
    max_accel : float or None
        Largest change of wheel speed in mm/s^2; None for instantaneous.
    max_turn_accel : float or None
        Largest change of turn rate in rad/s^2; None for instantaneous.
    capture_radius : float
        A free ball whose centre comes within this many mm of the ring point is captured.
    dt : float
        Time step in s.
    camera_noise_mm : float
        Standard deviation of the camera's position noise (robot and balls), mm.
    camera_noise_rad : float
        Standard deviation of the camera's heading noise, rad.
    layout_margin : float
        Clearance in mm that a random :func:`initial` layout keeps between balls, the
        robot and the walls (on top of touching distance).
    """

    room_width: float = 3000.0
    room_height: float = 3000.0
    n_balls: int = 3
    robot_radius: float = 63.5
    ball_radius: float = 35.0
    max_speed: float = 300.0
    max_turn_rate: float = math.pi
    max_accel: float | None = 600.0
    max_turn_accel: float | None = 4.0 * math.pi
    capture_radius: float = 25.0
    dt: float = 0.05
    camera_noise_mm: float = 0.0
    camera_noise_rad: float = 0.0
    layout_margin: float = 150.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("max_accel", "max_turn_accel") and value is None:
                continue
            if f.name == "n_balls":
                if isinstance(value, bool) or int(value) != value or value < 2:
                    raise ValueError(f"n_balls must be an integer >= 2, got {value!r}")
                object.__setattr__(self, "n_balls", int(value))
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{f.name} must be finite, got {value!r}")
            nonnegative = f.name in ("camera_noise_mm", "camera_noise_rad", "layout_margin")
            if value < 0 if nonnegative else value <= 0:
                bound = ">= 0" if nonnegative else "> 0"
                raise ValueError(f"{f.name} must be {bound}, got {value!r}")
            object.__setattr__(self, f.name, float(value))
        if self.max_speed * self.dt > self.ball_radius:
            raise ValueError(
                f"max_speed * dt ({self.max_speed * self.dt:g} mm) must not exceed "
                f"ball_radius ({self.ball_radius:g} mm), or balls could pass through the robot"
            )
        if self.capture_radius >= self.ring_distance:
            raise ValueError(
                f"capture_radius must be < robot_radius + ball_radius ({self.ring_distance:g}),"
                f" got {self.capture_radius!r}"
            )
        smallest = 4.0 * self.ring_distance
        for name in ("room_width", "room_height"):
            if getattr(self, name) < smallest:
                raise ValueError(
                    f"{name} must be >= 4 * (robot_radius + ball_radius) = {smallest:g} mm, "
                    f"got {getattr(self, name)!r}"
                )

    @property
    def ring_distance(self) -> float:
        """Distance in mm from the robot's centre to the ring point (and a held ball)."""
        return self.robot_radius + self.ball_radius


@dataclass(frozen=True)
class Action:
    """One command to the robot's radio link.

    Parameters
    ----------
    speed : float
        Wheel speed in mm/s (negative: reverse); clipped to ``max_speed``.
    turn : float
        Turn rate in rad/s (positive: counter-clockwise); clipped to ``max_turn_rate``.
    release : bool
        Put down the held ball (a no-op when nothing is held).
    """

    speed: float = 0.0
    turn: float = 0.0
    release: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and math.isfinite(self.turn)):
            raise ValueError(f"speed and turn must be finite, got {self.speed!r}, {self.turn!r}")


STOP = Action()  #: stand still, release nothing


@dataclass(frozen=True, eq=False)
class WorldState:
    """The full simulated world at one instant (immutable; arrays are read-only).

    Parameters
    ----------
    robot : (3,) ndarray of float64
        ``[x_mm, y_mm, heading_rad]``, heading in (-pi, pi].
    balls : (B, 2) ndarray of float64
        Row ``j - 1`` is the centre of ball ``j``.
    held : int
        The ball in the ring, 0 for none.
    released : int
        The ball last released while it is still in the ring (it cannot be recaptured
        before it has left), 0 for none.
    speed : float
        The robot's current wheel speed, mm/s.
    turn_rate : float
        The robot's current turn rate, rad/s.
    t : float
        Simulated time, s.
    """

    robot: np.ndarray
    balls: np.ndarray
    held: int = 0
    released: int = 0
    speed: float = 0.0
    turn_rate: float = 0.0
    t: float = 0.0

    def __post_init__(self) -> None:
        robot, balls = pose_and_balls(self.robot, self.balls)
        n = balls.shape[0]
        for name in ("held", "released"):
            value = getattr(self, name)
            if int(value) != value or not 0 <= value <= n:
                raise ValueError(f"{name} must be 0..{n}, got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.held and self.held == self.released:
            raise ValueError(f"ball {self.held} cannot be both held and released")
        for name in ("speed", "turn_rate", "t"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
            object.__setattr__(self, name, value)
        robot[2] = wrap_angle(robot[2])
        robot.flags.writeable = False
        balls.flags.writeable = False
        object.__setattr__(self, "robot", robot)
        object.__setattr__(self, "balls", balls)

    @property
    def n_balls(self) -> int:
        return self.balls.shape[0]


def _state(robot, balls, held, released, speed, turn_rate, t) -> WorldState:
    """Build a WorldState from values :func:`transition` already guarantees (no checks)."""
    s = object.__new__(WorldState)
    set_ = object.__setattr__
    set_(s, "robot", robot)
    set_(s, "balls", balls)
    set_(s, "held", held)
    set_(s, "released", released)
    set_(s, "speed", speed)
    set_(s, "turn_rate", turn_rate)
    set_(s, "t", t)
    return s


def at_time(w: WorldState, t: float) -> WorldState:
    """The same (already valid) world ``w`` at another time ``t`` (s)."""
    return _state(w.robot, w.balls, w.held, w.released, w.speed, w.turn_rate, t)


# --------------------------------------------------------------------------------------
# Geometry helpers (work on a Snapshot or a WorldState)
# --------------------------------------------------------------------------------------


def ring_point(robot, params: WorldParams) -> np.ndarray:
    """Centre of the ring (where a held ball sits) for a robot pose.

    Parameters
    ----------
    robot : (3,) array_like of float
        ``[x, y, heading]``.
    params : WorldParams

    Returns
    -------
    (2,) ndarray of float64
    """
    x, y, h = robot
    L = params.ring_distance
    return np.array([x + L * math.cos(h), y + L * math.sin(h)])


# --------------------------------------------------------------------------------------
# Initial layout
# --------------------------------------------------------------------------------------


def initial(
    params: WorldParams,
    rng: np.random.Generator | None,
    *,
    robot=None,
    balls=None,
    held: int = 0,
) -> WorldState:
    """A starting world: random, or the given positions after validation.

    Random robots are uniform over the room (heading uniform); random balls are uniform
    over the room and kept ``layout_margin`` mm (beyond touching distance) apart from each
    other, from the robot, from the ring and from the walls.

    Parameters
    ----------
    params : WorldParams
    rng : numpy.random.Generator or None
        Source of randomness; may be None only when ``robot`` and ``balls`` are both given.
    robot : (3,) array_like of float, optional
        ``[x, y, heading]``; must lie inside the room.
    balls : (B, 2) array_like of float, optional
        Ball centres (``B == params.n_balls``); inside the room and overlapping neither
        each other nor the robot. The row of a held ball is replaced by the ring point.
    held : int, optional
        The ball in the ring at the start, 0..B (default 0).

    Returns
    -------
    WorldState
        At rest, ``t = 0``.

    Raises
    ------
    ValueError
        If given positions are invalid (the message names the offending one).
    RuntimeError
        If no random layout is found (room too small for ``layout_margin``).
    """
    B = params.n_balls
    if (robot is None or balls is None) and rng is None:
        raise ValueError("rng is required unless both robot and balls are given")
    if int(held) != held or not 0 <= held <= B:
        raise ValueError(f"held must be 0..{B}, got {held!r}")
    R, r, m = params.robot_radius, params.ball_radius, params.layout_margin
    W, H = params.room_width, params.room_height

    if robot is None:
        pad = R + m if min(W, H) > 2 * (R + m) else R
        robot = np.array(
            [rng.uniform(pad, W - pad), rng.uniform(pad, H - pad), rng.uniform(-np.pi, np.pi)]
        )
    robot = np.array(robot, dtype=np.float64)
    if robot.shape != (3,) or not np.isfinite(robot).all():
        raise ValueError(f"robot must be a finite [x, y, heading], got {robot!r}")
    robot[2] = wrap_angle(robot[2])
    if not (R <= robot[0] <= W - R and R <= robot[1] <= H - R):
        raise ValueError(f"robot at {robot[:2]} is not inside the room (radius {R:g} mm)")
    ring = ring_point(robot, params)

    if balls is None:
        balls = _random_balls(params, rng, robot[:2], ring, held)
    balls = np.array(balls, dtype=np.float64)
    if balls.shape != (B, 2) or not np.isfinite(balls).all():
        raise ValueError(f"balls must be finite with shape ({B}, 2), got {balls.shape}")
    if held:
        if not (r <= ring[0] <= W - r and r <= ring[1] <= H - r):
            raise ValueError(f"held ball {held} at the ring point {ring} is outside the room")
        balls[held - 1] = ring
    _check_layout(robot, balls, held, params)
    return WorldState(robot=robot, balls=balls, held=held)


def _random_balls(params, rng, robot_xy, ring, held) -> np.ndarray:
    B, R, r, m = params.n_balls, params.robot_radius, params.ball_radius, params.layout_margin
    W, H = params.room_width, params.room_height
    balls = np.empty((B, 2))
    placed = []
    if held:
        balls[held - 1] = ring
        placed.append(ring)
    pad = r + m
    if min(W, H) <= 2 * pad:
        raise RuntimeError(f"layout_margin={m:g} leaves no room for the balls")
    for j in range(B):
        if j == held - 1:
            continue
        for _ in range(200):
            cand = np.column_stack([rng.uniform(pad, W - pad, 32), rng.uniform(pad, H - pad, 32)])
            ok = np.hypot(*(cand - robot_xy).T) >= R + r + m
            ok &= np.hypot(*(cand - ring).T) >= params.capture_radius + r + m
            for p in placed:
                ok &= np.hypot(*(cand - p).T) >= 2 * r + m
            if ok.any():
                balls[j] = cand[np.argmax(ok)]
                placed.append(balls[j])
                break
        else:
            raise RuntimeError(
                f"could not place {B} balls {m:g} mm apart (layout_margin) in a "
                f"{W:g} x {H:g} room"
            )
    return balls


def _check_layout(robot, balls, held, params) -> None:
    R, r = params.robot_radius, params.ball_radius
    W, H = params.room_width, params.room_height
    for j, (bx, by) in enumerate(balls, start=1):
        if not (r - _TOL <= bx <= W - r + _TOL and r - _TOL <= by <= H - r + _TOL):
            raise ValueError(f"ball {j} at {(bx, by)} is not inside the room")
    free = np.arange(1, balls.shape[0] + 1) != held
    gap = np.hypot(*(balls - robot[:2]).T) - (R + r)
    if (free & (gap < -_TOL)).any():
        j = int(np.argmax(free & (gap < -_TOL))) + 1
        raise ValueError(f"ball {j} overlaps the robot")
    ii, jj = _pairs(balls.shape[0])
    gap = np.hypot(*(balls[jj] - balls[ii]).T) - 2 * r
    if (gap < -_TOL).any():
        k = int(np.argmax(gap < -_TOL))
        raise ValueError(f"balls {ii[k] + 1} and {jj[k] + 1} overlap")


# --------------------------------------------------------------------------------------
# Transition
# --------------------------------------------------------------------------------------


@lru_cache(maxsize=16)
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays ``(ii, jj)`` of all pairs ``i < j`` of n balls."""
    ii, jj = np.triu_indices(n, 1)
    ii.flags.writeable = False
    jj.flags.writeable = False
    return ii, jj


def _slew(current: float, command: float, limit: float, rate: float | None, dt: float) -> float:
    command = min(max(command, -limit), limit)
    if rate is None:
        return command
    step = rate * dt
    return current + min(max(command - current, -step), step)


def transition(state: WorldState, action: Action, params: WorldParams) -> WorldState:
    """Advance the world by ``params.dt`` under ``action`` (see the module docstring).

    Parameters
    ----------
    state : WorldState
        A valid state (as produced by :func:`initial` or :func:`transition`).
    action : Action
        Clipped to the robot's limits.
    params : WorldParams

    Returns
    -------
    WorldState
        The next state; ``state`` is not modified (unchanged arrays are shared, they are
        read-only).
    """
    dt = params.dt
    v = _slew(state.speed, action.speed, params.max_speed, params.max_accel, dt)
    w = _slew(state.turn_rate, action.turn, params.max_turn_rate, params.max_turn_accel, dt)
    held, released = state.held, state.released
    if action.release and held:
        held, released = 0, held  # the ball stays where it is: at the ring point

    x0, y0, h0 = state.robot
    # unicycle, mid-point heading: x' = x + v dt cos(h + w dt / 2)
    hm = h0 + 0.5 * w * dt
    dx, dy, dh = v * dt * math.cos(hm), v * dt * math.sin(hm), w * dt
    for frac in _FRACTIONS:
        out = _settle(state.balls, x0 + frac * dx, y0 + frac * dy, h0 + frac * dh,
                      held, released, params)
        if out is not None:
            robot, balls, held, released = out
            return _state(robot, balls, held, released, frac * v, frac * w, state.t + dt)
    # jammed: the robot stalls where it was (the state before the step was valid)
    return _state(state.robot, state.balls, held, released, 0.0, 0.0, state.t + dt)


def _settle(balls0, x, y, h, held, released, params):
    """Place the robot at ``(x, y, h)``: capture, walls, held ball, pushes.

    Returns ``(robot, balls, held, released)`` or None when contacts cannot be resolved.
    """
    L, r, cr = params.ring_distance, params.ball_radius, params.capture_radius
    R, W, H = params.robot_radius, params.room_width, params.room_height
    if h > math.pi:
        h -= _TWO_PI
    elif h <= -math.pi:
        h += _TWO_PI
    c, s = math.cos(h), math.sin(h)

    if not held:  # capture: the nearest capturable ball within capture_radius of the ring
        d = balls0 - (x + L * c, y + L * s)
        d2 = np.einsum("ij,ij->i", d, d)
        if released:
            d2[released - 1] = np.inf
        j = int(np.argmin(d2))
        if d2[j] < cr * cr:
            held = j + 1

    # walls: the robot disc, and the held ball too while there is one
    lox, hix, loy, hiy = R, W - R, R, H - R
    if held:
        lox, hix = max(lox, r - L * c), min(hix, W - r - L * c)
        loy, hiy = max(loy, r - L * s), min(hiy, H - r - L * s)
    x = min(max(x, lox), hix)
    y = min(max(y, loy), hiy)
    robot = np.array([x, y, h])
    robot.flags.writeable = False
    ring = (x + L * c, y + L * s)

    balls = balls0
    if held:
        balls = balls0.copy()
        balls[held - 1] = ring

    # contacts: only if some free ball is inside the robot or the held ball
    free = np.ones(balls.shape[0], dtype=bool)
    if held:
        free[held - 1] = False
    d = balls - (x, y)
    hit = free & (np.einsum("ij,ij->i", d, d) < (R + r - _TRIGGER) ** 2)
    if held:
        e = balls - ring
        hit |= free & (np.einsum("ij,ij->i", e, e) < (2 * r - _TRIGGER) ** 2)
    if hit.any():
        if balls is balls0:
            balls = balls0.copy()
        if not _resolve(balls, free, hit, (x, y), held, ring, params):
            return None

    if released:
        e0 = balls[released - 1, 0] - ring[0]
        e1 = balls[released - 1, 1] - ring[1]
        if e0 * e0 + e1 * e1 > cr * cr:
            released = 0
    if balls is not balls0:
        balls.flags.writeable = False
    return robot, balls, held, released


def _push_out(P, free, centre, reach, moved) -> None:
    """Project free balls closer than ``reach`` to ``centre`` onto that circle (in place)."""
    d = P - centre
    dist = np.hypot(d[:, 0], d[:, 1])
    hit = free & (dist < reach)
    if hit.any():
        P[hit] = centre + d[hit] * (reach / np.maximum(dist[hit], 1e-12))[:, None]
        moved |= hit


def _resolve(P, free, moved, robot_xy, held, ring, params) -> bool:
    """Push free balls out of the robot, the held ball, each other and the walls.

    Modifies ``P`` (B, 2) in place. Balls already pushed this step (``moved``) count as
    pushers: a pushed ball moves an untouched one by the whole overlap, two pushed balls
    share it. ``held`` (0 for none) sits at ``ring``. Returns whether every contact is
    resolved to ``_TOL``.
    """
    r, R = params.ball_radius, params.robot_radius
    W, H = params.room_width, params.room_height
    ii, jj = _pairs(P.shape[0])
    both_free = free[ii] & free[jj]
    if not held:
        ring = None
    for _ in range(2 * P.shape[0] + 2):
        _push_out(P, free, robot_xy, R + r, moved)
        if ring is not None:
            _push_out(P, free, ring, 2 * r, moved)
        d = P[jj] - P[ii]
        dist = np.hypot(d[:, 0], d[:, 1])
        over = both_free & (dist < 2 * r)
        if over.any():
            i, j, dv, dd = ii[over], jj[over], d[over], dist[over]
            n = dv / np.maximum(dd, 1e-12)[:, None]
            pen = 2 * r - dd
            mi, mj = moved[i], moved[j]
            wi = np.where(mi & ~mj, 0.0, np.where(mj & ~mi, 1.0, 0.5))
            np.add.at(P, i, -n * (pen * wi)[:, None])
            np.add.at(P, j, n * (pen * (1.0 - wi))[:, None])
            moved[i] = True
            moved[j] = True
        np.clip(P[:, 0], r, W - r, out=P[:, 0])
        np.clip(P[:, 1], r, H - r, out=P[:, 1])
        if held:
            P[held - 1] = ring
        if _contacts_ok(P, free, both_free, ii, jj, robot_xy, ring, params):
            return True
    return False


def _contacts_ok(P, free, both_free, ii, jj, robot_xy, ring, params) -> bool:
    r, R = params.ball_radius, params.robot_radius
    d = P - robot_xy
    if (free & (np.hypot(d[:, 0], d[:, 1]) < R + r - _TOL)).any():
        return False
    if ring is not None:
        d = P - ring
        if (free & (np.hypot(d[:, 0], d[:, 1]) < 2 * r - _TOL)).any():
            return False
    d = P[jj] - P[ii]
    return not (both_free & (np.hypot(d[:, 0], d[:, 1]) < 2 * r - _TOL)).any()


# --------------------------------------------------------------------------------------
# Observation
# --------------------------------------------------------------------------------------


def observe(
    state: WorldState, params: WorldParams, rng: np.random.Generator | None = None
) -> Snapshot:
    """What the overhead camera reports.

    With ``rng`` given, adds independent Gaussian noise: ``camera_noise_mm`` to the robot's
    and every ball's x and y, ``camera_noise_rad`` to the heading (then wrapped); noisy
    positions are clipped to the room (the camera sees only the room). ``rng`` always
    draws 3 + 2B normals, whatever the noise levels, so streams stay aligned.

    Parameters
    ----------
    state : WorldState
    params : WorldParams
    rng : numpy.random.Generator, optional
        Without it (or with zero noise) the observation is exact.

    Returns
    -------
    Snapshot
    """
    if rng is None:
        return Snapshot.trusted(state.robot, state.balls, state.held)  # WorldState validated
    W, H = params.room_width, params.room_height
    sd = np.array([params.camera_noise_mm, params.camera_noise_mm, params.camera_noise_rad])
    robot = state.robot + rng.standard_normal(3) * sd
    balls = state.balls + rng.standard_normal(state.balls.shape) * params.camera_noise_mm
    robot[2] = wrap_angle(robot[2])
    robot[:2] = np.clip(robot[:2], 0.0, (W, H))
    balls = np.clip(balls, 0.0, (W, H))
    return Snapshot(robot, balls, state.held)
