"""Conformance checks for task models and inference engines (scikit-learn's ``check_estimator``).

Every registered model and engine must pass these, and so should a plug-in::

    from bayesteach.testing import check_engine, check_model, session_observations

    model = MyModel.for_balls(3)
    start, observations = session_observations(session, model)
    check_model(model, start, observations)
    for name in ENGINES:
        check_engine(name, model, start, observations)

An *observation sequence* is a list of ``(kind, observation)`` pairs, ``kind`` being
``"signal"`` (fed to :meth:`~bayesteach.inference.Engine.update`) or ``"watch"`` (fed to
:meth:`~bayesteach.inference.Engine.watch`), in the order replay and the teaching loop feed
them; :func:`session_observations` makes one from a session file exactly as
:func:`bayesteach.replay.infer_session` reads it.

:func:`check_model`
    the :class:`~bayesteach.inference.TaskModel` protocol: attributes, shapes and dtypes of
    ``log_prior`` / ``log_open`` / ``log_absorbed`` / ``log_watch``, the same factor for a
    hypothesis whatever batch it comes in, a normalised prior, ``prepare`` and
    ``prepare_watch`` leaving the context as it was (deep comparison), the same factors
    for the keys kept after the optional ``retain_keys`` (protocol.py), and the
    :class:`~bayesteach.models.base.Readout` protocol when the model has it.
:func:`check_engine`
    an engine against :class:`BruteForce`, the literal posterior written here from the
    definitions alone: after every observation the static posterior, the latest signal's
    type marginal, ``absorbing_probs`` and the log evidence agree (to ~1e-9 for the exact
    engines; within a statistical tolerance for ``particles``); a signal or watched state
    the reference finds impossible raises :class:`~bayesteach.inference.InconsistentEvidence`
    and leaves the engine exactly as it was; posteriors are snapshots that later updates do
    not change; samples are possible hypotheses.

Every failed check raises ``AssertionError`` saying what, where, and by how much.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.special import logsumexp

from .inference import ENGINES, Engine, InconsistentEvidence, MemoryCapExceeded, TaskModel
from .models.base import LearnedTask, Readout
from .session import Session, SignalEvent, StateEvent

__all__ = [
    "SIGNAL", "WATCH", "BruteForce", "EngineReport", "ReferenceTooLarge", "check_engine",
    "check_model", "check_readout", "session_observations",
]

SIGNAL, WATCH = "signal", "watch"
Observations = Sequence[tuple[str, Any]]

#: engines whose posterior is an estimate: compared within a statistical tolerance
STATISTICAL_ENGINES = frozenset({"particles"})
#: default tolerances: (probabilities, log evidence relative to max(1, |log Z|))
EXACT_TOL = (1e-9, 1e-9)
STATISTICAL_TOL = (0.05, 0.05)


def session_observations(session: Session, model: Any) -> tuple[Any, list[tuple[str, Any]]]:
    """``(start, observations)`` of a session, as :func:`~bayesteach.replay.infer_session`
    feeds them: every state event watched, every signal of a kind the model reads."""
    known = getattr(model, "signal_kinds", frozenset({"reward"}))
    out: list[tuple[str, Any]] = []
    for ev in session.events:
        if isinstance(ev, StateEvent):
            out.append((WATCH, ev))
        elif isinstance(ev, SignalEvent) and ev.kind in known:
            out.append((SIGNAL, ev))
    return session.start, out


# ---- deep comparison -------------------------------------------------------------------------
def _difference(a: Any, b: Any, path: str, seen: set[tuple[int, int]]) -> str | None:
    """Where ``b`` differs from ``a`` (a path and what), or None: a deep, bitwise comparison."""
    if type(a) is not type(b):
        return f"{path}: {type(a).__name__} became {type(b).__name__}"
    if isinstance(a, np.ndarray):
        if a.shape != b.shape or a.dtype != b.dtype:
            return f"{path}: array {a.dtype}{a.shape} became {b.dtype}{b.shape}"
        if a.dtype == object:
            for i, (x, y) in enumerate(zip(a.ravel(), b.ravel(), strict=True)):
                d = _difference(x, y, f"{path}.flat[{i}]", seen)
                if d:
                    return d
            return None
        # bytes, not values: NaN == NaN, and np.empty buffers compare as what they hold
        if np.ascontiguousarray(a).tobytes() != np.ascontiguousarray(b).tobytes():
            return f"{path}: array values changed"
        return None
    if isinstance(a, float | complex | np.floating | np.complexfloating):
        same = (a == b) or (a != a and b != b)
        return None if same else f"{path}: {a!r} became {b!r}"
    if a is None or isinstance(a, int | str | bytes | bool | np.generic | range):
        return None if a == b else f"{path}: {a!r} became {b!r}"
    pair = (id(a), id(b))
    if pair in seen:
        return None
    seen.add(pair)
    if isinstance(a, dict):
        if list(a) != list(b):
            return f"{path}: keys {list(a)!r} became {list(b)!r}"
        for k in a:
            d = _difference(a[k], b[k], f"{path}[{k!r}]", seen)
            if d:
                return d
        return None
    if isinstance(a, list | tuple | set | frozenset):
        if isinstance(a, set | frozenset):
            return None if a == b else f"{path}: {a!r} became {b!r}"
        if len(a) != len(b):
            return f"{path}: length {len(a)} became {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = _difference(x, y, f"{path}[{i}]", seen)
            if d:
                return d
        return None
    if isinstance(a, np.random.Generator):
        same = a.bit_generator.state == b.bit_generator.state
        return None if same else f"{path}: random generator advanced"
    if callable(a) and not hasattr(a, "__dict__"):
        return None if a is b else f"{path}: {a!r} became {b!r}"
    state_a, state_b = _state(a), _state(b)
    if state_a is None:
        return None if a == b else f"{path}: {a!r} became {b!r}"
    return _difference(state_a, state_b, path if path else type(a).__name__, seen)


def _state(obj: Any) -> dict[str, Any] | None:
    """An object's attributes (``__dict__`` and ``__slots__``), or None for an opaque one."""
    out: dict[str, Any] = {}
    if dataclasses.is_dataclass(obj):
        out.update({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)})
    if hasattr(obj, "__dict__"):
        out.update(vars(obj))
    for cls in type(obj).__mro__:
        for name in getattr(cls, "__slots__", ()):
            if hasattr(obj, name):
                out[name] = getattr(obj, name)
    return out if out or hasattr(obj, "__dict__") else None


