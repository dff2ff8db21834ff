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

Sessions for latency are synthetic and consistent (every signal accepted, so n is exact):
the robot holds ball 1 and wanders near ball 2, as in the 10,000-signal test. Sessions for
accuracy come from the simulator with the shaping teacher on random tasks. Medians and ratios
are measured side by side in this one process; the machine is noisy, so compare within a run.
"""

from __future__ import annotations

import json
import math
import platform
import time
import tracemalloc
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .inference import ENGINES, Engine, InconsistentEvidence, MemoryCapExceeded
from .models import Woodward2009
from .snapshot import Snapshot

__all__ = ["BenchConfig", "run_benchmarks", "write_report", "holding_session"]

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

    @classmethod
    def quick(cls) -> BenchConfig:
        return cls(enumerate_max_n=9, collapsed_ns=(1, 2, 5, 9, 100, 1000),
                   particle_counts=(100, 2000), particle_ns=(10, 100),
                   accuracy_counts=(300, 2000), accuracy_sessions=3, repeats=3)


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


def machine() -> dict[str, Any]:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    import scipy

    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__,
            "platform": platform.platform()}


def run_benchmarks(cfg: BenchConfig, log: Callable[[str], None] = print) -> dict[str, Any]:
    t0 = time.perf_counter()
    rows = latency_rows(cfg, log)
    rows.append(physics_row(log))
    acc, sim = accuracy_rows(cfg, log)
    rows += acc
    rows.append(sim)
    return {"machine": machine(), "config": cfg.__dict__, "rows": rows,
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
           "", "## Update latency", "",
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
    out += ["## Simulator", ""]
    if phys:
        out.append(f"- physics + controller: {phys['steps_per_s']:,.0f} steps/s "
                   f"({phys['simulated_s_per_wall_s']:,.0f}x real time)")
    if sim:
        out.append(f"- whole teaching sessions (teacher, robot, posterior): "
                   f"{sim['simulated_s_per_wall_s']:,.0f}x real time, "
                   f"{sim['sessions_per_minute']:,.1f} sessions per minute")
    out += ["", f"Reproduce: `{command}` (JSON rows with `--json FILE`)."]
    path.write_text("\n".join(out) + "\n")
    written.append(path)
    return written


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
