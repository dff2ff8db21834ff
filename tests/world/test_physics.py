"""The ball-room physics: parameters, layout, kinematics, contacts, ring, camera."""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bayesteach.snapshot import Snapshot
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
    wrap_angle,
)

from .conftest import assert_valid

log = logging.getLogger(__name__)
P = WorldParams()
INSTANT = WorldParams(max_accel=None, max_turn_accel=None)


def run(state, action, params, n):
    for _ in range(n):
        state = transition(state, action, params)
    return state


# ---------------------------------------------------------------- parameters


def test_defaults_match_the_paper_platform():
    assert P.robot_radius * 2 == pytest.approx(127.0)  # five inches across
    assert P.n_balls == 3
    assert (P.room_width, P.room_height, P.ball_radius) == (3000.0, 3000.0, 35.0)
    assert P.max_speed == 300.0 and P.max_turn_rate == pytest.approx(math.pi)
    assert P.dt == 0.05 and P.ring_distance == pytest.approx(98.5)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("room_width", 0.0),
        ("room_height", 100.0),  # smaller than 4 ring distances
        ("n_balls", 1),
        ("n_balls", 2.5),
        ("robot_radius", -1.0),
        ("ball_radius", float("nan")),
        ("max_speed", 0.0),
        ("max_speed", 1000.0),  # max_speed * dt > ball_radius
        ("max_turn_rate", float("inf")),
        ("max_accel", -5.0),
        ("max_turn_accel", 0.0),
        ("capture_radius", 0.0),
        ("capture_radius", 120.0),
        ("dt", 0.0),
        ("camera_noise_mm", -0.1),
        ("camera_noise_rad", -0.1),
        ("layout_margin", -1.0),
    ],
)
def test_bad_parameter_is_named(name, value):
    with pytest.raises(ValueError, match=name):
        WorldParams(**{name: value})


def test_optional_limits_accept_none():
    p = WorldParams(max_accel=None, max_turn_accel=None)
    assert p.max_accel is None and p.max_turn_accel is None


# ---------------------------------------------------------------- geometry


@pytest.mark.parametrize(
    ("angle", "expected"),
    [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
     (2 * math.pi, 0.0), (-1.5 * math.pi, 0.5 * math.pi), (0.5, 0.5), (-0.5, -0.5)],
)  # fmt: skip
def test_wrap_angle_golden(angle, expected):
    assert wrap_angle(angle) == pytest.approx(expected, abs=1e-12)


def test_wrap_angle_range_on_arrays():
    a = np.random.default_rng(0).uniform(-50, 50, 10_000)
    w = wrap_angle(a)
    assert w.shape == a.shape
    assert (w > -np.pi).all() and (w <= np.pi).all()
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-9)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-9)


def test_distances_and_bearings_golden():
    snap = Snapshot([1000.0, 1000.0, math.pi / 2], [[1000, 1500], [1600, 1000], [400, 1000]], 0)
    np.testing.assert_allclose(distances(snap), [500.0, 600.0, 600.0])
    np.testing.assert_allclose(bearings(snap), [0.0, -math.pi / 2, math.pi / 2], atol=1e-12)
    state = WorldState(robot=snap.robot, balls=snap.balls)
    np.testing.assert_allclose(bearings(state), bearings(snap))
    behind = Snapshot([0.0, 0.0, 0.0], [[-100.0, 0.0]], 0)
    assert bearings(behind)[0] == pytest.approx(math.pi)  # (-pi, pi]: pi, never -pi


def test_ring_point_is_ahead_at_ring_distance():
    np.testing.assert_allclose(ring_point([100.0, 200.0, math.pi / 2], P), [100.0, 298.5])


# ---------------------------------------------------------------- initial


@pytest.mark.parametrize("seed", range(20))
def test_random_layout_is_valid_and_keeps_margins(seed):
    s = initial(P, np.random.default_rng(seed))
    assert_valid(s, P)
    m, r = P.layout_margin, P.ball_radius
    assert s.held == 0 and s.t == 0.0 and s.speed == 0.0
    assert (distances(s) >= P.ring_distance + m).all()
    assert (s.balls >= r + m).all() and (s.balls <= P.room_width - r - m).all()
    i, j = np.triu_indices(3, 1)
    assert (np.hypot(*(s.balls[i] - s.balls[j]).T) >= 2 * r + m).all()


