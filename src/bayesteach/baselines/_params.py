"""Validation of the baselines' parameter dataclasses, in one place (naming the bad one)."""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

__all__ = ["check_params", "STATE_FEATURES"]

#: the discretised states a tabular learner can use (see :mod:`.tabular`)
STATE_FEATURES = ("held", "held+faced", "held+faced+bins")


def _real(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def check_params(params: Any, rules: dict[str, tuple[str, float, float]]) -> None:
    """Check every field of ``params`` against ``rules[name] = (kind, lo, hi)``.

    ``kind``: ``"[]"`` a real in ``[lo, hi]``, ``"(]"`` in ``(lo, hi]``, ``"()"`` in
    ``(lo, hi)``, ``"state"`` one of :data:`STATE_FEATURES`. Raises ``ValueError`` naming
    the first bad field.
    """
    cls = type(params).__name__
    for f in fields(params):
        v = getattr(params, f.name)
        kind, lo, hi = rules[f.name]
        if kind == "state":
            if v not in STATE_FEATURES:
                raise ValueError(f"{cls}.{f.name} must be one of "
                                 f"{', '.join(STATE_FEATURES)}, got {v!r}")
            continue
        ok = _real(v) and {
            "[]": lo <= v <= hi, "(]": lo < v <= hi, "()": lo < v < hi, "[)": lo <= v < hi,
        }[kind]
        if not ok:
            lb = "[" if kind[0] == "[" else "("
            rb = "]" if kind[1] == "]" else ")"
            raise ValueError(f"{cls}.{f.name} must be a number in {lb}{lo:g}, {hi:g}{rb}, "
                             f"got {v!r}")
