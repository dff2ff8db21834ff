"""What each press does to the posterior, by the teacher's reason (2 worker processes).

    .venv/bin/python bench/teaching_study/presses.py TEACHER N [key=value ...]

For every press of N seeded sessions (tasks as in rate.py) it records the teacher's reason,
H, the change of the shaped distance since the previous press, |Θ(rel)| of the true task,
and P(Mov = true Mov) before and after. Prints, per reason: count, the fraction where
P(Mov true) went up, the mean change of log-odds, and the mean |Θ(rel)| / |ΔD(rel)|; then
how often P(Mov = 0) exceeded 0.9 while the truth was Mov >= 1 ("Mov = 0 lock-in") and at
which press index, and which reason/type the first locking press had.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import sys
from collections import defaultdict

import numpy as np

from bayesteach.geometry import bearings, distances
from bayesteach.teaching import LoopParams, simulate

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from rate import _coerce, build, task_for  # noqa: E402


def one(args):
    name, seed, over = args
    task = task_for(seed)
    teacher = build(name, task, seed, over)
    lkw = {k[5:]: v for k, v in over.items() if k.startswith("loop.")}
    rows = []
    state = {"prev_p": 1 / 3 if task.mov else 1 / 3, "prev_d": None}
    first_h = [None]

    def on_signal(loop, rep):
        s = loop.snapshot()
        d = np.concatenate([[0.0], distances(s)])
        th = np.concatenate([[0.0], bearings(s)])
        rel = task.wrt if s.held == task.mov else task.mov
        reason = teacher.log[-1][1]
        if not rep.accepted:
            rows.append(dict(reason=reason, accepted=False))
            return
        pm = rep.marginals["mov"]
        p_true = pm[task.mov] if task.mov in pm else pm[str(task.mov)]
        p0 = pm[0] if 0 in pm else pm["0"]
        prev_d = state["prev_d"]
        dd = None if prev_d is None else float(d[rel] - prev_d[rel])
        rows.append(dict(reason=reason, accepted=True, held=int(s.held),
                         theta_rel=abs(math.degrees(th[rel])) if rel >= 1 else None,
                         dd_rel=dd, p_before=state["prev_p"], p_after=float(p_true),
                         p0=float(p0), type=max(rep.type, key=rep.type.get)))
        if first_h[0] is None and s.held == task.mov and task.mov:
            first_h[0] = len(rows)
        state["prev_p"] = float(p_true)
        state["prev_d"] = d

    simulate(task, teacher, seed, params=LoopParams(**lkw), on_signal=on_signal)
    return dict(seed=seed, mov=task.mov, rows=rows)


def logit(p):
    p = min(max(p, 1e-9), 1 - 1e-9)
    return math.log(p / (1 - p))


def main(argv):
    name, n = argv[0], int(argv[1])
    over = {k: _coerce(v) for k, v in (a.split("=", 1) for a in argv[2:])}
    with mp.Pool(2) as pool:
        sessions = pool.map(one, [(name, s, over) for s in range(n)])
    by = defaultdict(list)
    lock_first = defaultdict(int)
    n_lock = 0
    n_mov = 0
    for ses in sessions:
        locked = False
        for k, r in enumerate(ses["rows"]):
            if not r["accepted"]:
                by[r["reason"] + " (rejected)"].append(None)
                continue
            by[r["reason"]].append(r)
            if ses["mov"] >= 1 and not locked and r["p0"] > 0.9:
                locked = True
                lock_first[(r["reason"], r["type"], f"press {k + 1}")] += 1
        if ses["mov"] >= 1:
            n_mov += 1
            n_lock += locked
    print(f"{'reason':30s} {'n':>4s} {'up%':>5s} {'dlogit':>7s} {'|th|':>6s} {'dD':>7s}"
          "  top type")
    for reason, rs in sorted(by.items()):
        rs = [r for r in rs if r is not None]
        if not rs:
            print(f"{reason:30s} {len(by[reason]):4d}")
            continue
        up = np.mean([r["p_after"] > r["p_before"] for r in rs])
        dl = np.mean([logit(r["p_after"]) - logit(r["p_before"]) for r in rs])
        th = [r["theta_rel"] for r in rs if r["theta_rel"] is not None]
        dd = [r["dd_rel"] for r in rs if r["dd_rel"] is not None]
        types = defaultdict(int)
        for r in rs:
            types[r["type"]] += 1
        print(f"{reason:30s} {len(rs):4d} {100 * up:5.0f} {dl:7.2f} "
              f"{np.median(th) if th else float('nan'):6.1f} "
              f"{np.median(dd) if dd else float('nan'):7.1f}  {dict(types)}")
    print(f"Mov = 0 lock-in (P(Mov=0) > 0.9 at some press, truth Mov >= 1): "
          f"{n_lock}/{n_mov}")
    for k, v in sorted(lock_first.items(), key=lambda kv: -kv[1])[:10]:
        print("  first locking press:", k, v)


if __name__ == "__main__":
    main(sys.argv[1:])