def test_random_layout_is_seeded():
    a, b = initial(P, np.random.default_rng(7)), initial(P, np.random.default_rng(7))
    c = initial(P, np.random.default_rng(8))
    assert np.array_equal(a.robot, b.robot) and np.array_equal(a.balls, b.balls)
    assert not np.array_equal(a.balls, c.balls)


def test_given_layout_is_used_and_not_mutated():
    balls = np.array([[500.0, 500.0], [1500.0, 1500.0], [2500.0, 600.0]])
    s = initial(P, None, robot=[1000.0, 1000.0, 0.0], balls=balls, held=2)
    np.testing.assert_allclose(s.balls[1], [1098.5, 1000.0])
    assert balls[1, 0] == 1500.0  # caller's array untouched
    assert s.held == 2 and not s.balls.flags.writeable
    assert_valid(s, P)


@pytest.mark.parametrize(
    ("robot", "balls", "message"),
    [
        ([30.0, 1000.0, 0.0], None, "robot"),
        ([1000.0, 1000.0, 0.0], [[1050.0, 1000.0], [500, 500], [2000, 2000]], "ball 1 overlaps"),
        ([1000.0, 1000.0, 0.0], [[500, 500], [550, 500], [2000, 2000]], "balls 1 and 2"),
        ([1000.0, 1000.0, 0.0], [[500, 500], [2990, 500], [2000, 2000]], "ball 2"),
        ([1000.0, 1000.0, 0.0], [[500, 500], [2000, 2000]], "shape"),
    ],
)
def test_given_layout_is_validated(robot, balls, message):
    with pytest.raises(ValueError, match=message):
        initial(P, np.random.default_rng(0), robot=robot, balls=balls)


def test_rng_required_for_random_parts():
    with pytest.raises(ValueError, match="rng"):
        initial(P, None, robot=[1000.0, 1000.0, 0.0])


# ---------------------------------------------------------------- kinematics


def test_straight_line_and_turn_without_acceleration_limits():
    corners = [[500, 2500], [2500, 2500], [2500, 500]]
    s = initial(INSTANT, None, robot=[1000.0, 1000.0, 0.0], balls=corners)
    s2 = run(s, Action(200.0, 0.0), INSTANT, 10)  # 0.5 s at 200 mm/s
    np.testing.assert_allclose(s2.robot, [1100.0, 1000.0, 0.0], atol=1e-9)
    assert s2.t == pytest.approx(0.5)
    s3 = run(s, Action(0.0, 1.0), INSTANT, 10)
    np.testing.assert_allclose(s3.robot, [1000.0, 1000.0, 0.5], atol=1e-12)


def test_commands_are_clipped_and_slewed():
    corners = [[500, 2500], [2500, 2500], [2500, 500]]
    s = initial(P, None, robot=[1500.0, 1500.0, 0.0], balls=corners)
    s1 = transition(s, Action(1e6, -1e6), P)
    assert s1.speed == pytest.approx(P.max_accel * P.dt)  # 30 mm/s after one step
    assert s1.turn_rate == pytest.approx(-P.max_turn_accel * P.dt)
    s20 = run(s, Action(1e6, -1e6), P, 20)
    assert s20.speed == P.max_speed and s20.turn_rate == -P.max_turn_rate


def test_robot_stops_at_the_wall():
    s = initial(P, None, robot=[2800.0, 1500.0, 0.0], balls=[[500, 2500], [500, 500], [1000, 500]])
    s = run(s, Action(300.0, 0.0), P, 40)
    assert s.robot[0] == pytest.approx(P.room_width - P.robot_radius)


def test_state_is_not_mutated():
    s = initial(P, np.random.default_rng(3))
    robot, balls = s.robot.copy(), s.balls.copy()
    run(s, Action(300.0, 1.0), P, 50)
    assert np.array_equal(s.robot, robot) and np.array_equal(s.balls, balls)


# ---------------------------------------------------------------- ring and contacts

