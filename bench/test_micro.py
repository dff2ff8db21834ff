"""Micro-benchmarks of the hot functions (pytest-benchmark; run by `make bench`).

No assertions on time: the numbers are for comparison within one run. Engine updates run on
a freshly copied engine each round (copy untimed), so their caches are cold and the times are
above the steady-state rows of ``bayesteach bench``, which times consecutive updates.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from bayesteach.benchmark import holding_session
from bayesteach.inference import ENGINES
from bayesteach.models import Woodward2009
from bayesteach.world import controller as C
from bayesteach.world.physics import Action, WorldParams, initial, transition

MODEL = Woodward2009()


def _update(benchmark, eng, nxt, rounds: int = 200) -> None:
    """Time ``eng.update(nxt)`` alone: every round updates a fresh copy made untimed."""
    benchmark.pedantic(lambda e: e.update(nxt), setup=lambda: ((copy.deepcopy(eng),), {}),
                       rounds=rounds)


def _engine_at(name: str, n: int, **opts):
    start, signals = holding_session(n + 1, np.random.default_rng(0))
    eng = ENGINES[name](MODEL, start, **opts)
    for s in signals[:n]:
        eng.update(s)
    return eng, signals[n]


@pytest.mark.parametrize("n", [12, 1000])
def test_collapsed_update(benchmark, n):
    eng, nxt = _engine_at("collapsed", n)
    _update(benchmark, eng, nxt)


@pytest.mark.parametrize("n", [1000])
def test_model_prepare(benchmark, n):
    eng, nxt = _engine_at("collapsed", n)
    benchmark(MODEL.prepare, eng.context, nxt)


def test_enumerate_update_n8(benchmark):
    eng, nxt = _engine_at("enumerate", 8)
    _update(benchmark, eng, nxt, rounds=30)


def test_particles_update_2000(benchmark):
    eng, nxt = _engine_at("particles", 100, n_particles=2000, seed=1)
    _update(benchmark, eng, nxt)


def test_physics_transition(benchmark):
    p = WorldParams()
    s = initial(p, np.random.default_rng(0))
    benchmark(transition, s, Action(speed=200.0, turn=0.5), p)


def test_controller_plan(benchmark):
    p = WorldParams()
    s = initial(p, np.random.default_rng(0))
    benchmark(C.plan, s, C.Capture(1), p)
