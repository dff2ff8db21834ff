"""What every task model reports above its factors: the learned task and how to say it.

The engines need only :class:`bayesteach.inference.TaskModel`. Everything above them (the
teaching loop, replay, the CLI, the web page, the evaluation) also uses :class:`Readout`,
which every registered model implements; the ``info`` selector additionally needs
:class:`Acting`. Layers above the models use these and nothing else of a model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Acting", "LearnedTask", "Readout", "describe_task"]


@dataclass(frozen=True)
class LearnedTask:
    """The task a model has learned: hold ``mov`` at ``distance_mm`` from ``wrt``.

    ``distance_mm`` is None while the model cannot name a separation yet; ``probability`` is
    the posterior probability of the (mov, wrt) pair (woodward2009: of the static hypothesis,
    the same thing); ``confident`` says whether the model would tell the teacher so.
    """

    mov: int
    wrt: int
    distance_mm: float | None
    probability: float
    confident: bool = False


def describe_task(mov: int, wrt: int, distance_mm: float | None) -> str:
    """The task in words: "move ball 1 to 305 mm from ball 2"."""
    what = "the robot itself" if mov == 0 else f"ball {mov}"
    where = "some distance" if distance_mm is None else f"{distance_mm:.0f} mm"
    return f"move {what} to {where} from ball {wrt}"


@runtime_checkable
class Readout(Protocol):
    """What a model tells people (on top of :class:`~bayesteach.inference.TaskModel`)."""

    #: registry name, e.g. "progress"
    name: str
    #: the static variables that make up the task (panels on the page), e.g. ("mov", "wrt")
    task_names: tuple[str, ...]
    #: signal kinds the model reads; others are skipped (session-format.md)
    signal_kinds: frozenset[str]
    #: the selector the loop uses with this model unless told otherwise
    default_selector: str

    def learned_task(self, posterior: Any, context: Any) -> LearnedTask:
        """The task as learned so far (``confident``: the model would say so)."""

    def describe(self, lt: LearnedTask) -> str:
        """The learned task in words."""

    def value_label(self, name: str, value: int) -> str:
        """A value of a static variable in words: "the robot itself", "ball 2", "305 mm"."""


@runtime_checkable
class Acting(Protocol):
    """What an information-seeking selector needs of a model (the predicted press rate)."""

    #: ``(S,)`` the task each static hypothesis belongs to (habits are not the task)
    task_index: np.ndarray

    def behaviours(self, posterior: Any, context: Any, snap: Any, *,
                   world_params: Any = None) -> list:
        """Candidate behaviours (goals, label, duration_s, exploit, wait_s) for now, in the
        room ``world_params`` (a :class:`~bayesteach.world.physics.WorldParams`, or None
        when the room is not known)."""

    def press_log_silence(self, context: Any, behaviour: Any) -> np.ndarray:
        """``(S,)`` log P(no press | hypothesis) if the robot does ``behaviour``."""

    # optional: ``prompts_decision(context) -> bool``, whether the latest signal calls for a
    # new decision (False for a double tap, one press to the model: the teaching loop then
    # goes on with its plan); without it every signal does
