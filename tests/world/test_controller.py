"""The robot's behaviours: every goal type is reached, within tolerance, in bounded time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesteach.world.controller import (
    DEFAULT_TUNING,
    Approach,
    Capture,
    Carry,
    Face,
    GoalStatus,
    Hold,
    Release,
    Tuning,
    achievable,
    bearing_spot,
    control,
    execute,
    plan,
    reached,
    round_path,
    status,
)
from bayesteach.world.env import BallRoomEnv
from bayesteach.world.physics import (
    Action,
    WorldParams,
    WorldState,
    bearings,
    distances,
    initial,
    observe,
    ring_point,
    transition,
)

from .conftest import assert_valid

P = WorldParams()
TIMEOUT = 60.0  # simulated seconds allowed per goal
SEEDS = range(8)
TU = DEFAULT_TUNING


def _separation(state, a, b) -> float:
    return float(np.hypot(*(state.balls[a - 1] - state.balls[b - 1])))


def _run(state, goal, params=P, **kw):
    """Execute ``goal`` checking the physical invariants on every step."""
    final, st = execute(state, goal, params, timeout=TIMEOUT,
                        on_step=lambda s: assert_valid(s, params), **kw)  # fmt: skip
    assert st is GoalStatus.REACHED, (goal, final)
    assert final.t - state.t <= TIMEOUT
    return final


# ---------------------------------------------------------------- goals and errors


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: Capture(0), "ball"),
        (lambda: Face(1.5), "ball"),
        (lambda: Hold(-1), "ball"),
        (lambda: Approach(1, -5.0), "distance"),
        (lambda: Carry(0, 100.0), "target_ball"),
        (lambda: Carry(2, float("nan")), "separation"),
        (lambda: Tuning(face_tolerance=0.0), "face_tolerance"),
        (lambda: Tuning(backoff_speed=float("inf")), "backoff_speed"),
    ],
)
def test_bad_goal_or_tuning_is_named(make, name):
    with pytest.raises(ValueError, match=name):
        make()


def test_unknown_goal_and_ball_out_of_range():
    s = initial(P, np.random.default_rng(0))
    with pytest.raises(TypeError, match="valid goals: Capture, Release"):
        control(s, "capture 1", P)
    with pytest.raises(ValueError, match="ball 4 is not in 1..3"):
        control(s, Face(4), P)


# ---------------------------------------------------------------- each goal, random layouts


@pytest.mark.parametrize("seed", SEEDS)
def test_capture(seed):
    rng = np.random.default_rng(seed)
    s = initial(P, rng)
    ball = int(rng.integers(1, 4))
    final = _run(s, Capture(ball))
    assert final.held == ball
    np.testing.assert_allclose(final.balls[ball - 1], ring_point(final.robot, P))


@pytest.mark.parametrize("seed", SEEDS)
def test_release_backs_off_and_does_not_recapture(seed):
    rng = np.random.default_rng(seed)
    s = initial(P, rng, held=int(rng.integers(1, 4)))
    final = _run(s, Release())
    assert final.held == 0
    gaps = np.hypot(*(final.balls - ring_point(final.robot, P)).T)
    assert gaps.min() > P.capture_radius + TU.sweep_margin + TU.contact_margin
    # standing still afterwards, nothing is captured
    later = transition(final, Action(), P)
    assert later.held == 0


@pytest.mark.parametrize("seed", SEEDS)
def test_face(seed):
    rng = np.random.default_rng(seed)
    s = initial(P, rng)
    ball = int(rng.integers(1, 4))
    final = _run(s, Face(ball))
    assert abs(bearings(final)[ball - 1]) < TU.face_tolerance
    assert final.held == 0  # turning did not capture anything


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("held", [0, 1], ids=["empty-ring", "holding"])
def test_approach(seed, held):
    rng = np.random.default_rng(seed)
    s = initial(P, rng, held=held)
    ball = int(rng.integers(2, 4))
    d = float(rng.uniform(250.0, 1500.0))
    final = _run(s, Approach(ball, d))
    assert achievable(final, Approach(ball, d), P) == pytest.approx(d)  # feasible as asked
    assert abs(distances(final)[ball - 1] - d) < TU.distance_tolerance
    assert abs(bearings(final)[ball - 1]) < TU.face_tolerance
    assert final.held == held


@pytest.mark.parametrize("seed", SEEDS)
def test_carry(seed):
    rng = np.random.default_rng(seed)
    s = initial(P, rng, held=1)
    target = int(rng.integers(2, 4))
    sep = float(rng.uniform(100.0, 1200.0))
    final = _run(s, Carry(target, sep))
    assert final.held == 1
    assert abs(_separation(final, 1, target) - sep) < 20.0  # the brief's bound
    assert abs(_separation(final, 1, target) - sep) < TU.separation_tolerance  # ours


@pytest.mark.parametrize("seed", SEEDS)
def test_hold_swaps_the_ball(seed):
    rng = np.random.default_rng(seed)
    s = initial(P, rng, held=1)
    final = _run(s, Hold(2))
    assert final.held == 2
    final = _run(final, Hold(0))
    assert final.held == 0


def test_capture_while_holding_another_releases_it_first():
    s = initial(P, np.random.default_rng(4), held=3)
    st, action = plan(s, Capture(1), P)
    assert st is GoalStatus.RUNNING and action.release
    final = _run(s, Capture(1))
    assert final.held == 1


def test_the_paper_task_end_to_end():
    """VI.C: take ball 1 to one foot from ball 2 (and put it down there)."""
    s = initial(P, np.random.default_rng(2009))
    s = _run(s, Hold(1))
    s = _run(s, Carry(2, 304.8))
    assert abs(_separation(s, 1, 2) - 304.8) < TU.separation_tolerance
    s = _run(s, Release())
    assert s.held == 0 and abs(_separation(s, 1, 2) - 304.8) < TU.separation_tolerance + 1.0


# ---------------------------------------------------------------- impossible goals terminate


def test_approach_closer_than_possible_stops_at_the_closest_safe_distance():
    s = initial(P, np.random.default_rng(5))
    goal = Approach(2, 0.0)
    best = achievable(s, goal, P)
    assert best == pytest.approx(P.ring_distance + P.capture_radius + TU.sweep_margin
                                 + TU.contact_margin)  # fmt: skip
    final = _run(s, goal)
    assert abs(distances(final)[1] - best) < TU.distance_tolerance and final.held == 0


def test_approach_farther_than_the_room_stops_in_the_far_corner():
    s = initial(P, np.random.default_rng(6))
    goal = Approach(3, 1e6)
    best = achievable(s, goal, P)
    assert best < math.hypot(P.room_width, P.room_height)
    final = _run(s, goal)
    assert abs(distances(final)[2] - best) < TU.distance_tolerance


def test_carry_to_overlap_stops_with_the_balls_apart():
    s = initial(P, np.random.default_rng(7), held=1)
    goal = Carry(2, 0.0)
    assert achievable(s, goal, P) == pytest.approx(2 * P.ball_radius + TU.contact_margin)
    final = _run(s, goal)
    assert abs(_separation(final, 1, 2) - achievable(s, goal, P)) < TU.separation_tolerance


def test_carry_beyond_the_room_stops_at_the_best_separation():
    s = initial(P, np.random.default_rng(8), held=1)
    goal = Carry(3, 1e6)
    final = _run(s, goal)
    assert abs(_separation(final, 1, 3) - achievable(final, goal, P)) < TU.separation_tolerance


@pytest.mark.parametrize("held", [0, 2], ids=["nothing-held", "target-held"])
def test_carry_without_a_ball_to_carry_fails_at_once(held):
    s = initial(P, np.random.default_rng(9), held=held)
    assert status(s, Carry(2, 300.0), P) is GoalStatus.FAILED
    assert control(s, Carry(2, 300.0), P) == Action()
    final, st = execute(s, Carry(2, 300.0), P)
    assert st is GoalStatus.FAILED and final is s


def test_goals_on_the_held_ball_are_reached_at_once():
    s = initial(P, np.random.default_rng(10), held=2)
    for goal in (Capture(2), Hold(2), Face(2), Approach(2, 500.0)):
        assert reached(s, goal, P), goal


# ---------------------------------------------------------------- obstacles, walls, noise


def test_a_ball_in_the_way_is_driven_round():
    balls = [[2000.0, 1000.0], [1500.0, 1000.0], [500.0, 2500.0]]  # ball 2 on the line
    s = initial(P, None, robot=[1000.0, 1000.0, 0.0], balls=balls)
    final = _run(s, Capture(1))
    assert final.held == 1
    np.testing.assert_allclose(final.balls[1], balls[1])  # untouched


@pytest.mark.parametrize(
    "spot", [[35.0, 1500.0], [35.0, 35.0], [2965.0, 2965.0], [1500.0, 2965.0]],
    ids=["wall", "corner", "far-corner", "top-wall"],
)  # fmt: skip
def test_capture_a_ball_against_a_wall(spot):
    s = initial(P, None, robot=[1500.0, 1200.0, 0.0], balls=[spot, [2200, 700], [900, 2100]])
    final = _run(s, Capture(1))
    assert final.held == 1


def test_snapshot_and_state_give_the_same_action():
    s = initial(P, np.random.default_rng(11))
    s = transition(s, Action(200.0, 0.5), P)
    snap = observe(s, P)
    for goal in (Capture(1), Face(2), Approach(3, 700.0), Release()):
        assert control(snap, goal, P) == control(s, goal, P)


@pytest.mark.parametrize("seed", range(3))
def test_goals_with_a_noisy_camera(seed):
    p = WorldParams(camera_noise_mm=3.0, camera_noise_rad=0.01)
    rng = np.random.default_rng(seed)
    s = initial(p, rng)
    s = _run(s, Hold(1), params=p, rng=rng)
    s = _run(s, Carry(2, 500.0), params=p, rng=rng)
    # the camera is off by a few mm per coordinate: allow 4 sigma of the distance noise
    assert abs(_separation(s, 1, 2) - 500.0) < TU.separation_tolerance + 4 * 2 * 3.0
    s = _run(s, Approach(3, 400.0), params=p, rng=rng)
    assert abs(distances(s)[2] - 400.0) < TU.distance_tolerance + 4 * 2 * 3.0


@pytest.mark.parametrize("seed", range(4))
def test_a_chain_of_random_goals(seed):
    """Goals one after another from wherever the last left the world (as in teaching)."""
    rng = np.random.default_rng(seed)
    s = initial(P, rng)
    for _ in range(10):
        ball = int(rng.integers(1, 4))
        kind = int(rng.integers(0, 5))
        if kind == 0:
            goal = Hold(int(rng.integers(0, 4)))
        elif kind == 1:
            goal = Face(ball)
        elif kind == 2:
            goal = Approach(ball, float(rng.uniform(0.0, 2000.0)))
        elif kind == 3 and s.held:
            goal = Carry(1 + s.held % 3, float(rng.uniform(0.0, 1200.0)))
        else:
            goal = Capture(ball)
        s = _run(s, goal)
        assert reached(s, goal, P)


def test_driving_the_gymnasium_env():
    env = BallRoomEnv()
    obs, info = env.reset(seed=3)
    goal = Hold(2)
    for _ in range(int(TIMEOUT / env.params.dt)):
        if reached(info["snapshot"], goal, env.params):
            break
        obs, _, _, _, info = env.step(control(info["snapshot"], goal, env.params))
    assert obs["held"] == 2


@pytest.mark.parametrize("seed", SEEDS)
def test_carry_to_a_bearing_keeps_the_separation_and_moves_round_the_target(seed):
    # the same separation from the target, another bearing: only the held ball moves
    rng = np.random.default_rng(seed)
    s = initial(P, rng, held=1)
    target = int(rng.integers(2, 4))
    rel = s.balls[0] - s.balls[target - 1]
    sep = float(np.hypot(*rel))
    for turn in (0.6, -0.6, 1.2, -1.2):
        goal = Carry(target, sep, math.atan2(rel[1], rel[0]) + turn)
        spot = bearing_spot(s, goal, P)
        if spot is None:
            continue
        final, st = execute(s, goal, P, timeout=TIMEOUT)
        assert st is GoalStatus.REACHED
        r = final.balls[0] - final.balls[target - 1]
        assert abs(np.hypot(*r) - sep) < TU.separation_tolerance
        there = spot - s.balls[target - 1]
        off = math.atan2(r[1], r[0]) - math.atan2(there[1], there[0])
        assert abs(math.remainder(off, 2 * math.pi)) < TU.bearing_tolerance
        b_spot = math.atan2(there[1], there[0]) - goal.bearing
        assert abs(math.remainder(b_spot, 2 * math.pi)) < TU.bearing_tolerance + 1e-9
        others = [k for k in range(3) if k != 0]
        assert np.allclose(final.balls[others], s.balls[others])  # nothing else pushed
        return
    pytest.skip("no free spot at any of the bearings tried")


def test_carry_to_a_bearing_behind_a_wall_fails():
    s = WorldState(robot=[1500.0, 400.0, -math.pi / 2], balls=[[1500.0, 301.5],
                                                               [1500.0, 150.0],
                                                               [2500, 2500]], held=1)
    goal = Carry(2, 151.5, -math.pi / 2)   # the ball would have to go through the wall
    assert bearing_spot(s, goal, P) is None
    assert status(s, goal, P) is GoalStatus.FAILED
    with pytest.raises(ValueError, match="bearing"):
        Carry(2, 300.0, float("nan"))
    with pytest.raises(ValueError, match="bearing"):
        bearing_spot(s, Carry(2, 300.0), P)


def _ready_to_go_round(sep: float, far_ball=(400.0, 400.0)) -> WorldState:
    """Ball 1 in the ring, ``sep`` from ball 2, the robot behind it facing ball 2."""
    centre, phi = np.array([1500.0, 1500.0]), 0.3
    out = np.array([math.cos(phi), math.sin(phi)])
    robot = centre + (sep + P.ring_distance) * out
    return WorldState(robot=[*robot, phi + math.pi], held=1,
                      balls=[centre + sep * out, centre, far_ball])


@pytest.mark.parametrize("sep", [160.0, 300.0, 600.0, 900.0])
@pytest.mark.parametrize("turn", [0.4, -1.0, 1.6])
def test_going_round_keeps_the_held_ball_on_its_circle(sep, turn):
    """A Carry with a bearing takes the held ball round the target on its circle (the ball
    steered as a point ahead of the axle, the robot trailing it), not by driving the robot
    to the spot: the separation holds all the way, as a person watching expects; and
    ``round_path`` (what a forecast uses) ends where the controller does."""
    s = _ready_to_go_round(sep)
    goal = Carry(2, sep, 0.3 + turn)
    tuning = Tuning(speed_limit=150.0)
    seen = []
    final, st = execute(s, goal, P, timeout=TIMEOUT, tuning=tuning,
                        on_step=lambda w: seen.append(_separation(w, 1, 2)))
    assert st is GoalStatus.REACHED
    assert max(abs(x - sep) for x in seen) < 5.0
    r, there = final.balls[0] - final.balls[1], bearing_spot(s, goal, P) - s.balls[1]
    off = math.atan2(r[1], r[0]) - math.atan2(there[1], there[0])
    assert abs(math.remainder(off, 2 * math.pi)) < TU.bearing_tolerance
    path = round_path(s, goal, P, tuning, dt=0.05, duration=TIMEOUT)
    assert path is not None
    assert np.hypot(*(path[-1, :2] - final.robot[:2])) < 10.0
    assert abs(len(path) * 0.05 - (final.t - s.t)) < 0.5


@pytest.mark.parametrize("dist", [300.0, 450.0, 800.0])
@pytest.mark.parametrize("turn", [0.6, -1.0, 1.5])
def test_the_robot_itself_goes_round_on_its_circle(dist, turn):
    """An Approach with a bearing and an empty ring takes the robot itself round the ball
    on its circle (turning in place onto the way round, then driving along it), not along
    the chord to the spot: its distance holds within 10 mm all the way (the browser trial
    saw "round ball 2 at 400 mm" dip to 357 mm), it ends facing the ball at the bearing,
    nothing is pushed, and ``round_path`` ends where the controller does."""
    centre = np.array([1500.0, 1500.0])
    s = WorldState(robot=[centre[0] + dist, centre[1], math.pi], held=0,
                   balls=[[600.0, 600.0], centre, [2500.0, 2500.0]])
    goal = Approach(2, dist, turn)
    tuning = Tuning(speed_limit=150.0)
    seen = []

    def check(w):
        assert_valid(w, P)
        seen.append(float(np.hypot(*(w.robot[:2] - centre))))
    final, st = execute(s, goal, P, timeout=TIMEOUT, tuning=tuning, on_step=check)
    assert st is GoalStatus.REACHED
    assert max(abs(x - dist) for x in seen) < 10.0
    assert np.allclose(final.balls, s.balls)
    r = final.robot[:2] - centre
    assert abs(math.remainder(math.atan2(r[1], r[0]) - turn, 2 * math.pi)) \
        < TU.bearing_tolerance
    path = round_path(s, goal, P, tuning, dt=0.05, duration=TIMEOUT)
    assert path is not None
    assert np.hypot(*(path[-1, :2] - final.robot[:2])) < 15.0
    assert max(abs(np.hypot(*(path[:, :2] - centre).T) - dist)) < 10.0


def test_the_robot_itself_drives_to_the_spot_when_a_ball_is_by_the_way():
    """A ball within sweep reach of the arc: the robot does not go round on the circle
    (round_path says None) and still reaches the spot."""
    centre = np.array([1500.0, 1500.0])
    by_the_way = centre + 450.0 * np.array([math.cos(0.6), math.sin(0.6)])
    s = WorldState(robot=[centre[0] + 450.0, centre[1], math.pi], held=0,
                   balls=[by_the_way, centre, [2500.0, 600.0]])
    goal = Approach(2, 450.0, 1.2)
    tuning = Tuning(speed_limit=150.0)
    assert round_path(s, goal, P, tuning) is None
    _, st = execute(s, goal, P, timeout=TIMEOUT, tuning=tuning)
    assert st is GoalStatus.REACHED


@pytest.mark.parametrize("seed", range(12))
def test_going_round_on_random_layouts_pushes_nothing_and_keeps_the_separation(seed):
    """Random rooms, a held ball, a turn round another ball at its separation: on every
    step the physics' invariants hold (nothing overlaps, the ball stays in the ring); where
    the controller goes round on the circle no other ball is pushed and the separation
    holds within 5 mm all the way."""
    rng = np.random.default_rng(100 + seed)
    s = initial(P, rng, held=1)
    tuning = Tuning(speed_limit=150.0)
    tried = 0
    for target in (2, 3):
        rel = s.balls[0] - s.balls[target - 1]
        sep = float(np.hypot(*rel))
        for turn in (0.5, -0.5, 1.2, -1.2):
            goal = Carry(target, sep, math.atan2(rel[1], rel[0]) + turn)
            if bearing_spot(s, goal, P) is None:
                continue
            on_circle = round_path(s, goal, P, tuning) is not None
            seen = []

            def check(w, seen=seen, target=target):
                assert_valid(w, P)
                seen.append(_separation(w, 1, target))
            final, st = execute(s, goal, P, timeout=TIMEOUT, tuning=tuning, on_step=check)
            assert st is GoalStatus.REACHED
            if on_circle:   # (driving to the spot, with no path planner, may nudge a ball)
                assert np.allclose(final.balls[1:], s.balls[1:])
                assert max(abs(x - sep) for x in seen) < 5.0
                tried += 1
    if not tried:
        pytest.skip("no way round on the circle in this room")


def test_going_round_too_close_or_past_a_ball_drives_to_the_spot():
    """Where the robot trailing the ball would touch the target (the ball closer than
    about 1.5 ring distances) or another ball lies by the way, the controller drives to the
    spot as before, and round_path says so (None)."""
    tuning = Tuning(speed_limit=150.0)
    for s, goal in [(_ready_to_go_round(120.0), Carry(2, 120.0, 1.3)),
                    (_ready_to_go_round(500.0, far_ball=(1500.0 + 500.0 * math.cos(0.9),
                                                         1500.0 + 500.0 * math.sin(0.9))),
                     Carry(2, 500.0, 1.3))]:
        assert round_path(s, goal, P, tuning) is None
        final, st = execute(s, goal, P, timeout=TIMEOUT, tuning=tuning)
        assert st is GoalStatus.REACHED
    with pytest.raises(ValueError, match="bearing"):
        round_path(s, Carry(2, 300.0), P)


@pytest.mark.parametrize("seed", SEEDS)
def test_approach_to_a_bearing_keeps_the_distance_and_moves_round_the_ball(seed):
    # the robot itself round a ball at one distance (the orbit probe of Mov = 0): no ball
    # is captured or pushed on the way
    rng = np.random.default_rng(seed)
    s = initial(P, rng)
    ball = int(rng.integers(1, 4))
    rel = s.robot[:2] - s.balls[ball - 1]
    dist = float(np.clip(np.hypot(*rel), 300.0, 900.0))
    tried = 0
    for turn in (0.8, -0.8, 1.5, -1.5):
        goal = Approach(ball, dist, math.atan2(rel[1], rel[0]) + turn)
        spot = bearing_spot(s, goal, P)
        if spot is None:
            continue
        tried += 1
        final = _run(s, goal)
        r = final.robot[:2] - final.balls[ball - 1]
        assert abs(np.hypot(*r) - dist) < TU.distance_tolerance
        there = spot - s.balls[ball - 1]
        off = math.atan2(r[1], r[0]) - math.atan2(there[1], there[0])
        assert abs(math.remainder(off, 2 * math.pi)) < TU.bearing_tolerance
        assert final.held == 0
        assert np.allclose(final.balls, s.balls)
    if not tried:
        pytest.skip("no free spot at any of the bearings tried")


def test_approach_to_a_bearing_with_no_free_spot_fails():
    s = WorldState(robot=[1500.0, 1500.0, 0.0],
                   balls=[[1500.0, 200.0], [2500, 2500], [600, 600]], held=0)
    goal = Approach(1, 400.0, -math.pi / 2)   # the robot would stand in the wall
    assert bearing_spot(s, goal, P) is None
    assert status(s, goal, P) is GoalStatus.FAILED
    with pytest.raises(ValueError, match="bearing"):
        Approach(1, 300.0, float("inf"))
    with pytest.raises(ValueError, match="bearing"):
        bearing_spot(s, Approach(1, 300.0), P)


@pytest.mark.parametrize("speed_limit", [math.inf, 150.0, 80.0])
def test_a_held_ball_swings_no_faster_than_the_robot_may_drive(speed_limit):
    """Turning with a ball in the ring moves it at turn * ring_distance: capped at the
    driving speed limit (and the robot's top speed), so a teacher can follow it."""
    tuning = Tuning(speed_limit=speed_limit)
    cap = min(speed_limit, P.max_speed) / P.ring_distance
    s = initial(P, np.random.default_rng(5), held=1)
    behind = s.balls[1] - s.robot[:2]          # another ball, to face with the held one
    s = WorldState(robot=[*s.robot[:2], math.atan2(behind[1], behind[0]) + math.pi],
                   balls=s.balls, held=1)
    _, action = plan(s, Face(2), P, tuning)
    assert cap < P.max_turn_rate
    assert abs(action.turn) == pytest.approx(cap)
    empty = WorldState(robot=s.robot, balls=s.balls, held=0)
    _, free = plan(empty, Face(2), P, tuning)
    assert abs(free.turn) > cap                  # an empty ring turns at the robot's rate
