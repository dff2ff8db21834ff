"""The teaching loop: action selection, a simulated session end to end, replay, store."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bayesteach.cli import main
from bayesteach.inference import CollapsedEngine
from bayesteach.models import Woodward2009
from bayesteach.models.woodward2009 import ATTENTION, DISTANCE, FINAL, Prediction, ramp
from bayesteach.replay import infer_session
from bayesteach.session import read_session
from bayesteach.snapshot import Snapshot
from bayesteach.store import Store
from bayesteach.teaching import TEACHERS, StoreSink, Task, goals_for, simulate
from bayesteach.world.controller import Approach, Face, Hold

BALLS = [[700.0, 2000.0], [2300.0, 1000.0], [1550.0, 2550.0]]
START = Snapshot([1300.0, 1400.0, 0.0], BALLS, 0)


def _pred(type_, held, rel, d_rel=400.0, mov=1, wrt=2):
    dist = np.full(4, 1000.0)
    dist[0] = 0.0
    dist[rel] = d_rel
    return Prediction(mov=mov, wrt=wrt, type=type_, held=held, rel=rel, dist=dist,
                      theta=np.zeros(4))


def test_goals_follow_the_sampled_signal():
    # not holding Mov = 1: attention faces Mov, distance approaches it
    assert goals_for(_pred(ATTENTION, 0, 1), START) == (Face(1),)
    assert goals_for(_pred(DISTANCE, 0, 1, 420.0), START) == (Approach(1, 420.0),)
    # H_{i+1} = Mov: capture first, then act on WRT (rel = WRT)
    assert goals_for(_pred(ATTENTION, 1, 2), START) == (Hold(1), Face(2))
    # final: hold Mov at the sampled D(WRT) from WRT
    assert goals_for(_pred(FINAL, 1, 2, 350.0), START) == (Hold(1), Approach(2, 350.0))
    held = Snapshot([600.0, 2000.0, 0.0], [[698.5, 2000.0], BALLS[1], BALLS[2]], 1)
    assert goals_for(_pred(FINAL, 1, 2, 350.0), held) == (Approach(2, 350.0),)


def test_sample_next_follows_the_motion_and_measurement_models():
    model = Woodward2009()
    eng = CollapsedEngine(model, START)
    rng = np.random.default_rng(0)
    s = int(np.flatnonzero((model.static_values == [1, 2]).all(axis=1))[0])
    preds = [model.sample_next(s, 0, eng.context, rng) for _ in range(4000)]
    # p(T = final) = f(D(1) + dist(1, 2)) from the start state
    d = math.dist(START.robot[:2], BALLS[0]) + math.dist(BALLS[0], BALLS[1])
    p_final = float(ramp(d, 0.001, 0.6, 2000.0))
    freq = np.mean([p.type == FINAL for p in preds])
    assert freq == pytest.approx(p_final, abs=4 * math.sqrt(p_final / 4000) + 1e-3)
    # H = Mov with probability f(D(Mov)) unless final; far from ball 1, almost never
    non_final = [p for p in preds if p.type != FINAL]
    assert np.mean([p.held == 1 for p in non_final]) < 0.01
    # distance: D(rel) ~ N(max(D - 30, 0), 30) truncated at 0
    dd = np.array([p.dist[1] for p in non_final if p.type == DISTANCE])
    d1 = math.dist(START.robot[:2], BALLS[0])
    assert dd.mean() == pytest.approx(d1 - 30.0, abs=3.0)
    assert dd.std() == pytest.approx(30.0, rel=0.1)
    # after a first final at signal 1 every next signal is final
    eng.update(Snapshot([760.0, 2000.0, math.pi], [[661.5, 2000.0], BALLS[1], BALLS[2]], 1))
    assert all(model.sample_next(s, 1, eng.context, rng).type == FINAL for _ in range(50))


@pytest.fixture(scope="module")
def shaped_run():
    task = Task(1, 2, 305.0)
    teacher = TEACHERS["shaping"](task, np.random.default_rng(5))
    return task, simulate(task, teacher, seed=5)


def test_simulated_session_is_a_valid_file_that_replays_exactly(shaped_run, tmp_path):
    from bayesteach.session import write_session

    _, result = shaped_run
    path = tmp_path / "s.jsonl"
    write_session(result.session, path)
    again = infer_session(read_session(path))
    assert len(again.signals) == result.n_signals >= 1
    for a, b in zip(result.reports, again.signals, strict=True):
        assert a.accepted == b.accepted and a.t == b.t
        if a.accepted:
            assert a.marginals == b.marginals and a.type == b.type  # bit for bit
    assert again.learned == result.learned


def test_session_records_trajectory_and_presses(shaped_run):
    _, result = shaped_run
    ses = result.session
    assert ses.ended and ses.header.meta["teacher"] == "shaping"
    assert len(ses.states) > result.teaching_time_s * 4  # 5 Hz trajectory
    times = [e.t for e in ses.events]
    assert times == sorted(times)
    assert [e.t for e in ses.signals()] == [r.t for r in result.reports]


def test_execution_reaches_the_learned_separation(shaped_run):
    _, result = shaped_run
    ex = result.execution
    lt = result.learned
    if lt.distance_mm is None:
        assert ex.status == "not executable"
        return
    assert ex.status == "reached"
    assert abs(ex.separation_mm - lt.distance_mm) < 25.0
    assert ex.session.events[0].t == 0.0 and len(ex.session.states) > 2


def test_store_sink_commits_every_event(tmp_path):
    task = Task(2, 1, 500.0)
    teacher = TEACHERS["final-only"](task, np.random.default_rng(1))
    with Store(tmp_path / "db.sqlite") as store:
        sink = StoreSink(store)
        from bayesteach.teaching import LoopParams

        result = simulate(task, teacher, seed=1, sink=sink,
                          params=LoopParams(max_teaching_s=20.0))
        stored = store.get(sink.session_id)
        assert len(stored.events) == len(result.session.events)
        assert stored.ended
        (info,) = store.list()
        assert info.meta["task"] == {"mov": 2, "wrt": 1, "distance_mm": 500.0}


def test_simulate_cli_json_and_file(tmp_path, capsys):
    out = tmp_path / "run.jsonl"
    code = main(["simulate", "--mov", "1", "--wrt", "2", "--distance", "305", "--teacher",
                 "shaping", "--seed", "3", "--out", str(out), "--json",
                 "--db", str(tmp_path / "db.sqlite")])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"truth", "learned", "signals", "teaching_time_s", "execution"}
    assert doc["truth"] == {"mov": 1, "wrt": 2, "distance_mm": 305.0}
    assert set(doc["learned"]) == {"mov", "wrt", "distance_mm", "probability"}
    assert {"separation_mm", "error_mm"} <= set(doc["execution"])
    # infer on the written file reproduces the in-loop posterior
    code = main(["infer", str(out), "--json"])
    inferred = json.loads(capsys.readouterr().out)
    assert inferred["learned"]["mov"] == doc["learned"]["mov"]
    assert inferred["learned"]["probability"] == doc["learned"]["probability"]
    assert len(inferred["signals"]) == doc["signals"]
    code = main(["sessions", "list", "--db", str(tmp_path / "db.sqlite")])
    assert code == 0 and "shaping" in capsys.readouterr().out


def test_simulate_cli_rejects_bad_task(tmp_path, capsys):
    code = main(["simulate", "--mov", "5", "--wrt", "2", "--distance", "305", "--out",
                 str(tmp_path / "x.jsonl"), "--no-store"])
    assert code == 2
    assert "--mov" in capsys.readouterr().err


@pytest.mark.parametrize("model, keeps", [("progress", False), ("woodward2009", True)])
def test_the_loop_keeps_type_histories_only_for_a_selector_that_samples_them(model, keeps):
    """``info`` never samples past types: collapsed keeps none (no per-press growth, no
    1,024-press cap with progress); the paper's ``sample`` selector does."""
    from bayesteach.inference import TypeHistoryNotKept
    from bayesteach.teaching.loop import TeachingLoop
    from bayesteach.world.physics import WorldParams, initial

    wp = WorldParams()
    loop = TeachingLoop(initial(wp, np.random.default_rng(1)), wp, np.random.default_rng(2),
                        model=model)
    assert loop.engine.keep_type_history is keeps
    loop.press()
    post = loop.engine.posterior()
    if keeps:
        post.sample(np.random.default_rng(0), 3)
    else:
        with pytest.raises(TypeHistoryNotKept):
            post.sample(np.random.default_rng(0), 3)


