"""Replay cost per signal and the engines' memory caps (issue 12, classes 3 and 4).

No timings here (those belong in bench/): the tests assert the structure that makes
``infer`` linear in the replay's own work (the posterior's static probabilities computed once
per signal report, not once per marginal and entropy) and that every engine refuses, before
allocating, what would pass its memory cap.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from bayesteach.inference import (
    EnumerateEngine,
    InconsistentEvidence,
    MemoryCapExceeded,
    TypeHistoryNotKept,
)
from bayesteach.inference.collapsed import PRUNE_NATS, CollapsedEngine, _CollapsedPosterior
from bayesteach.inference.enumerate import first_occurrence_key
from bayesteach.inference.particles import ParticleEngine
from bayesteach.models import Woodward2009
from bayesteach.replay import feed_session, make_engine, make_model
from bayesteach.session import SignalEvent
from sessions import wandering_session


@pytest.mark.parametrize("model_name, n_vars", [("woodward2009", 2), ("progress", 7)])
def test_one_static_summation_per_signal_report(model_name: str, n_vars: int, monkeypatch):
    """Each report asks for every variable's marginal and entropy: 2 x n_vars summations of
    the (S, m) table before, one now (the posterior computes its static probabilities once)."""
    calls = []
    original = _CollapsedPosterior.static_log_probs

    def counted(self):
        calls.append(self.n_signals)
        return original(self)

    monkeypatch.setattr(_CollapsedPosterior, "static_log_probs", counted)
    session = wandering_session(12)
    model = make_model(model_name, 3)
    engine = make_engine("collapsed", model, session.start)
    reports, _ = feed_session(session, engine)
    accepted = [r for r in reports if r.accepted]
    assert len(accepted) >= 10
    assert len(model.static_names) == n_vars
    assert len(calls) == len(accepted)           # one per report, whatever the variables
    assert sorted(set(calls)) == list(range(1, len(accepted) + 1))


def test_static_probs_is_a_fresh_copy_each_time():
    session = wandering_session(3)
    engine = make_engine("collapsed", make_model("woodward2009", 3), session.start)
    feed_session(session, engine)
    post = engine.posterior()
    a = post.static_probs()
    a[:] = -1.0                                   # the caller's array, not the posterior's
    b = post.static_probs()
    assert (b >= 0).all() and abs(b.sum() - 1.0) < 1e-12
    np.testing.assert_array_equal(b, np.exp(post.static_log_probs()))


def test_progress_table_stays_one_column():
    """Without an absorbing type the collapsed table is (S, 1): an update is O(S), whatever
    the number of signals (the kept open factors grow by S * T floats a signal)."""
    session = wandering_session(20)
    engine = make_engine("collapsed", make_model("progress", 3), session.start)
    feed_session(session, engine)
    assert engine.n_signals == 20 and engine._log_w.shape[1] == 1


def test_collapsed_refuses_past_its_memory_cap_and_keeps_its_state():
    model = make_model("progress", 3)
    session = wandering_session(8)
    per_signal = 8 * model.static_values.shape[0] * len(model.type_names)
    cap = 10 * per_signal       # 5 signals' buffer (half the cap), then 5 + 6 > 10 to grow
    engine = CollapsedEngine(model, session.start, memory_cap_bytes=cap)
    signals = session.signals()
    for ev in signals[:5]:
        engine.update(ev)
    before = engine.posterior().static_probs()
    with pytest.raises(MemoryCapExceeded, match=r"^collapsed: signal 6 \(28,674 hypotheses"):
        engine.update(signals[5])
    assert engine.n_signals == 5
    np.testing.assert_array_equal(engine.posterior().static_probs(), before)
    assert engine._open.nbytes <= cap                       # growth clipped to the cap


def test_collapsed_memory_cap_is_validated():
    session = wandering_session(1)
    model = make_model("woodward2009", 3)
    for bad in (0, -5, 1.5, True):
        with pytest.raises(ValueError, match="memory_cap_bytes must be a positive int"):
            CollapsedEngine(model, session.start, memory_cap_bytes=bad)


@pytest.mark.parametrize("n, rb", [(10**8, False), (10**12, False), (5 * 10**6, True)])
def test_particles_refuse_before_allocating(n: int, rb: bool):
    session = wandering_session(1)
    model = make_model("woodward2009", 3)
    tracemalloc.start()
    try:
        with pytest.raises(MemoryCapExceeded, match=rf"^particles: {n:,} particles needs "):
            ParticleEngine(model, session.start, n_particles=n, seed=1, rao_blackwellised=rb,
                           balance_static=False if rb else None)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 10 * 2**20                                  # nothing of N's size


def test_particles_estimate_and_a_raised_cap():
    assert ParticleEngine.bytes_estimate(1000, 9, 3) == 116_000
    assert ParticleEngine.bytes_estimate(10, 9, 3, rao_blackwellised=True) == 10 * (
        76 + 24 * 27 + 40)
    session = wandering_session(1)
    model = make_model("woodward2009", 3)
    with pytest.raises(MemoryCapExceeded):
        ParticleEngine(model, session.start, n_particles=1000, seed=1,
                       memory_cap_bytes=100_000)
    engine = ParticleEngine(model, session.start, n_particles=1000, seed=1,
                            memory_cap_bytes=116_000)
    engine.update(session.signals()[0])
    assert engine.n_signals == 1


def test_collapsed_refuses_at_once_when_one_signal_cannot_fit():
    session = wandering_session(1)
    model = make_model("progress", 3)
    tracemalloc.start()
    try:
        with pytest.raises(MemoryCapExceeded, match=r"^collapsed: signal 1 \(28,674 hyp"):
            CollapsedEngine(model, session.start, memory_cap_bytes=2**20)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 2**20


# ---- woodward2009 linear in the number of signals: pruned merge keys ---------------------------
def _feed(engines, signals):
    """Update every engine with each signal in turn; yield after each accepted one."""
    for ev in signals:
        ok = []
        for eng in engines:
            try:
                eng.update(ev)
                ok.append(True)
            except InconsistentEvidence:
                ok.append(False)
        assert len(set(ok)) == 1
        if ok[0]:
            yield [eng.posterior() for eng in engines]


def _assert_posteriors_agree(a, b, model, tol: float) -> None:
    assert a.log_evidence == pytest.approx(b.log_evidence, rel=tol, abs=tol)
    np.testing.assert_allclose(a.static_probs(), b.static_probs(), rtol=0, atol=tol)
    for name in model.static_names:
        np.testing.assert_allclose(list(a.marginal(name).values()),
                                   list(b.marginal(name).values()), rtol=0, atol=tol)
        assert a.entropy(name) == pytest.approx(b.entropy(name), abs=tol)
    np.testing.assert_allclose(a.latest_type_probs(), b.latest_type_probs(), rtol=0, atol=tol)
    assert a.entropy("type") == pytest.approx(b.entropy("type"), abs=tol)


def test_prune_threshold_is_float64_exp_underflow():
    assert np.exp(-PRUNE_NATS) == 0.0                     # pruned entries are exactly 0.0
    assert np.exp(-745.0) > 0.0                           # and not much further in
    assert CollapsedEngine(make_model("woodward2009", 3), wandering_session(1).start
                           ).prune_nats == PRUNE_NATS


def test_pruned_collapsed_agrees_with_unpruned_on_a_long_session():
    """wandering_session(2000): the pruned engine keeps a few dozen merge keys, the unpruned
    one all 2,000; marginals, entropies, latest type, absorbing probabilities, log evidence
    and the learned task agree to 1e-12 at every signal."""
    session = wandering_session(2000)
    model = make_model("woodward2009", 3)
    pruned = CollapsedEngine(model, session.start)
    exact = CollapsedEngine(model, session.start, prune_nats=None)
    n = 0
    for i, (a, b) in enumerate(_feed([pruned, exact], session.signals())):
        _assert_posteriors_agree(a, b, model, 1e-12)
        if i % 50 == 0 or i > 1990:
            np.testing.assert_allclose(a.absorbing_probs(), b.absorbing_probs(), rtol=0,
                                       atol=1e-12)
            s, _ = b.most_probable_static()
            np.testing.assert_allclose(a.absorbing_probs(s), b.absorbing_probs(s), rtol=0,
                                       atol=1e-12)
        n += 1
    assert n == pruned.n_signals == exact.n_signals == 2000
    assert exact._keys.size == 2000                        # nothing dropped
    assert 0 < pruned._keys.size < 200                     # the test prunes: it can fail
    np.testing.assert_array_equal(pruned.context.kept_keys, pruned._keys)  # model told
    assert exact.context.n_keys == 2000
    la = model.learned_task(pruned.posterior(), pruned.context)
    lb = model.learned_task(exact.posterior(), exact.context)
    assert (la.mov, la.wrt) == (lb.mov, lb.wrt)
    assert la.distance_mm == pytest.approx(lb.distance_mm, rel=1e-12)
    assert la.probability == pytest.approx(lb.probability, abs=1e-12)
    # samples hold only kept keys (a pruned key has probability 0)
    smp = pruned.posterior().sample(np.random.default_rng(5), 500)
    keys = first_occurrence_key(smp.types, model.absorbing_type)
    assert set(keys.tolist()) <= {0, *pruned._keys.tolist()}


def test_pruned_collapsed_reweights_watched_evidence_by_kept_keys():
    """A watch after pruning: ``log_watch`` gets each column's key value (not its index)."""
    seen = []

    class Watching(Woodward2009):
        def prepare_watch(self, context, observation):
            return "w"

        def log_watch(self, step, static, key):
            seen.append(np.array(key))
            return np.where(np.asarray(key) >= 1, -0.5, 0.0) + 0.0 * static

        def accept_watch(self, context, step):
            pass

    session = wandering_session(300)
    model = Watching()
    pruned = CollapsedEngine(model, session.start)
    exact = CollapsedEngine(model, session.start, prune_nats=None)
    for ev in session.events:
        for eng in (pruned, exact):
            (eng.update if isinstance(ev, SignalEvent) else eng.watch)(ev)
        if isinstance(ev, SignalEvent):
            _assert_posteriors_agree(pruned.posterior(), exact.posterior(), model, 1e-12)
        elif pruned.n_signals:
            np.testing.assert_array_equal(seen[-2].ravel(), np.r_[0, pruned._keys])
            np.testing.assert_array_equal(seen[-1].ravel(), np.arange(exact.n_signals + 1))
    assert pruned._keys.size < 100


