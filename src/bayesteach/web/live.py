"""One browser tab's teaching session on the server, and the thread that stores its events.

:class:`LiveSession` is synchronous and knows nothing of WebSockets: it holds the room, the
:class:`~bayesteach.teaching.TeachingLoop` (and, in "watch" mode, a simulated teacher),
advances the world by however much simulated time a wall-clock interval is worth at the
chosen speed (:meth:`LiveSession.advance`), carries out the client's requests
(:meth:`LiveSession.handle`, messages of :mod:`bayesteach.web.protocol`) and returns the
messages to send back. :mod:`bayesteach.web.app` drives one per WebSocket.

Storage. Every event of the loop goes to the store through an :class:`EventWriter`, a
single thread that commits whatever is queued in one transaction (a group commit, one
fsync), so a slow disk never holds up the frames of 20 tabs. A session reaches the store at
its first reward (its earlier events are kept and written then): arranging the room, or
opening a tab and closing it without teaching, stores nothing. A ``signal`` message carries
the future of its event's commit (:data:`COMMIT_KEY`); the server sends the message only
once that commit is done, with ``stored`` true or false, so a press the page shows as
received is on disk. :class:`StoreHealth` says whether writes are getting through; a tab
closed mid-teaching gets its ``end`` event.

Randomness. A tab's generator is seeded from ``?seed=`` or from the OS; each room gets an
integer seed (the tab's seed for the first room) split like :func:`bayesteach.teaching.simulate`
splits its seed (layout, robot, camera; the simulated teacher uses ``[seed, 1]`` as the CLI
does), so watching the shaping teacher in a random room with seed ``s`` reproduces
``bayesteach simulate --seed s`` press for press, whatever the speed or pauses.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
from concurrent.futures import Future
from functools import singledispatchmethod
from typing import Any

import numpy as np

from ..inference import MemoryCapExceeded
from ..models import DEFAULT_MODEL, MODELS, LearnedTask
from ..replay import SignalReport
from ..session import Event, Header
from ..teaching import TEACHERS, StoreSink, Task, TeachingLoop
from ..teaching.loop import session_seeds
from ..teaching.teachers import Teacher
from ..world.physics import WorldParams, initial, observe
from .belief import belief_json, describe_learned, learned_json, reading_json
from .protocol import (
    MAX_SPEED,
    MoveBall,
    NewRoom,
    Pause,
    ProtocolError,
    Reward,
    SpeedChange,
    Watch,
)

__all__ = [
    "BELIEF_HZ",
    "COMMIT_KEY",
    "FRAME_HZ",
    "PAPER_BALLS",
    "PAPER_ROBOT",
    "PAPER_TASK",
    "EventWriter",
    "LiveSession",
    "QueuedSink",
    "StoreHealth",
    "describe_learned",
    "learned_json",
    "reading_json",
    "state_json",
]

log = logging.getLogger(__name__)

FRAME_HZ = 25.0
"""Frames per second sent while the world runs."""

PAUSED_FRAME_HZ = 2.0
"""Frames per second sent while paused (the world does not change)."""

BELIEF_HZ = 2.0
"""At most this many frames per second carry the belief (it changes between presses too:
the ``progress`` model reads silence as evidence); only when it has changed."""

MAX_STEP_S = 2.0
"""At most this much simulated time per :meth:`LiveSession.advance`; a stalled server
drops the rest rather than racing to catch up."""

MAX_CAMERA_STEPS = 10
"""With a live camera, at most this many frames' steps per :meth:`LiveSession.advance`
(the tracker keeps only the newest frame, so more than one is rare)."""

COMMIT_KEY = "_commit"
"""Key of a ``signal`` message (never sent) holding the future of its event's commit."""

PAPER_ROBOT = (1300.0, 1400.0, 0.0)
"""The robot's start pose in the paper's room (Fig. 3), mm and rad."""

PAPER_BALLS = ((700.0, 2000.0), (2300.0, 1000.0), (1550.0, 2550.0))
"""The demo's ball layout (``bayesteach demo``): ball 1 is to go a foot from ball 2."""

