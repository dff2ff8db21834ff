"""Engines against each other: enumerate is the ground truth for collapsed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bayesteach.inference import (
    ENGINES,
    CollapsedEngine,
    EnumerateEngine,
    InconsistentEvidence,
    MemoryCapExceeded,
)
from bayesteach.models import Woodward2009, Woodward2009Params
from bayesteach.snapshot import Snapshot
from sessions import random_session


def _run_both(model, start, signals):
    engines = [EnumerateEngine(model, start), CollapsedEngine(model, start)]
    for snap in signals:
        outcomes = []
        for eng in engines:
            try:
                eng.update(snap)
                outcomes.append(True)
            except InconsistentEvidence:
                outcomes.append(False)
        assert outcomes[0] == outcomes[1]
        yield outcomes[0], [e.posterior() for e in engines], engines


@settings(max_examples=60, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), n_balls=st.sampled_from([2, 3, 4]),
       n=st.integers(1, 7))
def test_enumerate_and_collapsed_agree_at_every_step(seed, n_balls, n):
    rng = np.random.default_rng(seed)
    model = Woodward2009(Woodward2009Params(n_balls=n_balls))
    start, signals = random_session(rng, n_balls, n)
    for accepted, (pe, pc), (ee, ec) in _run_both(model, start, signals):
        assert ee.n_signals == ec.n_signals
        assert ee.log_evidence == pytest.approx(ec.log_evidence, rel=1e-12, abs=1e-9)
        if not accepted or ee.n_signals == 0:
            continue
        for name in model.static_names:
            a, b = pe.marginal(name), pc.marginal(name)
            assert a.keys() == b.keys()
            np.testing.assert_allclose(list(a.values()), list(b.values()), atol=1e-9)
            assert pe.entropy(name) == pytest.approx(pc.entropy(name), abs=1e-9)
        np.testing.assert_allclose(pe.static_probs(), pc.static_probs(), atol=1e-9)
        np.testing.assert_allclose(pe.latest_type_probs(), pc.latest_type_probs(), atol=1e-9)
        np.testing.assert_allclose(pe.absorbing_probs(), pc.absorbing_probs(), atol=1e-9)
        s, _ = pc.most_probable_static()
        np.testing.assert_allclose(pe.absorbing_probs(s), pc.absorbing_probs(s), atol=1e-9)
        te, tc = model.learned_task(pe, ee.context), model.learned_task(pc, ec.context)
        assert (te.mov, te.wrt) == (tc.mov, tc.wrt)
        assert (te.distance_mm is None) == (tc.distance_mm is None)
        if te.distance_mm is not None:
            assert te.distance_mm == pytest.approx(tc.distance_mm, abs=1e-9)


def test_random_sessions_include_rejections():
    """The generator used above must exercise rejected signals, or that test proves less."""
    rejected = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        model = Woodward2009()
        start, signals = random_session(rng, 3, 6)
        eng = CollapsedEngine(model, start)
        for s in signals:
            try:
                eng.update(s)
            except InconsistentEvidence:
                rejected += 1
    assert rejected > 5


def _history_probs_enumerate(eng):
    post = eng.posterior()
    p = np.exp(post._log_w)
    return {(int(s), tuple(h)): w for s, h, w in zip(post._static, post._history.tolist(), p,
                                                     strict=True) if w > 0}


def test_collapsed_samples_full_histories_from_the_exact_posterior():
    rng = np.random.default_rng(7)
    model = Woodward2009()
    start, signals = random_session(rng, 3, 5)
    ee, ec = EnumerateEngine(model, start), CollapsedEngine(model, start)
    for s in signals:
        try:
            ee.update(s)
            ec.update(s)
        except InconsistentEvidence:
            pass
    assert ec.n_signals >= 3
    exact = _history_probs_enumerate(ee)
    n = 40_000
    for post in (ec.posterior(), ee.posterior()):
        smp = post.sample(np.random.default_rng(11), n)
        assert smp.types.shape == (n, ec.n_signals)
        keys, counts = np.unique(np.column_stack([smp.static, smp.types]), axis=0,
                                 return_counts=True)
        freq = {(int(k[0]), tuple(int(v) for v in k[1:])): c / n for k, c in zip(
            keys, counts, strict=True)}
        assert set(freq) <= set(exact)  # never an impossible hypothesis
        tv = 0.5 * sum(abs(freq.get(k, 0.0) - p) for k, p in exact.items())
        assert tv < 0.02


def test_enumerate_refuses_past_its_memory_cap():
    model = Woodward2009()
    rng = np.random.default_rng(1)
    start, signals = random_session(rng, 3, 12)
    eng = EnumerateEngine(model, start, memory_cap_bytes=50 * 2**20)
    with pytest.raises(MemoryCapExceeded, match=r"hypotheses\) needs about .* GiB"):
        for s in signals:
            try:
                eng.update(s)
            except InconsistentEvidence:
                pass
    assert eng.bytes_for_next_update() > 50 * 2**20 >= eng.size * 8  # stopped at the cap
    eng.posterior().static_probs()  # and is still usable


def test_unknown_engine_lists_the_valid_ones():
    with pytest.raises(KeyError, match="valid: collapsed, enumerate"):  # and others
        ENGINES["naive"]


def test_collapsed_ten_thousand_signals_stay_finite():
    """A long session: the robot holds ball 1 and wanders near ball 2 (consistent throughout)."""
    rng = np.random.default_rng(3)
    model = Woodward2009()
    balls = np.array([[500.0, 800.0], [2200.0, 900.0], [1500.0, 2400.0]])
    eng = CollapsedEngine(model, Snapshot([1300, 1400, 0], balls, 0))
    eng.update(Snapshot([560, 800, math.pi], balls, 0))
    for _ in range(10_000):
        xy = balls[1] + rng.normal(0, 300, 2)
        heading = rng.uniform(-math.pi, math.pi)
        b = balls.copy()
        b[0] = xy + 100 * np.array([math.cos(heading), math.sin(heading)])
        eng.update(Snapshot([*xy, heading], b, 1))
    post = eng.posterior()
    assert eng.n_signals == 10_001
    p = post.static_probs()
    assert np.isfinite(p).all() and p.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.isfinite(post.latest_type_probs()).all()
    assert np.isfinite(eng.log_evidence)
    assert post.marginal("mov")[1] == pytest.approx(1.0, abs=1e-9)
    f = post.absorbing_probs()
    assert np.isfinite(f).all() and np.all(np.diff(f) >= -1e-12)
    task = model.learned_task(post, eng.context)
    assert task.mov == 1 and task.distance_mm is not None and np.isfinite(task.distance_mm)


def test_pruned_collapsed_matches_enumerate_to_1e12_on_short_sessions():
    """The collapsed engine drops merge keys more than PRUNE_NATS below the table's maximum
    (collapsed.py, "Pruning"); on short random sessions that happens often, and the result
    still equals naive enumeration to 1e-12 at every step (the hypothesis test above runs
    the same default engine at 1e-9)."""
    pruned_sessions = 0
    for seed in range(30):
        rng = np.random.default_rng(seed)
        n_balls = (2, 3, 4)[seed % 3]
        model = Woodward2009(Woodward2009Params(n_balls=n_balls))
        start, signals = random_session(rng, n_balls, 8)
        pruned = False
        for accepted, (pe, pc), (ee, ec) in _run_both(model, start, signals):
            if not accepted or ee.n_signals == 0:
                continue
            pruned |= ec._keys.size < ec.n_signals
            assert pe.log_evidence == pytest.approx(pc.log_evidence, rel=1e-12, abs=1e-12)
            np.testing.assert_allclose(pe.static_probs(), pc.static_probs(), rtol=0, atol=1e-12)
            np.testing.assert_allclose(pe.latest_type_probs(), pc.latest_type_probs(), rtol=0,
                                       atol=1e-12)
            np.testing.assert_allclose(pe.absorbing_probs(), pc.absorbing_probs(), rtol=0,
                                       atol=1e-12)
            s, _ = pe.most_probable_static()
            np.testing.assert_allclose(pe.absorbing_probs(s), pc.absorbing_probs(s), rtol=0,
                                       atol=1e-12)
            for name in model.static_names:
                assert pe.entropy(name) == pytest.approx(pc.entropy(name), abs=1e-12)
        pruned_sessions += pruned
    assert pruned_sessions >= 10            # the pruning is exercised, not assumed
