"""Acting on a ``progress`` belief: candidate behaviours and their predicted worlds.

docs/progress-model.md, section 7. Each :class:`Behaviour` is a short sequence of controller
goals plus a *forecast*: the states the camera would report along the way, at the recording
rate, on a straight-line path (turn, then drive; a carried ball rides in the ring). The model
turns a forecast into the probability of a press under every hypothesis; the selector
(:class:`bayesteach.teaching.actions.InfoSelector`) scores information per second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..geometry import wrap_angle
from ..snapshot import Snapshot
from ..world.controller import (
    DEFAULT_TUNING,
    Approach,
    Capture,
    Carry,
    Face,
    Goal,
    GoalStatus,
    Release,
    bearing_spot,
    round_path,
    status,
)
from ..world.physics import WorldParams
from .progress import TYPE_NAMES

__all__ = ["Behaviour", "Kinematics", "behaviours", "hold", "orbit_turns"]


@dataclass(frozen=True)
class Kinematics:
    """How the forecast moves the robot (about what the controller achieves on average)."""

    speed_mm_s: float = 250.0       # top speed, as the controller drives (captures)
    #: carrying or placing toward a separation: slow enough for a person to react at the
    #: right moment (a 0.5 s reaction is 75 mm at this speed, 150 mm at full speed)
    place_speed_mm_s: float = 150.0
    #: small steps (a slow sweep of the separation)
    sweep_speed_mm_s: float = 80.0
    sweep_step_mm: float = 60.0
    turn_rad_s: float = 2.0
    #: robot centre to a held ball's centre (mm): the default room's ring distance;
    #: :func:`behaviours` takes the room's own when it is given
    ring_mm: float = WorldParams().ring_distance
    frame_s: float = 0.4            # forecast step
    max_frames: int = 15            # forecast at most this far ahead (6 s)
    min_carry_mm: float = 90.0
    min_approach_mm: float = 160.0
    #: going round WRT at one separation: how far round the candidates go (mm of arc, at
    #: most a quarter turn): far enough that the separation from another ball changes by more
    #: than a person's "close enough", short enough to ask the question in a few seconds
    orbit_arcs_mm: tuple[float, ...] = (300.0, 600.0)
    #: twice the controller's bearing tolerance: a smaller turn may be "reached" in place
    orbit_min_turn: float = 2 * DEFAULT_TUNING.bearing_tolerance
    #: waiting and watching: after a press at what may be the target, a person who means it
    #: presses again while the robot stays; one who meant "on the way" stays silent
    hold_s: float = 3.0
    #: the decision a press prompts (the loop re-plans at a press, states come every 0.2 s):
    #: when the press reads as the finished task, only orbits are offered (:func:`behaviours`)
    after_press_s: float = 0.6
    #: the press "reads as the finished task" when its type is ``target`` with more than this
    #: probability (the default model's teacher may reward the target at rest, and that half
    #: of the belief reads a press on the way as a mistake: a final as the ball passes reads
    #: as the target with 0.2-0.4; docs/progress-model.md, section 7)
    after_press_target: float = 0.2
    #: end a forecast that stops short of ``max_frames`` with one more frame at rest (the
    #: robot holds still for a late press): for a model whose teacher may reward the target
    #: once the robot has stopped there (``style_arrival``, :data:`~.progress.REST_STYLES`)
    rest_frame: bool = False


@dataclass(frozen=True, eq=False)
class Behaviour:
    """A candidate for what the robot does next."""

    goals: tuple[Goal, ...]
    label: str
    frames: list[tuple[float, Any]]   # forecast (t, snapshot) after now
    duration_s: float
    exploit: bool = False             # acting out the most probable task
    wait_s: float = 1.5               # hold this long after the goals, for a late press
    horizon_s: float | None = None    # re-plan after this long (the forecast's end)
    speed_mm_s: float | None = None   # drive no faster (None: top speed)
    tasks: np.ndarray | None = None   # the tasks worth forecasting (None: all)
    #: what it does: "face", "capture", "carry", "orbit", "approach", "release" or "hold"
    kind: str = ""


def _poses(start: np.ndarray, target_xy: np.ndarray, face_xy: np.ndarray | None,
           k: Kinematics, reverse: bool = False, speed: float | None = None,
           held: bool = False) -> list[np.ndarray]:
    """Robot poses every frame: turn toward the motion (or ``face_xy``), then drive.

    With a ball ``held``, turning swings it round: no faster than the robot drives (the
    controller's cap)."""
    x, y, h = (float(v) for v in start)
    tx, ty = float(target_xy[0]), float(target_xy[1])
    dist = math.hypot(tx - x, ty - y)
    if face_xy is not None:
        want = math.atan2(face_xy[1] - y, face_xy[0] - x)
    elif dist > 1e-6:
        want = math.atan2(ty - y, tx - x) + (math.pi if reverse else 0.0)
    else:
        want = h
    out: list[np.ndarray] = []
    turn = float(wrap_angle(want - h))
    rate = min(k.turn_rad_s, (speed or k.speed_mm_s) / k.ring_mm) if held else k.turn_rad_s
    n_turn = int(math.ceil(abs(turn) / (rate * k.frame_s)))
    for i in range(1, n_turn + 1):
        out.append(np.array([x, y, h + turn * i / n_turn]))
    h = h + turn
    n_go = int(math.ceil(dist / ((speed or k.speed_mm_s) * k.frame_s)))
    for i in range(1, n_go + 1):
        f = i / n_go
        out.append(np.array([x + (tx - x) * f, y + (ty - y) * f, h]))
    return out[: k.max_frames] if out else [np.array([x, y, h])]


def _forecast(snap: Snapshot, t0: float, poses: list[np.ndarray], held: int,
              k: Kinematics, held_at_end: int | None = None) -> list[tuple[float, Any]]:
    frames = []
    balls = snap.balls.copy()
    for i, pose in enumerate(poses):
        h_now = held if (held_at_end is None or i < len(poses) - 1) else held_at_end
        if h_now:
            b = balls.copy()
            b[h_now - 1] = pose[:2] + k.ring_mm * np.array([math.cos(pose[2]),
                                                             math.sin(pose[2])])
        else:
            b = balls
        frames.append((t0 + (i + 1) * k.frame_s, Snapshot.trusted(pose, b, h_now)))
    return frames


def _behaviour(kind: str, goals: tuple[Goal, ...], label: str, frames: list, k: Kinematics,
               exploit: bool = False, speed: float | None = None) -> Behaviour:
    # a forecast cut at max_frames: re-plan when it ends, the rest was not scored
    cut = len(frames) >= k.max_frames
    horizon = len(frames) * k.frame_s if cut else None
    duration = len(frames) * k.frame_s + 1.5
    if frames and not cut and k.rest_frame:
        # its goals done, the robot holds still for a late press (Behaviour.wait_s): the
        # forecast shows it at rest there (a teacher may reward the place once it stops)
        t_end, last = frames[-1]
        frames = [*frames, (t_end + k.frame_s, last)]
    return Behaviour(goals=goals, label=label, frames=frames, duration_s=duration,
                     exploit=exploit, horizon_s=horizon, speed_mm_s=speed, kind=kind)


def _place_speed(now: float, target: float, k: Kinematics) -> float:
    """Slow sweeps for small steps, a moderate speed for other moves toward a separation."""
    return k.sweep_speed_mm_s if abs(target - now) <= k.sweep_step_mm + 1.0 else \
        k.place_speed_mm_s


def face(snap: Snapshot, t0: float, ball: int, k: Kinematics) -> Behaviour:
    # turning in place; a held ball swings round with the ring (_forecast)
    poses = _poses(snap.robot, snap.robot[:2], snap.balls[ball - 1], k, held=bool(snap.held))
    return _behaviour("face", (Face(ball),), f"face ball {ball}",
                      _forecast(snap, t0, poses, snap.held, k), k)


def capture(snap: Snapshot, t0: float, ball: int, k: Kinematics,
            exploit: bool = False) -> Behaviour:
    first: list[tuple[float, Any]] = []
    if snap.held not in (0, ball):
        # the controller puts the held ball down first (it does not carry it along): the
        # forecast backs away from it, then drives from there with an empty ring
        first = release(snap, t0, k).frames
        t0, snap = first[-1]
    b = snap.balls[ball - 1]
    d = b - snap.robot[:2]
    n = float(np.hypot(*d))
    stop = b - d / max(n, 1e-9) * k.ring_mm
    poses = _poses(snap.robot, stop, None, k)
    frames = _forecast(snap, t0, poses, 0, k, held_at_end=ball)
    return _behaviour("capture", (Capture(ball),), f"capture ball {ball}",
                      (first + frames)[: k.max_frames], k, exploit)


def carry(snap: Snapshot, t0: float, wrt: int, sep: float, k: Kinematics,
          exploit: bool = False) -> Behaviour:
    h = snap.held
    held_xy, w = snap.balls[h - 1], snap.balls[wrt - 1]
    d = held_xy - w
    n = max(float(np.hypot(*d)), 1e-9)
    sep = max(sep, k.min_carry_mm)
    goal_ball = w + d / n * sep
    # robot behind the ball, facing WRT (it backs away when the ball must go farther)
    robot_goal = goal_ball + d / n * k.ring_mm
    speed = _place_speed(n, sep, k)
    poses = _poses(snap.robot, robot_goal, w, k, speed=speed, held=True)
    return _behaviour("carry", (Carry(wrt, sep),),
                      f"carry ball {h} to {sep:.0f} mm from ball {wrt}",
                      _forecast(snap, t0, poses, h, k), k, exploit, speed)


def orbit(snap: Snapshot, t0: float, wrt: int, sep: float, turn: float, k: Kinematics,
          params: WorldParams) -> Behaviour | None:
    """Go ``turn`` rad round ball ``wrt`` at ``sep`` (the held ball, or the robot itself with
    an empty ring): the same distance from WRT, others from the other balls (None when no
    free spot is there). Where one spot fits two tasks, (Mov, WRT, s) and (Mov, WRT', s'),
    this is what tells them apart."""
    h = snap.held
    w = snap.balls[wrt - 1]
    d = (snap.balls[h - 1] if h else snap.robot[:2]) - w
    bearing = math.atan2(d[1], d[0]) + turn
    if h:
        goal: Goal = Carry(wrt, max(sep, k.min_carry_mm), bearing)
        what = f"carry ball {h}"
    else:
        goal = Approach(wrt, max(sep, k.min_approach_mm), bearing)
        what = "go"
    spot = bearing_spot(snap, goal, params)
    # the controller may find a free spot within its bearing tolerance of where the robot
    # already is: then the goal is reached at once and the forecast's motion never happens
    # (a candidate that does nothing while its forecast moves would be picked again forever)
    if spot is None or status(snap, goal, params) is not GoalStatus.RUNNING:
        return None
    path = round_path(snap, goal, params, replace(DEFAULT_TUNING, speed_limit=k.place_speed_mm_s),
                      dt=k.frame_s / 4, duration=k.frame_s * k.max_frames)
    if path is not None:
        # the controller goes round on the circle: the held ball, the robot trailing it, or
        # the robot itself, turning to face WRT at the end
        poses = list(path[3::4])
        if len(path) % 4:
            poses.append(path[-1])     # reached between two frames
    else:
        poses = _poses(snap.robot, spot, w, k, speed=k.place_speed_mm_s, held=bool(h))
    return _behaviour("orbit", (goal,), f"{what} round ball {wrt} at {sep:.0f} mm",
                      _forecast(snap, t0, poses, h, k), k, False, k.place_speed_mm_s)


def approach(snap: Snapshot, t0: float, ball: int, dist: float, k: Kinematics,
             exploit: bool = False) -> Behaviour:
    b = snap.balls[ball - 1]
    d = snap.robot[:2] - b
    n = max(float(np.hypot(*d)), 1e-9)
    dist = max(dist, k.min_approach_mm)
    speed = _place_speed(n, dist, k)
    poses = _poses(snap.robot, b + d / n * dist, b, k, speed=speed)
    return _behaviour("approach", (Approach(ball, dist),), f"go to {dist:.0f} mm from ball {ball}",
                      _forecast(snap, t0, poses, snap.held, k), k, exploit, speed)


def release(snap: Snapshot, t0: float, k: Kinematics, exploit: bool = False) -> Behaviour:
    x, y, h = snap.robot
    back = np.array([x - 100 * math.cos(h), y - 100 * math.sin(h)])
    poses = _poses(snap.robot, back, None, k, reverse=True)
    balls = snap.balls
    frames = [(t0 + (i + 1) * k.frame_s, Snapshot.trusted(p, balls, 0))
              for i, p in enumerate(poses)]
    return _behaviour("release", (Release(),), f"put down ball {snap.held}", frames, k, exploit)


def hold(snap: Snapshot, t0: float, k: Kinematics) -> Behaviour:
    """Stay where it is for ``k.hold_s`` (the whole behaviour is the wait)."""
    steps = [i * k.frame_s for i in range(1, int(k.hold_s / k.frame_s + 1e-9) + 1)]
    if not steps or steps[-1] < k.hold_s - 1e-9:
        steps.append(k.hold_s)
    frames = [(t0 + dt, snap) for dt in steps]
    return Behaviour(goals=(), label="wait and watch", frames=frames, duration_s=k.hold_s,
                     wait_s=k.hold_s, kind="hold")


def orbit_turns(sep: float, k: Kinematics) -> list[float]:
    """The angles (rad, either way round) of the orbit candidates at separation ``sep``."""
    out: list[float] = []
    for arc in k.orbit_arcs_mm:
        a = min(math.pi / 2, max(arc / max(sep, 1.0), k.orbit_min_turn))
        if all(abs(a - b) > math.radians(5.0) for b in out):
            out.append(a)
    return [s * a for a in out for s in (-1.0, 1.0)]


def behaviours(model: Any, posterior: Any, context: Any, snap: Snapshot,
               k: Kinematics | None = None, relevant: float = 1e-3,
               world_params: WorldParams | None = None) -> list[Behaviour]:
    """Candidates (section 7): the most probable task's next step and informative probes.

    ``world_params`` is the room the robot drives in: carrying a ball round WRT is a
    candidate only where it is known (its free spots depend on the walls)."""
    k = k if k is not None else Kinematics()
    if world_params is not None:
        k = replace(k, ring_mm=world_params.ring_distance)
    if "at rest" in getattr(getattr(model, "params", None), "style_arrival", ()):
        k = replace(k, rest_frame=True)
    t0 = context.t if context.t is not None else 0.0
    lt = model.learned_task(posterior, context)
    # forecast only tasks that still matter, and probe only balls and pairs that do
    p_task = model.task_probs(posterior)
    tasks = np.flatnonzero(p_task >= relevant * p_task.max())
    p_pair = p_task.reshape(model.n_pairs, -1).sum(axis=1)
    p_mov = np.bincount(model.pairs[:, 0], weights=p_pair, minlength=snap.n_balls + 1)

    def worth(mov: int, wrt: int | None = None) -> bool:
        if wrt is None:
            return p_mov[mov] >= relevant
        row = np.flatnonzero((model.pairs[:, 0] == mov) & (model.pairs[:, 1] == wrt))
        return p_pair[row[0]] >= relevant
    b = snap.n_balls
    held = snap.held
    seps, _ = model.separation_curve(posterior)
    out: list[Behaviour] = []

    def sep_probes(mov: int, wrt: int, now: float) -> list[float]:
        values, p = model.separation_curve(posterior, mov, wrt)
        c = np.cumsum(p)
        qs = [float(values[min(np.searchsorted(c, q), values.size - 1)])
              for q in (0.2, 0.5, 0.8)]
        steps = [now - 150.0, now + 150.0, now - k.sweep_step_mm, now + k.sweep_step_mm]
        return sorted({round(x, 0) for x in [*qs, *steps]
                       if x >= seps[0] - 1e-9 and abs(x - now) > 30.0})

    # the most probable task's next step (exploit), toward the median separation given the
    # pair: after a press on the way, "here" and "farther on" both remain; the median goes on
    # (the mode would go back to where the last press came, every time)
    values, p_sep = model.separation_curve(posterior, lt.mov, lt.wrt)
    median = float(values[min(np.searchsorted(np.cumsum(p_sep), 0.5), values.size - 1)])
    # already there: staying is one candidate among others, not acting anything out (with
    # the bonus, the robot would park at the target and never test what is still unsure)
    if lt.mov >= 1 and held != lt.mov:
        out.append(capture(snap, t0, lt.mov, k, exploit=True))
    elif lt.mov >= 1:
        now = float(np.hypot(*(snap.balls[lt.mov - 1] - snap.balls[lt.wrt - 1])))
        out.append(carry(snap, t0, lt.wrt, median, k,
                         exploit=abs(now - median) > k.sweep_step_mm / 2))
    elif held == 0:
        now = float(np.hypot(*(snap.balls[lt.wrt - 1] - snap.robot[:2])))
        out.append(approach(snap, t0, lt.wrt, median, k,
                            exploit=abs(now - median) > k.sweep_step_mm / 2))
    else:       # the robot itself, with a ball in the ring: its first step is to let go
        out.append(release(snap, t0, k, exploit=True))
    # probes
    if held == 0:
        for j in range(1, b + 1):
            if worth(j):
                bearing = math.atan2(*(snap.balls[j - 1] - snap.robot[:2])[::-1])
                if abs(float(wrap_angle(bearing - snap.robot[2]))) > math.radians(30):
                    out.append(face(snap, t0, j, k))
                out.append(capture(snap, t0, j, k))
            if worth(0, j):
                now = float(np.hypot(*(snap.balls[j - 1] - snap.robot[:2])))
                for s in sep_probes(0, j, now):
                    if s >= k.min_approach_mm:
                        out.append(approach(snap, t0, j, s, k))
    else:
        for j in range(1, b + 1):
            if j == held or not worth(held, j):
                continue
            bearing = math.atan2(*(snap.balls[j - 1] - snap.robot[:2])[::-1])
            if abs(float(wrap_angle(bearing - snap.robot[2]))) > math.radians(30):
                out.append(face(snap, t0, j, k))   # with the ball: which one is WRT?
            now = float(np.hypot(*(snap.balls[held - 1] - snap.balls[j - 1])))
            for s in sep_probes(held, j, now):
                out.append(carry(snap, t0, j, s, k))
        if lt.mov != 0:             # (for mov = 0 it is the exploit, above)
            out.append(release(snap, t0, k))
    # round WRT at one separation: the same spot can be the target for several pairs;
    # elsewhere on the circle only the right pair's target is still met. Round the two most
    # probable WRTs for what the robot moves now (the held ball, or itself), at the
    # separation it has (after a press there: is it this pair's target?) and at the pair's
    # best guess of its separation when that is elsewhere (as the learned task reports it)
    if world_params is not None and worth(held):
        here = snap.balls[held - 1] if held else snap.robot[:2]
        # [choice] only for pairs the presses and silences have made more probable than a
        # priori: with a flat belief every question is worth little, and circling a far ball
        # before any press looks aimless to a teacher (seen in the browser trial)
        rows = [r for r in np.argsort(-p_pair) if model.pairs[r, 0] == held
                and p_pair[r] >= max(relevant, 1.5 / model.n_pairs)][:2]
        for r in rows:
            wrt = int(model.pairs[r, 1])
            now = float(np.hypot(*(here - snap.balls[wrt - 1])))
            guess = model.best_separation(posterior, held, wrt)
            for sep in [now] if abs(now - guess) <= k.sweep_step_mm else [now, guess]:
                for turn in orbit_turns(sep, k):
                    bh = orbit(snap, t0, wrt, sep, turn, k, world_params)
                    if bh is not None:
                        out.append(bh)
    out.append(hold(snap, t0, k))
    # [choice] the decision a press prompts, the press read as the finished task with a fair
    # chance (after_press_target): the question left is which ball the separation is
    # measured from, asked now, before the teacher, satisfied, stops pressing (a final-only
    # teacher gives two finals; at the robot's next stop both pairs' targets would often fit
    # them both, a coin toss)
    orbits = [bh for bh in out if bh.kind == "orbit"]
    if orbits and context.m and t0 - context.last_press < k.after_press_s \
            and posterior.latest_type_probs()[TYPE_NAMES.index("target")] \
            > k.after_press_target:
        out = orbits
    return [replace(bh, tasks=tasks) for bh in out]
