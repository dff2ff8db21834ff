"""Autonomous action selection during teaching.

A *selector* turns the current posterior into a plan: a short sequence of controller goals
for the robot until its next decision. Selectors are picked by name from :data:`SELECTORS`:

``sample``
    the paper's (VI.J; model.md "Action selection"): sample a hypothesis and the next signal
    from the posterior, drive the world there. Needs a model with ``sample_goals``
    (woodward2009: ``models/woodward2009_acts.py``).
``info``
    the most expected information per second about the task (docs/progress-model.md,
    section 7): the model proposes candidate behaviours and, for each, the probability of a
    press under every hypothesis; the selector scores the mutual information between the task
    and the press / silence outcome (APReL), per second, with a bonus for acting out the most
    probable task. Works with any model that provides ``behaviours`` and
    ``press_log_silence`` (the predicted press rate) and ``task_index``; a model may also
    provide ``task_press_probs`` (each task's weight and its weight with a press, summed
    over its hypotheses: the same numbers without the per-hypothesis table).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..geometry import wrap_angle
from ..inference import Posterior
from ..registry import Registry
from ..snapshot import Snapshot
from ..world.controller import Goal

__all__ = ["InfoSelector", "Plan", "Selector", "SampleSelector", "SELECTORS",
           "press_information"]


@dataclass(frozen=True)
class Plan:
    """What the robot does until the next reward or until it has waited ``wait_s``."""

    goals: tuple[Goal, ...]
    label: str                   # what the robot is doing, in words (logs, the page)
    wait_s: float | None = None  # hold this long after the last goal (None: the loop's)
    prediction: Any = None       # sample: the sampled next signal aimed for
    showing: bool = False        # acting out a task the model is confident of
    horizon_s: float | None = None  # re-plan after this long even if the goals run on
    speed_limit: float | None = None  # drive no faster (mm/s); None: the robot's top speed
    #: re-plan when the robot has not moved for this long while a goal runs (None: wait for
    #: the loop's ``goal_timeout_s``, as the paper does)
    stall_s: float | None = None


class Selector(Protocol):
    name: str

    def select(self, posterior: Posterior, model: Any, context: Any, snap: Snapshot,
               rng: np.random.Generator, *, world_params: Any = None) -> Plan:
        """A plan for the world seen in ``snap``; ``world_params``
        (:class:`~bayesteach.world.physics.WorldParams`), when given, is the room the robot
        drives in."""


class SampleSelector:
    """The paper's selector: sample (Mov, WRT, T^i) from the posterior, then the next signal.

    ``T_{i+1}, H_{i+1}, D_{i+1}, Θ_{i+1}`` are sampled from the model in that order and the
    world is driven toward them (VI.J).
    """

    name = "sample"
    #: it samples full type histories from the posterior (the engine must keep them)
    samples_type_histories = True

    def select(self, posterior: Posterior, model: Any, context: Any, snap: Snapshot,
               rng: np.random.Generator, *, world_params: Any = None) -> Plan:
        goals, label, pred = model.sample_goals(posterior, context, snap, rng)
        return Plan(goals=goals, label=label, prediction=pred)


def binary_entropy(p: np.ndarray) -> np.ndarray:
    """Entropy in nats of Bernoulli(p), elementwise; 0 at p = 0 and p = 1."""
    p = np.clip(p, 0.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -(p * np.log(p) + (1 - p) * np.log1p(-p))
    return np.nan_to_num(h, nan=0.0)


def press_information(weights: np.ndarray, p_press: np.ndarray, task: np.ndarray):
    """Mutual information (nats) between the task and "press / silence".

    ``I(task; Y) = H(Y) - sum_task P(task) H(Y | task)``, the teacher's habits marginalised
    within each task: ``P(Y = 1 | task) = sum_h P(h | task) P(Y = 1 | task, h)``.

    Parameters
    ----------
    weights : (S,) ndarray, posterior probabilities of the static hypotheses
    p_press : (S,) or (C, S) ndarray, P(at least one press | hypothesis), for one candidate
        behaviour or for C of them
    task : (S,) ndarray of int, the task each hypothesis belongs to

    Returns
    -------
    float for one candidate, (C,) ndarray for C
    """
    p = np.asarray(p_press, dtype=float)
    one = p.ndim == 1
    p = np.atleast_2d(p)
    task = np.asarray(task)
    starts = _run_starts(task)
    if starts is not None:
        # hypotheses grouped by task (the models' layout): sum each run, all candidates at once
        w_task, p_task = _sum_runs(weights, p, starts)
    else:
        n = int(task.max()) + 1
        w_task = np.bincount(task, weights=weights, minlength=n)
        p_task = np.stack([np.bincount(task, weights=weights * row, minlength=n) for row in p])
    live = w_task > 0
    p_cond = np.where(live, p_task / np.where(live, w_task, 1.0), 0.0)
    total = float(w_task.sum())
    info = binary_entropy(p_task.sum(axis=1) / total) \
        - (w_task * binary_entropy(p_cond)).sum(axis=1) / total
    return float(info[0]) if one else info


class InfoSelector:
    """Most expected information per second about the task, with the best guess shown.

    Each candidate behaviour ``b`` (from ``model.behaviours``) is scored
    ``I(task; press during b) / duration(b)``; the model's own proposal of acting out its
    most probable task gets ``(1 + exploit_bonus)`` times its score, so the teacher sees
    progress to reward. When no score reaches ``min_info`` (nats per second) nothing is worth
    asking and it acts the most probable task out (it never stands still on a belief that
    waiting will not change). When the model is confident it shows the task
    (``Plan.showing``).
    """

    name = "info"
    samples_type_histories = False

    def __init__(self, exploit_bonus: float = 0.5, min_info: float = 1e-4,
                 stall_s: float = 3.0) -> None:
        if not (isinstance(exploit_bonus, int | float) and exploit_bonus >= 0):
            raise ValueError(f"exploit_bonus must be a number >= 0, got {exploit_bonus!r}")
        if not (isinstance(min_info, int | float) and min_info >= 0):
            raise ValueError(f"min_info must be a number >= 0, got {min_info!r}")
        if not (isinstance(stall_s, int | float) and math.isfinite(stall_s) and stall_s > 0):
            raise ValueError(f"stall_s must be a positive number, got {stall_s!r}")
        self.exploit_bonus = float(exploit_bonus)
        #: a goal that has not moved the robot for this long is given up (the robot is
        #: blocked: standing still teaches the teacher nothing, and the paper's 30 s timeout
        #: is half a minute of a robot that looks broken)
        self.stall_s = float(stall_s)
        #: nats per second below which no candidate counts as a question worth asking
        self.min_info = float(min_info)
        self.last_scores: list[tuple[str, float]] = []
        self._last: tuple[str, Snapshot] | None = None   # the last motion picked, from where

    def select(self, posterior: Posterior, model: Any, context: Any, snap: Snapshot,
               rng: np.random.Generator, *, world_params: Any = None) -> Plan:
        options = model.behaviours(posterior, context, snap, world_params=world_params)
        if not options:
            return Plan(goals=(), label="wait")
        lt = model.learned_task(posterior, context)
        if lt.confident:
            show = next((b for b in options if b.exploit), None)
            if show is None:     # already doing it: hold it for the teacher to confirm
                return Plan(goals=(), label=f"showing: {model.describe(lt)}", wait_s=4.0,
                            showing=True)
            return Plan(goals=show.goals, label=f"showing: {show.label}",
                        wait_s=max(show.wait_s, 4.0), showing=True,
                        speed_limit=show.speed_mm_s, stall_s=self.stall_s)
        w = posterior.static_probs()
        # information about the task at the resolution the model says matters (its
        # decision_index when it has one: no reward for splitting hairs; several rows are
        # several partitions, averaged), else every task
        task = np.atleast_2d(getattr(model, "decision_index", model.task_index))
        fine = np.asarray(model.task_index)
        starts = _run_starts(fine)
        by_task = getattr(model, "task_press_probs", None)
        if by_task is not None and starts is not None and _unions_of_runs(task, starts):
            # the model sums its hypotheses into tasks itself (no (C, S) table)
            info = _grouped_information(*by_task(context, options, w), task[:, starts])
        else:
            batch = getattr(model, "press_log_silences", None)
            log_sil = batch(context, options) if batch is not None else \
                np.stack([model.press_log_silence(context, b) for b in options])
            info = _mean_information(w, -np.expm1(log_sil), task, fine)
        gain = info / np.maximum([b.duration_s for b in options], 0.5)
        scores_a = gain * np.where([b.exploit for b in options], 1.0 + self.exploit_bonus, 1.0)
        if self._last is not None and same_place(self._last[1], snap):
            # the motion picked last time left the robot where it was (its goal was done or
            # failed at once): never pick it again from here, or the robot stalls for good
            scores_a = np.where([b.label == self._last[0] and bool(b.goals) for b in options],
                                -np.inf, scores_a)
        exploit = [i for i, b in enumerate(options) if b.exploit and np.isfinite(scores_a[i])]
        if scores_a.max() < self.min_info and exploit:
            # nothing is worth asking: act the most probable task out (waiting, or any probe,
            # would hold the robot still for as long as the belief stays where it is)
            best = np.array(exploit[:1])
        else:
            best = np.flatnonzero(scores_a >= scores_a.max() * (1 - 1e-12))
        pick = options[int(best[0]) if best.size == 1 else int(rng.choice(best))]
        self.last_scores = [(b.label, float(x)) for b, x in zip(options, scores_a, strict=True)]
        self._last = (pick.label, snap) if pick.goals else None
        return Plan(goals=pick.goals, label=pick.label, wait_s=pick.wait_s,
                    horizon_s=pick.horizon_s, speed_limit=pick.speed_mm_s,
                    stall_s=self.stall_s)


def _mean_information(w: np.ndarray, p_press: np.ndarray, partitions: np.ndarray,
                      fine: np.ndarray) -> np.ndarray:
    """``(C,)`` :func:`press_information` averaged over the rows of ``partitions`` (K, S).

    With several partitions, each a union of the groups of ``fine`` (the hypotheses' tasks,
    grouped in runs), the hypotheses are first summed into those groups once: the
    information depends only on each part's weight and expected press, so this is exact."""
    starts = _run_starts(fine) if partitions.shape[0] > 1 else None
    if starts is not None and _unions_of_runs(partitions, starts):
        return _grouped_information(*_sum_runs(w, p_press, starts), partitions[:, starts])
    return np.mean([press_information(w, p_press, row) for row in partitions], axis=0)


