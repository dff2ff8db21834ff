"""Baselines: non-Bayesian learners that act in the same room under the same teachers.

The related work of the paper (section II), each as a :class:`~.base.Learner` run by
:func:`~.base.run_episode`:

``counting`` (:mod:`.counting`)
    [13]-[15]: counts of what the robot was doing at each press; the task is the argmax.
``append`` (:mod:`.append`)
    [9]-[12]: each press appends the executing primitive to the task.
``qlearning`` (:mod:`.qlearning`)
    [16] Thomaz & Breazeal: tabular Q-learning with the press as reward.
``tamer`` (:mod:`.tamer`)
    Knox & Stone's TAMER: a model of the human's reward, with delayed credit, acted on
    greedily.

and ``bayes``, the Bayesian learner, through :func:`bayesteach.teaching.simulate` with a
task model (``bayes`` with ``model="progress"`` runs as ``"bayes:progress"``). All of them
are picked by name from :data:`ALGORITHMS`.

The baselines' parameter defaults come from a tuning run (:mod:`.tuning`), recorded in
:data:`TUNING_RECORD`. This package does not import :mod:`.tuning` (which runs the
evaluation's grid: it sits above :mod:`bayesteach.evaluation`, not beside it).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..registry import Registry
from ..teaching.teachers import Task, Teacher
from ..world.physics import WorldParams, WorldState
from .append import AppendLearner, AppendParams
from .base import (
    COMPLETION_MM,
    SUCCESS_MM,
    EpisodeResult,
    Learner,
    PolicyLearner,
    execute_learned,
    rollout_policy,
    run_bayes,
    run_episode,
    signals_to_learn,
)
from .counting import CountingLearner, CountingParams
from .qlearning import QLearner, QLearningParams
from .tamer import TamerLearner, TamerParams

__all__ = [
    "ALGORITHMS",
    "COMPLETION_MM",
    "SUCCESS_MM",
    "TUNING_RECORD",
    "Algorithm",
    "AppendLearner",
    "AppendParams",
    "CountingLearner",
    "CountingParams",
    "EpisodeResult",
    "Learner",
    "PolicyLearner",
    "QLearner",
    "QLearningParams",
    "TamerLearner",
    "TamerParams",
    "execute_learned",
    "rollout_policy",
    "run_bayes",
    "run_episode",
    "signals_to_learn",
]

#: the record of the tuning run the baselines' parameter defaults come from
TUNING_RECORD = Path(__file__).with_name("tuning_record.json")


@dataclass(frozen=True)
class Algorithm:
    """A learner by name: how to build it and run one episode with it.

    ``learner_type`` is None for ``bayes``, which runs through
    :func:`~bayesteach.teaching.simulate` (:func:`~.base.run_bayes`).
    """

    name: str
    summary: str
    learner_type: type | None = None
    params_type: type | None = None

    def make(self, world_params: WorldParams, params: Any = None) -> Learner:
        """A fresh learner (``params``: an instance of ``params_type``; None: defaults)."""
        if self.learner_type is None:
            raise TypeError(f"{self.name} is not a baseline Learner; use Algorithm.run")
        return self.learner_type(world_params, params)

    def run(self, teacher: Teacher, task: Task, seed: int, *,
            world: WorldState | None = None, world_params: WorldParams | None = None,
            params: Any = None, model: str | None = None,
            **runner: Any) -> EpisodeResult:
        """One episode: ``runner`` are :func:`~.base.run_episode`'s keyword options.

        ``model`` (``bayes`` only): the task model, a registered name or an import path
        (None: :data:`bayesteach.models.DEFAULT_MODEL`).
        """
        if self.learner_type is None:
            if params is not None:
                raise ValueError("bayes takes no parameters here")
            return run_bayes(teacher, task, seed, world=world, world_params=world_params,
                             model=model, **runner)
        if model is not None:
            raise ValueError(f"{self.name} takes no model (only bayes does)")
        wp = world_params if world_params is not None else WorldParams()
        return run_episode(self.make(wp, params), teacher, task, np.random.SeedSequence(seed),
                           world=world, world_params=wp, **runner)


ALGORITHMS: Registry[Algorithm] = Registry("algorithm", {a.name: a for a in (
    Algorithm("bayes", "Bayesian inference over (Mov, WRT, T^i), paper VI"),
    Algorithm("counting", "counts of what the robot did at presses [13]-[15]",
              CountingLearner, CountingParams),
    Algorithm("append", "append the executing primitive at each press [9]-[12]",
              AppendLearner, AppendParams),
    Algorithm("qlearning", "tabular Q-learning with the press as reward [16]",
              QLearner, QLearningParams),
    Algorithm("tamer", "TAMER: a model of the human reward, acted on greedily",
              TamerLearner, TamerParams),
)})
"""Algorithms by name: ``ALGORITHMS[name].run(teacher, task, seed, world=...)``."""
