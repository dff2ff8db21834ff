"""Issue 12, the server: one tab cannot stall the others, every message kind is rate
limited, the Host header names this server, replays are bounded, and ``serve`` fails
before printing its URL."""

from __future__ import annotations

import asyncio
import json
import socket
import subprocess
import sys
import time

import httpx
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect
from websockets.asyncio.client import connect
from websockets.exceptions import InvalidStatus

from bayesteach.session import Header, SignalEvent, StateEvent
from bayesteach.store import Store
from bayesteach.web.api import MAX_REPLAY_SIGNALS
from bayesteach.web.app import create_app
from bayesteach.web.limits import (
    FLOOD_CLOSE_AFTER,
    MERGE_PRESS_S,
    RATES,
    SESSIONS_PER_MINUTE,
    ConnectionLimits,
    TokenBucket,
)

from .conftest import receive_until, run_async
from .hardening import BAYESTEACH, serve, ws_url

REWARD = json.dumps({"type": "reward"})


class FakeClock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


# ---- the limits, against a fake clock --------------------------------------------------------
def test_presses_closer_than_the_merge_gap_count_once():
    clock = FakeClock()
    lim = ConnectionLimits(clock)
    assert lim.admit("reward").ok
    clock.t += MERGE_PRESS_S / 2
    v = lim.admit("reward")
    assert not v.ok and "merged" in v.reply
    clock.t += MERGE_PRESS_S / 4  # still within the gap of the last one carried out
    assert not lim.admit("reward").ok
    clock.t += MERGE_PRESS_S
    assert lim.admit("reward").ok
    assert lim.merged == 2


def test_a_steady_stream_of_presses_gets_the_sustained_rate():
    clock = FakeClock()
    lim = ConnectionLimits(clock)
    rate, burst = RATES["reward"]
    accepted = 0
    for _ in range(int(60 / 0.11)):  # a press every 0.11 s for a minute (never merged)
        accepted += lim.admit("reward").ok
        clock.t += 0.11
    assert accepted == pytest.approx(burst + rate * 60, abs=2)


def test_new_sessions_per_minute_are_capped_and_the_cap_slides():
    clock = FakeClock()
    lim = ConnectionLimits(clock)
    ok = []
    for _ in range(3 * SESSIONS_PER_MINUTE):
        ok.append(lim.admit("new_room").ok)
        clock.t += 0.6  # slower than the new_room bucket refills
    assert sum(ok[:SESSIONS_PER_MINUTE]) == SESSIONS_PER_MINUTE
    assert not ok[SESSIONS_PER_MINUTE]
    # in any 60 s window at most SESSIONS_PER_MINUTE carried out
    times = [i * 0.6 for i, good in enumerate(ok) if good]
    assert max(sum(1 for u in times if t <= u < t + 60) for t in times) == SESSIONS_PER_MINUTE


def test_errors_for_refusals_are_rate_limited_and_a_flood_is_closed():
    clock = FakeClock()
    lim = ConnectionLimits(clock)
    verdicts = []
    for _ in range(FLOOD_CLOSE_AFTER + 200):  # 0.06 s of messages
        verdicts.append(lim.admit("pause"))
        clock.t += 0.0001
    replies = [v for v in verdicts if not v.ok and v.reply is not None]
    assert 1 <= len(replies) <= 2  # one a second at most, over 0.06 s
    assert any(v.close for v in verdicts)
    assert sum(v.ok for v in verdicts) == RATES["pause"][1]


def test_token_bucket_refuses_bad_parameters():
    with pytest.raises(ValueError, match="rate"):
        TokenBucket(0.0, 5)
    with pytest.raises(ValueError, match="burst"):
        TokenBucket(1.0, float("nan"))


# ---- the Host header and the Origin ----------------------------------------------------------
@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(tmp_path / "s.db", hosts=["teach.example"]),
                    base_url="http://localhost:8000") as c:
        yield c


@pytest.mark.parametrize("host", ["localhost:8000", "127.0.0.1:8000", "[::1]:8000",
                                  "LOCALHOST", "teach.example:1234"])
def test_this_servers_names_are_served(client, host):
    assert client.get("/api/sessions", headers={"host": host}).status_code == 200


@pytest.mark.parametrize("host", ["evil.example", "evil.example:8000", "localhost.evil.example",
                                  "127.0.0.1.nip.io:8000", ""])
def test_a_foreign_host_gets_400_on_http(client, host):
    for path in ("/", "/api/sessions", "/api/status", "/static/app.js"):
        r = client.get(path, headers={"host": host})
        assert r.status_code == 400, (path, host)
        assert "does not serve the host" in r.text


