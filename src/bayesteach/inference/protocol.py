"""The contract between a task model and the inference engines.

A task model (for example :mod:`bayesteach.models.woodward2009`) describes, for a batch of
hypotheses at once, everything an engine needs, and nothing about how the engine stores them:

* ``S`` *static* hypotheses (e.g. every (Mov, WRT) pair), with a log prior;
* ``T`` latent *types* per signal (e.g. final / attention / distance);
* for each signal, the log of (motion model x measurement model) for every type.

**The merge key.** A hypothesis is a static index ``s`` plus a type history ``T^m``. The model
declares ``absorbing_type``: once a signal of that type has occurred, every later signal is of
that type too, and the model promises that its factors depend on the type history only through
the index ``k`` (1-based) of the *first* signal of that type, with ``k = 0`` while there has been
none. That index is the merge key (model.md, "Collapsing"): hypotheses with equal
``(s, key)`` have the same future and can be merged exactly. A model with
``absorbing_type = None`` promises its factors do not depend on the type history at all.

The factors therefore come in two calls:

``log_open(step, static)``
    for hypotheses with key 0 (no absorbing signal yet): ``(..., T)`` array of
    ``log p(T_i = t | ...) + log p(O_i | T_i = t, ...)``, ``static`` any int array shape.
``log_absorbed(step, static, key)``
    for hypotheses whose first absorbing signal was ``key`` (``1 <= key <= m``): the same
    quantity for ``t = absorbing_type`` (the only possible type), broadcast over
    ``static`` and ``key``.

The model keeps what it needs of past accepted signals in a *context* that it creates
(:meth:`TaskModel.start`) and advances (:meth:`TaskModel.accept`); engines hold it but never
look inside. ``prepare`` does all per-signal precomputation and must not change the context,
so a rejected signal (inconsistent evidence) leaves no trace.

**Forgetting merge keys (optional).** A model may define

``retain_keys(context, keys)``
    the engine will ask for no merge key ``1..m`` outside ``keys`` (an int array) again;
    keys of later signals may still come. The model may then drop what it keeps for the
    others (in place), so that ``prepare`` costs O(kept keys) rather than O(m). An engine
    that never calls it must see the model behave exactly as before; an engine that calls
    it must not ask for a dropped key afterwards. :class:`~bayesteach.inference.Engine`
    calls it after each accepted signal with the keys the engine's own
    :meth:`~bayesteach.inference.Engine._retained_keys` names (``collapsed``: the columns
    it still holds; ``particles``: the keys its particles hold).

**Trajectory evidence (optional).** A model may also read what happens *between* signals
(the watched trajectory: e.g. the teacher stayed silent while the robot did something worth
rewarding). Such evidence reweights hypotheses and adds no latent type. A model that takes
it defines three more methods, used by :meth:`Engine.watch`:

``prepare_watch(context, observation)``
    the step for one watched observation (``None``: nothing to weigh); must not change the
    context.
``log_watch(step, static, key)``
    broadcast ``(static, key)`` log factor, ``key`` the merge key (0: no absorbing signal).
    For ``collapsed`` to stay exact the factor may depend on the type history only through
    the merge key, the same promise the signal factors make.
``accept_watch(context, step)``
    advance the context (in place).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["TaskModel"]


@runtime_checkable
class TaskModel(Protocol):
    """A task model consumed by every engine. See the module docstring for the semantics."""

    #: names of the static hidden variables, e.g. ``("mov", "wrt")``
    static_names: tuple[str, ...]
    #: ``(S, len(static_names))`` int array: row ``s`` gives the values of hypothesis ``s``
    static_values: np.ndarray
    #: names of the per-signal latent types, e.g. ``("final", "attention", "distance")``
    type_names: tuple[str, ...]
    #: index into ``type_names`` of the absorbing type that defines the merge key, or None
    absorbing_type: int | None

    def log_prior(self) -> np.ndarray:
        """``(S,)`` log prior over static hypotheses, normalised."""

    def start(self, observation: Any) -> Any:
        """A new context holding the start state (index 0)."""

    def prepare(self, context: Any, observation: Any) -> Any:
        """Precompute signal ``i = m + 1`` against ``context``; must not modify ``context``."""

    def log_open(self, step: Any, static: np.ndarray) -> np.ndarray:
        """``static.shape + (T,)`` log factors of hypotheses with merge key 0."""

    def log_absorbed(self, step: Any, static: np.ndarray, key: np.ndarray) -> np.ndarray:
        """Broadcast ``(static, key)`` log factor of the absorbing type, for keys ``1..m``."""

    def accept(self, context: Any, step: Any) -> None:
        """Advance ``context`` by the accepted signal ``step`` (in place)."""
