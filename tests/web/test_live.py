"""LiveSession: the server side of one tab, without a network."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesteach.models import MODELS, LearnedTask
from bayesteach.session import EndEvent, SignalEvent, session_lines
from bayesteach.store import Store
from bayesteach.teaching import TEACHERS, Task, simulate
from bayesteach.web.live import (
    PAPER_BALLS,
    PAPER_ROBOT,
    EventWriter,
    LiveSession,
    describe_learned,
)
from bayesteach.web.protocol import ProtocolError, parse_client_message

REWARD = parse_client_message('{"type": "reward"}')


def msg(text: str):
    return parse_client_message(text)


def run(s: LiveSession, wall_s: float) -> list:
    """Advance ``s`` by ``wall_s`` seconds of wall time, as the server's clock does."""
    out = []
    for _ in range(round(wall_s / 0.04)):
        out += s.advance(0.04)
    return out


@pytest.fixture
def store(tmp_path):
    st = Store(tmp_path / "sessions.db")
    yield st
    st.close()


@pytest.fixture
def writer(store):
    w = EventWriter(store)
    yield w
    w.close()


# ---- words -----------------------------------------------------------------------------------
@pytest.mark.parametrize("lt, text", [
    (LearnedTask(1, 2, 305.0, 0.93), "move ball 1 to 31 cm from ball 2, 93 % sure"),
    (LearnedTask(0, 2, 305.0, 0.5), "move the robot itself to 31 cm from ball 2, 50 % sure"),
    (LearnedTask(3, 1, None, 0.404),
     "move ball 3 relative to ball 1 (no distance yet), 40 % sure"),
])
def test_learned_task_in_words(lt, text):
    assert describe_learned(lt) == text


# ---- time and speed --------------------------------------------------------------------------
def test_advance_runs_simulated_time_at_the_speed():
    s = LiveSession(None, seed=1, speed=2.0)
    assert s.loop.t == 0.0
    s.advance(1.0)  # 2 simulated seconds: 40 steps of 0.05 s
    assert s.loop.t == pytest.approx(2.0)
    for _ in range(10):  # leftovers carry over: 10 x 0.0125 s x 2 = 0.25 s = 5 steps
        s.advance(0.0125)
    assert s.loop.t == pytest.approx(2.25)
    s.handle(msg('{"type": "pause", "paused": true}'))
    s.advance(5.0)
    assert s.loop.t == pytest.approx(2.25)
    s.handle(msg('{"type": "pause", "paused": false}'))
    s.handle(msg('{"type": "speed", "value": 0.5}'))
    s.advance(1.0)
    assert s.loop.t == pytest.approx(2.75)


def test_a_stall_does_not_make_the_world_race():
    s = LiveSession(None, seed=1, speed=50.0)
    s.advance(60.0)  # a minute of wall time lost: at most MAX_STEP_S is simulated
    assert s.loop.t == pytest.approx(2.0)


def test_frames_describe_the_world():
    s = LiveSession(None, seed=4)
    run(s, 3.0)
    f = s.frame()
    assert f["type"] == "frame" and f["t"] == pytest.approx(3.0)
    assert f["robot"] == pytest.approx(list(s.loop.world.robot), abs=0.05)
    assert len(f["balls"]) == 3 and f["held"] == s.loop.world.held
    assert f["signals"] == 0 and f["paused"] is False


# ---- rewards ---------------------------------------------------------------------------------
@pytest.mark.parametrize("model", sorted(MODELS))
def test_reward_updates_the_posterior(model):
    s = LiveSession(None, seed=2, model=model)
    panels = {p["name"]: p for p in s.hello()["belief"]["panels"]}
    prior = {"mov": {str(v): p for v, p in zip(panels["mov"]["values"], panels["mov"]["probs"],
                                                strict=True)}}
    # both models: uniform over the (mov, wrt) pairs, so P(mov = 0) = 3/9
    assert prior["mov"] == pytest.approx({"0": 1 / 3, "1": 2 / 9, "2": 2 / 9, "3": 2 / 9})
    assert panels["mov"]["max_entropy_bits"] == 2.0
    assert panels["wrt"]["max_entropy_bits"] == pytest.approx(math.log2(3))
    run(s, 4.0)
    (sig,) = s.handle(REWARD)
    rep = sig["report"]
    assert sig["type"] == "signal" and sig["by"] == "you" and rep["signal"] == 1
    assert rep["accepted"] and rep["t"] == pytest.approx(4.0)
    assert sum(rep["mov"].values()) == pytest.approx(1.0)
    assert rep["mov"] != pytest.approx(prior["mov"])
    assert sig["robot"] == pytest.approx(list(s.loop.world.robot), abs=0.05)
    assert sig["learned"]["text"].startswith("move ")
    assert s.frame()["signals"] == 1


def test_hello_has_what_the_page_needs():
    h = LiveSession(None, seed=3, speed=4.0, number=9).hello()
    assert h["session"] == 9 and h["seed"] == 3 and h["mode"] == "teach"
    assert h["room"] == [3000.0, 3000.0] and h["params"]["n_balls"] == 3
    assert h["speed"] == 4.0 and "shaping" in h["teachers"]
    assert h["paper_task"] == {"mov": 1, "wrt": 2, "distance_mm": 305.0}


