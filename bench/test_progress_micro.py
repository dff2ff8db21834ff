"""Micro-benchmarks of the ``progress`` model's hot calls (pytest-benchmark; `make bench`).

One recorded session of the paper's task (shaping teacher, seed 3, the default ``progress``
model with its ``info`` selector) is replayed into a ``collapsed`` engine up to a point in
the middle of teaching; from there each benchmark times one call:

- ``Engine.watch`` of the next recorded state (the per-frame silence update),
- ``Engine.update`` of the next press,
- ``InfoSelector.select`` at that state (one decision: every candidate behaviour forecast and
  scored by mutual information).

``watch`` and ``update`` change the engine, so every round runs on a fresh copy made
untimed (the model itself is shared, not copied). ``select`` leaves the engine as it is.
Grid sizes: the default grid (S = 28,674 static hypotheses) and a coarse and a fine one,
to see the growth with S side by side. No assertions on time.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from bayesteach.benchmark import HABIT_GRIDS, PROGRESS_TASK
from bayesteach.inference import ENGINES
from bayesteach.models import Progress, ProgressParams
from bayesteach.session import SignalEvent, StateEvent
from bayesteach.teaching import TEACHERS, Task, simulate
from bayesteach.teaching.actions import InfoSelector

GRIDS = {"S=7290": (100.0, "default"), "S=28674": (25.0, "default"),
         "S=56862": (12.5, "default")}


@pytest.fixture(scope="module")
def session():
    task = Task(*PROGRESS_TASK)
    res = simulate(task, TEACHERS["shaping"](task, np.random.default_rng(3)), 3,
                   model="progress")
    return res.session


def _replayed(model: Progress, session, kind: type):
    """An engine fed the session up to the first event of ``kind`` after the middle press;
    returns ``(engine, that event)``."""
    presses = [i for i, e in enumerate(session.events) if isinstance(e, SignalEvent)]
    mid = presses[len(presses) // 2]
    eng = ENGINES["collapsed"](model, session.start)
    for i, ev in enumerate(session.events):
        if i > mid and isinstance(ev, kind):
            return eng, ev
        if isinstance(ev, StateEvent):
            eng.watch(ev)
        elif isinstance(ev, SignalEvent):
            eng.update(ev)
    raise AssertionError(f"no {kind.__name__} after the middle press")


def _fresh(eng, model):
    return copy.deepcopy(eng, {id(model): model})


def _model(grid: str) -> Progress:
    step, habits = GRIDS[grid]
    return Progress(ProgressParams(sep_step_mm=step, **HABIT_GRIDS[habits]))


@pytest.mark.parametrize("grid", list(GRIDS))
def test_progress_watch(benchmark, session, grid):
    model = _model(grid)
    eng, ev = _replayed(model, session, StateEvent)
    benchmark.pedantic(lambda e: e.watch(ev), setup=lambda: ((_fresh(eng, model),), {}),
                       rounds=100)


@pytest.mark.parametrize("grid", list(GRIDS))
def test_progress_update(benchmark, session, grid):
    model = _model(grid)
    eng, ev = _replayed(model, session, SignalEvent)
    benchmark.pedantic(lambda e: e.update(ev), setup=lambda: ((_fresh(eng, model),), {}),
                       rounds=50)


@pytest.mark.parametrize("grid", list(GRIDS))
def test_progress_select(benchmark, session, grid):
    model = _model(grid)
    eng, ev = _replayed(model, session, StateEvent)
    sel, rng = InfoSelector(), np.random.default_rng(0)
    post = eng.posterior()
    benchmark.pedantic(sel.select, args=(post, model, eng.context, ev.snapshot, rng),
                       rounds=20)
