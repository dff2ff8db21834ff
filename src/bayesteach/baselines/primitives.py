"""The robot's primitives as a discrete action set, and what a snapshot looks like to a baseline.

Every baseline acts through the same controller goals as the Bayesian robot
(:mod:`bayesteach.world.controller`), picked from one fixed list of *primitives*:

==================  =================================================================
primitive           controller goals (``H`` the held ball in the snapshot)
==================  =================================================================
``face j``          ``Face(j)``
``capture j``       ``Capture(j)`` (puts a different held ball down first)
``release``         ``Release()``
``toward j, s``     ``Approach(j, s)`` if ``H = 0`` (the robot itself, model.md's
                    ``dist(0, j) = D(j)``), else ``Carry(j, s)`` (the held ball)
==================  =================================================================

``s`` takes the *levels* ``150, 200, ..., 900`` mm (:data:`LEVELS_MM`), the range of the
evaluated separations, 50 mm apart so that a level always lies within the teachers'
30 mm tolerance of the true separation (``tolerance_mm``). A primitive is *valid* when it
can make sense in the current state: ``face j`` / ``capture j`` / ``toward j, .`` for
``j != H``, ``release`` only while holding.

*Random primitive* (the exploration of every baseline, :func:`random_primitive`): the kind
uniform among the valid kinds (face, capture, toward, and release while holding), then the
ball uniform among the valid balls, then (toward) the level uniform. Drawing the kind first
makes a capture as likely as a face, instead of 1 in 40 among all primitives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import bearings, distances, separation
from ..snapshot import Snapshot
from ..world.controller import Approach, Capture, Carry, Face, Goal, Release

__all__ = [
    "CAPTURE",
    "FACE",
    "KINDS",
    "LEVELS_MM",
    "RELEASE",
    "TOWARD",
    "Primitive",
    "faced_ball",
    "mover_separations",
    "primitive_set",
    "random_primitive",
    "valid_mask",
]

FACE, CAPTURE, RELEASE, TOWARD = "face", "capture", "release", "toward"
KINDS = (FACE, CAPTURE, TOWARD, RELEASE)

#: separations the ``toward`` primitives aim for (mm)
LEVELS_MM: tuple[float, ...] = tuple(150.0 + 50.0 * k for k in range(16))


@dataclass(frozen=True)
class Primitive:
    """One primitive action (module docstring). ``ball`` is 0 for ``release``."""

    kind: str
    ball: int = 0
    level_mm: float = 0.0

    def goals(self, held: int) -> tuple[Goal, ...]:
        """The controller goals that perform this primitive when ``held`` is held."""
        if self.kind == FACE:
            return (Face(self.ball),)
        if self.kind == CAPTURE:
            return (Capture(self.ball),)
        if self.kind == RELEASE:
            return (Release(),)
        if held == 0:
            return (Approach(self.ball, self.level_mm),)
        return (Carry(self.ball, self.level_mm),)

    def __str__(self) -> str:
        if self.kind == RELEASE:
            return "release"
        if self.kind == TOWARD:
            return f"toward {self.ball} {self.level_mm:.0f}"
        return f"{self.kind} {self.ball}"


def primitive_set(n_balls: int, levels: tuple[float, ...] = LEVELS_MM) -> tuple[Primitive, ...]:
    """All primitives in a fixed order: face j, capture j, toward (j, level), release."""
    out = [Primitive(FACE, j) for j in range(1, n_balls + 1)]
    out += [Primitive(CAPTURE, j) for j in range(1, n_balls + 1)]
    out += [Primitive(TOWARD, j, float(s)) for j in range(1, n_balls + 1) for s in levels]
    out.append(Primitive(RELEASE))
    return tuple(out)


def valid_mask(prims: tuple[Primitive, ...], held: int) -> np.ndarray:
    """``(A,)`` bool: which primitives are valid with ``held`` held (module docstring)."""
    return np.array([held != 0 if p.kind == RELEASE else p.ball != held for p in prims])


def random_primitive(prims: tuple[Primitive, ...], held: int, rng: np.random.Generator) -> int:
    """Index of a random valid primitive: kind, then ball, then level uniform (docstring)."""
    ok = valid_mask(prims, held)
    kinds = [k for k in KINDS if any(ok[i] and prims[i].kind == k for i in range(len(prims)))]
    kind = kinds[int(rng.integers(len(kinds)))]
    balls = sorted({p.ball for p, v in zip(prims, ok, strict=True) if v and p.kind == kind})
    ball = balls[int(rng.integers(len(balls)))]
    idx = [i for i, p in enumerate(prims) if ok[i] and p.kind == kind and p.ball == ball]
    return idx[int(rng.integers(len(idx)))]


def faced_ball(snap: Snapshot, tolerance_deg: float) -> int:
    """The free ball the robot faces (smallest ``|Θ(j)| < tolerance_deg``), 0 for none."""
    theta = np.abs(bearings(snap))
    if snap.held:
        theta[snap.held - 1] = np.inf
    j = int(np.argmin(theta))
    return j + 1 if theta[j] < math.radians(tolerance_deg) else 0


def mover_separations(snap: Snapshot) -> np.ndarray:
    """``(B+1,)`` separation of *the thing being moved* from each ball; index 0 unused.

    The held ball if any (``dist(H, j)``), else the robot (``D(j)``); the held ball's own
    entry is 0.
    """
    out = np.zeros(snap.n_balls + 1)
    if snap.held == 0:
        out[1:] = distances(snap)
    else:
        for j in range(1, snap.n_balls + 1):
            out[j] = 0.0 if j == snap.held else separation(snap, snap.held, j)
    return out
