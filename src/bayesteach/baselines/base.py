"""What a baseline learner is, and one teaching episode with it in the simulated room.

A :class:`Learner` is the robot's side of a teaching session for a non-Bayesian algorithm:
it is told the start (:meth:`~Learner.start`), says what to do next as controller goals
(:meth:`~Learner.plan`), is told when a press arrives (:meth:`~Learner.reward`) and says
what task it has learned (:meth:`~Learner.learned`). A *policy learner* (Q-learning, TAMER)
also has :meth:`~PolicyLearner.policy_goals`, its greedy policy, which is executed after
teaching (and, to read its answer, after every press) from the start layout.

:func:`run_episode` is :class:`~bayesteach.teaching.TeachingLoop`'s stepping with a
:class:`Learner` in place of the posterior, through the loop's own
:class:`~bayesteach.teaching.loop.GoalFollower`: the world advances one physics step at a
time with the controller driving toward the plan's goals in turn; the learner re-plans on
each press, ``replan_wait_s`` after the plan's last goal is reached, and when a goal fails
or is not reached within ``goal_timeout_s``; the teacher watches every step. The Bayesian
learner itself runs through :func:`bayesteach.teaching.simulate` (:func:`run_bayes`), not
through this runner.

The learned task is executed from the start layout, as the paper's Fig. 4:
``Capture(Mov)`` then ``Carry(WRT, d)``, or ``Approach(WRT, d)`` for ``Mov = 0``
(:func:`execute_learned`). The execution error is ``|dist(Mov, WRT) - distance|`` of the
*true* task at the end, as ``TeachingLoop.execute(target)`` measures it.

Definitions used by the evaluation (``EVALUATION.md``; tolerance ``SUCCESS_MM`` = 50 mm):

*Right* (a learned task, :meth:`EpisodeResult.learned_right`): its ``(Mov, WRT)`` is the
true one and its separation is within 50 mm of the true one (no separation: not right).
*Pair right* (:meth:`EpisodeResult.right`): the ``(Mov, WRT)`` half only.

*Correct*: the learned task when teaching ends is right, with at least one press (a
guess made with no press at all is not counted as learned). That is the answer after the
last press and the silence that follows it until the teacher is satisfied or gives up
(the Bayesian learner weighs that silence too; in 7 of 450 blind-teacher episodes at
f3ed06f it changed the answer), the task the robot then executes. *Pair correct*: the
same for the pair only.

*Completed*: the robot ends holding the true Mov (nothing, for ``Mov = 0``) with
``|dist(Mov, WRT) - distance| <= completion_mm`` (50 mm), after executing the learned
task (at most ``execution_timeout_s``) or, for a policy learner, after running its greedy
policy for at most ``policy_horizon_s`` (60 s) from the start layout.

*Success*: correct; for a policy learner (its knowledge is a policy, its answer is read
from a rollout of it): pair correct and completed, the greedy policy performing the task.

*Signals to learn* (:func:`signals_to_learn`): the 1-based index of the first press after
which the learned task is right (pair and separation) after every later press too;
``inf`` if it is wrong after the last press or there was no press. *Pair signals to
learn*: the same for the pair only (the evaluation's definition before issue 10).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..geometry import separation
from ..models import LearnedTask
from ..snapshot import Snapshot
from ..teaching.teachers import Task, Teacher
from ..world.controller import (
    Approach,
    Capture,
    Carry,
    Face,
    Goal,
    GoalStatus,
    execute,
    plan,
)
from ..world.physics import WorldParams, WorldState, at_time, initial, observe, transition

__all__ = [
    "COMPLETION_MM",
    "SUCCESS_MM",
    "EpisodeResult",
    "Learner",
    "PolicyLearner",
    "Rollout",
    "execute_learned",
    "is_policy_learner",
    "rollout_policy",
    "run_bayes",
    "run_episode",
    "signals_to_learn",
    "task_from_rollout",
]

#: the completion tolerance (mm): the task counts as performed within this error
COMPLETION_MM = 50.0

#: a learned separation is right within this error of the true one (mm)
SUCCESS_MM = 50.0


@runtime_checkable
class Learner(Protocol):
    """The robot's side of a teaching session, for a baseline algorithm.

    Attributes
    ----------
    name : str
        The algorithm's registry name.
    """

    name: str

    def start(self, snapshot: Snapshot) -> None:
        """Teaching begins in the room seen in ``snapshot`` (time 0)."""

    def plan(self, t: float, snapshot: Snapshot, rng: np.random.Generator) -> tuple[Goal, ...]:
        """What the robot does next (controller goals, performed in turn), at time ``t``."""

    def reward(self, t: float, snapshot: Snapshot) -> None:
        """A press arrived at time ``t``, with the room as in ``snapshot``."""

    def learned(self) -> LearnedTask:
        """The task as the learner reads it now (``probability`` in [0, 1])."""


@runtime_checkable
class PolicyLearner(Learner, Protocol):
    """A learner whose knowledge is a policy (Q-learning, TAMER)."""

    def policy_goals(self, snapshot: Snapshot) -> tuple[Goal, ...]:
        """The greedy policy's goals in ``snapshot`` (no exploration, no learning)."""


