"""The WebSocket protocol between the teaching page and the server (JSON text messages).

One WebSocket (``/ws``, optional query ``?seed=N&layout=paper``) is one browser tab and one teaching
session at a time. Every message is a JSON object with a ``type``.

Client -> server
----------------
``{"type": "reward"}``
    The teacher pressed the button: a reward at the current instant of the simulation.
``{"type": "pause", "paused": true | false}``
    Freeze or resume the simulated world (a reward while paused is still accepted).
``{"type": "speed", "value": x}``
    Simulated seconds per wall-clock second, ``0 < x <=`` :data:`MAX_SPEED`.
``{"type": "new_room", "seed": n, "layout": "random" | "paper" | "same", "model": name}``
    (each field optional) Start a new teaching session: a random room (from ``seed`` if
    given), the paper's room (robot at (1300, 1400) mm, Fig. 3) or the current room's start
    layout again; with ``model`` (one of ``hello.models``) the robot learns with that model
    from now on.
``{"type": "move_ball", "ball": k, "x": x_mm, "y": y_mm}``
    Arrange the room: put ball ``k`` at ``(x, y)`` in the start layout. Only before the first
    reward; the robot restarts from its start pose. The layout is validated by
    :func:`bayesteach.world.physics.initial` (inside the room, no overlaps).
``{"type": "finish"}``
    "Done teaching": the session ends and the robot performs the learned task (Fig. 4).
``{"type": "watch", "teacher": "shaping", "task": {"mov": 1, "wrt": 2, "distance_mm": 305}}``
    Restart the current room with a simulated teacher (any registered name) teaching
    ``task`` (default: the paper's, ball 1 to a foot from ball 2); its presses arrive as
    ``signal`` messages; when it is satisfied the session finishes by itself. An optional
    ``model`` as for ``new_room``.

Server -> client
----------------
``hello``
    On connect and whenever a new teaching session starts in the tab (the client resets):
    ``session`` (this connection's number), ``seed`` (the room's seed), ``layout``,
    ``mode`` (``"teach"`` or ``"watch"``), ``teacher``, ``task``, ``room`` ``[W, H]``,
    ``params`` (radii, ``dt``, ``n_balls``), ``robot`` ``[x, y, heading]`` and ``balls``
    ``[[x, y], ...]`` (the start layout), ``speed``, ``paused``, ``model`` (this session's),
    ``models`` (those the page may pick), ``engine``, ``selector``, ``belief`` (before any
    signal), ``learned``, ``plan``, ``teachers``, ``paper_task``, ``store`` (``{saving,
    message}`` as in the ``store`` message).
``frame``
    About 25 per second while the world runs (2 per second while paused): ``t``,
    ``robot``, ``balls``, ``held``, ``speed``, ``paused``, ``signals``, ``plan``; and
    ``belief`` when it has changed since the last one sent (at most 2 per second).
``signal``
    After every reward: ``by`` (``"you"`` or ``"teacher"``), ``reason`` (the simulated
    teacher's), ``report`` (:meth:`bayesteach.replay.SignalReport.to_json`: ``signal``,
    ``t``, ``accepted``, the marginal of every static variable, ``type``, ``entropy_bits``
    or ``reason``), the snapshot at the press (``robot``, ``balls``, ``held``), ``reading``
    (how the model read this press), ``belief``, ``learned`` and ``plan``; ``stored``:
    true once the press's event is committed to the store (the message is sent only
    after the commit, or after a few seconds without one), false if it could not be
    stored, null when the server has no store.
``store``
    ``{"type": "store", "saving": bool, "message": str | null}``: sent to every tab as soon
    as the store stops (or starts again) taking writes: disk full, read-only, the file
    deleted, replaced or damaged. While ``saving`` is false no reward is being saved.

``belief`` (:mod:`bayesteach.web.belief`) is ``{panels, learned}``: one panel per task
variable of the model (``model.task_names``), ``kind`` ``"bars"`` (``values``, ``labels``,
``probs``) or ``"curve"`` (``values``, ``probs``, ``tick``, ``given``), each with
``entropy_bits`` and ``max_entropy_bits``. ``learned`` is ``{mov, wrt, distance_mm,
probability, confident, describe, text}`` (``describe``: the model's own words). ``plan`` is
``{label, showing, holding}``: what the robot is doing, whether it is acting out a task it
is confident of, and whether it has done it and holds still a moment for a press before it
decides again. ``reading`` is ``[{type, p}, ...]``, most probable first.
``learned``
    On "done teaching": ``learned`` (as above), ``signals``, ``session_id`` (in the store;
    ``null`` if nothing was taught), ``belief`` (as above: the panels the answer was read
    from, so that the page's curve marks the number the answer says).
``execution``
    Then the robot performing it from the start layout: ``status``, ``separation_mm``,
    ``error_mm``, ``learned`` and ``states`` ``[{t, robot, balls, held}, ...]`` (5 per
    simulated second) for the page to animate.
``error``
    ``{"type": "error", "message": "...", "field": "ball" | null, "request": "move_ball" |
    null}`` for a malformed, unknown or impossible request, or one beyond the tab's rate
    limits (:mod:`bayesteach.web.limits`: a press within 0.1 s of the last is merged into
    it); the session is left as it was.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

__all__ = [
    "ClientMessage",
    "Finish",
    "MAX_MESSAGE_CHARS",
    "MAX_SPEED",
    "MoveBall",
    "NewRoom",
    "Pause",
    "ProtocolError",
    "Reward",
    "SpeedChange",
    "TaskSpec",
    "Watch",
    "error_message",
    "parse_client_message",
]

MAX_SPEED = 50.0
"""Fastest simulation the page may ask for (simulated seconds per second)."""

MAX_MESSAGE_CHARS = 4096
"""Longest client message accepted; every valid message is far shorter."""


class ProtocolError(ValueError):
    """A client request that cannot be carried out; the session is unchanged.

    Parameters
    ----------
    message : str
        What is wrong, for a person.
    field : str, optional
        The offending field of the request (dotted for nested ones, e.g. ``"task.mov"``).
    request : str, optional
        The request's ``type``, when it was recognised.
    """

    def __init__(self, message: str, field: str | None = None,
                 request: str | None = None) -> None:
        super().__init__(message)
        self.message, self.field, self.request = message, field, request


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class Reward(_Message):
    type: Literal["reward"]


class Pause(_Message):
    type: Literal["pause"]
    paused: bool


class SpeedChange(_Message):
    type: Literal["speed"]
    value: float = Field(gt=0.0, le=MAX_SPEED, allow_inf_nan=False)


#: a model the page may pick (one of the ``hello`` message's ``models``)
ModelName = Field(default=None, min_length=1, max_length=200)


class NewRoom(_Message):
    type: Literal["new_room"]
    seed: int | None = Field(default=None, ge=0, lt=2**63)
    layout: Literal["random", "paper", "same"] = "random"
    model: str | None = ModelName


class MoveBall(_Message):
    type: Literal["move_ball"]
    ball: int = Field(ge=1)
    x: float = Field(allow_inf_nan=False)
    y: float = Field(allow_inf_nan=False)


class Finish(_Message):
    type: Literal["finish"]


class TaskSpec(_Message):
    """A task for the simulated teacher (:class:`bayesteach.teaching.Task`)."""

    mov: int = Field(ge=0)
    wrt: int = Field(ge=1)
    distance_mm: float = Field(gt=0.0, allow_inf_nan=False)


class Watch(_Message):
    type: Literal["watch"]
    teacher: str = Field(default="shaping", max_length=64)
    task: TaskSpec | None = None
    model: str | None = ModelName


ClientMessage = Annotated[
    Reward | Pause | SpeedChange | NewRoom | MoveBall | Finish | Watch,
    Field(discriminator="type"),
]
_ADAPTER: TypeAdapter[Any] = TypeAdapter(ClientMessage)
_TYPES = ("reward", "pause", "speed", "new_room", "move_ball", "finish", "watch")


def parse_client_message(text: str | bytes | None) -> Any:
    """Validate one client message.

    Parameters
    ----------
    text : str
        The WebSocket text frame (a binary frame arrives as ``bytes``, a missing one as
        None; both are refused).

    Returns
    -------
    Reward or Pause or SpeedChange or NewRoom or MoveBall or Finish or Watch

    Raises
    ------
    ProtocolError
        Not text, too long, not JSON, not an object, an unknown ``type``, a missing, extra
        or ill-typed field; ``field`` names the field where there is one.
    """
    if not isinstance(text, str):
        raise ProtocolError("messages must be JSON text frames, not binary")
    if len(text) > MAX_MESSAGE_CHARS:
        raise ProtocolError(f"message too long ({len(text)} > {MAX_MESSAGE_CHARS} characters)")
    try:
        return _ADAPTER.validate_json(text)
    except ValidationError as exc:
        raise _protocol_error(exc) from None


def _protocol_error(exc: ValidationError) -> ProtocolError:
    err = exc.errors(include_url=False)[0]
    kind, loc = err["type"], tuple(err["loc"])
    if kind == "json_invalid":
        return ProtocolError(f"not valid JSON: {err['msg'].removeprefix('Invalid JSON: ')}")
    if kind in ("dict_type", "model_type"):
        return ProtocolError("a message must be a JSON object with a \"type\"")
    if kind == "union_tag_not_found":
        return ProtocolError("the message has no \"type\"", field="type")
    if kind == "union_tag_invalid":
        tag = err.get("ctx", {}).get("tag")
        return ProtocolError(f"unknown message type {tag!r}; valid: {', '.join(_TYPES)}",
                             field="type")
    request, path = (str(loc[0]), loc[1:]) if loc else (None, ())
    field = ".".join(str(p) for p in path) or None
    if kind == "extra_forbidden":
        return ProtocolError(f"unknown field {field!r} in a {request!r} message",
                             field=field, request=request)
    if kind == "missing":
        return ProtocolError(f"{request!r} needs {field!r}", field=field, request=request)
    return ProtocolError(f"{field}: {err['msg']}", field=field, request=request)


def error_message(exc: ProtocolError) -> dict[str, Any]:
    """The ``error`` message for ``exc``."""
    return {"type": "error", "message": exc.message, "field": exc.field,
            "request": exc.request}