def test_rooms_are_reproducible_from_their_seed():
    a, b = LiveSession(None, seed=11), LiveSession(None, seed=99)
    ha = a.handle(msg('{"type": "new_room", "seed": 7}'))[0]
    hb = b.handle(msg('{"type": "new_room", "seed": 7}'))[0]
    assert ha["balls"] == hb["balls"] and ha["robot"] == hb["robot"] and ha["seed"] == 7
    paper = a.handle(msg('{"type": "new_room", "layout": "paper"}'))[0]
    assert paper["robot"] == list(PAPER_ROBOT)
    assert paper["balls"] == [list(p) for p in PAPER_BALLS]
    assert LiveSession(None, seed=1).hello()["balls"] == LiveSession(None, seed=1).hello()[
        "balls"]


# ---- arranging the room ----------------------------------------------------------------------
def test_move_ball_before_the_first_reward_restarts_with_the_new_layout():
    s = LiveSession(None, seed=5)
    run(s, 5.0)
    robot0 = list(s.hello()["robot"])
    (h,) = s.handle(msg('{"type": "move_ball", "ball": 2, "x": 500, "y": 2600}'))
    assert h["type"] == "hello" and h["balls"][1] == [500.0, 2600.0]
    assert h["robot"] == robot0 and s.loop.t == 0.0 and h["layout"] == "arranged"
    assert s.loop.header.meta["layout"] == "arranged"


@pytest.mark.parametrize("x, y, words", [
    (10.0, 1500.0, "not inside the room"),
    (None, None, "overlaps the robot"),
])
def test_impossible_layouts_are_refused_and_change_nothing(x, y, words):
    s = LiveSession(None, seed=5)
    if x is None:
        x, y = (float(v) for v in s.loop.world.robot[:2])
    loop = s.loop
    with pytest.raises(ProtocolError, match=words) as info:
        s.handle(msg(f'{{"type": "move_ball", "ball": 1, "x": {x}, "y": {y}}}'))
    assert info.value.field == "ball" and s.loop is loop


def test_two_balls_cannot_overlap():
    s = LiveSession(None, seed=5)
    b2 = s.hello()["balls"][1]
    with pytest.raises(ProtocolError, match="balls 1 and 2 overlap"):
        s.handle(msg(f'{{"type": "move_ball", "ball": 1, "x": {b2[0] + 10}, "y": {b2[1]}}}'))


def test_unknown_ball_and_moves_after_the_first_reward_are_refused():
    s = LiveSession(None, seed=5)
    with pytest.raises(ProtocolError, match="no ball 4") as info:
        s.handle(msg('{"type": "move_ball", "ball": 4, "x": 500, "y": 500}'))
    assert info.value.field == "ball"
    s.advance(1.0)
    s.handle(REWARD)
    with pytest.raises(ProtocolError, match="before the first reward"):
        s.handle(msg('{"type": "move_ball", "ball": 1, "x": 500, "y": 500}'))
    assert len(s.loop.reports) == 1


# ---- watching a simulated teacher ------------------------------------------------------------
def test_watching_the_shaping_teacher_reproduces_simulate():
    """Real-time stepping in uneven chunks, with pauses and speed changes, changes nothing."""
    seed, task = 7, Task(1, 2, 305.0)
    s = LiveSession(None, seed=seed, speed=20.0)
    (h,) = s.handle(msg('{"type": "watch", "teacher": "shaping", "task": '
                        '{"mov": 1, "wrt": 2, "distance_mm": 305}}'))
    assert h["mode"] == "watch" and h["task"] == {"mov": 1, "wrt": 2, "distance_mm": 305.0}
    with pytest.raises(ProtocolError, match="simulated teacher is teaching"):
        s.handle(REWARD)
    signals = []
    rng = np.random.default_rng(0)
    while len(signals) < 3 and s.loop.t < 300:
        signals += s.advance(float(rng.uniform(0.001, 0.2)))
        if rng.random() < 0.05:
            s.handle(msg('{"type": "pause", "paused": true}'))
            s.advance(1.0)
            s.handle(msg('{"type": "pause", "paused": false}'))
    assert len(signals) >= 3
    result = simulate(task, TEACHERS["shaping"](task, np.random.default_rng([seed, 1])), seed,
                      model=s.model_name)
    for sig, rep in zip(signals[:3], result.reports, strict=False):
        assert sig["by"] == "teacher" and sig["reason"]
        assert sig["report"]["t"] == pytest.approx(rep.t, abs=1e-9)
        for name in ("mov", "wrt"):
            assert sig["report"][name] == pytest.approx(
                {str(k): v for k, v in rep.marginals[name].items()}, abs=1e-12)


