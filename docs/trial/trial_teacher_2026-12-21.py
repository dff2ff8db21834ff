"""The scripted teacher of the 2026-12-21 trial (default model ``progress-rest``).

It plays a person at the teaching page: it watches the room (the page's websocket ``frame``
messages: the robot's pose, the balls, the held ball, the simulated clock ``t``) and the banner
(the page's ``#confident`` box), and presses Space on the page. It knows the task; the page and
the robot do not (in a teaching room nothing tells the page the task: only the "Watch a
simulated teacher" form takes one, for a simulated teacher).

Rules (times are simulated seconds, from the frames' ``t``):

- A press comes 0.3-0.8 s after the thing it rewards was seen, and at most once per 1.5 s;
  a press that cannot be made within 1.2 s of its event is dropped; two due at once are one.
- Roughly a quarter of deserved rewards are not given (seeded); the confirming press is
  always given.
- Moving a ball (Mov >= 1), while the robot holds nothing:
  facing ball Mov (heading error below 20 degrees; armed only after being above 50, and not
  again after the robot has put ball Mov down, until it captures it again); getting 300 mm
  closer to ball Mov (than the farthest since the last such reward, or since it put ball Mov
  down) while heading at it (error below 30 degrees).
- Capturing ball Mov.
- While holding ball Mov: the separation error |sep - D| 150 mm better than the worst since
  the last reward of progress or capture.
- The robot itself (Mov = 0), while it holds nothing: facing ball WRT when it has more than
  150 mm to close (same arming as above); the error |dist - D| 150 mm better than the worst
  since the last progress reward.
- The target: |sep - D| below 40 mm AND the robot at rest (over the last 0.6 s it moved
  less than 15 mm/s and turned less than 6 deg/s): a press when it comes to rest there, then
  every 3.5-5 s while it stays at rest there; it has left only when it has been away (or
  moving) for 0.5 s.
- The banner "I think you want: ..." naming the right pair and a separation within 50 mm
  of D: one confirming press (a screenshot is taken first). A wrong banner: no press.
- Done teaching: once the confirming press is made and the robot is (or, if it has gone
  off, is back) at rest at the target; or at t = 360 s.

Every frame summary (every 1 s), press, skip, signal message (how the page read the press)
and the execution are written as JSON lines to ``<out>.jsonl``; screenshots to
``<out>_banner.png`` and ``<out>_executed.png``.

Usage::

    python trial_teacher_2026-12-21.py --mov 1 --wrt 2 --distance 305 --seed 3 \
        --layout paper --out /tmp/trial_rest/task1
"""

from __future__ import annotations

import argparse
import json
import math
import random
import re
import time
from collections import deque
from pathlib import Path
from typing import Any

from playwright.sync_api import sync_playwright

REACT_S = (0.3, 0.8)
MIN_GAP_S = 1.5
STALE_S = 1.2
SKIP_P = 0.25
FACE_DEG, REARM_DEG, HEAD_AT_DEG = 20.0, 50.0, 30.0
APPROACH_MM, PROGRESS_MM, BAND_MM, BANNER_MM = 300.0, 150.0, 40.0, 50.0
REST_WINDOW_S, REST_MM_S, REST_DEG_S = 0.6, 15.0, 6.0
REPEAT_S = (3.5, 5.0)
AWAY_S = 0.5
LIMIT_S = 360.0
BANNER_RE = re.compile(r"I think you want: move (the robot itself|ball (\d)) to (\d+) mm "
                       r"from ball (\d)")


def bearing_error(robot: list[float], point: list[float]) -> float:
    """Degrees between the robot's heading and the direction to ``point``."""
    a = math.atan2(point[1] - robot[1], point[0] - robot[0]) - robot[2]
    return abs(math.degrees((a + math.pi) % (2 * math.pi) - math.pi))


