"""What the overhead camera reports at one instant: the robot's pose, the balls, the held ball.

This is the one world-state type shared by the session file, the models, the simulator and
the web app. Units: millimetres and radians (heading from +x, counter-clockwise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Snapshot", "pose_and_balls"]


def pose_and_balls(robot: object, balls: object) -> tuple[np.ndarray, np.ndarray]:
    """Validated float64 copies of a robot pose ``[x, y, heading]`` and ``(B, 2)`` balls."""
    robot = np.array(robot, dtype=np.float64)
    balls = np.array(balls, dtype=np.float64)
    if robot.shape != (3,):
        raise ValueError(f"robot must be [x, y, heading], got shape {robot.shape}")
    if balls.ndim != 2 or balls.shape[1] != 2 or balls.shape[0] < 1:
        raise ValueError(f"balls must have shape (B, 2), got {balls.shape}")
    if not (np.isfinite(robot).all() and np.isfinite(balls).all()):
        raise ValueError("robot and ball coordinates must be finite")
    return robot, balls


@dataclass(frozen=True, eq=False)
class Snapshot:
    """The observed world at one instant.

    Parameters
    ----------
    robot : (3,) ndarray of float64
        ``[x_mm, y_mm, heading_rad]``.
    balls : (B, 2) ndarray of float64
        Row ``j - 1`` is the centre of ball ``j`` (balls are numbered 1..B).
    held : int
        The ball in the robot's ring, 0 for none.
    """

    robot: np.ndarray
    balls: np.ndarray
    held: int

    def __post_init__(self) -> None:
        robot, balls = pose_and_balls(self.robot, self.balls)
        held = int(self.held)
        if held != self.held or not 0 <= held <= balls.shape[0]:
            raise ValueError(f"held must be 0..{balls.shape[0]}, got {self.held!r}")
        robot.flags.writeable = False
        balls.flags.writeable = False
        object.__setattr__(self, "robot", robot)
        object.__setattr__(self, "balls", balls)
        object.__setattr__(self, "held", held)

    @classmethod
    def trusted(cls, robot: np.ndarray, balls: np.ndarray, held: int) -> Snapshot:
        """A snapshot of arrays already valid and read-only (the simulator's), unchecked."""
        snap = object.__new__(cls)
        object.__setattr__(snap, "robot", robot)
        object.__setattr__(snap, "balls", balls)
        object.__setattr__(snap, "held", held)
        return snap

    @property
    def n_balls(self) -> int:
        return self.balls.shape[0]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Snapshot):
            return NotImplemented
        return (
            self.held == other.held
            and np.array_equal(self.robot, other.robot)
            and np.array_equal(self.balls, other.balls)
        )

    def __hash__(self) -> int:
        return hash((self.held, self.robot.tobytes(), self.balls.tobytes()))