def is_policy_learner(learner: object) -> bool:
    return callable(getattr(learner, "policy_goals", None))


# --------------------------------------------------------------------------------------
# Execution of a learned task, and of a greedy policy
# --------------------------------------------------------------------------------------


def execute_learned(lt: LearnedTask, start: WorldState, world_params: WorldParams, *,
                    timeout_s: float = 120.0) -> tuple[WorldState, str]:
    """Perform the learned task from ``start`` (paper Fig. 4).

    ``Capture(Mov)`` then ``Carry(WRT, d)``; ``Approach(WRT, d)`` for ``Mov = 0``; at most
    ``timeout_s`` simulated seconds in all.

    Returns
    -------
    world : WorldState
        The world at the end.
    status : str
        ``"reached"``, ``"failed"``, ``"timeout"``, or ``"not executable"`` (no distance).
    """
    world = at_time(start, 0.0)
    if lt.distance_mm is None:
        return world, "not executable"
    goals: list[Goal] = ([Approach(lt.wrt, lt.distance_mm)] if lt.mov == 0 else
                         [Capture(lt.mov), Carry(lt.wrt, lt.distance_mm)])
    for goal in goals:
        world, st = execute(world, goal, world_params, timeout=max(timeout_s - world.t, 0.0))
        if st is GoalStatus.FAILED:
            return world, "failed"
        if st is GoalStatus.RUNNING:
            return world, "timeout"
    return world, "reached"


@dataclass(frozen=True)
class Rollout:
    """A greedy policy run from the start layout.

    ``goals`` are the goals of every decision, in order; ``informed`` says for each
    decision whether the policy's choice rested on learned values (not a tie among
    untrained ones); ``held`` is the held ball after each decision.
    """

    world: WorldState
    goals: tuple[tuple[Goal, ...], ...]
    informed: tuple[bool, ...]
    held: tuple[int, ...] = ()     # the held ball after each decision


def rollout_policy(policy: Callable[[Snapshot], tuple[tuple[Goal, ...], bool]],
                   start: WorldState, world_params: WorldParams, *,
                   horizon_s: float = 60.0, goal_timeout_s: float = 30.0) -> Rollout:
    """Run a greedy policy from ``start`` for at most ``horizon_s`` simulated seconds.

    ``policy(snapshot) -> (goals, informed)``. Each decision's goals are driven in turn until
    reached, failed, or ``goal_timeout_s``; then the policy decides again. The rollout stops
    early at a *fixed point*: a decision whose goals are all reached without a single step
    (the world would not change again, the policy being a function of what it sees).
    """
    world = at_time(start, 0.0)
    decisions: list[tuple[Goal, ...]] = []
    informed: list[bool] = []
    held: list[int] = []
    while world.t < horizon_s - 1e-9:
        goals, inf = policy(observe(world, world_params))
        decisions.append(goals)
        informed.append(bool(inf))
        moved = False
        for goal in goals:
            t_goal = world.t
            while True:
                st, action = plan(world, goal, world_params)
                if st is not GoalStatus.RUNNING or world.t - t_goal >= goal_timeout_s \
                        or world.t >= horizon_s - 1e-9:
                    break
                world = transition(world, action, world_params)
                moved = True
            if st is not GoalStatus.REACHED:
                break
        held.append(int(world.held))
        if not moved:
            break
    return Rollout(world, tuple(decisions), tuple(informed), tuple(held))


def _target(goal: Goal) -> tuple[int, int]:
    """(priority, ball) a goal names as the WRT: 2 for Approach/Carry, 1 for Face, 0 none."""
    if isinstance(goal, Approach):
        return 2, goal.ball
    if isinstance(goal, Carry):
        return 2, goal.target_ball
    if isinstance(goal, Face):
        return 1, goal.ball
    return 0, 0


