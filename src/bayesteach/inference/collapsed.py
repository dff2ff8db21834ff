"""Exact inference with hypotheses merged by their merge key (model.md, "Collapsing").

State after ``m`` accepted signals: ``log_w`` of shape ``(S, 1 + n)``, where column 0 holds
the log posterior of (static hypothesis, no absorbing signal yet) and column ``1 + j`` that of
(static hypothesis, first absorbing signal = ``keys[j]``), ``keys`` ascending in ``1..m``.
Each update is O(S * n) time and memory, with no loop over hypotheses::

    w'[s, 0]   = w[s, 0] * sum_{t != a} open_i[s, t]      # still open (attention/distance merged)
    w'[s, k]   = w[s, k] * absorbed_i[s, k],  k in keys   # already final
    w'[s, m+1] = w[s, 0] * open_i[s, a]                    # first final at this signal

**Pruning.** Without it ``keys = 1..m`` and an update costs O(S m), a session O(S m^2).
But the absorbing type's factors are sharp (woodward2009: the distances of every later
final must stay near those of the first), so almost every class ``(s, key)`` soon falls
far below the best one: on ``tests/sessions.py: wandering_session(2000)`` 53 of 2,001
columns hold an entry within 745 nats of the table's maximum. A column ``key >= 1`` whose
every entry is more than :data:`PRUNE_NATS` below the table's maximum is dropped after the
update: each of its probabilities is then exactly 0.0 in float64 (``exp`` underflows), so
no sum this posterior reports changes by more than the (subnormal) ``n S 2**-1074`` it
held. Column 0 (the open class, from which every new key is born) is never dropped.

This is an approximation in one case only: a dropped class can no longer *regain* mass.
If later evidence were to lower every kept class by more than ~745 nats relative to it
(so that it would again matter), the exact posterior would differ from this one.
``prune_nats=None`` turns pruning off (exact, O(S m) per signal). A model with the
optional ``retain_keys`` hook (protocol.py) is told the kept keys after each signal and
may forget the others, so that its own ``prepare`` is O(n) too: with woodward2009 a replay
is then linear in the number of signals.

**Watches** reweight the table without normalising it (a watched state comes at the
recording rate, 5 Hz, and normalising is an exponential pass over the whole table): the
next update normalises it, and a reader before then gets a normalised copy without the
engine changing, so what the engine holds at every signal does not depend on when or how
often it was read (a live session and its replay agree bit for bit). A watch that rules
an entry out is normalised at once, as an update is.

To sample full type histories (needed by the paper's action selection, ``sample``), the
engine keeps each signal's open factors ``open_k[s, t]`` (O(S * T) per signal): given
``(s, key)`` the types before the key are independent, ``p(T_k = t) ∝ open_k[s, t]`` over
non-absorbing ``t`` (the motion model gives attention and distance equal prior mass, so
nothing else differs between them). Whoever builds the engine for a use that never samples
type histories (``infer``, a selector that does not sample the posterior) passes
``keep_type_history=False``: only the latest signal's open factors are kept (the latest
type's marginal after a watch needs them), memory no longer grows by ``8 S T`` bytes a
signal, and ``Posterior.sample`` raises :class:`~.errors.TypeHistoryNotKept`.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from ._numeric import exp_below, logsumexp
from .base import Engine
from .enumerate import DEFAULT_MEMORY_CAP
from .errors import InconsistentEvidence, MemoryCapExceeded, TypeHistoryNotKept
from .posterior import Posterior, Samples
from .protocol import TaskModel

__all__ = ["CollapsedEngine", "PRUNE_NATS"]

#: float64's exp underflow, rounded up: ``exp(-x)`` is exactly 0.0 for ``x > 745.13``
#: (below half the smallest subnormal, ``2**-1075``). A merge class more than this many nats
#: below the table's maximum has probability exactly 0.0 once normalised (module docstring)
PRUNE_NATS = 746.0


class CollapsedEngine(Engine):
    """Exact posterior in ``S * (m + 1)`` entries instead of ``S * T**m``.

    Only static hypotheses that are still possible keep a row: one ruled out (every entry
    ``-inf``, e.g. Mov = 0 once the robot holds a ball) stays impossible, so its row is dropped.
    Only merge keys within :data:`PRUNE_NATS` of the table's maximum keep a column (module
    docstring, "Pruning"): a dropped key has probability 0.

    Parameters
    ----------
    model : TaskModel
    start : observation
    memory_cap_bytes : int, default 2 GiB (``enumerate.DEFAULT_MEMORY_CAP``)
        An update that would hold more than this (:meth:`bytes_for_next_update`: the kept
        open factors, ``8 S T`` bytes a signal, the old and new buffer while it grows, and
        the table) raises :class:`MemoryCapExceeded` and changes nothing. Keeping type
        histories, the progress model (S = 28,674, T = 6: 1.4 MB a signal) reaches it at
        1,024 signals, woodward2009 (S = 9, T = 3: 216 bytes a signal, and a pruned table)
        after about 10 million. Without them progress holds about 2 MB whatever the number of
        signals (the ``(S, 1)`` table and one signal's factors): no cap is reached.
    prune_nats : float or None, default :data:`PRUNE_NATS`
        Drop a merge-key column whose every entry is more than this many nats below the
        table's maximum. ``None``: never (exact, O(S m) per update). Below the default the
        dropped classes are not exactly 0 in float64: an approximation.
    keep_type_history : bool, default True
        Keep every signal's open factors so that ``Posterior.sample`` can draw type
        histories (module docstring). False: only the latest signal's; ``sample`` raises
        :class:`~bayesteach.inference.TypeHistoryNotKept`.
    """

    name = "collapsed"

    def __init__(self, model: TaskModel, start: Any, *,
                 memory_cap_bytes: int = DEFAULT_MEMORY_CAP,
                 prune_nats: float | None = PRUNE_NATS,
                 keep_type_history: bool = True) -> None:
        if isinstance(memory_cap_bytes, bool) or not isinstance(memory_cap_bytes, int) \
                or memory_cap_bytes <= 0:
            raise ValueError(f"memory_cap_bytes must be a positive int, got {memory_cap_bytes!r}")
        if prune_nats is not None and (
                isinstance(prune_nats, bool) or not isinstance(prune_nats, numbers.Real)
                or not math.isfinite(prune_nats) or prune_nats <= 0):
            raise ValueError(f"prune_nats must be a positive number or None, got {prune_nats!r}")
        if not isinstance(keep_type_history, bool):
            raise ValueError(f"keep_type_history must be a bool, got {keep_type_history!r}")
        self.memory_cap_bytes = memory_cap_bytes
        self.keep_type_history = keep_type_history
        self.prune_nats = None if prune_nats is None else float(prune_nats)
        self._unnormalised = False      # watches reweighted the table since it was normalised
        self._normalised_view: tuple[np.ndarray, float] | None = None
        super().__init__(model, start)
        n_s = model.static_values.shape[0]
        self._live = np.arange(n_s)                                   # statics still possible
        self._log_w = model.log_prior().astype(np.float64)[:, None]  # (live, 1): key 0 only
        per_signal = 8 * n_s * len(model.type_names)
        if per_signal + 3 * 8 * n_s * 2 > memory_cap_bytes:     # not even one signal fits
            raise MemoryCapExceeded("collapsed", per_signal + 3 * 8 * n_s * 2,
                                    memory_cap_bytes, f"signal 1 ({n_s:,} hypotheses)")
        first = int(min(16, max(1, memory_cap_bytes // (2 * per_signal))))  # within the cap
        if not keep_type_history:
            first = 1                                                 # the latest signal's
        self._open = np.empty((first, n_s, len(model.type_names)))   # open_k, grows
        self._latest: np.ndarray | None = None
        self._latest_stale = False      # a watch moved the table since _latest was computed
        self._keys = np.empty(0, dtype=np.int64)  # (n,) merge key of columns 1..n, ascending
        a = model.absorbing_type
        self._nonabs = np.array([t for t in range(len(model.type_names)) if t != a])

    def _next_capacity(self) -> int:
        """Signals the open-factor buffer holds after the next update: unchanged while there
        is room, else doubled, clipped so that old and new buffer fit the cap together."""
        m, cap_now = self.n_signals, self._open.shape[0]
        if m < cap_now or not self.keep_type_history:
            return cap_now
        fit = self.memory_cap_bytes // self._open[0].nbytes - cap_now
        return max(m + 1, min(2 * cap_now, fit))

    def bytes_for_next_update(self) -> int:
        """Peak bytes of the next update: the open-factor buffer (``8 S T`` bytes a signal;
        old and new buffer together while it grows) and the ``(live, n + 2)`` table (``n``
        kept keys; one column without an absorbing type) with its two temporaries."""
        cap_now, per = self._open.shape[0], self._open[0].nbytes
        new = self._next_capacity()
        held = per * (cap_now + (new if new != cap_now else 0))
        columns = self._keys.size + 2 if self.model.absorbing_type is not None else 1
        return held + 3 * 8 * self._live.size * columns

    def _propose(self, step: Any) -> tuple[Any, float]:
        need = self.bytes_for_next_update()
        if need > self.memory_cap_bytes:
            kept = (f"{self.n_signals + 1:,} signals of kept factors"
                    if self.keep_type_history else f"{self._keys.size + 2:,} merge keys")
            raise MemoryCapExceeded(
                "collapsed", need, self.memory_cap_bytes,
                f"signal {self.n_signals + 1} ({self._open.shape[1]:,} hypotheses x {kept})")
        model, a, m = self.model, self.model.absorbing_type, self.n_signals
        log_w, live, keys = self._log_w, self._live, self._keys
        open_f = model.log_open(step, live)                          # (live, T)
        cand = log_w[:, :1] + open_f                                 # (live, T): from key 0
        new_keys = keys
        if a is None:
            new = logsumexp(cand, axis=1)[:, None]
        else:
            n = keys.size
            new = np.empty((live.size, n + 2))
            new[:, 0] = np.logaddexp.reduce(cand[:, self._nonabs], axis=1)
            if n:
                np.add(log_w[:, 1:], model.log_absorbed(step, live[:, None], keys),
                       out=new[:, 1 : n + 1])
            new[:, n + 1] = cand[:, a]
            new_keys = np.append(keys, m + 1)
        row_top = new.max(axis=1)
        top = row_top.max()
        if not np.isfinite(top):
            raise InconsistentEvidence(m + 1)
        # a static hypothesis whose every entry is now -inf has probability 0 for good: drop
        # its row (exact: -inf + any factor stays -inf); the rest of the work shrinks with it
        keep = row_top > -np.inf
        new_live = live
        if not keep.all():
            new, new_live = new[keep], live[keep]
        if a is not None and self.prune_nats is not None:
            # a key whose every entry is more than prune_nats below the maximum: probability
            # exactly 0.0 once normalised (module docstring, "Pruning"); never column 0
            alive = new[:, 1:].max(axis=0) >= top - self.prune_nats
            if not alive.all():
                new = new[:, np.concatenate(([True], alive))]
                new_keys = new_keys[alive]
        # normalise with one exponential pass over the table
        e = exp_below(new, top)
        total = e.sum()
        lse = top + float(np.log(total))
        new -= lse
        # marginal of this signal's own type T_i: key-0 candidates, and every key >= 1 is final
        latest = np.exp(cand - lse).sum(axis=0)
        if a is not None:
            latest[a] = e[:, 1:].sum() / total
        return (new, new_live, new_keys, open_f, latest), lse

    def _commit(self, proposal: Any) -> None:
        new, new_live, new_keys, open_f, latest = proposal
        m = self._slot(self.n_signals)
        if m == self._open.shape[0]:
            # grow (doubling, within the cap: _propose checked bytes_for_next_update)
            grow = self._next_capacity() - m
            self._open = np.concatenate([self._open, np.empty((grow, *self._open.shape[1:]))])
        self._open[m].fill(-np.inf)
        self._open[m][self._live] = open_f
        self._log_w, self._live, self._latest = new, new_live, latest
        self._unnormalised = False      # the update normalised what watches had reweighted
        self._normalised_view = None
        self._keys = new_keys
        self._latest_stale = False

    def _slot(self, k: int) -> int:
        """Row of ``_open`` holding signal ``k + 1``'s open factors (0-based ``k``)."""
        return k if self.keep_type_history else 0

    def _retained_keys(self) -> np.ndarray | None:
        # the model may forget every other key (protocol.py, "Forgetting merge keys")
        if self.prune_nats is None or self.model.absorbing_type is None:
            return None
        return self._keys

    def _propose_watch(self, step: Any) -> tuple[Any, float]:
        # w'[s, k] = w[s, k] * watch(s, k): a reweighting, the table keeps its shape
        live = self._live
        keys = np.concatenate(([0], self._keys))       # merge key of every column
        factor = self.model.log_watch(step, live[:, None], keys[None, :])
        new = self._log_w + factor
        if np.isfinite(factor).all():
            # no entry ruled out: normalised when the next update comes, or for a reader
            # (_normalised; watches come at the recording rate, both far less often)
            return (new, live, False), 0.0
        row_top = new.max(axis=1)
        top = row_top.max()
        if not np.isfinite(top):
            raise InconsistentEvidence(self.n_signals, "the watched trajectory rules out "
                                       "every hypothesis")
        keep = row_top > -np.inf
        if not keep.all():
            new, live = new[keep], live[keep]
        lse = top + float(np.log(exp_below(new, top).sum()))
        new -= lse
        return (new, live, True), lse

    def _latest_given(self, log_w: np.ndarray, live: np.ndarray
                      ) -> tuple[np.ndarray | None, tuple[int, np.ndarray] | None]:
        """``P(T_m = t | everything so far)`` for the table ``log_w`` over statics ``live``.

        The watched evidence reweights the merge classes, so the latest type's marginal moves
        with them: every class with key >= 1 has ``T_m = a``; within ``(s, 0)``, ``T_m`` is
        a non-absorbing type with probability ``cond[s, t] ∝ open_m[s, t]`` (the later
        factors depend on ``(s, 0)`` only). ``cond`` is the same for every watched state
        until the next signal: returned with ``m`` for :meth:`_commit_watch` to keep.
        """
        m, a = self.n_signals, self.model.absorbing_type
        if m == 0:
            return None, None
        cols = self._nonabs if a is not None else np.arange(len(self.model.type_names))
        cached = getattr(self, "_watch_cond", None)
        if cached is not None and cached[0] == m:
            cond = cached[1]
        else:
            f = self._open[self._slot(m - 1)][:, cols]                # (S, T or T - 1)
            top = f.max(axis=1, keepdims=True)
            top[~np.isfinite(top)] = 0.0
            cond = exp_below(f, top)
            norm = cond.sum(axis=1, keepdims=True)
            np.divide(cond, norm, out=cond, where=norm > 0)
            cached = (m, cond)
        latest = np.zeros(len(self.model.type_names))
        latest[cols] = np.exp(log_w[:, 0]) @ cond[live]
        if a is not None:
            latest[a] = np.exp(log_w[:, 1:]).sum()
        return latest / latest.sum(), cached

    def _commit_watch(self, proposal: Any) -> None:
        # the latest type's marginal moves with the reweighted table: recomputed when a
        # posterior is asked for (watches come at the recording rate, posteriors far less)
        # a normalised proposal normalised the whole table, earlier watches' weights included
        self._log_w, self._live, normalised = proposal
        self._unnormalised = not normalised
        self._normalised_view = None
        self._latest_stale = self.n_signals > 0

    @property
    def log_evidence(self) -> float:
        return self._normalised()[1]

    @log_evidence.setter
    def log_evidence(self, value: float) -> None:
        self._log_evidence = value
        self._normalised_view = None

    def _normalised(self) -> tuple[np.ndarray, float]:
        """The table normalised, and the log evidence with its normaliser, for a reader.

        Watches leave the table unnormalised (:meth:`_propose_watch`); the next update
        normalises it. Reading does not change the engine, so what it holds at each signal
        is the same whenever and however often it was read (a live session and its replay
        agree bit for bit)."""
        if self._normalised_view is None:
            log_w, z = self._log_w, self._log_evidence
            if self._unnormalised:
                top = float(log_w.max())
                lse = top + float(np.log(exp_below(log_w, top).sum()))
                log_w, z = log_w - lse, z + lse
            self._normalised_view = (log_w, z)
        return self._normalised_view

    def posterior(self) -> _CollapsedPosterior:
        log_w, z = self._normalised()
        if self._latest_stale:
            self._latest, self._watch_cond = self._latest_given(log_w, self._live)
            self._latest_stale = False
        return _CollapsedPosterior(self, log_w, z)


class _CollapsedPosterior(Posterior):
    def __init__(self, engine: CollapsedEngine, log_w: np.ndarray, log_evidence: float
                 ) -> None:
        super().__init__(engine.model, engine.n_signals, log_evidence)
        # the engine replaces these arrays on update and only appends to _open: no copies needed
        self._log_w, self._live = log_w, engine._live  # rows: the live statics
        self._keys = engine._keys                     # merge key of columns 1.., ascending
        # without type histories _open's one row is overwritten by the next signal: not held
        self._open = engine._open[: engine.n_signals] if engine.keep_type_history else None
        self._latest = engine._latest
        self._nonabs = engine._nonabs

    def static_log_probs(self) -> np.ndarray:
        out = np.full(self.model.static_values.shape[0], -np.inf)
        out[self._live] = logsumexp(self._log_w, axis=1)
        return out

    def latest_type_probs(self) -> np.ndarray:
        if self._latest is None:
            raise ValueError("no signal has been accepted yet: there is no latest type")
        return self._latest.copy()

    def absorbing_probs(self, static: int | None = None) -> np.ndarray:
        # P(T_k = a) = P(key in 1..k): cumulative over keys (a pruned key has probability 0)
        if self.model.absorbing_type is None:
            return np.zeros(self.n_signals)
        if static is None:
            p_col = np.exp(logsumexp(self._log_w, axis=0))
        else:
            idx = np.flatnonzero(self._live == static)
            if idx.size == 0:
                raise ValueError(f"static hypothesis {static} has probability zero")
            row = self._log_w[idx[0]]
            p_col = np.exp(row - logsumexp(row))
        p_key = np.zeros(self.n_signals)
        p_key[self._keys - 1] = p_col[1:]
        return np.cumsum(p_key)

    def sample(self, rng: np.random.Generator, size: int) -> Samples:
        m, n_k = self.n_signals, self._log_w.shape[1]
        if self._open is None and m:
            raise TypeHistoryNotKept("collapsed")
        p = np.exp(self._log_w).ravel()
        flat = rng.choice(p.size, size=size, p=p / p.sum())
        row, col = np.divmod(flat, n_k)
        static = self._live[row]
        key = np.r_[0, self._keys][col]
        types = np.empty((size, m), dtype=np.int8)
        if m:
            # open signals: independent categorical over non-absorbing types, per signal
            logits = self._open[:, static][..., self._nonabs]           # (m, size, T-1)
            g = logits - np.log(-np.log(rng.random(logits.shape)))       # Gumbel-max
            types[:] = self._nonabs[np.argmax(g, axis=-1)].T
            if self.model.absorbing_type is not None:
                k = np.arange(1, m + 1)
                types[(key[:, None] >= 1) & (k[None, :] >= key[:, None])] = (
                    self.model.absorbing_type)
        return Samples(static=static, types=types)