PAPER_TASK = Task(mov=1, wrt=2, distance_mm=305.0)
"""The paper's task: move ball 1 to one foot (305 mm) from ball 2 (section V)."""


# ---- messages --------------------------------------------------------------------------------
def state_json(world: Any) -> dict[str, Any]:
    """``{robot, balls, held}`` of a snapshot or world state, rounded for the wire.

    Parameters
    ----------
    world : Snapshot or WorldState
        ``robot`` (3,) and ``balls`` (B, 2) in mm and rad.
    """
    x, y, h = (float(v) for v in world.robot)
    return {"robot": [round(x, 1), round(y, 1), round(h, 4)],
            "balls": [[round(float(bx), 1), round(float(by), 1)] for bx, by in world.balls],
            "held": int(world.held)}


def _task_json(task: Task | None) -> dict[str, Any] | None:
    if task is None:
        return None
    return {"mov": task.mov, "wrt": task.wrt, "distance_mm": task.distance_mm}


# ---- storage ---------------------------------------------------------------------------------
class StoreHealth:
    """Whether the live sessions' events are reaching the store, and if not why.

    Attributes
    ----------
    saving : bool
        The last write (or file check) succeeded.
    message : str or None
        Why not, in one line, while ``saving`` is False.
    version : int
        Incremented at every change of ``saving`` or ``message`` (the server tells every
        tab at its next tick).
    """

    def __init__(self) -> None:
        self.saving, self.message, self.version = True, None, 0
        self._lock = threading.Lock()

    def set(self, saving: bool, message: str | None = None) -> None:
        with self._lock:
            if (saving, message) != (self.saving, self.message):
                self.saving, self.message = saving, message
                self.version += 1
                if saving:
                    log.warning("the store is being written again")
                else:
                    log.error("rewards are not being saved: %s", message)

    def json(self) -> dict[str, Any]:
        """``{saving, message}``, the body of the ``store`` message."""
        with self._lock:
            return {"saving": self.saving, "message": self.message}


class EventWriter:
    """A thread that commits the live sessions' events to a store, in group transactions.

    Parameters
    ----------
    store : bayesteach.store.Store
        Shared with the REST handlers (it serialises access with its own lock).
    check_every_s : float
        While idle, check the store file (:meth:`~bayesteach.store.Store.check_file`) this
        often, so a deleted or overwritten store is shown at once, not at the next press.

    Attributes
    ----------
    health : StoreHealth

    Notes
    -----
    Events are written in the order they were put, per session and overall. Whatever is
    queued when the thread wakes is committed in one transaction (one fsync), after a check
    that the file is still the one opened; every event's future (:meth:`put`) is resolved
    after that commit, with None, or with the :class:`~bayesteach.store.StoreError` that
    kept it out. A batch that fails is retried event by event, so one bad event does not
    take the others with it. The queue is bounded by the tabs' rate limits, not here.
    """

    def __init__(self, store: Any, *, check_every_s: float = 0.5) -> None:
        self.store = store
        self.health = StoreHealth()
        self.check_every_s = float(check_every_s)
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="bayesteach-store-writer",
                                        daemon=True)
        self._thread.start()

    def sink(self, source: str = "web") -> QueuedSink:
        """A sink for one :class:`~bayesteach.teaching.TeachingLoop`."""
        return QueuedSink(self, StoreSink(self.store, source=source))

    def put(self, target: StoreSink, header: Header, event: Event) -> Future[None]:
        """Queue ``event`` of ``target``'s session; its future is done once committed."""
        done: Future[None] = Future()
        self._queue.put((target, header, event, done))
        return done

    def flush(self, timeout: float = 10.0) -> bool:
        """Wait until everything put so far is committed (or failed); False on timeout."""
        done = threading.Event()
        self._queue.put(done)
        return done.wait(timeout)

    def close(self, timeout: float = 10.0) -> None:
        """Write what is queued, then stop the thread."""
        self._queue.put(None)
        self._thread.join(timeout)
        if self._thread.is_alive():
            log.error("the store writer did not finish within %.0f s", timeout)

    def _run(self) -> None:
        while True:
            try:
                item = self._queue.get(timeout=self.check_every_s)
            except queue.Empty:
                self._check()
                continue
            batch: list[Any] = []
            stop = False
            while True:
                if item is None:
                    stop = True
                    break
                if isinstance(item, threading.Event):
                    self._write(batch)
                    batch = []
                    item.set()
                else:
                    batch.append(item)
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
            self._write(batch)
            if stop:
                return

    def _check(self) -> bool:
        from ..store import StoreError

        try:
            self.store.check_file()
        except StoreError as exc:
            self.health.set(False, str(exc))
            return False
        return True

    def _write(self, batch: list[Any]) -> None:
        """Commit ``batch`` (``(target, header, event, future)``) and resolve the futures."""
        if not batch:
            return
        from ..store import StoreError

        if not self._check():
            err = StoreError(self.health.message)
            for *_, done in batch:
                done.set_exception(err)
            return
        try:
            self._commit(batch)
        except Exception:  # retried one by one below: the good ones still go in
            pass
        else:
            self.health.set(True)
            for *_, done in batch:
                done.set_result(None)
            return
        ok = False
        for target, header, event, done in batch:
            try:
                self._commit([(target, header, event, done)])
            except Exception as exc:
                log.error("could not store an event of web session %s: %s",
                          target.session_id, exc)
                if not isinstance(exc, ValueError):  # a bad event is not a broken store
                    self.health.set(False, _one_line(exc))
                done.set_exception(exc if isinstance(exc, StoreError)
                                   else StoreError(_one_line(exc)))
            else:
                ok = True
                done.set_result(None)
        if ok and len(batch) > 1:
            # some went in: the store works; a bad event (logged) is not a broken store
            self.health.set(True)

    def _commit(self, batch: list[Any]) -> None:
        """One transaction for ``batch``; sessions not yet in the store are created first."""
        groups: list[tuple[int, list[Event]]] = []
        for target, header, _, _ in batch:
            if target.session_id is None:
                target.session_id = self.store.create(header, source=target.source)
        for target, _, event, _ in batch:
            if groups and groups[-1][0] == target.session_id:
                groups[-1][1].append(event)
            else:
                groups.append((target.session_id, [event]))
        self.store.append_batch(groups)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