def test_watch_validates_teacher_and_task():
    s = LiveSession(None, seed=1)
    with pytest.raises(ProtocolError, match="unknown teacher 'lazy'") as info:
        s.handle(msg('{"type": "watch", "teacher": "lazy"}'))
    assert info.value.field == "teacher"
    with pytest.raises(ProtocolError, match="wrt must differ") as info:
        s.handle(msg('{"type": "watch", "task": {"mov": 2, "wrt": 2, "distance_mm": 300}}'))
    assert info.value.field == "task"
    with pytest.raises(ProtocolError, match="does not fit") as info:
        s.handle(msg('{"type": "watch", "task": {"mov": 5, "wrt": 2, "distance_mm": 300}}'))
    assert s.mode == "teach"


def test_the_teacher_finishes_by_itself():
    s = LiveSession(None, seed=10, speed=50.0)
    s.handle(msg('{"type": "watch", "teacher": "final-only", "task": '
                 '{"mov": 0, "wrt": 1, "distance_mm": 900}}'))
    while not s.teacher_done:  # satisfied, or out of patience after 900 s
        s.advance(1.0)
    assert s.teacher.satisfied and s.loop.t <= 901.0
    learned, execution = s.finish()
    assert learned["type"] == "learned" and execution["type"] == "execution"


# ---- the end ---------------------------------------------------------------------------------
def test_finish_executes_the_learned_task_from_the_start_layout():
    s = LiveSession(None, seed=1, speed=4.0)
    for _ in range(4):
        s.advance(0.6)
        s.handle(REWARD)
    for _ in range(3):
        s.advance(0.1)
        s.handle(REWARD)
    learned, execution = s.finish()
    assert learned["signals"] == 7 and learned["session_id"] is None
    lt = s.loop.learned()
    # the panels come with the answer, read from the same posterior: the curve marks the
    # number the answer says, not the last frame's
    assert learned["belief"]["learned"] == learned["learned"]
    assert learned["learned"]["text"] == describe_learned(lt, s.loop.model)
    assert learned["learned"]["describe"] == s.loop.model.describe(lt)
    assert lt.distance_mm is not None and execution["status"] == "reached"
    states = execution["states"]
    assert states[0]["t"] == 0.0 and states[0]["balls"] == s.hello()["balls"]
    assert states[0]["robot"] == s.hello()["robot"]
    assert execution["separation_mm"] == pytest.approx(lt.distance_mm, abs=30)
    assert states[-1]["robot"] != states[0]["robot"]
    with pytest.raises(ProtocolError, match="teaching is over"):
        s.handle(REWARD)
    with pytest.raises(ProtocolError, match="already over"):
        s.finish()
    assert s.frame()["t"] == pytest.approx(s.loop.t)
    (h,) = s.handle(msg('{"type": "new_room", "layout": "same"}'))
    assert h["balls"] == states[0]["balls"] and not s.finished


# ---- storage ---------------------------------------------------------------------------------
def test_nothing_is_stored_before_the_first_reward(store, writer):
    s = LiveSession(writer, seed=3)
    s.advance(2.0)
    s.handle(msg('{"type": "move_ball", "ball": 1, "x": 400, "y": 400}'))
    s.advance(2.0)
    s.close()
    assert writer.flush()
    assert store.list() == []


def test_a_closed_tab_leaves_its_session_stored_and_ended(store, writer):
    s = LiveSession(writer, seed=3)
    s.advance(2.0)
    s.handle(REWARD)
    assert writer.flush()
    (info,) = store.list()  # committed at the reward, before the tab closes
    assert info.n_signals == 1 and not info.ended and info.source == "web"
    assert info.meta["teacher"] == "person" and info.meta["seed"] == 3
    s.advance(1.0)
    s.handle(REWARD)
    s.close()
    assert writer.flush()
    (info,) = store.list()
    assert info.ended and info.n_signals == 2
    stored = store.get(info.id)
    assert isinstance(stored.events[-1], EndEvent)
    assert session_lines(stored) == session_lines(s.loop.session())
    assert [e.t for e in stored.events if isinstance(e, SignalEvent)] == [
        r.t for r in s.loop.reports]


def test_a_new_room_ends_the_session_taught_so_far(store, writer):
    s = LiveSession(writer, seed=3)
    s.advance(1.0)
    s.handle(REWARD)
    s.handle(msg('{"type": "new_room"}'))
    s.advance(1.0)
    s.handle(REWARD)
    learned, _ = s.finish()
    ids = [i.id for i in store.list()]
    assert len(ids) == 2 and learned["session_id"] == ids[1]
    assert all(i.ended for i in store.list())


def test_a_reward_past_the_engines_memory_cap_is_a_protocol_error(monkeypatch):
    from bayesteach.inference import MemoryCapExceeded

    s = LiveSession(None, seed=1)
    run(s, 1.0)

    def full(kind="reward"):
        raise MemoryCapExceeded("collapsed", 3 * 2**31, 2**31, "signal 1025 of this session")

    monkeypatch.setattr(s.loop, "press", full)
    with pytest.raises(ProtocolError, match="holds no more rewards"):
        s.handle(REWARD)
    assert not s.finished   # the tab goes on: Done teaching still works
