"""``bayesteach compare``: two evaluation runs of the same grid, episode by episode.

``evaluate`` draws episode *e*'s task, start layout and teacher stream from the root seed
alone, so two runs with the same ``--seed`` (two versions of the code, two settings of a
model, two models) face the same episodes. Compared episode by episode, most of the noise
of two success rates cancels: what is left is the episodes that changed outcome. Under no
difference between the runs, such an episode is as likely to have been gained as lost, so
the *p*-value of the exact two-sided sign test on them (McNemar's test) says how often a
split at least that uneven comes by chance. A system whose sessions are chaotic (one
different press, and the rest of the session differs) changes the outcome of many
episodes under any change: read the gains and losses, not the two rates.

For every arm and teacher in both runs (or one arm of each, ``--arms BASE,NEW``), a row
has: the paired episodes, the successes in each run, the episodes gained and lost, the
sign test's *p*, the (Mov, WRT) right in each, and why the others failed, in five classes
(:func:`failure_class`): the wrong Mov, the wrong WRT, the separation 50-200 mm off, more
than 200 mm off, no answer (or, with the pair right, no separation). A row ``all
teachers`` per arm sums the teachers. ``--episodes`` lists the episodes that changed
outcome (:func:`changed_episodes`), the ones to rerun and look at.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from scipy.stats import binomtest

__all__ = ["FAILURES", "changed_episodes", "compare_runs", "episodes_table", "failure_class",
           "load_run", "report", "sign_test_p"]

#: why an episode failed (:func:`failure_class`), in report order
FAILURES = ("Mov", "WRT", "separation 50-200 mm off", "separation > 200 mm off",
            "no answer")
_TASK_FIELDS = ("mov", "wrt", "distance_mm")


def load_run(path: str | Path, what: str) -> dict[tuple[str, str, int], dict[str, Any]]:
    """The episodes of an ``evaluate --json`` file by ``(arm, teacher, episode)``.

    ``what`` names the file in errors (``BASE``, ``NEW``).

    Raises
    ------
    ValueError
        One line naming ``what``, the file and what is wrong: not JSON, not an
        ``evaluate --json`` file, an episode missing a field, an episode twice.
    OSError
        The file cannot be read.
    """
    from .evaluation import _json_file

    where = f"{what} {path}"
    data = _json_file(str(path), what)
    if not isinstance(data, dict) or not isinstance(data.get("episodes"), list):
        raise ValueError(f"{where}: not an 'evaluate --json' file (expected an object with "
                         "'episodes')")
    out: dict[tuple[str, str, int], dict[str, Any]] = {}
    for i, rec in enumerate(data["episodes"]):
        if not isinstance(rec, dict):
            raise ValueError(f"{where}: episodes[{i}] is not an object")
        for key, kind in (("algorithm", str), ("teacher", str), ("episode", int),
                          ("task", dict), ("success", bool), ("pair_correct", bool)):
            if not isinstance(rec.get(key), kind) or (kind is int and isinstance(
                    rec.get(key), bool)):
                raise ValueError(f"{where}: episodes[{i}].{key} is missing or not a "
                                 f"{kind.__name__}")
        task = rec["task"]
        for key in _TASK_FIELDS:
            if not isinstance(task.get(key), int | float) or isinstance(task.get(key), bool):
                raise ValueError(f"{where}: episodes[{i}].task.{key} is missing or not a "
                                 "number")
        learned = rec.get("learned")
        if learned is not None and (not isinstance(learned, dict) or not all(
                isinstance(learned.get(k), int | float) for k in ("mov", "wrt"))
                or not isinstance(learned.get("distance_mm"), int | float | None)):
            raise ValueError(f"{where}: episodes[{i}].learned must be null or have mov, wrt "
                             "and distance_mm (a number or null)")
        key = (rec["algorithm"], rec["teacher"], rec["episode"])
        if key in out:
            raise ValueError(f"{where}: episodes[{i}] repeats episode {key[2]} of "
                             f"{key[0]} under {key[1]}")
        out[key] = rec
    return out


def failure_class(rec: dict[str, Any]) -> str | None:
    """Why an episode failed (one of :data:`FAILURES`), None when it succeeded.

    The first that applies: no answer, the wrong Mov, the wrong WRT, no separation (the
    counting baseline learns none), the separation more than 200 mm off, else 50-200 mm
    off (success needs it within 50 mm)."""
    if rec["success"]:
        return None
    task, got = rec["task"], rec.get("learned")
    if got is None:
        return "no answer"
    if got["mov"] != task["mov"]:
        return "Mov"
    if got["wrt"] != task["wrt"]:
        return "WRT"
    if got.get("distance_mm") is None:
        return "no answer"
    off = abs(float(got["distance_mm"]) - float(task["distance_mm"]))
    return "separation > 200 mm off" if off > 200.0 else "separation 50-200 mm off"


def sign_test_p(gained: int, lost: int) -> float:
    """The exact two-sided sign test on the episodes that changed outcome: the probability,
    under no difference (each as likely gained as lost), of a split at least as uneven;
    1.0 when none changed."""
    n = gained + lost
    return 1.0 if n == 0 else float(binomtest(gained, n, 0.5).pvalue)


def compare_runs(base: dict[tuple[str, str, int], dict[str, Any]],
                 new: dict[tuple[str, str, int], dict[str, Any]],
                 arms: tuple[str, str] | None = None) -> list[dict[str, Any]]:
    """Rows per arm and teacher, then ``all teachers`` per arm (module docstring).

    ``arms``: pair ``base``'s arm ``arms[0]`` with ``new``'s ``arms[1]``; by default every
    arm found in both with itself.

    Raises
    ------
    ValueError
        No episode in common, an arm of ``arms`` missing, or a paired episode with another
        task in the two runs (they were not run with the same seed).
    """
    if arms is None:
        pairs = sorted({k[0] for k in base} & {k[0] for k in new})
        pairs_ = [(a, a) for a in pairs]
    else:
        for arm, run, what in ((arms[0], base, "BASE"), (arms[1], new, "NEW")):
            if not any(k[0] == arm for k in run):
                found = ", ".join(sorted({k[0] for k in run}))
                raise ValueError(f"--arms: {what} has no arm {arm!r} (it has {found})")
        pairs_ = [arms]
    rows: list[dict[str, Any]] = []
    for arm_b, arm_n in pairs_:
        keys = sorted((t, e) for a, t, e in base if a == arm_b and (arm_n, t, e) in new)
        # the teachers in the order the base run has them
        teachers = [t for t in dict.fromkeys(t for a, t, _ in base if a == arm_b)
                    if any(k[0] == t for k in keys)]
        per_arm: list[dict[str, Any]] = []
        for teacher in teachers:
            recs = [(base[(arm_b, teacher, e)], new[(arm_n, teacher, e)])
                    for t, e in keys if t == teacher]
            for b, n in recs:
                if any(not _same(b["task"][f], n["task"][f]) for f in _TASK_FIELDS):
                    raise ValueError(
                        f"episode {b['episode']} of {teacher} has another task in the two "
                        f"runs ({_task(b)} vs {_task(n)}): run both with the same --seed")
            per_arm.append(_row(arm_b, arm_n, teacher, recs))
        if per_arm:
            rows += per_arm
            rows.append(_total(arm_b, arm_n, per_arm))
    if not rows:
        raise ValueError("the two runs have no episode in common (same arms, teachers and "
                         "episode numbers)")
    return rows


def _same(a: float, b: float) -> bool:
    return abs(float(a) - float(b)) <= 1e-9 * max(1.0, abs(float(a)))


def _task(rec: dict[str, Any]) -> str:
    t = rec["task"]
    return f"Mov {t['mov']}, WRT {t['wrt']}, {float(t['distance_mm']):.1f} mm"


def _row(arm_b: str, arm_n: str, teacher: str,
         recs: list[tuple[dict[str, Any], dict[str, Any]]]) -> dict[str, Any]:
    gained = sum(n["success"] and not b["success"] for b, n in recs)
    lost = sum(b["success"] and not n["success"] for b, n in recs)
    return {
        "arm_base": arm_b, "arm_new": arm_n, "teacher": teacher, "episodes": len(recs),
        "success_base": sum(b["success"] for b, _ in recs),
        "success_new": sum(n["success"] for _, n in recs),
        "gained": gained, "lost": lost, "p_value": sign_test_p(gained, lost),
        "pair_base": sum(b["pair_correct"] for b, _ in recs),
        "pair_new": sum(n["pair_correct"] for _, n in recs),
        "failures_base": _classes(b for b, _ in recs),
        "failures_new": _classes(n for _, n in recs),
    }


def _classes(recs: Any) -> dict[str, int]:
    c = Counter(failure_class(r) for r in recs)
    return {k: c.get(k, 0) for k in FAILURES}


def _total(arm_b: str, arm_n: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {"arm_base": arm_b, "arm_new": arm_n, "teacher": "all teachers"}
    for k in ("episodes", "success_base", "success_new", "gained", "lost", "pair_base",
              "pair_new"):
        out[k] = sum(r[k] for r in rows)
    out["p_value"] = sign_test_p(out["gained"], out["lost"])
    for k in ("failures_base", "failures_new"):
        out[k] = {c: sum(r[k][c] for r in rows) for c in FAILURES}
    return out


def changed_episodes(base: dict[tuple[str, str, int], dict[str, Any]],
                     new: dict[tuple[str, str, int], dict[str, Any]],
                     arms: tuple[str, str] | None = None) -> list[dict[str, Any]]:
    """The paired episodes that changed outcome, gained first, each with its truth and the
    two answers: the ones to look at (``evaluate --episode N --sessions DIR`` reruns one as
    the run had it)."""
    out = []
    for (arm, teacher, episode), b in base.items():
        arm_n = arm if arms is None else arms[1]
        if arms is not None and arm != arms[0]:
            continue
        n = new.get((arm_n, teacher, episode))
        if n is None or n["success"] == b["success"]:
            continue
        out.append({"arm_base": arm, "arm_new": arm_n, "teacher": teacher,
                    "episode": episode, "change": "gained" if n["success"] else "lost",
                    "task": b["task"], "learned_base": b.get("learned"),
                    "learned_new": n.get("learned"),
                    "failure_base": failure_class(b), "failure_new": failure_class(n)})
    out.sort(key=lambda r: (r["change"] != "gained", r["teacher"], r["episode"]))
    return out


def _arm_label(row: dict[str, Any]) -> str:
    """The arm of a row as the tables show it: one name, or ``base -> new`` (``--arms``)."""
    a, b = row["arm_base"], row["arm_new"]
    return a if a == b else f"{a} -> {b}"


def _answer(learned: dict[str, Any] | None) -> str:
    if learned is None:
        return "none"
    d = learned.get("distance_mm")
    return f"({learned['mov']}, {learned['wrt']}, " + \
        ("no separation)" if d is None else f"{float(d):.0f} mm)")


def episodes_table(changed: Sequence[dict[str, Any]]) -> str:
    """:func:`changed_episodes` as Markdown."""
    lines = ["| change | arm | teacher | episode | truth | base's answer | new answer |",
             "|---|---|---|---:|---|---|---|"]
    for r in changed:
        arm = _arm_label(r)
        t = r["task"]
        lines.append(f"| {r['change']} | {arm} | {r['teacher']} | {r['episode']} | "
                     f"({t['mov']}, {t['wrt']}, {float(t['distance_mm']):.0f} mm) | "
                     f"{_answer(r['learned_base'])} | {_answer(r['learned_new'])} |")
    return "\n".join(lines) + "\n"


def report(rows: Sequence[dict[str, Any]], base: str, new: str) -> str:
    """The rows as Markdown: one table of outcomes, one of failure classes."""
    lines = [f"# Paired comparison: {base} (base) and {new} (new)", "",
             "Episodes paired by arm, teacher and episode number (the same task, start "
             "layout and teacher stream); *p*: the exact two-sided sign test on the "
             "episodes gained and lost (`bayesteach compare`).", "",
             "| arm | teacher | episodes | success: base | new | gained | lost | p | "
             "(Mov, WRT) right: base | new |",
             "|" + "|".join(["---"] * 2 + ["---:"] * 8) + "|"]
    for r in rows:
        arm = _arm_label(r)
        bold = "**" if r["teacher"] == "all teachers" else ""
        lines.append(
            f"| {arm} | {bold}{r['teacher']}{bold} | {r['episodes']} | {r['success_base']} | "
            f"{r['success_new']} | +{r['gained']} | -{r['lost']} | {r['p_value']:.3g} | "
            f"{r['pair_base']} | {r['pair_new']} |")
    lines += ["", "Why the other episodes failed (base / new): the first of the wrong Mov, "
              "the wrong WRT, no answer or no separation, the separation more than 200 mm "
              "off, else 50-200 mm off.", "",
              "| arm | teacher | " + " | ".join(FAILURES) + " |",
              "|" + "|".join(["---"] * 2 + ["---:"] * len(FAILURES)) + "|"]
    for r in rows:
        arm = _arm_label(r)
        cells = " | ".join(f"{r['failures_base'][c]} / {r['failures_new'][c]}"
                           for c in FAILURES)
        lines.append(f"| {arm} | {r['teacher']} | {cells} |")
    return "\n".join(lines) + "\n"


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``compare`` to the ``bayesteach`` subcommands (``cli._EXTRA_COMMANDS``)."""
    p = subparsers.add_parser(
        "compare", help="two evaluate --json runs, episode by episode, with a sign test",
        description="Pair the episodes of two 'bayesteach evaluate --json' runs made with "
                    "the same --seed (by arm, teacher and episode), and report per arm and "
                    "teacher the successes of each, the episodes gained and lost, the exact "
                    "sign test on them and why the others failed.")
    p.add_argument("base", metavar="BASE", help="the first run's --json file")
    p.add_argument("new", metavar="NEW", help="the second run's --json file")
    p.add_argument("--arms", metavar="BASE_ARM,NEW_ARM", default=None,
                   help="pair this arm of BASE with this arm of NEW (e.g. "
                        "bayes:progress,bayes:progress-rest; the two files may be the same); "
                        "default: every arm in both with itself")
    p.add_argument("--episodes", action="store_true",
                   help="list the episodes that changed outcome (gained, then lost), with "
                        "the truth and both answers")
    p.add_argument("--json", dest="json_path", metavar="FILE",
                   help="write the rows (and with --episodes the changed episodes) as JSON")
    p.add_argument("--report", metavar="FILE", help="write the Markdown report to FILE")
    p.set_defaults(func=cmd_compare)
    return p


def cmd_compare(args: argparse.Namespace) -> int:
    from .outputs import output_target, write_output

    arms = None
    if args.arms is not None:
        parts = [a.strip() for a in args.arms.split(",")]
        if len(parts) != 2 or not all(parts):
            raise ValueError(f"--arms takes two arm names, BASE_ARM,NEW_ARM; got {args.arms!r}")
        arms = (parts[0], parts[1])
    for path in (args.json_path, args.report):   # a directory fails before the work
        if path is not None:
            output_target(path)
    base, new = load_run(args.base, "BASE"), load_run(args.new, "NEW")
    rows = compare_runs(base, new, arms)
    text = report(rows, args.base, args.new)
    payload: Any = rows
    if args.episodes:
        changed = changed_episodes(base, new, arms)
        text += "\nThe episodes that changed outcome:\n\n" + episodes_table(changed)
        payload = {"rows": rows, "changed": changed}
    if args.json_path:
        write_output(args.json_path, json.dumps(payload, indent=1) + "\n")
    if args.report:
        write_output(args.report, text)
    print(text, end="")
    return 0
