"""The task a teacher has in mind: which ball to move, with respect to which, how far.

:class:`Task` holds model.md's hidden ``(Mov, WRT)`` ("Hidden variables") and the separation
the teacher wants; the simulated teachers (:mod:`bayesteach.teaching.teachers`) watch for it.
Re-exported as :class:`bayesteach.Task` and :class:`bayesteach.teaching.Task`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import separation
from .snapshot import Snapshot

__all__ = ["Task"]


def _is_int(v: object) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool)


def _is_real(v: object) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)


@dataclass(frozen=True)
class Task:
    """The task a teacher has in mind: hold ``mov`` at ``distance_mm`` from ``wrt``.

    Parameters
    ----------
    mov : int
        The ball to move, 0..B; 0 means the robot moves itself (model.md, "Hidden
        variables").
    wrt : int
        The ball it is moved with respect to, 1..B, ``wrt != mov``.
    distance_mm : float
        The desired centre-to-centre separation ``dist(Mov, WRT)`` in mm, > 0.

    ``B`` is not known here; :meth:`separation` and :meth:`achieved` check the indices
    against the snapshot they are given.
    """

    mov: int
    wrt: int
    distance_mm: float

    def __post_init__(self) -> None:
        if not _is_int(self.mov) or self.mov < 0:
            raise ValueError(f"Task.mov must be an int >= 0 (0: the robot), got {self.mov!r}")
        if not _is_int(self.wrt) or self.wrt < 1:
            raise ValueError(f"Task.wrt must be an int >= 1, got {self.wrt!r}")
        if self.wrt == self.mov:
            raise ValueError(f"Task.wrt must differ from Task.mov, got both {self.wrt!r}")
        if not _is_real(self.distance_mm) or not (
            math.isfinite(self.distance_mm) and self.distance_mm > 0
        ):
            raise ValueError(f"Task.distance_mm must be finite and > 0, got {self.distance_mm!r}")
        object.__setattr__(self, "mov", int(self.mov))
        object.__setattr__(self, "wrt", int(self.wrt))
        object.__setattr__(self, "distance_mm", float(self.distance_mm))

    def check_fits(self, snap: Snapshot) -> None:
        """Raise ``ValueError`` if ``mov`` or ``wrt`` is not a ball of ``snap``."""
        b = snap.n_balls
        if self.mov > b or self.wrt > b:
            raise ValueError(
                f"task (mov={self.mov}, wrt={self.wrt}) does not fit a world of {b} balls"
            )

    def separation(self, snap: Snapshot) -> float:
        """``dist(Mov, WRT)`` in mm, centre to centre; for Mov = 0 the robot's centre to WRT.

        This is model.md's ``dist(a, b)`` with ``dist(0, b) = D(b)``.
        """
        self.check_fits(snap)
        return separation(snap, self.mov, self.wrt)

    def achieved(self, snap: Snapshot, tolerance_mm: float) -> bool:
        """Whether ``snap`` shows the task done to within ``tolerance_mm``.

        Mov is held (for Mov = 0: nothing is held, ``H == Mov`` either way) and
        ``|separation - distance_mm| <= tolerance_mm``.
        """
        return snap.held == self.mov and abs(self.separation(snap) - self.distance_mm) \
            <= tolerance_mm
