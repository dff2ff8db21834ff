"""The teaching loop's platforms: the simulated room and a camera with a robot driver.

The camera platform, given a camera that sees the simulated world exactly and the simulated
robot as its driver, must record the very session the simulated room records: the loop's
decisions cannot depend on which platform carries them out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from bayesteach.camera.tracker import TrackingError
from bayesteach.robot.sim import SimDriver
from bayesteach.session import session_lines
from bayesteach.snapshot import Snapshot
from bayesteach.task import Task
from bayesteach.teaching.loop import TeachingLoop
from bayesteach.teaching.platform import CameraPlatform, Platform, SimPlatform
from bayesteach.teaching.teachers import TEACHERS
from bayesteach.world.physics import STOP, WorldParams, initial, observe

WP = WorldParams()


@dataclass(frozen=True)
class _Seen:
    t: float
    snapshot: Snapshot
    robot_seen: bool = True


class _ExactCamera:
    """Frames that are the simulated world itself, one physics step apart."""

    def __init__(self, driver: SimDriver, blind: set[int] = frozenset()) -> None:
        self.driver, self.blind, self.n = driver, blind, 0

    def __iter__(self):
        yield self.driver.world.t, self.driver.world
        while True:
            self.n += 1
            w = self.driver.advance()
            yield w.t, (None if self.n in self.blind else w)


class _ExactTracker:
    def __init__(self, hidden: set[int] = frozenset()) -> None:
        self.hidden, self.n = hidden, -1

    def track(self, frame, t):
        self.n += 1
        if self.n in self.hidden:   # seen before, not now: the last pose, flagged
            return _Seen(t, self.last.snapshot, robot_seen=False)
        if frame is None:
            raise TrackingError(t, "robot_never_seen", "robot not seen")
        self.last = _Seen(t, observe(frame, WP))
        return self.last


def _teach(loop: TeachingLoop, seed: int, seconds: float = 40.0) -> list[str]:
    teacher = TEACHERS["shaping"](Task(1, 2, 400.0), np.random.default_rng(seed))
    while loop.t < seconds and not teacher.satisfied:
        loop.step()
        if teacher.observe(loop.t, observe(loop.world, WP)):
            loop.press()
    return session_lines(loop.finish())


@pytest.mark.parametrize("seed", [0, 1])
def test_camera_platform_with_an_exact_camera_records_the_simulated_session(seed):
    world = initial(WP, np.random.default_rng(seed))
    sim = TeachingLoop(world, WP, np.random.default_rng(seed))
    driver = SimDriver(world, WP)
    cam = CameraPlatform(_ExactCamera(driver), _ExactTracker(), driver, WP)
    via_camera = TeachingLoop(None, WP, np.random.default_rng(seed), platform=cam)
    assert isinstance(sim.platform, SimPlatform) and isinstance(cam, Platform)
    a, b = _teach(sim, seed), _teach(via_camera, seed)
    assert len(a) > 100
    assert a == b


def test_frames_the_tracker_cannot_read_are_skipped_with_the_robot_stopped():
    world = initial(WP, np.random.default_rng(3))
    driver = SimDriver(world, WP)
    cam = CameraPlatform(_ExactCamera(driver, blind={2, 3}), _ExactTracker(), driver, WP)
    loop = TeachingLoop(None, WP, np.random.default_rng(3), platform=cam)
    for _ in range(5):
        loop.step()
    assert cam.skipped == 2
    # the time jumps over the skipped frames: 5 control periods of dt plus 2 skipped
    assert loop.t == pytest.approx(7 * WP.dt)


def test_a_camera_that_never_sees_the_robot_gives_up_with_the_trackers_error():
    world = initial(WP, np.random.default_rng(4))
    driver = SimDriver(world, WP)
    cam = CameraPlatform(_ExactCamera(driver, blind=set(range(1, 10))), _ExactTracker(),
                         driver, WP, max_skipped=5)
    with pytest.raises(TrackingError, match="robot not seen"):
        cam.act(STOP)


def test_camera_platform_rejects_a_bad_skip_limit():
    world = initial(WP, np.random.default_rng(4))
    driver = SimDriver(world, WP)
    with pytest.raises(ValueError, match="max_skipped"):
        CameraPlatform(_ExactCamera(driver), _ExactTracker(), driver, WP, max_skipped=-1)


def test_loop_needs_a_world_or_a_platform():
    with pytest.raises(ValueError, match="world is required"):
        TeachingLoop(None, WP, np.random.default_rng(0))


def test_a_robot_hidden_longer_than_blind_stop_s_is_stopped():
    world = initial(WP, np.random.default_rng(5))
    driver = SimDriver(world, WP)
    hidden = set(range(3, 40))
    cam = CameraPlatform(_ExactCamera(driver), _ExactTracker(hidden), driver, WP,
                         blind_stop_s=0.3)
    loop = TeachingLoop(None, WP, np.random.default_rng(5), platform=cam)
    for _ in range(30):
        loop.step()
    # hidden from frame 3 (t = 0.15 s): the commands stop after 0.3 s, the robot comes to
    # rest within its deceleration and stays there
    assert driver.world.speed == 0.0 and driver.world.turn_rate == 0.0
    for _ in range(15):
        loop.step()
    assert driver.world.speed != 0.0 or driver.world.turn_rate != 0.0  # seen again: moves


def test_a_press_past_the_engines_memory_cap_is_refused_before_it_is_recorded():
    # with its type histories kept, the progress model takes about 1.4 MB a signal in the
    # collapsed engine: a cap of a few signals' worth is reached in a few presses; the refused
    # press leaves no trace
    from bayesteach.inference import MemoryCapExceeded
    from bayesteach.models import DEFAULT_MODEL
    from bayesteach.replay import infer_session

    world = initial(WP, np.random.default_rng(6))
    loop = TeachingLoop(world, WP, np.random.default_rng(6),
                        engine_options={"memory_cap_bytes": 12 * 2**20,
                                        "keep_type_history": True})
    accepted = 0
    with pytest.raises(MemoryCapExceeded, match="signal"):
        for _ in range(50):
            loop.step()
            loop.press()
            accepted += 1
    assert 1 <= accepted < 50
    session = loop.finish()
    assert len(session.signals()) == accepted == len(loop.reports)
    again = infer_session(session, model_name=DEFAULT_MODEL)
    assert [r.to_json() for r in again.signals] == [r.to_json() for r in loop.reports]
