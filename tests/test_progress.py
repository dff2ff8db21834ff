"""The ``progress`` model (docs/progress-model.md): hand-checked factors and its promises."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate

from bayesteach.inference import ENGINES
from bayesteach.models import MODELS, Progress, ProgressParams
from bayesteach.models.progress import CAPTURE, MOMENT_STYLES, TYPE_NAMES
from bayesteach.session import SignalEvent, StateEvent
from bayesteach.snapshot import Snapshot
from bayesteach.teaching.actions import binary_entropy, press_information

BALLS = np.array([[500.0, 500.0], [100.0, 900.0]])  # ball 2 behind the robot


def snap(x: float, y: float, heading: float, held: int = 0, balls=BALLS) -> Snapshot:
    balls = np.array(balls, dtype=float)
    if held:
        balls = balls.copy()
        balls[held - 1] = [x + 98.0 * math.cos(heading), y + 98.0 * math.sin(heading)]
    return Snapshot(np.array([x, y, heading]), balls, held)


def small_model(**kw) -> Progress:
    """Two balls, one value of every habit: factors are checkable by hand."""
    base = dict(n_balls=2, silence=(0.3,), silence_prior=(1.0,), mistakes_per_s=(0.02,),
                mistakes_prior=(1.0,), style_names=("shaper",),
                style_weights=((0.6, 0.8, 0.9, 0.95),), style_dwell=(0.95,),
                style_progress_ref=("best",), style_arrival=("passing",), style_prior=(1.0,),
                delay_median_s=(0.5,), delay_prior=(1.0,))
    base.update(kw)
    return Progress(ProgressParams(**base))


def test_registered_and_grid_shape():
    model = MODELS["progress"].for_balls(3)
    assert model.static_values.shape[0] == model.n_tasks * model.n_habits
    assert model.n_tasks == 9 * model.separations.size
    assert model.separations[0] == 150.0 and model.separations[1] - model.separations[0] == 25.0
    assert np.isclose(np.exp(model.log_prior()).sum(), 1.0)


def test_params_validation_names_the_parameter():
    with pytest.raises(ValueError, match="silence_prior"):
        ProgressParams(silence_prior=(0.5, 0.4, 0.2))
    with pytest.raises(ValueError, match="n_balls"):
        ProgressParams(n_balls=1)
    with pytest.raises(ValueError, match="style_weights"):
        ProgressParams(style_weights=((0.5, 0.5, 0.5, 0.5),))
    with pytest.raises(ValueError, match="style_progress_ref"):
        ProgressParams(style_progress_ref=("best", "best", "latest"))
    with pytest.raises(ValueError, match="style_dwell"):
        ProgressParams(style_dwell=(1.0,))
    with pytest.raises(ValueError, match="style_arrival"):
        ProgressParams(style_arrival=("passing",) * 5 + ("stopped",))


def test_delay_pdf_integrates_to_the_cdf():
    model = small_model()
    p = model.params
    area, _ = integrate.quad(lambda t: float(model.delay_pdf(np.array(t))[0]), p.delay_min_s,
                             1.3, points=[0.5])
    assert area == pytest.approx(float(model.delay_cdf(np.array(1.3))[0]), abs=1e-8)
    assert float(model.delay_cdf(np.array(p.delay_max_s))[0]) == pytest.approx(1.0)
    assert float(model.delay_cdf(np.array(0.05))[0]) == 0.0


def _engine(model, events):
    eng = ENGINES["collapsed"](model, events[0].snapshot)
    for ev in events:
        (eng.watch if isinstance(ev, StateEvent) else eng.update)(ev)
    return eng


def capture_session(press_at: float | None):
    """The robot drives onto ball 1 and captures it at t = 1.0; maybe a press after."""
    heading = 0.0
    frames = [StateEvent(0.0, snap(340.0, 500.0, heading)),
              StateEvent(1.0, snap(402.0, 500.0, heading, held=1))]
    events = list(frames)
    t = 1.0
    while t < 6.0:
        t = round(t + 0.2, 10)
        events.append(StateEvent(t, snap(402.0, 500.0, heading, held=1)))
    if press_at is not None:
        k = next(i for i, e in enumerate(events) if e.t > press_at)
        events.insert(k, SignalEvent(press_at, "reward", events[k - 1].snapshot))
    return events


def test_a_capture_press_by_hand():
    """One press after the capture: its rate is c f(delay) + eps under Mov = 1 tasks."""
    model = small_model()
    events = capture_session(1.5)
    eng = ENGINES["collapsed"](model, events[0].snapshot)
    for ev in events:
        if isinstance(ev, SignalEvent):
            step = model.prepare(eng.context, ev)
            break
        eng.watch(ev)
    mu, w, eps = 0.3, 0.9, 0.02
    c = -math.log(1 - (1 - mu) * w)
    # the capture was seen at t = 1.0, the state before at t = 0.0: it happened half-way
    f = float(model.delay_pdf(np.array(1.5 - 0.5))[0])
    mov1 = np.flatnonzero(model.static_values[:, 0] == 1)
    cap = step.open[mov1, TYPE_NAMES.index("capture")]
    assert np.allclose(cap, math.log(c * f))
    assert np.allclose(step.open[:, 0], math.log(eps))           # a mistake, everywhere
    # the capture reading does not depend on the separation: a capture cannot fix it
    assert np.ptp(cap) == 0.0
    mov0 = np.flatnonzero(model.static_values[:, 0] == 0)
    assert np.all(step.open[mov0, TYPE_NAMES.index("capture")] == -np.inf)
    # the press's factor: (c f + eps) under Mov = 1, eps under Mov = 2 (ball 2 is behind
    # the robot, which moves away from it: no occasion at all)
    total = np.logaddexp.reduce(step.open, axis=1)
    mov2 = np.flatnonzero(model.static_values[:, 0] == 2)
    # tasks whose separation is the one at the capture see no arrival: only motion arrives
    # (a capture where the ball stands does not fix the separation)
    # (they see the dwelling rate of the frames after it: a little more)
    sep_now = float(np.hypot(*(events[1].snapshot.balls[0] - BALLS[1])))
    far = mov1[np.abs(model.sep_t[model.task_of[mov1]] - sep_now) > 60]
    near = mov1[np.abs(model.sep_t[model.task_of[mov1]] - sep_now) < 30]
    assert far.size and near.size
    assert np.allclose(total[far], math.log(c * f + eps))
    gain = total[near] - math.log(c * f + eps)
    assert np.all((gain > 0) & (gain < 0.3))     # an arrival would add about 0.7
    assert np.allclose(total[mov2], math.log(eps))
    eng.update(events[[i for i, e in enumerate(events) if isinstance(e, SignalEvent)][0]])
    p = eng.posterior().marginal("mov")
    assert p[1] > 0.6 and p[2] < 0.15


def test_silence_after_a_capture_costs_exactly_one_minus_the_press_probability():
    """Watching the full delay window with no press: P(silence) = 1 - (1 - mu) w (+ eps)."""
    model = small_model()
    eng = _engine(model, capture_session(None))
    log_ev_0 = _engine(model, capture_session(None)[:3]).log_evidence
    post = eng.posterior()
    mov1 = np.flatnonzero(model.static_values[:, 0] == 1)
    mov0 = np.flatnonzero(model.static_values[:, 0] == 0)
    # prior odds 1:1 per task, both see the same mistakes integral; the capture occasion
    # (and a little progress on the way) separate them
    lp = post.static_log_probs()
    ratio = math.exp(lp[mov1].max() - lp[mov0].max())
    mu, w = 0.3, 0.9
    assert ratio == pytest.approx(1 - (1 - mu) * w, rel=0.02)
    assert eng.log_evidence < log_ev_0 + 1e-12


def test_double_tap_is_one_press():
    model = small_model()
    events = capture_session(1.5)
    k = [i for i, e in enumerate(events) if isinstance(e, SignalEvent)][0]
    events.insert(k + 1, SignalEvent(1.7, "reward", events[k].snapshot))
    eng = ENGINES["collapsed"](model, events[0].snapshot)
    before = None
    for ev in events:
        if isinstance(ev, SignalEvent) and ev.t == 1.7:
            before = eng.posterior().static_log_probs()
            eng.update(ev)
            after = eng.posterior().static_log_probs()
            assert eng.posterior().type_marginal()["repeat"] == pytest.approx(1.0)
            assert np.allclose(before, after, rtol=0, atol=1e-12)
        else:
            (eng.watch if isinstance(ev, StateEvent) else eng.update)(ev)
    assert before is not None


def test_no_press_rules_out_the_true_task():
    """Presses at random moments, anywhere: every hypothesis keeps positive probability."""
    rng = np.random.default_rng(4)
    model = Progress.for_balls(3)
    balls = np.array([[500.0, 500.0], [1500.0, 700.0], [900.0, 2000.0]])
    events = [StateEvent(0.0, Snapshot(np.array([1000.0, 1000.0, 0.0]), balls, 0))]
    t = 0.0
    for _ in range(150):
        t = round(t + 0.2, 10)
        pose = np.array([rng.uniform(200, 2800), rng.uniform(200, 2800), rng.uniform(-3, 3)])
        s = Snapshot(pose, balls, 0)
        events.append(StateEvent(t, s))
        if rng.random() < 0.3:
            events.append(SignalEvent(t + 0.1, "reward", s))
    eng = _engine(model, events)
    lp = eng.posterior().static_log_probs()
    assert np.all(np.isfinite(lp))
    assert math.isclose(np.exp(lp).sum(), 1.0, abs_tol=1e-9)


def test_repeated_presses_at_one_spot_are_not_the_robot_itself():
    """Presses with the robot holding ball 1 still at one spot (the finished task, rewarded
    again and again): Mov = 1 stays at least as probable as Mov = 0 (no lock-in on the robot
    itself), and the separation of ball 1 from some ball is what is learned.
    """
    balls = np.array([[700.0, 2000.0], [2300.0, 1000.0], [1550.0, 2550.0]])
    held_pose = np.array([1200.0, 1500.0, 0.5])
    b = balls.copy()
    b[0] = held_pose[:2] + 98.0 * np.array([math.cos(0.5), math.sin(0.5)])
    still = Snapshot(held_pose, b, 1)
    events = [StateEvent(0.0, still)]
    t = 0.0
    for i in range(60):
        t = round(t + 0.2, 10)
        events.append(StateEvent(t, still))
        if i % 10 == 5:
            events.append(SignalEvent(t + 0.05, "reward", still))
    model = Progress.for_balls(3)
    post = _engine(model, events).posterior()
    prog = post.marginal("mov")
    assert prog[1] >= prog[0]
    lt = model.learned_task(post)
    if lt.mov == 1:
        sep = float(np.hypot(*(b[0] - b[lt.wrt - 1])))
        assert abs(lt.distance_mm - sep) <= 50


def test_the_separation_prior_is_flat_to_the_knee_then_falls_to_a_quarter():
    """Section 2: P(separation) flat to 900 mm, then linear to 0.25 of that at 1600 mm, the
    same for every pair; the habits' priors as they were."""
    model = MODELS["progress"].for_balls(3)
    p = np.exp(model.log_prior())
    assert p.sum() == pytest.approx(1.0)
    task = np.bincount(model.task_of, weights=p, minlength=model.n_tasks)
    by_pair = task.reshape(model.n_pairs, -1)
    np.testing.assert_allclose(by_pair, by_pair[:1].repeat(model.n_pairs, axis=0), rtol=1e-12)
    s, row = model.separations, by_pair[0] / by_pair[0, 0]
    np.testing.assert_allclose(row[s <= 900.0], 1.0, rtol=1e-12)
    assert row[s == 1250.0][0] == pytest.approx(1 - 0.75 * 0.5)
    assert row[s == 1600.0][0] == pytest.approx(0.25)
    habits = p.reshape(model.n_tasks, *model.habit_shape).sum(axis=0)
    np.testing.assert_allclose(habits.sum(axis=(1, 2, 3)), model.params.silence_prior)
    with pytest.raises(ValueError, match="sep_far_prior"):
        ProgressParams(sep_far_prior=1.5)
    with pytest.raises(ValueError, match="sep_knee_mm"):
        ProgressParams(sep_knee_mm=2000.0)


