"""``bayesteach compare``: two evaluation runs paired episode by episode, with a sign test."""

from __future__ import annotations

import json
import math

import pytest

from bayesteach.cli import main as cli_main
from bayesteach.compare import (
    FAILURES,
    changed_episodes,
    compare_runs,
    episodes_table,
    failure_class,
    load_run,
    report,
    sign_test_p,
)


def _rec(episode, success, learned=(1, 2, 300.0), task=(1, 2, 310.0), arm="bayes:progress",
         teacher="shaping"):
    mov, wrt, d = learned
    return {"algorithm": arm, "teacher": teacher, "episode": episode,
            "task": {"mov": task[0], "wrt": task[1], "distance_mm": task[2]},
            "learned": {"mov": mov, "wrt": wrt, "distance_mm": d, "probability": 0.9},
            "success": success, "pair_correct": (mov, wrt) == task[:2]}


def _write(path, records):
    path.write_text(json.dumps({"config": {}, "episodes": records}))
    return path


def test_sign_test_by_hand():
    # nine gained, none lost: two-sided 2 * 0.5^9; an even split: 1; nothing changed: 1
    assert sign_test_p(9, 0) == pytest.approx(2 * 0.5 ** 9)
    assert sign_test_p(0, 9) == pytest.approx(2 * 0.5 ** 9)
    assert sign_test_p(3, 3) == pytest.approx(1.0)
    assert sign_test_p(0, 0) == 1.0
    # 2 of 3: P(X <= 1) + P(X >= 2) over both tails = 1
    assert sign_test_p(2, 1) == pytest.approx(1.0)
    # 7 of 8: (C(8,0) + C(8,1)) * 2 / 2^8
    assert sign_test_p(7, 1) == pytest.approx(2 * (1 + 8) / 256)


def test_failure_classes_in_order():
    assert failure_class(_rec(0, True)) is None
    assert failure_class(_rec(0, False, learned=(2, 2, 310.0))) == "Mov"
    assert failure_class(_rec(0, False, learned=(1, 3, 310.0))) == "WRT"
    assert failure_class(_rec(0, False, learned=(1, 2, 410.0))) == "separation 50-200 mm off"
    assert failure_class(_rec(0, False, learned=(1, 2, 511.0))) == "separation > 200 mm off"
    no_answer = _rec(0, False)
    no_answer["learned"] = None
    assert failure_class(no_answer) == "no answer"
    no_separation = _rec(0, False)
    no_separation["learned"]["distance_mm"] = None    # the counting baseline's answer
    assert failure_class(no_separation) == "no answer"


def test_pairs_by_arm_teacher_and_episode(tmp_path):
    base = [_rec(0, True), _rec(1, True), _rec(2, False, learned=(1, 3, 300.0)),
            _rec(3, False), _rec(4, True),
            _rec(0, False, teacher="final-only"), _rec(1, True, teacher="final-only")]
    new = [_rec(0, True), _rec(1, False, learned=(2, 2, 300.0)), _rec(2, True),
           _rec(3, True), _rec(4, True), _rec(5, True),      # episode 5: not in base
           _rec(1, True, teacher="final-only"), _rec(0, True, teacher="final-only")]
    rows = compare_runs(load_run(_write(tmp_path / "a.json", base), "BASE"),
                        load_run(_write(tmp_path / "b.json", new), "NEW"))
    by = {r["teacher"]: r for r in rows}
    assert [r["teacher"] for r in rows] == ["shaping", "final-only", "all teachers"]
    s = by["shaping"]
    assert (s["episodes"], s["success_base"], s["success_new"], s["gained"], s["lost"]) == \
        (5, 3, 4, 2, 1)
    assert s["p_value"] == pytest.approx(1.0)
    assert s["failures_base"]["WRT"] == 1 and s["failures_base"]["separation 50-200 mm off"] == 1
    assert s["failures_new"]["Mov"] == 1 and sum(s["failures_new"].values()) == 1
    f = by["final-only"]
    assert (f["episodes"], f["gained"], f["lost"]) == (2, 1, 0)
    t = by["all teachers"]
    assert (t["episodes"], t["success_base"], t["success_new"], t["gained"], t["lost"]) == \
        (7, 4, 6, 3, 1)
    assert t["p_value"] == pytest.approx(sign_test_p(3, 1))
    assert set(t["failures_base"]) == set(FAILURES)
    text = report(rows, "a.json", "b.json")
    assert "| bayes:progress | shaping | 5 | 3 | 4 | +2 | -1 | 1 | 4 | 4 |" in text
    assert "| bayes:progress | **all teachers** | 7 | 4 | 6 | +3 | -1 |" in text


