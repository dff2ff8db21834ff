"""Fixtures of the web tests: a real server in a subprocess, and a client helper."""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Coroutine, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.asyncio.client import connect

from bayesteach.web.screenshot import free_port


@dataclass(frozen=True)
class Server:
    base_url: str
    ws_url: str
    db: Path

    def get(self, path: str) -> httpx.Response:
        return httpx.get(self.base_url + path, timeout=10)


@contextmanager
def server_process(db: Path, *args: str, path: tuple[Path, ...] = ()
                   ) -> Iterator[tuple[Server, subprocess.Popen]]:
    """``python -m bayesteach.web [args]`` on a free loopback port; stopped with SIGINT after.
    ``path``: directories put first on the server's ``PYTHONPATH`` (for a model named by import
    path)."""
    port = free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if path:
        env["PYTHONPATH"] = os.pathsep.join([*map(str, path), *filter(None, [
            env.get("PYTHONPATH")])])
    proc = subprocess.Popen(
        [sys.executable, "-m", "bayesteach.web", "--port", str(port), "--db", str(db), *args],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 30
    while True:
        if proc.poll() is not None:
            out = proc.stdout.read() if proc.stdout else ""
            pytest.fail(f"the server exited with {proc.returncode}:\n{out}")
        try:
            if httpx.get(base + "/api/status", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("the server did not start within 30 s")
        time.sleep(0.05)
    try:
        yield Server(base, f"ws://127.0.0.1:{port}/ws", db), proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One server with a temporary store for the whole session."""
    with server_process(tmp_path_factory.mktemp("web") / "sessions.db") as (srv, _):
        yield srv


def run_async(coro: Coroutine[Any, Any, Any], timeout: float = 60.0) -> Any:
    """Run ``coro`` on a fresh event loop in a worker thread (isolated from Playwright's)."""
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coro).result(timeout)


async def receive_until(ws: Any, type_: str, timeout: float = 10.0) -> dict[str, Any]:
    """The next message of ``type_`` from a websockets client, skipping others."""
    async with asyncio.timeout(timeout):
        while True:
            msg = json.loads(await ws.recv())
            if msg["type"] == type_:
                return msg


def wait_for(predicate: Any, timeout: float = 10.0, interval: float = 0.05) -> Any:
    """Poll ``predicate()`` until it returns something truthy; that value, or fail."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {predicate}")
        time.sleep(interval)


async def _pressing_tab(url: str, window: list[float]) -> dict:
    """One tab: read everything; in the window ``[start, stop)`` count the frames that
    arrive and reward once a second."""
    async with connect(url, max_size=2**20) as ws:
        hello = await receive_until(ws, "hello")
        frames, signals, first_t, last_t = 0, 0, None, None
        next_reward = None
        while (now := time.monotonic()) < window[1]:
            inside = now >= window[0]
            if inside and next_reward is None:
                next_reward = now + 0.5
            if next_reward is not None and now >= next_reward:
                await ws.send(json.dumps({"type": "reward"}))
                next_reward += 1.0
            try:
                msg = json.loads(await asyncio.wait_for(ws.recv(), timeout=0.2))
            except TimeoutError:
                continue
            if not inside:
                continue
            if msg["type"] == "frame":
                frames += 1
                first_t = msg["t"] if first_t is None else first_t
                last_t = msg["t"]
            elif msg["type"] == "signal":
                signals += 1
        return {"seed": hello["seed"], "fps": frames / (window[1] - window[0]),
                "signals": signals, "sim_s": (last_t or 0.0) - (first_t or 0.0)}


async def pressing_tabs(ws_url: str, n: int, seconds: float) -> list[dict]:
    """``n`` tabs (seeds 0..n-1), each pressing once a second for ``seconds`` once all are
    greeted: per tab, its seed, the frames per second it received, its signals and the
    simulated time its frames covered."""
    window = [float("inf"), float("inf")]
    tasks = [asyncio.create_task(_pressing_tab(f"{ws_url}?seed={i}", window)) for i in range(n)]
    await asyncio.sleep(1.5)  # every tab connected and greeted
    start = time.monotonic()
    window[:] = [start, start + seconds]
    return await asyncio.gather(*tasks)


@pytest.fixture(scope="module")
def browser():
    """Debian's chromium, headless (Playwright); a test fails, never skips, without it."""
    from playwright.sync_api import sync_playwright

    from bayesteach.web.screenshot import launch_chromium

    with sync_playwright() as pw:
        try:
            b = launch_chromium(pw)
        except Exception as exc:  # the requirement: fail, never skip
            pytest.fail(f"chromium cannot start: {exc}")
        yield b
        b.close()
