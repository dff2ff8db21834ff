"""bayesteach: learn a task from ambiguous human signals by Bayesian inference.

The public API::

    import bayesteach

    task = bayesteach.Task(mov=1, wrt=2, distance_mm=305.0)
    teacher = bayesteach.TEACHERS["shaping"](task, numpy.random.default_rng(1))
    result = bayesteach.simulate(task, teacher, seed=3)     # a teaching session, executed
    report = bayesteach.infer(result.session)                # or a path to a session file

``Task``, ``Teacher`` (the protocol a teacher follows), ``simulate`` and the registries
``MODELS``, ``ENGINES``, ``SELECTORS``, ``TEACHERS`` load on first use (PEP 562), so
``import bayesteach`` stays cheap. Every registry also takes an import path
``package.module:Name``. Importing the package registers the Gymnasium environment
``bayesteach/BallRoom-v0`` when Gymnasium (the ``sim`` extra) is installed.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

__all__ = ["ENGINES", "MODELS", "SELECTORS", "TEACHERS", "Task", "Teacher", "__version__",
           "infer", "simulate"]

if TYPE_CHECKING:  # pragma: no cover
    from .inference import ENGINES
    from .models import MODELS
    from .replay import InferenceReport
    from .session import Session
    from .task import Task
    from .teaching.actions import SELECTORS
    from .teaching.loop import simulate
    from .teaching.teachers import TEACHERS, Teacher

#: public name -> the module that defines it, imported on first access
_LAZY = {
    "Task": "bayesteach.task",
    "Teacher": "bayesteach.teaching.teachers",
    "TEACHERS": "bayesteach.teaching.teachers",
    "SELECTORS": "bayesteach.teaching.actions",
    "simulate": "bayesteach.teaching.loop",
    "MODELS": "bayesteach.models",
    "ENGINES": "bayesteach.inference",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'bayesteach' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


def infer(session: Session | str | os.PathLike[str], *, model: str | None = None,
          engine: str = "collapsed",
          engine_options: dict[str, Any] | None = None) -> InferenceReport:
    """The posterior after every signal of a session: what ``bayesteach infer`` prints.

    Parameters
    ----------
    session : Session or path
        A session object, or the path of a session file (session-format.md).
    model : str, optional
        A registered model name or an import path ``package.module:Name``; default: the
        model the session was taught with (:func:`bayesteach.replay.recorded_model`).
    engine : str
        A registered engine name or an import path.
    engine_options : dict, optional
        The engine's keyword parameters (e.g. ``n_particles``, ``seed`` for ``particles``).

    Returns
    -------
    bayesteach.replay.InferenceReport
        Same as :func:`bayesteach.replay.infer_session`.
    """
    from .replay import infer_session, recorded_model
    from .session import Session, read_session

    if not isinstance(session, Session):
        session = read_session(session)
    return infer_session(session, recorded_model(session) if model is None else model, engine,
                         engine_options=engine_options)


def _register_env() -> None:
    """Register ``bayesteach/BallRoom-v0`` if Gymnasium is installed (idempotent)."""
    if importlib.util.find_spec("gymnasium") is None:  # the optional `sim` extra
        return
    from .world import register_env

    register_env()


_register_env()
