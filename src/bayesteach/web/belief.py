"""What the page shows of a model's belief, for any model (the Readout protocol).

The page knows no model: every panel it draws comes from here, built from the model's
:class:`~bayesteach.models.base.Readout` (``task_names``, ``value_label``, ``learned_task``,
``describe``) and the engine's :class:`~bayesteach.inference.Posterior`.

``belief``
    ``{"panels": [...], "learned": {...}}``. One panel per task variable
    (``model.task_names``): ``kind = "bars"`` for a variable with at most
    :data:`BAR_MAX_VALUES` values (``values``, ``labels`` from ``model.value_label``,
    ``probs``), ``kind = "curve"`` for more (``values``, ``probs``, ``tick`` a label template
    such as ``"{} mm"``, ``given`` the condition in words or None). A curve is the model's
    ``<name>_curve(posterior, mov=, wrt=)`` given the most probable pair when the model has
    one (progress: ``separation_curve``), with ``learned`` the learned task's distance (the
    number the page's banner says, marked on the curve), else the plain marginal
    (``learned`` None). Every panel has its
    ``entropy_bits`` and ``max_entropy_bits`` (:meth:`Posterior.max_entropy`).
``reading``
    How the model read the latest press: ``[{"type": name, "p": p}, ...]`` from
    :meth:`Posterior.type_marginal`, most probable first.
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np

from ..inference.posterior import entropy_bits
from ..models import LearnedTask

__all__ = ["BAR_MAX_VALUES", "belief_json", "describe_learned", "learned_json",
           "reading_json"]

BAR_MAX_VALUES = 12
"""A task variable with more values than this is drawn as a curve, not as bars."""

#: per model, per variable: (sorted values, each hypothesis's position among them, max bits)
_INDEX_CACHE: weakref.WeakKeyDictionary[Any, dict[str, tuple[np.ndarray, np.ndarray, float]]] \
    = weakref.WeakKeyDictionary()


def describe_learned(lt: LearnedTask, model: Any = None) -> str:
    """The learned task in words and how sure: ``"move ball 1 to 305 mm from ball 2, 93 % sure"``.

    The words are the model's own (``model.describe``); without a model, the generic
    sentence in centimetres (``"move ball 1 to 31 cm from ball 2, 93 % sure"``).
    """
    sure = f"{math.floor(100 * lt.probability + 0.5)} % sure"
    if model is not None:
        return f"{model.describe(lt)}, {sure}"
    what = "the robot itself" if lt.mov == 0 else f"ball {lt.mov}"
    if lt.distance_mm is None:
        return f"move {what} relative to ball {lt.wrt} (no distance yet), {sure}"
    cm = math.floor(lt.distance_mm / 10 + 0.5)  # half up: 305 mm is 31 cm
    return f"move {what} to {cm} cm from ball {lt.wrt}, {sure}"


def learned_json(lt: LearnedTask, model: Any = None) -> dict[str, Any]:
    """``{mov, wrt, distance_mm, probability, confident, text, describe}`` of a learned task.

    ``describe`` is the model's sentence (``model.describe``), ``text`` adds how sure.
    """
    return {"mov": lt.mov, "wrt": lt.wrt, "distance_mm": lt.distance_mm,
            "probability": lt.probability, "confident": bool(lt.confident),
            "text": describe_learned(lt, model),
            "describe": model.describe(lt) if model is not None else None}


def reading_json(type_marginal: dict[str, float] | None) -> list[dict[str, Any]]:
    """How the latest press was read: its type marginal, most probable first."""
    if not type_marginal:
        return []
    items = sorted(type_marginal.items(), key=lambda kv: -kv[1])
    return [{"type": name, "p": float(p)} for name, p in items]


def _index(model: Any, posterior: Any, name: str) -> tuple[np.ndarray, np.ndarray, float]:
    """Sorted values of ``name``, each hypothesis's position among them, the max entropy."""
    try:
        per_model = _INDEX_CACHE.setdefault(model, {})
    except TypeError:  # a model that cannot be weakly referenced: no cache
        per_model = {}
    hit = per_model.get(name)
    if hit is None:
        col = model.static_values[:, model.static_names.index(name)]
        values, inverse = np.unique(col, return_inverse=True)
        hit = per_model[name] = (values, inverse.ravel(), posterior.max_entropy(name))
    return hit


def belief_json(model: Any, posterior: Any, context: Any,
                learned: LearnedTask | None = None) -> dict[str, Any]:
    """The panels of every task variable and the learned task (module docstring).

    Parameters
    ----------
    model : a registered model (TaskModel and Readout)
    posterior : Posterior
    context : the engine's model context (``learned_task`` may need it)
    learned : LearnedTask, optional
        ``model.learned_task(posterior, context)`` if already computed.
    """
    lt = learned if learned is not None else model.learned_task(posterior, context)
    p = posterior.static_probs()  # once: every marginal below is a bincount of it
    panels = []
    for name in model.task_names:
        values, inverse, max_bits = _index(model, posterior, name)
        marg = np.bincount(inverse, weights=p, minlength=values.size)
        panel: dict[str, Any] = {"name": name, "entropy_bits": entropy_bits(marg),
                                 "max_entropy_bits": max_bits}
        if values.size <= BAR_MAX_VALUES:
            panel.update(kind="bars", values=[int(v) for v in values],
                         labels=[model.value_label(name, int(v)) for v in values],
                         probs=[float(x) for x in marg])
        else:
            xs, ps, given, mark = values, marg, None, None
            curve = getattr(model, f"{name}_curve", None)
            if callable(curve):
                xs, ps = curve(posterior, mov=lt.mov, wrt=lt.wrt)
                given = (f"given {model.value_label('mov', lt.mov)} "
                         f"and {model.value_label('wrt', lt.wrt)}")
                # the learned task's distance, the number the banner says, on this curve
                # (to 1e-3 mm: rounded to 0.1 mm first, 365.46 became 365.5, which the page
                # rounds to 366 while the banner's "365 mm" rounds the number itself)
                mark = None if lt.distance_mm is None else round(float(lt.distance_mm), 3)
            v0 = int(values[0])
            label = model.value_label(name, v0)
            tick = label.replace(str(v0), "{}", 1) if str(v0) in label else "{}"
            panel.update(kind="curve", values=[round(float(x), 3) for x in xs],
                         probs=[round(float(x), 7) for x in ps], tick=tick, given=given,
                         learned=mark)
        panels.append(panel)
    return {"panels": panels, "learned": learned_json(lt, model)}
