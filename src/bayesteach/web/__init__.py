"""The teaching page: a browser tab teaches the simulated robot in real time.

``bayesteach serve`` (:mod:`bayesteach.web.cli`) runs :func:`create_app`
(:mod:`bayesteach.web.app`) under uvicorn. Each tab opens a WebSocket and gets its own
:class:`~bayesteach.web.live.LiveSession` (its own room, robot and posterior); the messages
are documented in :mod:`bayesteach.web.protocol`, the REST endpoints in
:mod:`bayesteach.web.api`. The page itself is plain HTML, CSS and JavaScript in
``static/`` (no build step, nothing loaded from the network).

Importing this package does not import FastAPI (the CLI registers ``serve`` cheaply);
:func:`create_app` is loaded on first use.
"""

from __future__ import annotations

from typing import Any

__all__ = ["create_app"]


def __getattr__(name: str) -> Any:
    if name == "create_app":
        from .app import create_app

        return create_app
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