class QueuedSink:
    """A :class:`~bayesteach.teaching.TeachingLoop` sink writing through an :class:`EventWriter`.

    Events are held back until :meth:`activate` (the first reward), then every event goes
    to the writer as it is recorded.

    Attributes
    ----------
    last : concurrent.futures.Future or None
        The future of the latest event handed to the writer (done once it is committed).
    """

    def __init__(self, writer: EventWriter, target: StoreSink) -> None:
        self._writer, self._target = writer, target
        self._pending: list[tuple[Header, Event]] = []
        self.active = False
        self.last: Future[None] | None = None

    def __call__(self, header: Header, event: Event) -> None:
        if self.active:
            self.last = self._writer.put(self._target, header, event)
        else:
            self._pending.append((header, event))

    def activate(self) -> None:
        """Store this session: write the events kept so far, and all later ones."""
        if not self.active:
            self.active = True
            for header, event in self._pending:
                self.last = self._writer.put(self._target, header, event)
            self._pending.clear()

    @property
    def session_id(self) -> int | None:
        """The store's id of the session, once its first event is committed."""
        return self._target.session_id


# ---- the session -----------------------------------------------------------------------------
class LiveSession:
    """The room, the robot and the teacher of one browser tab.

    Parameters
    ----------
    writer : EventWriter or None
        Where the sessions' events are stored; None stores nothing.
    seed : int, optional
        Seeds the first room (its seed is ``seed``) and the seeds of later rooms; from the
        OS when omitted.
    layout : {"random", "paper"}
        The first room: drawn from its seed, or the paper's (Fig. 3).
    speed : float
        Simulated seconds per wall-clock second, in ``(0, MAX_SPEED]``.
    world_params : WorldParams, optional
    number : int
        This connection's number on the server (for logs and the ``hello`` message).
    model : str, optional
        The model of the first room: a registered name or an import path
        (``bayesteach.models.MODELS``); :data:`bayesteach.models.DEFAULT_MODEL` by default.
    engine : str
        The inference engine of every room.
    selector : str, optional
        The action selector for ``model``; None: the model's ``default_selector``. A model
        picked later on the page always uses its own default.
    models : sequence of str, optional
        The models the page may pick (``new_room`` / ``watch`` with ``model``): ``model``
        and every registered one by default. Nothing else is ever looked up for a client.
    rig : bayesteach.web.camera.CameraRig, optional
        A camera and a robot (``serve --camera``): the room is the one the camera sees,
        the robot acts through the driver (the tab must hold ``rig.in_use``). Rooms cannot
        be drawn or arranged; a live camera sets the pace (no speed), and the robot is
        stopped while the session is paused or over.

    Attributes
    ----------
    loop : TeachingLoop
        The current teaching session.
    mode : str
        ``"teach"`` (a person presses) or ``"watch"`` (a simulated teacher does).
    finished : bool
        "Done teaching" happened (or the simulated teacher was satisfied).
    """

    def __init__(self, writer: EventWriter | None, *, seed: int | None = None,
                 layout: str = "random", speed: float = 1.0,
                 world_params: WorldParams | None = None, number: int = 0,
                 model: str | None = None, engine: str = "collapsed",
                 selector: str | None = None, models: Any = None, rig: Any = None) -> None:
        self.writer = writer
        self.rig = rig
        if rig is not None:
            world_params = rig.world_params
        self.wp = world_params if world_params is not None else WorldParams()
        self.number = number
        self.model_name = model if model is not None else DEFAULT_MODEL
        self.engine_name = engine
        self._selectors = {self.model_name: selector} if selector is not None else {}
        names = list(models) if models is not None else [self.model_name, *MODELS]
        self.models = tuple(dict.fromkeys([self.model_name, *names]))
        self._belief_key: Any = None
        self._belief_wall = math.inf
        self.speed = _check_speed(speed)
        self.paused = False
        root = np.random.SeedSequence(seed)
        self._room_seeds = np.random.default_rng(root)
        self._debt = 0.0
        self._robot_stopped = False
        first = seed if seed is not None else self._draw_seed()
        self._new_room(first, layout)

    # ---- rooms -------------------------------------------------------------------------------
    def _draw_seed(self) -> int:
        return int(self._room_seeds.integers(2**31))

    def _new_room(self, seed: int, layout: str) -> None:
        if self.rig is not None:   # the camera's room: whatever it sees now
            self.room_seed, self.layout = seed, "camera"
            self._begin("teach")
            return
        s_layout, _, _ = session_seeds(seed)
        if layout == "paper":
            start = initial(self.wp, None, robot=list(PAPER_ROBOT),
                            balls=[list(b) for b in PAPER_BALLS])
        else:
            start = initial(self.wp, np.random.default_rng(s_layout))
        self.room_seed, self.layout, self._start = seed, layout, start
        self._begin("teach")

    def _begin(self, mode: str, teacher: str | None = None, task: Task | None = None) -> None:
        """Start a teaching session in the current room's start layout."""
        seed = self.room_seed
        _, s_robot, s_camera = session_seeds(seed)
        wp = self.wp
        camera = (np.random.default_rng(s_camera)
                  if (wp.camera_noise_mm or wp.camera_noise_rad) else None)
        self.mode, self.task = mode, task
        self.teacher_name = teacher if teacher is not None else "person"
        self.teacher: Teacher | None = (
            TEACHERS[teacher](task, np.random.default_rng([seed, 1])) if teacher else None)
        model = self.model_name
        selector = self._selectors.get(model) or getattr(MODELS[model], "default_selector",
                                                         "sample")
        meta: dict[str, Any] = {"client": "web", "teacher": self.teacher_name, "seed": seed,
                                "layout": self.layout, "model": model,
                                "engine": self.engine_name, "selector": selector}
        if task is not None:
            meta["task"] = _task_json(task)
        self.sink = self.writer.sink("web") if self.writer is not None else None
        if self.rig is not None:
            meta["camera"] = self.rig.description
            self.loop = TeachingLoop(None, wp, np.random.default_rng(s_robot), model=model,
                                     engine=self.engine_name, selector=selector,
                                     platform=self.rig.platform(), meta=meta, sink=self.sink)
            self._start = self.loop.start_world
        else:
            self.loop = TeachingLoop(self._start, wp, np.random.default_rng(s_robot),
                                     model=model, engine=self.engine_name,
                                     selector=selector, camera_rng=camera, meta=meta,
                                     sink=self.sink)
        self.finished = False
        self._debt = 0.0
        self._belief_key, self._belief_wall = None, math.inf
        log.info("tab %d: %s session in room %d (%s), model %s", self.number, mode, seed,
                 self.layout, model)

    def _pick_model(self, name: str | None, request: str) -> None:
        """Use model ``name`` from the next session on (one the page may pick)."""
        if name is None:
            return
        if name not in self.models:
            raise ProtocolError(f"unknown model {name!r}; valid: {', '.join(self.models)}",
                                field="model", request=request)
        self.model_name = name

    def _end_current(self) -> None:
        """Close the current teaching session (its ``end`` event) unless already closed."""
        if not self.finished:
            self.loop.finish()
            self.finished = True

    @property
    def started(self) -> bool:
        """Whether the current session has had a reward (and so is in the store)."""
        return bool(self.loop.reports)

    # ---- time --------------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return not (self.paused or self.finished)

    def advance(self, wall_s: float) -> list[dict[str, Any]]:
        """Simulate what ``wall_s`` seconds of wall-clock time are worth at this speed.

        The world moves in whole steps of ``dt``; the remainder carries over to the next
        call. In "watch" mode the teacher watches every step and presses when it will.

        Returns
        -------
        list of dict
            ``signal`` messages of the simulated teacher's presses, in order.
        """
        self._belief_wall += max(wall_s, 0.0)
        rig = self.rig
        if not self.running:
            if rig is not None and not self._robot_stopped:
                rig.stop()          # a paused or finished session leaves the robot still
                self._robot_stopped = True
            return []
        self._robot_stopped = False
        paced = rig is not None and rig.paced
        if not paced:
            dt = self.wp.dt
            self._debt = min(self._debt + self.speed * max(wall_s, 0.0), MAX_STEP_S)
            n = int(self._debt / dt + 1e-9)
            self._debt -= n * dt
        else:
            # a live camera sets the pace: a step per new frame, never waiting for one
            n = MAX_CAMERA_STEPS
        out: list[dict[str, Any]] = []
        loop, teacher = self.loop, self.teacher
        for _ in range(n):
            if paced and not rig.ready():
                break
            loop.step()
            if teacher is not None:
                if teacher.observe(loop.t, observe(loop.world, self.wp)):
                    out.append(self._press("teacher"))
                if teacher.satisfied:
                    break
        return out

    @property
    def teacher_done(self) -> bool:
        """The simulated teacher is satisfied (or gave up) and teaching should end."""
        return self.teacher is not None and not self.finished and self.teacher.satisfied

    def _press(self, by: str) -> dict[str, Any]:
        rep: SignalReport = self.loop.press()
        if self.sink is not None:
            self.sink.activate()
        reason = None
        if by == "teacher":
            records = getattr(self.teacher, "records", None)
            reason = records[-1].reason if records else None
        belief = self._belief()
        msg = {"type": "signal", "by": by, "reason": reason, "report": rep.to_json(),
               **state_json(self.loop.snapshot()),
               "reading": reading_json(rep.type if rep.accepted else None),
               "learned": belief["learned"], "belief": belief, "plan": self._plan_json(),
               "stored": None}
        if self.sink is not None:
            # the server sends this message only once the signal's event is committed
            # (it pops the future and sets "stored"): see bayesteach.web.app
            msg[COMMIT_KEY] = self.sink.last
        return msg

    def _belief(self, learned: LearnedTask | None = None) -> dict[str, Any]:
        """The panels and the learned task now (:func:`bayesteach.web.belief.belief_json`;
        ``learned``: the learned task, if already computed from the same posterior)."""
        engine = self.loop.engine
        post = engine.posterior()
        self._belief_key = (post.n_signals, post.log_evidence)
        self._belief_wall = 0.0
        return belief_json(self.loop.model, post, engine.context, learned)

    def _plan_json(self) -> dict[str, Any]:
        """What the robot is doing now, in the selector's words."""
        plan = self.loop.plan
        return {"label": plan.label, "showing": bool(plan.showing),
                "holding": self.loop.holding}

    # ---- messages ----------------------------------------------------------------------------
    def hello(self) -> dict[str, Any]:
        """The ``hello`` message: everything the page needs to (re)draw this session."""
        wp, loop = self.wp, self.loop
        n = wp.n_balls
        belief = self._belief()
        return {
            "type": "hello", "session": self.number, "seed": self.room_seed,
            "layout": self.layout, "mode": self.mode, "teacher": self.teacher_name,
            "task": _task_json(self.task), "room": [wp.room_width, wp.room_height],
            "params": {"n_balls": n, "robot_radius": wp.robot_radius,
                       "ball_radius": wp.ball_radius, "ring_distance": wp.ring_distance,
                       "capture_radius": wp.capture_radius, "dt": wp.dt},
            **state_json(self._start), "t": loop.t, "speed": self.speed,
            "paused": self.paused, "max_speed": MAX_SPEED,
            "model": self.model_name, "models": list(self.models),
            "engine": self.engine_name, "selector": loop.header.meta["selector"],
            "belief": belief, "learned": belief["learned"], "plan": self._plan_json(),
            "teachers": sorted(TEACHERS), "paper_task": _task_json(PAPER_TASK),
            "store": (self.writer.health.json() if self.writer is not None
                      else {"saving": False, "message": "this server has no store"}),
            "camera": None if self.rig is None else self.rig.description,
        }

    def frame(self) -> dict[str, Any]:
        """The ``frame`` message: the world now, what the robot is doing, and the belief
        when it has changed (at most :data:`BELIEF_HZ` per second of wall time)."""
        out = {"type": "frame", "t": round(self.loop.t, 3), **state_json(self.loop.world),
               "speed": self.speed, "paused": self.paused,
               "signals": len(self.loop.reports), "plan": self._plan_json()}
        if self._belief_wall >= 1.0 / BELIEF_HZ:
            post = self.loop.engine.posterior()
            if (post.n_signals, post.log_evidence) != self._belief_key:
                out["belief"] = self._belief()
        return out

    @singledispatchmethod
    def handle(self, msg: Any) -> list[dict[str, Any]]:
        """Carry out one client request (except ``finish``: see :meth:`finish`).

        Parameters
        ----------
        msg : Reward, Pause, SpeedChange, NewRoom, MoveBall or Watch

        Returns
        -------
        list of dict
            The messages to send back.

        Raises
        ------
        ProtocolError
            The request is impossible now; nothing has changed.
        """
        raise ProtocolError(f"cannot handle {type(msg).__name__} here")

    @handle.register
    def _(self, msg: Reward) -> list[dict[str, Any]]:
        if self.finished:
            raise ProtocolError("teaching is over: start a new room (or teach again)",
                                request="reward")
        if self.mode == "watch":
            raise ProtocolError("a simulated teacher is teaching; start a new room to teach "
                                "yourself", request="reward")
        try:
            return [self._press("you")]
        except MemoryCapExceeded as exc:
            raise ProtocolError(f"this session holds no more rewards ({exc}); press Done "
                                f"teaching or start again", request="reward") from None

    @handle.register
    def _(self, msg: Pause) -> list[dict[str, Any]]:
        self.paused = msg.paused
        return [self.frame()]

    @handle.register
    def _(self, msg: SpeedChange) -> list[dict[str, Any]]:
        self.speed = _check_speed(msg.value)
        return [self.frame()]

    @handle.register
    def _(self, msg: NewRoom) -> list[dict[str, Any]]:
        seed = msg.seed
        if msg.layout == "same" and seed is not None:
            raise ProtocolError("layout 'same' keeps the room: give no seed",
                                field="seed", request="new_room")
        if self.rig is not None and msg.layout != "same":
            raise ProtocolError("the room is the one the camera sees: start again in it "
                                "(layout 'same') or arrange the real balls",
                                field="layout", request="new_room")
        if msg.layout == "paper" and self.wp.n_balls != len(PAPER_BALLS):
            raise ProtocolError(f"the paper's room has {len(PAPER_BALLS)} balls",
                                field="layout", request="new_room")
        self._pick_model(msg.model, "new_room")
        if msg.layout == "same":
            self._end_current()
            self._begin("teach")
        else:
            self._end_current()
            self._new_room(seed if seed is not None else self._draw_seed(), msg.layout)
        return [self.hello()]

    @handle.register
    def _(self, msg: MoveBall) -> list[dict[str, Any]]:
        if self.rig is not None:
            raise ProtocolError("the room is the one the camera sees: move the balls by hand",
                                field="ball", request="move_ball")
        n = self.wp.n_balls
        if msg.ball > n:
            raise ProtocolError(f"there is no ball {msg.ball}: the balls are 1..{n}",
                                field="ball", request="move_ball")
        if self.mode == "watch" and not self.finished:
            raise ProtocolError("the simulated teacher is teaching: start a new room to "
                                "arrange it", request="move_ball")
        if self.started and not self.finished:
            raise ProtocolError("balls can be moved only before the first reward",
                                field="ball", request="move_ball")
        balls = np.array(self._start.balls)
        balls[msg.ball - 1] = (msg.x, msg.y)
        try:
            start = initial(self.wp, None, robot=self._start.robot, balls=balls)
        except ValueError as exc:
            raise ProtocolError(str(exc), field="ball", request="move_ball") from None
        self._end_current()
        self._start = start
        self.layout = "arranged"
        self._begin("teach")
        return [self.hello()]

    @handle.register
    def _(self, msg: Watch) -> list[dict[str, Any]]:
        if msg.teacher not in TEACHERS:
            raise ProtocolError(f"unknown teacher {msg.teacher!r}; valid: "
                                f"{', '.join(sorted(TEACHERS))}", field="teacher",
                                request="watch")
        task = PAPER_TASK
        if msg.task is not None:
            try:
                task = Task(msg.task.mov, msg.task.wrt, msg.task.distance_mm)
                task.check_fits(self.loop.snapshot())
            except ValueError as exc:
                raise ProtocolError(str(exc), field="task", request="watch") from None
        self._pick_model(msg.model, "watch")
        self._end_current()
        self._begin("watch", msg.teacher, task)
        return [self.hello()]

    # ---- the end -------------------------------------------------------------------------------
    def finish(self) -> list[dict[str, Any]]:
        """"Done teaching": close the session, then execute the learned task (Fig. 4).

        Slow (the whole execution is simulated, up to ``execution_timeout_s``): the server
        runs it in a worker thread, the world being stopped meanwhile.

        Returns
        -------
        list of dict
            The ``learned`` and ``execution`` messages.

        Raises
        ------
        ProtocolError
            Already finished.
        """
        if self.finished:
            raise ProtocolError("teaching is already over", request="finish")
        self._end_current()
        loop = self.loop
        lt = loop.learned()
        # the panels as the answer stands: the curve's mark is the number the answer says
        belief = self._belief(lt)
        execution = loop.execute(self.task)
        session_id = None
        if self.sink is not None and self.sink.active and self.writer is not None:
            self.writer.flush()
            session_id = self.sink.session_id
        learned = learned_json(lt, loop.model)
        log.info("tab %d: done after %d signals: %s", self.number, len(loop.reports),
                 learned["text"])
        states = [{"t": round(ev.t, 3), **state_json(ev.snapshot)}
                  for ev in execution.session.states]
        return [
            {"type": "learned", "learned": learned, "signals": len(loop.reports),
             "session_id": session_id, "belief": belief},
            {"type": "execution", "status": execution.status,
             "separation_mm": execution.separation_mm, "error_mm": execution.error_mm,
             "learned": learned, "states": states},
        ]

    def close(self) -> None:
        """The tab is gone: end the teaching session (an ``end`` event if it was stored)."""
        self._end_current()


def _check_speed(speed: float) -> float:
    if isinstance(speed, bool) or not isinstance(speed, int | float) or not (
            math.isfinite(speed) and 0.0 < speed <= MAX_SPEED):
        raise ProtocolError(f"speed must be in (0, {MAX_SPEED:g}], got {speed!r}",
                            field="value", request="speed")
    return float(speed)

