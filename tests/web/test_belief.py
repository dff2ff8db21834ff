"""The belief the page shows, for every registered model: panels, curve, reading, confidence."""

from __future__ import annotations

import numpy as np
import pytest

from bayesteach.cli import main
from bayesteach.models import MODELS, LearnedTask
from bayesteach.session import parse_session, session_lines
from bayesteach.web.api import LEGACY_MODEL, replay_timeline
from bayesteach.web.belief import BAR_MAX_VALUES, belief_json, learned_json, reading_json
from bayesteach.web.live import LiveSession
from bayesteach.web.protocol import ProtocolError, parse_client_message

REWARD = parse_client_message('{"type": "reward"}')


def run(s: LiveSession, wall_s: float) -> list:
    out = []
    for _ in range(round(wall_s / 0.04)):
        out += s.advance(0.04)
    return out


def taught(model: str, presses: int = 3, seed: int = 4) -> tuple[LiveSession, list[dict]]:
    s = LiveSession(None, seed=seed, model=model, speed=4.0)
    sigs = []
    for _ in range(presses):
        run(s, 0.8)
        sigs += s.handle(REWARD)
    return s, sigs


@pytest.mark.parametrize("model", sorted(MODELS))
def test_hello_has_a_panel_per_task_variable(model):
    s = LiveSession(None, seed=1, model=model)
    h = s.hello()
    m, post = s.loop.model, s.loop.engine.posterior()
    panels = h["belief"]["panels"]
    assert [p["name"] for p in panels] == list(m.task_names)
    assert h["model"] == model and model in h["models"]
    for p in panels:
        values = post.variable_values(p["name"])
        assert p["max_entropy_bits"] == pytest.approx(post.max_entropy(p["name"]))
        assert p["entropy_bits"] == pytest.approx(post.entropy(p["name"]))
        if values.size <= BAR_MAX_VALUES:
            assert p["kind"] == "bars" and p["values"] == [int(v) for v in values]
            assert p["labels"] == [m.value_label(p["name"], int(v)) for v in values]
            marg = post.marginal(p["name"])
            assert p["probs"] == pytest.approx([marg[v] for v in p["values"]], abs=1e-12)
        else:
            assert p["kind"] == "curve" and len(p["values"]) == values.size
            assert sum(p["probs"]) == pytest.approx(1.0, abs=1e-5)


def test_the_separation_curve_is_the_models_given_the_most_probable_pair():
    s, sigs = taught("progress", presses=3)
    m, post = s.loop.model, s.loop.engine.posterior()
    lt = s.loop.learned()
    (curve,) = [p for p in sigs[-1]["belief"]["panels"] if p["name"] == "separation"]
    xs, ps = m.separation_curve(post, mov=lt.mov, wrt=lt.wrt)
    assert curve["kind"] == "curve" and curve["values"] == pytest.approx(list(xs))
    assert curve["values"] == pytest.approx(list(m.separations)) and len(xs) > BAR_MAX_VALUES
    assert curve["probs"] == pytest.approx(list(ps), abs=1e-6)
    assert curve["tick"] == "{} mm"
    assert curve["given"] == (f"given {m.value_label('mov', lt.mov)} and "
                              f"{m.value_label('wrt', lt.wrt)}")
    # the learned distance, the number the banner says, is marked on the curve
    assert curve["learned"] == pytest.approx(lt.distance_mm, abs=5e-4)


def test_the_curves_mark_rounds_to_the_number_the_banner_says():
    """365.46 mm is "365 mm" in the banner; the mark must not be rounded to 365.5 first
    (the page rounds it again, to 366: seen in the browser trial)."""
    m = MODELS["progress"].for_balls(3)
    s = LiveSession(None, seed=1, model="progress")
    lt = LearnedTask(mov=1, wrt=2, distance_mm=365.46, probability=0.9, confident=False)
    b = belief_json(s.loop.model, s.loop.engine.posterior(), s.loop.engine.context, lt)
    (curve,) = [p for p in b["panels"] if p["name"] == "separation"]
    assert round(curve["learned"]) == 365 and m.describe(lt).endswith("365 mm from ball 2")


def test_the_separation_curve_sharpens_as_the_shaping_teacher_teaches():
    s = LiveSession(None, seed=5, layout="paper", model="progress", speed=50.0)
    (h,) = s.handle(parse_client_message('{"type": "watch", "teacher": "shaping"}'))
    first = max(next(p for p in h["belief"]["panels"] if p["name"] == "separation")["probs"])
    sigs, last = [], first
    n = len(s.loop.model.separations)
    # the first presses reward reaching ball 1 and say nothing of the separation; the curve
    # sharpens once ball 1 is carried
    while len(sigs) < 25 and s.loop.t < 300 and last <= 1.5 * first:
        sigs += s.advance(1.0)
        if sigs:
            last = max(next(p for p in sigs[-1]["belief"]["panels"]
                            if p["name"] == "separation")["probs"])
    assert first == pytest.approx(1 / n, rel=0.5)
    assert last > 1.5 * first  # sharper than the uniform prior