def test_a_foreign_host_or_origin_cannot_open_the_websocket(client):
    with pytest.raises(WebSocketDisconnect) as exc:
        with client.websocket_connect("/ws", headers={"host": "evil.example:8000"}) as ws:
            ws.receive_json()
    assert exc.value.code == 1008
    with pytest.raises(WebSocketDisconnect):
        with client.websocket_connect("/ws", headers={"host": "localhost:8000",
                                                      "origin": "http://evil.example:8000"}) \
                as ws:
            ws.receive_json()
    with client.websocket_connect("/ws", headers={"host": "localhost:8000",
                                                  "origin": "http://localhost:8000"}) as ws:
        assert ws.receive_json()["type"] == "hello"


def test_the_real_server_checks_the_host(tmp_path):
    with serve(tmp_path / "s.db", "--allow-host", "robot.lan") as (base, _):
        port = base.rsplit(":", 1)[1]
        assert httpx.get(base + "/", headers={"host": f"evil.example:{port}"}).status_code == 400
        assert httpx.get(base + "/", headers={"host": f"robot.lan:{port}"}).status_code == 200
        assert httpx.get(base + "/", headers={"host": f"localhost:{port}"}).status_code == 200

        assert _ws_handshake(int(port), f"evil.example:{port}").startswith("HTTP/1.1 403")
        assert _ws_handshake(int(port), f"localhost:{port}").startswith("HTTP/1.1 101")

        async def two_hosts() -> int:  # the client's own Host plus a second one: ambiguous
            with pytest.raises(InvalidStatus) as exc:
                async with connect(ws_url(base),
                                   additional_headers={"Host": f"evil.example:{port}"}):
                    pass
            return exc.value.response.status_code

        assert run_async(two_hosts()) == 403


def _ws_handshake(port: int, host: str) -> str:
    """The status line the server answers a WebSocket handshake with ``Host: host``."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall((f"GET /ws HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\n"
                   "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                   "Sec-WebSocket-Version: 13\r\n\r\n").encode())
        return s.recv(4096).decode("latin-1").split("\r\n", 1)[0]


# ---- sessions per tab ------------------------------------------------------------------------
def test_a_tab_alternating_reward_and_new_room_stores_a_bounded_number(tmp_path):
    db = tmp_path / "s.db"
    with TestClient(create_app(db, model="woodward2009", hosts=["testserver"])) as c, \
            c.websocket_connect("/ws?seed=1") as ws:
        assert ws.receive_json()["type"] == "hello"
        for _ in range(100):  # a press never merged, then a new room: 18 a second
            ws.send_text(REWARD)
            ws.send_text(json.dumps({"type": "new_room"}))
            time.sleep(0.11)
        time.sleep(1.0)
        ws.send_text(json.dumps({"type": "pause", "paused": True}))
        while True:  # every request read and carried out (or refused) by now
            msg = ws.receive_json()
            if msg["type"] == "frame" and msg["paused"]:
                break
    with Store(db) as st:
        n = len(st.list())
    assert 1 <= n <= SESSIONS_PER_MINUTE + 1


# ---- one tab floods, another keeps its frames ------------------------------------------------
FLOOD_S = 5.0
FLOOD_TAIL_S = 1.0   # the flooder counts the answers this long after it stops sending
#: frames keep flowing (under half of the 25 nominal would be a stall); the rate the other tab
#: gets under load is measured in bench/test_server_load.py
MIN_FPS = 10.0


FLOODER = """
import asyncio, json, sys, time
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

async def main(url, seconds):
    out = {"sent": 0, "signals": 0, "closed": False}
    async with connect(url, max_size=2**22) as ws:
        while json.loads(await ws.recv())["type"] != "hello":
            pass
        print("ready", flush=True)
        stop = time.monotonic() + seconds

        async def drain():
            while True:
                out["signals"] += json.loads(await ws.recv())["type"] == "signal"

        reader = asyncio.create_task(drain())
        try:
            while time.monotonic() < stop:
                await ws.send('{"type": "reward"}')
                out["sent"] += 1
                if out["sent"] % 50 == 0:
                    await asyncio.sleep(0)
            await asyncio.sleep(float(sys.argv[3]))  # the last answers
        except ConnectionClosed:
            out["closed"] = True
        reader.cancel()
    print(json.dumps(out), flush=True)

asyncio.run(main(sys.argv[1], float(sys.argv[2])))
"""


async def _watch(base: str, seconds: float) -> dict:
    """Count another tab's frames and time the REST API for ``seconds``."""
    out: dict = {"frames": 0, "api_s": []}
    async with connect(ws_url(base, "seed=7"), max_size=2**22) as watcher:
        await receive_until(watcher, "hello", 30)
        stop = time.monotonic() + seconds

        async def api() -> None:
            async with httpx.AsyncClient() as http:
                while time.monotonic() < stop:
                    t0 = time.monotonic()
                    r = await http.get(base + "/api/status", timeout=30)
                    assert r.status_code == 200
                    out["api_s"].append(time.monotonic() - t0)
                    await asyncio.sleep(0.25)

        rest = asyncio.create_task(api())
        start = time.monotonic()
        while (now := time.monotonic()) < stop:
            try:
                msg = json.loads(await asyncio.wait_for(watcher.recv(), stop - now))
            except TimeoutError:
                break
            out["frames"] += msg["type"] == "frame"
        out["fps"] = out["frames"] / (time.monotonic() - start)
        await rest
    return out