def test_live_keys_stay_bounded_and_prepare_is_o_live_keys():
    """Structural linearity (no timing): over wandering_session(5000) the collapsed table and
    the model's kept keys stay small, and prepare's ``absorbed`` holds one entry per kept key,
    so both the engine's and the model's work per signal is O(live keys), not O(m)."""
    session = wandering_session(5000)
    model = make_model("woodward2009", 3)
    engine = CollapsedEngine(model, session.start)
    sizes, prepared = [], []
    original = model.prepare

    def prepare(context, observation):
        step = original(context, observation)
        prepared.append((context.n_keys, step.absorbed.size, step.keys.size))
        return step

    model.prepare = prepare
    for ev in session.signals():
        engine.update(ev)
        sizes.append((engine._keys.size, engine._log_w.shape[1], engine.context.n_keys))
    assert engine.n_signals == 5000
    kept = np.array(sizes)
    assert kept.max() < 200
    np.testing.assert_array_equal(kept[:, 1], kept[:, 0] + 1)   # columns: key 0 + kept keys
    np.testing.assert_array_equal(kept[:, 2], kept[:, 0])       # the model keeps the same
    work = np.array(prepared)
    np.testing.assert_array_equal(work[:, 1], work[:, 0] + 1)   # absorbed: one per kept key
    np.testing.assert_array_equal(work[:, 2], work[:, 0])
    assert work[:, 1].max() < 201
    assert engine.context.mean.shape[1] <= 512 and engine.context.keys.size <= 512


