"""A teaching session: the simulated room, the robot acting on its posterior, and presses.

:class:`TeachingLoop` is the robot's side. It advances the world one physics step at a time
(:meth:`~TeachingLoop.step`), takes a reward whenever one arrives (:meth:`~TeachingLoop.press`:
from a simulated teacher here, from a person's spacebar in the web app), updates the posterior
with the ``collapsed`` engine (by default), re-plans as the paper says (on each reward, or 3 s
after reaching the state it last aimed for), and records everything as session events.
After teaching, :meth:`~TeachingLoop.execute` performs the learned task (paper Fig. 4).

:func:`simulate` joins a loop and a simulated teacher, headless and as fast as it computes.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..geometry import separations
from ..inference import InconsistentEvidence, MemoryCapExceeded
from ..models import DEFAULT_MODEL, MODELS, LearnedTask
from ..replay import SignalReport, make_engine, make_model, signal_report
from ..session import EndEvent, Event, Header, Session, SignalEvent, StateEvent
from ..snapshot import Snapshot
from ..task import Task
from ..world.controller import (
    DEFAULT_TUNING,
    Approach,
    Capture,
    Carry,
    GoalStatus,
    execute,
    plan,
)
from ..world.physics import (
    STOP,
    Action,
    WorldParams,
    WorldState,
    at_time,
    initial,
    observe,
    transition,
)
from .actions import SELECTORS, Plan, same_place
from .platform import Platform, SimPlatform, as_world
from .teachers import Teacher

__all__ = ["GoalFollower", "LoopParams", "TeachingLoop", "Execution", "SimulationResult",
           "StoreSink", "session_seeds", "simulate"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LoopParams:
    """How the robot behaves around its controller (defaults from paper VI.J)."""

    replan_wait_s: float = 3.0      # re-plan this long after reaching the aimed-for state
    goal_timeout_s: float = 30.0    # give up on a goal not reached in this time; re-plan
    record_hz: float = 5.0          # trajectory samples per second in the session file
    max_teaching_s: float = 900.0   # a simulated session stops here if the teacher has not
    execution_timeout_s: float = 120.0

    def __post_init__(self) -> None:
        for name in ("replan_wait_s", "goal_timeout_s", "record_hz", "max_teaching_s",
                     "execution_timeout_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")


@dataclass(frozen=True)
class Execution:
    """The robot performing the learned task from the room's start layout (Fig. 4)."""

    session: Session
    status: str                 # "reached", "failed", "timeout" or "not executable"
    separation_mm: float | None  # achieved dist(Mov*, WRT*) at the end
    error_mm: float | None      # |achieved - target| for the task given as target