class Teacher:
    """What the person sees and decides; ``on_frame`` for every frame, presses queued."""

    def __init__(self, mov: int, wrt: int, distance: float, rng: random.Random,
                 log: Any) -> None:
        self.mov, self.wrt, self.d, self.rng, self.log = mov, wrt, distance, rng, log
        self.t = 0.0
        self.state: dict[str, Any] | None = None
        self.hist: deque[tuple[float, float, float, float]] = deque()
        self.pending: list[tuple[float, float, str]] = []  # (due, event t, why)
        self.last_press = -math.inf
        self.presses: list[dict[str, Any]] = []
        self.face_armed: bool | None = None
        self.face_blocked = False
        self.approach_ref = 0.0
        self.progress_ref: float | None = None
        self.resting_at_target = False
        self.away_since: float | None = None
        self.next_repeat = math.inf
        self.prev_held = 0
        self.confirmed = False
        self.confirmed_t: float | None = None  # when the confirming press was made
        self.done_reason: str | None = None
        self.last_summary = -math.inf

    # ---- what the person sees ------------------------------------------------------------
    def sep(self, s: dict[str, Any]) -> float:
        p = s["robot"][:2] if self.mov == 0 else s["balls"][self.mov - 1]
        q = s["balls"][self.wrt - 1]
        return math.hypot(p[0] - q[0], p[1] - q[1])

    def at_rest(self) -> bool:
        if not self.hist or self.t - self.hist[0][0] < REST_WINDOW_S:
            return False
        t0, x0, y0, h0 = self.hist[0]
        _, x1, y1, h1 = self.hist[-1]
        dt = max(self.t - t0, 1e-6)
        dh = abs(math.degrees((h1 - h0 + math.pi) % (2 * math.pi) - math.pi))
        return math.hypot(x1 - x0, y1 - y0) / dt < REST_MM_S and dh / dt < REST_DEG_S

    def deserve(self, why: str, always: bool = False) -> None:
        """Something right was seen: maybe press, after a person's reaction time."""
        if not always and self.rng.random() < SKIP_P:
            self.log({"kind": "skip", "t": self.t, "why": why, "sep": self.sep(self.state)})
            return
        self.pending.append((self.t + self.rng.uniform(*REACT_S), self.t, why))

    def on_frame(self, s: dict[str, Any]) -> None:
        self.t, self.state = s["t"], s
        r = s["robot"]
        self.hist.append((self.t, r[0], r[1], r[2]))
        while len(self.hist) > 2 and self.t - self.hist[1][0] >= REST_WINDOW_S:
            self.hist.popleft()  # keep one state at least REST_WINDOW_S old
        held, err = s["held"], abs(self.sep(s) - self.d)
        if self.mov >= 1:
            self._ball_task(s, held, err)
        else:
            self._robot_task(s, held, err)
        self._target(err)
        self.prev_held = held
        if self.t - self.last_summary >= 1.0:
            self.last_summary = self.t
            self.log({"kind": "frame", "t": self.t, "sep": round(self.sep(s)), "held": held,
                      "robot": r, "rest": self.at_rest(),
                      "plan": (s.get("plan") or {}).get("label")})

    def _facing(self, point: list[float], why: str) -> None:
        e = bearing_error(self.state["robot"], point)
        if self.face_armed is None:
            self.face_armed = e > REARM_DEG
        if e > REARM_DEG:
            self.face_armed = True
        elif e < FACE_DEG and self.face_armed and not self.face_blocked:
            self.face_armed = False
            self.deserve(why)

    def _ball_task(self, s: dict[str, Any], held: int, err: float) -> None:
        ball = s["balls"][self.mov - 1]
        dist = math.hypot(ball[0] - s["robot"][0], ball[1] - s["robot"][1])
        if held == self.mov and self.prev_held != self.mov:
            self.face_blocked = False
            self.progress_ref = err
            self.deserve("capture")
            return
        if self.prev_held == self.mov and held != self.mov:
            # it faces, and is close to, the ball it has just put down: not rewarded
            self.face_blocked = True
            self.progress_ref = None
            self.approach_ref = dist
        if held == 0:
            self._facing(ball, "faces ball Mov")
            self.approach_ref = max(self.approach_ref, dist)
            if (self.approach_ref - dist >= APPROACH_MM
                    and bearing_error(s["robot"], ball) < HEAD_AT_DEG):
                self.approach_ref = dist
                self.deserve("closer to ball Mov")
        elif held == self.mov and err > BAND_MM:
            self._progress(err)

    def _robot_task(self, s: dict[str, Any], held: int, err: float) -> None:
        if held != 0:
            self.progress_ref = None
            return
        if self.sep(s) - self.d > PROGRESS_MM:
            self._facing(s["balls"][self.wrt - 1], "faces ball WRT")
        if err > BAND_MM:
            self._progress(err)

    def _progress(self, err: float) -> None:
        if self.progress_ref is None:
            self.progress_ref = err
        self.progress_ref = max(self.progress_ref, err)
        if self.progress_ref - err >= PROGRESS_MM:
            self.progress_ref = err
            self.deserve("progress")

    def _target(self, err: float) -> None:
        there = err < BAND_MM and self.at_rest()
        if not there:
            # it has left (or set off) only when that lasts AWAY_S: no flicker of "came to rest"
            self.away_since = self.t if self.away_since is None else self.away_since
            if self.t - self.away_since >= AWAY_S:
                self.resting_at_target = False
            return
        self.away_since = None
        if self.confirmed_t is not None and self.t > self.confirmed_t:
            self.done_reason = "confirmed, at the target"
            return
        if not self.resting_at_target:
            self.resting_at_target = True
            self.next_repeat = self.t + self.rng.uniform(*REPEAT_S)
            self.deserve("at the target, at rest")
        elif self.t >= self.next_repeat:
            self.next_repeat = self.t + self.rng.uniform(*REPEAT_S)
            self.deserve("still at the target")

    def banner(self, text: str) -> bool | None:
        """The banner's guess: True if it names the task, False if another, None if none."""
        m = BANNER_RE.search(text)
        if not m:
            return None
        mov = 0 if m.group(1) == "the robot itself" else int(m.group(2))
        return (mov == self.mov and int(m.group(4)) == self.wrt
                and abs(int(m.group(3)) - self.d) <= BANNER_MM)

    def confirm(self) -> None:
        self.deserve("confirm the banner", always=True)
        self.confirmed = True

    def pressed(self, why: str) -> None:
        if "confirm the banner" in why and self.confirmed_t is None:
            self.confirmed_t = self.t

    def due(self) -> str | None:
        """The press to make now, if any (the rate rule applied)."""
        if not self.pending:
            return None
        self.pending.sort()
        due, seen, why = self.pending[0]
        if self.t < due:
            return None
        if self.t - self.last_press < MIN_GAP_S:
            if self.t - seen > STALE_S and not why.startswith("confirm"):
                self.pending.pop(0)
                self.log({"kind": "dropped", "t": self.t, "why": why, "seen": seen})
            return None
        whys = [w for d, _, w in self.pending if d <= self.t]
        self.pending = [p for p in self.pending if p[0] > self.t]
        self.last_press = self.t
        return " + ".join(whys)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mov", type=int, required=True)
    ap.add_argument("--wrt", type=int, required=True)
    ap.add_argument("--distance", type=float, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--layout", default="random")
    ap.add_argument("--speed", type=float, default=2.0)
    ap.add_argument("--rng", type=int, default=1, help="the teacher's own seed (skips, delays)")
    ap.add_argument("--url", default="http://127.0.0.1:8793")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    logf = open(f"{out}.jsonl", "w")  # noqa: SIM115 (open for the whole run)

    def log(rec: dict[str, Any]) -> None:
        logf.write(json.dumps(rec) + "\n")
        logf.flush()

    teacher = Teacher(a.mov, a.wrt, a.distance, random.Random(a.rng), log)
    inbox: list[dict[str, Any]] = []

    def on_ws(ws: Any) -> None:
        def received(payload: Any) -> None:
            try:
                msg = json.loads(payload)
            except (TypeError, ValueError):
                return
            inbox.append(msg)
        ws.on("framereceived", received)

    query = f"seed={a.seed}&speed={a.speed:g}" + ("&layout=paper" if a.layout == "paper" else "")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1400, "height": 950})
        page.on("websocket", on_ws)
        page.goto(f"{a.url}/?{query}")
        page.wait_for_selector("#model-name:not(:empty)")
        page.click("h1")  # the keyboard's focus on the page, not on a control
        log({"kind": "page", "model": page.inner_text("#model-name"), "query": query})
        banner_seen: set[str] = set()
        execution: dict[str, Any] | None = None
        wall0, last_dom = time.monotonic(), 0.0
        while True:
            page.wait_for_timeout(15)
            msgs, inbox[:] = list(inbox), []
            for msg in msgs:
                kind = msg.get("type")
                if kind == "hello":
                    log({"kind": "hello", "model": msg["model"], "selector": msg["selector"],
                         "robot": msg["robot"], "balls": msg["balls"]})
                elif kind == "frame" and execution is None and teacher.done_reason != "sent":
                    teacher.on_frame(msg)
                elif kind == "signal":
                    log({"kind": "signal", "t": msg["report"]["t"], "reading": msg["reading"],
                         "learned": msg["learned"], "plan": msg["plan"],
                         "accepted": msg["report"].get("accepted"),
                         "sep": round(teacher.sep(msg))})
                elif kind == "learned":
                    log({"kind": "learned", "learned": msg["learned"],
                         "signals": msg.get("signals")})
                elif kind == "execution":
                    execution = msg
                    log({"kind": "execution", "status": msg["status"],
                         "separation_mm": msg["separation_mm"], "error_mm": msg["error_mm"],
                         "learned": msg["learned"], "last_t": msg["states"][-1]["t"]
                         if msg["states"] else None})
            if execution is not None:
                break
            if teacher.done_reason == "sent":
                continue
            why = teacher.due()
            if why is not None:
                page.keyboard.press("Space")
                rec = {"kind": "press", "n": len(teacher.presses) + 1, "t": teacher.t,
                       "why": why, "sep": round(teacher.sep(teacher.state)),
                       "held": teacher.state["held"]}
                teacher.presses.append(rec)
                teacher.pressed(why)
                log(rec)
            now = time.monotonic()
            if now - last_dom >= 0.25 and teacher.presses:
                last_dom = now
                if page.get_attribute("#confident", "data-confident") == "true":
                    text = page.inner_text("#confident-text")
                    right = teacher.banner(text)
                    if text not in banner_seen:
                        banner_seen.add(text)
                        log({"kind": "banner", "t": teacher.t, "text": text, "right": right,
                             "learned": page.inner_text("#learned")})
                        if right and not teacher.confirmed:
                            page.screenshot(path=f"{out}_banner.png")
                            teacher.confirm()
            if teacher.t >= LIMIT_S and teacher.done_reason is None:
                teacher.done_reason = "6 simulated minutes"
            if teacher.done_reason is not None and not teacher.pending:
                log({"kind": "done", "t": teacher.t, "why": teacher.done_reason,
                     "learned": page.inner_text("#learned"),
                     "banner": page.inner_text("#confident-text"),
                     "reading": page.inner_text("#reading")})
                page.screenshot(path=f"{out}_before_done.png")
                teacher.done_reason = "sent"
                page.click("#finish")
            if time.monotonic() - wall0 > 900:
                log({"kind": "abort", "t": teacher.t})
                break
        page.wait_for_selector('#execution-result[data-status="done"]', timeout=300_000)
        page.wait_for_timeout(500)
        page.screenshot(path=f"{out}_executed.png")
        log({"kind": "executed", "result": page.inner_text("#execution-result"),
             "learned": page.inner_text("#learned")})
        browser.close()
    logf.close()


if __name__ == "__main__":
    main()
