"""Geometry of a :class:`~bayesteach.snapshot.Snapshot` (model.md, "Observations").

The one place where distances and bearings are computed; the models, the simulator, the
teachers and the figures all call these.
"""

from __future__ import annotations

import math

import numpy as np

from .snapshot import Snapshot

__all__ = ["wrap_angle", "distances", "bearings", "separations", "separation"]

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle):
    """Wrap angles into (-pi, pi] (``pi`` stays ``pi``, ``-pi`` becomes ``pi``).

    Parameters
    ----------
    angle : float or ndarray of float64

    Returns
    -------
    float or ndarray of float64
        Same shape, each value in (-pi, pi].
    """
    if isinstance(angle, float | int):  # scalar fast path, same arithmetic
        w = math.pi - (math.pi - angle) % _TWO_PI
        return w + _TWO_PI if w <= -math.pi else w
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, dtype=np.float64), _TWO_PI)
    # np.mod may round up to exactly 2 pi for inputs just below an odd multiple of pi
    wrapped = np.where(wrapped <= -np.pi, wrapped + _TWO_PI, wrapped)
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def distances(snap: Snapshot) -> np.ndarray:
    """``(B,)`` distance from the robot's centre to each ball's centre, ``D(j)``.

    Works on anything with ``robot`` (3,) and ``balls`` (B, 2): a Snapshot or a WorldState.
    """
    return np.hypot(snap.balls[:, 0] - snap.robot[0], snap.balls[:, 1] - snap.robot[1])


def bearings(snap: Snapshot) -> np.ndarray:
    """``(B,)`` angle the robot must rotate to face each ball, ``Θ(j)``, in (-pi, pi]."""
    dx = snap.balls[:, 0] - snap.robot[0]
    dy = snap.balls[:, 1] - snap.robot[1]
    return wrap_angle(np.arctan2(dy, dx) - snap.robot[2])


def separations(snap: Snapshot) -> np.ndarray:
    """``(B+1, B+1)`` matrix ``dist(a, b)`` with index 0 the robot: ``dist(0, b) = D(b)``."""
    pts = np.empty((snap.balls.shape[0] + 1, 2))
    pts[0] = snap.robot[:2]
    pts[1:] = snap.balls
    d = pts[:, None, :] - pts[None, :, :]
    return np.hypot(d[..., 0], d[..., 1])


def separation(snap: Snapshot, a: int, b: int) -> float:
    """``dist(a, b)`` for one pair (0 is the robot), without building the matrix."""
    pa = snap.robot[:2] if a == 0 else snap.balls[a - 1]
    pb = snap.robot[:2] if b == 0 else snap.balls[b - 1]
    return math.hypot(pa[0] - pb[0], pa[1] - pb[1])
