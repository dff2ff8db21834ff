"""The tuning run that chose the baselines' parameters (recorded in ``EVALUATION.md``).

For every baseline, a small grid over its key parameters (:data:`GRIDS`, 2-5 values each;
the other parameters at their defaults, :data:`FIXED`), with the shaping teacher, from a
*tuning seed* (:data:`TUNING_SEED`) that is not the evaluation's, so the tasks and layouts
differ from the evaluated ones. Two stages:

1. every setting on episodes ``0 .. episodes - 1`` of the tuning seed;
2. the ``finalists`` best settings of stage 1 again on the next ``confirm`` episodes
   (``episodes .. episodes + confirm - 1``), so that the choice does not rest on 20
   episodes' noise.

Settings are ranked by successes (the evaluation's definition: since issue 10 the learned
separation must be within 50 mm too; stage 2: over both stages); ties go to the smaller
median signals to learn, then the shorter median teaching time. The recorded run predates
issue 10 (its successes are (Mov, WRT) only). The chosen values are the
dataclasses' defaults; the run's ``--json`` is kept as :data:`TUNING_RECORD`
(``tuning_record.json`` beside this module), which ``bayesteach evaluate --report`` renders.

    python -m bayesteach.baselines.tuning --episodes 20 --confirm 40 --workers 2 \
        --json out/tuning.json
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

from ..evaluation import EvalConfig, Job, git_commit, run_grid, summarise
from . import ALGORITHMS, TUNING_RECORD

__all__ = ["FIXED", "GRIDS", "TUNING_RECORD", "TUNING_SEED", "choose", "main", "tune"]

#: not an evaluation seed (``bayesteach evaluate`` defaults to 2026)
TUNING_SEED = 99

GRIDS: dict[str, dict[str, list[Any]]] = {
    "counting": {"epsilon": [0.1, 0.3, 0.6, 0.9], "pseudo_count": [0.1, 1.0],
                 "held_weight": [1.0, 2.0]},
    "append": {"exploit": [0.0, 0.3, 0.6, 0.9, 1.0]},
    "qlearning": {"state": ["held", "held+faced", "held+faced+bins"],
                  "epsilon": [0.1, 0.3], "gamma": [0.0, 0.25, 0.75]},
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


def _stage(algorithms: list[str], settings: dict[str, list[dict[str, Any]]], first: int,
           n: int, seed: int, teacher: str, workers: int,
           progress: bool) -> dict[str, list[dict[str, Any]]]:
    """Episodes ``first .. first + n - 1`` for every setting; rows per algorithm."""
    jobs: list[Job] = []
    meta: list[tuple[str, dict[str, Any]]] = []
    for algo in algorithms:
        cfg = EvalConfig(algorithms=(algo,), teachers=(teacher,), episodes=first + n,
                         seed=seed)
        ptype = ALGORITHMS[algo].params_type
        for setting in settings[algo]:
            meta.append((algo, setting))
            jobs += [Job(algo, teacher, e, cfg, ptype(**setting))
                     for e in range(first, first + n)]
    records = run_grid(jobs, workers=workers, progress=progress)
    out: dict[str, list[dict[str, Any]]] = {a: [] for a in algorithms}
    for k, (algo, setting) in enumerate(meta):
        recs = records[k * n:(k + 1) * n]
        row = summarise(recs)[0]
        out[algo].append({
            "params": setting, "episodes": n, "first_episode": first,
            "successes": sum(r["success"] for r in recs),
            "correct": sum(r["pair_correct"] for r in recs),
            "median_signals_to_learn": row["median_signals_to_learn"],
            "median_teaching_time_s": row["median_teaching_time_s"],
            "records": recs,
        })
    return out


def _combined(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    recs = a["records"] + b["records"]
    row = summarise(recs)[0]
    return {"params": a["params"], "episodes": len(recs),
            "successes": a["successes"] + b["successes"],
            "correct": a["correct"] + b["correct"],
            "median_signals_to_learn": row["median_signals_to_learn"],
            "median_teaching_time_s": row["median_teaching_time_s"]}


def _public(row: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if k != "records"}


def tune(algorithms: list[str], *, episodes: int = 20, confirm: int = 40, finalists: int = 3,
         seed: int = TUNING_SEED, teacher: str = "shaping", workers: int = 1,
         progress: bool = False) -> dict[str, Any]:
    """Run both stages (module docstring); a JSON-ready record of every result."""
    commit = git_commit()
    stage1 = _stage(algorithms, {a: _settings(a) for a in algorithms}, 0, episodes, seed,
                    teacher, workers, progress)
    best = {a: sorted(stage1[a], key=_key)[:finalists] for a in algorithms}
    stage2 = _stage(algorithms, {a: [r["params"] for r in best[a]] for a in algorithms},
                    episodes, confirm, seed, teacher, workers, progress) if confirm else None
    out: dict[str, Any] = {"episodes": episodes, "confirm": confirm, "finalists": finalists,
                           "seed": seed, "teacher": teacher, "commit": commit,
                           "algorithms": {}}
    for a in algorithms:
        res = {"grid": GRIDS[a], "fixed": FIXED[a],
               "results": [_public(r) for r in stage1[a]]}
        if stage2 is not None:
            res["confirmation"] = [_combined(r1, r2)
                                   for r1, r2 in zip(best[a], stage2[a], strict=True)]
            res["chosen"] = choose(res["confirmation"])["params"]
        else:
            res["chosen"] = choose(res["results"])["params"]
        out["algorithms"][a] = res
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bayesteach.baselines.tuning",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--algorithms", default=",".join(GRIDS))
    p.add_argument("--episodes", type=int, default=20, help="stage 1, per setting")
    p.add_argument("--confirm", type=int, default=40, help="stage 2, per finalist")
    p.add_argument("--finalists", type=int, default=3)
    p.add_argument("--seed", type=int, default=TUNING_SEED)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--json", dest="json_path", metavar="FILE")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    algos = [a.strip() for a in args.algorithms.split(",") if a.strip()]
    bad = [a for a in algos if a not in GRIDS]
    if bad:
        p.error(f"unknown algorithm(s) {', '.join(bad)}; valid: {', '.join(GRIDS)}")
    out = tune(algos, episodes=args.episodes, confirm=args.confirm, finalists=args.finalists,
               seed=args.seed, workers=args.workers, progress=not args.quiet)
    out["command"] = shlex.join(["python", "-m", "bayesteach.baselines.tuning",
                                 *(sys.argv[1:] if argv is None else argv)])
    for algo, res in out["algorithms"].items():
        print(f"{algo}: chosen {res['chosen']}")
        for row in res["results"] + res.get("confirmation", []):
            print(f"  {row['params']}: {row['successes']}/{row['episodes']} "
                  f"stl={row['median_signals_to_learn']} t={row['median_teaching_time_s']:.0f}")
    if args.json_path:
        Path(args.json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json_path).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
