"""``bayesteach bench``: every engine side by side in one run, and the simulator's speed.

Rows (JSON, one object each, ``kind`` tells which):

``latency``   ``engine, signals, particles, update_us_median, update_us_p90, peak_bytes``:
              the time of one posterior update after ``signals - 1`` accepted signals, and
              the peak memory that update allocates (tracemalloc, NumPy included, in a
              separate untimed pass). Also ``state_bytes`` where the engine reports it.
``ratio``     ``signals, collapsed_over_enumerate`` (median update time ratio, equal n).
``accuracy``  ``engine=particles, particles, sessions, tv_mov, tv_wrt, tv_type``: total
              variation distance to the exact collapsed posterior, median over simulated
              sessions of the mean over each session's signals (``*_final``: at the last one).
``simulator`` ``steps_per_s, simulated_s_per_wall_s, sessions_per_minute``.
``session_speed``      the progress section (issue 10): ``model, selector, sessions,
              simulated_s, wall_s, simulated_s_per_wall_s`` for whole simulated sessions of
              the paper's task (Task(1, 2, 305), shaping teacher) with each model of
              :data:`SESSION_MODELS` (the default model, ``progress``, woodward2009) and its
              own selector, interleaved seed by seed in this process.
``session_breakdown``  ``model, part, calls, total_s, share, per_call_us_median``: where
              the wall time of those sessions goes (an instrumented re-run of the same
              seeds, see :func:`session_breakdown`).
``progress_scaling``   ``sep_step_mm, n_habits, n_static, watch_us_*, update_us_*,
              select_us_*``: one recorded session of the default model replayed through
              the default model with different grids (collapsed engine), timing every
              ``Engine.watch`` (one per state event), every ``Engine.update`` (one per
              press) and ``InfoSelector.select`` at fixed decision points.
``progress_growth``    ``op, exponent, exponent_large``: the fitted slope of log(time) on
              log(n_static) over every grid (and over the three largest).
``camera``    ``case, frames, render_ms_median, track_ms_median, track_ms_p90,
              track_fps_median, robot_mm, heading_deg, balls_mm, held_right``: the
              tracker on synthetic 1280 x 720 frames of a simulated session, one OpenCV
              thread (issue 11; :func:`camera_rows`).

Sections (``BenchConfig.sections``): ``latency`` (latency, ratio, accuracy), ``simulator``
(physics, simulator), ``progress`` (the four ``session_*``/``progress_*`` kinds) and
``camera``.

Sessions for latency are synthetic and consistent (every signal accepted, so n is exact):
the robot holds ball 1 and wanders near ball 2, as in the 10,000-signal test. Sessions for
accuracy come from the simulator with the shaping teacher on random tasks. Medians and ratios
are measured side by side in this one process; the machine is noisy, so compare within a run.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
import tracemalloc
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .inference import ENGINES, Engine, InconsistentEvidence, MemoryCapExceeded
from .models import DEFAULT_MODEL, Woodward2009
from .snapshot import Snapshot

__all__ = ["BenchConfig", "run_benchmarks", "write_report", "holding_session",
           "progress_rows", "progress_report_lines", "update_report_section"]

BALLS = np.array([[500.0, 800.0], [2200.0, 900.0], [1500.0, 2400.0]])


@dataclass(frozen=True)
class BenchConfig:
    """What to measure; ``quick`` is a smoke-sized version for CI and development."""

    enumerate_max_n: int = 14
    collapsed_ns: tuple[int, ...] = (1, 2, 5, 10, 12, 14, 20, 50, 100, 200, 500, 1000, 2000,
                                     5000, 10000)
    particle_counts: tuple[int, ...] = (100, 1000, 2000, 10000, 100000)
    particle_ns: tuple[int, ...] = (10, 100, 1000)
    accuracy_counts: tuple[int, ...] = (100, 300, 1000, 2000, 5000, 20000)
    accuracy_sessions: int = 16
    repeats: int = 5
    seed: int = 2026
    #: which parts to run: "latency" (engines, particle accuracy), "simulator", "progress"
    sections: tuple[str, ...] = ("latency", "simulator", "progress", "camera")
    #: progress section: whole sessions of the paper's task, one per seed and model
    progress_seeds: tuple[int, ...] = (3, 4, 5, 6)
    #: progress grids as (sep_step_mm, habits): habits "one" (1 x 1 x 3 x 2), "default"
    #: (3 x 3 x 3 x 2) or "wide" (5 x 5 x 3 x 2 silence x mistakes x style x delay)
    progress_grids: tuple[tuple[float, str], ...] = (
        (25.0, "one"), (100.0, "default"), (50.0, "default"), (25.0, "default"),
        (12.5, "default"), (12.5, "wide"))
    #: select() is timed after every press and every this many state events
    progress_select_every: int = 25
    #: camera section: frames rendered and tracked per case
    camera_frames: int = 200

    @classmethod
    def quick(cls) -> BenchConfig:
        return cls(enumerate_max_n=9, collapsed_ns=(1, 2, 5, 9, 100, 1000),
                   particle_counts=(100, 2000), particle_ns=(10, 100),
                   accuracy_counts=(300, 2000), accuracy_sessions=3, repeats=3,
                   progress_seeds=(3,),
                   progress_grids=((25.0, "one"), (100.0, "default"), (25.0, "default")),
                   progress_select_every=50, camera_frames=20)


def holding_session(n: int, rng: np.random.Generator) -> tuple[Snapshot, list[Snapshot]]:
    """A start state and ``n`` signals that every engine accepts (see the module docstring)."""
    start = Snapshot([1300.0, 1400.0, 0.0], BALLS, 0)
    out = [Snapshot([560.0, 800.0, math.pi], BALLS, 0)]
    for _ in range(n - 1):
        xy = BALLS[1] + rng.normal(0, 300, 2)
        h = rng.uniform(-math.pi, math.pi)
        b = BALLS.copy()
        b[0] = xy + 100.0 * np.array([math.cos(h), math.sin(h)])
        out.append(Snapshot([*xy, h], b, 1))
    return start, out


def _percentiles(us: list[float]) -> tuple[float, float]:
    a = np.asarray(us)
    return float(np.median(a)), float(np.percentile(a, 90))


def _time_updates(make: Callable[[], Engine], signals: list[Snapshot], at: Iterable[int],
                  repeats: int) -> dict[int, list[float]]:
    """Per requested n, the update times (µs) of signal n over ``repeats`` fresh runs."""
    want = set(at)
    times: dict[int, list[float]] = {n: [] for n in want}
    last = max(want)
    for _ in range(repeats):
        eng = make()
        for i, s in enumerate(signals[:last], start=1):
            t0 = time.perf_counter()
            eng.update(s)
            dt = time.perf_counter() - t0
            if i in want:
                times[i].append(dt * 1e6)
    return times


def _peak_bytes(make: Callable[[], Engine], signals: list[Snapshot], n: int) -> int:
    eng = make()
    for s in signals[: n - 1]:
        eng.update(s)
    tracemalloc.start()
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    eng.update(signals[n - 1])
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    return int(peak)


def _window(n: int) -> list[int]:
    """Signals around n whose update times stand for n (steady state: ±2 %, at least 5)."""
    half = max(2, n // 50)
    return list(range(max(1, n - half), n + half + 1))


def latency_rows(cfg: BenchConfig, log: Callable[[str], None]) -> list[dict[str, Any]]:
    rng = np.random.default_rng(cfg.seed)
    model = Woodward2009()
    top = max(cfg.collapsed_ns + (cfg.enumerate_max_n,)) + max(2, max(cfg.collapsed_ns) // 50)
    start, signals = holding_session(top + 1, rng)
    rows: list[dict[str, Any]] = []

    # enumerate: the paper's vector, until its memory cap
    def make_enum() -> Engine:
        return ENGINES["enumerate"](model, start)

    enum_med: dict[int, float] = {}
    for n in range(1, cfg.enumerate_max_n + 1):
        reps = cfg.repeats if n <= 10 else max(1, cfg.repeats // 2)
        try:
            us = _time_updates(make_enum, signals, [n], reps)[n]
            peak = _peak_bytes(make_enum, signals, n)
        except MemoryCapExceeded as exc:
            log(f"enumerate stops at n = {n}: {exc}")
            rows.append({"kind": "latency", "engine": "enumerate", "signals": n,
                         "particles": None, "update_us_median": None, "update_us_p90": None,
                         "peak_bytes": exc.needed_bytes, "note": "memory cap"})
            break
        med, p90 = _percentiles(us)
        enum_med[n] = med
        rows.append({"kind": "latency", "engine": "enumerate", "signals": n, "particles": None,
                     "update_us_median": med, "update_us_p90": p90, "peak_bytes": peak,
                     "state_bytes": int(model.static_values.shape[0] * 3**n * (8 + 4 + n))})
        log(f"enumerate n={n}: {med:,.0f} µs")

    # collapsed: one long run, windows of updates around each n; small n repeated
    def make_col() -> Engine:
        return ENGINES["collapsed"](model, start)

    at = sorted({k for n in cfg.collapsed_ns for k in (_window(n) if n > 20 else [n])})
    times = _time_updates(make_col, signals, at, cfg.repeats)
    col_med: dict[int, float] = {}
    for n in cfg.collapsed_ns:
        us = [x for k in (_window(n) if n > 20 else [n]) for x in times[k]]
        med, p90 = _percentiles(us)
        col_med[n] = med
        rows.append({"kind": "latency", "engine": "collapsed", "signals": n, "particles": None,
                     "update_us_median": med, "update_us_p90": p90,
                     "peak_bytes": _peak_bytes(make_col, signals, n),
                     "state_bytes": int(model.static_values.shape[0] * (n + 1) * 8
                                        + n * model.static_values.shape[0] * 3 * 8)})
        log(f"collapsed n={n}: {med:,.1f} µs")
    for n in sorted(set(enum_med) & set(col_med)):
        rows.append({"kind": "ratio", "signals": n,
                     "collapsed_over_enumerate": col_med[n] / enum_med[n],
                     "enumerate_over_collapsed": enum_med[n] / col_med[n]})

    # particles
    if "particles" in ENGINES:
        for n_p in cfg.particle_counts:
            def make_pf(n_p: int = n_p) -> Engine:
                return ENGINES["particles"](model, start, n_particles=n_p, seed=cfg.seed)

            ns = [n for n in cfg.particle_ns if n_p * n <= 2e7 or n <= 10]
            if not ns:
                continue
            at = sorted({k for n in ns for k in (_window(n) if n > 20 else [n])})
            times = _time_updates(make_pf, signals, at, max(1, cfg.repeats // 2))
            for n in ns:
                us = [x for k in (_window(n) if n > 20 else [n]) for x in times[k]]
                med, p90 = _percentiles(us)
                rows.append({"kind": "latency", "engine": "particles", "signals": n,
                             "particles": n_p, "update_us_median": med, "update_us_p90": p90,
                             "peak_bytes": _peak_bytes(make_pf, signals, n)})
                log(f"particles N={n_p} n={n}: {med:,.0f} µs")
    return rows


def _tv(p: dict[int, float], q: dict[int, float]) -> float:
    return 0.5 * sum(abs(p[k] - q[k]) for k in p)


def accuracy_rows(cfg: BenchConfig, log: Callable[[str], None]) -> tuple[list[dict], dict]:
    """Particles vs collapsed on simulated sessions; also times whole sessions."""
    from .teaching import TEACHERS, Task, simulate

    seeds = np.random.SeedSequence(cfg.seed).spawn(cfg.accuracy_sessions)
    sessions, sim_s, wall_s = [], 0.0, 0.0
    for i, ss in enumerate(seeds):
        rng = np.random.default_rng(ss)
        mov = int(rng.integers(0, 4))
        wrt = int(rng.choice([w for w in (1, 2, 3) if w != mov]))
        task = Task(mov, wrt, float(rng.uniform(150, 900)))
        teacher = TEACHERS["shaping"](task, np.random.default_rng(ss.spawn(1)[0]))
        res = simulate(task, teacher, seed=int(ss.generate_state(1)[0]))
        sessions.append(res.session)
        sim_s += res.teaching_time_s
        wall_s += res.wall_time_s
        log(f"simulated session {i + 1}/{len(seeds)}: {res.n_signals} signals, "
            f"{res.teaching_time_s:.0f} s in {res.wall_time_s:.2f} s")
    sim = {"kind": "simulator", "sessions": len(seeds),
           "simulated_s_per_wall_s": sim_s / wall_s,
           "sessions_per_minute": 60.0 * len(seeds) / wall_s,
           "median_session_s": float(np.median([s.duration for s in sessions]))}
    if "particles" not in ENGINES:
        return [], sim
    model = Woodward2009()
    rows = []
    for n_p in cfg.accuracy_counts:
        tv: dict[str, list[float]] = {k: [] for k in
                                      ("mov", "wrt", "type", "mov_final", "wrt_final")}
        for j, ses in enumerate(sessions):
            exact = ENGINES["collapsed"](model, ses.start)
            pf = ENGINES["particles"](model, ses.start, n_particles=n_p, seed=cfg.seed + j)
            per = {"mov": [], "wrt": [], "type": []}
            for sig in ses.signals():
                try:
                    exact.update(sig.snapshot)
                except InconsistentEvidence:
                    continue
                try:
                    pf.update(sig.snapshot)
                except InconsistentEvidence:
                    per["mov"].append(1.0)
                    per["wrt"].append(1.0)
                    per["type"].append(1.0)
                    continue
                pe, pp = exact.posterior(), pf.posterior()
                per["mov"].append(_tv(pe.marginal("mov"), pp.marginal("mov")))
                per["wrt"].append(_tv(pe.marginal("wrt"), pp.marginal("wrt")))
                per["type"].append(0.5 * float(np.abs(pe.latest_type_probs()
                                                      - pp.latest_type_probs()).sum()))
            if per["mov"]:
                for k in ("mov", "wrt", "type"):
                    tv[k].append(float(np.mean(per[k])))
                tv["mov_final"].append(per["mov"][-1])
                tv["wrt_final"].append(per["wrt"][-1])
        row = {"kind": "accuracy", "engine": "particles", "signals": None, "particles": n_p,
               "sessions": len(tv["mov"]),
               "tv_mov": float(np.median(tv["mov"])), "tv_wrt": float(np.median(tv["wrt"])),
               "tv_type": float(np.median(tv["type"])),
               "tv_mov_final": float(np.median(tv["mov_final"])),
               "tv_wrt_final": float(np.median(tv["wrt_final"])),
               "tv_mov_p90": float(np.percentile(tv["mov"], 90)),
               "tv_wrt_p90": float(np.percentile(tv["wrt"], 90))}
        rows.append(row)
        log(f"particles N={n_p}: TV(Mov) {row['tv_mov']:.4f}, TV(WRT) {row['tv_wrt']:.4f}")
    return rows, sim


def physics_row(log: Callable[[str], None]) -> dict[str, Any]:
    from .world import controller as C
    from .world.physics import WorldParams, initial, transition

    p = WorldParams()
    s = initial(p, np.random.default_rng(0))
    goal: Any = C.Capture(1)
    n, t0 = 0, time.perf_counter()
    while n < 20000:
        st, a = C.plan(s, goal, p)
        s = transition(s, a, p)
        n += 1
        if st is not C.GoalStatus.RUNNING:
            goal = C.Carry(2, 300.0) if isinstance(goal, C.Capture) else C.Capture(1)
    dt = time.perf_counter() - t0
    log(f"physics + controller: {n / dt:,.0f} steps/s")
    return {"kind": "physics", "steps_per_s": n / dt, "simulated_s_per_wall_s": n * p.dt / dt}


# ---- the progress model (issue 10): whole sessions, breakdown, cost vs grid size ---------

#: the paper's task, taught by the shaping teacher (the demo's session)
PROGRESS_TASK = (1, 2, 305.0)
#: the whole sessions' models: the default, ``progress`` (whose styles it doubles) and the
#: paper's, interleaved per seed
SESSION_MODELS = tuple(dict.fromkeys((DEFAULT_MODEL, "progress", "woodward2009")))
#: habit grids for :attr:`BenchConfig.progress_grids` (values, prior), each summing to 1
HABIT_GRIDS: dict[str, dict[str, tuple[float, ...]]] = {
    "one": {"silence": (0.4,), "silence_prior": (1.0,),
            "mistakes_per_s": (0.02,), "mistakes_prior": (1.0,)},
    "default": {},
    "wide": {"silence": (0.1, 0.25, 0.4, 0.55, 0.7),
             "silence_prior": (0.2, 0.2, 0.2, 0.2, 0.2),
             "mistakes_per_s": (0.003, 0.008, 0.02, 0.04, 0.08),
             "mistakes_prior": (0.2, 0.2, 0.2, 0.2, 0.2)},
}
#: the parts of a session's wall time (:func:`session_breakdown`), in report order
PARTS = ("controller", "physics", "teacher", "engine.watch", "engine.update", "report",
         "select", "setup", "execution", "other")


def _stopwatch(f: Callable[..., Any], bucket: list[float]) -> Callable[..., Any]:
    """``f`` that appends the wall time (s) of every call to ``bucket``."""
    def timed(*a: Any, **k: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            bucket.append(time.perf_counter() - t0)
    return timed


@contextmanager
def _timed(targets: list[tuple[Any, str, str]], calls: dict[str, list[float]]
           ) -> Iterator[None]:
    """Wrap ``owner.attr`` (a class's method or a module's function) so that every call
    appends its wall time (s) to ``calls[part]``; restores everything on exit.

    The wrapped calls must not nest one another (each second is counted once).
    """
    saved = []
    try:
        for owner, attr, part in targets:
            own = attr in vars(owner)
            orig = vars(owner)[attr] if own else getattr(owner, attr)
            saved.append((owner, attr, own, orig))
            setattr(owner, attr, _stopwatch(getattr(owner, attr),
                                            calls.setdefault(part, [])))
        yield
    finally:
        for owner, attr, own, orig in reversed(saved):
            if own:
                setattr(owner, attr, orig)
            else:
                delattr(owner, attr)


def _session(model: str, seed: int) -> Any:
    from .teaching import TEACHERS, Task, simulate

    task = Task(*PROGRESS_TASK)
    return simulate(task, TEACHERS["shaping"](task, np.random.default_rng(seed)), seed,
                    model=model)


def session_breakdown(model: str, seed: int) -> tuple[Any, float, dict[str, list[float]]]:
    """Re-run one session with its parts timed: ``(result, wall_s, per-part call times)``.

    Parts: the robot's controller (``GoalFollower.decide``), the physics step
    (``SimPlatform.act``), the
    simulated teacher (``observe``), ``Engine.watch`` (one per recorded state event, 5 Hz),
    ``Engine.update`` (one per press), the per-press posterior summary (``signal_report``),
    the selector's ``select`` (one per decision), building the model (``make_model``), the
    execution of the learned task after teaching, and the rest of the loop. The wrappers
    add a call's overhead to each, so the instrumented wall time is a little longer than
    the plain run's.
    """
    from .inference.base import Engine
    from .teaching import TEACHERS, Task, loop, simulate
    from .teaching.actions import InfoSelector, SampleSelector
    from .teaching.platform import SimPlatform

    task = Task(*PROGRESS_TASK)
    teacher = TEACHERS["shaping"](task, np.random.default_rng(seed))
    calls: dict[str, list[float]] = {}
    targets = [(loop.GoalFollower, "decide", "controller"), (SimPlatform, "act", "physics"),
               (type(teacher), "observe", "teacher"),
               (Engine, "watch", "engine.watch"), (Engine, "update", "engine.update"),
               (loop, "signal_report", "report"),
               (InfoSelector, "select", "select"), (SampleSelector, "select", "select"),
               (loop, "make_model", "setup"), (loop.TeachingLoop, "execute", "execution")]
    with _timed(targets, calls):
        t0 = time.perf_counter()
        res = simulate(task, teacher, seed, model=model)
        wall = time.perf_counter() - t0
    return res, wall, calls


def _grid_model(sep_step_mm: float, habits: str) -> Any:
    """The default model with another separation step and habit grid."""
    from .models import DEFAULT_MODEL, MODELS, ProgressParams

    cls = MODELS[DEFAULT_MODEL]
    return cls(ProgressParams(**{**getattr(cls, "styles", {}), "sep_step_mm": sep_step_mm,
                                 **HABIT_GRIDS[habits]}))


def time_progress_grid(model: Any, session: Any, select_every: int, seed: int
                       ) -> dict[str, list[float]]:
    """Replay ``session`` through ``model`` (collapsed engine) as the loop fed it, timing
    every ``watch`` and ``update`` and ``InfoSelector.select`` after every press and every
    ``select_every`` state events (µs per call)."""
    from .session import SignalEvent, StateEvent
    from .teaching.actions import InfoSelector
    from .world.physics import WorldParams

    room = WorldParams(room_width=session.header.room[0], room_height=session.header.room[1],
                       n_balls=len(session.header.balls))
    eng = ENGINES["collapsed"](model, session.start)
    sel, rng = InfoSelector(), np.random.default_rng(seed)
    out: dict[str, list[float]] = {"watch": [], "update": [], "select": []}
    n_state = 0

    def select(snap: Snapshot) -> None:
        t0 = time.perf_counter()
        sel.select(eng.posterior(), model, eng.context, snap, rng, world_params=room)
        out["select"].append((time.perf_counter() - t0) * 1e6)

    for ev in session.events:
        if isinstance(ev, StateEvent):
            t0 = time.perf_counter()
            eng.watch(ev)
            out["watch"].append((time.perf_counter() - t0) * 1e6)
            n_state += 1
            if n_state % select_every == 0:
                select(ev.snapshot)
        elif isinstance(ev, SignalEvent) and ev.kind == "reward":
            t0 = time.perf_counter()
            eng.update(ev)
            out["update"].append((time.perf_counter() - t0) * 1e6)
            select(ev.snapshot)
    return out


def _slope(s: list[int], us: list[float]) -> float | None:
    if len(s) < 2 or len(set(s)) < 2:
        return None
    return float(np.polyfit(np.log(s), np.log(us), 1)[0])


def _learned_right(res: Any) -> bool:
    """The evaluation's success: the right pair and the separation within 50 mm."""
    lt = res.learned
    return (lt.mov, lt.wrt) == PROGRESS_TASK[:2] and lt.distance_mm is not None \
        and abs(lt.distance_mm - PROGRESS_TASK[2]) <= 50.0


