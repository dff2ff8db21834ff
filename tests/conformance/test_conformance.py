"""The conformance suite: every registered model and engine, and the toy models, checked by
:mod:`bayesteach.testing` against the brute-force reference; live == replay bit for bit."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from bayesteach.inference import ENGINES
from bayesteach.models import MODELS
from bayesteach.replay import infer_session, make_model
from bayesteach.session import StateEvent, read_session, write_session
from bayesteach.teaching import TEACHERS, Task, simulate
from bayesteach.teaching.loop import LoopParams
from bayesteach.testing import (
    SIGNAL,
    WATCH,
    BruteForce,
    check_engine,
    check_model,
    check_readout,
    session_observations,
)
from sessions import random_session

from .toys import (
    FLAWS,
    AbsorbingToy,
    BrokenToy,
    KeyBlindWatchEngine,
    LeakyRejectEngine,
    OpenToy,
    OpenWatchingToy,
    WatchingToy,
    toy_observations,
)

TASK = Task(1, 2, 305.0)
#: teaching time per simulated session: short for progress (~30k static hypotheses)
TEACHING_S = {"progress": 20.0}


@cache
def simulated(model_name: str, seed: int = 0, teaching_s: float | None = None):
    """A shaping session for ``model_name`` and the loop that recorded it."""
    loops = []
    limit = teaching_s or TEACHING_S.get(model_name, 40.0)
    result = simulate(TASK, TEACHERS["shaping"](TASK, np.random.default_rng(seed)), seed=seed,
                      model=model_name, params=LoopParams(max_teaching_s=limit),
                      on_signal=lambda loop, rep: loops.append(loop))
    assert loops, f"the {model_name} session has no signal"
    return result, loops[0]


def engine_options(name: str, model) -> dict:
    """Options making each engine checkable: a small memory cap, many particles."""
    if name == "enumerate":
        return {"memory_cap_bytes": 64 * 2**20}
    if name == "particles":
        return {"n_particles": max(20_000, 2 * model.static_values.shape[0]), "seed": 0}
    return {}


# ---- registered models -------------------------------------------------------------------------
@pytest.mark.parametrize("model_name", sorted(MODELS))
def test_registered_model_follows_the_protocol(model_name):
    result, _ = simulated(model_name)
    model = make_model(model_name, result.session.header.n_balls)
    start, obs = session_observations(result.session, model)
    assert any(k == SIGNAL for k, _ in obs) and any(k == WATCH for k, _ in obs)
    check_model(model, start, obs)


@pytest.mark.parametrize("engine_name", sorted(ENGINES))
@pytest.mark.parametrize("model_name", sorted(MODELS))
def test_registered_engine_matches_brute_force_on_a_simulated_session(model_name, engine_name):
    result, _ = simulated(model_name)
    model = make_model(model_name, result.session.header.n_balls)
    start, obs = session_observations(result.session, model)
    report = check_engine(engine_name, model, start, obs,
                          options=engine_options(engine_name, model), min_signals=1)
    if engine_name != "enumerate":  # enumerate may stop at its memory cap (progress: T = 6)
        assert report.stopped is None and report.signals == sum(k == SIGNAL for k, _ in obs)


@pytest.mark.parametrize("engine_name", ["enumerate", "collapsed"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_engines_on_woodward2009_random_sessions(seed, engine_name):
    # wandering robot, balls picked up and dropped: many types possible, some signals rejected
    model = make_model("woodward2009", 3)
    start, snaps = random_session(np.random.default_rng(seed), 3, 12)
    obs = [(SIGNAL, s) for s in snaps]
    check_model(model, start, obs)
    report = check_engine(engine_name, model, start, obs,
                          options=engine_options(engine_name, model), min_signals=8)
    assert report.max_error["static"] < 1e-12


def test_exact_engines_reject_what_the_reference_rejects_on_woodward2009():
    # a session in which woodward2009 rules out some signals (held ball changes mid-carry)
    model = make_model("woodward2009", 3)
    for seed in range(20):
        start, snaps = random_session(np.random.default_rng(seed), 3, 8)
        ref = BruteForce(model, start)
        if not all([ref.update(s) for s in snaps]):
            break
    else:
        pytest.fail("no random session with a rejected signal")
    for name in ("enumerate", "collapsed", "particles"):
        report = check_engine(name, model, start, [(SIGNAL, s) for s in snaps],
                              options=engine_options(name, model))
        assert report.rejected >= 1


def test_particles_on_woodward2009_random_session():
    model = make_model("woodward2009", 3)
    start, snaps = random_session(np.random.default_rng(2), 3, 12)
    report = check_engine("particles", model, start, [(SIGNAL, s) for s in snaps],
                          options=engine_options("particles", model), min_signals=10)
    assert report.max_error["static"] < 0.02


@pytest.mark.xfail(strict=True, reason="known limitation of the particle filter "
                   "(inference/particles.py, 'What no particle filter does here'): a merge "
                   "class falls below 1/N of its static's mass, loses every particle, then "
                   "carries the static's mass (seed 0: key 0 of static 0 has conditional mass "
                   "2.8e-7 after signal 3 and 0.895 after signal 4)")
@pytest.mark.parametrize("seed", [0, 1, 3])
def test_particles_lose_merge_classes_on_some_woodward2009_sessions(seed):
    model = make_model("woodward2009", 3)
    start, snaps = random_session(np.random.default_rng(seed), 3, 12)
    check_engine("particles", model, start, [(SIGNAL, s) for s in snaps],
                 options=engine_options("particles", model))


def test_woodward2009_prepare_leaves_a_long_context_alone():
    model = make_model("woodward2009", 3)
    start, snaps = random_session(np.random.default_rng(0), 3, 20)
    check_model(model, start, [(SIGNAL, s) for s in snaps])


# ---- toy models --------------------------------------------------------------------------------
TOYS = [AbsorbingToy, OpenToy, WatchingToy, OpenWatchingToy]


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("toy", TOYS, ids=lambda c: c.__name__)
def test_toy_model_follows_the_protocol(toy, seed):
    start, obs = toy_observations(np.random.default_rng(seed), 10)
    check_model(toy(), start, obs)


@pytest.mark.parametrize("engine_name", sorted(ENGINES))
@pytest.mark.parametrize("toy", TOYS, ids=lambda c: c.__name__)
def test_every_engine_matches_brute_force_on_toys(toy, engine_name):
    model = toy()
    start, obs = toy_observations(np.random.default_rng(3), 10)
    report = check_engine(engine_name, model, start, obs,
                          options=engine_options(engine_name, model), min_signals=10)
    assert report.stopped is None
    # the impossible signal, and (for the watching toys) the impossible watched state
    assert report.rejected == (2 if hasattr(model, "prepare_watch") else 1)


@pytest.mark.parametrize("options", [
    {"rao_blackwellised": True}, {"balance_static": False}, {"resampling": "residual"}],
    ids=["rao-blackwellised", "sir", "residual"])
@pytest.mark.parametrize("toy", TOYS, ids=lambda c: c.__name__)
def test_particle_filter_variants_match_brute_force_on_toys(toy, options):
    model = toy()
    start, obs = toy_observations(np.random.default_rng(3), 10)
    check_engine("particles", model, start, obs, min_signals=10,
                 options={**engine_options("particles", model), **options})


def test_toys_exercise_the_merge_key():
    # the absorbing toy's posterior spreads over several merge keys, so a key-blind engine
    # would be caught: more than one key holds mass after the last signal
    model = WatchingToy()
    start, obs = toy_observations(np.random.default_rng(3), 10)
    ref = BruteForce(model, start)
    for kind, x in obs:
        ref.update(x) if kind == SIGNAL else ref.watch(x)
    cum = ref.absorbing_probs()
    p_key = np.r_[1.0 - cum[-1], np.diff(np.r_[0.0, cum])]    # keys 0, 1, ..., m
    assert (p_key > 0.01).sum() >= 2, p_key


@pytest.mark.parametrize("flaw, message", [
    ("prior", "not normalised"),
    ("mutating_prepare", "prepare at .* changed the context"),
    ("mutating_prepare_watch", "prepare_watch at .* changed the context"),
    ("batch", "depends on the batch"),
    ("shape", "shape"),
    ("nan", "NaN"),
    ("dtype", "dtype float32"),
])
def test_check_model_fails_on_a_broken_model(flaw, message):
    assert flaw in FLAWS
    start, obs = toy_observations(np.random.default_rng(0), 6)
    with pytest.raises(AssertionError, match=message):
        check_model(BrokenToy(flaw), start, obs)


def test_check_engine_fails_on_an_engine_blind_to_the_merge_key():
    model = WatchingToy()
    start, obs = toy_observations(np.random.default_rng(3), 10)
    check_engine("collapsed", model, start, obs)
    with pytest.raises(AssertionError, match="off by"):
        check_engine(KeyBlindWatchEngine, model, start, obs)


def test_check_engine_fails_on_an_engine_that_leaks_a_rejected_signal():
    start, obs = toy_observations(np.random.default_rng(0), 6)
    with pytest.raises(AssertionError, match="changed the engine"):
        check_engine(LeakyRejectEngine, OpenToy(), start, obs)


def test_check_readout_fails_without_a_learned_task():
    class NoTask(OpenToy):
        def learned_task(self, posterior, context):
            return None

    with pytest.raises(AssertionError, match="not a LearnedTask"):
        check_readout(NoTask(), *toy_observations(np.random.default_rng(0), 3))


# ---- live == replay ----------------------------------------------------------------------------
def _assert_same_posterior(live, replayed):
    assert np.array_equal(live.static_log_probs(), replayed.static_log_probs())
    assert live.log_evidence == replayed.log_evidence
    assert live.n_signals == replayed.n_signals
    if live.n_signals:
        assert np.array_equal(live.latest_type_probs(), replayed.latest_type_probs())
    assert np.array_equal(live.absorbing_probs(), replayed.absorbing_probs())


@pytest.mark.parametrize("model_name", sorted(MODELS))
def test_live_posterior_equals_replay_bit_for_bit(model_name, tmp_path):
    result, loop = simulated(model_name)
    replayed = infer_session(result.session, model_name)
    _assert_same_posterior(loop.engine.posterior(), replayed.posterior)
    assert [r.to_json() for r in result.reports] == [r.to_json() for r in replayed.signals]
    assert replayed.learned == result.learned
    # and through the session file
    path = tmp_path / "session.jsonl"
    write_session(result.session, path)
    from_file = infer_session(read_session(path), model_name)
    _assert_same_posterior(loop.engine.posterior(), from_file.posterior)


@pytest.mark.parametrize("model_name", sorted(MODELS))
def test_reading_the_posterior_does_not_change_what_the_engine_holds(model_name):
    """The collapsed engine normalises a watched table lazily; a reader gets it normalised
    without the engine changing, so an engine read after every observation and one never
    read hold the same numbers, bit for bit, at every signal."""
    result, _ = simulated(model_name)
    model = make_model(model_name, len(result.session.header.balls))
    read, unread = (ENGINES["collapsed"](model, result.session.start) for _ in range(2))
    seen = 0
    for ev in result.session.events:
        kind = "state" if isinstance(ev, StateEvent) else getattr(ev, "kind", None)
        for eng in (read, unread):
            if kind == "state":
                eng.watch(ev)
            elif kind == "reward":
                eng.update(ev)
        read.posterior()
        if kind == "reward":
            seen += 1
            _assert_same_posterior(read.posterior(), unread.posterior())
    assert seen >= 1
    _assert_same_posterior(read.posterior(), unread.posterior())


def test_web_session_posterior_equals_replay_bit_for_bit():
    from bayesteach.web.live import LiveSession
    from bayesteach.web.protocol import parse_client_message

    s = LiveSession(None, seed=2, speed=50.0)
    s.handle(parse_client_message('{"type": "watch", "teacher": "shaping"}'))
    for _ in range(400):
        s.advance(0.04)
        if s.teacher_done or len(s.loop.reports) >= 2:
            break
    assert s.loop.reports, "the simulated teacher never pressed"
    s.advance(0.5)   # watched states after the last press count too
    replayed = infer_session(s.loop.session(), s.loop.model.name)
    _assert_same_posterior(s.loop.engine.posterior(), replayed.posterior)
