"""The teachers modelled on people (human_teachers.py), driven by scripted snapshots.

The scripted worlds (``Script``, ``DEMO``, ...) are those of ``test_teachers.py``.
Statistical checks accept within 4.5 standard deviations (a false alarm of about 7e-6 for
a correct implementation, and the seeds are fixed) and check that the band is narrow
enough to reject a rate half or twice as large.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bayesteach.geometry import distances
from bayesteach.teaching import LoopParams, simulate
from bayesteach.teaching.human_teachers import (
    DOUBLE_TAP,
    HUMAN_TEACHERS,
    STRAY,
    CapturesFinalParams,
    CapturesFinalTeacher,
    DoubleTapParams,
    DoubleTapTeacher,
    LateParams,
    LateTeacher,
    RaisingBarParams,
    RaisingBarTeacher,
    SablParams,
    SablTeacher,
    StrayParams,
    StrayTeacher,
)
from bayesteach.teaching.teachers import (
    AT_TARGET,
    CAPTURED_MOV,
    CLOSER_TO_MOV,
    FACED_MOV,
    FACED_WRT,
    TEACHERS,
    NoisyParams,
    NoisyTeacher,
    ShapingParams,
    ShapingTeacher,
    Task,
    Teacher,
)
from test_teachers import (
    BALLS,
    D_TARGET,
    DEMO,
    DT,
    RING,
    START,
    TASK,
    Script,
    _drop_and_recapture,
    _holding_at_target,
    frame_at,
    heading_to,
    run,
)

# every teacher
ALL = {**TEACHERS, **{cls.name: cls for cls in HUMAN_TEACHERS}}
NAMES = sorted(ALL)
HUMAN = sorted(cls.name for cls in HUMAN_TEACHERS)
# long runs: a reward is due whenever allowed, and the teacher never stops
ENDLESS = ShapingParams(final_refractory_s=0.0, finals_to_stop=10**6, patience_s=1e9)


def band(n: int, p: float) -> float:
    """4.5 standard deviations of a Binomial(n, p) count."""
    return 4.5 * math.sqrt(n * p * (1 - p))


def _idle(seconds: float) -> list:
    """The robot sits facing away from every ball: nothing deserves a reward."""
    return Script((*START, heading_to(BALLS[0]) + math.pi)).wait(seconds).frames


IDLE_600 = _idle(600.0)


# --------------------------------------------------------------------------------------
# Every teacher
# --------------------------------------------------------------------------------------


def test_human_teachers_have_their_names():
    assert HUMAN == ["captures-final", "double-tap", "late", "raising-bar", "sabl", "stray"]
    assert not set(HUMAN) & {"shaping", "final-only", "noisy"}


def test_human_teachers_are_registered():
    assert set(HUMAN) <= set(TEACHERS)


@pytest.mark.parametrize("name", NAMES)
def test_conformance(name):
    cls = ALL[name]
    teacher = cls(TASK, np.random.default_rng(21))
    assert isinstance(teacher, Teacher) and teacher.name == name and teacher.task == TASK
    assert isinstance(teacher.params, cls.params_type)
    assert not teacher.satisfied and not teacher.gave_up and teacher.presses == []
    landed = run(teacher, DEMO.frames)
    assert [k * DT for k in landed] == teacher.presses
    assert [t for t, _ in teacher.log] == teacher.presses
    again = cls(TASK, np.random.default_rng(21))
    run(again, DEMO.frames)
    assert again.log == teacher.log and len(teacher.log) >= 1      # deterministic given rng
    other = [cls(TASK, np.random.default_rng(s)) for s in range(22, 30)]
    for t in other:
        run(t, DEMO.frames)
    assert len({tuple(t.log) for t in [teacher, *other]}) > 1    # the rng matters
    with pytest.raises(TypeError, match="params"):
        cls(TASK, np.random.default_rng(0), params=object())
    with pytest.raises(TypeError, match="rng"):
        cls(TASK, 0)


@pytest.mark.parametrize("name", NAMES)
def test_never_presses_after_satisfied(name):
    frames = _holding_at_target(60.0)
    teacher = ALL[name](TASK, np.random.default_rng(22))
    run(teacher, frames)
    assert teacher.satisfied and not teacher.gave_up
    n = len(teacher.presses)
    assert teacher.presses[-1] == teacher.finished_at
    t_end = (len(frames) - 1) * DT
    assert not any(teacher.observe(t_end + (k + 1) * DT, frames[-1]) for k in range(2400))
    assert len(teacher.presses) == n


@pytest.mark.parametrize("name", NAMES)
def test_gives_up_and_stays_quiet(name):
    cls = ALL[name]
    params = cls.params_type()
    if hasattr(params, "shaping"):
        params = dataclasses.replace(params, shaping=dataclasses.replace(params.shaping,
                                                                         patience_s=30.0))
    else:
        params = dataclasses.replace(params, patience_s=30.0)
    teacher = cls(TASK, np.random.default_rng(23), params)
    frames = _idle(60.0)
    run(teacher, frames)
    assert teacher.gave_up and teacher.satisfied
    assert teacher.finished_at == pytest.approx(30.0)
    assert all(t < 30.0 for t in teacher.presses)


@pytest.mark.parametrize("name", NAMES)
def test_full_simulated_session(name):
    task = Task(1, 2, 305.0)
    teacher = ALL[name](task, np.random.default_rng(0))
    result = simulate(task, teacher, seed=3, params=LoopParams(max_teaching_s=60))
    assert result.teacher == name
    assert result.teaching_time_s <= 60.0 + 2 * DT
    assert len(result.reports) == len(teacher.presses)


# --------------------------------------------------------------------------------------
# sabl
# --------------------------------------------------------------------------------------


def test_sabl_defaults_and_grid():
    p = SablParams()
    assert (p.mu, p.epsilon) == (0.3, 0.1)
    for mu in (0.1, 0.3, 0.5, 0.8):
        for eps in (0.01, 0.1, 0.2, 0.3):
            teacher = SablTeacher(TASK, np.random.default_rng(0), SablParams(mu=mu, epsilon=eps))
            assert (teacher.params.mu, teacher.params.epsilon) == (mu, eps)
    with pytest.raises(ValueError, match=r"SablParams\.mu\b"):
        SablParams(mu=1.2)
    with pytest.raises(ValueError, match=r"SablParams\.epsilon\b"):
        SablParams(epsilon=-0.01)
    with pytest.raises(TypeError, match="SablParams"):
        SablTeacher(TASK, np.random.default_rng(0), NoisyParams())


@pytest.mark.parametrize("mu, eps", [(0.1, 0.01), (0.8, 0.3), (0.3, 0.1)])
def test_sabl_is_the_noisy_teacher_with_sabl_defaults(mu, eps):
    a = SablTeacher(TASK, np.random.default_rng(5), SablParams(mu=mu, epsilon=eps))
    b = NoisyTeacher(TASK, np.random.default_rng(5), NoisyParams(mu=mu, epsilon=eps))
    assert run(a, DEMO.frames) == run(b, DEMO.frames)
    assert a.records == b.records and a.decisions == b.decisions


def test_sabl_silence_and_mistake_rates_at_its_defaults():
    frames = _holding_at_target(240.0)
    n = n_silent = n_mistaken = 0
    for seed in np.random.SeedSequence(31).spawn(8):
        teacher = SablTeacher(TASK, np.random.default_rng(seed), SablParams(shaping=ENDLESS))
        run(teacher, frames)
        outcomes = [d.outcome for d in teacher.decisions]
        n += len(outcomes)
        n_silent += outcomes.count("silent")
        n_mistaken += outcomes.count("mistake")
    assert n > 800
    assert abs(n_silent - 0.3 * n) < band(n, 0.3) < 0.15 * n
    p_mistake = 0.7 * 0.1                         # (1 - mu) epsilon per deserved decision
    assert abs(n_mistaken - p_mistake * n) < band(n, p_mistake) < p_mistake * n / 2


# --------------------------------------------------------------------------------------
# double-tap
# --------------------------------------------------------------------------------------


def test_double_tap_gaps_and_rate():
    frames = _holding_at_target(240.0)
    firsts = doubles = 0
    gaps = []
    for seed in np.random.SeedSequence(32).spawn(8):
        teacher = DoubleTapTeacher(TASK, np.random.default_rng(seed),
                                   DoubleTapParams(shaping=ENDLESS))
        run(teacher, frames)
        rec = teacher.records
        for prev, p in zip(rec, rec[1:], strict=False):
            if p.reason == DOUBLE_TAP:
                assert prev.reason != DOUBLE_TAP            # never a triple tap
                assert p.intended == prev.reason and p.decided_at == prev.decided_at
                gaps.append(p.t - prev.t)
            else:                                          # min_gap_s after either press
                assert p.t - prev.t > 1.5
        firsts += sum(p.reason != DOUBLE_TAP for p in rec[:-1])
        doubles += sum(p.reason == DOUBLE_TAP for p in rec)
    gaps = np.array(gaps)
    # lands at the first step at or after Uniform(0.1, 0.45) s: within [0.1, 0.45 + DT)
    assert gaps.min() >= 0.1 - 1e-9 and gaps.max() < 0.45 + DT + 1e-9
    assert gaps.max() < 1.5                                 # min_gap_s is bypassed
    assert abs(gaps.mean() - (0.275 + DT / 2)) < 0.03       # uniform, rounded up to a step
    assert firsts > 600
    assert abs(doubles - 0.3 * firsts) < band(firsts, 0.3) < 0.15 * firsts


def test_double_tap_never_and_always():
    a = ShapingTeacher(TASK, np.random.default_rng(7))
    b = DoubleTapTeacher(TASK, np.random.default_rng(7), DoubleTapParams(p_double=0.0))
    assert run(a, DEMO.frames) == run(b, DEMO.frames) and a.records == b.records
    c = DoubleTapTeacher(TASK, np.random.default_rng(7), DoubleTapParams(p_double=1.0))
    run(c, DEMO.frames)
    reasons = [r for _, r in c.log]
    assert reasons[1::2] == [DOUBLE_TAP] * (len(reasons) // 2) and len(reasons) % 2 == 0
    assert DOUBLE_TAP not in reasons[0::2]
    # the satisfying final is tapped twice; the teacher stops after the second press
    assert reasons[-4:] == [AT_TARGET, DOUBLE_TAP, AT_TARGET, DOUBLE_TAP]
    assert c.satisfied and c.finished_at == c.presses[-1]


def test_double_tap_params_validation():
    with pytest.raises(ValueError, match=r"DoubleTapParams\.p_double\b"):
        DoubleTapParams(p_double=1.1)
    with pytest.raises(ValueError, match=r"DoubleTapParams\.double_gap_min_s\b"):
        DoubleTapParams(double_gap_min_s=0.0)
    with pytest.raises(ValueError, match=r"DoubleTapParams\.double_gap_max_s\b"):
        DoubleTapParams(double_gap_min_s=0.3, double_gap_max_s=0.2)
    with pytest.raises(ValueError, match=r"DoubleTapParams\.shaping\b"):
        DoubleTapParams(shaping=NoisyParams())


# --------------------------------------------------------------------------------------
# stray
# --------------------------------------------------------------------------------------


def test_stray_rate_on_an_idle_robot():
    # nothing deserves a reward, so every press is stray: Poisson(16 * 10 min * 1/min)
    n = 0
    gaps = []
    for seed in np.random.SeedSequence(33).spawn(16):
        teacher = StrayTeacher(TASK, np.random.default_rng(seed))
        run(teacher, IDLE_600)
        assert {r for _, r in teacher.log} <= {STRAY}
        n += len(teacher.presses)
        gaps += list(np.diff(teacher.presses))
    expected = 16 * 10 * 1.0
    assert abs(n - expected) < 4.5 * math.sqrt(expected) < expected / 2
    assert min(gaps) < 1.5          # not spaced by min_gap_s: unrelated to anything


def test_stray_rate_is_the_parameter():
    n = 0
    for seed in np.random.SeedSequence(34).spawn(4):
        teacher = StrayTeacher(TASK, np.random.default_rng(seed), StrayParams(stray_per_min=4.0))
        run(teacher, IDLE_600)
        n += len(teacher.presses)
    expected = 4 * 10 * 4.0
    assert abs(n - expected) < 4.5 * math.sqrt(expected) < expected / 2


def test_stray_presses_come_on_top_of_shaping():
    a = ShapingTeacher(TASK, np.random.default_rng(8))
    b = StrayTeacher(TASK, np.random.default_rng(8), StrayParams(stray_per_min=0.0))
    assert run(a, DEMO.frames) == run(b, DEMO.frames) and a.records == b.records
    c = StrayTeacher(TASK, np.random.default_rng(8), StrayParams(stray_per_min=6.0))
    run(c, DEMO.frames)
    reasons = [r for _, r in c.log]
    assert STRAY in reasons and AT_TARGET in reasons and FACED_MOV in reasons
    for p in c.records:
        if p.reason == STRAY:
            assert p.decided_at == p.t and p.intended == STRAY
    with pytest.raises(ValueError, match=r"StrayParams\.stray_per_min\b"):
        StrayParams(stray_per_min=-1.0)


# --------------------------------------------------------------------------------------
# late
# --------------------------------------------------------------------------------------


def test_late_delays():
    frames = _holding_at_target(400.0)
    teacher = LateTeacher(TASK, np.random.default_rng(9), LateParams(
        final_refractory_s=0.0, finals_to_stop=10**6, patience_s=1e9))
    run(teacher, frames)
    lags = np.array([p.t - p.decided_at for p in teacher.records])
    assert len(lags) > 100
    # one lognormal draw per decision, in order: the lag is it, rounded up to a step
    delays = np.random.default_rng(9).lognormal(0.0, 0.3, size=len(lags))
    assert (lags >= delays - 1e-9).all() and (lags < delays + DT + 1e-9).all()
    assert abs(np.median(lags) - 1.0) < 0.1
    assert 0.02 < np.mean(lags > 1.5) < 0.2                   # "occasionally longer"
    assert np.mean(lags > 0.8) > 0.6                          # past TAMER's window
    p = LateParams()
    assert (p.delay_median_s, p.delay_sigma) == (1.0, 0.3)
    with pytest.raises(ValueError, match=r"LateParams\.delay_median_s\b"):
        LateParams(delay_median_s=0.0)


# --------------------------------------------------------------------------------------
# raising-bar
# --------------------------------------------------------------------------------------


def test_raising_bar_criterion_grows():
    teacher = RaisingBarTeacher(TASK, np.random.default_rng(10))
    assert teacher.bar_mm() == 50.0 and teacher.criterion_mm(0.0) == 50.0
    seen = []                              # (rewards decided before, criterion) per decision
    for k, snap in enumerate(DEMO.frames):
        n, crit = teacher.rewards_decided, teacher.criterion_mm(k * DT)
        teacher.observe(k * DT, snap)
        if teacher.rewards_decided > n:
            seen.append((n, crit))
    assert [c for _, c in seen] == [min(300.0, 50.0 * 1.5**n) for n, _ in seen]
    assert [n for n, _ in seen] == list(range(len(seen)))
    assert seen[-1][1] == 300.0                                # up to the cap
    reasons = [d.intended for d in teacher.decisions]
    # facing only among the first 3 rewards; no "faced WRT" (it comes later)
    assert all(i < 3 for i, r in enumerate(reasons) if r in (FACED_MOV, FACED_WRT))
    assert FACED_WRT not in reasons
    # every "closer" reward shows at least the criterion of its time, and they grow
    closer = [(i, frame_at(DEMO.frames, d.t)) for i, d in enumerate(teacher.decisions)
              if d.intended == CLOSER_TO_MOV]
    d_mov = [distances(s)[0] for _, s in closer]
    steps = [a - b for a, b in zip(d_mov, d_mov[1:], strict=False)]
    need = [min(300.0, 50.0 * 1.5**i) for i, _ in closer[1:]]
    assert len(steps) >= 2 and all(s >= c - 1e-9 for s, c in zip(steps, need, strict=True))
    assert need == sorted(need) and need[-1] > need[0]
    assert CAPTURED_MOV in reasons and reasons[-1] == AT_TARGET and teacher.satisfied


def test_raising_bar_on_a_slow_approach():
    # facing ball 1, driving to it at 20 mm/s: the shaping teacher rewards every 150 mm
    # (7.5 s), the raising bar after 75, 112.5, 168.75, 253.1 mm: sooner, then ever later
    s = Script((*START, heading_to(BALLS[0])))
    s.drive_to(s.ball(1), 35.0, stop_short=222.0)   # 700 mm
    out = {}
    for cls in (RaisingBarTeacher, ShapingTeacher):
        teacher = cls(TASK, np.random.default_rng(14))
        run(teacher, s.frames)
        out[cls.name] = [d.t for d in teacher.decisions if d.intended == CLOSER_TO_MOV]
    bar, fixed = np.diff([0.0, *out["raising-bar"]]), np.diff([0.0, *out["shaping"]])
    assert len(bar) == 4 and len(fixed) == 4
    assert out["raising-bar"][0] < out["shaping"][0] - 3.0     # generous at first
    assert (np.diff(bar) > 1.0).all()                            # then ever more demanding
    assert np.ptp(fixed[1:]) < 0.2                               # the fixed bar: 7.5 s each


def test_raising_bar_hand_checked_criterion():
    params = RaisingBarParams(shaping=ShapingParams(progress_mm=40.0), growth=2.0,
                              progress_cap_mm=200.0, facing_rewards=0)
    teacher = RaisingBarTeacher(TASK, np.random.default_rng(0), params)
    got = []
    for n in range(5):
        teacher._n_rewards = n
        got.append(teacher.bar_mm())
    assert got == [40.0, 80.0, 160.0, 200.0, 200.0]
    teacher = RaisingBarTeacher(TASK, np.random.default_rng(0), params)
    run(teacher, DEMO.frames)
    assert not {FACED_MOV, FACED_WRT} & {r for _, r in teacher.log}   # facing never
    assert RaisingBarParams(growth=1.0).growth == 1.0


def test_raising_bar_params_validation():
    with pytest.raises(ValueError, match=r"RaisingBarParams\.growth\b"):
        RaisingBarParams(growth=0.9)
    with pytest.raises(ValueError, match=r"RaisingBarParams\.progress_cap_mm\b"):
        RaisingBarParams(progress_cap_mm=40.0)
    with pytest.raises(ValueError, match=r"RaisingBarParams\.facing_rewards\b"):
        RaisingBarParams(facing_rewards=-1)


# --------------------------------------------------------------------------------------
# captures-final
# --------------------------------------------------------------------------------------


def test_captures_final_on_the_demo():
    teacher = CapturesFinalTeacher(TASK, np.random.default_rng(11))
    run(teacher, DEMO.frames)
    assert [r for _, r in teacher.log] == [CAPTURED_MOV, AT_TARGET, AT_TARGET]
    capture = next(k for k, f in enumerate(DEMO.frames) if f.held == 1) * DT
    assert teacher.records[0].decided_at == pytest.approx(capture)
    for p in teacher.records[1:]:
        assert TASK.achieved(frame_at(DEMO.frames, p.decided_at), 30.0)
    assert teacher.satisfied
    assert isinstance(teacher.params, CapturesFinalParams)


def test_captures_final_rewards_every_capture_and_nothing_else():
    s = _drop_and_recapture()
    teacher = CapturesFinalTeacher(TASK, np.random.default_rng(12))
    run(teacher, s.frames)
    assert [r for _, r in teacher.log] == [CAPTURED_MOV, CAPTURED_MOV]
    starts = [k * DT for k in range(1, len(s.frames))
              if s.frames[k].held == 1 and s.frames[k - 1].held != 1]
    assert [p.decided_at for p in teacher.records] == pytest.approx(starts)


def test_captures_final_wrong_ball_and_robot_as_mov():
    s = Script((*START, heading_to(BALLS[2])))
    s.drive_to(s.ball(3), 8, stop_short=RING).capture(3).wait(1).turn_to(s.ball(2), 3)
    s.drive_to(s.ball(2), 10, stop_short=D_TARGET + RING).wait(20)
    teacher = CapturesFinalTeacher(TASK, np.random.default_rng(13))
    assert run(teacher, s.frames) == []
    task = Task(mov=0, wrt=2, distance_mm=500.0)
    s = Script((*START, heading_to(BALLS[0])))
    s.wait(1).turn_to(s.ball(2), 2).drive_to(s.ball(2), 10, stop_short=500.0).wait(12)
    teacher = CapturesFinalTeacher(task, np.random.default_rng(13))
    run(teacher, s.frames)
    assert [r for _, r in teacher.log] == [AT_TARGET, AT_TARGET]