def progress_rows(cfg: BenchConfig, log: Callable[[str], None]) -> list[dict[str, Any]]:
    """Whole sessions (the default model, progress and woodward2009), their breakdown,
    and the default's cost vs grid size."""
    from .models import MODELS

    models = SESSION_MODELS
    rows: list[dict[str, Any]] = []
    # 1. whole sessions, plain (the headline number), the two models interleaved per seed
    acc = {m: {"sim": 0.0, "wall": 0.0, "signals": 0, "results": []} for m in models}
    for seed in cfg.progress_seeds:
        for m in models:
            res = _session(m, seed)
            a = acc[m]
            a["sim"] += res.teaching_time_s
            a["wall"] += res.wall_time_s
            a["signals"] += res.n_signals
            a["results"].append(res)
            log(f"{m} session seed {seed}: {res.n_signals} presses, "
                f"{res.teaching_time_s:.0f} s simulated in {res.wall_time_s:.2f} s "
                f"({res.teaching_time_s / res.wall_time_s:,.0f}x real time)")
    for m in models:
        a = acc[m]
        per = [r.teaching_time_s / r.wall_time_s for r in a["results"]]
        rows.append({"kind": "session_speed", "model": m,
                     "selector": getattr(MODELS[m], "default_selector", "sample"),
                     "sessions": len(per), "seeds": list(cfg.progress_seeds),
                     "simulated_s": a["sim"], "wall_s": a["wall"], "presses": a["signals"],
                     "simulated_s_per_wall_s": a["sim"] / a["wall"],
                     "simulated_s_per_wall_s_median": float(np.median(per)),
                     "learned_right": sum(map(_learned_right, a["results"])),
                     "gave_up": sum(bool(r.gave_up) for r in a["results"])})
    # 2. where the time goes: the same seeds again, instrumented
    for m in models:
        calls: dict[str, list[float]] = {}
        wall = 0.0
        for seed in cfg.progress_seeds:
            _, w, c = session_breakdown(m, seed)
            wall += w
            for k, v in c.items():
                calls.setdefault(k, []).extend(v)
        timed = sum(sum(v) for v in calls.values())
        calls["other"] = [max(wall - timed, 0.0)]
        for part in PARTS:
            v = calls.get(part, [])
            n = len(v) if part != "other" else 0
            rows.append({"kind": "session_breakdown", "model": m, "part": part,
                         "calls": n, "total_s": float(sum(v)),
                         "share": float(sum(v)) / wall if wall > 0 else 0.0,
                         "per_call_us_median": float(np.median(v)) * 1e6 if n else None,
                         "ms_per_simulated_s": 1e3 * float(sum(v)) / acc[m]["sim"],
                         "wall_s": wall})
        log(f"{m} breakdown: " + ", ".join(
            f"{r['part']} {r['share']:.0%}" for r in rows[-len(PARTS):]))
    # 3. watch / update / select vs the number of static hypotheses, one recorded session
    session = acc[DEFAULT_MODEL]["results"][0].session
    grid_rows = []
    for step_mm, habits in cfg.progress_grids:
        model = _grid_model(step_mm, habits)
        us = time_progress_grid(model, session, cfg.progress_select_every, cfg.seed)
        row = {"kind": "progress_scaling", "sep_step_mm": step_mm, "habits": habits,
               "n_tasks": int(model.n_tasks), "n_habits": int(model.n_habits),
               "n_static": int(model.static_values.shape[0])}
        for op, v in us.items():
            med, p90 = _percentiles(v) if v else (None, None)
            row.update({f"{op}_calls": len(v), f"{op}_us_median": med, f"{op}_us_p90": p90})
        grid_rows.append(row)
        log(f"progress S={row['n_static']:,}: watch {row['watch_us_median']:,.0f} µs, "
            f"update {row['update_us_median']:,.0f} µs, select {row['select_us_median']:,.0f} µs")
    grid_rows.sort(key=lambda r: r["n_static"])
    return rows + grid_rows + growth_rows(grid_rows)