class GoalFollower:
    """Drives the world through a plan's goals, one physics step at a time (VI.J).

    Each goal runs until the controller reports it reached (then the next one), failed,
    ``goal_timeout_s`` passed, or (with ``stall_s``) the robot has not moved for ``stall_s``;
    after the last goal the robot holds still. :meth:`step` says when to re-plan: a failed,
    timed-out or stalled goal, or ``replan_wait_s`` after the last goal was reached. Every
    learner that acts through controller goals shares this.
    """

    #: what counts as moving for ``stall_s``: this far (mm) or this much turning (rad) from
    #: where the robot was when it last moved (above a camera's noise)
    STALL_MM, STALL_RAD = 15.0, math.radians(5.0)

    def __init__(self, world_params: WorldParams, params: LoopParams,
                 camera_rng: np.random.Generator | None = None) -> None:
        self.world_params, self.params, self.camera_rng = world_params, params, camera_rng
        self.goals: tuple = ()
        self.start((), 0.0)

    def start(self, goals: tuple, t: float, wait_s: float | None = None,
              horizon_s: float | None = None, speed_limit: float | None = None,
              stall_s: float | None = None) -> None:
        """Follow ``goals`` from time ``t``; re-plan ``wait_s`` after the last (default:
        ``params.replan_wait_s``), or ``horizon_s`` after ``t`` whatever the goals, or when a
        goal has not moved the robot for ``stall_s`` (None: only ``goal_timeout_s``); drive
        no faster than ``speed_limit`` mm/s (None: the robot's top speed)."""
        self.goals, self.index = tuple(goals), 0
        self.stall_s = stall_s
        self._still: tuple[Any, float] | None = None   # (seen, since) while a goal runs
        self.tuning = DEFAULT_TUNING if speed_limit is None else \
            dataclasses.replace(DEFAULT_TUNING, speed_limit=speed_limit)
        self.goal_since = self.waiting_since = self.started = t
        self.wait_s = self.params.replan_wait_s if wait_s is None else wait_s
        self.horizon_s = math.inf if horizon_s is None else horizon_s

    def decide(self, seen: Snapshot | WorldState, t: float) -> tuple[Action, bool]:
        """The action for the next control period from what the robot sees at time ``t``,
        and whether the robot should re-plan now."""
        p, wp = self.params, self.world_params
        action, replan = STOP, False
        if self.index < len(self.goals):
            status, action = plan(seen, self.goals[self.index], wp, self.tuning)
            if status is GoalStatus.REACHED:
                self.index += 1
                self.goal_since = t
                self._still = None
                if self.index == len(self.goals):
                    self.waiting_since = t
            elif status is GoalStatus.FAILED or t - self.goal_since > p.goal_timeout_s \
                    or self._stalled(seen, t):
                log.debug("goal %s %s at t=%.2f: re-planning", self.goals[self.index],
                          status.value, t)
                action, replan = STOP, True
        elif t - self.waiting_since >= self.wait_s:
            replan = True
        if t - self.started >= self.horizon_s:
            replan = True
        return action, replan

    @property
    def holding(self) -> bool:
        """Whether the plan's goals are all done and the robot holds still until it
        re-plans (for a late press, ``wait_s``); False for a plan without goals."""
        return bool(self.goals) and self.index >= len(self.goals)

    def _stalled(self, seen: Snapshot | WorldState, t: float) -> bool:
        """Whether the running goal has left the robot where it was for ``stall_s``."""
        if self.stall_s is None:
            return False
        if self._still is None or \
                not same_place(self._still[0], seen, self.STALL_MM, self.STALL_RAD):
            self._still = (seen, t)
            return False
        return t - self._still[1] > self.stall_s

    def step(self, world: WorldState) -> tuple[WorldState, bool]:
        """The simulated world one step later, and whether the robot should re-plan now."""
        wp = self.world_params
        seen = observe(world, wp, self.camera_rng) if self.camera_rng is not None else world
        action, replan = self.decide(seen, world.t)
        if action is STOP and world.speed == 0.0 and world.turn_rate == 0.0:
            # at rest and told to stay: the physics would return the same world
            return at_time(world, world.t + wp.dt), replan
        return transition(world, action, wp), replan


