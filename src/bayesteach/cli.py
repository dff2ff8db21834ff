"""The ``bayesteach`` command line.

Exit status: 0 success, 2 bad input (a session file that breaks the format, a bad option,
an engine's memory cap), with one line ``file:line: problem`` or ``command: parameter:
problem`` on standard error and no traceback (``-v`` logs it); 1 an internal error (one line
too; ``-v`` shows the traceback).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from . import __version__

__all__ = ["main"]

log = logging.getLogger("bayesteach")


class UsageError(Exception):
    """Bad input from the user: reported on stderr, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``prog: error: ...``), exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse ``type``: an integer in ``lo..hi`` (written as digits)."""
    def parse(text: str) -> int:
        try:
            value = int(text.strip().replace("_", ""), 10)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected an integer in {lo:,}..{hi:,}, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be in {lo:,}..{hi:,}, got {value:,}")
        return value
    parse.__name__ = "integer"
    return parse


def real_in(lo: float, hi: float, *, open_lo: bool = False) -> Callable[[str], float]:
    """An argparse ``type``: a finite number in ``[lo, hi]`` (``(lo, hi]`` with open_lo)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        low_ok = value > lo if open_lo else value >= lo
        if not (low_ok and value <= hi):   # NaN fails both
            span = f"{'(' if open_lo else '['}{lo:g}, {hi:g}]"
            raise argparse.ArgumentTypeError(f"must be a number in {span}, got {text!r}")
        return value
    parse.__name__ = "number"
    return parse


#: bounds of the options (issue 12): seeds as NumPy takes them, particles below the
#: particle engine's memory cap is checked by the engine itself (naming its estimate)
MAX_SEED = 2**63 - 1
MAX_PARTICLES = 10**12
#: the longest separation a task can ask for: a room is at most 100 m (session.py, "Bounds")
MAX_DISTANCE_MM = 100_000.0


# ---- infer -----------------------------------------------------------------------------------
def _cols(d: dict[Any, float]) -> str:
    return " ".join(f"{v:5.3f}" for v in d.values())


#: short column names of variables and press types in the infer table
_SHORT = {"mov": "Mov", "wrt": "WRT", "separation": "sep", "attention": "attn",
          "distance": "dist", "mistake": "mist", "facing": "face", "progress": "prog",
          "capture": "capt", "target": "targ", "repeat": "rep"}
#: variables with more values than this get "most probable value, its probability"
_MAX_COLUMNS = 6


def _print_table(report: Any, out: Any) -> None:
    """One line per signal: the task variables' marginals, the signal's type, entropies."""
    model = report.posterior.model
    first = next((s for s in report.signals if s.accepted), None)
    if first is None:
        print("no signal was accepted", file=out)
    else:
        names = [n for n in getattr(model, "task_names", model.static_names)
                 if n in first.marginals]
        wide = {n: len(first.marginals[n]) > _MAX_COLUMNS for n in names}

        def block(n: str, m: dict | None = None) -> str:
            if m is None:        # the header: the values
                return ("  best   p" if wide[n] else
                        " ".join(f"{k:>5}" for k in first.marginals[n]))
            if wide[n]:
                k = max(m, key=m.get)
                return f"{k:>6} {m[k]:5.3f}"[-len(block(n)):].rjust(len(block(n)))
            return _cols(m)

        head = "  ".join(f"{'P(' + _SHORT.get(n, n) + ')':<{len(block(n))}}" for n in names)
        types = " ".join(f"{_SHORT.get(t, t)[:5]:>5}" for t in model.type_names)
        print(f"{'':>6} {'':>8}  {head}  {'P(type of this signal)':<{max(17, len(types))}}  "
              f"{'entropy (bits)':>13}", file=out)
        print(f"{'signal':>6} {'t (s)':>8}  {'  '.join(block(n) for n in names)}  {types}  "
              f"{' '.join(f'{_SHORT.get(n, n):>6}' for n in names)}", file=out)
        for s in report.signals:
            if not s.accepted:
                print(f"{s.signal:>6} {s.t:8.2f}  rejected: {s.reason}", file=out)
                continue
            cols = "  ".join(block(n, s.marginals[n]) for n in names)
            ent = " ".join(f"{s.entropy_bits[n]:6.3f}" for n in names)
            print(f"{s.signal:>6} {s.t:8.2f}  {cols}  {_cols(s.type)}  {ent}", file=out)
    lt = report.learned
    describe = getattr(model, "describe", None)
    words = describe(lt) if describe is not None else f"move {lt.mov} to {lt.distance_mm}"
    print(f"\nlearned: {words}, {100 * lt.probability:.0f} % sure "
          f"(P(Mov = {lt.mov}, WRT = {lt.wrt}) = {lt.probability:.3f})", file=out)