def task_from_rollout(ro: Rollout) -> LearnedTask:
    """The task a greedy policy performs (which ball it captures, which it goes to, where).

    Mov: the ball it captures, i.e. the last ball held after a decision (0: it never holds
    one; a policy that captures and lets go in a loop still "moves" that ball). WRT: the
    ball of the last ``Approach``/``Carry`` decision (not Mov), else of the last ``Face``,
    else the ball nearest to Mov at the end. Distance: ``dist(Mov, WRT)`` at the end.
    Probability: the fraction of the rollout's decisions taken on learned values.
    """
    w = ro.world
    snap = Snapshot.trusted(w.robot, w.balls, w.held)
    mov = next((h for h in reversed(ro.held) if h), int(w.held))
    best = (0, 0)
    for goals in ro.goals:
        for g in goals:
            pr, ball = _target(g)
            if ball != mov and pr >= best[0] and pr > 0:
                best = (pr, ball)
    wrt = best[1]
    if wrt == 0:
        others = [j for j in range(1, w.n_balls + 1) if j != mov]
        wrt = min(others, key=lambda j: separation(snap, mov, j))
    prob = float(np.mean(ro.informed)) if ro.informed else 0.0
    return LearnedTask(mov=mov, wrt=wrt, distance_mm=separation(snap, mov, wrt),
                       probability=prob)


# --------------------------------------------------------------------------------------
# Episode results
# --------------------------------------------------------------------------------------


def signals_to_learn(correct: Sequence[bool]) -> float:
    """Presses needed: the first 1-based ``i`` with ``correct[i-1:]`` all true, else ``inf``.

    ``correct[k]`` says whether the learned task was right after press ``k + 1``.

    >>> signals_to_learn([False, True, False, True, True])
    4
    >>> signals_to_learn([True, True, False])
    inf
    """
    flags = [bool(c) for c in correct]
    if not flags or not flags[-1]:
        return math.inf
    i = len(flags)
    while i > 0 and flags[i - 1]:
        i -= 1
    return i + 1


@dataclass(frozen=True)
class EpisodeResult:
    """One teaching episode of one algorithm with one teacher (module docstring).

    Attributes
    ----------
    algorithm : str
        The algorithm's name; the Bayesian learner's is ``"bayes:<model>"``.
    learned_after : tuple of LearnedTask
        The learned task after each press, in order.
    execution_error_mm : float or None
        ``|dist(Mov, WRT) - distance|`` of the true task after execution (None: the
        learned task had no distance, nothing was executed).
    model : str or None
        The Bayesian learner's model (None for the baselines).
    session : Session or None
        The Bayesian learner's teaching session, as ``simulate`` recorded it (None for the
        baselines; not part of :meth:`to_json`).
    """

    algorithm: str
    teacher: str
    task: Task
    learned: LearnedTask
    learned_after: tuple[LearnedTask, ...]
    press_times: tuple[float, ...]
    teaching_time_s: float
    gave_up: bool
    execution_status: str
    execution_error_mm: float | None
    completed: bool
    policy: bool
    mistakes: int = 0
    wall_time_s: float = 0.0
    model: str | None = None
    #: the Bayesian learner's teaching session (None for the baselines); not in the JSON
    session: Any = field(default=None, repr=False, compare=False)

    @property
    def n_signals(self) -> int:
        return len(self.press_times)

    def right(self, lt: LearnedTask) -> bool:
        """Whether ``lt``'s ``(Mov, WRT)`` is the true pair."""
        return (lt.mov, lt.wrt) == (self.task.mov, self.task.wrt)

    def distance_error(self, lt: LearnedTask) -> float | None:
        """``|lt.distance_mm - d|`` of the true ``d`` (None: ``lt`` has no separation)."""
        return None if lt.distance_mm is None else abs(lt.distance_mm - self.task.distance_mm)

    def learned_right(self, lt: LearnedTask) -> bool:
        """The pair is right and the separation within :data:`SUCCESS_MM` of the truth."""
        err = self.distance_error(lt)
        return self.right(lt) and err is not None and err <= SUCCESS_MM

    @property
    def pair_correct(self) -> bool:
        return self.n_signals > 0 and self.right(self.learned)

    @property
    def correct(self) -> bool:
        return self.n_signals > 0 and self.learned_right(self.learned)

    @property
    def success(self) -> bool:
        if self.policy:
            return self.pair_correct and self.completed
        return self.correct

    @property
    def signals_to_learn(self) -> float:
        return signals_to_learn([self.learned_right(lt) for lt in self.learned_after])

    @property
    def pair_signals_to_learn(self) -> float:
        return signals_to_learn([self.right(lt) for lt in self.learned_after])

    def to_json(self) -> dict[str, Any]:
        lt = self.learned
        stl, pstl = self.signals_to_learn, self.pair_signals_to_learn
        return {
            "algorithm": self.algorithm, "teacher": self.teacher, "model": self.model,
            "task": {"mov": self.task.mov, "wrt": self.task.wrt,
                     "distance_mm": self.task.distance_mm},
            "learned": {"mov": lt.mov, "wrt": lt.wrt, "distance_mm": lt.distance_mm,
                        "probability": lt.probability, "confident": bool(lt.confident)},
            "correct_after": [self.learned_right(x) for x in self.learned_after],
            "pair_after": [self.right(x) for x in self.learned_after],
            "signals": self.n_signals,
            "signals_to_learn": None if math.isinf(stl) else int(stl),
            "pair_signals_to_learn": None if math.isinf(pstl) else int(pstl),
            "teaching_time_s": self.teaching_time_s,
            "gave_up": self.gave_up,
            "execution_status": self.execution_status,
            "execution_error_mm": self.execution_error_mm,
            "distance_error_mm": self.distance_error(lt),
            "completed": self.completed,
            "policy": self.policy,
            "pair_correct": self.pair_correct,
            "correct": self.correct,
            "success": self.success,
            "confident": bool(lt.confident),
            "mistakes": self.mistakes,
            "wall_time_s": self.wall_time_s,
        }


