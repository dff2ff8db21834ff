"""Trace one seeded session: presses (with posterior) and the robot's plans.

    .venv/bin/python bench/teaching_study/trace.py TEACHER SEED [N_PLANS] [key=value ...]
"""

from __future__ import annotations

import sys

import numpy as np

import bayesteach.teaching.loop as L
from bayesteach.geometry import distances
from bayesteach.teaching import LoopParams, simulate

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from rate import _coerce, build, task_for  # noqa: E402

name, seed = sys.argv[1], int(sys.argv[2])
n_plans = int(sys.argv[3]) if len(sys.argv) > 3 else 60
over = {k: _coerce(v) for k, v in (a.split("=", 1) for a in sys.argv[4:])}
task = task_for(seed)
print(task)
teacher = build(name, task, seed, over)
orig = L.TeachingLoop._replan
plans = []


def rp(self):
    orig(self)
    s = self.snapshot()
    plans.append((round(self.t, 1), self.plan.prediction.type_name,
                  tuple(int(v) for v in self.model.static_values[self.plan.static]),
                  self.plan.key, [str(g) for g in self.plan.goals], self.world.held,
                  np.round(distances(s)).astype(int).tolist()))


L.TeachingLoop._replan = rp


def on_signal(loop, rep):
    s = loop.snapshot()
    mv = rep.marginals["mov"] if rep.accepted else {}
    wv = rep.marginals["wrt"] if rep.accepted else {}
    print(f"PRESS t={rep.t:6.1f} held={s.held} {teacher.log[-1][1]:28s} "
          f"D={np.round(distances(s)).astype(int)} "
          f"mov={max(mv, key=mv.get) if mv else '-'}:{max(mv.values()) if mv else 0:.2f} "
          f"wrt={max(wv, key=wv.get) if wv else '-'}:{max(wv.values()) if wv else 0:.2f} "
          f"type={ {k: round(v, 2) for k, v in rep.type.items()} if mv else ''}")


lkw = {k[5:]: v for k, v in over.items() if k.startswith("loop.")}
r = simulate(task, teacher, seed, on_signal=on_signal, params=LoopParams(**lkw))
print("learned", r.learned, "signals", r.n_signals, "time", r.teaching_time_s)
for p in plans[:n_plans]:
    print(p)
