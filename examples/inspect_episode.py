"""Look at one episode of the evaluation press by press, from Python.

The library side of ``bayesteach evaluate --episode N --sessions DIR``: episode 88 of the
shaping teacher (the robot itself to 362 mm from ball 2), which the Bayesian learner gets
wrong in ``EVALUATION.md``'s grid, run as the full evaluation runs it; then its teaching
session read back by the engine, to show how each press was read and where the answer went.
Run it from anywhere: it writes its session file to a temporary directory.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from bayesteach.evaluation import EvalConfig, episode_lines, reproduce_episode
from bayesteach.replay import infer_session
from bayesteach.session import read_session

cfg = EvalConfig(algorithms=("bayes",), teachers=("shaping",), max_teaching_s=600.0)
with tempfile.TemporaryDirectory() as tmp:
    (record,) = reproduce_episode(cfg, 88, Path(tmp))
    print(episode_lines([record])[0])
    report = infer_session(read_session(record["session_file"]))

for sig in report.signals:
    kind, p = max(sig.type.items(), key=lambda kv: kv[1])
    best = {v: max(sig.marginals[v].items(), key=lambda kv: kv[1]) for v in ("mov", "wrt")}
    print(f"press {sig.signal:2d} at {sig.t:5.1f} s: read as {kind} ({100 * p:.0f} %); then "
          f"P(Mov = {best['mov'][0]}) = {best['mov'][1]:.2f}, "
          f"P(WRT = {best['wrt'][0]}) = {best['wrt'][1]:.2f}")
lt = report.learned
print(f"answer: Mov {lt.mov}, WRT {lt.wrt}, {lt.distance_mm:.0f} mm "
      f"({100 * lt.probability:.0f} % sure); the truth is {record['task']}")