def growth_rows(grid_rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Fitted exponents k of time ∝ S^k from ``progress_scaling`` rows (sorted by S).

    ``exponent``: every grid; ``exponent_sep``: the grids with the default habits only (S
    grows with the separation grid alone, the habit arrays keep their shape);
    ``exponent_large``: the three largest S (None with fewer than four grids).
    """
    out = []
    for op in ("watch", "update", "select"):
        pts = [(r["n_static"], r[f"{op}_us_median"], r["habits"]) for r in grid_rows
               if r[f"{op}_us_median"]]
        s_all, us_all = [p[0] for p in pts], [p[1] for p in pts]
        sep = [(p[0], p[1]) for p in pts if p[2] == "default"]
        out.append({"kind": "progress_growth", "op": op, "points": len(pts),
                    "exponent": _slope(s_all, us_all),
                    "exponent_sep": _slope([p[0] for p in sep], [p[1] for p in sep]),
                    "exponent_large": _slope(s_all[-3:], us_all[-3:]) if len(pts) > 3
                    else None})
    return out


#: camera section: (label, tilt_deg, robot marker height mm, blur px, noise grey levels,
#: calibrated) of the synthetic camera whose frames the tracker reads
CAMERA_CASES = (("straight down, calibrated", 0.0, 0.0, 0.8, 3.0, True),
                ("tilted 20 deg, marker at 90 mm", 20.0, 90.0, 0.8, 4.0, False),
                ("tilted 20 deg, blur 1.5, noise 8", 20.0, 90.0, 1.5, 8.0, False))


def camera_rows(cfg: BenchConfig, log: Callable[[str], None]) -> list[dict[str, Any]]:
    """Render and track 1280 x 720 frames of a simulated teaching session, one OpenCV thread.

    The session is the paper's task taught by ``shaping`` (seed 3, the first
    ``cfg.camera_frames`` physics steps, one frame each); per case: the synthetic camera's
    render time and ``Tracker.track``'s time per frame (median, p90), and the tracker's
    errors against the simulated truth (robot position, heading, balls; median and p95)
    and how often ``held`` is right.
    """
    import cv2

    from .camera.calibration import Calibration
    from .camera.render import ImageEffects, PinholeCamera, SyntheticCamera
    from .camera.room import Room
    from .camera.tracker import Tracker
    from .teaching import TEACHERS, Task, simulate

    task = Task(*PROGRESS_TASK)
    res = simulate(task, TEACHERS["shaping"](task, np.random.default_rng(3)), 3)
    states = [e.snapshot for e in res.session.events if hasattr(e, "snapshot")]
    # the 5 Hz record, each state held for four 20 Hz frames would repeat frames: use each
    # recorded state once (a new pose every frame, as a moving robot gives)
    states = states[: cfg.camera_frames]
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    rows = []
    try:
        for label, tilt, height, blur, noise, calibrated in CAMERA_CASES:
            room = Room(robot_marker_height_mm=height)
            cam = SyntheticCamera(room, PinholeCamera.overhead(room, tilt_deg=tilt),
                                  rng=np.random.default_rng(cfg.seed),
                                  effects=ImageEffects(blur_sigma=blur, noise_sigma=noise))
            cal = Calibration(camera_matrix=cam.camera_matrix,
                              dist_coeffs=cam.dist_coeffs) if calibrated else None
            tracker = Tracker(room, calibration=cal)
            rng = np.random.default_rng(cfg.seed)
            render_us, track_us, err = [], [], []
            for k, snap in enumerate(states):
                t0 = time.perf_counter()
                frame = cam.render(snap, rng=rng)
                t1 = time.perf_counter()
                seen = tracker.track(frame, 0.2 * k).snapshot
                t2 = time.perf_counter()
                render_us.append((t1 - t0) * 1e6)
                track_us.append((t2 - t1) * 1e6)
                d_h = abs(math.remainder(float(seen.robot[2] - snap.robot[2]), 2 * math.pi))
                err.append((math.hypot(*(seen.robot[:2] - snap.robot[:2])), math.degrees(d_h),
                            float(np.hypot(*(seen.balls - snap.balls).T).max()),
                            seen.held == snap.held))
            e = np.array(err, dtype=float)
            r_med, r_p90 = _percentiles(render_us)
            t_med, t_p90 = _percentiles(track_us)
            row = {"kind": "camera", "case": label, "frames": len(states),
                   "width": cam.width, "height": cam.height,
                   "render_ms_median": r_med / 1e3, "track_ms_median": t_med / 1e3,
                   "track_ms_p90": t_p90 / 1e3, "track_fps_median": 1e6 / t_med,
                   "robot_mm": [float(np.median(e[:, 0])), float(np.percentile(e[:, 0], 95))],
                   "heading_deg": [float(np.median(e[:, 1])),
                                   float(np.percentile(e[:, 1], 95))],
                   "balls_mm": [float(np.median(e[:, 2])), float(np.percentile(e[:, 2], 95))],
                   "held_right": float(e[:, 3].mean())}
            rows.append(row)
            log(f"camera {label}: track {row['track_ms_median']:.1f} ms "
                f"({row['track_fps_median']:.0f} frames/s), render "
                f"{row['render_ms_median']:.1f} ms")
    finally:
        cv2.setNumThreads(threads)
    return rows


def camera_report_lines(result: dict[str, Any]) -> list[str]:
    rows = [r for r in result["rows"] if r["kind"] == "camera"]
    if not rows:
        return []
    out = [CAMERA_HEADING, "",
           f"The tracker (`camera/tracker.py`) on {rows[0]['width']} x {rows[0]['height']} "
           f"frames of the synthetic camera (`camera/render.py`), one OpenCV thread, "
           f"{rows[0]['frames']} frames of a simulated teaching session (the paper's task, "
           f"shaping teacher, seed 3; the robot moving and carrying ball 1). Errors against "
           f"the simulated truth, median / p95 (issue 11's targets: robot <= 10 / 25 mm, "
           f"heading <= 2 / 5 deg, balls <= 15 / 30 mm, held right >= 98 %, >= 30 frames/s).",
           "",
           "| camera | track ms (median / p90) | frames/s | render ms | robot mm | "
           "heading deg | balls mm | held right |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['case']} | {r['track_ms_median']:.1f} / {r['track_ms_p90']:.1f} | "
                   f"{r['track_fps_median']:.0f} | {r['render_ms_median']:.1f} | "
                   f"{r['robot_mm'][0]:.1f} / {r['robot_mm'][1]:.1f} | "
                   f"{r['heading_deg'][0]:.2f} / {r['heading_deg'][1]:.2f} | "
                   f"{r['balls_mm'][0]:.1f} / {r['balls_mm'][1]:.1f} | "
                   f"{r['held_right']:.1%} |")
    return [*out, ""]


def machine() -> dict[str, Any]:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import scipy

    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__,
            "platform": platform.platform(), "load_avg_1min": _load()}


def _load() -> float | None:
    try:
        return float(os.getloadavg()[0])
    except (OSError, AttributeError):
        return None


def run_benchmarks(cfg: BenchConfig, log: Callable[[str], None] = print) -> dict[str, Any]:
    unknown = set(cfg.sections) - {"latency", "simulator", "progress", "camera"}
    if unknown:
        raise ValueError(f"unknown bench sections {sorted(unknown)}; "
                         "valid: latency, simulator, progress, camera")
    t0 = time.perf_counter()
    load0 = _load()
    rows: list[dict[str, Any]] = []
    if "latency" in cfg.sections:
        rows += latency_rows(cfg, log)
    if "simulator" in cfg.sections:
        rows.append(physics_row(log))
    if "latency" in cfg.sections or "simulator" in cfg.sections:
        acc, sim = accuracy_rows(cfg, log)
        if "latency" in cfg.sections:
            rows += acc
        if "simulator" in cfg.sections:
            rows.append(sim)
    if "progress" in cfg.sections:
        rows += progress_rows(cfg, log)
    if "camera" in cfg.sections:
        rows += camera_rows(cfg, log)
    m = machine()
    m["load_avg_1min_start"] = load0
    return {"machine": m, "config": cfg.__dict__, "rows": rows,
            "wall_s": time.perf_counter() - t0}


def write_report(result: dict[str, Any], path: Path, command: str) -> list[Path]:
    """``BENCHMARKS.md`` with the tables and two plots next to it."""
    from matplotlib.figure import Figure

    rows = result["rows"]
    lat = [r for r in rows if r["kind"] == "latency" and r["update_us_median"] is not None]
    acc = [r for r in rows if r["kind"] == "accuracy"]
    figdir = path.parent / "docs"
    figdir.mkdir(parents=True, exist_ok=True)
    written = []

    if lat:
        fig = Figure(figsize=(7.5, 4.8))
        ax = fig.add_subplot()
        for eng, style in (("enumerate", "o-"), ("collapsed", "s-")):
            pts = [(r["signals"], r["update_us_median"]) for r in lat if r["engine"] == eng]
            if pts:
                ax.plot(*zip(*pts, strict=True), style, label=eng)
        for n_p in sorted({r["particles"] for r in lat if r["engine"] == "particles"}):
            pts = [(r["signals"], r["update_us_median"]) for r in lat
                   if r["engine"] == "particles" and r["particles"] == n_p]
            ax.plot(*zip(*pts, strict=True), "^--", label=f"particles N={n_p:,}")
        ax.set(xscale="log", yscale="log", xlabel="signals so far (n)",
               ylabel="update time, median (µs)", title="Posterior update latency")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        p1 = figdir / "bench_latency.png"
        fig.savefig(p1, dpi=110)
        written.append(p1)

    if acc:
        fig = Figure(figsize=(6.5, 4.2))
        ax = fig.add_subplot()
        ns = [r["particles"] for r in acc]
        ax.plot(ns, [r["tv_mov"] for r in acc], "o-", label="TV(Mov)")
        ax.plot(ns, [r["tv_wrt"] for r in acc], "s-", label="TV(WRT)")
        ax.axhline(0.02, color="grey", ls="--", lw=1, label="target 0.02")
        ax.set(xscale="log", yscale="log", xlabel="particles N",
               ylabel="total variation to exact (median over sessions)",
               title="Particle filter accuracy")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        p2 = figdir / "bench_accuracy.png"
        fig.savefig(p2, dpi=110)
        written.append(p2)

    m = result["machine"]
    out = ["# Benchmarks", "",
           f"Generated by `{command}` in {result['wall_s']:.0f} s on {m['cpu']} "
           f"({m['cores']} cores), Python {m['python']}, NumPy {m['numpy']}, "
           f"SciPy {m['scipy']}. All numbers come from this one run, measured side by side.",
           ""]
    if lat:
        out += ["## Update latency", "",
                "| engine | n | particles | median µs | p90 µs | peak bytes |",
                "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for r in lat:
        out.append(f"| {r['engine']} | {r['signals']} | {r['particles'] or ''} | "
                   f"{r['update_us_median']:,.1f} | {r['update_us_p90']:,.1f} | "
                   f"{r['peak_bytes']:,} |")
    cap = [r for r in rows if r["kind"] == "latency" and r.get("note") == "memory cap"]
    for r in cap:
        out.append(f"\n`enumerate` refused n = {r['signals']} (memory cap; it would need "
                   f"{r['peak_bytes'] / 2**30:.1f} GiB).")
    ratios = [r for r in rows if r["kind"] == "ratio"]
    if ratios:
        out += ["", "| n | enumerate / collapsed (median update time) |", "| ---: | ---: |"]
        out += [f"| {r['signals']} | {r['enumerate_over_collapsed']:,.0f}x |" for r in ratios]
    if lat:
        out += ["", "![latency](docs/bench_latency.png)", ""]
    if acc:
        out += ["## Particle filter accuracy", "",
                f"Against the exact `collapsed` posterior on {acc[0]['sessions']} simulated "
                "teaching sessions (shaping teacher, random tasks): per session the mean TV "
                "over its signals, then the median (and 90th percentile) over sessions.", "",
                "| particles | TV(Mov) | TV(WRT) | TV(type) | TV(Mov) p90 | TV(WRT) p90 |",
                "| ---: | ---: | ---: | ---: | ---: | ---: |"]
        out += [f"| {r['particles']:,} | {r['tv_mov']:.4f} | {r['tv_wrt']:.4f} | "
                f"{r['tv_type']:.4f} | {r['tv_mov_p90']:.4f} | {r['tv_wrt_p90']:.4f} |"
                for r in acc]
        out += ["", "![accuracy](docs/bench_accuracy.png)", ""]
    sim = next((r for r in rows if r["kind"] == "simulator"), None)
    phys = next((r for r in rows if r["kind"] == "physics"), None)
    if phys or sim:
        out += ["## Simulator", ""]
    if phys:
        out.append(f"- physics + controller: {phys['steps_per_s']:,.0f} steps/s "
                   f"({phys['simulated_s_per_wall_s']:,.0f}x real time)")
    if sim:
        out.append(f"- whole teaching sessions (teacher, robot, posterior): "
                   f"{sim['simulated_s_per_wall_s']:,.0f}x real time, "
                   f"{sim['sessions_per_minute']:,.1f} sessions per minute")
    out += ["", *progress_report_lines(result), *camera_report_lines(result)]
    out += [f"Reproduce: `{command}` (JSON rows with `--json FILE`)."]
    path.write_text("\n".join(out) + "\n")
    written.append(path)
    return written


PROGRESS_HEADING = "## Progress model (issue 10)"
CAMERA_HEADING = "## Camera (issue 11)"


def _us(x: float | None) -> str:
    return "" if x is None else f"{x:,.0f}" if x >= 100 else f"{x:,.1f}"


def progress_report_lines(result: dict[str, Any]) -> list[str]:
    """The progress section of ``BENCHMARKS.md`` (empty when the run had none)."""
    rows = result["rows"]
    speed = {r["model"]: r for r in rows if r["kind"] == "session_speed"}
    if not speed:
        return []
    m = result["machine"]
    loads = [x for x in (m.get("load_avg_1min_start"), m.get("load_avg_1min")) if x is not None]
    load = (f"load average {loads[0]:.1f} at the start, {loads[-1]:.1f} at the end on "
            f"{m['cores']} cores" if loads else "load unknown")
    busy = bool(loads) and max(loads) >= 0.5 * (m["cores"] or 1)
    out = [PROGRESS_HEADING, "",
           f"Measured in one process on {m['cpu']} ({m['cores']} cores), Python {m['python']}, "
           f"NumPy {m['numpy']}; {load}"
           + (" (the machine was busy: read the ratios, not the absolute times)" if busy
              else "") + ". The two models ran interleaved, seed by seed.", "",
           "### Whole sessions", "",
           f"The paper's task (Task(1, 2, 305 mm)), shaping teacher, seeds "
           f"{', '.join(map(str, speed['progress']['seeds']))}; each model with its own "
           "selector; `simulate` from the start to the end of the execution of the learned "
           "task. x real time = simulated teaching seconds / wall seconds (sums over the "
           "sessions).", "",
           "| model | selector | sessions | presses | simulated s | wall s | x real time "
           "| median per session | learned right | hit the 900 s limit or gave up |",
           "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in speed.values():
        out.append(f"| {r['model']} | {r['selector']} | {r['sessions']} | {r['presses']} | "
                   f"{r['simulated_s']:,.0f} | {r['wall_s']:.2f} | "
                   f"{r['simulated_s_per_wall_s']:,.0f}x | "
                   f"{r['simulated_s_per_wall_s_median']:,.0f}x | "
                   f"{r['learned_right']}/{r['sessions']} | {r['gave_up']} |")
    if DEFAULT_MODEL in speed and "woodward2009" in speed:
        pr, ww = speed[DEFAULT_MODEL], speed["woodward2009"]
        slower = ww["simulated_s_per_wall_s"] / pr["simulated_s_per_wall_s"]
        out += ["", f"{DEFAULT_MODEL} (the default model) runs at "
                f"{pr['simulated_s_per_wall_s']:,.0f}x real time "
                f"(target: >= 500x), {slower:,.1f}x "
                f"slower per simulated second than woodward2009 "
                f"({ww['simulated_s_per_wall_s']:,.0f}x); its sessions are shorter "
                f"({pr['simulated_s'] / pr['sessions']:,.0f} s vs "
                f"{ww['simulated_s'] / ww['sessions']:,.0f} s of teaching), so per session "
                f"{pr['wall_s'] / pr['sessions']:.2f} s vs {ww['wall_s'] / ww['sessions']:.2f} s "
                "of wall time."]
    br = [r for r in rows if r["kind"] == "session_breakdown"]
    if br:
        out += ["", "Where the wall time goes (the same seeds re-run with each part timed by "
                "`time.perf_counter` wrappers; share of the instrumented wall time, calls "
                "summed over the sessions, median µs per call, and wall ms per simulated "
                "second: at 500x real time the whole budget is 2 ms per simulated second):",
                "", "| part | " + " | ".join(f"{mod} share | calls | µs/call | ms/sim s"
                                           for mod in speed)
                + " |", "| --- |" + " ---: | ---: | ---: | ---: |" * len(speed)]
        by = {(r["model"], r["part"]): r for r in br}
        for part in PARTS:
            cells = []
            for mod in speed:
                r = by.get((mod, part))
                cells.append("| | | |" if r is None else
                             f"{r['share']:.1%} | {r['calls'] or ''} | "
                             f"{_us(r['per_call_us_median'])} | "
                             f"{r['ms_per_simulated_s']:.2f} |")
            out.append(f"| {part} | " + " ".join(cells))
        tot = []
        for mod in speed:
            wall = next((r["wall_s"] for r in br if r["model"] == mod), None)
            tot.append("| | | |" if wall is None else
                       f"100% | | | {1e3 * wall / speed[mod]['simulated_s']:.2f} |")
        out.append("| **total** | " + " ".join(tot))
        out.append("")
        out.append("Parts: `controller` is `GoalFollower.decide` and `physics` `SimPlatform.act` "
                   "(one each per physics step; "
                   "the median is low where the robot mostly waits at rest), "
                   "`teacher` the simulated teacher's `observe` (every step), "
                   "`engine.watch` one per recorded state (5 Hz; a no-op for woodward2009), "
                   "`engine.update` one per press, `report` the per-press posterior summary, "
                   "`select` one per decision, `setup` building the model, `execution` the "
                   "learned task performed afterwards, `other` the rest of the loop.")
    sc = [r for r in rows if r["kind"] == "progress_scaling"]
    if sc:
        out += ["", "### Cost vs the number of hypotheses", "",
                f"The first {DEFAULT_MODEL} session above (its recorded events) replayed "
                f"through {DEFAULT_MODEL} with other grids (collapsed engine): every "
                "`Engine.watch` "
                "(per-frame silence update), every `Engine.update` (press), and "
                "`InfoSelector.select` after every press and at regular state events. "
                "Habits: `one` = 1 silence x 1 mistake rate x the default's styles x 2 "
                "delays, `default` = 3 x 3 mistake rates, `wide` = 5 x 5.", "",
                "| sep step mm | habits | tasks | S (static) | watch µs median | p90 | "
                "update µs median | select µs median | p90 | select calls |",
                "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for r in sc:
            out.append(f"| {r['sep_step_mm']:g} | {r['habits']} ({r['n_habits']}) | "
                       f"{r['n_tasks']:,} | {r['n_static']:,} | {_us(r['watch_us_median'])} | "
                       f"{_us(r['watch_us_p90'])} | {_us(r['update_us_median'])} | "
                       f"{_us(r['select_us_median'])} | {_us(r['select_us_p90'])} | "
                       f"{r['select_calls']} |")
        gr = [r for r in rows if r["kind"] == "progress_growth"]
        if gr:
            out += ["", "Growth: time ∝ S^k, k fitted by least squares on the log-log "
                    "medians: over every grid; over the default-habit grids only (S grows "
                    "with the separation grid, the habit axes keep their shape); and over "
                    "the three largest S (there the habit grid changes too).", "",
                    "| call | k (all grids) | k (separation grid only) | k (three largest S) |",
                    "| --- | ---: | ---: | ---: |"]

            def k(x: float | None) -> str:
                return "" if x is None else f"{x:.2f}"
            out += [f"| {r['op']} | {k(r['exponent'])} | {k(r.get('exponent_sep'))} | "
                    f"{k(r['exponent_large'])} |" for r in gr]
    return [*out, ""]


def update_report_section(result: dict[str, Any], path: Path,
                          heading: str = PROGRESS_HEADING) -> Path:
    """Write one section (progress or camera) into an existing ``BENCHMARKS.md``, keeping
    the rest.

    Replaces the section from ``heading`` to the next ``## `` heading or the closing
    "Reproduce" line; without one, inserts it before that line (or at the end).
    """
    lines = path.read_text().splitlines() if path.exists() else ["# Benchmarks", ""]
    new = (camera_report_lines if heading == CAMERA_HEADING else progress_report_lines)(result)
    if heading in lines:
        i = lines.index(heading)
        j = next((k for k in range(i + 1, len(lines))
                  if lines[k].startswith("## ") or lines[k].startswith("Reproduce:")),
                 len(lines))
    else:
        i = j = next((k for k, x in enumerate(lines) if x.startswith("Reproduce:")),
                     len(lines))
    path.write_text("\n".join([*lines[:i], *new, *lines[j:]]) + "\n")
    return path


def main_bench(quick: bool, json_path: str | None, report: str | None) -> int:
    cfg = BenchConfig.quick() if quick else BenchConfig()
    result = run_benchmarks(cfg, log=lambda s: print(s, flush=True))
    if json_path:
        Path(json_path).write_text(json.dumps(result, indent=2) + "\n")
    if report:
        cmd = "bayesteach bench" + (" --quick" if quick else "")
        for p in write_report(result, Path(report), cmd):
            print(f"wrote {p}")
    return 0
