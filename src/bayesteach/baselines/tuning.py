"""The tuning run that chose the baselines' parameters (recorded in ``EVALUATION.md``).

For every baseline, a small grid over its key parameters (:data:`GRIDS`, 2-4 values each;
the other parameters at their defaults, :data:`FIXED`), ``episodes`` seeded episodes per
setting with the shaping teacher, from a *tuning seed* (:data:`TUNING_SEED`) that is not
the evaluation's, so the tasks and layouts differ from the evaluated ones. The chosen
setting has the most successes; ties go to the smaller median signals to learn, then the
shorter median teaching time. The chosen values are the dataclasses' defaults.

    python -m bayesteach.baselines.tuning --episodes 20 --workers 2 --json out/tuning.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import shlex
import sys
from pathlib import Path
from typing import Any

__all__ = ["FIXED", "GRIDS", "TUNING_SEED", "choose", "main", "tune"]

#: not an evaluation seed (``bayesteach evaluate`` defaults to 2026)
TUNING_SEED = 99

GRIDS: dict[str, dict[str, list[Any]]] = {
    "counting": {"epsilon": [0.1, 0.3, 0.6], "pseudo_count": [0.1, 1.0],
                 "held_weight": [1.0, 2.0]},
    "append": {"exploit": [0.0, 0.3, 0.6, 0.9]},
    "qlearning": {"state": ["held", "held+faced", "held+faced+bins"],
                  "epsilon": [0.1, 0.3], "gamma": [0.25, 0.75]},
    "tamer": {"state": ["held", "held+faced", "held+faced+bins"],
              "epsilon": [0.1, 0.3], "silence_weight": [0.0, 0.2]},
}

#: parameters held fixed during tuning (their defaults), for the record
FIXED: dict[str, dict[str, Any]] = {
    "counting": {"face_tolerance_deg": 20.0, "min_change_mm": 30.0, "bin_mm": 50.0},
    "append": {},
    "qlearning": {"alpha": 0.3, "face_tolerance_deg": 20.0},
    "tamer": {"alpha": 0.5, "delay_min_s": 0.2, "delay_max_s": 0.8,
              "face_tolerance_deg": 20.0},
}


def _settings(algo: str) -> list[dict[str, Any]]:
    grid = GRIDS[algo]
    keys = list(grid)
    return [dict(zip(keys, values, strict=True))
            for values in itertools.product(*(grid[k] for k in keys))]


def _key(row: dict[str, Any]) -> tuple[float, float, float]:
    stl = row["median_signals_to_learn"]
    return (-row["successes"], math.inf if stl is None else stl,
            row["median_teaching_time_s"])


def choose(results: list[dict[str, Any]]) -> dict[str, Any]:
    """The best setting's row (module docstring)."""
    return min(results, key=_key)


def tune(algorithms: list[str], *, episodes: int = 20, seed: int = TUNING_SEED,
         teacher: str = "shaping", workers: int = 1,
         progress: bool = False) -> dict[str, Any]:
    """Run every grid; ``{"episodes", "seed", "teacher", "algorithms": {name: ...}}``."""
    from ..evaluation import EvalConfig, Job, run_grid, summarise
    from . import ALGORITHMS

    jobs: list[Job] = []
    meta: list[tuple[str, dict[str, Any]]] = []
    for algo in algorithms:
        cfg = EvalConfig(algorithms=(algo,), teachers=(teacher,), episodes=episodes, seed=seed)
        ptype = ALGORITHMS[algo].params_type
        for setting in _settings(algo):
            params = ptype(**setting)
            meta.append((algo, setting))
            jobs += [Job(algo, teacher, e, cfg, params) for e in range(episodes)]
    records = run_grid(jobs, workers=workers, progress=progress)
    out: dict[str, Any] = {"episodes": episodes, "seed": seed, "teacher": teacher,
                           "algorithms": {}}
    for k, (algo, setting) in enumerate(meta):
        recs = records[k * episodes:(k + 1) * episodes]
        row = summarise(recs)[0]
        res = out["algorithms"].setdefault(
            algo, {"grid": GRIDS[algo], "fixed": FIXED[algo], "results": []})
        res["results"].append({
            "params": setting, "episodes": episodes,
            "successes": sum(r["success"] for r in recs),
            "median_signals_to_learn": row["median_signals_to_learn"],
            "median_teaching_time_s": row["median_teaching_time_s"],
            "correct": sum(r["correct"] for r in recs),
        })
    for res in out["algorithms"].values():
        res["chosen"] = choose(res["results"])["params"]
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bayesteach.baselines.tuning",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--algorithms", default=",".join(GRIDS))
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=TUNING_SEED)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--json", dest="json_path", metavar="FILE")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    algos = [a.strip() for a in args.algorithms.split(",") if a.strip()]
    bad = [a for a in algos if a not in GRIDS]
    if bad:
        p.error(f"unknown algorithm(s) {', '.join(bad)}; valid: {', '.join(GRIDS)}")
    out = tune(algos, episodes=args.episodes, seed=args.seed, workers=args.workers,
               progress=not args.quiet)
    out["command"] = shlex.join(["python", "-m", "bayesteach.baselines.tuning",
                                 *(sys.argv[1:] if argv is None else argv)])
    for algo, res in out["algorithms"].items():
        print(f"{algo}: chosen {res['chosen']}")
        for row in res["results"]:
            print(f"  {row['params']}: {row['successes']}/{row['episodes']} "
                  f"stl={row['median_signals_to_learn']} t={row['median_teaching_time_s']:.0f}")
    if args.json_path:
        Path(args.json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json_path).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