def test_particles_tell_the_model_their_keys_and_stay_bit_identical(monkeypatch):
    """ParticleEngine passes the keys its particles hold to ``retain_keys``: the model keeps
    only those, and the run is bit for bit the one of a model that keeps every key."""
    session = wandering_session(400)
    model = make_model("woodward2009", 3)
    runs = []
    for hook in (True, False):
        if not hook:
            monkeypatch.setattr(ParticleEngine, "_retained_keys", lambda self: None)
        eng = ParticleEngine(model, session.start, n_particles=500, seed=3)
        out = []
        for ev in session.signals():
            eng.update(ev)
            post = eng.posterior()
            out.append((post.static_log_probs(), post.latest_type_probs(),
                        eng.log_evidence))
            if hook:
                held = np.unique(eng._key[eng._key > 0])
                np.testing.assert_array_equal(eng.context.kept_keys, held)
        runs.append((out, eng))
    (a, ea), (b, eb) = runs
    assert ea.context.n_keys < 100 and eb.context.n_keys == 400
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        np.testing.assert_array_equal(x[1], y[1])
        assert x[2] == y[2]


def test_engines_that_never_prune_keep_every_key():
    session = wandering_session(30)
    model = make_model("woodward2009", 3)
    eng = EnumerateEngine(model, session.start)
    for ev in session.signals()[:8]:
        eng.update(ev)
    np.testing.assert_array_equal(eng.context.kept_keys, np.arange(1, 9))