def _grouped_information(w_f: np.ndarray, pw_f: np.ndarray, partitions: np.ndarray
                         ) -> np.ndarray:
    """``(C,)`` the information averaged over ``partitions`` (K, G) of G groups, from each
    group's weight ``w_f`` (G,) and its weight with a press ``pw_f`` (C, G)."""
    live = w_f > 0
    p_f = np.where(live, pw_f / np.where(live, w_f, 1.0), 0.0)
    return np.mean([press_information(w_f, p_f, row) for row in partitions], axis=0)


def _unions_of_runs(partitions: np.ndarray, starts: np.ndarray) -> bool:
    """Whether every row of ``partitions`` (K, S) is constant on each run (its groups are
    unions of the runs beginning at ``starts``)."""
    sizes = np.diff(np.r_[starts, partitions.shape[1]])
    return all(np.array_equal(row, np.repeat(row[starts], sizes)) for row in partitions)


def _run_starts(labels: np.ndarray) -> np.ndarray | None:
    """Where each run of equal labels begins, when ``labels`` is sorted (the models' layout:
    hypotheses grouped by task); None otherwise."""
    if labels.size > 1 and np.all(labels[1:] >= labels[:-1]):
        return np.flatnonzero(np.r_[True, labels[1:] != labels[:-1]])
    return None


def _sum_runs(w: np.ndarray, p: np.ndarray, starts: np.ndarray):
    """Per run: its weight ``(G,)`` and weighted press probability ``(C, G)``."""
    return np.add.reduceat(w, starts), np.add.reduceat(p * w, starts, axis=1)


def same_place(a: Snapshot, b: Snapshot, mm: float = 10.0, rad: float = 0.05) -> bool:
    """The robot has not moved (nor turned, nor taken or left a ball) between ``a`` and ``b``."""
    return (a.held == b.held and float(np.hypot(*(a.robot[:2] - b.robot[:2]))) < mm
            and abs(float(wrap_angle(a.robot[2] - b.robot[2]))) < rad)


#: action selectors by name: ``SELECTORS["info"]()``
SELECTORS: Registry[type] = Registry("action selector",
                                     {"info": InfoSelector, "sample": SampleSelector})
