"""The ``glance`` teacher (teaching/glance.py): other press mechanics than the other teachers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesteach.teaching.glance import DOUBLE_TAP, STRAY, GlanceParams, GlanceTeacher
from bayesteach.teaching.teachers import (
    AT_TARGET,
    CAPTURED_MOV,
    CLOSER_TO_TARGET,
    FACED_MOV,
    FACED_WRT,
    ShapingTeacher,
)
from test_teachers import (
    D_TARGET,
    DEMO,
    DT,
    RING,
    START,
    TASK,
    Script,
    _holding_at_target,
    frame_at,
    heading_to,
    run,
)

#: no stray presses, no double taps, no silence, never satisfied: every press is deserved
TIDY = GlanceParams(stray_per_glance=0.0, p_double=0.0, p_improve=1.0, p_face=1.0,
                    p_capture=1.0, finals_to_stop=10**6, patience_s=1e9)


def test_glances_and_repeats_at_the_target():
    frames = _holding_at_target(60.0)
    teacher = GlanceTeacher(TASK, np.random.default_rng(1), TIDY)
    run(teacher, frames)
    t_in = next(k for k, f in enumerate(frames) if TASK.achieved(f, 45.0)) * DT
    finals = [p for p in teacher.records if p.reason == AT_TARGET]
    glances = (frames.__len__() * DT - t_in) / 0.5
    # 0.35 per glance, every glance at the target: Binomial(~120, 0.35), 4.5 sd
    assert abs(len(finals) - 0.35 * glances) < 4.5 * math.sqrt(glances * 0.35 * 0.65)
    for p in finals:
        assert TASK.achieved(frame_at(frames, p.decided_at), 45.0)
        assert 0.15 - 1e-9 <= p.t - p.decided_at <= 3.0 + DT
    # judged at the glances only (every 0.5 s from the first step); the capture at once
    judged = np.array([p.decided_at for p in teacher.records if p.reason != CAPTURED_MOV])
    assert np.abs(judged / 0.5 - np.round(judged / 0.5)).max() < 1e-6


def test_stops_after_its_finals():
    frames = _holding_at_target(60.0)
    teacher = GlanceTeacher(TASK, np.random.default_rng(2))
    run(teacher, frames)
    assert teacher.satisfied and not teacher.gave_up
    assert [r for _, r in teacher.log].count(AT_TARGET) == 3
    assert teacher.log[-1][1] == AT_TARGET and teacher.finished_at == teacher.presses[-1]


def _back_off_and_return() -> Script:
    """Ball 1 carried toward the target from ball 2, 400 mm back, then in again."""
    s = Script((*START, heading_to(np.array([2000.0, 2000.0]))))
    s.drive_to(s.ball(1), 6, stop_short=RING).capture(1).turn_to(s.ball(2), 2)
    s.drive_to(s.ball(2), 8, stop_short=D_TARGET + RING + 250.0)
    s.drive_to(s.ball(2), 4, stop_short=D_TARGET + RING + 650.0, backwards=True)
    s.drive_to(s.ball(2), 4, stop_short=D_TARGET + RING + 250.0)
    return s


def test_rewards_coming_back_where_shaping_does_not():
    s = _back_off_and_return()
    t_back = (len(s.frames) - 1) * DT - 4.0     # the return starts here
    glance = GlanceTeacher(TASK, np.random.default_rng(3), TIDY)
    run(glance, s.frames)
    assert any(p.reason == CLOSER_TO_TARGET and p.decided_at > t_back for p in glance.records)
    shaping = ShapingTeacher(TASK, np.random.default_rng(3))
    run(shaping, s.frames)
    assert not any(p.reason == CLOSER_TO_TARGET and p.decided_at > t_back + 0.1
                   for p in shaping.records)


def test_what_it_rewards_in_the_demo():
    teacher = GlanceTeacher(TASK, np.random.default_rng(4), TIDY)
    run(teacher, DEMO.frames)
    reasons = [r for _, r in teacher.log]
    assert reasons[0] == FACED_MOV and CAPTURED_MOV in reasons and AT_TARGET in reasons
    assert FACED_WRT not in reasons            # facing WRT is not rewarded by default
    wrt = GlanceTeacher(TASK, np.random.default_rng(4),
                        GlanceParams(**{**TIDY.__dict__, "face_wrt": True}))
    run(wrt, DEMO.frames)
    assert FACED_WRT in [r for _, r in wrt.log]


def test_stray_presses_and_double_taps():
    frames = Script((*START, heading_to(np.array([2000.0, 2000.0])) + math.pi)).wait(300).frames
    teacher = GlanceTeacher(TASK, np.random.default_rng(5),
                            GlanceParams(p_double=1.0, patience_s=1e9))
    run(teacher, frames)
    reasons = [r for _, r in teacher.log]
    n_stray = reasons.count(STRAY)
    assert abs(n_stray - 0.02 * 600) < 4.5 * math.sqrt(600 * 0.02 * 0.98)
    assert set(reasons) == {STRAY, DOUBLE_TAP}
    assert reasons.count(DOUBLE_TAP) >= n_stray - 2   # every press doubled (unless it piles)


@pytest.mark.parametrize("kwargs, name", [
    ({"p_target": 1.5}, "p_target"), ({"glance_s": 0.0}, "glance_s"),
    ({"finals_to_stop": 0}, "finals_to_stop"), ({"face_wrt": 1}, "face_wrt"),
    ({"face_on_deg": 40.0}, "face_on_deg"), ({"delay_min_s": 5.0}, "delay_min_s"),
])
def test_params_validation_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=f"GlanceParams.{name}"):
        GlanceParams(**kwargs)