def test_a_flooding_tab_does_not_stall_another(tmp_path):
    """The default model (progress, the heaviest press). The flood (another process, as a
    hostile page would be) sends rewards as fast as its socket allows; it is cut to the rate
    limit (and then disconnected), and another tab keeps its frames (>= 10 frames/s, 25
    nominal) while the REST API answers."""
    with serve(tmp_path / "s.db") as (base, _):
        flood = subprocess.Popen([sys.executable, "-c", FLOODER, ws_url(base, "seed=8"),
                                  str(FLOOD_S), str(FLOOD_TAIL_S)], stdout=subprocess.PIPE,
                                 text=True)
        try:
            assert flood.stdout.readline().strip() == "ready"
            watched = run_async(_watch(base, FLOOD_S), 120)
            flooded = json.loads(flood.stdout.readline())
        finally:
            flood.kill()
            flood.wait(10)
    print(f"flood: {flooded['sent']} sent, {flooded['signals']} carried out, closed "
          f"{flooded['closed']}; the other tab {watched['fps']:.1f} frames/s; /api/status "
          f"max {max(watched['api_s']):.3f} s")
    rate, burst = RATES["reward"]
    # the bucket refills for as long as signals are counted: a loaded server carries out
    # the flood's backlog until the flooder stops counting, FLOOD_TAIL_S after it stopped
    assert flooded["signals"] <= burst + rate * (FLOOD_S + FLOOD_TAIL_S) + 1
    assert watched["fps"] >= MIN_FPS
    assert max(watched["api_s"]) < 5.0


# ---- replays are bounded ---------------------------------------------------------------------
def _huge_session(db, n_signals: int) -> int:
    import numpy as np

    from bayesteach.teaching import TeachingLoop
    from bayesteach.world.physics import WorldParams, initial

    wp = WorldParams()
    rng = np.random.default_rng(5)
    loop = TeachingLoop(initial(wp, rng), wp, rng, model="progress")
    snap = loop.snapshot()
    header = Header(balls=loop.header.balls, room=loop.header.room,
                    meta={**loop.header.meta, "model": "progress"})
    with Store(db) as st:
        sid = st.create(header, source="web")
        events = [StateEvent(0.0, snap)]
        for i in range(n_signals):
            t = 0.2 * (i + 1)
            events += [StateEvent(t, snap), SignalEvent(t + 0.1, "reward", snap)]
        st.append_many(sid, events)
    return sid


def test_a_replay_of_40000_signals_is_capped(tmp_path):
    db = tmp_path / "s.db"
    sid = _huge_session(db, 40_000)
    with TestClient(create_app(db, hosts=["testserver"])) as c:
        t0 = time.process_time()
        r = c.get(f"/api/sessions/{sid}/replay")
        cpu = time.process_time() - t0
    assert r.status_code == 200, r.text
    body = r.json()
    print(f"replay of a 40,000-signal session: {cpu:.1f} s of CPU, "
          f"{len(body['reports'])} signals replayed")
    assert body["truncated"] is True and body["total_signals"] == 40_000
    assert len(body["reports"]) == MAX_REPLAY_SIGNALS == len(body["signals"])
    assert body["ended"] is False


def test_a_small_replay_is_whole(tmp_path):
    db = tmp_path / "s.db"
    sid = _huge_session(db, 5)
    with TestClient(create_app(db, hosts=["testserver"])) as c:
        body = c.get(f"/api/sessions/{sid}/replay").json()
    assert body["truncated"] is False and body["total_signals"] == 5
    assert len(body["reports"]) == 5


# ---- serve fails before its URL --------------------------------------------------------------
def _serve(*args: str, db) -> subprocess.CompletedProcess:
    return subprocess.run([BAYESTEACH, "serve", "--db", str(db), *args], capture_output=True,
                          text=True, timeout=60)


def test_serve_on_a_busy_port_fails_before_printing_its_url(tmp_path):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        r = _serve("--port", str(port), db=tmp_path / "s.db")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and str(port) in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("host", ["no-such-host.invalid", "999.1.1.1", "192.0.2.1"])
def test_serve_on_a_bad_host_fails_before_printing_its_url(tmp_path, host):
    r = _serve("--host", host, "--port", "0", db=tmp_path / "s.db")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and host in r.stderr and "Traceback" not in r.stderr


def test_serve_port_0_prints_the_real_port(tmp_path):
    with serve(tmp_path / "s.db") as (base, _):
        port = int(base.rsplit(":", 1)[1])
        assert port > 0
        assert httpx.get(base + "/api/status").status_code == 200

