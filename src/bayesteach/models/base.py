"""What every task model reports above its factors: the learned task and how to say it."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["LearnedTask", "describe_task"]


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