def test_a_forgotten_key_is_refused_not_misread():
    session = wandering_session(3)
    model = make_model("woodward2009", 3)
    ctx = model.start(session.start)
    for ev in session.signals():
        model.accept(ctx, model.prepare(ctx, ev))
    model.retain_keys(ctx, np.array([1, 3]))
    np.testing.assert_array_equal(ctx.kept_keys, [1, 3])
    step = model.prepare(ctx, session.signals()[0])
    assert step.absorbed.shape == (3,) and not step.dense
    got = model.log_absorbed(step, np.array([0, 1]), np.array([3, 1]))
    np.testing.assert_array_equal(got, step.hold_mov[[0, 1]] + step.absorbed[[2, 1]])
    with pytest.raises(KeyError, match="no longer keeps"):
        model.log_absorbed(step, np.array([0]), np.array([2]))
    with pytest.raises(KeyError, match="no longer keeps"):
        model.sample_next(0, 2, ctx, np.random.default_rng(0))
    model.sample_next(0, 3, ctx, np.random.default_rng(0))   # a kept key still samples


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), True, "746"])
def test_prune_nats_is_validated(bad):
    with pytest.raises(ValueError, match="prune_nats must be a positive number or None"):
        CollapsedEngine(make_model("woodward2009", 3), wandering_session(1).start,
                        prune_nats=bad)


def test_check_model_catches_a_retain_keys_that_loses_track():
    """The conformance check compares a forgetful context's factors with the full one's."""
    from bayesteach.testing import SIGNAL, check_model

    class Sloppy(Woodward2009):
        def retain_keys(self, context, keys):   # forgets the key list, not the statistics
            keep = np.isin(context.keys[: context.n_keys], keys)
            k = int(keep.sum())
            context.keys[:k] = context.keys[: context.n_keys][keep]
            context.n_keys = k

    session = wandering_session(12)
    obs = [(SIGNAL, ev) for ev in session.signals()]
    check_model(Woodward2009(), session.start, obs)
    with pytest.raises(AssertionError, match="a key kept by retain_keys has other factors"):
        check_model(Sloppy(), session.start, obs)


# ---- collapsed without type histories: no per-signal memory (progress past 1,024 presses) -------
def test_collapsed_without_type_history_holds_flat_memory_and_the_same_posterior():
    """keep_type_history=False: progress runs past the cap that stops the default engine
    (here 10 signals' worth), its memory does not grow with the signals, its posterior is
    the default engine's bit for bit, and sampling types raises rather than guesses."""
    model = make_model("progress", 3)
    session = wandering_session(24)
    per_signal = 8 * model.static_values.shape[0] * len(model.type_names)
    lean = CollapsedEngine(model, session.start, memory_cap_bytes=10 * per_signal,
                           keep_type_history=False)
    full = CollapsedEngine(model, session.start)
    needs = []
    for ev in session.events:
        for eng in (lean, full):
            (eng.update if isinstance(ev, SignalEvent) else eng.watch)(ev)
        if isinstance(ev, SignalEvent):
            needs.append(lean.bytes_for_next_update())
            a, b = lean.posterior(), full.posterior()
            np.testing.assert_array_equal(a.static_log_probs(), b.static_log_probs())
            np.testing.assert_array_equal(a.latest_type_probs(), b.latest_type_probs())
            assert a.log_evidence == b.log_evidence
    assert lean.n_signals == 24 > 10
    assert len(set(needs)) == 1 and needs[0] < 2 * per_signal      # flat, one signal's worth
    assert lean._open.shape[0] == 1 and full._open.shape[0] >= 24
    with pytest.raises(TypeHistoryNotKept, match="keep_type_history=False"):
        lean.posterior().sample(np.random.default_rng(0), 3)
    full.posterior().sample(np.random.default_rng(0), 3)            # the default still can


def test_collapsed_without_type_history_after_a_watch_and_pruning():
    """woodward2009 with a watched factor: the latest type's marginal after a watch (the one
    use of the latest open factors) is the default engine's, bit for bit."""

    class Watching(Woodward2009):
        def prepare_watch(self, context, observation):
            return "w"

        def log_watch(self, step, static, key):
            return np.where(np.asarray(key) >= 1, -0.7, 0.0) + 0.01 * static

        def accept_watch(self, context, step):
            pass

    model = Watching()
    session = wandering_session(200)
    lean = CollapsedEngine(model, session.start, keep_type_history=False)
    full = CollapsedEngine(model, session.start)
    for ev in session.events:
        for eng in (lean, full):
            (eng.update if isinstance(ev, SignalEvent) else eng.watch)(ev)
        if lean.n_signals:
            np.testing.assert_array_equal(lean.posterior().latest_type_probs(),
                                          full.posterior().latest_type_probs())
    assert lean._keys.size < lean.n_signals                  # pruned as well
    with pytest.raises(TypeHistoryNotKept):
        lean.posterior().sample(np.random.default_rng(0), 1)


def test_keep_type_history_is_validated():
    with pytest.raises(ValueError, match="keep_type_history must be a bool"):
        CollapsedEngine(make_model("woodward2009", 3), wandering_session(1).start,
                        keep_type_history=1)
