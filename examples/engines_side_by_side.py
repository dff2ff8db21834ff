"""Simulate one teaching session, then read it with every engine and compare.

    python examples/engines_side_by_side.py [SEED]

Shows the library API: a simulated teacher and the robot (``teaching.simulate``), the
session it records, and the three engines on the same signals.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from bayesteach.inference import ENGINES, InconsistentEvidence
from bayesteach.models import Woodward2009
from bayesteach.teaching import TEACHERS, Task, simulate


def main(seed: int = 4) -> None:
    task = Task(mov=1, wrt=2, distance_mm=305.0)
    teacher = TEACHERS["shaping"](task, np.random.default_rng(seed))
    result = simulate(task, teacher, seed=seed)
    session = result.session
    print(f"simulated {result.teaching_time_s:.0f} s of teaching in {result.wall_time_s:.2f} s:"
          f" {result.n_signals} rewards")
    model = Woodward2009.for_balls(session.header.n_balls)
    options = {"particles": {"n_particles": 5000, "seed": seed}}
    for name in ("enumerate", "collapsed", "particles"):
        if name == "enumerate" and result.n_signals > 12:
            print("enumerate: skipped (more than 12 signals: 9 * 3**n entries)")
            continue
        engine = ENGINES[name](model, session.start, **options.get(name, {}))
        t0 = time.perf_counter()
        for signal in session.signals("reward"):
            try:
                engine.update(signal.snapshot)
            except InconsistentEvidence:
                pass
        dt = time.perf_counter() - t0
        post = engine.posterior()
        mov = {k: round(v, 3) for k, v in post.marginal("mov").items()}
        print(f"{name:>9}: {dt * 1e3:8.1f} ms  P(Mov) = {mov}  "
              f"learned {model.learned_task(post, engine.context)}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 4)
