"""The particle engine: resampling schemes, agreement with the exact engine, the CLI.

Accuracy is tested against :class:`CollapsedEngine` on seeded random sessions. A particle
filter can only follow the exact posterior when no merge class ``(s, key)`` that later carries
weight was, at some earlier signal, almost impossible *given its static hypothesis*: such a
class has no particle left, whatever resampling does (with ``balance_static`` the static
hypotheses themselves are never lost). :func:`min_ancestor_mass` measures that from the exact
posterior; the accuracy tests run on sessions where it is at least 0.1 and assert it, and
``test_documented_limit`` shows the failure on a session where it is 4e-18.

Tolerance on the total variation (TV) of the Mov, WRT and latest-type marginals, at every
step: ``1.5 * sqrt(S / N)``. With ``balance_static`` every static hypothesis keeps ``N / S``
particles, so the error of its evidence estimate, hence of the marginals, scales as
``sqrt(S / N)``. Over 10 filter seeds x 4 resampling schemes on five such sessions (the three
below among them), the worst step reached 0.96 sqrt(S / N) and the median worst step
0.16-0.66 sqrt(S / N): the tolerance (0.021, 0.032, 0.042 for B = 2, 3, 4 at N = 20,000) is
1.5x the worst seen.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from bayesteach.cli import main
from bayesteach.inference import (
    ENGINES,
    CollapsedEngine,
    EnumerateEngine,
    InconsistentEvidence,
    ParticleEngine,
)
from bayesteach.inference.particles import (
    DEFAULT_N_PARTICLES,
    _Genealogy,
    effective_sample_size,
)
from bayesteach.inference.resampling import RESAMPLERS
from bayesteach.models import Woodward2009
from bayesteach.session import read_session
from bayesteach.snapshot import Snapshot
from sessions import random_session

EXAMPLE = Path(__file__).parents[1] / "examples" / "paper_session.jsonl"
BALLS = [[500.0, 800.0], [2200.0, 900.0], [1500.0, 2400.0]]
#: (n_balls, seed) of random_session(., n_balls, 12): 8 accepted and 4 rejected signals each,
#: min_ancestor_mass >= 0.1 (asserted below)
SESSIONS = [(2, 7), (3, 27), (4, 11)]


def _session(n_balls: int, seed: int, n: int = 12):
    rng = np.random.default_rng(seed)
    return (Woodward2009.for_balls(n_balls), *random_session(rng, n_balls, n))


def tv(p: dict | np.ndarray, q: dict | np.ndarray) -> float:
    if isinstance(p, dict):
        assert p.keys() == q.keys()
        p, q = list(p.values()), list(q.values())
    return 0.5 * float(np.abs(np.asarray(p) - np.asarray(q)).sum())


def class_probs(post) -> np.ndarray:
    """``(S, m + 1)`` exact ``P(s, key)`` from the public posterior API."""
    ps, m = post.static_probs(), post.n_signals
    out = np.zeros((ps.size, m + 1))
    for s in np.flatnonzero(ps > 0):
        cum = post.absorbing_probs(int(s))
        out[s, 1:] = np.diff(np.r_[0.0, cum])
        out[s, 0] = max(1.0 - cum[-1], 0.0) if m else 1.0
        out[s] *= ps[s]
    return out


def min_ancestor_mass(model, start, signals, threshold: float = 0.01) -> float:
    """Smallest ``P(ancestor class | s, O^k)`` of any class holding >= ``threshold`` later.

    The ancestor of ``(s, key)`` after signal ``k`` is ``(s, key)`` if ``key <= k``, else
    ``(s, 0)``. A particle filter with ``n`` particles per static hypothesis needs this well
    above ``1 / n``.
    """
    eng, tabs = CollapsedEngine(model, start), []
    for snap in signals:
        try:
            eng.update(snap)
        except InconsistentEvidence:
            continue
        tabs.append(class_probs(eng.posterior()))
    worst = 1.0
    for late, p in enumerate(tabs):
        for s, key in zip(*np.nonzero(p >= threshold), strict=True):
            for k in range(late):
                row = tabs[k][s]
                anc = key if key <= k + 1 else 0
                worst = min(worst, row[anc] / row.sum())
    return worst


def _run_against_exact(model, start, signals, **options):
    """Yield (accepted, exact posterior, particle posterior) per signal; acceptance must agree."""
    exact, pf = CollapsedEngine(model, start), ParticleEngine(model, start, **options)
    for snap in signals:
        outcome = []
        for eng in (exact, pf):
            try:
                eng.update(snap)
                outcome.append(True)
            except InconsistentEvidence:
                outcome.append(False)
        assert outcome[0] == outcome[1], "the particle filter and the exact engine disagree on"
        yield outcome[0], exact, pf


def _worst_tv(model, start, signals, **options):
    """Per accepted signal, the largest TV of Mov, WRT and latest type; and both engines."""
    tvs, exact, pf = [], None, None
    for accepted, exact, pf in _run_against_exact(model, start, signals, **options):
        if accepted:
            pe, pp = exact.posterior(), pf.posterior()
            tvs.append(max(tv(pe.marginal("mov"), pp.marginal("mov")),
                           tv(pe.marginal("wrt"), pp.marginal("wrt")),
                           tv(pe.latest_type_probs(), pp.latest_type_probs())))
    return tvs, pf, exact


def _tol(model, n: int) -> float:
    return 1.5 * math.sqrt(model.static_values.shape[0] / n)


# ---- resampling schemes ----------------------------------------------------------------------
WEIGHTS = np.array([0.0, 0.31, 0.02, 0.0, 0.125, 0.3, 0.2, 0.045])


def _offspring(name: str, n: int, reps: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = np.empty((reps, WEIGHTS.size), dtype=np.int64)
    for r in range(reps):
        idx = RESAMPLERS[name](rng, WEIGHTS, n)
        assert idx.shape == (n,) and np.issubdtype(idx.dtype, np.integer)
        out[r] = np.bincount(idx, minlength=WEIGHTS.size)
    return out


@pytest.mark.parametrize("name", sorted(RESAMPLERS))
@pytest.mark.parametrize("n", [8, 37])
def test_resampling_is_unbiased(name, n):
    reps = 3000
    counts = _offspring(name, n, reps)
    expected = n * WEIGHTS
    # the multinomial variance n w (1 - w) bounds every scheme's; 5 standard errors
    se = np.sqrt(n * WEIGHTS * (1 - WEIGHTS) / reps)
    np.testing.assert_array_less(np.abs(counts.mean(axis=0) - expected), 5 * se + 1e-12)
    assert counts[:, WEIGHTS == 0].sum() == 0  # zero weight: never an offspring
    assert (counts.sum(axis=1) == n).all()


@pytest.mark.parametrize("n", [8, 37])
def test_offspring_count_bounds(n):
    lo, hi = np.floor(n * WEIGHTS), np.ceil(n * WEIGHTS)
    sysm = _offspring("systematic", n, 2000)
    assert ((sysm >= lo) & (sysm <= hi)).all()
    strat = _offspring("stratified", n, 2000)
    assert ((strat >= lo - 1) & (strat <= hi + 1)).all()
    assert (_offspring("residual", n, 2000) >= lo).all()
    # the bound is not vacuous: multinomial resampling breaks it
    multi = _offspring("multinomial", n, 2000)
    assert not ((multi >= lo) & (multi <= hi)).all()


def test_resampling_rejects_bad_weights():
    rng = np.random.default_rng(0)
    for bad in ([0.5, -0.1, 0.6], [np.nan, 1.0], [0.0, 0.0], [], [[0.5, 0.5]]):
        for name in RESAMPLERS:
            with pytest.raises(ValueError, match="weights"):
                RESAMPLERS[name](rng, np.array(bad, dtype=float), 3)
    with pytest.raises(ValueError, match="n must be"):
        RESAMPLERS["systematic"](rng, np.ones(3), -1)
    # unnormalised weights are fine and the caller's array is not modified
    w = np.array([2.0, 0.0, 6.0])
    idx = RESAMPLERS["residual"](rng, w, 4)
    assert np.array_equal(np.bincount(idx, minlength=3), [1, 0, 3])
    assert np.array_equal(w, [2.0, 0.0, 6.0])


def test_effective_sample_size():
    assert effective_sample_size(np.zeros(50)) == pytest.approx(50.0)
    assert effective_sample_size(np.array([0.0, -np.inf, -np.inf])) == pytest.approx(1.0)
    lw = np.log(np.array([0.5, 0.25, 0.25]))
    assert effective_sample_size(lw - 900.0) == pytest.approx(1 / (0.25 + 2 * 0.0625))


# ---- construction ----------------------------------------------------------------------------
def _start():
    return Snapshot([1300, 1400, 0.0], BALLS, 0)


@pytest.mark.parametrize(("options", "name"), [
    ({"n_particles": 0}, "n_particles"), ({"n_particles": 2.5}, "n_particles"),
    ({"n_particles": True}, "n_particles"), ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"),
    ({"seed": 1, "rng": np.random.default_rng(1)}, "seed and rng"), ({"rng": 3}, "rng"),
    ({"resampling": "sytematic"}, "resampling"), ({"ess_threshold": 1.5}, "ess_threshold"),
    ({"ess_threshold": float("nan")}, "ess_threshold"), ({"rao_blackwellised": 1},
                                                         "rao_blackwellised"),
    ({"rao_blackwellised": True, "balance_static": True}, "balance_static"),
    ({"balance_static": "yes"}, "balance_static"),
])
def test_bad_parameters_are_named(options, name):
    with pytest.raises(ValueError, match=name):
        ParticleEngine(Woodward2009(), _start(), **options)


def test_unknown_scheme_lists_the_valid_ones():
    with pytest.raises(ValueError, match="multinomial, residual, stratified, systematic"):
        ParticleEngine(Woodward2009(), _start(), resampling="optimal")


def test_registry_and_defaults():
    assert ENGINES["particles"] is ParticleEngine
    eng = ENGINES["particles"](Woodward2009(), _start(), n_particles=None, seed=None)
    assert eng.n_particles == DEFAULT_N_PARTICLES == 2000
    assert eng.balance_static and not eng.rao_blackwellised
    post = eng.posterior()
    np.testing.assert_allclose(post.static_probs(), np.full(9, 1 / 9), rtol=1e-12)
    with pytest.raises(ValueError, match="no signal"):
        post.latest_type_probs()


# ---- accuracy against the exact engine -------------------------------------------------------
@pytest.mark.parametrize(("n_balls", "seed"), SESSIONS)
def test_agrees_with_collapsed_at_every_step(n_balls, seed):
    model, start, signals = _session(n_balls, seed)
    assert min_ancestor_mass(model, start, signals) >= 0.1
    n = 20_000
    tvs, pf, exact = _worst_tv(model, start, signals, n_particles=n, seed=seed)
    assert len(tvs) == 8 and pf.n_signals == 8  # 4 rejected signals
    assert max(tvs) <= _tol(model, n)
    assert pf.n_resampled >= 1
    pe, pp = exact.posterior(), pf.posterior()
    np.testing.assert_allclose(pp.absorbing_probs(), pe.absorbing_probs(), atol=_tol(model, n))
    s, p = pe.most_probable_static()
    if p >= 0.9:  # the exact posterior is decisive: the same task is learned
        te, tp = model.learned_task(pe, exact.context), model.learned_task(pp, pf.context)
        assert (te.mov, te.wrt) == (tp.mov, tp.wrt)
        assert (te.distance_mm is None) == (tp.distance_mm is None)
        if te.distance_mm is not None:
            assert tp.distance_mm == pytest.approx(te.distance_mm, rel=0.02)


@pytest.mark.parametrize("scheme", sorted(RESAMPLERS))
def test_every_resampling_scheme_is_accurate(scheme):
    model, start, signals = _session(3, 27)
    n = 20_000
    # resample after every signal so that the scheme matters
    tvs, pf, _ = _worst_tv(model, start, signals, n_particles=n, seed=4, resampling=scheme,
                           ess_threshold=1.0)
    assert pf.n_resampled == pf.n_signals == 8
    assert max(tvs) <= _tol(model, n)


def test_error_shrinks_with_more_particles():
    mean_tv = {}
    for n in (1000, 20_000):
        tvs = []
        for n_balls, seed in SESSIONS[1:]:
            model, start, signals = _session(n_balls, seed)
            for rep in range(4):
                tvs += _worst_tv(model, start, signals, n_particles=n, seed=100 + rep)[0]
        mean_tv[n] = float(np.mean(tvs))
    # Monte Carlo error ~ 1/sqrt(N): a factor ~4.5 expected from 1k to 20k
    assert mean_tv[1000] > 2.0 * mean_tv[20_000]


def test_rao_blackwellised_variant_agrees_where_keys_do_not_depend_on_the_static():
    model, start, signals = _session(2, 7)
    n = 20_000
    tvs, pf, _ = _worst_tv(model, start, signals, n_particles=n, seed=2, rao_blackwellised=True)
    assert pf.rao_blackwellised and len(tvs) == 8
    assert max(tvs) <= _tol(model, n)


def test_balanced_resampling_keeps_the_paper_session_right():
    """Textbook SIR loses (Mov=1, WRT=2) on the paper's own session; balance_static does not.

    After signal 6 the exact posterior of the right pair is ~1e-6; signal 7 makes it 0.998.
    """
    session = read_session(EXAMPLE)
    model = Woodward2009.for_balls(session.header.n_balls)
    signals = [ev.snapshot for ev in session.signals(kind=None)]
    learned = {}
    for balance in (False, True):
        tvs, pf, exact = _worst_tv(model, session.start, signals, n_particles=20_000, seed=1,
                                   balance_static=balance)
        task = model.learned_task(pf.posterior(), pf.context)
        learned[balance] = (task.mov, task.wrt)
        if balance:
            assert max(tvs) <= _tol(model, 20_000)
    assert learned == {False: (1, 3), True: (1, 2)}


def test_documented_limit_a_merge_class_needed_later_was_almost_impossible():
    """Key resurrection: the filter cannot follow the exact posterior (module docstring)."""
    model, start, signals = _session(3, 0)
    assert min_ancestor_mass(model, start, signals) < 1e-15
    tvs, _, _ = _worst_tv(model, start, signals, n_particles=20_000, seed=0)
    assert max(tvs) > 0.5


# ---- inconsistent evidence, determinism, snapshots -------------------------------------------
def _held(ball: int) -> Snapshot:
    return Snapshot([600, 800, math.pi] if ball == 1 else [2100, 900, 0.0], BALLS, ball)


@pytest.mark.parametrize("rb", [False, True])
def test_inconsistent_evidence_changes_nothing(rb):
    model = Woodward2009()
    eng = ParticleEngine(model, _start(), n_particles=3000, seed=5, rao_blackwellised=rb)
    twin = ParticleEngine(model, _start(), n_particles=3000, seed=5, rao_blackwellised=rb)
    for e in (eng, twin):
        e.update(_held(1))
        e.update(_held(1))
    before = eng.posterior()
    state = eng.rng.bit_generator.state
    # H_{i-1} = Mov forces H_i = Mov: holding ball 2 now is impossible under every hypothesis
    with pytest.raises(InconsistentEvidence) as err:
        eng.update(_held(2))
    assert err.value.signal_index == 3
    after = eng.posterior()
    assert eng.n_signals == 2 and eng.log_evidence == before.log_evidence
    assert eng.rng.bit_generator.state == state  # nothing was drawn
    np.testing.assert_array_equal(after.static_log_probs(), before.static_log_probs())
    np.testing.assert_array_equal(after.latest_type_probs(), before.latest_type_probs())
    np.testing.assert_array_equal(after.absorbing_probs(), before.absorbing_probs())
    # the rejected signal leaves no trace: the engine goes on exactly like its twin
    for e in (eng, twin):
        e.update(_held(1))
    np.testing.assert_array_equal(eng.posterior().static_log_probs(),
                                  twin.posterior().static_log_probs())
    a = eng.posterior().sample(np.random.default_rng(0), 50)
    b = twin.posterior().sample(np.random.default_rng(0), 50)
    np.testing.assert_array_equal(a.types, b.types)


@pytest.mark.parametrize("rb", [False, True])
def test_same_seed_same_results(rb):
    model, start, signals = _session(3, 27)

    def run(**options):
        eng = ParticleEngine(model, start, n_particles=2000, rao_blackwellised=rb, **options)
        for snap in signals:
            try:
                eng.update(snap)
            except InconsistentEvidence:
                pass
        smp = eng.posterior().sample(np.random.default_rng(9), 200)
        return eng.posterior().static_log_probs(), eng.log_evidence, smp.static, smp.types

    first, again = run(seed=11), run(rng=np.random.default_rng(11))
    for x, y in zip(first, again, strict=True):
        np.testing.assert_array_equal(x, y)
    other = run(seed=12)
    assert not np.array_equal(first[0], other[0])


def test_posterior_is_a_snapshot():
    model, start, signals = _session(3, 27)
    eng = ParticleEngine(model, start, n_particles=500, seed=3, ess_threshold=1.0)
    accepted = 0
    for snap in signals:
        try:
            eng.update(snap)
            accepted += 1
        except InconsistentEvidence:
            continue
        if accepted == 3:
            post = eng.posterior()
            frozen = (post.static_log_probs(), post.absorbing_probs(),
                      post.sample(np.random.default_rng(1), 300))
    assert eng.n_signals == 8
    eng._history.prune()
    np.testing.assert_array_equal(post.static_log_probs(), frozen[0])
    np.testing.assert_array_equal(post.absorbing_probs(), frozen[1])
    again = post.sample(np.random.default_rng(1), 300)
    np.testing.assert_array_equal(again.static, frozen[2].static)
    np.testing.assert_array_equal(again.types, frozen[2].types)


def _enumerated(eng: EnumerateEngine) -> dict[tuple, float]:
    post = eng.posterior()
    p = np.exp(post._log_w)
    return {(int(s), tuple(h)): w for s, h, w in zip(post._static, post._history.tolist(), p,
                                                     strict=True) if w > 0}


@pytest.mark.parametrize("rb", [False, True])
def test_samples_are_possible_full_histories(rb):
    model, start, signals = _session(3, 2, n=6)
    exact = EnumerateEngine(model, start)
    pf = ParticleEngine(model, start, n_particles=5000, seed=8, rao_blackwellised=rb)
    for snap in signals:
        try:
            exact.update(snap)
        except InconsistentEvidence:
            with pytest.raises(InconsistentEvidence):
                pf.update(snap)
            continue
        pf.update(snap)
    m = pf.n_signals
    assert m == exact.n_signals >= 3
    possible = _enumerated(exact)
    post = pf.posterior()
    size = 20_000
    smp = post.sample(np.random.default_rng(4), size)
    assert smp.static.shape == (size,) and smp.types.shape == (size, m)
    assert smp.types.dtype == np.int8
    a = model.absorbing_type
    is_a = smp.types == a
    first = np.where(is_a.any(axis=1), is_a.argmax(axis=1), m)
    assert (is_a == (np.arange(m)[None, :] >= first[:, None])).all()  # absorbing stays absorbing
    for s, h in {(int(s), tuple(h)) for s, h in zip(smp.static, smp.types.tolist(),
                                                      strict=True)}:
        assert (s, h) in possible  # never an impossible hypothesis
    # samples follow the particle posterior they come from
    freq = np.bincount(smp.static, minlength=model.static_values.shape[0]) / size
    assert tv(freq, post.static_probs()) < 0.02
    np.testing.assert_allclose(is_a.mean(axis=0), post.absorbing_probs(), atol=0.02)


def test_genealogy_matches_a_dense_history():
    """Pruned path storage against the (N, m) int8 array it replaces."""
    rng = np.random.default_rng(0)
    for trial in range(30):
        n, a = int(rng.integers(1, 40)), (None, 0, 2)[trial % 3]
        n_types = (3, 6)[trial % 2]  # 2-bit packed, or one byte per type
        gen, dense, snaps = _Genealogy(n, a), np.zeros((n, 0), dtype=np.int8), []
        p_a = rng.random()
        for _ in range(int(rng.integers(1, 150))):
            types = np.where(rng.random(n) < p_a, 0 if a is None else a,
                             rng.integers(0, n_types, n)).astype(np.int8)
            dense = np.column_stack([dense, types]).astype(np.int8)
            u = rng.random()
            idx = None
            if u < 0.5:
                idx = RESAMPLERS["systematic"](rng, rng.random(n) ** 4, n)
            elif u < 0.6:
                idx = np.arange(n)
            if idx is not None:
                dense = dense[idx]
            gen.append(types, idx)
            if rng.random() < 0.1:
                gen.prune()
            if rng.random() < 0.1:
                snaps.append((gen.snapshot(), dense.copy()))
            pick = rng.integers(0, n, 5)
            np.testing.assert_array_equal(gen.snapshot().histories(pick), dense[pick])
        for snap, d in snaps:
            np.testing.assert_array_equal(snap.histories(np.arange(n)), d)


def test_histories_stay_compact_on_a_long_session():
    """300 signals with ball 1 held near ball 2: the absorbing type costs nothing to store."""
    rng = np.random.default_rng(3)
    balls = np.array(BALLS)
    n = 2000
    eng = ParticleEngine(Woodward2009(), Snapshot([1300, 1400, 0], balls, 0), n_particles=n,
                         seed=1)
    eng.update(Snapshot([560, 800, math.pi], balls, 0))
    for _ in range(300):
        xy = balls[1] + rng.normal(0, 300, 2)
        heading = rng.uniform(-math.pi, math.pi)
        b = balls.copy()
        b[0] = xy + 100 * np.array([math.cos(heading), math.sin(heading)])
        eng.update(Snapshot([*xy, heading], b, 1))
    assert eng.history_nbytes / n < 20  # a dense int8 history would take 301 bytes
    post = eng.posterior()
    assert post.marginal("mov")[1] == pytest.approx(1.0, abs=1e-9)
    smp = post.sample(np.random.default_rng(0), 100)
    assert smp.types.shape == (100, 301)
    assert (smp.types[:, 2:] == Woodward2009.absorbing_type).all()


# ---- the command line --------------------------------------------------------------------------
def _infer(capsys, *extra):
    code = main(["infer", str(EXAMPLE), "--json", *extra])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def test_cli_particles_close_to_collapsed(capsys):
    exact = _infer(capsys, "--engine", "collapsed")
    pf = _infer(capsys, "--engine", "particles", "--particles", "5000", "--seed", "1")
    assert pf["engine"] == "particles"
    assert len(pf["signals"]) == len(exact["signals"]) == 9
    for se, sp in zip(exact["signals"], pf["signals"], strict=True):
        assert se["accepted"] and sp["accepted"]
        for key in ("mov", "wrt", "type"):
            assert tv(se[key], sp[key]) <= 0.02
    le, lp = exact["learned"], pf["learned"]
    assert (lp["mov"], lp["wrt"]) == (le["mov"], le["wrt"]) == (1, 2)
    assert lp["distance_mm"] == pytest.approx(le["distance_mm"], abs=5.0)
    # same seed, same output; without --particles the default N
    assert _infer(capsys, "--engine", "particles", "--particles", "5000", "--seed", "1") == pf
    default = _infer(capsys, "--engine", "particles", "--seed", "2")
    assert default["engine"] == "particles" and len(default["signals"]) == 9
