"""Baselines: each learner on scripted presses, the runner, execution, parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesteach.baselines import (
    ALGORITHMS,
    AppendLearner,
    AppendParams,
    CountingLearner,
    CountingParams,
    Learner,
    QLearner,
    QLearningParams,
    TamerLearner,
    TamerParams,
    execute_learned,
    run_episode,
    signals_to_learn,
)
from bayesteach.baselines.base import Rollout, task_from_rollout
from bayesteach.baselines.primitives import (
    CAPTURE,
    FACE,
    LEVELS_MM,
    RELEASE,
    TOWARD,
    Primitive,
    primitive_set,
    random_primitive,
    valid_mask,
)
from bayesteach.baselines.tabular import encode_state
from bayesteach.models import LearnedTask
from bayesteach.snapshot import Snapshot
from bayesteach.teaching import TEACHERS, Task
from bayesteach.world.controller import Approach, Capture, Carry, Face, Release
from bayesteach.world.physics import WorldParams, initial

WP = WorldParams()
BALLS = np.array([[1000.0, 1000.0], [2000.0, 1000.0], [2600.0, 2400.0]])
RING = WP.ring_distance  # 98.5 mm


def snap(x: float, y: float, h: float, held: int = 0, ball1=None) -> Snapshot:
    balls = BALLS.copy()
    if ball1 is not None:
        balls[0] = ball1
    return Snapshot([x, y, h], balls, held)


def holding(x: float) -> Snapshot:
    """The robot at (x, 1000) facing +x with ball 1 in its ring."""
    return snap(x, 1000.0, 0.0, held=1, ball1=[x + RING, 1000.0])


# the paper's kind of teaching of (Mov=1, WRT=2, 300 mm) as (press snapshot, executing)
SCRIPT = [
    (snap(1000.0, 500.0, math.pi / 2), Primitive(FACE, 1)),              # faced Mov
    (snap(1000.0, 800.0, math.pi / 2), Primitive(TOWARD, 1, 300.0)),     # closer to Mov
    (holding(901.5), Primitive(CAPTURE, 1)),                             # captured Mov
    (holding(1300.0), Primitive(TOWARD, 2, 300.0)),                      # closer to target
    (holding(1601.5), Primitive(TOWARD, 2, 300.0)),                      # at target
    (holding(1601.5), Primitive(TOWARD, 2, 300.0)),                      # at target again
]
START = snap(1000.0, 500.0, math.pi)


def _feed(learner, script=SCRIPT, start=START):
    learner.start(start)
    out = []
    for k, (s, prim) in enumerate(script):
        learner.current = prim
        learner.reward(float(k + 1), s)
        out.append(learner.learned())
    return out


# ---- primitives ----------------------------------------------------------------------------

def test_primitives_translate_to_controller_goals():
    assert Primitive(FACE, 2).goals(0) == (Face(2),)
    assert Primitive(CAPTURE, 3).goals(1) == (Capture(3),)
    assert Primitive(RELEASE).goals(2) == (Release(),)
    # toward: the robot itself with nothing held, else the held ball
    assert Primitive(TOWARD, 2, 400.0).goals(0) == (Approach(2, 400.0),)
    assert Primitive(TOWARD, 2, 400.0).goals(1) == (Carry(2, 400.0),)
    prims = primitive_set(3)
    assert len(prims) == 3 + 3 + 3 * 16 + 1 and LEVELS_MM[0] == 150 and LEVELS_MM[-1] == 900
    ok = valid_mask(prims, 1)
    assert not any(ok[i] for i, p in enumerate(prims) if p.ball == 1)
    assert ok[prims.index(Primitive(RELEASE))]
    assert not valid_mask(prims, 0)[prims.index(Primitive(RELEASE))]


def test_random_primitive_draws_the_kind_first():
    prims = primitive_set(3)
    rng = np.random.default_rng(0)
    kinds = [prims[random_primitive(prims, 1, rng)].kind for _ in range(4000)]
    freq = {k: kinds.count(k) / 4000 for k in (FACE, CAPTURE, TOWARD, RELEASE)}
    for k in freq:  # 4 valid kinds while holding: 1/4 each
        assert freq[k] == pytest.approx(0.25, abs=0.03)
    assert all(prims[random_primitive(prims, 1, rng)].ball != 1 for _ in range(200))


def test_state_encodings():
    s = holding(1300.0)  # ball 1 held at 1398.5; ball 2 at 601.5, ball 3 at ~1265 from it
    assert encode_state(s, "held", 20.0) == (1,)
    assert encode_state(s, "held+faced", 20.0) == (1, 2)       # ball 2 straight ahead
    assert encode_state(s, "held+faced+bins", 20.0) == (1, 2, -1, 2, 3)


# ---- counting ------------------------------------------------------------------------------

def test_counting_reads_the_scripted_task():
    learner = CountingLearner(WP)
    after = _feed(learner)
    # before the capture the votes tie for "move yourself": the robot reads Mov = 0
    assert after[0].mov == 0 and after[0].wrt == 1
    lt = after[-1]
    assert (lt.mov, lt.wrt) == (1, 2)
    # separations at presses while holding: 901.5 + 98.5 -> 1000, 601.5, 300, 300
    assert lt.distance_mm == pytest.approx(300.0)
    assert 0.0 < lt.probability <= 1.0
    # votes: two presses with nothing held, four holding ball 1 (weight 2)
    assert learner.mov_votes[0] == 2 and learner.mov_votes[1] == pytest.approx(2 + 8)


def test_counting_reads_mov_zero_when_nothing_is_ever_held():
    balls = [[400.0, 2600.0], [2000.0, 1000.0], [2600.0, 2400.0]]   # ball 1 out of the way
    script = [(Snapshot([500.0, 1000.0, 0.0], balls, 0), Primitive(FACE, 2)),
              (Snapshot([1200.0, 1000.0, 0.0], balls, 0), Primitive(TOWARD, 2, 700.0)),
              (Snapshot([1300.0, 1000.0, 0.0], balls, 0), Primitive(TOWARD, 2, 700.0))]
    learner = CountingLearner(WP)
    lt = _feed(learner, script, Snapshot([500.0, 1000.0, math.pi], balls, 0))[-1]
    # three presses with nothing held, all about ball 2: Mov = 0 and Mov = 2 tie, 0 wins
    assert learner.mov_votes[0] == learner.mov_votes[2] == 3
    assert (lt.mov, lt.wrt) == (0, 2)
    # D(2) at the presses: 1500, 800, 700; one per bin, the latest wins
    assert lt.distance_mm == pytest.approx(700.0)


def test_counting_explores_proportionally_to_counts():
    learner = CountingLearner(WP, CountingParams(epsilon=0.0, pseudo_count=0.1))
    learner.start(START)
    learner.current = Primitive(CAPTURE, 1)
    for k in range(5):
        learner.reward(float(k), START)
    rng = np.random.default_rng(1)
    picks = [learner.plan(0.0, START, rng) for _ in range(2000)]
    frac = np.mean([g == (Capture(1),) for g in picks])
    # weights: 5 + 0.1 for capture 1, 0.1 for each of the other 50 valid primitives
    assert frac == pytest.approx(5.1 / (5.1 + 0.1 * 50), abs=0.03)


# ---- append --------------------------------------------------------------------------------

def test_append_reads_the_last_primitives():
    after = _feed(AppendLearner(WP))
    assert (after[0].mov, after[0].wrt) == (0, 1)        # faced ball 1, nothing held
    assert after[2].mov == 1                              # captured: Mov = 1
    lt = after[-1]
    assert (lt.mov, lt.wrt) == (1, 2)
    assert lt.distance_mm == pytest.approx(300.0)        # separation at the last press
    assert lt.probability == pytest.approx(4 / 6)        # 4 of 6 presses read Mov = 1


def test_append_exploits_its_reading():
    learner = AppendLearner(WP, AppendParams(exploit=1.0))
    _feed(learner)
    rng = np.random.default_rng(0)
    assert learner.plan(0.0, START, rng) == (Capture(1),)
    (goal,) = learner.plan(0.0, holding(1000.0), rng)
    assert isinstance(goal, Carry) and goal.target_ball == 2
    assert goal.separation == pytest.approx(300.0)


# ---- Q-learning ----------------------------------------------------------------------------

def _symbolic_teaching(learner, rng, n=3000):
    """A scripted room at the level of primitives: ``capture 1`` takes ball 1, ``release``
    puts it down, nothing else changes the snapshot. The teacher presses for the first
    ``capture 1`` and for every ``toward 2 300`` with ball 1 held."""
    s0, s1 = START, holding(901.5)
    cur = s0
    learner.start(s0)
    t = 0.0
    captured = False
    for _ in range(n):
        goals = learner.plan(t, cur, rng)          # a decision on [t, t + 2)
        good = (cur.held == 0 and goals == (Capture(1),) and not captured) or \
            (cur.held == 1 and goals == (Carry(2, 300.0),))
        captured |= cur.held == 0 and goals == (Capture(1),)
        if goals == (Capture(1),):
            cur = s1
        elif goals == (Release(),):
            cur = s0
        if good:                                   # credit window [t + 0.7, t + 1.3]
            learner.reward(t + 1.5, cur)
        t += 2.0


def test_q_learning_learns_the_rewarded_primitives():
    learner = QLearner(WP, QLearningParams(epsilon=0.3, gamma=0.5, alpha=0.3))
    _symbolic_teaching(learner, np.random.default_rng(0))
    tab = learner.table
    assert tab.prims[tab.greedy((0,), 0)[0]] == Primitive(CAPTURE, 1)
    assert tab.prims[tab.greedy((1,), 1)[0]] == Primitive(TOWARD, 2, 300.0)
    # the greedy policy, run in the physical room, performs the task
    world = initial(WP, None, robot=[500.0, 1000.0, math.pi / 2], balls=BALLS)
    learner.table.start(Snapshot(world.robot, world.balls, 0))
    lt = learner.learned()
    assert (lt.mov, lt.wrt) == (1, 2)
    assert lt.distance_mm == pytest.approx(300.0, abs=10.0)


def test_q_update_by_hand():
    p = QLearningParams(alpha=0.5, gamma=0.5, epsilon=0.0)
    learner = QLearner(WP, p)
    rng = np.random.default_rng(0)
    learner.start(START)
    g = learner.plan(0.0, START, rng)       # all ties: some primitive a in state (0,)
    a = learner.table.prims.index(next(q for q in learner.table.prims
                                       if q.goals(0) == g))
    learner.reward(1.0, START)
    learner.plan(2.0, START, rng)           # Q(s, a) = 0 + 0.5 (1 + 0.5 * 0 - 0) = 0.5
    assert learner.table.values[(0,)][a] == pytest.approx(0.5)
    learner.plan(3.0, START, rng)           # greedy repeats a: 0.5 + 0.5 (0 + 0.25 - 0.5)
    assert learner.table.values[(0,)][a] == pytest.approx(0.375)


# ---- TAMER ---------------------------------------------------------------------------------

def test_tamer_spreads_credit_over_the_delay_window():
    learner = TamerLearner(WP, TamerParams(alpha=0.6, epsilon=0.0))
    rng = np.random.default_rng(0)
    learner.start(START)
    learner.plan(0.0, START, rng)           # decision A on [0, 1)
    learner.plan(1.0, START, rng)           # decision B on [1, ...)
    a, b = (d.action for d in learner._open)
    learner.reward(1.3, START)              # window [0.5, 1.1]: 0.5 s of A, 0.1 s of B
    h = learner.table.values[(0,)]
    if a == b:
        assert h[a] == pytest.approx(0.6 * 5 / 6 + 0.6 / 6 * (1 - 0.6 * 5 / 6))
    else:
        assert h[a] == pytest.approx(0.6 * 5 / 6)
        assert h[b] == pytest.approx(0.6 * 1 / 6)


def test_tamer_silence_weight_unlearns_unrewarded_decisions():
    learner = TamerLearner(WP, TamerParams(alpha=0.5, epsilon=0.0, silence_weight=0.5))
    rng = np.random.default_rng(3)
    learner.start(START)
    learner.plan(0.0, START, rng)
    a = learner._open[0].action
    learner.reward(0.5, START)              # window [-0.3, 0.3]: credit 0.5
    assert learner.table.values[(0,)][a] == pytest.approx(0.25)
    learner.plan(1.0, START, rng)           # greedy: a again, on [1, 2)
    assert learner._open[-1].action == a
    learner.plan(2.0, START, rng)
    learner.plan(3.0, START, rng)           # [1, 2) closed without credit: 0.25 (1 - 0.25)
    assert learner.table.values[(0,)][a] == pytest.approx(0.25 * 0.75)


def test_tamer_learns_the_rewarded_primitives():
    learner = TamerLearner(WP, TamerParams(epsilon=0.3, silence_weight=0.2))
    _symbolic_teaching(learner, np.random.default_rng(1))
    tab = learner.table
    assert tab.prims[tab.greedy((0,), 0)[0]] == Primitive(CAPTURE, 1)
    assert tab.prims[tab.greedy((1,), 1)[0]] == Primitive(TOWARD, 2, 300.0)


# ---- reading a policy, executing a task ----------------------------------------------------

def test_task_from_rollout():
    world = initial(WP, None, robot=[500.0, 1000.0, 0.0], balls=BALLS)
    ro = Rollout(world, ((Capture(1),), (Face(3),), (Carry(2, 300.0),), (Release(),)),
                 (True, True, False, True), (1, 1, 1, 0))
    lt = task_from_rollout(ro)
    # captured ball 1 (then let go), last carried toward ball 2
    assert (lt.mov, lt.wrt) == (1, 2)
    assert lt.distance_mm == pytest.approx(1000.0)
    assert lt.probability == pytest.approx(0.75)


def test_execute_learned_performs_the_task():
    world = initial(WP, None, robot=[500.0, 1000.0, math.pi / 2], balls=BALLS)
    end, status = execute_learned(LearnedTask(1, 2, 300.0, 1.0), world, WP)
    assert status == "reached" and end.held == 1
    assert math.dist(end.balls[0], end.balls[1]) == pytest.approx(300.0, abs=6.0)
    end, status = execute_learned(LearnedTask(0, 3, 400.0, 1.0), world, WP)
    assert status == "reached" and math.dist(end.robot[:2], end.balls[2]) == \
        pytest.approx(400.0, abs=6.0)
    assert execute_learned(LearnedTask(1, 2, None, 0.5), world, WP)[1] == "not executable"


def test_signals_to_learn_on_hand_made_sequences():
    assert signals_to_learn([]) == math.inf
    assert signals_to_learn([False, False]) == math.inf
    assert signals_to_learn([True]) == 1
    assert signals_to_learn([False, True, True]) == 2
    assert signals_to_learn([True, False, True, True]) == 3     # stays right from the 3rd
    assert signals_to_learn([True, True, False]) == math.inf    # wrong at the end


# ---- the runner ----------------------------------------------------------------------------

@pytest.mark.parametrize("name", [n for n in ALGORITHMS if ALGORITHMS[n].learner_type])
def test_every_baseline_follows_the_protocol_and_runs_deterministically(name):
    algo = ALGORITHMS[name]
    learner = algo.make(WP)
    assert isinstance(learner, Learner) and learner.name == name
    assert callable(getattr(learner, "policy_goals", None)) == (name in ("qlearning", "tamer"))
    task = Task(1, 2, 300.0)
    layout = initial(WP, np.random.default_rng(5))

    def once():
        teacher = TEACHERS["shaping"](task, np.random.default_rng(2))
        return algo.run(teacher, task, 11, world=layout, max_teaching_s=120.0).to_json()

    a, b = once(), once()
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b
    assert a["algorithm"] == name and a["teaching_time_s"] <= 120.0 + WP.dt + 1e-6
    assert len(a["correct_after"]) == a["signals"]


@pytest.mark.parametrize("model", ["progress", "woodward2009", None])
def test_bayes_runs_the_given_model_with_its_default_selector(model):
    from bayesteach.models import DEFAULT_MODEL

    task = Task(1, 2, 300.0)
    layout = initial(WP, np.random.default_rng(5))
    teacher = TEACHERS["shaping"](task, np.random.default_rng(2))
    res = ALGORITHMS["bayes"].run(teacher, task, 11, world=layout, model=model,
                                  max_teaching_s=20.0)
    name = model or DEFAULT_MODEL
    assert res.algorithm == f"bayes:{name}" and res.model == name and not res.policy
    rec = res.to_json()
    assert rec["model"] == name and len(rec["correct_after"]) == rec["signals"]
    assert rec["success"] == rec["correct"] == (
        rec["signals"] > 0 and rec["pair_correct"] and rec["distance_error_mm"] is not None
        and rec["distance_error_mm"] <= 50.0)


def test_only_bayes_takes_a_model():
    task = Task(1, 2, 300.0)
    teacher = TEACHERS["shaping"](task, np.random.default_rng(2))
    with pytest.raises(ValueError, match="counting takes no model"):
        ALGORITHMS["counting"].run(teacher, task, 11, model="progress", max_teaching_s=5.0)


def test_runner_steps_like_the_teaching_loop_and_records_presses():
    task = Task(1, 2, 300.0)
    teacher = TEACHERS["shaping"](task, np.random.default_rng(0))
    res = run_episode(CountingLearner(WP), teacher, task, 4, max_teaching_s=200.0)
    assert res.press_times == tuple(teacher.presses)
    assert len(res.learned_after) == res.n_signals
    assert res.learned == res.learned_after[-1]
    assert res.teaching_time_s == pytest.approx(teacher.finished_at if teacher.satisfied
                                                else 200.0, abs=0.051)


def test_parameters_are_validated_by_name():
    with pytest.raises(ValueError, match="QLearningParams.gamma"):
        QLearningParams(gamma=1.0)
    with pytest.raises(ValueError, match="QLearningParams.state must be one of"):
        QLearningParams(state="everything")
    with pytest.raises(ValueError, match="CountingParams.epsilon"):
        CountingParams(epsilon=1.5)
    with pytest.raises(ValueError, match="AppendParams.exploit"):
        AppendParams(exploit=float("nan"))
    with pytest.raises(ValueError, match="TamerParams.delay_max_s"):
        TamerParams(delay_min_s=0.5, delay_max_s=0.4)
    with pytest.raises(ValueError, match="TamerParams.alpha"):
        TamerParams(alpha=0.0)
    with pytest.raises(TypeError, match="QLearningParams"):
        QLearner(WP, CountingParams())


def test_unknown_algorithm_lists_the_valid_ones():
    with pytest.raises(KeyError, match="valid: append, bayes, counting, qlearning, tamer"):
        ALGORITHMS["sarsa"]


def test_defaults_are_the_recorded_tuning_choice():
    import json

    from bayesteach.baselines.tuning import FIXED, GRIDS, TUNING_RECORD

    record = json.loads(TUNING_RECORD.read_text())
    assert record["seed"] != 2026          # not the evaluation seed
    for name, res in record["algorithms"].items():
        defaults = ALGORITHMS[name].params_type()
        assert res["grid"] == GRIDS[name] and res["fixed"] == FIXED[name]
        for key, value in {**res["chosen"], **res["fixed"]}.items():
            assert getattr(defaults, key) == value, (name, key)
