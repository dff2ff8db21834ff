"""Toy task models for the conformance suite: small, exact, and hand-checkable.

Observations are plain floats (a position on a line); ``x >= 100`` is a signal (or watched
state) that no hypothesis explains. Watched states are floats too, or None (nothing to
weigh).

* :class:`AbsorbingToy`: 3 goals, types (final, step, pause), final absorbing; the final
  factor after a first final at signal ``k`` depends on the mean of the signals since ``k``
  (the merge key).
* :class:`OpenToy`: a 2 x 2 static grid, types (near, far, noise), no absorbing type; some
  static hypotheses are ruled out by some signals.
* :class:`WatchingToy`: :class:`AbsorbingToy` that also reads the watched trajectory, by
  merge key; the last watched state moves the "step" prediction.
* :class:`OpenWatchingToy`: :class:`OpenToy` reading the watched trajectory.
* :class:`BrokenToy`: :class:`WatchingToy` with one deliberate flaw, for showing that the
  checks fail.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bayesteach.inference import CollapsedEngine
from bayesteach.models.base import LearnedTask

POISON = 150.0
_HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)


def log_normal(x: float, mu: np.ndarray, sigma: float) -> np.ndarray:
    z = (x - np.asarray(mu, dtype=np.float64)) / sigma
    return -0.5 * z * z - _HALF_LOG_2PI - math.log(sigma)


@dataclass(eq=False)
class ToyContext:
    prev: float
    xs: list[float] = field(default_factory=list)
    last_watch: float | None = None
    n_watch: int = 0


@dataclass(frozen=True, eq=False)
class ToyStep:
    x: float
    open: np.ndarray       # (S, T)
    absorbed: np.ndarray   # (S, m + 1), column 0 unused


@dataclass(frozen=True, eq=False)
class ToyWatch:
    y: float
    table: np.ndarray      # (S, m + 1) or (S, 1)


class _Readout:
    name = "toy"
    signal_kinds = frozenset({"reward"})
    default_selector = "sample"

    def learned_task(self, posterior: Any, context: Any) -> LearnedTask:
        s, p = posterior.most_probable_static()
        return LearnedTask(mov=int(self.static_values[s, 0]), wrt=1, distance_mm=None,
                           probability=p)

    def describe(self, lt: LearnedTask) -> str:
        return f"goal {lt.mov}"

    def value_label(self, name: str, value: int) -> str:
        if name not in self.static_names:
            raise KeyError(name)
        return f"{name} = {value}"


class AbsorbingToy(_Readout):
    """Three goals on a line; a final signal is absorbing (merge key: the first final)."""

    name = "toy-absorbing"
    static_names = ("goal",)
    task_names = ("goal",)
    static_values = np.array([[0], [1], [2]])
    type_names = ("final", "step", "pause")
    absorbing_type = 0
    goals = np.array([0.0, 2.0, 4.0])
    prior = np.array([0.5, 0.3, 0.2])

    def log_prior(self) -> np.ndarray:
        return np.log(self.prior)

    def start(self, observation: Any) -> ToyContext:
        return ToyContext(prev=float(observation))

    def _step_mean(self, ctx: ToyContext) -> float:
        return ctx.prev + 0.5

    def prepare(self, context: ToyContext, observation: Any) -> ToyStep:
        x = float(observation)
        g, m = self.goals, len(context.xs)
        if x >= 100:  # explained by nothing
            return ToyStep(x, np.full((g.size, 3), -np.inf), np.full((g.size, m + 1), -np.inf))
        # p(T = final | s): likelier near the goal
        p_final = np.where(np.abs(context.prev - g) < 1.5, 0.7, 0.2)
        inside = np.abs(x - g) <= 3.0            # final lands within 3 of the goal
        lf = np.where(inside, log_normal(x, g, 1.0), -np.inf)
        open_ = np.empty((g.size, 3))
        open_[:, 0] = np.log(p_final) + lf
        open_[:, 1] = np.log1p(-p_final) + math.log(0.5) + log_normal(x, self._step_mean(context),
                                                                      2.0)
        open_[:, 2] = np.log1p(-p_final) + math.log(0.5) + log_normal(x, context.prev, 0.3)
        absorbed = np.full((g.size, m + 1), np.nan)
        for k in range(1, m + 1):                # after a first final at k: near the finals
            mu = float(np.mean(context.xs[k - 1:]))
            absorbed[:, k] = np.where(inside, log_normal(x, mu, 0.5), -np.inf)
        return ToyStep(x, open_, absorbed)

    def log_open(self, step: ToyStep, static: np.ndarray) -> np.ndarray:
        return step.open[static]

    def log_absorbed(self, step: ToyStep, static: np.ndarray, key: np.ndarray) -> np.ndarray:
        return step.absorbed[static, key]

    def accept(self, context: ToyContext, step: ToyStep) -> None:
        context.xs.append(step.x)
        context.prev = step.x


class WatchingToy(AbsorbingToy):
    """:class:`AbsorbingToy` that weighs watched states by static and merge key."""

    name = "toy-watching"

    def _step_mean(self, ctx: ToyContext) -> float:
        return (ctx.prev if ctx.last_watch is None else ctx.last_watch) + 0.5

    def prepare_watch(self, context: ToyContext, observation: Any) -> ToyWatch | None:
        if observation is None:
            return None
        y, m = float(observation), len(context.xs)
        table = np.empty((self.goals.size, m + 1))
        if y >= 100:
            table[:] = -np.inf
            return ToyWatch(y, table)
        table[:, 0] = log_normal(y, self.goals, 3.0)        # still open: near the goal
        for k in range(1, m + 1):                          # absorbed: near the finals
            table[:, k] = log_normal(y, float(np.mean(context.xs[k - 1:])), 1.0)
        return ToyWatch(y, table)

    def log_watch(self, step: ToyWatch, static: np.ndarray, key: np.ndarray) -> np.ndarray:
        return step.table[static, key]

    def accept_watch(self, context: ToyContext, step: ToyWatch) -> None:
        context.last_watch = step.y
        context.n_watch += 1


class OpenToy(_Readout):
    """A 2 x 2 grid of static hypotheses and three press types, none absorbing."""

    name = "toy-open"
    static_names = ("a", "b")
    task_names = ("a", "b")
    static_values = np.array([[0, 0], [0, 1], [1, 0], [1, 1]])
    type_names = ("near", "far", "noise")
    absorbing_type = None
    base = np.array([0.0, 2.0, 1.0, 3.0])
    prior = np.array([0.4, 0.3, 0.2, 0.1])

    def log_prior(self) -> np.ndarray:
        return np.log(self.prior)

    def start(self, observation: Any) -> ToyContext:
        return ToyContext(prev=float(observation))

    def _centre(self, context: ToyContext) -> np.ndarray:
        return 0.5 * context.prev + self.base

    def prepare(self, context: ToyContext, observation: Any) -> ToyStep:
        x, n_s = float(observation), self.base.size
        out = np.full((n_s, 3), -np.inf)
        if x < 100:
            c = self._centre(context)
            out[:, 0] = np.where(np.abs(x - c) <= 2.0, log_normal(x, c, 1.0), -np.inf)
            out[:, 1] = np.where((x > c + 1) & (x < c + 11), math.log(1 / 20), -np.inf)
            # only a = 0 teachers make mistakes: a = 1 can be ruled out
            out[:, 2] = np.where(self.static_values[:, 0] == 0, math.log(1e-3), -np.inf)
        return ToyStep(x, out, np.empty((n_s, 0)))

    def log_open(self, step: ToyStep, static: np.ndarray) -> np.ndarray:
        return step.open[static]

    def log_absorbed(self, step: ToyStep, static: np.ndarray, key: np.ndarray) -> np.ndarray:
        raise ValueError("OpenToy has no absorbing type")

    def accept(self, context: ToyContext, step: ToyStep) -> None:
        context.xs.append(step.x)
        context.prev = step.x


class OpenWatchingToy(OpenToy):
    """:class:`OpenToy` weighing watched states by static hypothesis (the key is always 0)."""

    name = "toy-open-watching"

    def _centre(self, context: ToyContext) -> np.ndarray:
        prev = context.prev if context.last_watch is None else context.last_watch
        return 0.5 * prev + self.base

    def prepare_watch(self, context: ToyContext, observation: Any) -> ToyWatch | None:
        if observation is None:
            return None
        y = float(observation)
        if y >= 100:
            return ToyWatch(y, np.full((self.base.size, 1), -np.inf))
        return ToyWatch(y, log_normal(y, self._centre(context), 2.0)[:, None])

    def log_watch(self, step: ToyWatch, static: np.ndarray, key: np.ndarray) -> np.ndarray:
        return np.broadcast_to(step.table[static, 0], np.broadcast_shapes(np.shape(static),
                                                                         np.shape(key)))

    def accept_watch(self, context: ToyContext, step: ToyWatch) -> None:
        context.last_watch = step.y
        context.n_watch += 1


FLAWS = ("prior", "mutating_prepare", "mutating_prepare_watch", "batch", "shape", "nan",
         "dtype", "half_watch")


class BrokenToy(WatchingToy):
    """:class:`WatchingToy` with one deliberate flaw, named by ``flaw`` (one of FLAWS)."""

    name = "toy-broken"

    def __init__(self, flaw: str) -> None:
        if flaw not in FLAWS:
            raise ValueError(f"flaw must be one of {FLAWS}, got {flaw!r}")
        self.flaw = flaw

    def log_prior(self) -> np.ndarray:
        lp = super().log_prior()
        return lp + 0.1 if self.flaw == "prior" else lp       # sums to e^0.1

    def prepare(self, context: ToyContext, observation: Any) -> ToyStep:
        step = super().prepare(context, observation)
        if self.flaw == "mutating_prepare":
            context.prev = step.x                             # belongs in accept
        return step

    def prepare_watch(self, context: ToyContext, observation: Any) -> ToyWatch | None:
        step = super().prepare_watch(context, observation)
        if self.flaw == "mutating_prepare_watch" and step is not None:
            context.n_watch += 1
        return step

    def log_open(self, step: ToyStep, static: np.ndarray) -> np.ndarray:
        if self.flaw == "batch":   # the position in the batch, not the hypothesis
            return step.open[np.sort(static, axis=None).reshape(np.shape(static))]
        if self.flaw == "shape":
            return step.open[static].sum(axis=-1)
        if self.flaw == "dtype":
            return step.open[static].astype(np.float32)
        return super().log_open(step, static)

    def log_absorbed(self, step: ToyStep, static: np.ndarray, key: np.ndarray) -> np.ndarray:
        out = super().log_absorbed(step, static, key)
        if self.flaw == "nan":
            out = np.where(np.asarray(key) == 1, np.nan, out)
        return out

    def accept_watch(self, context: ToyContext, step: ToyWatch) -> None:
        if self.flaw == "half_watch":
            return None                                       # forgets the watched state
        return super().accept_watch(context, step)


class KeyBlindWatchEngine(CollapsedEngine):
    """A broken engine: weighs every merge key by the watch factor of key 0."""

    name = "key-blind"

    def _propose_watch(self, step: Any) -> tuple[Any, float]:
        live, n_k = self._live, self._log_w.shape[1]
        f = self.model.log_watch(step, live[:, None], np.zeros((1, n_k), dtype=np.int64))
        new = self._log_w + f
        lse = float(np.logaddexp.reduce(new.ravel()))
        new = new - lse
        return (new, live, True), lse


class LeakyRejectEngine(CollapsedEngine):
    """A broken engine: counts a signal's evidence before knowing whether it is accepted."""

    name = "leaky"

    def update(self, observation: Any) -> None:
        self.log_evidence -= 1.0          # given back below, unless the signal is rejected
        super().update(observation)
        self.log_evidence += 1.0


def toy_observations(rng: np.random.Generator, n_signals: int, *, watch: bool = True,
                     poison: bool = True) -> tuple[float, list[tuple[str, Any]]]:
    """A start and a seeded sequence of (kind, value): a drifting position, signals now and
    then, watched states between them (some None), and (``poison``) one impossible signal and
    one impossible watched state."""
    x = float(rng.normal(0.0, 1.0))
    start, out = x, []
    n = 0
    while n < n_signals:
        x += float(rng.normal(0.4, 0.8))
        if watch:
            for _ in range(int(rng.integers(0, 3))):
                y = None if rng.random() < 0.2 else x + float(rng.normal(0.0, 0.5))
                out.append(("watch", y))
        out.append(("signal", x))
        n += 1
        if poison and n == n_signals // 2:
            out.append(("signal", POISON))
            if watch:
                out.append(("watch", POISON))
    return start, out
