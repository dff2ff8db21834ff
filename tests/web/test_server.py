"""The real server (uvicorn in a subprocess) under WebSocket clients: frame rate, errors,
closed tabs."""

from __future__ import annotations

import asyncio
import json
import logging
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

from bayesteach.store import Store
from bayesteach.web.live import FRAME_HZ

from . import slow_model
from .conftest import pressing_tabs, receive_until, run_async, server_process, wait_for

log = logging.getLogger(__name__)

N_CLIENTS = 20
MEASURE_S = 4.0
#: frames keep flowing to every tab (a fifth of the 25 frames/s); the rates themselves are
#: measured in bench/test_server_load.py (20-25 frames/s on an idle 2-core machine)
MIN_FPS = 5.0


def test_twenty_tabs_keep_their_frame_rate(tmp_path):
    """Twenty tabs with the paper's model (a press costs well under a millisecond). That a
    heavier press holds up no other tab is tested below, by a slow press that costs no core;
    the frame rates under the default model's real presses: bench/test_server_load.py."""
    with server_process(tmp_path / "sessions.db", "--model", "woodward2009") as (server, _):
        _twenty_tabs(server)


def _twenty_tabs(server):
    results = run_async(pressing_tabs(server.ws_url, N_CLIENTS, MEASURE_S))
    rates = sorted(r["fps"] for r in results)
    log.warning("frames/s per client with %d clients over %.0f s: min %.1f, median %.1f, "
                "max %.1f", N_CLIENTS, MEASURE_S, rates[0], rates[len(rates) // 2], rates[-1])
    print(f"\n{N_CLIENTS} clients: frames/s min {rates[0]:.1f} median "
          f"{rates[len(rates) // 2]:.1f} max {rates[-1]:.1f}")
    assert len(results) == N_CLIENTS
    assert rates[0] >= MIN_FPS, results
    # each tab is its own session, advancing in real time (speed 1) and taking rewards
    assert {r["seed"] for r in results} == set(range(N_CLIENTS))
    for r in results:
        assert r["signals"] >= MEASURE_S - 1
        assert r["sim_s"] == pytest.approx(MEASURE_S, abs=0.5)
    # closed tabs end their sessions, which are stored with every reward
    wait_for(lambda: server.get("/api/status").json()["live_sessions"] == 0)
    def ended() -> list | None:  # every tab's end event is written (one by one)
        rows = [r for r in server.get("/api/sessions").json()
                if r["meta"].get("seed") in range(N_CLIENTS) and r["ended"]
                and r["meta"]["teacher"] == "person"]
        return rows if len(rows) >= N_CLIENTS else None

    assert len(wait_for(ended)) >= N_CLIENTS


async def _one_slow_press(ws_url: str) -> tuple[float, float, list[float]]:
    """Tab A presses once (a press of ``slow_model.PRESS_S``) while tab B only watches: when
    the press was sent, when its ``signal`` came back, and when each of B's frames came."""
    async with connect(f"{ws_url}?seed=0") as a, connect(f"{ws_url}?seed=1") as b:
        await receive_until(a, "hello")
        await receive_until(b, "hello")
        arrivals: list[float] = []

        async def watch() -> None:
            while True:
                if json.loads(await b.recv())["type"] == "frame":
                    arrivals.append(time.monotonic())

        watcher = asyncio.create_task(watch())
        await asyncio.sleep(1.0)
        sent = time.monotonic()
        await a.send(json.dumps({"type": "reward"}))
        await receive_until(a, "signal", timeout=30)
        answered = time.monotonic()
        await asyncio.sleep(0.5)
        watcher.cancel()
        return sent, answered, arrivals


def test_a_slow_press_never_holds_up_another_tabs_frames(tmp_path):
    """One tab's press runs in the request thread, off the event loop and off the thread that
    ticks the clocks, so another tab's frames keep coming while it runs. The press is made
    slow by a sleep (``slow_model.py``), which leaves the machine idle: the frames it stops
    would be stopped by the design, whatever the machine. (How many frames tabs get under real
    presses, which cost cores: ``bench/test_server_load.py``.)"""
    with server_process(tmp_path / "sessions.db", "--model", "slow_model:SlowPresses",
                        path=(Path(__file__).parent,)) as (srv, _):
        sent, answered, arrivals = run_async(_one_slow_press(srv.ws_url))
    assert answered - sent >= slow_model.PRESS_S  # the slow model did the press
    during = [t for t in arrivals if sent + 0.1 <= t <= sent + slow_model.PRESS_S - 0.1]
    expected = FRAME_HZ * (slow_model.PRESS_S - 0.2)
    assert len(during) >= expected / 2, (len(during), expected)
    gaps = np.diff([sent, *during, answered])
    assert gaps.max() < 0.5, gaps


async def _bad_messages(ws_url: str) -> list[dict]:
    async with connect(f"{ws_url}?seed=123") as ws:
        await receive_until(ws, "hello")
        replies = []
        for text in ["{{{", '{"type": "teleport"}', '{"type": "reward", "hard": true}',
                     '{"type": "move_ball", "ball": 7, "x": 1, "y": 1}', "[]",
                     '{"type": "new_room", "layout": "same", "seed": 4}']:
            await ws.send(text)
            replies.append(await receive_until(ws, "error"))
        await ws.send(b"\xff\xfe")
        replies.append(await receive_until(ws, "error"))
        await ws.send(json.dumps({"type": "reward"}))
        replies.append(await receive_until(ws, "signal"))
        replies.append(await receive_until(ws, "frame"))
        return replies


def test_bad_messages_over_a_real_socket(server):
    *errors, signal, frame = run_async(_bad_messages(server.ws_url))
    assert [e["field"] for e in errors] == [None, "type", "hard", "ball", None, "seed", None]
    assert "unknown message type 'teleport'" in errors[1]["message"]
    assert "no ball 7" in errors[3]["message"]
    assert "binary" in errors[6]["message"]
    assert signal["report"]["signal"] == 1 and signal["report"]["accepted"]
    assert frame["signals"] == 1


async def _teach_and_vanish(ws_url: str, abort: bool) -> dict:
    ws = await connect(f"{ws_url}?seed={9000 + abort}")
    await receive_until(ws, "hello")
    await receive_until(ws, "frame")
    await ws.send(json.dumps({"type": "reward"}))
    sig = await receive_until(ws, "signal")
    if abort:
        ws.transport.abort()  # the tab is killed: no closing handshake
    else:
        await ws.close()
    return sig


@pytest.mark.parametrize("abort", [False, True], ids=["closed", "killed"])
def test_a_closed_tab_ends_its_session_in_the_store(server, abort):
    sig = run_async(_teach_and_vanish(server.ws_url, abort))

    def mine():
        rows = [r for r in server.get("/api/sessions").json()
                if r["meta"].get("seed") == 9000 + abort]
        return rows if rows and rows[0]["ended"] else None

    (row,) = wait_for(mine)
    assert row["n_signals"] == 1
    replay = server.get(f"/api/sessions/{row['id']}/replay").json()
    assert replay["reports"][0]["mov"] == pytest.approx(sig["report"]["mov"], abs=1e-12)
    lines = server.get(f"/api/sessions/{row['id']}/file").text.splitlines()
    assert json.loads(lines[-1])["event"] == "end"


async def _cross_origin(ws_url: str) -> None:
    async with connect(ws_url, origin="http://evil.example"):
        pass


def test_a_cross_site_page_cannot_open_a_session(server):
    with pytest.raises(InvalidStatus) as info:
        run_async(_cross_origin(server.ws_url))
    assert info.value.response.status_code == 403


def test_the_server_listens_on_loopback_only(server):
    assert server.base_url.startswith("http://127.0.0.1:")
    import argparse

    from bayesteach.web.cli import register

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    register(sub)
    ns = parser.parse_args(["serve"])
    assert ns.host == "127.0.0.1" and ns.port == 8000 and ns.speed == 1.0 and ns.db is None
    ns = parser.parse_args(["serve", "--host", "0.0.0.0", "--port", "9", "--speed", "3"])
    assert (ns.host, ns.port, ns.speed) == ("0.0.0.0", 9, 3.0)


async def _teach_then_stop_the_server(ws_url: str, proc) -> int:
    async with connect(f"{ws_url}?seed=77") as ws:
        await receive_until(ws, "hello")
        await ws.send(json.dumps({"type": "reward"}))
        await receive_until(ws, "signal")
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        with pytest.raises(ConnectionClosed) as info:
            while True:
                await ws.recv()
        return info.value.rcvd.code


def test_stopping_the_server_ends_the_live_sessions(tmp_path):
    db = tmp_path / "sessions.db"
    with server_process(db) as (srv, proc):
        code = run_async(_teach_then_stop_the_server(srv.ws_url, proc))
        assert proc.wait(15) == 0
    assert code == 1012  # service restart
    with Store(db) as st:
        (info,) = st.list()
        assert info.ended and info.n_signals == 1