def test_the_episodes_that_changed_gained_first(tmp_path):
    base = [_rec(0, True), _rec(1, False, learned=(1, 3, 300.0)), _rec(2, True),
            _rec(3, False)]
    new = [_rec(0, False, learned=(2, 2, 300.0)), _rec(1, True), _rec(2, True),
           _rec(3, True)]
    changed = changed_episodes(load_run(_write(tmp_path / "a.json", base), "BASE"),
                               load_run(_write(tmp_path / "b.json", new), "NEW"))
    assert [(r["change"], r["episode"]) for r in changed] == [
        ("gained", 1), ("gained", 3), ("lost", 0)]
    assert changed[0]["failure_base"] == "WRT" and changed[0]["failure_new"] is None
    assert changed[2]["failure_new"] == "Mov"
    text = episodes_table(changed)
    assert "| gained | bayes:progress | shaping | 1 | (1, 2, 310 mm) | (1, 3, 300 mm) | " \
        "(1, 2, 300 mm) |" in text
    assert "| lost | bayes:progress | shaping | 0 | (1, 2, 310 mm) | (1, 2, 300 mm) | " \
        "(2, 2, 300 mm) |" in text


def test_one_arm_against_another(tmp_path):
    run = [_rec(e, e % 2 == 0, arm="bayes:progress") for e in range(4)] + \
        [_rec(e, True, arm="bayes:progress-rest") for e in range(4)]
    path = _write(tmp_path / "one.json", run)
    rows = compare_runs(load_run(path, "BASE"), load_run(path, "NEW"),
                        arms=("bayes:progress", "bayes:progress-rest"))
    assert rows[-1]["gained"] == 2 and rows[-1]["lost"] == 0
    assert "bayes:progress -> bayes:progress-rest" in report(rows, "one.json", "one.json")
    with pytest.raises(ValueError, match="NEW has no arm 'counting'"):
        compare_runs(load_run(path, "BASE"), load_run(path, "NEW"),
                     arms=("bayes:progress", "counting"))


def test_runs_of_other_seeds_or_grids_are_refused(tmp_path):
    a = load_run(_write(tmp_path / "a.json", [_rec(0, True)]), "BASE")
    other_task = load_run(_write(tmp_path / "b.json", [_rec(0, True, task=(1, 2, 700.0))]),
                          "NEW")
    with pytest.raises(ValueError, match="episode 0 of shaping has another task.*same --seed"):
        compare_runs(a, other_task)
    elsewhere = load_run(_write(tmp_path / "c.json", [_rec(0, True, teacher="sabl")]), "NEW")
    with pytest.raises(ValueError, match="no episode in common"):
        compare_runs(a, elsewhere)


@pytest.mark.parametrize("content, message", [
    ("{not json", "BASE .*: not a JSON file"),
    ("[1, 2]", "not an 'evaluate --json' file"),
    ('{"episodes": [3]}', r"episodes\[0\] is not an object"),
    ('{"episodes": [{"algorithm": "a", "teacher": "t", "episode": 0}]}',
     r"episodes\[0\]\.task is missing"),
    ('{"episodes": [{"algorithm": "a", "teacher": "t", "episode": true, "task": {}}]}',
     r"episodes\[0\]\.episode is missing or not a int"),
])
def test_bad_files_are_one_line_errors(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(ValueError, match=message):
        load_run(path, "BASE")


def test_an_episode_twice_is_refused(tmp_path):
    path = _write(tmp_path / "twice.json", [_rec(0, True), _rec(0, False)])
    with pytest.raises(ValueError, match=r"episodes\[1\] repeats episode 0"):
        load_run(path, "BASE")


def test_command_line_on_two_real_runs(tmp_path, capsys):
    """Two runs of ``evaluate`` with the same seed compare as equal; with another seed the
    tasks differ and the command says so in one line."""
    runs = {}
    for name, seed in (("a", 5), ("b", 5), ("c", 6)):
        out = tmp_path / f"{name}.json"
        assert cli_main(["evaluate", "--algorithms", "counting", "--teachers", "final-only",
                         "--episodes", "2", "--seed", str(seed), "--max-teaching-s", "30",
                         "--json", str(out), "--quiet"]) == 0
        runs[name] = out
    capsys.readouterr()
    report_path, rows_path = tmp_path / "cmp.md", tmp_path / "cmp.json"
    assert cli_main(["compare", str(runs["a"]), str(runs["b"]), "--report", str(report_path),
                     "--json", str(rows_path)]) == 0
    out = capsys.readouterr().out
    assert out == report_path.read_text() and out.startswith("# Paired comparison: ")
    rows = json.loads(rows_path.read_text())
    assert rows[-1]["teacher"] == "all teachers" and rows[-1]["episodes"] == 2
    assert rows[-1]["gained"] == rows[-1]["lost"] == 0 and math.isclose(rows[-1]["p_value"], 1)
    assert rows[-1]["success_base"] == rows[-1]["success_new"]
    # --episodes: nothing changed, an empty list (and the JSON says so)
    assert cli_main(["compare", str(runs["a"]), str(runs["b"]), "--episodes",
                     "--json", str(rows_path)]) == 0
    assert "The episodes that changed outcome:" in capsys.readouterr().out
    assert json.loads(rows_path.read_text())["changed"] == []
    assert cli_main(["compare", str(runs["a"]), str(runs["c"])]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("bayesteach compare: episode 0 of final-only has another task")
    assert "\n" not in err
    assert cli_main(["compare", str(runs["a"]), str(tmp_path / "missing.json")]) == 2
    assert "missing.json" in capsys.readouterr().err
    assert cli_main(["compare", str(runs["a"]), str(runs["b"]), "--arms", "counting"]) == 2
    assert "--arms takes two arm names" in capsys.readouterr().err