BALLS = [[1400.0, 1000.0], [2500.0, 2500.0], [2500.0, 500.0]]


def _facing_ball_1(params=P, **kw):
    return initial(params, None, robot=[1000.0, 1000.0, 0.0], balls=BALLS, **kw)


def test_capture_when_the_ball_enters_the_ring():
    s = _facing_ball_1()
    steps = 0
    while not s.held:
        prev = s
        s = transition(s, Action(200.0, 0.0), P)
        steps += 1
        assert steps < 200
    assert s.held == 1
    # captured within capture_radius of the ring point, before the body touched it
    assert np.hypot(*(prev.balls[0] - ring_point(s.robot, P))) < P.capture_radius + 10.0
    assert distances(prev)[0] > P.ring_distance
    np.testing.assert_allclose(s.balls[0], ring_point(s.robot, P))


def test_held_ball_follows_the_ring_and_pushes_others():
    s = _facing_ball_1(held=1)
    for a in (Action(300.0, 1.5), Action(-200.0, -2.0), Action(250.0, 0.0)):
        for _ in range(40):
            s = transition(s, a, P)
            assert s.held == 1
            np.testing.assert_allclose(s.balls[0], ring_point(s.robot, P), atol=1e-9)
            assert_valid(s, P)
    # ball 2 straight ahead of a robot carrying ball 1 is pushed, not captured
    s = initial(P, None, robot=[1000.0, 1000.0, 0.0], balls=[[0, 0], [1300, 1000], [2500, 500]],
                held=1)
    s = run(s, Action(200.0, 0.0), P, 60)
    assert s.held == 1 and s.balls[1, 0] > 1300.0
    assert_valid(s, P)


def test_release_is_not_recaptured_until_it_left_the_ring():
    s = _facing_ball_1(held=1)
    spot = s.balls[0].copy()
    s = transition(s, Action(0.0, 0.0, release=True), P)
    assert s.held == 0 and s.released == 1
    np.testing.assert_allclose(s.balls[0], spot)  # dropped at the ring point
    # driving on pushes the released ball instead of taking it back
    pushed = run(s, Action(150.0, 0.0), P, 20)
    assert pushed.held == 0 and pushed.balls[0, 0] > spot[0] + 50
    assert_valid(pushed, P)
    # backing off clears the flag; driving in again captures it
    s = run(s, Action(-150.0, 0.0), P, 10)
    assert s.released == 0 and s.held == 0
    s = run(s, Action(150.0, 0.0), P, 20)
    assert s.held == 1


def test_release_without_a_ball_is_a_no_op():
    s = _facing_ball_1()
    s2 = transition(s, Action(0.0, 0.0, release=True), P)
    assert s2.held == 0 and s2.released == 0


def test_body_pushes_a_ball_outside_the_ring_opening():
    # lateral offset 70 mm: outside the capture radius, inside the body's sweep
    balls = [[1300.0, 1070.0], [2500, 2500], [2500, 500]]
    s = initial(P, None, robot=[1000.0, 1000.0, 0.0], balls=balls)
    s = run(s, Action(250.0, 0.0), P, 40)
    assert s.held == 0
    assert s.balls[0, 1] > 1070.0  # pushed sideways
    assert_valid(s, P)


def test_ball_jammed_against_a_wall_stalls_the_robot():
    r = P.ball_radius
    # back to the wall, ball 1 between the robot's back and the wall: reversing jams it
    s = initial(INSTANT, None, robot=[1000.0, 2800.0, -math.pi / 2],
                balls=[[1000.0, 3000.0 - r], [500, 500], [2500, 500]])  # fmt: skip
    s = run(s, Action(-300.0, 0.0), INSTANT, 30)
    assert_valid(s, INSTANT)
    assert s.speed == 0.0 and s.held == 0  # stalled
    np.testing.assert_allclose(s.balls[0], [1000.0, 3000.0 - r])  # the wall holds the ball
    # it stops at most a quarter step short of touching (the last motion fraction tried)
    short = 3000.0 - r - P.ring_distance - s.robot[1]
    assert 0.0 <= short <= P.max_speed * P.dt / 4


# ---------------------------------------------------------------- invariants (hypothesis)