class TeachingLoop:
    """The robot's side of a teaching session.

    Parameters
    ----------
    world : WorldState
        The room when teaching starts.
    world_params : WorldParams
    rng : numpy.random.Generator
        Action selection's randomness (posterior and predictive samples).
    model : str
        A registered model name.
    engine : str
    selector : str
        A registered action selector.
    camera_rng : numpy.random.Generator, optional
        Camera noise (``world_params.camera_noise_*``) for what the robot sees.
    platform : Platform, optional
        Where the robot acts (:mod:`bayesteach.teaching.platform`): a camera and a robot
        driver, or the synthetic camera over the simulated robot. None: the simulated room
        starting at ``world`` (:class:`~bayesteach.teaching.platform.SimPlatform`, with
        ``camera_rng``); with a platform, ``world`` may be None (the platform's first
        frame is the start) and ``camera_rng`` must be None.
    params : LoopParams, optional
    meta : dict, optional
        Free-form header metadata for the session file.
    sink : callable, optional
        Called as ``sink(header, event)`` with every event as it is recorded, e.g. a
        :class:`StoreSink` that commits each one to the session store.
    """

    def __init__(self, world: WorldState | None, world_params: WorldParams,
                 rng: np.random.Generator,
                 *, model: str = DEFAULT_MODEL, engine: str = "collapsed",
                 engine_options: dict[str, Any] | None = None, selector: str | None = None,
                 camera_rng: np.random.Generator | None = None,
                 platform: Platform | None = None,
                 params: LoopParams | None = None, meta: dict[str, Any] | None = None,
                 sink: Callable[[Header, Event], None] | None = None) -> None:
        if platform is None:
            if world is None:
                raise ValueError("world is required without a platform")
            platform = SimPlatform(world, world_params, camera_rng)
        elif camera_rng is not None:
            raise ValueError("camera_rng is for the simulated room; a platform has its own "
                             "camera")
        self.platform = platform
        self.world_params = world_params
        self.params = params if params is not None else LoopParams()
        self.rng = rng
        self.start_world = as_world(platform.world, platform.t)
        self.model = make_model(model, world_params.n_balls)
        # None: the model's own choice (woodward2009: the paper's "sample"; progress: "info")
        self.selector = SELECTORS[selector or getattr(self.model, "default_selector",
                                                      "sample")]()
        self.header = Header(balls=tuple(range(1, world_params.n_balls + 1)),
                             room=(world_params.room_width, world_params.room_height),
                             meta=dict(meta or {}))
        self.events: list[Event] = []
        self._sink = sink
        start = self.snapshot()
        options = dict(engine_options or {})
        if engine == "collapsed" and not getattr(self.selector, "samples_type_histories", True):
            # nobody samples past types: keep none (memory flat, no 1,024-press cap)
            options.setdefault("keep_type_history", False)
        self.engine = make_engine(engine, self.model, start, **options)
        self.reports: list[SignalReport] = []
        self._follow = GoalFollower(world_params, self.params)
        self._record(StateEvent(self.t, start))
        self._next_record = self.t + 1.0 / self.params.record_hz
        self.plan: Plan
        self._replan()

    # ---- what the robot sees ----------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.platform.t

    @property
    def world(self) -> WorldState | Snapshot:
        """The room as it is (the simulator's world), or as last seen on a real platform."""
        return self.platform.world

    @property
    def holding(self) -> bool:
        """Whether the robot has done what it planned and holds still, waiting a moment
        for a press before it decides again (:attr:`GoalFollower.holding`)."""
        return self._follow.holding

    def snapshot(self) -> Snapshot:
        """What the robot sees now (the overhead camera; noisy if a camera rng was given)."""
        return self.platform.sense()

    # ---- the loop ---------------------------------------------------------------------------
    def step(self) -> None:
        """One control period: decide from what the robot sees, act, see the result."""
        action, replan = self._follow.decide(self.snapshot(), self.t)
        self.platform.act(action)
        if replan:
            self._replan()
        if self.t >= self._next_record - 1e-9:
            self._record(StateEvent(self.t, self.snapshot()))
            self._next_record += 1.0 / self.params.record_hz

    def press(self, kind: str = "reward") -> SignalReport:
        """A reward arrives now: record it, update the posterior, re-plan (VI.J).

        Raises
        ------
        bayesteach.inference.MemoryCapExceeded
            The engine could not take another signal within its memory cap; nothing is
            recorded, so the session replays as it was (a web tab is told to start anew).
        """
        need = getattr(self.engine, "bytes_for_next_update", None)
        cap = getattr(self.engine, "memory_cap_bytes", None)
        if need is not None and cap is not None and (needed := need()) > cap:
            raise MemoryCapExceeded(type(self.engine).__name__, needed, cap,
                                    f"signal {len(self.reports) + 1} of this session")
        event = SignalEvent(self.t, kind, self.snapshot())
        self._record(event)
        index = len(self.reports) + 1
        try:
            self.engine.update(event)
        except InconsistentEvidence as exc:
            rep = SignalReport(signal=index, t=self.t, accepted=False, reason=str(exc))
        else:
            rep = signal_report(index, self.t, self.engine)
        self.reports.append(rep)
        prompts = getattr(self.model, "prompts_decision", None)
        if prompts is None or not rep.accepted or prompts(self.engine.context):
            self._replan()
        return rep

    def learned(self) -> LearnedTask:
        return self.model.learned_task(self.engine.posterior(), self.engine.context)

    def finish(self) -> Session:
        """Close the teaching session (an ``end`` event) and return it."""
        if not self.events or not isinstance(self.events[-1], EndEvent):
            self._record(EndEvent(self.t))
        return Session(self.header, list(self.events))

    def session(self) -> Session:
        return Session(self.header, list(self.events))

    # ---- execution of the learned task (Fig. 4) ----------------------------------------------
    def execute(self, target: Task | None = None, *, from_start: bool = True) -> Execution:
        """Perform the learned task: capture Mov*, bring it to d* from WRT*.

        Runs from the room's start layout (``from_start``) or from the current world.
        ``target`` (the true task, when known) is what ``error_mm`` is measured against:
        the final ``|dist(Mov, WRT) - distance|`` of that task; without it, of the learned one.
        """
        lt = self.learned()
        world = self.start_world if from_start else as_world(self.world, self.t)
        world = at_time(world, 0.0)
        events: list[Event] = [StateEvent(0.0, observe(world, self.world_params))]
        ref = target if target is not None else (
            Task(lt.mov, lt.wrt, lt.distance_mm) if lt.distance_mm is not None else None)
        if lt.distance_mm is None:
            return Execution(Session(self.header, events), "not executable", None, None)
        goals = ([Approach(lt.wrt, lt.distance_mm)] if lt.mov == 0 else
                 [Capture(lt.mov), Carry(lt.wrt, lt.distance_mm)])
        dt_rec = 1.0 / self.params.record_hz

        def record(w: WorldState) -> None:
            if w.t >= (len(events)) * dt_rec - 1e-9:
                events.append(StateEvent(w.t, observe(w, self.world_params)))

        status = "reached"
        for goal in goals:
            world, st = execute(world, goal, self.world_params, on_step=record,
                                timeout=self.params.execution_timeout_s - world.t)
            if st is not GoalStatus.REACHED:
                status = "failed" if st is GoalStatus.FAILED else "timeout"
                break
        final = observe(world, self.world_params)
        events += [StateEvent(world.t, final), EndEvent(world.t)]
        sep = separations(final)
        achieved = float(sep[lt.mov, lt.wrt])
        error = None if ref is None else abs(float(sep[ref.mov, ref.wrt]) - ref.distance_mm)
        return Execution(Session(self.header, events), status, achieved, error)

    # ---- internals ----------------------------------------------------------------------------
    def _record(self, event: Event) -> None:
        self.events.append(event)
        if self._sink is not None:
            self._sink(self.header, event)
        if isinstance(event, StateEvent):
            # the watched trajectory: replay feeds the engine these same events in order
            self.engine.watch(event)

    def _replan(self) -> None:
        self.plan = self.selector.select(self.engine.posterior(), self.model,
                                         self.engine.context, self.snapshot(), self.rng,
                                         world_params=self.world_params)
        self._follow.start(self.plan.goals, self.t, self.plan.wait_s, self.plan.horizon_s,
                           self.plan.speed_limit, self.plan.stall_s)
        log.debug("t=%.2f plan %s (%s)", self.t, self.plan.goals, self.plan.label)


