"""Naive enumeration: the paper's full posterior vector (section VI.I).

After ``m`` signals the state holds every ``(static, T_1..T_m)`` assignment, ``S * T**m``
entries, impossible ones included. Signal ``i`` is incorporated as the paper says: make ``T``
copies of the vector, one per value of ``T_i``, multiply each entry by its motion and
measurement factors, normalise. This is the ground truth the other engines are tested against
and the performance baseline; it refuses to grow past ``memory_cap_bytes``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._numeric import logsumexp
from .base import Engine, normalise_log
from .errors import MemoryCapExceeded
from .posterior import Posterior, Samples
from .protocol import TaskModel

__all__ = ["EnumerateEngine", "DEFAULT_MEMORY_CAP"]

DEFAULT_MEMORY_CAP = 2 * 2**30  # bytes


def first_occurrence_key(history: np.ndarray, absorbing: int | None) -> np.ndarray:
    """Merge key of each history: 1-based index of its first absorbing type, 0 if none.

    Parameters
    ----------
    history : (N, m) ndarray of int8
    absorbing : int or None

    Returns
    -------
    (N,) ndarray of int64
    """
    if absorbing is None or history.shape[1] == 0:
        return np.zeros(history.shape[0], dtype=np.int64)
    hit = history == absorbing
    first = hit.argmax(axis=1) + 1
    return np.where(hit.any(axis=1), first, 0)


class EnumerateEngine(Engine):
    """The full ``S * T**m`` posterior vector, in log space."""

    name = "enumerate"

    def __init__(
        self, model: TaskModel, start: Any, *, memory_cap_bytes: int = DEFAULT_MEMORY_CAP
    ) -> None:
        if memory_cap_bytes <= 0:
            raise ValueError(f"memory_cap_bytes must be positive, got {memory_cap_bytes}")
        super().__init__(model, start)
        self.memory_cap_bytes = int(memory_cap_bytes)
        n_s = model.static_values.shape[0]
        self._static = np.arange(n_s, dtype=np.int32)
        self._history = np.zeros((n_s, 0), dtype=np.int8)
        self._log_w = model.log_prior().astype(np.float64)

    def bytes_for_next_update(self) -> int:
        """Peak bytes the next update allocates: the new vector, history and temporaries."""
        n, m, t = self._log_w.size, self._history.shape[1], len(self.model.type_names)
        # new: log_w (8) + static (4) + history (m+1); temporaries: factors (8), keys (8)
        return n * t * (8 + 4 + (m + 1) + 8) + n * (8 + 8)

    def _propose(self, step: Any) -> tuple[Any, float]:
        need = self.bytes_for_next_update()
        if need > self.memory_cap_bytes:
            raise MemoryCapExceeded(
                "enumerate", need, self.memory_cap_bytes,
                f"signal {self.n_signals + 1} ({self._log_w.size * len(self.model.type_names):,}"
                " hypotheses)",
            )
        model, a = self.model, self.model.absorbing_type
        n, m, n_t = self._log_w.size, self._history.shape[1], len(model.type_names)
        key = first_occurrence_key(self._history, a)
        factors = np.full((n, n_t), -np.inf)
        is_open = key == 0
        factors[is_open] = model.log_open(step, self._static[is_open])
        if a is not None and not is_open.all():
            factors[~is_open, a] = model.log_absorbed(
                step, self._static[~is_open], key[~is_open])
        # T copies of the vector, entry (h, t) = hypothesis h extended with T_i = t
        new_log_w = (self._log_w[:, None] + factors).ravel()
        new_log_w, lse = normalise_log(new_log_w, self.n_signals + 1)
        new_static = np.repeat(self._static, n_t)
        new_history = np.empty((n * n_t, m + 1), dtype=np.int8)
        new_history[:, :m] = np.repeat(self._history, n_t, axis=0)
        new_history[:, m] = np.tile(np.arange(n_t, dtype=np.int8), n)
        return (new_log_w, new_static, new_history), lse

    def _commit(self, proposal: Any) -> None:
        self._log_w, self._static, self._history = proposal

    def _propose_watch(self, step: Any) -> tuple[Any, float]:
        key = first_occurrence_key(self._history, self.model.absorbing_type)
        new = self._log_w + self.model.log_watch(step, self._static, key)
        return normalise_log(new, self.n_signals)

    def _commit_watch(self, proposal: Any) -> None:
        self._log_w = proposal

    @property
    def size(self) -> int:
        """Number of entries in the posterior vector, ``S * T**m``."""
        return self._log_w.size

    def posterior(self) -> _EnumeratedPosterior:
        return _EnumeratedPosterior(self)


class _EnumeratedPosterior(Posterior):
    def __init__(self, engine: EnumerateEngine) -> None:
        super().__init__(engine.model, engine.n_signals, engine.log_evidence)
        self._log_w, self._static, self._history = (
            engine._log_w, engine._static, engine._history)  # replaced, never mutated

    def static_log_probs(self) -> np.ndarray:
        # np.repeat keeps the vector static-major: each static owns T**m consecutive entries
        n_s = self.model.static_values.shape[0]
        return logsumexp(self._log_w.reshape(n_s, -1), axis=1)

    def latest_type_probs(self) -> np.ndarray:
        if self.n_signals == 0:
            raise ValueError("no signal has been accepted yet: there is no latest type")
        w = np.exp(self._log_w)
        return np.bincount(self._history[:, -1], weights=w, minlength=len(self.model.type_names))

    def absorbing_probs(self, static: int | None = None) -> np.ndarray:
        a = self.model.absorbing_type
        if a is None:
            return np.zeros(self.n_signals)
        w = np.exp(self._log_w)
        if static is not None:
            w = np.where(self._static == static, w, 0.0)
            w = w / w.sum()
        return w @ (self._history == a)

    def sample(self, rng: np.random.Generator, size: int) -> Samples:
        p = np.exp(self._log_w)
        idx = rng.choice(p.size, size=size, p=p / p.sum())
        return Samples(static=self._static[idx].astype(np.int64), types=self._history[idx].copy())
