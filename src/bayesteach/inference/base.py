"""What every engine shares: the update cycle around a model context."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from ._numeric import logsumexp
from .errors import InconsistentEvidence
from .posterior import Posterior
from .protocol import TaskModel

__all__ = ["Engine", "normalise_log"]


def normalise_log(log_w: np.ndarray, signal_index: int) -> tuple[np.ndarray, float]:
    """Return ``(log_w - logsumexp(log_w), logsumexp(log_w))``; a new array.

    Raises
    ------
    InconsistentEvidence
        When every entry is ``-inf`` (no hypothesis explains the signal).
    """
    lse = float(logsumexp(log_w))
    if not np.isfinite(lse):
        raise InconsistentEvidence(signal_index)
    return log_w - lse, lse


class Engine(ABC):
    """Exact or approximate filtering over a :class:`TaskModel`.

    Subclasses implement :meth:`_propose` (compute the new state without touching the current
    one) and :meth:`_commit`; the base class makes the update atomic: a signal whose
    evidence is inconsistent raises :class:`InconsistentEvidence` and changes nothing.
    """

    name: str = ""

    def __init__(self, model: TaskModel, start: Any) -> None:
        if not isinstance(model, TaskModel):
            raise TypeError(f"model must implement bayesteach.inference.TaskModel, got {model!r}")
        self.model = model
        self.context = model.start(start)
        self.n_signals = 0
        self.log_evidence = 0.0

    @property
    def watches(self) -> bool:
        """Whether the model takes evidence from the watched trajectory (see :meth:`watch`)."""
        return callable(getattr(self.model, "prepare_watch", None))

    def watch(self, observation: Any) -> None:
        """Reweight by evidence that adds no latent type: a watched state between signals.

        The model's ``prepare_watch(context, observation)`` returns a step (or ``None``: no
        evidence), ``log_watch(step, static, key)`` its log factor by static hypothesis and
        merge key, and ``accept_watch(context, step)`` advances the context. Like
        :meth:`update` it is atomic: evidence every hypothesis rules out raises
        :class:`InconsistentEvidence` and changes nothing. A model without ``prepare_watch``
        takes no such evidence and this does nothing (filterpy's predict/update split:
        this is an update with no new hidden variable).
        """
        if not self.watches:
            return
        step = self.model.prepare_watch(self.context, observation)
        if step is None:
            return
        proposal, log_norm = self._propose_watch(step)
        self._commit_watch(proposal)
        self.model.accept_watch(self.context, step)
        if log_norm:        # 0: none, or an engine that adds it when it next normalises
            self.log_evidence += log_norm

    def _propose_watch(self, step: Any) -> tuple[Any, float]:
        raise NotImplementedError(f"engine {self.name!r} cannot take trajectory evidence")

    def _commit_watch(self, proposal: Any) -> None:
        raise NotImplementedError(f"engine {self.name!r} cannot take trajectory evidence")

    def update(self, observation: Any) -> None:
        """Incorporate one signal observed with ``observation`` (model.md, Eq. 5)."""
        step = self.model.prepare(self.context, observation)
        proposal, log_norm = self._propose(step)  # raises InconsistentEvidence; no state changed
        self._commit(proposal)
        self.model.accept(self.context, step)
        self.n_signals += 1
        self.log_evidence += log_norm
        retain = getattr(self.model, "retain_keys", None)
        if retain is not None:
            keys = self._retained_keys()
            if keys is not None:
                retain(self.context, keys)

    def _retained_keys(self) -> np.ndarray | None:
        """The merge keys ``>= 1`` this engine can still ask the model for, or None (every
        key: the default). After each accepted signal they are passed to the model's optional
        ``retain_keys`` hook (protocol.py, "Forgetting merge keys")."""
        return None

    @abstractmethod
    def _propose(self, step: Any) -> tuple[Any, float]:
        """The normalised new state and the log normaliser (log p(O_i | O^{i-1}))."""

    @abstractmethod
    def _commit(self, proposal: Any) -> None:
        """Install a proposal from :meth:`_propose`."""

    @abstractmethod
    def posterior(self) -> Posterior:
        """A read-only view of the current posterior; later updates do not change it."""