def _engine_options(args: argparse.Namespace) -> dict[str, Any]:
    """The engine's options for ``infer``, which reports marginals and never samples."""
    if args.engine == "particles":
        return {"n_particles": args.particles, "seed": args.seed}
    if args.particles is not None or args.seed is not None:
        raise UsageError("--particles and --seed apply to --engine particles only")
    if args.engine == "collapsed":
        # no type histories to keep: memory stays flat (progress: 2 MB, not 1.4 MB a press)
        return {"keep_type_history": False}
    return {}


def _lookup(registry: Any, value: str, option: str) -> Any:
    """``registry[value]`` (a registered name or an import path); a bad value is a usage
    error naming the option."""
    try:
        return registry[value]
    except KeyError as exc:
        raise UsageError(f"{option}: {exc.args[0]}") from exc


def _check_model(args: argparse.Namespace) -> None:
    from .models import MODELS

    _lookup(MODELS, args.model, "--model")


def _check_balls(model: str, session: Any, path: str) -> Any:
    """The model built for the header's ball count, else ``path:1: problem``."""
    from .replay import make_model
    from .session import SessionFormatError

    try:
        return make_model(model, session.header.n_balls)
    except (ValueError, TypeError) as exc:
        raise SessionFormatError(
            path, 1, f"the header lists {session.header.n_balls} ball(s), which model "
                     f"{model!r} cannot take: {exc}") from None


