"""Issue 11's accuracy targets, on videos of a simulated session filmed by the synthetic camera.

A scripted session (the robot picks up ball 1 and carries it) is filmed with
:func:`bayesteach.camera.render.render_video` (a tilted camera, blur, noise, hands over a
ball, over the robot and over a floor marker), written as an MJPG video, and tracked with
:func:`bayesteach.camera.video.track_video`. Targets (issue 11, "Done when"): robot position
error median <= 10 mm (p95 <= 25), heading <= 2 deg (p95 <= 5), balls <= 15 mm (p95 <= 30)
where visible, ``held`` right on >= 98 % of frames; occlusion flags right.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesteach.camera.render import (
    ImageEffects,
    Occluder,
    PinholeCamera,
    SyntheticCamera,
    render_video,
)
from bayesteach.camera.room import Room
from bayesteach.camera.video import track_video
from bayesteach.session import StateEvent

FPS = 15.0   # 20 s filmed: 300 frames


@pytest.fixture(scope="module")
def world_states():
    """20 s of a scripted session (the controller, no learning: the scenario must not move
    whenever a task model's choices do): the robot captures ball 1, carries it to 305 mm
    from ball 2, puts it down, takes ball 3 to ball 1 and drives on; states at 5 Hz.
    (Under the heaviest blur the robot's marker is lost at some headings: on this room's
    seed 1 the same script loses it in 153 of 300 frames.)"""
    from bayesteach.world import WorldParams, initial, observe
    from bayesteach.world.controller import Approach, Capture, Carry, Release, execute

    params = WorldParams()
    state = initial(params, np.random.default_rng(3))
    seen: dict[int, object] = {}

    def record(s) -> None:
        seen.setdefault(round(s.t * 5), observe(s, params))
    for goal in (Capture(1), Carry(2, 305.0), Release(), Approach(3, 400.0), Capture(3),
                 Carry(1, 600.0), Release(), Approach(2, 500.0)):
        state, _ = execute(state, goal, params, on_step=record)
    ticks = sorted(k for k in seen if k <= 20 * 5)
    states = [StateEvent(k / 5, seen[k]) for k in ticks]
    held = [e.snapshot.held for e in states]
    # the scenario needs the robot carrying a ball for a good part of the window
    assert len(states) == 101 and sum(h != 0 for h in held) >= 20 and held.count(0) >= 20
    return states


def _film(states, tmp_path, marker_height, tilt, seed, blur=0.8, noise=4.0):
    room = Room(robot_marker_height_mm=marker_height)
    cam = SyntheticCamera(room, PinholeCamera.overhead(room, tilt_deg=tilt),
                          rng=np.random.default_rng(seed),
                          effects=ImageEffects(blur_sigma=blur, noise_sigma=noise))
    s = {round(e.t * 5): e.snapshot for e in states}
    ball3 = s[20].balls[2]
    robot = s[60].robot
    hands = [
        (4.0, 6.0, Occluder(tuple(ball3), radius_mm=160.0)),                  # over ball 3
        (12.0, 13.0, Occluder(tuple(robot[:2]), radius_mm=150.0, arm_heading=-1.0)),
        (15.0, 16.0, Occluder((room.width + 150.0, -150.0), radius_mm=200.0)),  # marker 1
    ]
    path = tmp_path / f"room_{marker_height:g}_{tilt:g}.avi"
    truth = render_video(states, path, cam, fps=FPS, rng=np.random.default_rng(seed + 1),
                         occluders=hands)
    return room, path, truth


def _spec_held(truth, room):
    """camera.md's ``held`` of the true positions: the ball within the capture radius of the
    ring point, the nearest (the simulator's own flag changes only at its 5 Hz states)."""
    th = truth.robot[:, 2]
    ring = truth.robot[:, :2] + room.ring_distance * np.column_stack([np.cos(th), np.sin(th)])
    d = np.linalg.norm(truth.balls - ring[:, None, :], axis=2)
    j = np.argmin(d, axis=1)
    return np.where(d[np.arange(len(j)), j] <= room.capture_radius, j + 1, 0)


def _errors(session, truth):
    tracked = session.states
    assert len(tracked) == len(truth)  # every frame tracked (the first frame shows all)
    robot = np.array([e.snapshot.robot for e in tracked])
    balls = np.array([e.snapshot.balls for e in tracked])
    held = np.array([e.snapshot.held for e in tracked])
    pos = np.hypot(*(robot[:, :2] - truth.robot[:, :2]).T)
    head = np.degrees(np.abs((robot[:, 2] - truth.robot[:, 2] + math.pi) % (2 * math.pi)
                             - math.pi))
    ball = np.hypot(*(balls - truth.balls).transpose(2, 0, 1))
    return pos, head, ball, held


@pytest.mark.parametrize(("marker_height", "tilt", "blur", "noise"),
                         [(0.0, 20.0, 0.8, 4.0), (90.0, 25.0, 0.8, 4.0),
                          (90.0, 25.0, 1.5, 8.0)])
def test_accuracy_on_rendered_video(world_states, tmp_path, marker_height, tilt, blur, noise):
    room, path, truth = _film(world_states, tmp_path, marker_height, tilt, seed=7, blur=blur,
                              noise=noise)
    session, diag = track_video(path, room)
    assert diag.skipped == {}
    # the robot is found in every frame but those under the hand (15), and a few at most
    # (its marker is ~20 px across: at some headings, under noise, a frame misses it; 6 of
    # the 285 others on this session's path, more when the blur is heavy)
    assert 15 <= diag.robot_occluded <= (25 if blur < 1 else 35)
    pos, head, ball, held = _errors(session, truth)
    robot_seen = ~((truth.t - truth.t[0] >= 12.0) & (truth.t - truth.t[0] < 13.0))
    p = pos[robot_seen]
    h = head[robot_seen]
    visible = truth.ball_visible >= 0.999
    b = ball[visible]
    assert np.median(p) <= 10 and np.percentile(p, 95) <= 25, (np.median(p), np.max(p))
    assert np.median(h) <= 2 and np.percentile(h, 95) <= 5, (np.median(h), np.max(h))
    assert np.median(b) <= 15 and np.percentile(b, 95) <= 30, (np.median(b), np.max(b))
    assert np.mean(held == _spec_held(truth, room)) >= 0.98
    assert diag.parallax == "estimated"


def test_occlusion_flags(world_states, tmp_path):
    from bayesteach.camera.source import VideoSource
    from bayesteach.camera.tracker import Tracker

    room, path, truth = _film(world_states, tmp_path, 0.0, 20.0, seed=11)
    tracker = Tracker(room)
    flags = []
    for k, (t, frame) in enumerate(VideoSource(path)):
        tf = tracker.track(frame, t)
        flags.append((tf.robot_seen, tf.balls_seen.copy(), tf.homography_fresh,
                      tf.floor_markers_seen))
        assert t == pytest.approx(k / FPS, abs=1e-6)
    tv = truth.t - truth.t[0]
    robot_seen = np.array([f[0] for f in flags])
    balls_seen = np.array([f[1] for f in flags])
    fresh = np.array([f[2] for f in flags])
    hand_on_robot = (tv >= 12.0) & (tv < 13.0)
    hand_on_marker = (tv >= 15.0) & (tv < 16.0)
    assert not robot_seen[hand_on_robot].any()
    assert robot_seen[~hand_on_robot].mean() >= 0.97    # the ~20 px marker: see above
    assert not fresh[hand_on_marker].any() and fresh[~hand_on_marker].all()
    assert all(1 not in f[3] for f, m in zip(flags, hand_on_marker, strict=True) if m)
    hidden = truth.ball_visible == 0.0
    clear = truth.ball_visible >= 0.999
    assert hidden[:, 2].sum() >= 20  # the hand over ball 3 hides it for frames
    assert not balls_seen[hidden].any()
    assert balls_seen[clear].mean() >= 0.99


def test_distorted_lens_with_its_calibration(world_states, tmp_path):
    from bayesteach.camera.calibration import Calibration

    room = Room(robot_marker_height_mm=90.0)
    cam = SyntheticCamera(room, PinholeCamera.overhead(room, tilt_deg=20.0,
                                                       dist_coeffs=(-0.12, 0.02, 0.0, 0.0)),
                          rng=np.random.default_rng(3),
                          effects=ImageEffects(blur_sigma=0.8, noise_sigma=4.0))
    states = [e for e in world_states if e.t <= 8.0]
    path = tmp_path / "distorted.avi"
    truth = render_video(states, path, cam, fps=FPS, rng=np.random.default_rng(4))
    cal = Calibration(camera_matrix=cam.camera_matrix, dist_coeffs=cam.dist_coeffs,
                      image_size=(cam.width, cam.height))
    session, diag = track_video(path, room, calibration=cal)
    assert diag.parallax == "calibration" and diag.skipped == {}
    pos, head, ball, held = _errors(session, truth)
    assert np.median(pos) <= 10 and np.percentile(pos, 95) <= 25
    assert np.median(head) <= 2 and np.percentile(head, 95) <= 5
    b = ball[truth.ball_visible >= 0.999]
    assert np.median(b) <= 15 and np.percentile(b, 95) <= 30
    assert np.mean(held == _spec_held(truth, room)) >= 0.98
    # the same video without the calibration: the lens bends the floor, errors grow
    plain, _ = track_video(path, room)
    pos2, _, ball2, _ = _errors(plain, truth)
    assert np.median(ball2) > 2 * np.median(ball)
