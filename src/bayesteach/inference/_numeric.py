"""Lean log-space reductions for the engines' hot paths.

``scipy.special.logsumexp`` spends more per call in dispatch alone (array-API machinery)
than a whole collapsed update should take (BENCHMARKS.md, "Update latency"); these do the
same arithmetic with plain NumPy: shift by the maximum (0 where a slice is all ``-inf``),
exponentiate once, sum, log.
The result is the same to the last bit for any slice that contains its own maximum.
"""

from __future__ import annotations

import numpy as np

__all__ = ["logsumexp", "exp_below"]

#: exp(-700) ~ 1e-304: a term this far below the largest one cannot change a float64 sum
_FLOOR = -700.0


def exp_below(a: np.ndarray, top: float) -> np.ndarray:
    """``exp(a - top)`` for ``a <= top``, a new array.

    Terms more than 700 nats below ``top`` are set to exactly 0 rather than computed: they
    cannot change a sum that contains ``exp(0) = 1``, and the CPU's slow path for underflowing
    exponentials would otherwise cost 3-20x the whole operation. Log weights are never touched.
    """
    e = np.subtract(a, top)
    keep = e >= _FLOOR
    np.maximum(e, _FLOOR, out=e)
    np.exp(e, out=e)            # in place: one new array (a large temporary costs page faults)
    np.multiply(e, keep, out=e)
    return e


def logsumexp(a: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """``log(sum(exp(a), axis))``, exact for slices that are all ``-inf`` (gives ``-inf``)."""
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        out = np.log(np.sum(exp_below(a, m), axis=axis, keepdims=True)) + m
    return out.item() if axis is None else np.squeeze(out, axis=axis)
