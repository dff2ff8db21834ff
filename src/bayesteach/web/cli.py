"""``bayesteach serve``: the teaching page on a local web server.

:func:`register` adds the subcommand to the ``bayesteach`` parser (``cli._EXTRA_COMMANDS``);
``python -m bayesteach.web`` runs it on its own.
"""

from __future__ import annotations

import argparse
import ipaddress
import logging
from typing import Any

__all__ = ["cmd_serve", "register"]

log = logging.getLogger(__name__)

#: largest WebSocket message the server reads (client messages are < 4 kB)
WS_MAX_BYTES = 64 * 1024


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``serve`` to the ``bayesteach`` subcommands.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.

    Returns
    -------
    argparse.ArgumentParser
        The ``serve`` parser (its ``func`` is :func:`cmd_serve`).
    """
    p = subparsers.add_parser(
        "serve", help="the teaching page in a browser (a local web server)",
        description="Serve the teaching page: teach the simulated robot with the spacebar, "
                    "watch a simulated teacher, replay and download stored sessions. "
                    "Listens on the loopback interface unless --host says otherwise.")
    add_arguments(p)
    p.set_defaults(func=cmd_serve)
    return p


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``serve``."""
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default: 127.0.0.1, this machine only)")
    p.add_argument("--port", type=int, default=8000, help="TCP port (default: 8000)")
    p.add_argument("--db", default=None, help="session store (default: user data dir)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="initial simulation speed, simulated s per s (default: 1.0)")
    p.add_argument("--max-sessions", type=int, default=64,
                   help="concurrent teaching tabs allowed (default: 64)")
    from ..models import DEFAULT_MODEL, MODELS

    # no choices=: an import path names a model outside the project
    p.add_argument("--model", default=DEFAULT_MODEL, metavar="NAME",
                   help=f"the model new tabs learn with: a registered one "
                        f"({', '.join(sorted(MODELS))}) or an import path pkg.mod:Name "
                        f"(default: {DEFAULT_MODEL}); the page can pick any registered one")
    p.add_argument("--engine", default="collapsed", metavar="NAME",
                   help="the inference engine (default: collapsed)")
    p.add_argument("--selector", default=None, metavar="NAME",
                   help="the action selector for --model (default: the model's own)")


def cmd_serve(args: argparse.Namespace) -> int:
    """Run the server until interrupted."""
    import uvicorn

    from ..store import Store, default_db_path
    from .app import check_options, create_app

    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port must be 0..65535, got {args.port}")
    model = getattr(args, "model", None)
    engine = getattr(args, "engine", "collapsed")
    selector = getattr(args, "selector", None)
    # a bad --model, --engine or --selector: one line (ValueError), before the store opens
    check_options(model, engine, selector)
    # open the store now, so a bad --db fails here with its message rather than at startup
    store = Store(args.db if args.db else default_db_path())
    try:
        app = create_app(speed=args.speed, max_sessions=args.max_sessions, store=store,
                         model=model, engine=engine, selector=selector)
        if not _is_loopback(args.host):
            log.warning("listening on %s: anyone who can reach it can teach the robot and "
                        "read the stored sessions", args.host)
        print(f"bayesteach: teaching page at http://{_url_host(args.host)}:{args.port}/ "
              f"(model {model}, store {store.path}); Ctrl-C stops", flush=True)
        uvicorn.run(app, host=args.host, port=args.port, ws_max_size=WS_MAX_BYTES,
                    log_level="warning", access_log=False, timeout_graceful_shutdown=5)
    finally:
        store.close()
    return 0


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host
