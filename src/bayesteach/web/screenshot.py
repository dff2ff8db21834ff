"""A screenshot of the teaching page mid-teaching, taken with headless chromium.

``python -m bayesteach.web.screenshot docs/teaching.png`` starts the server on a free
loopback port with a temporary store, opens the page in Debian's chromium (Playwright,
never a downloaded browser), lets the simulated shaping teacher teach the paper's task in
the paper's room for a few rewards, and saves a PNG of the page. The browser tests use
:func:`running_server` and :func:`launch_chromium` from here too.
"""

from __future__ import annotations

import argparse
import logging
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = ["CHROMIUM", "CHROMIUM_ARGS", "free_port", "launch_chromium", "running_server",
           "take_screenshot"]

log = logging.getLogger(__name__)

CHROMIUM = "/usr/bin/chromium"
"""Debian's chromium: the only browser the project drives."""

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


@contextmanager
def running_server(db: str | Path, *, speed: float = 1.0, host: str = "127.0.0.1",
                   timeout: float = 20.0, model: str | None = None) -> Iterator[str]:
    """The app under uvicorn in a background thread; yields its base URL.

    Parameters
    ----------
    db : str or Path
        The session store.
    speed : float
        Initial simulation speed.
    host : str
    timeout : float
        Seconds to wait for the server to start.
    model : str, optional
        The tabs' model (``bayesteach serve --model``); the default model if omitted.
    """
    import uvicorn

    from .app import create_app
    from .cli import WS_MAX_BYTES

    port = free_port(host)
    config = uvicorn.Config(create_app(db, speed=speed, model=model), host=host, port=port,
                            log_level="warning", ws_max_size=WS_MAX_BYTES,
                            timeout_graceful_shutdown=5)
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, name="bayesteach-uvicorn", daemon=True)
    thread.start()
    deadline = time.monotonic() + timeout
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            server.should_exit = True
            raise RuntimeError(f"the server did not start on {host}:{port}")
        time.sleep(0.02)
    try:
        yield f"http://{host}:{port}"
    finally:
        server.should_exit = True
        thread.join(15)


def launch_chromium(playwright: Any) -> Any:
    """Debian's chromium, headless, through Playwright (raises if it cannot start)."""
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS,
                                      headless=True)


def take_screenshot(out: str | Path, *, base_url: str | None = None, browser: Any = None,
                    seed: int = 5, speed: float = 20.0, rewards: int = 5, width: int = 1440,
                    height: int = 1000, timeout_s: float = 60.0,
                    model: str | None = None) -> Path:
    """Save a PNG of the page while the simulated teacher teaches.

    Parameters
    ----------
    out : str or Path
        The PNG to write (its directory is created).
    base_url : str, optional
        A running server; by default one is started with a temporary store.
    browser : playwright.sync_api.Browser, optional
        A browser to use; by default chromium is launched (:func:`launch_chromium`).
    seed : int
        The room's seed (``?seed=``); the room is the paper's (``?layout=paper``).
    speed : float
        Simulation speed while waiting for the rewards.
    rewards : int
        Take the picture once this many rewards were given (or fail after ``timeout_s``).
    width, height : int
        The browser window, CSS pixels.
    timeout_s : float
    model : str, optional
        The model of the server started here (ignored with ``base_url``).

    Returns
    -------
    Path
        ``out``.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, contextmanager_or(base_url, tmp, model) as url:
        if browser is not None:
            _shoot(browser, url, out, seed, speed, rewards, width, height, timeout_s)
            return out
        from playwright.sync_api import sync_playwright

        with sync_playwright() as pw:
            own = launch_chromium(pw)
            try:
                _shoot(own, url, out, seed, speed, rewards, width, height, timeout_s)
            finally:
                own.close()
    return out


def _shoot(browser: Any, url: str, out: Path, seed: int, speed: float, rewards: int,
           width: int, height: int, timeout_s: float) -> None:
    from playwright.sync_api import expect

    page = browser.new_page(viewport={"width": width, "height": height},
                            device_scale_factor=1)
    try:
        page.goto(f"{url}/?seed={seed}&layout=paper&speed={speed}")
        page.wait_for_selector("#room[data-layout=paper]")
        page.click("#watch-box summary")
        page.click("[data-testid=watch]")
        count = page.get_by_test_id("signal-count")
        deadline = time.monotonic() + timeout_s
        while int(count.text_content() or 0) < rewards:
            if time.monotonic() > deadline:
                raise TimeoutError(f"fewer than {rewards} rewards after {timeout_s:g} s")
            page.wait_for_timeout(50)
        page.click("[data-testid=pause]")
        expect(page.get_by_test_id("mode")).to_have_text("paused")
        page.click("#watch-box summary")  # fold the form away again
        page.mouse.move(0, 0)
        page.wait_for_timeout(400)  # let the charts redraw
        page.screenshot(path=str(out), full_page=True)
    finally:
        page.close()


@contextmanager
def contextmanager_or(base_url: str | None, tmp: str,
                      model: str | None = None) -> Iterator[str]:
    """``base_url`` if given, else a server on a temporary store in ``tmp``."""
    if base_url is not None:
        yield base_url
        return
    with running_server(Path(tmp) / "sessions.db", model=model) as url:
        yield url


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bayesteach.web.screenshot",
                                description="Screenshot the teaching page mid-teaching.")
    p.add_argument("out", help="PNG file to write")
    p.add_argument("--seed", type=int, default=5)
    p.add_argument("--rewards", type=int, default=5)
    p.add_argument("--speed", type=float, default=20.0)
    p.add_argument("--model", default=None, help="the model (default: the default model)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    path = take_screenshot(args.out, seed=args.seed, rewards=args.rewards, speed=args.speed,
                           model=args.model)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