def cmd_infer(args: argparse.Namespace) -> int:
    from .replay import infer_session, recorded_model
    from .session import read_session

    if args.model is not None:
        _check_model(args)
    session = read_session(args.session)
    if args.model is None:
        args.model = recorded_model(session)
        _check_model(args)
    model = _check_balls(args.model, session, args.session)
    report = infer_session(session, args.model, args.engine,
                           engine_options=_engine_options(args), model=model)
    if args.json:
        json.dump(report.to_json(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        _print_table(report, sys.stdout)
    return 0


# ---- simulate / demo -------------------------------------------------------------------------
def _open_store(args: argparse.Namespace) -> Any:
    from .store import Store, default_db_path

    if getattr(args, "no_store", False):
        return None
    return Store(args.db if args.db else default_db_path())


def _teacher_factory(args: argparse.Namespace) -> Callable[..., Any]:
    """Check ``--model`` and ``--teacher``; the teacher's factory ``(task, rng)``."""
    from .teaching import TEACHERS

    _check_model(args)
    return _lookup(TEACHERS, args.teacher, "--teacher")


def _simulate(args: argparse.Namespace, *, on_signal: Callable | None = None,
              world: Any = None) -> Any:
    from .teaching import StoreSink, Task, simulate
    from .world.physics import WorldParams

    make_teacher = _teacher_factory(args)
    wp = WorldParams(n_balls=args.balls)
    task = Task(mov=args.mov, wrt=args.wrt, distance_mm=args.distance)
    if task.mov > wp.n_balls or task.wrt > wp.n_balls:
        raise UsageError(f"--mov/--wrt must name balls 0..{wp.n_balls} / 1..{wp.n_balls}")
    teacher = make_teacher(task, np.random.default_rng([args.seed, 1]))
    store = _open_store(args)
    sink = StoreSink(store) if store is not None else None
    try:
        result = simulate(task, teacher, args.seed, world_params=wp, world=world,
                          model=args.model, engine=args.engine, sink=sink,
                          on_signal=on_signal)
    finally:
        if store is not None:
            store.close()
    if sink is not None:
        result.extra["session_id"] = sink.session_id
    return result


def cmd_simulate(args: argparse.Namespace) -> int:
    from .outputs import output_target
    from .session import write_session

    output_target(args.out)     # a directory (or a block device) fails before the run
    result = _simulate(args)
    write_session(result.session, args.out)
    if args.json:
        json.dump(result.summary(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        _print_summary(result, sys.stdout)
        print(f"session written to {args.out}", file=sys.stdout)
    return 0


def _print_summary(result: Any, out: Any) -> None:
    s = result.summary()
    lt, tr, ex = s["learned"], s["truth"], s["execution"]
    d = "?" if lt["distance_mm"] is None else f"{lt['distance_mm']:.0f} mm"
    print(f"truth:    move {tr['mov']} to {tr['distance_mm']:.0f} mm from {tr['wrt']}", file=out)
    print(f"learned:  move {lt['mov']} to {d} from {lt['wrt']} "
          f"({100 * lt['probability']:.0f} % sure) after {s['signals']} rewards in "
          f"{s['teaching_time_s']:.0f} s of teaching", file=out)
    if ex["separation_mm"] is not None:
        err = "" if ex["error_mm"] is None else f", error {ex['error_mm']:.0f} mm"
        print(f"executed: separation {ex['separation_mm']:.0f} mm ({ex['status']}{err})",
              file=out)
    else:
        print(f"executed: {ex['status']}", file=out)


#: the models the demo teaches side by side: the paper's, then the project's default
DEMO_MODELS = ("woodward2009", "progress-rest")


def _demo_run(args: argparse.Namespace, model: str, out: Any, world: Any) -> dict[str, Any]:
    """One model taught the demo's task: files and figures in ``out``, its summary."""
    from .replay import infer_session, make_model
    from .session import write_session
    from .teaching.progress import LiveProgress
    from .viz import save_figures
    from .viz.belief import belief_history

    run = argparse.Namespace(**{**vars(args), "model": model})
    readout = make_model(model, args.balls)
    with LiveProgress(n_balls=args.balls, model=readout, enabled=not args.quiet,
                      title=f"{model}: the robot's belief after each reward") as live:
        result = _simulate(run, on_signal=live.update, world=world)
    out.mkdir(parents=True, exist_ok=True)
    session_path = out / "session.jsonl"
    write_session(result.session, session_path)
    write_session(result.execution.session, out / "execution.jsonl")
    report = infer_session(result.session, model, args.engine)
    history = belief_history(result.session, model, args.engine)
    figures = save_figures(out, result.session, report, result.execution.session,
                           history=history)
    lt, truth = result.learned, result.truth
    summary = {**result.summary(), "model": model,
               "selector": result.session.header.meta.get("selector"),
               "described": readout.describe(lt), "confident": lt.confident,
               "correct_pair": (lt.mov, lt.wrt) == (truth.mov, truth.wrt),
               "session_file": str(session_path),
               "execution_file": str(out / "execution.jsonl"),
               "figures": {k: str(v) for k, v in figures.items()},
               "wall_time_s": result.wall_time_s,
               "speedup_vs_real_time": result.teaching_time_s / max(result.wall_time_s, 1e-9)}
    if "session_id" in result.extra:
        summary["session_id"] = result.extra["session_id"]
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return {"summary": summary, "history": history}


def _print_demo_table(truth: Any, runs: dict[str, dict[str, Any]], out: Any) -> None:
    """The runs side by side: one column per model."""
    from .models import describe_task

    rows: list[tuple[str, ...]] = [("", *runs)]
    cells = {
        "learned": lambda s: s["described"],
        "right pair": lambda s: "yes" if s["correct_pair"] else "no",
        "separation": lambda s: ("?" if s["learned"]["distance_mm"] is None else
                                 f"{s['learned']['distance_mm']:.0f} mm (true "
                                 f"{truth.distance_mm:.0f})"),
        "P(pair)": lambda s: f"{s['learned']['probability']:.2f}"
                             + (", sure" if s["confident"] else ""),
        "presses": lambda s: str(s["signals"]),
        "teaching time": lambda s: f"{s['teaching_time_s']:.0f} s",
        "execution": lambda s: (s["execution"]["status"] if s["execution"]["error_mm"] is None
                                else f"{s['execution']['status']}, error "
                                     f"{s['execution']['error_mm']:.0f} mm"),
        "wall time": lambda s: f"{s['wall_time_s']:.1f} s",
    }
    for label, cell in cells.items():
        rows.append((label, *[cell(r["summary"]) for r in runs.values()]))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    print(f"task: {describe_task(truth.mov, truth.wrt, truth.distance_mm)}", file=out)
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip(), file=out)


def cmd_demo(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .teaching import Task
    from .viz.belief import comparison_figure
    from .world.physics import WorldParams, initial

    models = DEMO_MODELS if args.model is None else (args.model,)
    for model in models:  # a bad --model or --teacher fails before anything is written
        _teacher_factory(argparse.Namespace(**{**vars(args), "model": model}))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # the paper's room: the robot starts at (1300, 1400) mm (Fig. 3)
    world = initial(WorldParams(n_balls=args.balls), None, robot=[1300.0, 1400.0, 0.0],
                    balls=PAPER_BALLS[: args.balls]) if args.balls == 3 else None
    truth = Task(mov=args.mov, wrt=args.wrt, distance_mm=args.distance)
    runs = {m: _demo_run(args, m, out / _safe_dir(m), world) for m in models}
    written = [str(out / _safe_dir(m)) + "/" for m in models]
    comparison = out / "comparison.png"
    fig = comparison_figure({m: r["history"] for m, r in runs.items()}, truth)
    fig.savefig(comparison, dpi=120, format="png")
    summary = {"truth": {"mov": truth.mov, "wrt": truth.wrt,
                         "distance_mm": truth.distance_mm},
               "seed": args.seed, "teacher": args.teacher, "models": list(models),
               "runs": {m: r["summary"] for m, r in runs.items()},
               "comparison_figure": str(comparison)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    _print_demo_table(truth, runs, sys.stdout)
    print(f"wrote {', '.join(written)} (session, execution, figures, summary.json each), "
          f"{comparison} and {out / 'summary.json'}")
    if "woodward2009" in models:
        print("note: with the paper's model a simulated shaping session learns the right ball "
              "pair about a third of the time (EVALUATION.md; the failure modes are in the "
              "README)")
    return 0


def _safe_dir(model: str) -> str:
    """A model's output directory name (an import path's ``:`` and ``.`` made safe)."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in model)


#: the demo's room (mm): ball 1 to be moved to a foot from ball 2, as in the paper
PAPER_BALLS = [[700.0, 2000.0], [2300.0, 1000.0], [1550.0, 2550.0]]


# ---- sessions ------------------------------------------------------------------------------
def cmd_sessions(args: argparse.Namespace) -> int:
    store = _open_store(args)
    try:
        if args.action == "list":
            rows = store.list()
            if not rows:
                print(f"no sessions in {store.path}")
            for r in rows:
                task = r.meta.get("task", {})
                what = (f"task {task.get('mov')}->{task.get('wrt')} @ "
                        f"{task.get('distance_mm')} mm" if task else "")
                print(f"{r.id:>5}  {r.created}  {r.source:<10} {r.n_signals:>4} signals  "
                      f"{r.duration_s:8.1f} s  {'ended' if r.ended else 'open ':<5}  "
                      f"{r.meta.get('teacher', '')} {what}".rstrip())
        elif args.action == "show":
            if args.id is None:
                raise UsageError("sessions show needs a session ID")
            for line in _session_lines(store.get(args.id)):
                print(line)
        else:
            if args.id is None or args.out is None:
                raise UsageError("sessions export needs a session ID and --out FILE")
            from .outputs import output_target

            output_target(args.out)
            store.export(args.id, args.out)
            print(f"session {args.id} written to {args.out}")
    finally:
        store.close()
    return 0


def _session_lines(session: Any) -> list[str]:
    from .session import session_lines

    return session_lines(session)


# ---- parser ----------------------------------------------------------------------------------
def _add_model_arg(q: argparse.ArgumentParser, *, recorded: bool = False) -> None:
    from .models import DEFAULT_MODEL, MODELS
    from .replay import LEGACY_MODEL

    default = (f"the model recorded in the session, else {LEGACY_MODEL}" if recorded
               else DEFAULT_MODEL)
    # no choices=: an import path names a model outside the project
    q.add_argument("--model", default=None if recorded else DEFAULT_MODEL, metavar="NAME",
                   help=f"a registered model ({', '.join(sorted(MODELS))}) or an import path "
                        f"package.module:Name (default: {default})")


def build_parser() -> argparse.ArgumentParser:
    from .inference import ENGINES
    from .session import MAX_BALLS

    p = _Parser(
        prog="bayesteach",
        description="Teach a robot a task with ambiguous reinforcement, read by Bayesian "
                    "inference (Woodward & Wood, 2009).")
    p.add_argument("--version", action="version", version=f"bayesteach {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    inf = sub.add_parser("infer", help="posterior after every signal of a session file",
                         description="Read a session file and print the posterior after "
                                     "every signal, as a table or as JSON (infer-json.md).")
    inf.add_argument("session", help="session file (JSON Lines, session-format.md)")
    _add_model_arg(inf, recorded=True)
    inf.add_argument("--engine", default="collapsed", choices=sorted(ENGINES))
    inf.add_argument("--particles", type=int_in(1, MAX_PARTICLES), default=None,
                     help="particle count (particles; the engine refuses a count over its "
                          "memory cap)")
    inf.add_argument("--seed", type=int_in(0, MAX_SEED), default=None,
                     help="random seed (particles)")
    inf.add_argument("--json", action="store_true", help="print JSON instead of a table")
    inf.set_defaults(func=cmd_infer)

    def add_task_args(q: argparse.ArgumentParser, *, mov: int | None, wrt: int | None,
                      distance: float | None) -> None:
        from .teaching import TEACHERS

        q.add_argument("--mov", type=int_in(0, MAX_BALLS), default=mov,
                       required=mov is None, help="the ball to move (0: the robot itself)")
        q.add_argument("--wrt", type=int_in(1, MAX_BALLS), default=wrt,
                       required=wrt is None, help="the ball it is moved with respect to")
        q.add_argument("--distance", type=real_in(0.0, MAX_DISTANCE_MM, open_lo=True),
                       default=distance, required=distance is None,
                       help="the separation to teach, mm")
        q.add_argument("--teacher", default="shaping", metavar="NAME",
                       help=f"a registered teacher ({', '.join(sorted(TEACHERS))}) or an "
                            "import path package.module:Name, called as factory(task, rng) "
                            "(default: shaping)")
        _add_model_arg(q)
        q.add_argument("--seed", type=int_in(0, MAX_SEED), default=3)
        q.add_argument("--balls", type=int_in(2, MAX_BALLS), default=3,
                       help=f"number of balls (2..{MAX_BALLS}, the session format's limit)")
        q.add_argument("--engine", default="collapsed", choices=sorted(ENGINES))
        q.add_argument("--db", default=None, help="session store (default: user data dir)")
        q.add_argument("--no-store", action="store_true", help="do not save to the store")

    sim = sub.add_parser("simulate", help="one teaching session with a simulated teacher",
                         description="Simulate a teaching session (a simulated teacher and "
                                     "the robot acting on its posterior), write its session "
                                     "file, then execute the learned task.")
    add_task_args(sim, mov=None, wrt=None, distance=None)
    sim.add_argument("--out", required=True, help="session file to write (JSON Lines)")
    sim.add_argument("--json", action="store_true", help="print a JSON summary")
    sim.set_defaults(func=cmd_simulate)

    demo = sub.add_parser("demo", help="the paper's demonstration, with figures",
                          description="Teach the paper's task (ball 1 to one foot, 305 mm, "
                                      "from ball 2) in the paper's room with the shaping "
                                      "teacher, to the paper's model and to the default "
                                      "model side by side; show progress; write each "
                                      "session, its figures, a comparison and a summary.")
    add_task_args(demo, mov=1, wrt=2, distance=305.0)
    for action in demo._actions:  # the demo teaches both models unless told one
        if action.dest == "model":
            action.default = None
            action.help = (f"teach only this model: a registered one or an import path "
                           f"package.module:Name (default: both {' and '.join(DEMO_MODELS)}, "
                           f"side by side)")
    demo.add_argument("--out", default="out", help="output directory (default: out/)")
    demo.add_argument("--quiet", action="store_true", help="no live progress display")
    demo.set_defaults(func=cmd_demo)

    ben = sub.add_parser("bench", help="measure every engine side by side",
                         description="Update latency and memory of every engine, particle "
                                     "filter accuracy, simulator speed: one run, JSON rows.")
    ben.add_argument("--quick", action="store_true", help="a small, fast version")
    ben.add_argument("--json", dest="json_path", metavar="FILE", help="write the JSON rows")
    ben.add_argument("--report", metavar="FILE", help="write a Markdown report (BENCHMARKS.md)")
    ben.set_defaults(func=lambda a: __import__("bayesteach.benchmark", fromlist=["x"])
                     .main_bench(a.quick, a.json_path, a.report))

    ses = sub.add_parser("sessions", help="list, show or export stored sessions")
    ses.add_argument("action", choices=["list", "show", "export"])
    ses.add_argument("id", nargs="?", type=int_in(1, 2**63 - 1),
                     help="session ID (show, export)")
    ses.add_argument("--out", help="file to export to")
    ses.add_argument("--db", default=None, help="session store (default: user data dir)")
    ses.set_defaults(func=cmd_sessions)

    for register in _EXTRA_COMMANDS:
        register(sub)
    return p


from .camera.cli import register as _register_track  # noqa: E402
from .compare import register as _register_compare  # noqa: E402
from .evaluation import register as _register_evaluate  # noqa: E402
from .web.cli import register as _register_serve  # noqa: E402

#: other subpackages add their commands here (``register(subparsers)``)
_EXTRA_COMMANDS: list[Callable[[Any], None]] = [_register_serve, _register_evaluate,
                                                 _register_compare, _register_track]


def main(argv: Sequence[str] | None = None) -> int:
    from .inference import MemoryCapExceeded
    from .session import SessionFormatError
    from .store import StoreError

    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except (SessionFormatError, StoreError) as exc:
        print(str(exc), file=sys.stderr)
    except (UsageError, ValueError, KeyError, MemoryCapExceeded, OverflowError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"bayesteach {args.command}: {_one_line(msg)}", file=sys.stderr)
        log.info("details", exc_info=True)  # -v shows where it came from
    except BrokenPipeError:
        # the reader went away (e.g. `| head`): not an error; silence the final flush
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{where}{exc.strerror or exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except (MemoryError, RecursionError) as exc:
        print(f"bayesteach {args.command}: out of resources: {type(exc).__name__} "
              f"{_one_line(exc)}".rstrip(), file=sys.stderr)
        log.info("details", exc_info=True)
    except Exception as exc:  # a bug: still one line; -v shows the traceback
        print(f"bayesteach {args.command}: internal error: {type(exc).__name__}: "
              f"{_one_line(exc)} (run with -v for the traceback)", file=sys.stderr)
        log.info("details", exc_info=True)
        return 1
    return 2


def _one_line(msg: object) -> str:
    """``msg`` as one line (a multi-line message joined with ``"; "``)."""
    return "; ".join(part.strip() for part in str(msg).splitlines() if part.strip())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