def _mistakes(teacher: Teacher) -> int:
    return sum(1 for _, reason in getattr(teacher, "log", ()) if reason == "mistake")


def _true_error(task: Task, world: WorldState) -> float:
    snap = Snapshot.trusted(world.robot, world.balls, world.held)
    return abs(task.separation(snap) - task.distance_mm)


def _completed(task: Task, world: WorldState, tol: float) -> bool:
    return task.achieved(Snapshot.trusted(world.robot, world.balls, world.held), tol)


# --------------------------------------------------------------------------------------
# Runners
# --------------------------------------------------------------------------------------


def run_episode(learner: Learner, teacher: Teacher, task: Task, seed: int | np.random.SeedSequence,
                *, world_params: WorldParams | None = None, world: WorldState | None = None,
                max_teaching_s: float = 900.0, replan_wait_s: float = 3.0,
                goal_timeout_s: float = 30.0, execution_timeout_s: float = 120.0,
                policy_horizon_s: float = 60.0,
                completion_mm: float = COMPLETION_MM) -> EpisodeResult:
    """One teaching episode of a baseline learner with a simulated teacher, then execution.

    Parameters
    ----------
    learner : Learner
        Fresh (not yet started).
    teacher : Teacher
        Fresh, built for ``task``.
    task : Task
        The true task (for the execution error and completion only; the learner never
        sees it).
    seed : int or SeedSequence
        Split as :func:`~bayesteach.teaching.simulate` splits it: the layout (unless
        ``world`` is given), the learner's generator, the camera.
    world_params : WorldParams, optional
    world : WorldState, optional
        The start layout (paired comparisons give every algorithm the same one).
    max_teaching_s, replan_wait_s, goal_timeout_s : float
        As :class:`~bayesteach.teaching.LoopParams`.
    execution_timeout_s : float
        Limit for executing the learned task (non-policy learners).
    policy_horizon_s : float
        How long the greedy policy runs from the start layout (policy learners).
    completion_mm : float
        Tolerance of "completed" (module docstring).

    Returns
    -------
    EpisodeResult
    """
    from ..teaching.loop import GoalFollower, LoopParams, session_seeds

    wall0 = time.perf_counter()
    wp = world_params if world_params is not None else WorldParams()
    s_layout, s_robot, s_camera = session_seeds(seed)
    if world is None:
        world = initial(wp, np.random.default_rng(s_layout))
    start = at_time(world, 0.0)
    rng = np.random.default_rng(s_robot)
    camera = np.random.default_rng(s_camera) if (wp.camera_noise_mm or wp.camera_noise_rad) \
        else None

    def seen() -> Snapshot:
        return observe(world, wp, camera)

    world = start
    # the robot's stepping is the Bayesian loop's own (TeachingLoop.step): GoalFollower
    follow = GoalFollower(wp, LoopParams(replan_wait_s=replan_wait_s,
                                         goal_timeout_s=goal_timeout_s,
                                         max_teaching_s=max_teaching_s), camera)
    learner.start(seen())
    learned_after: list[LearnedTask] = []
    presses: list[float] = []

    def replan() -> None:
        follow.start(learner.plan(world.t, seen(), rng), world.t)

    replan()
    while not teacher.satisfied and world.t < max_teaching_s:
        world, due = follow.step(world)
        if due:
            replan()
        # the teacher watches; a press: reward, read the learned task, re-plan
        if teacher.observe(world.t, observe(world, wp)):
            learner.reward(world.t, seen())
            presses.append(world.t)
            learned_after.append(learner.learned())
            replan()

    teaching_time = world.t
    policy = is_policy_learner(learner)
    lt = learner.learned()
    if policy:
        ro = rollout_policy(lambda s: (learner.policy_goals(s), True), start, wp,
                            horizon_s=policy_horizon_s, goal_timeout_s=goal_timeout_s)
        end, status = ro.world, "policy"
    else:
        end, status = execute_learned(lt, start, wp, timeout_s=execution_timeout_s)
    executed = status != "not executable"
    error = _true_error(task, end) if executed else None
    completed = executed and _completed(task, end, completion_mm) and (
        policy or (lt.mov, lt.wrt) == (task.mov, task.wrt))
    return EpisodeResult(
        algorithm=learner.name, teacher=teacher.name, task=task, learned=lt,
        learned_after=tuple(learned_after), press_times=tuple(presses),
        teaching_time_s=teaching_time,
        gave_up=bool(getattr(teacher, "gave_up", False)) or teaching_time >= max_teaching_s,
        execution_status=status, execution_error_mm=error, completed=completed,
        policy=policy, mistakes=_mistakes(teacher), wall_time_s=time.perf_counter() - wall0)


