"""Resampling schemes: offspring indices of a weighted population.

Pure functions ``(rng, weights (N,), n) -> indices (n,)``, picked by name from
:data:`RESAMPLERS`; the particle filter (:mod:`bayesteach.inference.particles`) resamples with
one of them when its effective sample size falls too low.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable

import numpy as np

from ..registry import Registry

__all__ = ["RESAMPLERS", "Resampler", "systematic", "stratified", "residual", "multinomial"]

#: ``(rng, weights (N,), n) -> indices (n,)``: offspring of a weighted population
Resampler = Callable[[np.random.Generator, np.ndarray, int], np.ndarray]


def _cumulative(weights: np.ndarray, n: int) -> tuple[np.ndarray, float, int]:
    """Checked cumulative weights, their total and the last index with positive weight."""
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"weights must be a non-empty 1-D array, got shape {w.shape}")
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 0:
        raise ValueError(f"n must be a non-negative int, got {n!r}")
    if not np.all(w >= 0):  # also rejects NaN
        raise ValueError("weights must be non-negative")
    c = np.cumsum(w)
    total = float(c[-1])
    if not (math.isfinite(total) and total > 0):
        raise ValueError(f"weights must have a positive finite sum, got {total}")
    last = w.size - 1 - int(np.argmax(w[::-1] > 0))
    return c, total, last


def _invert(c: np.ndarray, u: np.ndarray, last: int) -> np.ndarray:
    """Index ``i`` with ``c[i-1] <= u < c[i]``: zero-weight entries are never chosen.

    ``u`` lies in ``[0, total)`` up to rounding; a ``u`` rounded up to ``total`` maps to the last
    positive-weight index.
    """
    return np.minimum(np.searchsorted(c, u, side="right"), last)


def multinomial(rng: np.random.Generator, weights: np.ndarray, n: int) -> np.ndarray:
    """``n`` independent draws from ``weights / weights.sum()``.

    Offspring counts are Multinomial(n, w): unbiased, ``Var = n w (1 - w)``, no bounds.
    """
    c, total, last = _cumulative(weights, n)
    return _invert(c, rng.random(n) * total, last)


def stratified(rng: np.random.Generator, weights: np.ndarray, n: int) -> np.ndarray:
    """One uniform draw in each of the ``n`` strata ``[k/n, (k+1)/n)`` of the weight CDF.

    Unbiased; a particle's offspring count lies within ``floor(n w) - 1 .. ceil(n w) + 1``.
    Sorted output.
    """
    c, total, last = _cumulative(weights, n)
    u = (np.arange(n) + rng.random(n)) * (total / n)
    return _invert(c, u, last)


def systematic(rng: np.random.Generator, weights: np.ndarray, n: int) -> np.ndarray:
    """The strata of :func:`stratified` with one shared offset: ``u_k = (k + U) / n``.

    Unbiased; each offspring count is ``floor(n w)`` or ``ceil(n w)``. Sorted output.
    """
    c, total, last = _cumulative(weights, n)
    u = (np.arange(n) + rng.random()) * (total / n)
    return _invert(c, u, last)


def residual(rng: np.random.Generator, weights: np.ndarray, n: int) -> np.ndarray:
    """``floor(n w)`` copies of each particle, the remaining ``R`` drawn multinomially.

    The residual draws use weights ``n w - floor(n w)``. Unbiased; each offspring count is at
    least ``floor(n w)`` (and at most ``floor(n w) + R``).
    """
    c, total, last = _cumulative(weights, n)
    nw = np.asarray(weights, dtype=np.float64) * (n / total)
    base = np.floor(nw).astype(np.int64)
    r = n - int(base.sum())
    if r < 0:  # rounding pushed some n w up to an integer: take back where the excess is least
        held = np.flatnonzero(base > 0)
        base[held[np.argsort((nw - base)[held])[:-r]]] -= 1
        r = 0
    idx = np.repeat(np.arange(nw.size), base)
    if r:
        frac = nw - base
        idx = np.concatenate([idx, multinomial(rng, frac, r)])
    return idx


#: resampling schemes by name: ``RESAMPLERS["systematic"](rng, weights, n)``
RESAMPLERS: Registry[Resampler] = Registry("resampling scheme", {
    "systematic": systematic,
    "stratified": stratified,
    "residual": residual,
    "multinomial": multinomial,
})