def test_learned_task_is_the_best_50mm_window():
    model = small_model()
    post = ENGINES["collapsed"](model, snap(300.0, 500.0, 0.0)).posterior()
    lt = model.learned_task(post)
    assert not lt.confident and 0 < lt.probability < 1
    # the prior's belief, flat to the knee: some full window of five grid values there, its
    # mean a grid value
    seps = model.separations
    assert seps[2] <= lt.distance_mm <= model.params.sep_knee_mm
    assert np.min(np.abs(seps - lt.distance_mm)) < 1e-9


class _Belief:
    """A posterior given by pair probabilities, each pair's mass at ``seps`` (mm: share),
    all of it on the first habit."""

    def __init__(self, model, pair_p, seps=None):
        seps = seps or {300.0: 1.0}
        w = np.zeros((model.n_tasks, model.n_habits))
        for k, p in enumerate(pair_p):
            for mm, share in seps.items():
                j = int(np.argmin(np.abs(model.separations - mm)))
                w[k * model.separations.size + j, 0] += p * share
        self._w = w.ravel()

    def static_probs(self):
        return self._w / self._w.sum()


def test_confidence_is_against_every_other_pair_together():
    """The trial's wrong banner: P 0.92 for the best pair, 0.038 for the runner-up and 0.08
    for all the others together is 24x the runner-up but not 20x the rest: not confident."""
    model = small_model()
    n = model.n_pairs
    rest = np.full(n - 1, (0.08 - 0.038) / (n - 2))
    rest[0] = 0.038
    lt = model.learned_task(_Belief(model, np.r_[0.92, rest]))
    assert (lt.mov, lt.wrt) == tuple(model.pairs[0]) and lt.probability == pytest.approx(0.92)
    assert not lt.confident
    sure = model.learned_task(_Belief(model, np.r_[0.96, np.full(n - 1, 0.04 / (n - 1))]))
    assert sure.confident and abs(sure.distance_mm - 300.0) < 1e-9
    # the separation must be sure too: a sure pair whose separation is 300 or 800 mm is not
    torn = _Belief(model, np.r_[0.98, np.full(n - 1, 0.02 / (n - 1))], {300.0: 0.5, 800.0: 0.5})
    assert not model.learned_task(torn).confident


def test_a_tie_between_separations_is_broken_the_same_way_whatever_the_rounding():
    """Two separations either side of the ball fit a session exactly alike (the occasions
    depend on |s - sep|): the learned one must not hang on the last bit of a sum."""
    model = small_model()
    seps = model.separations
    p = np.where(np.isin(seps, [300.0, 700.0]), 1.0, 1e-6)
    low = np.flatnonzero(seps == 300.0)[0]
    for eps in (0.0, 4e-16, -4e-16):
        q = p.copy()
        q[seps == 700.0] *= 1.0 + eps        # what another order of summation gives
        d, _ = model._best_window(q)
        assert abs(d - 300.0) < 1.0, (eps, d)
    q = p.copy()
    q[seps == 700.0] *= 1.0 + 1e-6            # a real difference still wins
    assert abs(model._best_window(q)[0] - 700.0) < 1.0
    assert low < np.flatnonzero(seps == 700.0)[0]


def test_value_labels_and_describe():
    model = Progress.for_balls(3)
    assert model.value_label("mov", 0) == "the robot itself"
    assert model.value_label("separation", 305) == "305 mm"
    with pytest.raises(KeyError, match="unknown variable"):
        model.value_label("colour", 1)


def test_press_information_golden():
    w = np.array([0.5, 0.5])
    task = np.array([0, 1])
    assert press_information(w, np.array([1.0, 0.0]), task) == pytest.approx(math.log(2))
    assert press_information(w, np.array([0.3, 0.3]), task) == pytest.approx(0.0, abs=1e-12)
    # habits inside one task are marginalised: two hypotheses of one task at 0 and 1
    assert press_information(w, np.array([1.0, 0.0]), np.array([0, 0])) == \
        pytest.approx(0.0, abs=1e-12)
    assert binary_entropy(np.array([0.0, 1.0])).tolist() == [0.0, 0.0]