class StoreSink:
    """Commit every event of a session to a :class:`~bayesteach.store.Store` as it happens.

    The session row is created on the first event, so a crash loses no committed signal.
    """

    def __init__(self, store: Any, source: str = "simulated") -> None:
        self.store, self.source = store, source
        self.session_id: int | None = None

    def __call__(self, header: Header, event: Event) -> None:
        if self.session_id is None:
            self.session_id = self.store.create(header, source=self.source)
        self.store.append(self.session_id, event)


@dataclass
class SimulationResult:
    truth: Task
    teacher: str
    seed: int
    session: Session
    execution: Execution
    learned: LearnedTask
    reports: list[SignalReport]
    teaching_time_s: float
    wall_time_s: float = 0.0
    gave_up: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_signals(self) -> int:
        return len(self.reports)

    def summary(self) -> dict[str, Any]:
        """The ``bayesteach simulate --json`` object."""
        lt, ex = self.learned, self.execution
        return {
            "truth": {"mov": self.truth.mov, "wrt": self.truth.wrt,
                      "distance_mm": self.truth.distance_mm},
            "learned": {"mov": lt.mov, "wrt": lt.wrt, "distance_mm": lt.distance_mm,
                        "probability": lt.probability},
            "signals": self.n_signals,
            "teaching_time_s": self.teaching_time_s,
            "execution": {"separation_mm": ex.separation_mm, "error_mm": ex.error_mm,
                          "status": ex.status},
        }