SEGMENTS = st.lists(
    st.tuples(
        st.floats(-450.0, 450.0), st.floats(-5.0, 5.0), st.booleans(), st.integers(1, 40)
    ),
    min_size=1,
    max_size=20,
)
SMALL = WorldParams(room_width=600.0, room_height=600.0, layout_margin=5.0)


FIVE = WorldParams(room_width=900.0, room_height=700.0, n_balls=5, layout_margin=5.0)


@pytest.mark.parametrize("params", [SMALL, FIVE, P], ids=["small", "five-balls", "default"])
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), segments=SEGMENTS)
def test_invariants_under_random_actions(params, seed, segments):
    s = initial(params, np.random.default_rng(seed))
    L, dt = params.ring_distance, params.dt
    for speed, turn, release, repeat in segments:
        a = Action(speed, turn, release and repeat % 3 == 0)
        for _ in range(repeat):
            prev = s
            s = transition(s, a, params)
            assert_valid(s, params)
            step = np.hypot(*(s.robot[:2] - prev.robot[:2]))
            # only a held ball against a wall (or a capture next to one) moves the robot further
            extra = L * params.max_turn_rate * dt + params.capture_radius if s.held else 0.0
            assert step <= params.max_speed * dt + extra + 1e-9
            assert s.t == pytest.approx(prev.t + dt)


# ---------------------------------------------------------------- camera


def test_observe_without_noise_is_exact():
    s = initial(P, np.random.default_rng(1), held=2)
    snap = observe(s, P)
    assert snap == Snapshot(s.robot, s.balls, 2)
    assert observe(s, WorldParams(camera_noise_mm=0.0), np.random.default_rng(0)) == snap


def test_observe_noise_has_the_configured_standard_deviation():
    p = WorldParams(camera_noise_mm=8.0, camera_noise_rad=0.05)
    s = initial(p, None, robot=[1500.0, 1500.0, 3.1], balls=[[500, 500], [2500, 2500], [600, 2400]])
    rng = np.random.default_rng(2024)
    n = 4000
    robots = np.empty((n, 3))
    balls = np.empty((n, 3, 2))
    for k in range(n):
        snap = observe(s, p, rng)
        robots[k], balls[k] = snap.robot, snap.balls
        assert snap.held == s.held
    pos_err = np.concatenate([(robots[:, :2] - s.robot[:2]).ravel(), (balls - s.balls).ravel()])
    head_err = wrap_angle(robots[:, 2] - s.robot[2])  # heading 3.1 wraps past pi
    # sample sd of n draws has relative standard error 1 / sqrt(2 n): well inside 5 %
    assert pos_err.std() == pytest.approx(8.0, rel=0.03)
    assert head_err.std() == pytest.approx(0.05, rel=0.05)
    assert abs(pos_err.mean()) < 4 * 8.0 / math.sqrt(pos_err.size)
    assert abs(head_err.mean()) < 4 * 0.05 / math.sqrt(n)
    assert (robots[:, 2] > -np.pi).all() and (robots[:, 2] <= np.pi).all()


def test_observe_is_seeded():
    p = WorldParams(camera_noise_mm=5.0, camera_noise_rad=0.02)
    s = initial(p, np.random.default_rng(0))
    a = observe(s, p, np.random.default_rng(9))
    b = observe(s, p, np.random.default_rng(9))
    assert a == b and a != observe(s, p)


# ---------------------------------------------------------------- speed


def test_throughput():
    """Log simulated steps per wall-second (no timing assertion)."""
    rng = np.random.default_rng(0)
    rates = {}
    for label, params in (("default room", P), ("cramped room", SMALL)):
        s = initial(params, rng)
        actions = [Action(rng.uniform(-300, 300), rng.uniform(-3, 3), rng.random() < 0.02)
                   for _ in range(200)]  # fmt: skip
        n = 20_000
        t0 = time.perf_counter()
        for k in range(n):
            s = transition(s, actions[(k // 25) % len(actions)], params)
        rates[label] = n / (time.perf_counter() - t0)
        assert s.t == pytest.approx(n * params.dt)
    log.warning("physics throughput (steps/s): %s", {k: round(v) for k, v in rates.items()})
