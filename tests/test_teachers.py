"""Simulated teachers driven by scripted snapshot sequences (no robot simulator).

Trajectories are built by interpolating the robot's pose in a 3000 x 3000 mm room with
balls 1..3; a held ball sits at the ring point, ``RING`` mm ahead of the robot's centre.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesteach.geometry import bearings, distances, wrap_angle
from bayesteach.snapshot import Snapshot
from bayesteach.teaching.teachers import (
    AT_TARGET,
    CAPTURED_MOV,
    CLOSER_TO_MOV,
    CLOSER_TO_TARGET,
    FACED_MOV,
    FACED_WRT,
    MISTAKE,
    REASONS,
    TEACHERS,
    FinalOnlyParams,
    FinalOnlyTeacher,
    NoisyParams,
    NoisyTeacher,
    ShapingParams,
    ShapingTeacher,
    Task,
    Teacher,
)

DT = 0.05
RING = 98.5           # robot centre to held ball centre (robot_radius + ball_radius)
BALLS = np.array([[2000.0, 2000.0], [800.0, 2400.0], [2400.0, 800.0]])
START = (1300.0, 1400.0)
D_TARGET = 305.0
TASK = Task(mov=1, wrt=2, distance_mm=D_TARGET)


class Script:
    """A scripted world: frame ``k`` is the snapshot at ``t = k * DT``."""

    def __init__(self, pose: tuple[float, float, float], held: int = 0) -> None:
        self.pose = np.array(pose, dtype=float)
        self.balls = BALLS.copy()
        self.held = held
        self.frames: list[Snapshot] = []
        self._emit()

    @property
    def t(self) -> float:
        return (len(self.frames) - 1) * DT

    def _emit(self) -> None:
        if self.held:
            h = self.pose[2]
            self.balls[self.held - 1] = self.pose[:2] + RING * np.array([math.cos(h),
                                                                          math.sin(h)])
        self.frames.append(Snapshot(self.pose.copy(), self.balls.copy(), self.held))

    def ball(self, j: int) -> np.ndarray:
        return self.balls[j - 1].copy()

    def wait(self, seconds: float) -> Script:
        for _ in range(round(seconds / DT)):
            self._emit()
        return self

    def turn_to(self, point: np.ndarray, seconds: float) -> Script:
        h0 = self.pose[2]
        dh = wrap_angle(math.atan2(point[1] - self.pose[1], point[0] - self.pose[0]) - h0)
        n = round(seconds / DT)
        for k in range(1, n + 1):
            self.pose[2] = wrap_angle(h0 + dh * k / n)
            self._emit()
        return self

    def drive_to(self, point: np.ndarray, seconds: float, stop_short: float = 0.0,
                 backwards: bool = False) -> Script:
        p0 = self.pose[:2].copy()
        u = (np.asarray(point) - p0) / np.linalg.norm(np.asarray(point) - p0)
        p1 = np.asarray(point) - stop_short * u
        self.pose[2] = math.atan2(-u[1], -u[0]) if backwards else math.atan2(u[1], u[0])
        n = round(seconds / DT)
        for k in range(1, n + 1):
            self.pose[:2] = p0 + (p1 - p0) * k / n
            self._emit()
        return self

    def capture(self, j: int) -> Script:
        self.held = j
        self._emit()
        return self

    def release(self) -> Script:
        self.held = 0
        self._emit()
        return self


def heading_to(point: np.ndarray, start=START) -> float:
    return math.atan2(point[1] - start[1], point[0] - start[0])


def demo(task_wrt: int = 2) -> Script:
    """Turn to ball 1, drive to it, capture it, carry it to D_TARGET from ball ``task_wrt``."""
    s = Script((*START, wrap_angle(heading_to(BALLS[0]) + math.pi)))
    s.wait(2).turn_to(s.ball(1), 3).drive_to(s.ball(1), 8, stop_short=RING)
    s.capture(1).wait(1).turn_to(s.ball(task_wrt), 3)
    s.drive_to(s.ball(task_wrt), 10, stop_short=D_TARGET + RING).wait(15)
    return s


DEMO = demo()


def run(teacher: Teacher, frames: list[Snapshot]) -> list[int]:
    """Feed every frame; return the indices of the frames at which a press landed."""
    landed = []
    for k, snap in enumerate(frames):
        if teacher.observe(k * DT, snap):
            landed.append(k)
    return landed


def frame_at(frames: list[Snapshot], t: float) -> Snapshot:
    return frames[round(t / DT)]


def phase_rank(reason: str) -> int:
    return {FACED_MOV: 0, CLOSER_TO_MOV: 0, CAPTURED_MOV: 1, FACED_WRT: 2,
            CLOSER_TO_TARGET: 2, AT_TARGET: 3}[reason]


# --------------------------------------------------------------------------------------
# Task
# --------------------------------------------------------------------------------------


def test_task_geometry_and_achieved():
    s = Script((*START, 0.0))
    snap = s.frames[0]
    assert TASK.separation(snap) == pytest.approx(np.hypot(*(BALLS[0] - BALLS[1])))
    assert Task(0, 2, 500.0).separation(snap) == pytest.approx(np.hypot(*(BALLS[1] - START)))
    end = DEMO.frames[-1]
    assert TASK.separation(end) == pytest.approx(D_TARGET)
    assert TASK.achieved(end, 30.0)
    assert not Task(3, 2, D_TARGET).achieved(end, 30.0)        # ball 3 is not held
    assert not Task(1, 2, D_TARGET + 31.0).achieved(end, 30.0)
    assert Task(1, 2, D_TARGET + 29.0).achieved(end, 30.0)
    assert not Task(0, 2, 500.0).achieved(end, 1e6)              # something is held


@pytest.mark.parametrize("kwargs, name", [
    ({"mov": 1, "wrt": 1, "distance_mm": 300.0}, "wrt"),
    ({"mov": 1, "wrt": 0, "distance_mm": 300.0}, "wrt"),
    ({"mov": -1, "wrt": 2, "distance_mm": 300.0}, "mov"),
    ({"mov": 1.0, "wrt": 2, "distance_mm": 300.0}, "mov"),
    ({"mov": 1, "wrt": 2, "distance_mm": 0.0}, "distance_mm"),
    ({"mov": 1, "wrt": 2, "distance_mm": float("nan")}, "distance_mm"),
])
def test_task_validation_names_the_field(kwargs, name):
    with pytest.raises(ValueError, match=rf"Task\.{name}"):
        Task(**kwargs)


def test_task_must_fit_the_world():
    snap = Script((*START, 0.0)).frames[0]
    with pytest.raises(ValueError, match="3 balls"):
        Task(1, 4, 300.0).separation(snap)
    teacher = ShapingTeacher(Task(4, 1, 300.0), np.random.default_rng(0))
    with pytest.raises(ValueError, match="3 balls"):
        teacher.observe(0.0, snap)


# --------------------------------------------------------------------------------------
# Shaping
# --------------------------------------------------------------------------------------


def test_shaping_demo_phases_in_order_and_satisfied():
    teacher = ShapingTeacher(TASK, np.random.default_rng(1))
    landed = run(teacher, DEMO.frames)
    reasons = [r for _, r in teacher.log]
    assert len(landed) == len(reasons) >= 8
    assert reasons[0] == FACED_MOV
    ranks = [phase_rank(r) for r in reasons]
    assert ranks == sorted(ranks), reasons
    assert reasons.count(CLOSER_TO_MOV) >= 2
    assert reasons.count(CAPTURED_MOV) == 1
    assert reasons.count(CLOSER_TO_TARGET) >= 2
    assert reasons[-2:] == [AT_TARGET, AT_TARGET] and reasons.count(AT_TARGET) == 2
    assert teacher.satisfied and not teacher.gave_up
    assert teacher.finished_at == teacher.presses[-1]
    # the two finals: the arrival, then one refractory period later (robot stays there)
    f1, f2 = (p for p in teacher.records if p.reason == AT_TARGET)
    assert f2.decided_at - f1.decided_at == pytest.approx(5.0, abs=DT / 2)
    # nothing after satisfied
    assert not any(teacher.observe(DEMO.t + 1 + k * DT, DEMO.frames[-1]) for k in range(100))
    assert teacher.presses[-1] < DEMO.t


def test_shaping_presses_match_what_the_teacher_saw():
    teacher = ShapingTeacher(TASK, np.random.default_rng(2))
    run(teacher, DEMO.frames)
    tol = math.radians(15.0)
    for p in teacher.records:
        snap = frame_at(DEMO.frames, p.decided_at)
        theta, d = bearings(snap), distances(snap)
        if p.reason == FACED_MOV:
            assert abs(theta[0]) < tol and snap.held == 0
        elif p.reason == FACED_WRT:
            assert abs(theta[1]) < tol and snap.held == 1
        elif p.reason == CLOSER_TO_MOV:
            assert snap.held == 0 and d[0] < 922.0 - 150.0
        elif p.reason == CAPTURED_MOV:
            assert snap.held == 1
        elif p.reason == CLOSER_TO_TARGET:
            assert snap.held == 1
        else:
            assert p.reason == AT_TARGET and TASK.achieved(snap, 30.0)
    # successive "closer" presses each show >= progress_mm of progress
    closer = [frame_at(DEMO.frames, p.decided_at) for p in teacher.records
              if p.reason == CLOSER_TO_MOV]
    d_mov = [distances(s)[0] for s in closer]
    assert all(a - b >= 150.0 - 1e-9 for a, b in zip(d_mov, d_mov[1:], strict=False))
    closer = [frame_at(DEMO.frames, p.decided_at) for p in teacher.records
              if p.reason == CLOSER_TO_TARGET]
    err = [abs(TASK.separation(s) - D_TARGET) for s in closer]
    assert all(a - b >= 150.0 - 1e-9 for a, b in zip(err, err[1:], strict=False))


def test_presses_lag_decisions_by_the_reaction_delay():
    params = ShapingParams(delay_median_s=0.4, delay_sigma=0.5)
    teacher = ShapingTeacher(TASK, np.random.default_rng(3), params)
    run(teacher, DEMO.frames)
    # the shaping teacher draws exactly one lognormal per decision, in order
    delays = np.random.default_rng(3).lognormal(math.log(0.4), 0.5, size=len(teacher.records))
    lags = np.array([p.t - p.decided_at for p in teacher.records])
    assert (lags >= delays - 1e-9).all() and (lags < delays + DT + 1e-9).all()
    assert len(set(np.round(lags, 6))) > 1          # not a constant
    # the first press: the decision is the first frame facing ball 1
    tol = math.radians(15.0)
    first_facing = next(k for k, s in enumerate(DEMO.frames) if abs(bearings(s)[0]) < tol)
    assert teacher.records[0].decided_at == pytest.approx(first_facing * DT)


def test_idle_robot_gets_nothing_and_gives_up():
    frames = Script((*START, heading_to(BALLS[0]) + math.pi)).wait(80).frames
    teacher = ShapingTeacher(TASK, np.random.default_rng(4), ShapingParams(patience_s=60.0))
    assert run(teacher, frames) == []
    assert teacher.satisfied and teacher.gave_up
    assert teacher.finished_at == pytest.approx(60.0)


def test_backing_up_to_mov_is_not_rewarded_as_closer():
    # closer_heading_deg: a person rewards the robot going *to* the ball, front first
    away = wrap_angle(heading_to(BALLS[0]) + math.pi)
    back = Script((*START, away)).wait(1).drive_to(BALLS[0], 8, stop_short=400,
                                                   backwards=True).wait(2)
    fwd = Script((*START, away)).wait(1).drive_to(BALLS[0], 8, stop_short=400).wait(2)
    rewarded = {}
    for name, script in (("back", back), ("fwd", fwd)):
        for deg in (45.0, 180.0):
            teacher = ShapingTeacher(TASK, np.random.default_rng(6),
                                     ShapingParams(closer_heading_deg=deg))
            run(teacher, script.frames)
            rewarded[name, deg] = [r for _, r in teacher.log].count(CLOSER_TO_MOV)
    assert rewarded["back", 45.0] == 0
    assert rewarded["back", 180.0] >= 1
    assert rewarded["fwd", 45.0] >= 1 and rewarded["fwd", 180.0] == rewarded["fwd", 45.0]


def test_criterion_is_lowered_while_the_robot_stalls():
    # relax_after_s: the needed progress halves per relax_after_s without a reward
    params = ShapingParams(progress_mm=160.0, relax_after_s=10.0, progress_min_mm=30.0)
    teacher = ShapingTeacher(TASK, np.random.default_rng(7), params)
    teacher.observe(0.0, DEMO.frames[0])
    assert teacher.criterion_mm(0.0) == 160.0
    assert teacher.criterion_mm(10.0) == 80.0
    assert teacher.criterion_mm(25.0) == 40.0
    assert teacher.criterion_mm(100.0) == 30.0
    assert ShapingTeacher(TASK, np.random.default_rng(7)).criterion_mm(1e6) == 150.0
    # a creeping robot (3.5 mm/s toward Mov, facing it) gets a "closer" press once the
    # criterion has come down, with the default fixed one it gets none in 40 s
    u = (BALLS[0] - np.array(START)) / np.linalg.norm(BALLS[0] - np.array(START))
    creep = Script((*START, wrap_angle(heading_to(BALLS[0]) + math.pi)))
    creep.drive_to(np.array(START) + 140 * u, 40)
    counts = []
    for p in (params, ShapingParams()):
        t = ShapingTeacher(TASK, np.random.default_rng(7), p)
        run(t, creep.frames)
        counts.append([r for _, r in t.log].count(CLOSER_TO_MOV))
    assert counts[0] >= 1 and counts[1] == 0


def test_idle_robot_facing_mov_gets_one_facing_press():
    frames = Script((*START, heading_to(BALLS[0]))).wait(60).frames
    teacher = ShapingTeacher(TASK, np.random.default_rng(5))
    run(teacher, frames)
    assert [r for _, r in teacher.log] == [FACED_MOV]
    assert not teacher.satisfied


def test_wrong_ball_carried_to_the_target_gets_no_final():
    s = Script((*START, heading_to(BALLS[2])))
    s.drive_to(s.ball(3), 8, stop_short=RING).capture(3).wait(1).turn_to(s.ball(2), 3)
    s.drive_to(s.ball(2), 10, stop_short=D_TARGET + RING).wait(20)
    assert Task(3, 2, D_TARGET).achieved(s.frames[-1], 1.0)
    t_capture = next(k for k, f in enumerate(s.frames) if f.held == 3) * DT
    for name in ("shaping", "final-only"):
        teacher = TEACHERS[name](TASK, np.random.default_rng(6))
        run(teacher, s.frames)
        assert AT_TARGET not in [r for _, r in teacher.log]
        assert all(p.decided_at < t_capture for p in teacher.records)   # nothing while held
        assert not teacher.satisfied


def test_right_ball_to_the_wrong_reference_gets_no_final():
    s = demo(task_wrt=3)
    assert Task(1, 3, D_TARGET).achieved(s.frames[-1], 1.0)
    teacher = ShapingTeacher(TASK, np.random.default_rng(7))
    run(teacher, s.frames)
    reasons = [r for _, r in teacher.log]
    assert CAPTURED_MOV in reasons and AT_TARGET not in reasons


def _drop_and_recapture() -> Script:
    s = Script((*START, heading_to(BALLS[0])))
    s.drive_to(s.ball(1), 8, stop_short=RING).capture(1).wait(4).release()
    s.drive_to(s.ball(1), 4, stop_short=RING + 500.0, backwards=True).wait(2)
    s.turn_to(s.ball(1), 1).drive_to(s.ball(1), 5, stop_short=RING).capture(1).wait(4)
    return s


@pytest.mark.parametrize("reshape", [False, True])
def test_drop_goes_back_to_the_approach(reshape):
    s = _drop_and_recapture()
    t_drop = next(k for k in range(1, len(s.frames))
                  if s.frames[k - 1].held == 1 and s.frames[k].held == 0) * DT
    teacher = ShapingTeacher(TASK, np.random.default_rng(8),
                             ShapingParams(reshape_after_drop=reshape))
    run(teacher, s.frames)
    after = [p.reason for p in teacher.records if p.decided_at >= t_drop - 1e-9]
    before = [p.reason for p in teacher.records if p.decided_at < t_drop]
    assert before.count(CAPTURED_MOV) == 1
    assert after.count(CAPTURED_MOV) == 1          # the re-capture is rewarded again
    approach = [r for r in after if r in (FACED_MOV, CLOSER_TO_MOV)]
    if reshape:
        assert approach  # facing or progress toward Mov is rewarded again
    else:
        assert approach == []


def test_robot_itself_as_mov():
    task = Task(mov=0, wrt=2, distance_mm=500.0)
    s = Script((*START, heading_to(BALLS[0])))
    s.wait(1).turn_to(s.ball(2), 2).drive_to(s.ball(2), 10, stop_short=500.0).wait(12)
    teacher = ShapingTeacher(task, np.random.default_rng(9))
    run(teacher, s.frames)
    reasons = [r for _, r in teacher.log]
    assert reasons[0] == FACED_WRT
    assert reasons.count(CLOSER_TO_TARGET) >= 2
    assert reasons[-2:] == [AT_TARGET, AT_TARGET]
    assert set(reasons) == {FACED_WRT, CLOSER_TO_TARGET, AT_TARGET}
    assert teacher.satisfied and not teacher.gave_up
    # the same path while carrying ball 3: nothing to reward
    s3 = Script((*START, heading_to(BALLS[0])), held=3)
    s3.wait(1).turn_to(s3.ball(2), 2).drive_to(s3.ball(2), 10, stop_short=500.0).wait(12)
    teacher = ShapingTeacher(task, np.random.default_rng(9))
    assert run(teacher, s3.frames) == []


def test_coming_back_to_the_target_is_a_new_occasion():
    # at the target for 2 s, away for 3 s, back: two finals well inside one refractory period
    s = Script((*START, heading_to(BALLS[0])))
    s.drive_to(s.ball(1), 6, stop_short=RING).capture(1).turn_to(s.ball(2), 2)
    s.drive_to(s.ball(2), 8, stop_short=D_TARGET + RING).wait(2)
    s.drive_to(s.ball(2), 1, stop_short=D_TARGET + RING + 200.0, backwards=True).wait(1)
    s.drive_to(s.ball(2), 1, stop_short=D_TARGET + RING).wait(2)
    params = FinalOnlyParams(final_refractory_s=60.0)
    teacher = FinalOnlyTeacher(TASK, np.random.default_rng(10), params)
    run(teacher, s.frames)
    finals = [p.decided_at for p in teacher.records]
    assert len(finals) == 2 and finals[1] - finals[0] < 6.0
    assert teacher.satisfied


# --------------------------------------------------------------------------------------
# Final-only
# --------------------------------------------------------------------------------------


def test_final_only_presses_only_at_the_target():
    teacher = FinalOnlyTeacher(TASK, np.random.default_rng(11))
    run(teacher, DEMO.frames)
    assert [r for _, r in teacher.log] == [AT_TARGET, AT_TARGET]
    for p in teacher.records:
        assert TASK.achieved(frame_at(DEMO.frames, p.decided_at), 30.0)
    arrival = next(k for k, f in enumerate(DEMO.frames) if TASK.achieved(f, 30.0)) * DT
    assert teacher.records[0].decided_at == pytest.approx(arrival)
    assert teacher.satisfied and not teacher.gave_up


# --------------------------------------------------------------------------------------
# Noisy
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_noisy_without_noise_is_shaping(seed):
    a = ShapingTeacher(TASK, np.random.default_rng(seed))
    b = NoisyTeacher(TASK, np.random.default_rng(seed), NoisyParams(epsilon=0.0, mu=0.0))
    assert run(a, DEMO.frames) == run(b, DEMO.frames)
    assert a.records == b.records and a.satisfied == b.satisfied


def test_noisy_with_mu_one_never_presses():
    params = NoisyParams(shaping=ShapingParams(patience_s=40.0), epsilon=0.5, mu=1.0)
    teacher = NoisyTeacher(TASK, np.random.default_rng(12), params)
    assert run(teacher, DEMO.frames) == []
    assert teacher.gave_up and teacher.satisfied
    assert len(teacher.decisions) >= 5
    assert {d.outcome for d in teacher.decisions} == {"silent"}


def _holding_at_target(seconds: float) -> list[Snapshot]:
    """The robot sits with ball 1 at the target: a final reward is due whenever allowed."""
    s = Script((*START, heading_to(BALLS[0])))
    s.drive_to(s.ball(1), 1, stop_short=RING).capture(1).turn_to(s.ball(2), 1)
    s.drive_to(s.ball(2), 1, stop_short=D_TARGET + RING)
    return s.wait(seconds).frames


def test_noisy_mistake_and_silence_rates():
    # Each decision is an independent draw, so with n non-silent decisions the number of
    # mistakes is Binomial(n, epsilon) and with N decisions the number of silences is
    # Binomial(N, mu). We accept within 4.5 standard deviations (a two-sided false alarm
    # of about 7e-6 for a correct implementation; the seeds are fixed anyway) and check
    # that the band is tight enough to reject epsilon / 2 or 2 epsilon.
    eps, mu = 0.1, 0.2
    shaping = ShapingParams(final_refractory_s=0.0, finals_to_stop=10**6, patience_s=1e9)
    params = NoisyParams(shaping=shaping, epsilon=eps, mu=mu)
    frames = _holding_at_target(240.0)
    n_decisions = n_silent = n_mistakes = n_presses = n_mistake_presses = 0
    for seed in np.random.SeedSequence(2024).spawn(16):
        teacher = NoisyTeacher(TASK, np.random.default_rng(seed), params)
        run(teacher, frames)
        outcomes = [d.outcome for d in teacher.decisions]
        n_decisions += len(outcomes)
        n_silent += outcomes.count("silent")
        n_mistakes += outcomes.count("mistake")
        n_presses += len(teacher.records)
        mistakes = [p for p in teacher.records if p.reason == MISTAKE]
        n_mistake_presses += len(mistakes)
        for p in mistakes:                        # lands 2..6 s after its decision
            assert 2.0 - 1e-9 <= p.t - p.decided_at < 6.0 + DT
            assert p.intended in (FACED_MOV, CLOSER_TO_MOV, CAPTURED_MOV, FACED_WRT,
                                  CLOSER_TO_TARGET, AT_TARGET)
        assert all(abs(b - a) > 1.5 for a, b in zip(teacher.presses, teacher.presses[1:],
                                                     strict=False))
    n_voiced = n_decisions - n_silent
    assert n_voiced > 1500
    sd_eps = math.sqrt(n_voiced * eps * (1 - eps))
    assert abs(n_mistakes - n_voiced * eps) < 4.5 * sd_eps
    assert 4.5 * sd_eps < n_voiced * eps / 2            # the band excludes eps/2 and 2 eps
    sd_mu = math.sqrt(n_decisions * mu * (1 - mu))
    assert abs(n_silent - n_decisions * mu) < 4.5 * sd_mu
    # every mistaken decision but possibly the last of each run landed, logged as "mistake"
    assert n_mistakes - 16 <= n_mistake_presses <= n_mistakes
    assert abs(n_mistake_presses / n_presses - eps) < 0.03


# --------------------------------------------------------------------------------------
# Every teacher
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(TEACHERS))
def test_conformance(name):
    cls = TEACHERS[name]
    teacher = cls(TASK, np.random.default_rng(13))
    assert isinstance(teacher, Teacher) and teacher.name == name and teacher.task == TASK
    assert isinstance(teacher.params, cls.params_type)
    run(teacher, DEMO.frames)
    again = cls(TASK, np.random.default_rng(13))
    run(again, DEMO.frames)
    assert teacher.log == again.log and len(teacher.log) >= 2     # deterministic given rng
    # decided presses keep min_gap_s from any press; a double tap or a stray press need not
    # (glance has other mechanics: teaching/glance.py, its own tests)
    gaps = np.diff([p.t for p in teacher.records if p.reason in REASONS])
    assert (gaps > (1.5 if name != "glance" else 0.1)).all()
    assert all(t in {k * DT for k in range(len(DEMO.frames))} for t in teacher.presses)
    fresh = cls(TASK, np.random.default_rng(13))
    fresh.observe(1.0, DEMO.frames[0])
    with pytest.raises(ValueError, match="increase"):
        fresh.observe(1.0, DEMO.frames[1])
    with pytest.raises(TypeError, match="params"):
        cls(TASK, np.random.default_rng(0), params=object())
    with pytest.raises(TypeError, match="rng"):
        cls(TASK, 0)


def test_min_gap_is_respected_when_rewards_pile_up():
    params = ShapingParams(final_refractory_s=0.0, finals_to_stop=1000, min_gap_s=4.0)
    teacher = ShapingTeacher(TASK, np.random.default_rng(14), params)
    run(teacher, _holding_at_target(60.0))
    gaps = np.diff(teacher.presses)
    assert len(gaps) >= 10 and (gaps > 4.0).all() and gaps.min() < 4.0 + 1.5


def test_unknown_teacher_lists_valid_names():
    with pytest.raises(KeyError, match="captures-final, double-tap, final-only, glance, late, "
                                       "noisy, raising-bar, sabl, shaping, stray"):
        TEACHERS["oracle"]


@pytest.mark.parametrize("cls, kwargs, name", [
    (ShapingParams, {"progress_mm": 0.0}, "progress_mm"),
    (ShapingParams, {"face_tolerance_deg": 180.0}, "face_tolerance_deg"),
    (ShapingParams, {"face_tolerance_deg": 170.0, "face_hysteresis_deg": 10.0},
     "face_hysteresis_deg"),
    (ShapingParams, {"finals_to_stop": 0}, "finals_to_stop"),
    (ShapingParams, {"finals_to_stop": 2.0}, "finals_to_stop"),
    (ShapingParams, {"min_gap_s": -1.0}, "min_gap_s"),
    (ShapingParams, {"delay_median_s": 0.0}, "delay_median_s"),
    (ShapingParams, {"delay_sigma": float("nan")}, "delay_sigma"),
    (ShapingParams, {"tolerance_mm": -5.0}, "tolerance_mm"),
    (ShapingParams, {"reshape_after_drop": "yes"}, "reshape_after_drop"),
    (ShapingParams, {"closer_heading_deg": 0.0}, "closer_heading_deg"),
    (ShapingParams, {"closer_heading_deg": 190.0}, "closer_heading_deg"),
    (ShapingParams, {"relax_after_s": 0.0}, "relax_after_s"),
    (ShapingParams, {"progress_min_mm": 0.0}, "progress_min_mm"),
    (FinalOnlyParams, {"patience_s": 0.0}, "patience_s"),
    (FinalOnlyParams, {"final_refractory_s": -1.0}, "final_refractory_s"),
    (FinalOnlyParams, {"target_hysteresis_mm": float("inf")}, "target_hysteresis_mm"),
    (NoisyParams, {"epsilon": 1.5}, "epsilon"),
    (NoisyParams, {"mu": -0.1}, "mu"),
    (NoisyParams, {"mistake_lag_min_s": 0.0}, "mistake_lag_min_s"),
    (NoisyParams, {"mistake_lag_max_s": 1.0}, "mistake_lag_max_s"),
    (NoisyParams, {"shaping": FinalOnlyParams()}, "shaping"),
])
def test_params_validation_names_the_parameter(cls, kwargs, name):
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.{name}\b"):
        cls(**kwargs)
