"""The ``bayesteach`` command line.

Exit status: 0 success, 2 bad input (a session file that breaks the format, a bad option),
with ``file:line: problem`` or ``parameter: problem`` on standard error and no traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Callable, Sequence
from typing import Any

from . import __version__

__all__ = ["main"]

log = logging.getLogger("bayesteach")


class UsageError(Exception):
    """Bad input from the user: reported on stderr, exit status 2."""


# ---- infer -----------------------------------------------------------------------------------
def _cols(d: dict[Any, float]) -> str:
    return " ".join(f"{v:5.3f}" for v in d.values())


def _print_table(report: Any, out: Any) -> None:
    """One line per signal: marginals of Mov and WRT, the signal's type, entropies."""
    first = next((s for s in report.signals if s.accepted), None)
    if first is None:
        print("no signal was accepted", file=out)
    else:
        mov = " ".join(f"{k:>5}" for k in first.marginals["mov"])
        wrt = " ".join(f"{k:>5}" for k in first.marginals["wrt"])
        w_mov, w_wrt = len(mov), len(wrt)
        print(f"{'':>6} {'':>8}  {'P(Mov)':<{w_mov}}  {'P(WRT)':<{w_wrt}}  "
              f"{'P(type of this signal)':<17}  {'entropy (bits)':>13}", file=out)
        print(f"{'signal':>6} {'t (s)':>8}  {mov}  {wrt}  {'final':>5} {'attn':>5} "
              f"{'dist':>5}  {'Mov':>6} {'WRT':>6}", file=out)
        for s in report.signals:
            if not s.accepted:
                print(f"{s.signal:>6} {s.t:8.2f}  rejected: {s.reason}", file=out)
                continue
            print(f"{s.signal:>6} {s.t:8.2f}  {_cols(s.marginals['mov'])}  "
                  f"{_cols(s.marginals['wrt'])}  {_cols(s.type)}  "
                  f"{s.entropy_bits['mov']:6.3f} {s.entropy_bits['wrt']:6.3f}", file=out)
    lt = report.learned
    d = "an unknown distance" if lt.distance_mm is None else f"{lt.distance_mm:.0f} mm"
    what = "the robot itself" if lt.mov == 0 else f"ball {lt.mov}"
    print(f"\nlearned: move {what} to {d} from ball {lt.wrt}, "
          f"{100 * lt.probability:.0f} % sure (P(Mov = {lt.mov}, WRT = {lt.wrt}) = "
          f"{lt.probability:.3f})", file=out)


def _engine_options(args: argparse.Namespace) -> dict[str, Any]:
    if args.engine == "particles":
        return {"n_particles": args.particles, "seed": args.seed}
    if args.particles is not None or args.seed is not None:
        raise UsageError("--particles and --seed apply to --engine particles only")
    return {}


def cmd_infer(args: argparse.Namespace) -> int:
    from .replay import infer_session
    from .session import read_session

    session = read_session(args.session)
    report = infer_session(session, args.model, args.engine,
                           engine_options=_engine_options(args))
    if args.json:
        json.dump(report.to_json(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        _print_table(report, sys.stdout)
    return 0


# ---- parser ----------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    from .inference import ENGINES
    from .models import MODELS

    p = argparse.ArgumentParser(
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
    inf.add_argument("--model", default="woodward2009", choices=sorted(MODELS))
    inf.add_argument("--engine", default="collapsed", choices=sorted(ENGINES))
    inf.add_argument("--particles", type=int, default=None, help="particle count (particles)")
    inf.add_argument("--seed", type=int, default=None, help="random seed (particles)")
    inf.add_argument("--json", action="store_true", help="print JSON instead of a table")
    inf.set_defaults(func=cmd_infer)

    for register in _EXTRA_COMMANDS:
        register(sub)
    return p


#: other subpackages add their commands here (``register(subparsers)``)
_EXTRA_COMMANDS: list[Callable[[Any], None]] = []


def main(argv: Sequence[str] | None = None) -> int:
    from .session import SessionFormatError

    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except SessionFormatError as exc:
        print(str(exc), file=sys.stderr)
    except (UsageError, ValueError, KeyError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"bayesteach {args.command}: {msg}", file=sys.stderr)
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{where}{exc.strerror or exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
