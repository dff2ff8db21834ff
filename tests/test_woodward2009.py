"""The woodward2009 model: a hand-checked golden case, the literal reference, edge cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesteach.inference import ENGINES, InconsistentEvidence
from bayesteach.models import Woodward2009, Woodward2009Params
from bayesteach.models.woodward2009 import ramp
from bayesteach.snapshot import Snapshot
from reference_woodward import reference_run
from sessions import as_dict, random_session

EXACT_ENGINES = ("enumerate", "collapsed")


def _phi(z):
    return math.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)


def _Phi(z):
    return 0.5 * math.erfc(-z / math.sqrt(2))


# Two balls; the robot at the origin facing ball 1 (1000 mm ahead); ball 2 at 90° left,
# 1000 mm away; nothing held; the signal arrives before anything moved.
START = Snapshot([0.0, 0.0, 0.0], [[1000.0, 0.0], [0.0, 1000.0]], 0)


def golden_by_hand():
    """Posterior after one signal at START, derived on paper (see comments)."""
    sig_a = math.radians(20)
    mass = math.erf(math.pi / (sig_a * math.sqrt(2)))
    u = 1 / (2 * math.pi)                                # Θ uniform density
    q = _phi(0) / 500 / _Phi(1000 / 500)                 # D(j) = D_prev(j): N(x; x, 500)
    c = _phi(1.0) / 30 / _Phi(970 / 30)                  # D(rel) = 1000 ~ N(970, 30)
    a1 = _phi(0) / sig_a / mass                          # Θ(1) = 0 under N(0, 20°)
    a2 = _phi((math.pi / 2) / sig_a) / sig_a / mass      # Θ(2) = 90° under N(0, 20°)
    pf_near = 0.6 - 0.599 / 2000 * 1000                  # Mov = 0: d = D(WRT) = 1000
    pf_far = 0.001                                       # d = 1000 + 1000√2 > 2000: p_min
    h = 1 - 0.001                                        # p(H = 0) = 1 - f(1000) = 0.999
    # common factors u*q dropped; each row: (final, attention, distance)
    w = {
        (0, 1): (pf_near * u * q, (1 - pf_near) / 2 * a1 * q, (1 - pf_near) / 2 * u * c),
        (0, 2): (pf_near * u * q, (1 - pf_near) / 2 * a2 * q, (1 - pf_near) / 2 * u * c),
        (1, 2): (0.0, (1 - pf_far) / 2 * h * a1 * q, (1 - pf_far) / 2 * h * u * c),
        (2, 1): (0.0, (1 - pf_far) / 2 * h * a2 * q, (1 - pf_far) / 2 * h * u * c),
    }
    z = sum(sum(v) for v in w.values())
    static = {k: sum(v) / z for k, v in w.items()}
    types = [sum(v[t] for v in w.values()) / z for t in range(3)]
    return static, types


@pytest.mark.parametrize("engine", ["enumerate", "collapsed"])
def test_golden_one_signal_by_hand(engine):
    model = Woodward2009(Woodward2009Params(n_balls=2))
    eng = ENGINES[engine](model, START)
    eng.update(START)
    post = eng.posterior()
    static, types = golden_by_hand()
    got = dict(zip(map(tuple, model.static_values.tolist()), post.static_probs(), strict=True))
    for k, v in static.items():
        assert got[k] == pytest.approx(v, rel=1e-12, abs=1e-15)
    np.testing.assert_allclose(post.latest_type_probs(), types, rtol=1e-12)
    # the same numbers, written out, so a change in the hand derivation shows too
    # (by hand: weights x1e4 of 8.14, 4.88, 11.06, 6.41 for (0,1), (0,2), (1,2), (2,1))
    assert post.marginal("mov")[0] == pytest.approx(0.4271, abs=1e-4)
    assert post.type_marginal()["attention"] == pytest.approx(0.2597, abs=1e-4)
    assert post.type_marginal()["final"] == pytest.approx(0.0256, abs=1e-4)


def test_ramp_matches_formula():
    d = np.array([0.0, 250.0, 500.0, 1e6])
    np.testing.assert_allclose(ramp(d, 0.001, 0.8, 500), [0.8, 0.4005, 0.001, 0.001])


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n_balls", [2, 3])
def test_engines_match_literal_reference(seed, n_balls):
    rng = np.random.default_rng(seed)
    params = Woodward2009Params(n_balls=n_balls)
    start, signals = random_session(rng, n_balls, 4)
    ref = reference_run(as_dict(start), [as_dict(s) for s in signals], params)
    model = Woodward2009(params)
    for name in EXACT_ENGINES:
        eng = ENGINES[name](model, start)
        for snap, r in zip(signals, ref, strict=True):
            if r is None:
                with pytest.raises(InconsistentEvidence):
                    eng.update(snap)
                continue
            eng.update(snap)
            post = eng.posterior()
            want = [r["static"][tuple(v)] for v in model.static_values.tolist()]
            np.testing.assert_allclose(post.static_probs(), want, rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(
                post.latest_type_probs(), [r["latest"][t] for t in model.type_names],
                rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(post.absorbing_probs(), r["final"], rtol=1e-9,
                                       atol=1e-12)


def test_robot_as_mov_holds_nothing():
    """Mov = 0: a signal while the robot holds a ball rules out every Mov = 0 hypothesis."""
    model = Woodward2009()
    start = Snapshot([1300, 1400, 0], [[500, 800], [2200, 900], [1500, 2400]], 0)
    eng = ENGINES["collapsed"](model, start)
    eng.update(Snapshot([1250, 1400, math.pi], [[500, 800], [2200, 900], [1500, 2400]], 0))
    assert eng.posterior().marginal("mov")[0] > 0
    eng.update(Snapshot([600, 800, math.pi], [[500, 800], [2200, 900], [1500, 2400]], 1))
    post = eng.posterior()
    assert post.marginal("mov")[0] == 0.0
    assert post.marginal("mov")[1] == pytest.approx(1.0)


def test_robot_as_mov_is_learnable():
    """Teaching 'the robot goes to 400 mm from ball 2' with no ball held converges on Mov = 0."""
    model = Woodward2009()
    balls = [[500, 800], [2200, 900], [1500, 2400]]
    eng = ENGINES["collapsed"](model, Snapshot([1300, 1400, 0], balls, 0))
    ball2 = np.array(balls[1], dtype=float)
    for r in (900, 700, 500, 400, 400, 400, 400):
        eng.update(Snapshot([ball2[0] - r, ball2[1], 0.0], balls, 0))
    task = model.learned_task(eng.posterior(), eng.context)
    assert (task.mov, task.wrt) == (0, 2)
    assert 400 <= task.distance_mm < 450  # the final weights lean on the 400 mm presses


def test_inconsistent_signal_leaves_posterior_untouched():
    model = Woodward2009()
    start = Snapshot([1300, 1400, 0], [[500, 800], [2200, 900], [1500, 2400]], 0)
    held1 = Snapshot([600, 800, math.pi], [[500, 800], [2200, 900], [1500, 2400]], 1)
    held2 = Snapshot([2100, 900, 0], [[500, 800], [2200, 900], [1500, 2400]], 2)
    for name in EXACT_ENGINES:
        eng = ENGINES[name](model, start)
        eng.update(held1)
        eng.update(held1)  # H_{i-1} = Mov now forces H_i = Mov for every live hypothesis
        before = eng.posterior()
        ev = eng.log_evidence
        with pytest.raises(InconsistentEvidence, match="inconsistent evidence"):
            eng.update(held2)
        after = eng.posterior()
        assert eng.n_signals == 2 and eng.log_evidence == ev
        np.testing.assert_array_equal(before.static_probs(), after.static_probs())
        np.testing.assert_array_equal(before.absorbing_probs(), after.absorbing_probs())
        eng.update(held1)  # and the next signal is measured against the last accepted one
        assert eng.n_signals == 3


def test_params_validation_names_the_parameter():
    with pytest.raises(ValueError, match="n_balls"):
        Woodward2009Params(n_balls=1)
    with pytest.raises(ValueError, match="hold_p_min"):
        Woodward2009Params(hold_p_min=0.9)
    with pytest.raises(ValueError, match="default_sigma_mm"):
        Woodward2009Params(default_sigma_mm=0)
    with pytest.raises(ValueError, match="final_sigma0_mm"):
        Woodward2009Params(final_sigma0_mm=float("nan"))


def test_wrong_ball_count_is_a_clear_error():
    model = Woodward2009()
    with pytest.raises(ValueError, match="3 balls but the snapshot has 2"):
        ENGINES["collapsed"](model, START)


def test_learned_distance_is_null_without_final_evidence():
    model = Woodward2009()
    start = Snapshot([1300, 1400, 0], [[500, 800], [2200, 900], [1500, 2400]], 0)
    eng = ENGINES["collapsed"](model, start)
    eng.update(Snapshot([1300, 1400, math.atan2(-600, -800)], start.balls, 0))
    task = model.learned_task(eng.posterior(), eng.context)
    assert task.distance_mm is None
