"""Success rate of simulated teaching over seeded random tasks (2 worker processes).

    .venv/bin/python bench/teaching_study/rate.py TEACHER N [key=value ...] [--json OUT]

Tasks: seed s draws ``Mov ~ U{0..3}``, ``WRT ~ U{1..3} \\ {Mov}``, separation ~ U(150, 900)
mm from ``default_rng(1000 + s)``; the teacher's rng is ``default_rng([s, 1])``; the room and
robot come from ``simulate(..., seed=s)``.

``key=value`` overrides: teacher parameters by their name (``progress_mm=30``,
``epsilon=0.1`` for noisy, shaping ones go into ``NoisyParams.shaping``), loop parameters
with a ``loop.`` prefix (``loop.goal_timeout_s=20``).

Per session it prints the truth, the learned task, signals, teaching time and a failure
class; at the end the success rate of (Mov, WRT), median signals, median teaching time,
give-up rate and the failure classes:

- ``mov0-lock``: truth Mov >= 1, learned Mov = 0 (the robot itself is "the ball to move");
- ``wrong-mov``: learned Mov >= 1 but not the true one;
- ``wrong-wrt``: Mov right, WRT wrong;
- ``mov-not0``: truth Mov = 0, learned Mov >= 1.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing as mp
import sys

import numpy as np

import bayesteach.teaching.teachers as T
from bayesteach.teaching import TEACHERS, LoopParams, Task, simulate


def task_for(seed: int) -> Task:
    rng = np.random.default_rng(1000 + seed)
    mov = int(rng.integers(0, 4))
    wrt = int(rng.choice([w for w in (1, 2, 3) if w != mov]))
    return Task(mov, wrt, float(rng.uniform(150, 900)))


def _coerce(v: str):
    if v in ("True", "False"):
        return v == "True"
    try:
        return int(v)
    except ValueError:
        return float(v)


def build(name: str, task: Task, seed: int, over: dict):
    tcls = TEACHERS[name]
    ptype = tcls.params_type
    tkw = {k: v for k, v in over.items() if not k.startswith("loop.")}
    if ptype is T.NoisyParams:
        snames = {f.name for f in dataclasses.fields(T.ShapingParams)}
        sh = T.ShapingParams(**{k: v for k, v in tkw.items() if k in snames})
        params = T.NoisyParams(shaping=sh, **{k: v for k, v in tkw.items() if k not in snames})
    else:
        params = ptype(**tkw)
    return tcls(task, np.random.default_rng([seed, 1]), params=params)


def classify(task: Task, lt) -> str:
    if (lt.mov, lt.wrt) == (task.mov, task.wrt):
        return "ok"
    if task.mov >= 1 and lt.mov == 0:
        return "mov0-lock"
    if task.mov == 0:
        return "mov-not0"
    if lt.mov != task.mov:
        return "wrong-mov"
    return "wrong-wrt"


def one(args):
    name, seed, over = args
    task = task_for(seed)
    teacher = build(name, task, seed, over)
    lkw = {k[5:]: v for k, v in over.items() if k.startswith("loop.")}
    r = simulate(task, teacher, seed, params=LoopParams(**lkw))
    lt = r.learned
    reasons = [why for _, why in teacher.log]
    return dict(seed=seed, truth=(task.mov, task.wrt, round(task.distance_mm)),
                learned=(lt.mov, lt.wrt,
                         None if lt.distance_mm is None else round(lt.distance_mm)),
                prob=round(lt.probability, 3), signals=r.n_signals,
                time=round(r.teaching_time_s, 1), gave_up=r.gave_up,
                cls=classify(task, lt), reasons=reasons,
                last_press=round(teacher.presses[-1], 1) if teacher.presses else None,
                exec_status=r.execution.status,
                exec_error=None if r.execution.error_mm is None else
                round(r.execution.error_mm))


def summarize(rows):
    n = len(rows)
    ok = sum(r["cls"] == "ok" for r in rows)
    classes: dict[str, int] = {}
    for r in rows:
        classes[r["cls"]] = classes.get(r["cls"], 0) + 1
    good_exec = [r for r in rows if r["cls"] == "ok" and r["exec_error"] is not None]
    return dict(n=n, success=ok / n,
                median_signals=float(np.median([r["signals"] for r in rows])),
                median_time_s=float(np.median([r["time"] for r in rows])),
                give_up=sum(r["gave_up"] for r in rows) / n,
                classes=classes,
                median_exec_error_ok=(float(np.median([r["exec_error"] for r in good_exec]))
                                      if good_exec else None))


def run(name: str, n: int, over: dict, quiet: bool = False, workers: int = 2):
    with mp.Pool(workers) as pool:
        rows = []
        for row in pool.imap(one, [(name, s, over) for s in range(n)]):
            rows.append(row)
            if not quiet:
                print(row["seed"], row["truth"], "->", row["learned"], row["prob"],
                      row["signals"], row["time"], "gave_up" if row["gave_up"] else "",
                      row["cls"], flush=True)
    return rows, summarize(rows)


def main(argv):
    out = None
    if "--json" in argv:
        i = argv.index("--json")
        out = argv[i + 1]
        argv = argv[:i] + argv[i + 2:]
    quiet = "-q" in argv
    argv = [a for a in argv if a != "-q"]
    name, n = argv[0], int(argv[1])
    over = {k: _coerce(v) for k, v in (a.split("=", 1) for a in argv[2:])}
    rows, summ = run(name, n, over, quiet)
    print(json.dumps(dict(teacher=name, overrides=over, **summ)), flush=True)
    if out:
        with open(out, "w") as fh:
            json.dump(dict(teacher=name, overrides=over, summary=summ, rows=rows), fh)


if __name__ == "__main__":
    main(sys.argv[1:])