def _assert_unchanged(before: Any, after: Any, what: str) -> None:
    d = _difference(before, after, "context", set())
    assert d is None, f"{what} changed the context ({d})"


# ---- the model protocol ----------------------------------------------------------------------
def _check_float_array(x: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    assert isinstance(x, np.ndarray), f"{what} must be a numpy array, got {type(x).__name__}"
    assert x.shape == shape, f"{what} has shape {x.shape}, the protocol says {shape}"
    assert x.dtype == np.float64, f"{what} has dtype {x.dtype}, the protocol says float64"
    assert not np.isnan(x).any(), f"{what} has NaN entries"
    assert not (x == np.inf).any(), f"{what} has +inf entries (a log probability is <= 0 or " \
                                    "a finite log density)"
    return x


def _check_attributes(model: Any) -> tuple[int, int, int | None]:
    assert isinstance(model, TaskModel), \
        f"{type(model).__name__} does not implement bayesteach.inference.TaskModel"
    names, types = model.static_names, model.type_names
    assert isinstance(names, tuple) and names and all(isinstance(n, str) for n in names), \
        f"static_names must be a non-empty tuple of str, got {names!r}"
    assert len(set(names)) == len(names), f"static_names repeat a name: {names!r}"
    assert isinstance(types, tuple) and types and all(isinstance(n, str) for n in types), \
        f"type_names must be a non-empty tuple of str, got {types!r}"
    v = model.static_values
    assert isinstance(v, np.ndarray) and v.ndim == 2 and v.shape[1] == len(names), \
        f"static_values must be a (S, {len(names)}) array, got {getattr(v, 'shape', v)!r}"
    assert v.shape[0] >= 1, "static_values has no row"
    assert np.issubdtype(v.dtype, np.integer), f"static_values must be ints, got {v.dtype}"
    assert np.unique(v, axis=0).shape[0] == v.shape[0], "static_values has repeated rows"
    a = model.absorbing_type
    assert a is None or (isinstance(a, int) and not isinstance(a, bool)
                         and 0 <= a < len(types)), \
        f"absorbing_type must be None or an index into type_names, got {a!r}"
    if a is not None:
        assert len(types) >= 2, "an absorbing type needs at least one other type"
    parts = [callable(getattr(model, n, None))
             for n in ("prepare_watch", "log_watch", "accept_watch")]
    assert all(parts) or not any(parts), \
        "a model taking trajectory evidence defines prepare_watch, log_watch and accept_watch"
    return v.shape[0], len(types), a


def _check_log_prior(model: Any, n_s: int) -> np.ndarray:
    lp = _check_float_array(model.log_prior(), (n_s,), "log_prior()")
    total = _lse(lp.tolist())
    assert abs(total) <= 1e-9, f"log_prior() is not normalised: logsumexp = {total!r}"
    again = model.log_prior()
    assert np.array_equal(lp, again), "log_prior() gives different values on a second call"
    return lp


def _check_batches(fn: Callable[[np.ndarray], np.ndarray], full: np.ndarray,
                   static: np.ndarray, what: str, tail: tuple[int, ...] = ()) -> None:
    """``fn(static)`` on other batches (shuffled, 2-D, one row) gives the rows of ``full``."""
    rng = np.random.default_rng(0)
    perm = rng.permutation(static.size)
    for batch in (static[perm], static[perm][:, None], static[perm[:1]],
                  np.repeat(static[perm[:2]], 2)):
        got = np.asarray(fn(batch))
        assert got.shape == batch.shape + tail, \
            f"{what} on statics of shape {batch.shape} has shape {got.shape}, " \
            f"the protocol says {batch.shape + tail}"
        want = full[batch]
        assert np.array_equal(got, want, equal_nan=True), \
            f"{what}: a hypothesis's factor depends on the batch it is computed in " \
            f"(largest difference {np.nanmax(np.abs(got - want))!r})"


def _check_open(model: Any, step: Any, n_s: int, n_t: int, where: str) -> np.ndarray:
    all_s = np.arange(n_s)
    full = _check_float_array(np.asarray(model.log_open(step, all_s)), (n_s, n_t),
                              f"log_open at {where}")
    _check_batches(lambda s: model.log_open(step, s), full, all_s, f"log_open at {where}",
                   (n_t,))
    return full


def _check_keyed(fn: Callable[[np.ndarray, np.ndarray], np.ndarray], n_s: int,
                 keys: np.ndarray, what: str) -> np.ndarray:
    """A broadcast ``(static, key)`` factor: the table, and the same values in any batch."""
    all_s = np.arange(n_s)
    full = np.asarray(fn(all_s[:, None], keys[None, :]))
    assert full.shape == (n_s, keys.size), \
        f"{what} with static (S, 1) and key (1, K) has shape {full.shape}, " \
        f"the protocol says the broadcast shape {(n_s, keys.size)}"
    full = _check_float_array(np.ascontiguousarray(full, dtype=full.dtype), full.shape, what)
    rng = np.random.default_rng(1)
    s = rng.integers(n_s, size=7)
    k = rng.integers(keys.size, size=7)
    got = np.asarray(fn(s, keys[k]))
    assert got.shape == (7,), f"{what} with static (7,) and key (7,) has shape {got.shape}"
    assert np.array_equal(got, full[s, k]), \
        f"{what}: a hypothesis's factor depends on the batch it is computed in"
    got = np.asarray(fn(s[:1], keys[k[:1]]))
    assert got.shape == (1,) and np.array_equal(got, full[s[:1], k[:1]]), \
        f"{what} on one hypothesis differs from the same hypothesis in a batch"
    return full


def check_model(model: Any, start: Any, observations: Iterable[tuple[str, Any]] = (), *,
                readout: bool | None = None) -> None:
    """Assert that ``model`` follows the :class:`~bayesteach.inference.TaskModel` protocol.

    Parameters
    ----------
    model : TaskModel
    start : observation
        What ``model.start`` takes (the session's start state).
    observations : iterable of (kind, observation)
        ``kind`` is ``"signal"`` or ``"watch"``; a short session is enough.
    readout : bool, optional
        Also run :func:`check_readout` (default: when the model has the Readout protocol).

    Raises
    ------
    AssertionError
        Naming the first rule broken and where.
    """
    observations = list(observations)
    n_s, n_t, a = _check_attributes(model)
    prior = _check_log_prior(model, n_s)
    watches = callable(getattr(model, "prepare_watch", None))
    ctx = model.start(start)
    # which (static, merge key) can still hold mass: decides what an engine would accept
    alive = np.isfinite(prior)[:, None]                          # (S, m + 1)
    m = 0
    # with the optional retain_keys hook: a twin context told, after each signal, to forget
    # every third key; its factors for the keys it keeps must be those of the full context
    retain = getattr(model, "retain_keys", None) if a is not None else None
    thin = model.start(start) if retain is not None else None
    thin_keys = np.empty(0, dtype=np.int64)
    for i, (kind, obs) in enumerate(observations):
        where = f"observation {i} ({kind}, signal {m + 1 if kind == SIGNAL else m})"
        before = copy.deepcopy(ctx)
        if kind == SIGNAL:
            step = model.prepare(ctx, obs)
            _assert_unchanged(before, ctx, f"prepare at {where}")
            f_open = _check_open(model, step, n_s, n_t, where)
            new = np.zeros((n_s, m + 2), dtype=bool)
            if a is None:
                new[:, 0] = alive[:, 0] & np.isfinite(f_open).any(axis=1)
            else:
                others = [t for t in range(n_t) if t != a]
                new[:, 0] = alive[:, 0] & np.isfinite(f_open[:, others]).any(axis=1)
                new[:, m + 1] = alive[:, 0] & np.isfinite(f_open[:, a])
                if m:
                    f_abs = _check_keyed(functools.partial(model.log_absorbed, step), n_s,
                                         np.arange(1, m + 1), f"log_absorbed at {where}")
                    new[:, 1 : m + 1] = alive[:, 1:] & np.isfinite(f_abs)
            again = copy.deepcopy(ctx)
            assert np.array_equal(np.asarray(model.log_open(step, np.arange(n_s))), f_open), \
                f"log_open at {where} gives different values on a second call"
            _assert_unchanged(again, ctx, f"log_open / log_absorbed at {where}")
            thin_step = None
            if retain is not None:
                thin_step = model.prepare(thin, obs)
                assert np.array_equal(np.asarray(model.log_open(thin_step, np.arange(n_s))),
                                      f_open), f"log_open at {where} after retain_keys differs"
                if thin_keys.size:
                    got = np.asarray(model.log_absorbed(thin_step, np.arange(n_s)[:, None],
                                                        thin_keys[None, :]))
                    assert np.array_equal(got, f_abs[:, thin_keys - 1]), \
                        f"log_absorbed at {where}: a key kept by retain_keys has other factors"
            if not new.any():
                continue  # inconsistent evidence: an engine rejects it, the context stays
            assert model.accept(ctx, step) is None, f"accept at {where} must return None"
            alive = new if a is not None else new[:, :1]
            m += 1
            if retain is not None:
                model.accept(thin, thin_step)
                thin_keys = np.r_[thin_keys, m]
                # forget keys 2, 5, 8, ... one signal late: from the middle of the kept ones
                thin_keys = thin_keys[(thin_keys % 3 != 2) | (thin_keys == m)]
                retain(thin, thin_keys)
        elif kind == WATCH:
            if not watches:
                continue
            step = model.prepare_watch(ctx, obs)
            _assert_unchanged(before, ctx, f"prepare_watch at {where}")
            if step is None:
                continue
            keys = np.arange(m + 1) if a is not None else np.zeros(1, dtype=np.int64)
            f_w = _check_keyed(functools.partial(model.log_watch, step), n_s, keys,
                               f"log_watch at {where}")
            new = alive & np.isfinite(f_w)
            if not new.any():
                continue
            assert model.accept_watch(ctx, step) is None, \
                f"accept_watch at {where} must return None"
            alive = new
            if thin is not None:
                model.accept_watch(thin, model.prepare_watch(thin, obs))
        else:
            raise ValueError(f"observation {i}: kind must be {SIGNAL!r} or {WATCH!r}, "
                             f"got {kind!r}")
    if readout is None:
        readout = isinstance(model, Readout)
    if readout:
        check_readout(model, start, observations)


def check_readout(model: Any, start: Any, observations: Iterable[tuple[str, Any]] = ()) -> None:
    """Assert the :class:`~bayesteach.models.base.Readout` protocol along a session.

    ``learned_task`` (before any signal and after each one, on the ``collapsed`` engine's
    posterior) returns a :class:`LearnedTask` and leaves the context alone, ``describe``
    returns words, ``value_label`` names every value of every static variable.
    """
    from .teaching.actions import SELECTORS

    assert isinstance(model, Readout), f"{type(model).__name__} lacks the Readout protocol"
    assert isinstance(model.name, str) and model.name, "name must be a non-empty str"
    assert isinstance(model.task_names, tuple) and model.task_names \
        and set(model.task_names) <= set(model.static_names), \
        f"task_names {model.task_names!r} must be static variables {model.static_names!r}"
    assert isinstance(model.signal_kinds, frozenset) and model.signal_kinds \
        and all(isinstance(k, str) for k in model.signal_kinds), \
        "signal_kinds must be a non-empty frozenset of str"
    assert model.default_selector in SELECTORS, \
        f"default_selector {model.default_selector!r} is not a registered selector"
    for col, name in enumerate(model.static_names):
        for value in np.unique(model.static_values[:, col]):
            label = model.value_label(name, int(value))
            assert isinstance(label, str) and label.strip(), \
                f"value_label({name!r}, {int(value)}) must be words, got {label!r}"
    engine = ENGINES["collapsed"](model, start)

    def learned(where: str) -> None:
        before = copy.deepcopy(engine.context)
        lt = model.learned_task(engine.posterior(), engine.context)
        _assert_unchanged(before, engine.context, f"learned_task {where}")
        assert isinstance(lt, LearnedTask), \
            f"learned_task {where} returned {type(lt).__name__}, not a LearnedTask"
        assert isinstance(lt.mov, int) and isinstance(lt.wrt, int), \
            f"learned_task {where}: mov and wrt must be int, got {lt.mov!r}, {lt.wrt!r}"
        assert 0.0 <= lt.probability <= 1.0 + 1e-12, \
            f"learned_task {where}: probability {lt.probability!r} is not in [0, 1]"
        assert lt.distance_mm is None or math.isfinite(lt.distance_mm), \
            f"learned_task {where}: distance_mm {lt.distance_mm!r}"
        text = model.describe(lt)
        assert isinstance(text, str) and text.strip(), \
            f"describe {where} must return words, got {text!r}"

    learned("before any signal")
    for kind, obs in observations:
        try:
            if kind == WATCH:
                engine.watch(obs)
                continue
            engine.update(obs)
        except InconsistentEvidence:
            continue
        learned(f"after signal {engine.n_signals}")


# ---- the brute-force reference ----------------------------------------------------------------
class ReferenceTooLarge(RuntimeError):
    """The brute-force reference would hold more hypotheses than it was allowed."""


def _lse(values: list[float]) -> float:
    """``log(sum(exp(values)))`` in plain Python (``-inf`` for none or all ``-inf``)."""
    top = max(values, default=-math.inf)
    if top == -math.inf:
        return -math.inf
    return top + math.log(math.fsum(math.exp(v - top) for v in values))


def _first_key(history: tuple[int, ...], a: int | None) -> int:
    """Merge key of a type history: 1-based index of its first absorbing type, 0 if none."""
    if a is None or a not in history:
        return 0
    return history.index(a) + 1


class BruteForce:
    """The posterior straight from its definition, one hypothesis at a time.

    With an absorbing type, every ``(static, T_1..T_m)`` of positive probability is a key of
    a dict, extended one signal at a time by every type (by the absorbing type alone once it
    has occurred: the others have probability zero), weighted by the model's factor for its
    merge key; a watched state multiplies each hypothesis by the ``log_watch`` factor of its
    merge key. Without one, the factors do not depend on the types, so each static
    hypothesis keeps one weight and each signal's types are summed out (``T**m`` histories
    need not be listed; NumPy and ``scipy.special.logsumexp`` over the ``(S, T)`` table). Plain
    Python and ``math.fsum`` otherwise; nothing is shared with the engines.

    Parameters
    ----------
    model : TaskModel
    start : observation
    max_hypotheses : int
        Raise :class:`ReferenceTooLarge` rather than hold more hypotheses than this.
    """

    def __init__(self, model: Any, start: Any, *, max_hypotheses: int = 200_000) -> None:
        self.model = model
        self.context = model.start(start)
        self.max_hypotheses = max_hypotheses
        self.n_s = model.static_values.shape[0]
        self.n_t = len(model.type_names)
        self.a = model.absorbing_type
        prior = np.array(model.log_prior(), dtype=np.float64)
        self.m = 0
        self.log_evidence = 0.0
        self.hyp: dict[tuple[int, tuple[int, ...]], float] = {}
        if self.a is not None:
            self.hyp = {(s, ()): w for s, w in enumerate(prior.tolist()) if w > -math.inf}
        else:
            self.log_w = prior
            self._cond = np.zeros((self.n_s, self.n_t))

    # ---- evidence -------------------------------------------------------------------------
    def update(self, observation: Any) -> bool:
        """Filter one signal; False (and nothing changed) if no hypothesis explains it."""
        model, n_s, n_t, a, m = self.model, self.n_s, self.n_t, self.a, self.m
        step = model.prepare(self.context, observation)
        f_table = np.array(model.log_open(step, np.arange(n_s)), dtype=np.float64)
        if a is None:
            # no type history matters: sum each signal's types out, per static hypothesis
            with np.errstate(invalid="ignore"):
                joint = self.log_w[:, None] + f_table                         # (S, T)
            joint[~np.isfinite(self.log_w)] = -np.inf
            per_s = logsumexp(joint, axis=1)                                  # (S,)
            total = float(logsumexp(per_s))
            if total == -math.inf:
                return False
            live = per_s > -np.inf
            cond = np.zeros_like(joint)
            cond[live] = np.exp(joint[live] - per_s[live, None])
            self._cond = cond                                 # p(T_m = t | s, O^m), (S, T)
            self.log_w = per_s - total
        else:
            f_open = f_table.tolist()
            f_abs: list[list[float]] = []
            if m and any(h and a in h for _, h in self.hyp):
                f_abs = np.broadcast_to(
                    model.log_absorbed(step, np.arange(n_s)[:, None],
                                       np.arange(1, m + 1)[None, :]), (n_s, m)).tolist()
            new: dict[tuple[int, tuple[int, ...]], float] = {}
            for (s, hist), w in self.hyp.items():
                k = _first_key(hist, a)
                if k == 0:
                    for t in range(n_t):
                        f = f_open[s][t]
                        if f > -math.inf:
                            new[(s, (*hist, t))] = w + f
                else:
                    f = f_abs[s][k - 1]
                    if f > -math.inf:
                        new[(s, (*hist, a))] = w + f
                if len(new) > self.max_hypotheses:
                    raise ReferenceTooLarge(
                        f"signal {m + 1}: over {self.max_hypotheses:,} hypotheses")
            total = _lse(list(new.values()))
            if total == -math.inf:
                return False
            self.hyp = {h: w - total for h, w in new.items()}
        model.accept(self.context, step)
        self.m += 1
        self.log_evidence += total
        return True

    def watch(self, observation: Any) -> bool:
        """Reweight by a watched state; False (and nothing changed) if it rules out all."""
        model = self.model
        if not callable(getattr(model, "prepare_watch", None)):
            return True
        step = model.prepare_watch(self.context, observation)
        if step is None:
            return True
        n_s, a = self.n_s, self.a
        if a is None:
            f = np.broadcast_to(model.log_watch(step, np.arange(n_s)[:, None],
                                                np.zeros((1, 1), dtype=np.int64)),
                                (n_s, 1))[:, 0]
            new_w = np.where(np.isfinite(self.log_w), self.log_w + f, -np.inf)
            total = float(logsumexp(new_w))
            if total == -math.inf:
                return False
            self.log_w = new_w - total
        else:
            tab = np.broadcast_to(model.log_watch(step, np.arange(n_s)[:, None],
                                                  np.arange(self.m + 1)[None, :]),
                                  (n_s, self.m + 1)).tolist()
            new = {}
            for (s, hist), w in self.hyp.items():
                x = tab[s][_first_key(hist, a)]
                if x > -math.inf:
                    new[(s, hist)] = w + x
            total = _lse(list(new.values()))
            if total == -math.inf:
                return False
            self.hyp = {h: w - total for h, w in new.items()}
        model.accept_watch(self.context, step)
        self.log_evidence += total
        return True

    # ---- the posterior --------------------------------------------------------------------
    def static_probs(self) -> np.ndarray:
        """``(S,)`` posterior of each static hypothesis."""
        if self.a is None:
            return np.exp(self.log_w)
        out = [[] for _ in range(self.n_s)]
        for (s, _), w in self.hyp.items():
            out[s].append(math.exp(w))
        return np.array([math.fsum(x) for x in out])

    def latest_type_probs(self) -> np.ndarray:
        """``(T,)`` marginal of the latest signal's type given everything so far."""
        if self.m == 0:
            raise ValueError("no signal yet")
        if self.a is None:
            return np.exp(self.log_w) @ self._cond
        out = [[] for _ in range(self.n_t)]
        for (_, hist), w in self.hyp.items():
            out[hist[-1]].append(math.exp(w))
        return np.array([math.fsum(x) for x in out])

    def absorbing_probs(self, static: int | None = None) -> np.ndarray:
        """``(m,)``: ``P(T_k = absorbing | data)`` (given ``static``), k = 1..m."""
        if self.a is None:
            return np.zeros(self.m)
        by_key = [[] for _ in range(self.m + 1)]
        for (s, hist), w in self.hyp.items():
            if static is None or s == static:
                by_key[_first_key(hist, self.a)].append(math.exp(w))
        p = np.array([math.fsum(x) for x in by_key])
        return np.cumsum(p[1:]) / p.sum()

    def probability(self, static: int, history: tuple[int, ...]) -> float:
        """Posterior probability of one full hypothesis (0 if impossible)."""
        if self.a is None:
            return float(np.exp(self.log_w[static]))
        w = self.hyp.get((static, tuple(history)))
        return 0.0 if w is None else math.exp(w)

    @property
    def size(self) -> int:
        return len(self.hyp) if self.a is not None else self.n_s


# ---- engines against the reference --------------------------------------------------------------
@dataclass
class EngineReport:
    """What :func:`check_engine` compared."""

    engine: str
    steps: int = 0            # observations compared (signals and watched states)
    signals: int = 0          # signals both accepted
    rejected: int = 0         # signals and watched states both found impossible
    stopped: str | None = None  # why the comparison ended early, if it did
    max_error: dict[str, float] = field(default_factory=lambda: {
        "static": 0.0, "type": 0.0, "absorbing": 0.0, "log_evidence": 0.0})


def _value_index(model: Any) -> list[tuple[int, np.ndarray]]:
    """Per static variable: how many values it takes, and each hypothesis's value's index."""
    out = []
    for col in range(model.static_values.shape[1]):
        values, idx = np.unique(model.static_values[:, col], return_inverse=True)
        out.append((values.size, idx))
    return out


def _marginals(index: list[tuple[int, np.ndarray]], p: np.ndarray) -> list[np.ndarray]:
    """The marginal of each static variable (``index``: :func:`_value_index`)."""
    return [np.bincount(idx, weights=p, minlength=n) for n, idx in index]


def _engine_state(engine: Engine) -> tuple[Any, ...]:
    """What must not change when an engine rejects evidence."""
    post = engine.posterior()
    latest = post.latest_type_probs() if engine.n_signals else None
    rng = getattr(engine, "rng", None)
    return (engine.n_signals, engine.log_evidence, post.static_log_probs(), latest,
            post.absorbing_probs(), copy.deepcopy(engine.context),
            None if rng is None else copy.deepcopy(rng.bit_generator.state))


def _assert_same_state(before: tuple[Any, ...], engine: Engine, what: str) -> None:
    after = _engine_state(engine)
    names = ("n_signals", "log_evidence", "static posterior", "latest type marginal",
             "absorbing_probs", "context", "random generator")
    for name, x, y in zip(names, before, after, strict=True):
        d = _difference(x, y, name, set())
        assert d is None, f"{what} changed the engine ({d})"


def check_engine(engine: str | Callable[..., Engine], model: Any, start: Any,
                 observations: Iterable[tuple[str, Any]], *, options: dict[str, Any] | None = None,
                 atol: float | None = None, log_evidence_rtol: float | None = None,
                 max_hypotheses: int = 200_000, sample_size: int = 64,
                 min_signals: int = 0) -> EngineReport:
    """Assert that an engine's posterior follows the brute-force reference step by step.

    Parameters
    ----------
    engine : str or callable
        A name in :data:`~bayesteach.inference.ENGINES`, or ``engine(model, start, **options)``
        returning an :class:`~bayesteach.inference.Engine`.
    model, start, observations
        As for :func:`check_model`.
    options : dict, optional
        The engine's keyword parameters, e.g. ``{"n_particles": 20000, "seed": 0}``.
    atol : float, optional
        Largest difference allowed on any probability: every static hypothesis, the
        marginals of each static variable, the latest type marginal, ``absorbing_probs``.
        Default 1e-9, or 0.05 for a statistical engine (``particles``).
    log_evidence_rtol : float, optional
        Largest difference in log evidence, relative to ``max(1, |log Z|)``. Default 1e-9,
        or 0.05 for a statistical engine.
    max_hypotheses : int
        Stop comparing (``report.stopped``) when the reference would hold more hypotheses.
    sample_size : int
        ``Posterior.sample`` draws checked after every signal (0: none).
    min_signals : int
        Fail unless at least this many signals were compared.

    Returns
    -------
    EngineReport
    """
    observations = list(observations)
    options = dict(options or {})
    name = engine if isinstance(engine, str) else getattr(engine, "name", repr(engine))
    factory = ENGINES[engine] if isinstance(engine, str) else engine
    p_tol, z_tol = STATISTICAL_TOL if name in STATISTICAL_ENGINES else EXACT_TOL
    p_tol = p_tol if atol is None else atol
    z_tol = z_tol if log_evidence_rtol is None else log_evidence_rtol
    exact = name not in STATISTICAL_ENGINES
    eng = factory(model, start, **options)
    ref = BruteForce(model, start, max_hypotheses=max_hypotheses)
    report = EngineReport(engine=name)
    rng = np.random.default_rng(12345)
    kept: list[tuple[Any, np.ndarray, Any]] = []   # posteriors and what they said
    index = _value_index(model)

    def compare(where: str, keep: bool) -> None:
        post = eng.posterior()
        assert post.n_signals == ref.m == eng.n_signals, \
            f"{name} at {where}: {post.n_signals} signals in the posterior, {ref.m} expected"
        err = report.max_error
        p_ref = ref.static_probs()
        lp = np.asarray(post.static_log_probs())
        assert lp.shape == p_ref.shape, f"{name} at {where}: static_log_probs shape {lp.shape}"
        p = np.exp(lp)
        d = float(np.max(np.abs(p - p_ref)))
        for mine, theirs in zip(_marginals(index, p), _marginals(index, p_ref), strict=True):
            d = max(d, 0.5 * float(np.abs(mine - theirs).sum()))
        err["static"] = max(err["static"], d)
        assert d <= p_tol, \
            f"{name} at {where}: static posterior off by {d:.3g} (tolerance {p_tol:g})\n" \
            f"  engine    {np.round(p[:12], 6)}\n  reference {np.round(p_ref[:12], 6)}"
        if exact:
            ruled_out = p_ref == 0.0
            assert not (p[ruled_out] > 0).any(), \
                f"{name} at {where}: impossible static hypotheses " \
                f"{np.flatnonzero(ruled_out & (p > 0))[:10]} have positive probability"
        z = ref.log_evidence
        dz = float(abs(eng.log_evidence - z) / max(1.0, abs(z)))
        err["log_evidence"] = max(err["log_evidence"], dz)
        assert dz <= z_tol, \
            f"{name} at {where}: log evidence {eng.log_evidence!r}, reference {z!r}"
        assert post.log_evidence == eng.log_evidence, \
            f"{name} at {where}: the posterior's log_evidence differs from the engine's"
        if ref.m:
            t_ref = ref.latest_type_probs()
            t = np.asarray(post.latest_type_probs())
            assert t.shape == t_ref.shape, f"{name} at {where}: latest_type_probs shape {t.shape}"
            dt = float(np.max(np.abs(t - t_ref)))
            err["type"] = max(err["type"], dt)
            assert dt <= p_tol, \
                f"{name} at {where}: latest type marginal {np.round(t, 6)}, " \
                f"reference {np.round(t_ref, 6)} (off by {dt:.3g}, tolerance {p_tol:g})"
        ab = np.asarray(post.absorbing_probs())
        ab_ref = ref.absorbing_probs()
        assert ab.shape == ab_ref.shape, f"{name} at {where}: absorbing_probs shape {ab.shape}"
        da = float(np.max(np.abs(ab - ab_ref), initial=0.0))
        if model.absorbing_type is not None and ref.m:
            s_best = int(np.argmax(p_ref))
            ab_s = np.asarray(post.absorbing_probs(static=s_best))
            da = max(da, float(np.max(np.abs(ab_s - ref.absorbing_probs(static=s_best)))))
        err["absorbing"] = max(err["absorbing"], da)
        assert da <= p_tol, f"{name} at {where}: absorbing_probs off by {da:.3g}"
        if keep:
            kept.append((post, lp.copy(), None if not ref.m else post.latest_type_probs()))

    def check_samples(where: str) -> None:
        post = eng.posterior()
        smp = post.sample(rng, sample_size)
        assert smp.static.shape == (sample_size,) and smp.types.shape == (sample_size, ref.m), \
            f"{name} at {where}: samples of shape {smp.static.shape}, {smp.types.shape}"
        for s, hist in zip(smp.static.tolist(), smp.types.tolist(), strict=True):
            assert ref.probability(s, tuple(hist)) > 0.0, \
                f"{name} at {where}: sampled an impossible hypothesis {s}, {hist}"

    compare("the start", True)
    for i, (kind, obs) in enumerate(observations):
        where = f"observation {i} ({kind}, after {ref.m} signals)"
        if kind not in (SIGNAL, WATCH):
            raise ValueError(f"observation {i}: kind must be {SIGNAL!r} or {WATCH!r}, "
                             f"got {kind!r}")
        before = _engine_state(eng)
        try:
            ok = ref.update(obs) if kind == SIGNAL else ref.watch(obs)
        except ReferenceTooLarge as exc:
            report.stopped = f"reference too large at {where}: {exc}"
            break
        try:
            if kind == SIGNAL:
                eng.update(obs)
            else:
                eng.watch(obs)
        except InconsistentEvidence:
            assert not ok, f"{name} at {where}: rejected evidence the reference accepts"
            _assert_same_state(before, eng, f"rejecting {where}")
            report.rejected += 1
            report.steps += 1
            continue
        except MemoryCapExceeded as exc:
            _assert_same_state(before, eng, f"refusing {where} (memory cap)")
            report.stopped = f"memory cap at {where}: {exc}"
            break
        assert ok, f"{name} at {where}: accepted evidence that no hypothesis explains " \
                   "(the reference rejects it)"
        report.steps += 1
        report.signals += kind == SIGNAL
        compare(where, kind == SIGNAL or report.steps % 20 == 0)
        if kind == SIGNAL and sample_size:
            check_samples(where)
    for post, lp, latest in kept:
        assert np.array_equal(post.static_log_probs(), lp), \
            f"{name}: a posterior changed after later updates (it must be a snapshot)"
        if latest is not None:
            assert np.array_equal(post.latest_type_probs(), latest), \
                f"{name}: a posterior's latest type marginal changed after later updates"
    assert report.signals >= min_signals, \
        f"{name}: only {report.signals} signals compared, fewer than {min_signals} " \
        f"({report.stopped or 'the session is short'})"
    return report