def session_seeds(
    seed: int | np.random.SeedSequence,
) -> tuple[np.random.SeedSequence, np.random.SeedSequence, np.random.SeedSequence]:
    """The seeds of a session's room layout, robot (action selection) and camera, in that order.

    ``SeedSequence(seed).spawn(3)``; a ``SeedSequence`` given as ``seed`` is spawned from
    directly. :func:`simulate`, the baselines' episodes and the web page's rooms split their
    seed this way, so one seed gives them the same random room.
    """
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    s_layout, s_robot, s_camera = ss.spawn(3)
    return s_layout, s_robot, s_camera


def simulate(task: Task, teacher: Teacher, seed: int, *,
             world_params: WorldParams | None = None, world: WorldState | None = None,
             model: str = DEFAULT_MODEL, engine: str = "collapsed",
             selector: str | None = None, params: LoopParams | None = None,
             sink: Callable[[Header, Event], None] | None = None,
             on_signal: Callable[[TeachingLoop, SignalReport], None] | None = None,
             meta: dict[str, Any] | None = None,
             platform: Callable[[WorldState, WorldParams, np.random.Generator], Platform]
             | None = None) -> SimulationResult:
    """One teaching session with a simulated teacher, then execution of the learned task.

    Randomness: ``SeedSequence(seed)`` is split into the room layout, the robot's action
    selection and the camera; the teacher carries its own generator.

    ``platform``, when given, builds where the robot acts from the start layout, the world
    parameters and the camera's generator, e.g.
    :func:`bayesteach.camera.synthetic.synthetic_platform` (the session runs through a
    rendered camera and the tracker); the teacher watches the simulated world itself.
    """
    import time

    wall0 = time.perf_counter()
    wp = world_params if world_params is not None else WorldParams()
    s_layout, s_robot, s_camera = session_seeds(seed)
    if world is None:
        world = initial(wp, np.random.default_rng(s_layout))
    if platform is not None:
        plat, camera = platform(world, wp, np.random.default_rng(s_camera)), None
    else:
        plat = None
        camera = np.random.default_rng(s_camera) \
            if (wp.camera_noise_mm or wp.camera_noise_rad) else None
    if selector is None:
        selector = getattr(MODELS[model], "default_selector", "sample")
    info = {"teacher": teacher.name, "seed": seed, "model": model, "engine": engine,
            "selector": selector,
            "task": {"mov": task.mov, "wrt": task.wrt, "distance_mm": task.distance_mm}}
    loop = TeachingLoop(world, wp, np.random.default_rng(s_robot), model=model, engine=engine,
                        selector=selector, camera_rng=camera, platform=plat, params=params,
                        meta={**info, **(meta or {})}, sink=sink)
    limit = loop.params.max_teaching_s
    try:
        while not teacher.satisfied and loop.t < limit:
            loop.step()
            if teacher.observe(loop.t, observe(loop.world, wp)):
                rep = loop.press()
                if on_signal is not None:
                    on_signal(loop, rep)
    finally:
        loop.platform.close()
    session = loop.finish()
    execution = loop.execute(task)
    return SimulationResult(
        truth=task, teacher=teacher.name, seed=seed, session=session, execution=execution,
        learned=loop.learned(), reports=loop.reports, teaching_time_s=loop.t,
        wall_time_s=time.perf_counter() - wall0,
        gave_up=bool(getattr(teacher, "gave_up", False)) or loop.t >= limit)