def test_press_information_for_many_candidates_matches_one_at_a_time():
    """Candidates scored at once (hypotheses grouped by task: run sums) agree with the
    one-at-a-time definition, and with hypotheses in any order (bincount)."""
    rng = np.random.default_rng(7)
    task = np.repeat(np.arange(6), 4)
    w = rng.dirichlet(np.ones(task.size))
    p = rng.uniform(size=(5, task.size))
    many = press_information(w, p, task)
    assert many.shape == (5,)

    def by_hand(row):   # the definition, with plain loops
        pt = [w[task == k].sum() for k in range(6)]
        py = [(w * row)[task == k].sum() / pt[k] for k in range(6)]

        def h(q):
            return 0.0 if q in (0.0, 1.0) else -q * math.log(q) - (1 - q) * math.log(1 - q)
        return h(sum(pt[k] * py[k] for k in range(6))) - sum(pt[k] * h(py[k]) for k in range(6))
    assert many == pytest.approx([by_hand(r) for r in p], abs=1e-12)
    perm = rng.permutation(task.size)
    assert press_information(w[perm], p[:, perm], task[perm]) == pytest.approx(many, abs=1e-12)
    assert press_information(w, p[2], task) == pytest.approx(many[2], abs=1e-12)


def test_information_over_several_partitions_sums_each_task_once_and_agrees():
    """The selector's average over partitions sums hypotheses into their tasks first; the
    result is the plain average of press_information over the partitions, to 1e-12, and
    a partition that splits a task falls back to the plain one."""
    from bayesteach.teaching.actions import _mean_information

    rng = np.random.default_rng(11)
    fine = np.repeat(np.arange(12), 5)                       # 12 tasks of 5 hypotheses
    parts = np.stack([fine // 4, (fine + 2) // 4, fine % 3])  # unions of tasks
    w = rng.dirichlet(np.ones(fine.size))
    p = rng.uniform(size=(7, fine.size))
    plain = np.mean([press_information(w, p, row) for row in parts], axis=0)
    np.testing.assert_allclose(_mean_information(w, p, parts, fine), plain, atol=1e-12)
    split = parts.copy()
    split[0, 0] = 99                                          # not a union of tasks
    plain = np.mean([press_information(w, p, row) for row in split], axis=0)
    np.testing.assert_allclose(_mean_information(w, p, split, fine), plain, atol=1e-12)


def test_the_decision_index_does_not_depend_on_where_the_bins_edges_fall():
    """Four partitions into 100 mm separation bins, edges shifted by 25 mm each: two
    neighbouring grid separations share a bin in three of them, two 100 mm apart in none,
    two pairs never; each partition is grouped as the hypotheses are (non-decreasing)."""
    model = small_model()
    d = model.decision_index
    assert d.shape == (4, model.static_values.shape[0])
    assert np.all(np.diff(d, axis=1) >= 0)

    def task(mov, wrt, sep):
        return int(np.flatnonzero((model.mov_t == mov) & (model.wrt_t == wrt)
                                  & (model.sep_t == sep))[0])

    def split(a, b):   # in how many partitions two tasks are told apart
        ha, hb = (np.flatnonzero(model.task_index == t)[0] for t in (a, b))
        return int((d[:, ha] != d[:, hb]).sum())
    assert split(task(1, 2, 750.0), task(1, 2, 775.0)) == 1
    assert split(task(1, 2, 750.0), task(1, 2, 850.0)) == 4
    assert split(task(1, 2, 750.0), task(2, 1, 750.0)) == 4
    # the selector's information is the average: a press that tells 750 from 775 mm apart
    # is worth ln 2 / 4, one that tells the pair apart ln 2
    w = np.zeros(d.shape[1])
    a, b = task(1, 2, 750.0), task(1, 2, 775.0)
    w[model.task_index == a] = 0.5 / (model.task_index == a).sum()
    w[model.task_index == b] = 0.5 / (model.task_index == b).sum()
    p = (model.task_index == a).astype(float)
    info = np.mean([press_information(w, p, row) for row in d])
    assert info == pytest.approx(math.log(2) / 4)


def test_capture_occasion_only_for_mov():
    model = small_model()
    mem = model.initial_memory(_features(snap(300.0, 500.0, 0.0)))
    _, occ = model.detect(mem, _features(snap(402.0, 500.0, 0.0, held=1)), 0.2, 0.2)
    assert np.all(occ[model.mov_t == 1, CAPTURE] == 1.0)
    assert np.all(occ[model.mov_t != 1, CAPTURE] == 0.0)


def test_placing_the_robot_is_rewarded_for_looking_at_wrt_whatever_the_separation():
    """[interpretation] model.md's attention: holding Mov, turning to face WRT is a facing
    occasion for every separation of the pair, too far or too close alike, but not at the
    target, where the task is done; the robot-alone tasks (a ball held) get none."""
    from bayesteach.models.progress import FACING, Features

    model = small_model()
    balls = [[0.0, 0.0], [0.0, 0.0]]           # ball 2 at the origin; ball 1 is held
    sideways = snap(498.0, 0.0, math.pi / 2, held=1, balls=balls)
    at_wrt = snap(498.0, 0.0, math.pi, held=1, balls=balls)    # ball 1 400 mm from ball 2
    mem = model.initial_memory(Features.of(sideways))
    mem, occ = model.detect(mem, Features.of(at_wrt), 0.2, 0.2)
    pair = (model.mov_t == 1) & (model.wrt_t == 2)
    off = np.abs(model.sep_t - 400.0) > model.params.target_mm
    assert np.all(occ[pair & off, FACING] == pytest.approx(1.0))     # a full 60 deg window
    assert (pair & off & (model.sep_t < 400.0)).sum() == 9           # too close: 150..350
    assert np.all(occ[pair & ~off, FACING] == 0.0)                   # at the target
    assert np.all(occ[model.mov_t == 0, FACING] == 0.0)              # carrying: no task
    assert pair.sum() == np.unique(model.sep_t).size                 # every separation


def test_a_robot_already_looking_at_the_stages_ball_has_earned_the_facing_reward():
    """A stage (or the session) begins with no angular ground covered: a robot that starts
    out facing Mov gets one expected facing press (at w = 1), once; a turn away and back
    within the stage earns nothing more."""
    from bayesteach.models.progress import FACING, Features

    model = small_model()
    facing_ball_1 = snap(300.0, 500.0, 0.0)           # ball 1 straight ahead, ball 2 behind
    mem = model.initial_memory(Features.of(facing_ball_1))
    mem, occ = model.detect(mem, Features.of(facing_ball_1), 0.2, 0.2)
    np.testing.assert_allclose(occ[model.mov_t == 1, FACING], 1.0)
    assert np.all(occ[model.mov_t == 2, FACING] == 0.0)   # reaching for ball 2: not facing
    away = snap(300.0, 500.0, -math.pi / 2)               # away from both balls
    for s in (facing_ball_1, away, facing_ball_1):
        mem, occ = model.detect(mem, Features.of(s), 0.4, 0.2)
        assert np.all(occ[:, FACING] == 0.0)


def _features(s):
    from bayesteach.models.progress import Features

    return Features.of(s)


def test_infer_table_shows_the_models_own_variables_and_press_types(tmp_path, capsys):
    from bayesteach.cli import main
    from bayesteach.session import write_session
    from bayesteach.teaching import TEACHERS, Task, simulate
    from bayesteach.teaching.loop import LoopParams

    task = Task(1, 2, 305.0)
    result = simulate(task, TEACHERS["shaping"](task, np.random.default_rng(0)), 0,
                      model="progress", params=LoopParams(max_teaching_s=30))
    path = tmp_path / "s.jsonl"
    write_session(result.session, path)
    assert main(["infer", str(path)]) == 0          # the recorded model: progress
    out = capsys.readouterr().out.splitlines()
    assert "P(sep)" in out[0] and "P(Mov)" in out[0]
    assert out[1].split()[-9:] == ["mist", "face", "prog", "capt", "targ", "rep", "Mov", "WRT",
                                   "sep"]
    n = len(result.reports)
    assert n >= 1 and len([ln for ln in out[2:] if ln.strip() and ln.split()[0].isdigit()]) == n
    assert out[-1].startswith("learned: move ")


def _arrivals(model: Progress, seps: list[float], column: int | None = None) -> np.ndarray:
    """Ball 1 carried along the x axis at these separations from ball 2 (at the origin):
    the arrival occasions (or those of ``column``) of every task, per state."""
    from bayesteach.models.progress import ARRIVE, Features

    column = ARRIVE if column is None else column

    def at(s: float) -> Snapshot:
        return Snapshot(np.array([s + 98.0, 0.0, math.pi]),
                        np.array([[s, 0.0], [0.0, 0.0]]), 1)

    mem = model.initial_memory(Features.of(at(seps[0])))
    out = []
    for k, s in enumerate(seps[1:], start=1):
        mem, occ = model.detect(mem, Features.of(at(s)), 0.2 * k, 0.2)
        out.append(occ[:, column])
    return np.array(out)


def test_two_ways_of_judging_progress_and_the_target():
    """[choice] A teacher who keeps a reference rewards new ground only (PROGRESS); one who
    judges the moment rewards any improvement, making up lost ground too (RECENT), and
    presses on while the task is done (its own dwelling weight)."""
    from bayesteach.models.progress import ARRIVE, DWELL, PROGRESS, RECENT

    model = small_model()
    task = int(np.flatnonzero((model.mov_t == 1) & (model.wrt_t == 2)
                              & (model.sep_t == 200.0))[0])
    # 900 -> 700, back out to 800, in again to 600 (q = sep - 200: 700, 500, 600, 400)
    seps = [900.0, 700.0, 800.0, 700.0, 600.0]
    best = _arrivals(model, seps, PROGRESS)[:, task] * model.params.progress_mm
    recent = _arrivals(model, seps, RECENT)[:, task] * model.params.progress_mm
    np.testing.assert_allclose(best, [200.0, 0.0, 0.0, 100.0])     # new ground only
    np.testing.assert_allclose(recent, [200.0, 0.0, 100.0, 100.0])  # coming back counts
    # the six styles: each way of judging with its own weights, per style
    full = Progress(ProgressParams(**MOMENT_STYLES))
    p = full.params
    mu = np.asarray(p.silence)[:, None]
    for k, ref in enumerate(p.style_progress_ref):
        w = p.style_weights[k][1]
        on, off = (RECENT, PROGRESS) if ref == "recent" else (PROGRESS, RECENT)
        np.testing.assert_allclose(full._c[:, k, on], (1 - mu[:, 0]) * w)
        assert not full._c[:, k, off].any()
        np.testing.assert_allclose(full._c[:, k, DWELL], (1 - mu[:, 0]) * p.style_dwell[k])
        np.testing.assert_allclose(full._c[:, k, ARRIVE],
                                   -np.log1p(-(1 - mu[:, 0]) * p.style_weights[k][3]))
    assert set(p.style_progress_ref) == {"best", "recent"}


def test_arrival_is_spread_over_the_way_in():
    """[choice] A person's "close enough" is their own threshold in (0, target_mm]: the one
    arrival occasion is spread over the way in, in proportion to the thresholds crossed (sum
    1 on reaching the target, a half for stopping half-way in); re-armed past the exit."""
    model = small_model()
    task = int(np.flatnonzero((model.mov_t == 1) & (model.wrt_t == 2)
                              & (model.sep_t == 500.0))[0])
    tm = model.params.target_mm
    through = _arrivals(model, [600.0, 550.0, 530.0, 510.0, 500.0, 480.0, 450.0])[:, task]
    assert through.sum() == pytest.approx(1.0)
    # the share of each step: (40 - 30) / 40, then (30 - 10) / 40, (10 - 0) / 40
    np.testing.assert_allclose(through, [0.0, 10 / tm, 20 / tm, 10 / tm, 0.0, 0.0])
    halfway = _arrivals(model, [600.0, 520.0, 520.0, 520.0])[:, task]
    assert halfway.sum() == pytest.approx(0.5)
    # out to 50 mm and back: the same visit (exit at 55 mm); out to 100 mm: a new one
    # (a capture right at the target arrives nowhere: only motion does)
    same = _arrivals(model, [600.0, 500.0, 550.0, 500.0])[:, task]
    assert same.sum() == pytest.approx(1.0)
    again = _arrivals(model, [600.0, 500.0, 600.0, 500.0])[:, task]
    assert again.sum() == pytest.approx(2.0)
    # only tasks whose separation the ball comes within target_mm of see an arrival
    far = np.flatnonzero((model.mov_t == 1) & (model.wrt_t == 2)
                         & (np.abs(model.sep_t - 500.0) > 200.0))
    assert not _arrivals(model, [600.0, 500.0, 450.0])[:, far].any()


def _settles(model: Progress, seps: list[float], column: int | None = None) -> np.ndarray:
    """As :func:`_arrivals`, with the robot's motion read between states as the watch reads
    it (:meth:`Progress.moving`): the "at rest" arrivals (``SETTLE``, or the occasions of
    ``column``) per state."""
    from bayesteach.models.progress import SETTLE, Features

    column = SETTLE if column is None else column

    def at(s: float) -> Features:
        return Features.of(Snapshot(np.array([s + 98.0, 0.0, math.pi]),
                                    np.array([[s, 0.0], [0.0, 0.0], [0.0, 2000.0]]), 1))

    prev = at(seps[0])
    mem = model.initial_memory(prev)
    out = []
    for k, s in enumerate(seps[1:], start=1):
        f = at(s)
        mem, occ = model.detect(mem, f, 0.2 * k, 0.2, moving=model.moving(prev, f, 0.2))
        out.append(occ[:, column])
        prev = f
    return np.array(out)


def test_coming_to_rest_at_the_target_is_its_own_arrival():
    """[choice] A teacher who judges a movement once it ends rewards the target when the
    robot stops there: one occasion a visit, at the first stop, by the share of thresholds
    the stop is inside (as the arrival); passing through without stopping raises none."""
    from bayesteach.models.progress import REST_STYLES

    model = MODELS["progress-rest"].for_balls(3)
    assert model.params.style_arrival == REST_STYLES["style_arrival"]
    tm = model.params.target_mm
    task = int(np.flatnonzero((model.mov_t == 1) & (model.wrt_t == 2)
                              & (model.sep_t == 500.0))[0])
    stop = _settles(model, [600.0, 550.0, 520.0, 520.0, 520.0, 510.0, 510.0])[:, task]
    np.testing.assert_allclose(stop, [0.0, 0.0, (tm - 20) / tm, 0.0, 0.0, 0.0])
    through = _settles(model, [600.0, 550.0, 510.0, 490.0, 450.0, 400.0])[:, task]
    assert not through.any()
    # moving about within the visit for rest_rearm_s (1 s), then stopping: a new movement
    # that ends at the target (going round WRT at the target does this)
    wiggle = [600.0, 500.0, 500.0] + [510.0, 500.0] * 3 + [510.0, 510.0]
    rearm = _settles(model, wiggle)[:, task]
    np.testing.assert_allclose(rearm, [0.0, 1.0] + [0.0] * 7 + [(tm - 10) / tm])
    short = _settles(model, [600.0, 500.0, 500.0, 510.0, 510.0])[:, task]
    np.testing.assert_allclose(short, [0.0, 1.0, 0.0, 0.0])       # 0.2 s of motion: not yet
    # leaving the visit (past the exit) and coming back to rest: a new occasion
    again = _settles(model, [600.0, 500.0, 500.0, 600.0, 500.0, 500.0])[:, task]
    np.testing.assert_allclose(again, [0.0, 1.0, 0.0, 0.0, 1.0])
    # only the "at rest" styles reward it, with the target's weight; the others the arrival
    from bayesteach.models.progress import ARRIVE, SETTLE

    rest = np.asarray(model.params.style_arrival) == "at rest"
    assert rest.any() and (~rest).any()
    # the default teacher rewards the arrival as the robot gets there: no weight at rest
    from bayesteach.models.progress import SETTLE as _S

    assert not MODELS["progress"].for_balls(3)._c[..., _S].any()
    assert (model._c[:, rest, SETTLE] > 0).all() and not model._c[:, rest, ARRIVE].any()
    assert (model._c[:, ~rest, ARRIVE] > 0).all() and not model._c[:, ~rest, SETTLE].any()


@pytest.mark.parametrize("lag", [0.4, 0.0])
def test_what_is_judged_at_rest_is_seen_once_the_robot_has_stayed_still(lag):
    """[choice] A person must see the robot stay still before judging that its movement has
    ended: the at-rest target (and progress judged at rest) is seen ``rest_seen_s`` after the
    first still state, and the reaction delay starts then. By hand: ball 1 carried in to
    520 mm from ball 2 and stopped; a press 1.6 s in, under "the target at rest" only."""
    from bayesteach.models.progress import REST_STYLES

    params = ProgressParams(**{**REST_STYLES, "style_dwell": (0.0,) * 7}, rest_seen_s=lag)
    model = Progress(params)

    def at(t: float, s: float) -> StateEvent:
        return StateEvent(t, Snapshot(np.array([s + 98.0, 0.0, math.pi]),
                                      np.array([[s, 0.0], [0.0, 0.0], [0.0, 2000.0]]), 1))

    states = [at(0.2 * k, s) for k, s in enumerate([600.0, 560.0, 520.0, 520.0, 520.0,
                                                   520.0, 520.0, 520.0, 520.0])]
    eng = ENGINES["collapsed"](model, states[0].snapshot)
    for ev in states:
        eng.watch(ev)
    step = model.prepare(eng.context, SignalEvent(1.6, "reward", states[-1].snapshot))
    sv = model.static_values
    style = list(params.style_names).index("goal, at rest")
    rows = np.flatnonzero((sv[:, 0] == 1) & (sv[:, 1] == 2) & (sv[:, 2] == 500.0)
                          & (sv[:, 5] == style))
    assert rows.size
    # first still state at t = 0.6 (520 -> 520), seen half-way (0.5 s) plus the lag; the
    # stop 20 mm from the target is inside half of the thresholds (0, 40] mm
    mu = sv[rows, 3] / 100.0                     # (the static values are integers:
    slow = sv[rows, 6] == 900                     # silence in %, delay medians in ms)
    c = -np.log1p(-(1.0 - mu) * 0.95)
    f = model.delay_pdf(np.array(1.6 - 0.5 - lag))[slow.astype(int)]
    got = step.open[rows, TYPE_NAMES.index("target")]
    np.testing.assert_allclose(got, np.log(c * 0.5 * f), rtol=1e-12)


def test_a_teacher_who_judges_each_movement_rewards_its_progress_once_it_ends():
    """[choice] Progress as a teacher who judges a movement once it has ended sees it: at the
    first still state after motion, the new ground since the last press or stop, a point
    occasion of size gain / progress_mm up to 1; nothing while it moves, nothing for a
    movement that ends no better, and only the "at rest" progress style rewards it."""
    from bayesteach.models.progress import PROGRESS, REST_STYLES, STOP_PROGRESS

    model = MODELS["progress-rest"].for_balls(3)
    assert model.params.style_progress_ref == REST_STYLES["style_progress_ref"]
    pm = model.params.progress_mm
    task = int(np.flatnonzero((model.mov_t == 1) & (model.wrt_t == 2)
                              & (model.sep_t == 300.0))[0])
    # 900 -> 600 mm and a stop: 300 mm of new ground (size capped at 1); then 600 -> 580
    # and a stop: 20 mm more; then out to 700 and a stop: worse, nothing
    seps = [900.0, 800.0, 700.0, 600.0, 600.0, 600.0, 590.0, 580.0, 580.0, 650.0, 700.0,
            700.0]
    got = _settles(model, seps, STOP_PROGRESS)[:, task]
    np.testing.assert_allclose(got, [0, 0, 0, 1.0, 0, 0, 0, 20.0 / pm, 0, 0, 0])
    # back in from 700 to 560 and a stop: only the ground beyond the best stop (580) is new
    back = _settles(model, [*seps, 650.0, 560.0, 560.0], STOP_PROGRESS)[:, task]
    np.testing.assert_allclose(back[-3:], [0.0, 0.0, 20.0 / pm])
    # passing through without stopping raises nothing
    assert not _settles(model, [900.0, 800.0, 700.0, 600.0, 500.0],
                        STOP_PROGRESS)[:, task].any()
    # only the style that judges progress at rest weighs it, and it weighs no progress in
    # motion; the other styles the other way round
    judged = np.asarray(model.params.style_progress_ref) == "at rest"
    assert judged.sum() == 1
    assert (model._c[:, judged, STOP_PROGRESS] > 0).all()
    assert not model._c[:, judged, PROGRESS].any()
    assert not model._c[:, ~judged, STOP_PROGRESS].any()
    # the progress model's own styles (and the moment option's) have no such style
    for name in ("progress", "progress-moment"):
        assert not MODELS[name].for_balls(3)._c[..., STOP_PROGRESS].any()


def test_the_robot_is_at_rest_when_the_free_balls_keep_their_distance_and_bearing():
    from bayesteach.models.progress import Features

    model = Progress(ProgressParams())
    balls = np.array([[500.0, 500.0], [1500.0, 500.0], [1000.0, 1500.0]])
    a = Features.of(Snapshot(np.array([1000.0, 500.0, 0.0]), balls, 0))
    still = Features.of(Snapshot(np.array([1002.0, 500.0, 0.0]), balls, 0))      # 10 mm/s
    drove = Features.of(Snapshot(np.array([1010.0, 500.0, 0.0]), balls, 0))      # 50 mm/s
    turned = Features.of(Snapshot(np.array([1000.0, 500.0, 0.1]), balls, 0))     # 29 deg/s
    assert not model.moving(a, still, 0.2)[0]
    assert model.moving(a, drove, 0.2)[0] and model.moving(a, turned, 0.2)[0]
    # batched, as the forecasts are: (C, 1)
    batch = Features.stack([Snapshot(np.array([1002.0, 500.0, 0.0]), balls, 0),
                            Snapshot(np.array([1010.0, 500.0, 0.0]), balls, 0)])
    np.testing.assert_array_equal(model.moving(a, batch, np.full((2, 1), 0.2)),
                                  [[False], [True]])


def test_putting_a_ball_down_arrives_nowhere():
    """Mov = 0: releasing a ball where the robot stands is no arrival at the separations it
    happens to be at (it went round a capture/release loop that fed itself); only the
    dwelling rate follows."""
    from bayesteach.models.progress import ARRIVE, DWELL, Features

    model = small_model()
    balls = np.array([[500.0, 500.0], [1500.0, 500.0]])
    holding = Snapshot(np.array([1000.0, 500.0, 0.0]), np.array([[1098.0, 500.0],
                                                                  [1500.0, 500.0]]), 1)
    put_down = Snapshot(np.array([1000.0, 500.0, 0.0]), np.array([[1098.0, 500.0],
                                                                   [1500.0, 500.0]]), 0)
    del balls
    mem = model.initial_memory(Features.of(holding))
    mem, occ = model.detect(mem, Features.of(put_down), 0.2, 0.2)
    robot_at = (model.mov_t == 0) & (model.wrt_t == 2) & (np.abs(model.sep_t - 500.0) < 1)
    assert robot_at.sum() == 1
    assert not occ[:, ARRIVE].any()
    mem, occ = model.detect(mem, Features.of(put_down), 0.4, 0.2)
    assert occ[robot_at, DWELL] == pytest.approx(0.2 / model.params.target_repeat_s)
    assert not occ[:, ARRIVE].any()


def test_placing_progress_counts_in_full_however_the_robot_drives():
    """Reaching, backing up to Mov counts a quarter; placing, taking the ball farther from
    WRT by backing away (the robot faces WRT) counts in full: a person watches the ball."""
    from bayesteach.models.progress import PROGRESS, Features

    model = small_model()

    def at(s: float) -> Snapshot:      # ball 1 held s from ball 2 (origin), robot facing it
        return Snapshot(np.array([s + 98.0, 0.0, math.pi]),
                        np.array([[s, 0.0], [0.0, 0.0]]), 1)

    task = int(np.flatnonzero((model.mov_t == 1) & (model.wrt_t == 2)
                              & (model.sep_t == 800.0))[0])
    mem = model.initial_memory(Features.of(at(400.0)))
    mem, occ = model.detect(mem, Features.of(at(550.0)), 0.2, 0.2)
    assert occ[task, PROGRESS] == pytest.approx(150.0 / model.params.progress_mm)
    # reaching for ball 1, backing up to it (the robot faces away from it): a quarter
    far = Snapshot(np.array([1000.0, 0.0, 0.0]), np.array([[500.0, 0.0], [0.0, 800.0]]), 0)
    near = Snapshot(np.array([850.0, 0.0, 0.0]), np.array([[500.0, 0.0], [0.0, 800.0]]), 0)
    mem = model.initial_memory(Features.of(far))
    mem, occ = model.detect(mem, Features.of(near), 0.2, 0.2)
    reach = np.flatnonzero(model.mov_t == 1)
    np.testing.assert_allclose(occ[reach, PROGRESS],
                               model.params.progress_off_heading * 150.0
                               / model.params.progress_mm)


@pytest.mark.parametrize("held", [0, 1])
def test_an_orbit_keeps_the_separation_from_wrt_and_changes_the_others(held):
    """The orbit probe goes round WRT at one separation (the held ball, or the robot itself
    with an empty ring): the same distance from WRT at its end, another from ball 3."""
    from bayesteach.models.progress_acts import Kinematics, orbit
    from bayesteach.world.controller import Approach, Carry, bearing_spot
    from bayesteach.world.physics import WorldParams

    wp = WorldParams()
    balls = np.array([[800.0, 800.0], [1500.0, 1800.0], [2300.0, 1800.0]])
    robot = np.array([1500.0, 1300.0, math.pi / 2])
    if held:                        # ball 1 in the ring, 500 mm from ball 2
        robot[1] -= wp.ring_distance
        balls[0] = robot[:2] + np.array([0.0, wp.ring_distance])
    s = Snapshot(robot, balls, held)
    here = balls[0] if held else robot[:2]
    sep = float(np.hypot(*(here - balls[1])))
    k = Kinematics()
    b = orbit(s, 0.0, 2, sep, math.pi / 4, k, wp)
    assert b is not None
    goal = b.goals[0]
    assert isinstance(goal, Carry if held else Approach)
    assert goal.bearing is not None
    spot = bearing_spot(s, goal, wp)
    end = b.frames[-1][1]
    moved = end.balls[0] if held else end.robot[:2]
    assert abs(np.hypot(*(moved - balls[1])) - sep) < 40.0          # still sep from WRT
    assert abs(np.hypot(*(moved - balls[2])) - np.hypot(*(here - balls[2]))) > 200.0
    # it goes round on its circle (the ball, the robot trailing it; or the robot itself):
    # every forecast frame keeps the separation, and the forecast ends where the controller
    # takes the robot
    from bayesteach.world.controller import DEFAULT_TUNING, execute
    from bayesteach.world.physics import WorldState
    assert all(abs(np.hypot(*((f.balls[0] if held else f.robot[:2]) - balls[1])) - sep)
               < (5.0 if held else 10.0) for _, f in b.frames)
    tuning = dataclasses.replace(DEFAULT_TUNING, speed_limit=b.speed_mm_s)
    final, _ = execute(WorldState(robot=robot, balls=balls, held=held), goal, wp,
                       tuning=tuning, timeout=b.frames[-1][0])
    assert np.hypot(*(end.robot[:2] - final.robot[:2])) < 15.0
    if not held:                  # (the held ball's way round is longer than the forecast)
        assert np.hypot(*(end.robot[:2] - spot)) < 30.0         # where the controller goes
    assert b.label.startswith("carry ball 1 round ball 2" if held else "go round ball 2")


def test_orbit_turns_are_arcs_of_at_most_a_quarter_turn():
    from bayesteach.models.progress_acts import Kinematics, orbit_turns

    k = Kinematics(orbit_arcs_mm=(300.0, 600.0))
    assert orbit_turns(600.0, k) == pytest.approx([-0.5, 0.5, -1.0, 1.0])
    # close to WRT the arcs are capped at a quarter turn, and one cap is offered once
    assert orbit_turns(300.0, k) == pytest.approx([-1.0, 1.0, -math.pi / 2, math.pi / 2])
    assert orbit_turns(150.0, k) == pytest.approx([-math.pi / 2, math.pi / 2])
    # far from WRT at least 20 degrees, twice the controller's bearing tolerance (a turn
    # within it would be "reached" where the robot stands), near-equal turns once
    twenty = math.radians(20.0)
    assert orbit_turns(900.0, k) == pytest.approx([-twenty, twenty, -2 / 3, 2 / 3])
    assert orbit_turns(1700.0, k) == pytest.approx([-twenty, twenty])


def test_waiting_at_a_separation_asks_whether_it_is_the_target():
    """Holding still after bringing ball 1 to 400 mm from ball 2: a press is expected under
    the tasks whose target is here (the finished task is rewarded while it lasts), not under
    one whose target the ball passed on the way."""
    from bayesteach.models.progress_acts import Kinematics, hold

    model = small_model()

    def at(s: float, t: float) -> StateEvent:
        return StateEvent(t, Snapshot(np.array([s + 98.0, 0.0, math.pi]),
                                      np.array([[s, 0.0], [0.0, 0.0]]), 1))
    events = [at(700.0 - 30.0 * i, 0.2 * i) for i in range(11)]          # 700 -> 400 mm
    events += [at(400.0, 2.0 + 0.2 * i) for i in range(1, 6)]             # then stays 1 s
    eng = _engine(model, events)
    k = Kinematics()
    bh = hold(events[-1].snapshot, events[-1].t, k)
    assert bh.goals == () and bh.duration_s == k.hold_s == bh.wait_s
    assert all(s is events[-1].snapshot for _, s in bh.frames)
    assert bh.frames[-1][0] == pytest.approx(events[-1].t + k.hold_s)
    p = -np.expm1(model.press_log_silence(eng.context, bh))
    task = model.task_index

    def p_task(mov: int, wrt: int, sep: float) -> float:
        pair = int(np.flatnonzero((model.pairs[:, 0] == mov) & (model.pairs[:, 1] == wrt))[0])
        j = int(np.flatnonzero(model.separations == sep)[0])
        return float(p[task == pair * model.separations.size + j].mean())

    here, passed = p_task(1, 2, 400.0), p_task(1, 2, 600.0)
    eps_only = -math.expm1(-0.02 * (k.hold_s + 2.0))       # mistakes over the hold and tail
    assert passed == pytest.approx(eps_only, rel=0.05)
    assert here > 4 * passed          # about 0.47 against 0.10


def _silence_one_at_a_time(model, context, frames, tail_s=2.0, tasks=None):
    """The forecast silence by its definition: one forecast, state by state (unbatched
    features, occasions collected in time order, then summed with their delay mass)."""
    from bayesteach.models.progress import AT_REST_OCC, Features, Occasions

    t0 = context.t
    t_end = frames[-1][0] + tail_s
    recent, mem = context.recent, context.memory
    if tasks is not None:
        recent, mem = Occasions(recent.t, recent.occ[:, tasks]), mem.take(tasks)
    t_prev, prev = t0, context.prev
    for t, s in frames:
        f = Features.of(s)
        mem, occ = model.detect(mem, f, t, t - t_prev, tasks,
                                moving=model.moving(prev, f, t - t_prev))
        # what is judged at rest is seen rest_seen_s later (section 3), the rest half-way
        rest = np.isin(np.arange(occ.shape[-1]), AT_REST_OCC)
        recent = recent.plus(Occasions.of(0.5 * (t_prev + t), np.where(rest, 0.0, occ)))
        recent = recent.plus(Occasions.of(0.5 * (t_prev + t) + model.params.rest_seen_s,
                                          np.where(rest, occ, 0.0)))
        t_prev, prev = t, f
    mass = model._rates(recent, model.delay_cdf(t_end - recent.t) - model.delay_cdf(t0 - recent.t))
    log_sil = -model._integral(mass, t_end - t0)
    if tasks is None:
        return log_sil
    out = np.broadcast_to(-model._eps[None, None, :, None, None] * (t_end - t0),
                          (model.n_tasks, *model.habit_shape)).copy()
    out[tasks] = log_sil.reshape(tasks.size, *model.habit_shape)
    return out.ravel()


@pytest.mark.parametrize("name", ["progress", "progress-rest"])
@pytest.mark.parametrize("held", [0, 1])
def test_batched_forecasts_match_one_at_a_time(held, name):
    """Every candidate of a decision, scored together, gets the silence it gets alone (the
    selector's batch), for all tasks and for the relevant ones; ragged lengths included;
    with the default's occasions judged at rest, seen ``rest_seen_s`` late, too."""
    from bayesteach.models.progress import Features
    from bayesteach.models.progress_acts import behaviours
    from bayesteach.world.physics import WorldParams

    model = MODELS[name].for_balls(3)
    balls = np.array([[800.0, 800.0], [1500.0, 1800.0], [2300.0, 1100.0]])
    events, t = [], 0.0
    for i in range(25):              # the robot drives toward ball 1 (and takes it)
        x = 300.0 + 16.0 * i
        b = balls.copy()
        h = held if i >= 20 else 0
        if h:
            b[0] = [x + 150.0, 800.0]
        events.append(StateEvent(t, Snapshot(np.array([x, 800.0, 0.0]), b, h)))
        t = round(t + 0.2, 10)
        if i == 12:
            events.append(SignalEvent(t - 0.1, "reward", events[-1].snapshot))
    eng = _engine(model, events)
    snap_now = events[-1].snapshot
    cands = behaviours(model, eng.posterior(), eng.context, snap_now, world_params=WorldParams())
    assert len({len(b.frames) for b in cands}) > 1          # ragged
    batch = model.press_log_silences(eng.context, cands)
    for b, row in zip(cands, batch, strict=True):
        ref = _silence_one_at_a_time(model, eng.context, b.frames, tasks=b.tasks)
        np.testing.assert_allclose(row, ref, rtol=1e-12, atol=1e-12, err_msg=b.label)
    full = model.silence_log_probs(eng.context, [b.frames for b in cands[:4]])
    for b, row in zip(cands[:4], full, strict=True):
        np.testing.assert_allclose(row, _silence_one_at_a_time(model, eng.context, b.frames),
                                   rtol=1e-12, atol=1e-12)
    some = np.arange(0, model.n_tasks, 3)               # a strict subset of the tasks
    part = model.silence_log_probs(eng.context, [b.frames for b in cands], tasks=some)
    for b, row in zip(cands, part, strict=True):
        ref = _silence_one_at_a_time(model, eng.context, b.frames, tasks=some)
        np.testing.assert_allclose(row, ref, rtol=1e-12, atol=1e-12, err_msg=b.label)
    # the selector's per-task sums, computed by the model without the (C, S) table, are
    # the weighted sums of 1 - exp(log silence) over each task's hypotheses; with a subset
    # forecast (the others: mistakes only), with every task, and under any weights
    rng = np.random.default_rng(5)
    for w in (eng.posterior().static_probs(), rng.dirichlet(np.ones(batch.shape[1]))):
        for tasks in (cands[0].tasks, some, None):
            bs = [dataclasses.replace(b, tasks=tasks) for b in cands]
            p_press = -np.expm1(model.press_log_silences(eng.context, bs))
            w_task, pw_task = model.task_press_probs(eng.context, bs, w)
            by = model.task_index
            np.testing.assert_allclose(w_task, np.bincount(by, weights=w), rtol=1e-12,
                                       atol=1e-15)
            ref = np.stack([np.bincount(by, weights=w * row) for row in p_press])
            np.testing.assert_allclose(pw_task, ref, rtol=1e-12, atol=1e-15)
    stacked = Features.stack([snap_now, events[3].snapshot])
    for k, s in enumerate([snap_now, events[3].snapshot]):
        one = Features.of(s)
        assert np.array_equal(stacked.sep[k], one.sep)
        assert np.array_equal(stacked.theta[k], one.theta) and stacked.held[k, 0] == one.held


def test_an_orbit_the_controller_would_find_done_is_not_offered():
    """A turn within the controller's bearing tolerance: the goal is reached where the robot
    stands, so the forecast's motion would never happen (the robot would stall on it)."""
    from bayesteach.models.progress_acts import Kinematics, orbit
    from bayesteach.world.physics import WorldParams

    wp = WorldParams()
    balls = np.array([[800.0, 800.0], [1500.0, 1800.0], [2300.0, 1800.0]])
    s = Snapshot(np.array([1500.0, 1300.0, math.pi / 2]), balls, 0)
    sep = float(np.hypot(*(s.robot[:2] - balls[1])))
    k = Kinematics()
    assert orbit(s, 0.0, 2, sep, math.radians(5.0), k, wp) is None
    assert orbit(s, 0.0, 2, sep, math.radians(30.0), k, wp) is not None


def test_the_info_selector_never_repeats_a_motion_that_left_the_robot_in_place():
    """If the controller ends a picked goal at once (the robot did not move), picking it
    again from the same place would stall the robot for good: the next best is picked."""
    from bayesteach.teaching.actions import InfoSelector
    from bayesteach.world.controller import Face

    class Toy:
        task_index = np.array([0, 1])

        def behaviours(self, posterior, context, snap, world_params=None):
            from bayesteach.models.progress_acts import Behaviour
            return [Behaviour((Face(1),), "stuck", [], 1.0),
                    Behaviour((Face(2),), "other", [], 1.0),
                    Behaviour((), "wait", [], 1.0)]

        def press_log_silence(self, context, b):
            return np.log({"stuck": [0.1, 0.9], "other": [0.3, 0.7], "wait": [0.5, 0.5]}
                          [b.label])

        def learned_task(self, posterior, context):
            from bayesteach.models.base import LearnedTask
            return LearnedTask(1, 2, 300.0, 0.5, False)

    class Post:
        def static_probs(self):
            return np.array([0.5, 0.5])

    sel, rng = InfoSelector(), np.random.default_rng(0)
    here = Snapshot(np.array([500.0, 500.0, 0.0]), np.array([[900.0, 500.0],
                                                              [500.0, 900.0]]), 0)
    assert sel.select(Post(), Toy(), None, here, rng).label == "stuck"
    assert sel.select(Post(), Toy(), None, here, rng).label == "other"    # did not move
    moved = Snapshot(np.array([600.0, 500.0, 0.0]), here.balls, 0)
    assert sel.select(Post(), Toy(), None, moved, rng).label == "stuck"   # moved since


def test_the_info_selector_scores_alike_with_the_models_per_task_sums_and_without():
    """The selector takes the model's task_press_probs where it has one; hidden, it falls
    back on the (C, S) silences: every candidate's score is the same to 1e-12."""
    from bayesteach.teaching.actions import InfoSelector
    from bayesteach.world.physics import WorldParams

    model = MODELS["progress-rest"].for_balls(2)
    events = capture_session(press_at=1.3)

    class Generic:                      # the same model without its per-task sums
        def __getattr__(self, name):
            if name == "task_press_probs":
                raise AttributeError(name)
            return getattr(model, name)

    eng = _engine(model, events)
    calls, per_task = [], model.task_press_probs
    model.task_press_probs = lambda *a: (calls.append(1), per_task(*a))[1]
    scores = []
    for m in (model, Generic()):
        sel = InfoSelector()
        sel.select(eng.posterior(), m, eng.context, events[-1].snapshot,
                   np.random.default_rng(0), world_params=WorldParams())
        scores.append(dict(sel.last_scores))
    assert calls == [1]                 # the model's own sums, once; then the fallback
    assert scores[0].keys() == scores[1].keys() and len(scores[0]) > 3
    for label, x in scores[0].items():
        assert x == pytest.approx(scores[1][label], rel=1e-12, abs=1e-15), label


def test_no_orbit_before_the_evidence_favours_a_pair():
    """With a flat belief no "go round" question is offered (each is worth little, and a
    robot circling a far ball before any press looks aimless); waiting is always offered."""
    from bayesteach.models.progress_acts import behaviours
    from bayesteach.world.physics import WorldParams

    model = MODELS["progress"].for_balls(3)
    balls = np.array([[800.0, 800.0], [1500.0, 1800.0], [2300.0, 1100.0]])
    start = Snapshot(np.array([300.0, 2500.0, 0.0]), balls, 0)
    eng = ENGINES["collapsed"](model, start)
    labels = [b.label for b in behaviours(model, eng.posterior(), eng.context, start,
                                          world_params=WorldParams())]
    assert not [x for x in labels if "round" in x]
    assert "wait and watch" in labels and any(x.startswith("capture") for x in labels)


def test_with_nothing_worth_asking_the_robot_acts_out_its_best_guess():
    """Below min_info nats/s for every candidate the exploit is picked, not the best of
    nothing (a robot waiting on a belief that waiting cannot change stands still for good)."""
    from bayesteach.models.base import LearnedTask
    from bayesteach.models.progress_acts import Behaviour
    from bayesteach.teaching.actions import InfoSelector
    from bayesteach.world.controller import Face, Release

    class Toy:
        task_index = np.array([0, 1])

        def behaviours(self, posterior, context, snap, world_params=None):
            return [Behaviour((), "wait", [], 1.0),
                    Behaviour((Release(),), "put down", [], 1.0, exploit=True),
                    Behaviour((Face(2),), "face", [], 1.0)]

        def press_log_silence(self, context, b):
            p = {"wait": 1e-4, "put down": 0.0, "face": 0.0}[b.label]   # I ~ 5e-5 nats/s
            return np.log1p(-np.array([p, 0.0]))

        def learned_task(self, posterior, context):
            return LearnedTask(0, 2, 300.0, 0.98, False)

    class Post:
        def static_probs(self):
            return np.array([0.5, 0.5])

    here = Snapshot(np.array([500.0, 500.0, 0.0]), np.array([[650.0, 500.0],
                                                              [500.0, 900.0]]), 1)
    rng = np.random.default_rng(0)
    assert InfoSelector().select(Post(), Toy(), None, here, rng).label == "put down"
    assert InfoSelector(min_info=0.0).select(Post(), Toy(), None, here, rng).label == "wait"
    with pytest.raises(ValueError, match="min_info"):
        InfoSelector(min_info=-1.0)


def test_the_robot_itself_with_a_ball_in_the_ring_puts_it_down_first():
    """The most probable task is the robot alone (mov = 0) and it holds a ball: letting go is
    the task's next step (the exploit), not one probe among others."""
    from bayesteach.models.progress_acts import behaviours
    from bayesteach.world.physics import WorldParams

    model = MODELS["progress"].for_balls(3)
    balls = np.array([[800.0, 800.0], [1500.0, 1800.0], [2300.0, 1100.0]])
    t, events = 0.0, []
    for i in range(20):                      # the robot alone drives toward ball 3, pressed
        events.append(StateEvent(t, Snapshot(np.array([1500.0 + 30 * i, 600.0, 0.0]),
                                             balls, 0)))
        t = round(t + 0.2, 10)
        if i in (6, 12, 18):
            events.append(SignalEvent(t - 0.1, "reward", events[-1].snapshot))
    eng = _engine(model, events)
    assert model.learned_task(eng.posterior()).mov == 0
    held = balls.copy()
    held[1] = [2220.0, 600.0]
    snap_h = Snapshot(np.array([2070.0, 600.0, 0.0]), held, 2)
    cands = behaviours(model, eng.posterior(), eng.context, snap_h, world_params=WorldParams())
    ex = [b for b in cands if b.exploit]
    assert [b.label for b in ex] == ["put down ball 2"]
    assert sum(b.label.startswith("put down") for b in cands) == 1


def test_capturing_another_ball_forecasts_putting_the_held_one_down_first():
    """The controller lets go of the held ball before it drives to another one: the forecast
    must not carry the held ball along (it read a capture as a sweep of the held ball's
    separations, and the robot swapped two balls for minutes)."""
    from bayesteach.models.progress_acts import Kinematics, capture
    from bayesteach.world.controller import Capture, execute
    from bayesteach.world.physics import WorldParams, WorldState, observe

    wp = WorldParams()
    balls = np.array([[1000.0, 1000.0], [2000.0, 1600.0], [600.0, 2400.0]])
    robot = np.array([850.0, 1000.0, 0.0])
    balls_held = balls.copy()
    balls_held[0] = robot[:2] + [wp.ring_distance, 0.0]
    s = Snapshot(robot, balls_held, 1)
    b = capture(s, 0.0, 2, Kinematics())
    assert b.goals == (Capture(2),)
    assert all(np.allclose(f.balls[0], balls_held[0]) for _, f in b.frames)   # left there
    assert [f.held for _, f in b.frames[:-1]] == [0] * (len(b.frames) - 1)
    assert b.frames[-1][1].held == 2 or len(b.frames) == Kinematics().max_frames
    # and that is what the controller does: ball 1 stays within a few cm of where it was
    end, _ = execute(WorldState(robot=robot, balls=balls_held, held=1), Capture(2), wp,
                     timeout=30.0)
    assert np.hypot(*(observe(end, wp).balls[0] - balls_held[0])) < 150.0


def _carry_then_press(stop_mm: float, presses: tuple[float, ...] = ()):
    """Ball 1 carried from 1300 to ``stop_mm`` mm from ball 2 at 150 mm/s, in silence, then
    held still, with presses ``presses`` s after it stops, for 1.6 s after the last (6 s
    without). Ball 3 sits off the line."""
    balls = np.array([[1300.0, 800.0], [0.0, 800.0], [700.0, 1900.0]])
    events, t, x = [], 0.0, 1300.0
    while True:
        b = balls.copy()
        b[0, 0] = x
        events.append(StateEvent(t, Snapshot(np.array([x + 150.0, 800.0, math.pi]), b, 1)))
        if x <= stop_mm:
            break
        x, t = max(x - 30.0, stop_mm), round(t + 0.2, 10)
    still, stop = events[-1].snapshot, t
    pending = sorted(presses)
    for i in range(1, int(5 * (max(presses, default=4.4) + 1.6)) + 1):
        t = round(stop + 0.2 * i, 10)
        while pending and stop + pending[0] < t:
            events.append(SignalEvent(round(stop + pending.pop(0), 10), "reward", still))
        events.append(StateEvent(t, still))
    return events


def test_a_press_read_as_the_finished_task_asks_which_ball_first():
    """The decision a press prompts: read as the task done with a fair chance
    (``Kinematics.after_press_target``; a second press 5 s on while the ball stays: the
    finished task rewarded while it lasts), the only
    candidates are the orbits (which ball is the separation measured from?); a press read
    otherwise (the first: progress toward a separation beyond), or a decision later on, gets
    every kind of candidate. (A teacher who rarely errs: with the default grid of mistake
    rates, a press at a spot every separation on the way was silently carried through reads
    as a mistake for a while: the robot itself is then the most probable Mov.)"""
    from bayesteach.models.progress_acts import Kinematics, behaviours
    from bayesteach.world.physics import WorldParams

    model = small_model(n_balls=3, mistakes_per_s=(0.002,))
    target = model.type_names.index("target")

    def decide(events):
        # the loop's order: the state events up to the press, then the press (re-plans)
        eng = _engine(model, events)
        last = next(ev for ev in reversed(events) if isinstance(ev, StateEvent))
        post = eng.posterior()
        read = post.latest_type_probs() if eng.n_signals else None
        return read, behaviours(model, post, eng.context, last.snapshot,
                                world_params=WorldParams())

    events = _carry_then_press(500.0, presses=(0.45, 5.45))
    first, second = (i for i, ev in enumerate(events) if isinstance(ev, SignalEvent))
    bar = Kinematics().after_press_target
    read, cands = decide(events[:first + 1])
    assert read[target] < bar
    assert {"carry", "hold"} <= {b.kind for b in cands}
    read, cands = decide(events[:second + 1])
    assert read[target] > bar, dict(zip(model.type_names, read.round(3), strict=True))
    assert cands and {b.kind for b in cands} == {"orbit"}
    assert "carry ball 1 round ball 2 at 500 mm" in {b.label for b in cands}
    # the decision after the next state event: every kind again
    assert events[second + 1].t - events[second].t < Kinematics().after_press_s
    _, later = decide(events[:second + 2] + [events[second + 4]])
    assert {"carry", "orbit", "hold"} <= {b.kind for b in later}
    # no press: nothing to read, every kind
    _, silent = decide(_carry_then_press(500.0))
    assert {"carry", "hold"} <= {b.kind for b in silent}


def test_the_moment_option_is_a_model_by_name_that_replays_exactly(tmp_path):
    """``progress-moment`` is ``progress`` with MOMENT_STYLES, chosen by name everywhere a
    model is (simulate, serve, evaluate), and its sessions replay through that name."""
    from bayesteach.models import ProgressMoment
    from bayesteach.models.progress import MOMENT_STYLES
    from bayesteach.replay import infer_session, make_model
    from bayesteach.session import read_session, write_session
    from bayesteach.teaching import TEACHERS, Task, simulate

    model = make_model("progress-moment", 3)
    assert type(model) is ProgressMoment and model.name == "progress-moment"
    assert model.params == ProgressParams(n_balls=3, **MOMENT_STYLES)
    assert model.params.style_names[-1] == "shaper, in the moment"
    assert type(model.with_params(sep_step_mm=50.0)) is ProgressMoment
    assert ProgressMoment().params == ProgressParams(**MOMENT_STYLES)
    task = Task(1, 2, 305.0)
    result = simulate(task, TEACHERS["shaping"](task, np.random.default_rng(3)), 3,
                      model="progress-moment")
    assert result.session.header.meta["model"] == "progress-moment"
    path = tmp_path / "s.jsonl"
    write_session(result.session, path)
    again = infer_session(read_session(path))
    assert len(again.signals) == result.n_signals >= 1
    for a, b in zip(result.reports, again.signals, strict=True):
        assert a.marginals == b.marginals and a.type == b.type    # bit for bit
    assert again.learned == result.learned
    default = MODELS["progress"].for_balls(3)
    assert model.n_habits == default.n_habits // len(default.params.style_names) * 4