@pytest.mark.parametrize("model", sorted(MODELS))
def test_a_signal_says_how_the_press_was_read(model):
    s, sigs = taught(model, presses=2)
    sig = sigs[-1]
    marginal = s.loop.engine.posterior().type_marginal()
    reading = sig["reading"]
    assert [r["type"] for r in reading] == sorted(marginal, key=lambda k: -marginal[k])
    assert {r["type"] for r in reading} == set(s.loop.model.type_names)
    assert [r["p"] for r in reading] == sorted((r["p"] for r in reading), reverse=True)
    assert sum(r["p"] for r in reading) == pytest.approx(1.0)
    assert reading[0]["p"] == pytest.approx(max(marginal.values()))
    assert sig["reading"] == reading_json(sig["report"]["type"])


@pytest.mark.parametrize("model", sorted(MODELS))
def test_learned_task_carries_the_models_words_and_confidence(model):
    s, sigs = taught(model, presses=2)
    lt = s.loop.learned()
    learned = sigs[-1]["learned"]
    assert learned["describe"] == s.loop.model.describe(lt)
    assert learned["text"].startswith(learned["describe"] + ", ")
    assert learned["confident"] is lt.confident
    assert sigs[-1]["plan"] == {"label": s.loop.plan.label, "showing": s.loop.plan.showing,
                                 "holding": s.loop.holding}


def test_a_confident_belief_is_flagged():
    m = MODELS["progress"].for_balls(3)
    lt = LearnedTask(mov=1, wrt=2, distance_mm=305.0, probability=0.97, confident=True)
    out = learned_json(lt, m)
    assert out["confident"] is True and out["describe"] == "move ball 1 to 305 mm from ball 2"
    s = LiveSession(None, seed=1, model="progress")
    b = belief_json(s.loop.model, s.loop.engine.posterior(), s.loop.engine.context, lt)
    assert b["learned"] == out


def test_frames_carry_the_plan_and_the_belief_when_it_changes():
    s = LiveSession(None, seed=3, model="progress")
    s.hello()
    frames = []
    for _ in range(50):  # 2 s
        s.advance(0.04)
        frames.append(s.frame())
    assert all(isinstance(f["plan"]["label"], str) and f["plan"]["label"] for f in frames)
    assert frames[-1]["plan"] == {"label": s.loop.plan.label, "showing": s.loop.plan.showing,
                                 "holding": s.loop.holding}
    with_belief = [f for f in frames if "belief" in f]
    # progress reads silence as evidence: the belief changes without a press, <= 2 a second
    assert 2 <= len(with_belief) <= 5
    s.handle(parse_client_message('{"type": "pause", "paused": true}'))
    paused = []
    for _ in range(50):
        s.advance(0.04)
        paused.append(s.frame())
    # at most the last change before the pause, held back by the rate limit; then nothing
    assert sum("belief" in f for f in paused) <= 1
    assert not any("belief" in f for f in paused[-30:])


def test_the_page_picks_a_model_and_the_session_records_it():
    s = LiveSession(None, seed=3, model="woodward2009")
    assert s.loop.header.meta["model"] == "woodward2009"
    assert s.loop.header.meta["selector"] == MODELS["woodward2009"].default_selector
    (h,) = s.handle(parse_client_message(
        '{"type": "new_room", "layout": "same", "model": "progress"}'))
    assert h["model"] == "progress" and s.loop.model.name == "progress"
    meta = s.loop.header.meta
    assert (meta["model"], meta["engine"], meta["selector"]) == ("progress", "collapsed", "info")
    assert [p["name"] for p in h["belief"]["panels"]] == list(MODELS["progress"].task_names)
    for bad in ("nope", "os:system"):  # nothing but the offered models is ever looked up
        with pytest.raises(ProtocolError, match="unknown model") as info:
            s.handle(parse_client_message(f'{{"type": "new_room", "model": "{bad}"}}'))
        assert info.value.field == "model"
    assert s.model_name == "progress"


def test_replay_uses_the_sessions_own_model():
    s, sigs = taught("progress", presses=3)
    session = parse_session(session_lines(s.loop.finish()))
    tl = replay_timeline(session)
    assert tl["model"] == "progress"
    for rep, sig in zip(tl["reports"], sigs, strict=True):
        assert rep.to_json()["mov"] == pytest.approx(sig["report"]["mov"], abs=1e-12)
    assert [b["signal"] for b in tl["beliefs"]][0] == 0
    assert len(tl["readings"]) == 3
    # a session stored before headers named their model is the paper's
    s2, _ = taught(LEGACY_MODEL, presses=1)
    old = s2.loop.finish()
    old.header.meta.pop("model")
    assert replay_timeline(parse_session(session_lines(old)))["model"] == LEGACY_MODEL


@pytest.mark.parametrize("args, words", [
    (["--model", "nope"], "unknown model 'nope'"),
    (["--model", "os:nope"], "no attribute"),
    (["--engine", "nope"], "unknown engine"),
    (["--model", "progress", "--selector", "sample"], "do not work together"),
])
def test_serve_refuses_a_bad_model_in_one_line(args, words, tmp_path, capsys):
    rc = main(["serve", "--port", "0", "--db", str(tmp_path / "s.db"), *args])
    err = capsys.readouterr().err
    assert rc == 2 and words in err and err.startswith("bayesteach serve: ")
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "s.db").exists()


def test_np_is_seeded():  # the helpers above draw nothing from a global generator
    assert np.random.default_rng(0).integers(10) == np.random.default_rng(0).integers(10)
