"""Write ``examples/paper_session.jsonl``: a teaching session shaped like the paper's Fig. 3.

Nine rewards: the first four while the robot turns to, approaches and captures ball 1, the
next three while it carries ball 1 toward ball 2, the last two at one foot (305 mm) from
ball 2. Positions are in millimetres in a 3000 x 3000 mm room; the robot starts at
(1300, 1400) as in the paper. Run it, then ``bayesteach infer examples/paper_session.jsonl``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from bayesteach.session import Header, Session, SignalEvent, StateEvent, write_session
from bayesteach.snapshot import Snapshot

BALLS = np.array([[700.0, 2000.0], [2300.0, 1000.0], [1550.0, 2550.0]])
RING = 63.5 + 35.0  # a held ball sits this far ahead of the robot's centre


def snapshot(x: float, y: float, heading: float, held: int, ball1=None) -> Snapshot:
    balls = BALLS.copy()
    if held == 1:
        balls[0] = (x + RING * math.cos(heading), y + RING * math.sin(heading))
    elif ball1 is not None:
        balls[0] = ball1
    return Snapshot([x, y, heading], balls, held)


def build() -> Session:
    events = [StateEvent(0.0, snapshot(1300.0, 1400.0, 0.0, 0))]
    to1 = math.atan2(2000 - 1400, 700 - 1300)
    rewards = [
        (6.0, snapshot(1300.0, 1400.0, to1 + 0.05, 0)),            # faces ball 1
        (21.0, snapshot(1080.0, 1620.0, to1, 0)),                  # closer to ball 1
        (38.0, snapshot(860.0, 1840.0, to1, 0)),                   # closer still
        (55.0, snapshot(700 - RING * math.cos(to1), 2000 - RING * math.sin(to1), to1, 1)),
    ]
    # carry ball 1 toward ball 2, then hold it at 305 mm from ball 2
    target = BALLS[1]
    for t, frac in ((92.0, 0.35), (126.0, 0.6), (160.0, 0.8)):
        bx, by = (1 - frac) * np.array([700.0, 2000.0]) + frac * target
        h = math.atan2(target[1] - by, target[0] - bx)
        rewards.append((t, snapshot(bx - RING * math.cos(h), by - RING * math.sin(h), h, 1)))
    h = math.atan2(target[1] - 2000.0, target[0] - 700.0)
    ball = target - 305.0 * np.array([math.cos(h), math.sin(h)])
    for t, wobble in ((205.0, 3.0), (232.0, -2.0)):
        b = ball + wobble
        rewards.append((t, snapshot(b[0] - RING * math.cos(h), b[1] - RING * math.sin(h), h, 1)))
    prev_t = 0.0
    for t, snap in rewards:
        events.append(StateEvent((prev_t + t) / 2, snap))  # a trajectory point on the way
        events.append(SignalEvent(t, "reward", snap))
        prev_t = t
    events.append(StateEvent(250.0, rewards[-1][1]))
    header = Header(balls=(1, 2, 3), room=(3000.0, 3000.0),
                    meta={"task": {"mov": 1, "wrt": 2, "distance_mm": 305.0},
                          "source": "examples/paper_session.py (scripted, after Fig. 3)"})
    return Session(header, events)


if __name__ == "__main__":
    out = Path(__file__).with_suffix(".jsonl")
    write_session(build(), out)
    print(f"wrote {out}")