@pytest.mark.parametrize("stall_s", [None, 3.0])
def test_a_goal_that_leaves_the_robot_where_it_is_is_given_up_after_stall_s(monkeypatch, stall_s):
    """A blocked goal (the controller says "running" but the robot does not move) is given
    up after ``stall_s`` without motion, or only after the paper's ``goal_timeout_s``
    without it; motion (beyond a camera's noise) starts the count again."""
    import bayesteach.teaching.loop as loop_mod
    from bayesteach.teaching.loop import GoalFollower, LoopParams
    from bayesteach.world.controller import GoalStatus
    from bayesteach.world.physics import STOP, WorldParams

    monkeypatch.setattr(loop_mod, "plan", lambda seen, goal, wp, tuning: (GoalStatus.RUNNING,
                                                                          STOP))
    balls = np.array([[800.0, 800.0], [1500.0, 1800.0], [2300.0, 1100.0]])
    follow = GoalFollower(WorldParams(), LoopParams(goal_timeout_s=30.0))
    follow.start((Approach(1, 400.0),), 0.0, stall_s=stall_s)

    def first_replan(poses):
        for t, pose in poses:
            if follow.decide(Snapshot(np.asarray(pose), balls, 0), t)[1]:
                return t
        return None

    still = [(0.2 * i, [1500.0, 1000.0, 0.0]) for i in range(200)]
    assert first_replan(still) == (pytest.approx(3.2) if stall_s else pytest.approx(30.2))
    # 3 mm of jitter is not motion; 20 mm every 2 s is
    follow.start((Approach(1, 400.0),), 0.0, stall_s=stall_s)
    jitter = [(0.2 * i, [1500.0 + 3.0 * (-1) ** i, 1000.0, 0.0]) for i in range(200)]
    assert first_replan(jitter) == (pytest.approx(3.2) if stall_s else pytest.approx(30.2))
    follow.start((Approach(1, 400.0),), 0.0, stall_s=stall_s)
    moving = [(0.2 * i, [1500.0 + 20.0 * (i // 10), 1000.0, 0.0]) for i in range(200)]
    assert first_replan(moving) == pytest.approx(30.2)


def test_the_follower_says_when_it_holds_still_after_its_goals(monkeypatch):
    """``holding``: the goals are done and the robot waits ``wait_s`` for a press before it
    re-plans (what the page tells a person who sees it stop); not while a goal runs, and
    not for a plan without goals."""
    import bayesteach.teaching.loop as loop_mod
    from bayesteach.teaching.loop import GoalFollower, LoopParams
    from bayesteach.world.controller import GoalStatus
    from bayesteach.world.physics import STOP, WorldParams

    status = {"now": GoalStatus.RUNNING}
    monkeypatch.setattr(loop_mod, "plan", lambda seen, goal, wp, tuning: (status["now"], STOP))
    seen = Snapshot(np.array([1500.0, 1000.0, 0.0]),
                    np.array([[800.0, 800.0], [1500.0, 1800.0], [2300.0, 1100.0]]), 0)
    follow = GoalFollower(WorldParams(), LoopParams())
    assert not follow.holding
    follow.start((Approach(1, 400.0), Approach(2, 300.0)), 0.0, wait_s=1.5)
    assert follow.decide(seen, 0.2) == (STOP, False) and not follow.holding
    status["now"] = GoalStatus.REACHED
    follow.decide(seen, 0.4)
    assert not follow.holding                          # the second goal is next
    follow.decide(seen, 0.6)
    assert follow.holding                              # both done: holding for a press
    assert follow.decide(seen, 1.6)[1] is False and follow.holding
    assert follow.decide(seen, 2.2)[1] is True         # 1.5 s on: re-plan
    follow.start((), 3.0)
    assert not follow.holding


def test_the_info_selector_gives_up_a_stalled_goal_and_the_paper_selector_does_not():
    from bayesteach.teaching.actions import InfoSelector, Plan

    assert Plan(goals=(), label="x").stall_s is None
    assert InfoSelector().stall_s == 3.0
    with pytest.raises(ValueError, match="stall_s"):
        InfoSelector(stall_s=0.0)


def test_a_double_tap_does_not_prompt_a_second_decision():
    """A press within the model's double-tap window is one press (docs/progress-model.md,
    section 4): the robot goes on with the plan the first press prompted."""
    from bayesteach.teaching.loop import TeachingLoop
    from bayesteach.world.physics import WorldParams, initial

    wp = WorldParams()
    loop = TeachingLoop(initial(wp, np.random.default_rng(1)), wp, np.random.default_rng(2),
                        model="progress")
    for _ in range(40):
        loop.step()
    loop.press()
    first = loop.plan
    for _ in range(4):          # 0.2 s later: a double tap
        loop.step()
    loop.press()
    assert loop.engine.posterior().type_marginal()["repeat"] == pytest.approx(1.0)
    assert loop.plan is first
    for _ in range(40):
        loop.step()
    loop.press()                # a press of its own: a new decision
    assert loop.engine.posterior().type_marginal()["repeat"] == 0.0
    assert loop.plan is not first