def run_bayes(teacher: Teacher, task: Task, seed: int, *,
              world_params: WorldParams | None = None, world: WorldState | None = None,
              max_teaching_s: float = 900.0, replan_wait_s: float = 3.0,
              goal_timeout_s: float = 30.0, execution_timeout_s: float = 120.0,
              policy_horizon_s: float = 60.0, completion_mm: float = COMPLETION_MM,
              model: str | None = None, engine: str = "collapsed",
              platform: Any = None) -> EpisodeResult:
    """The Bayesian learner's episode: :func:`bayesteach.teaching.simulate`, as an EpisodeResult.

    ``seed`` is passed to ``simulate`` (action selection, camera; the layout too unless
    ``world`` is given); ``simulate`` executes the learned task itself (Fig. 4). ``model``:
    a registered name or an import path ``pkg.mod:Name`` (None:
    :data:`bayesteach.models.DEFAULT_MODEL`), with its default selector. The options are
    :func:`run_episode`'s (``policy_horizon_s`` is unused: not a policy learner). The
    result's ``algorithm`` is ``"bayes:<model>"``. ``platform``: ``simulate``'s (e.g. the
    synthetic camera, :func:`bayesteach.camera.synthetic.synthetic_platform`).
    """
    from ..models import DEFAULT_MODEL
    from ..teaching.loop import LoopParams, simulate

    model = DEFAULT_MODEL if model is None else model
    wall0 = time.perf_counter()
    after: list[LearnedTask] = []
    params = LoopParams(replan_wait_s=replan_wait_s, goal_timeout_s=goal_timeout_s,
                        max_teaching_s=max_teaching_s, execution_timeout_s=execution_timeout_s)
    res = simulate(task, teacher, seed, world_params=world_params, world=world, model=model,
                   engine=engine, selector=None, params=params, platform=platform,
                   on_signal=lambda loop, rep: after.append(loop.learned()))
    lt, ex = res.learned, res.execution
    completed = (ex.error_mm is not None and ex.error_mm <= completion_mm
                 and (lt.mov, lt.wrt) == (task.mov, task.wrt))
    return EpisodeResult(
        algorithm=f"bayes:{model}", teacher=teacher.name, task=task, learned=lt,
        learned_after=tuple(after), press_times=tuple(r.t for r in res.reports),
        teaching_time_s=res.teaching_time_s, gave_up=res.gave_up,
        execution_status=ex.status, execution_error_mm=ex.error_mm, completed=completed,
        policy=False, mistakes=_mistakes(teacher), wall_time_s=time.perf_counter() - wall0,
        model=model, session=res.session)
