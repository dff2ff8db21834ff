"""``bayesteach evaluate``: the paired grid, backends, summaries, report, command line."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bayesteach.evaluation import (
    ROW_KEYS,
    SABL_EPSILON,
    SABL_MU,
    EvalConfig,
    episode_setup,
    jobs_for,
    learning_curves,
    main,
    register,
    run_grid,
    split_teachers,
    summarise,
    wilson,
    write_report,
)
from bayesteach.models import DEFAULT_MODEL

BAYES = f"bayes:{DEFAULT_MODEL}"

# tiny sessions: a 40 s limit keeps every episode well under a second
TINY = dict(episodes=2, seed=5, max_teaching_s=40.0)


def _strip(records):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in records]


def _parser():
    p = argparse.ArgumentParser(prog="bayesteach")
    register(p.add_subparsers(dest="command"))
    return p


def test_episodes_are_paired_across_algorithms_and_teachers():
    cfg = EvalConfig(algorithms=("bayes", "counting", "qlearning"),
                     teachers=("shaping", "final-only"), **TINY)
    records = run_grid(jobs_for(cfg))
    assert len(records) == 3 * 2 * 2
    for e in range(2):
        task, layout, _ = episode_setup(5, e)
        same = [r for r in records if r["episode"] == e]
        assert len(same) == 6
        assert all(r["task"] == {"mov": task.mov, "wrt": task.wrt,
                                 "distance_mm": task.distance_mm} for r in same)
    # different episodes get different tasks; the setup is a pure function of (seed, e)
    t0, l0, s0 = episode_setup(5, 0)
    t1, l1, s1 = episode_setup(5, 1)
    assert (t0, s0) != (t1, s1) and not np.array_equal(l0.balls, l1.balls)
    t0b, l0b, s0b = episode_setup(5, 0)
    assert t0 == t0b and s0 == s0b and np.array_equal(l0.balls, l0b.balls)


def test_tasks_follow_the_stated_distribution():
    tasks = [episode_setup(11, e)[0] for e in range(400)]
    movs = np.array([t.mov for t in tasks])
    assert set(movs) == {0, 1, 2, 3}
    assert all(t.wrt != t.mov and 1 <= t.wrt <= 3 for t in tasks)
    d = np.array([t.distance_mm for t in tasks])
    assert d.min() >= 150 and d.max() <= 900
    assert np.mean(movs == 0) == pytest.approx(0.25, abs=0.07)


def test_parallel_equals_serial():
    cfg = EvalConfig(algorithms=("counting", "tamer"), teachers=("noisy",), **TINY)
    jobs = jobs_for(cfg)
    serial = run_grid(jobs, workers=1)
    parallel = run_grid(jobs, workers=2)
    assert _strip(serial) == _strip(parallel)
    assert [(r["algorithm"], r["episode"]) for r in serial] == \
        [(j.algorithm, j.episode) for j in jobs]


def test_ray_backend_matches_local():
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'bayesteach[ray]'); "
                                      "only the Ray backend is untested")
    cfg = EvalConfig(algorithms=("append",), teachers=("shaping",), episodes=2, seed=5,
                     max_teaching_s=20.0)
    jobs = jobs_for(cfg)
    assert _strip(run_grid(jobs, workers=2, backend="ray")) == _strip(run_grid(jobs))


def test_summary_rows_have_the_documented_keys_and_values():
    recs = []
    for e, (stl, success, err) in enumerate([(3, True, 10.0), (None, False, None),
                                             (5, True, 30.0), (7, True, 20.0)]):
        recs.append({"algorithm": "counting", "teacher": "shaping", "episode": e,
                     "signals_to_learn": stl, "pair_signals_to_learn": 2 if stl else 4,
                     "success": success, "correct": success, "pair_correct": True,
                     "confident": e >= 2, "completed": success, "signals": 10 + e,
                     "teaching_time_s": 100.0 * e, "execution_error_mm": err,
                     "gave_up": not success, "mistakes": e, "policy": False,
                     "correct_after": [success]})
    recs[3]["correct"] = False       # confident (episodes 2, 3) but wrong (3)
    (row,) = summarise(recs)
    for key in ROW_KEYS:
        assert key in row
    assert row["episodes"] == 4 and row["success_rate"] == 0.75 and row["pair_rate"] == 1.0
    assert row["confident_rate"] == 0.5 and row["confident_wrong_rate"] == 0.25
    assert row["median_pair_signals_to_learn"] == 2
    # signals to learn 3, 5, 7, inf: the median (inverted CDF) is 5, the p90 inf
    assert row["median_signals_to_learn"] == 5 and row["p90_signals_to_learn"] is None
    assert row["median_execution_error_mm"] == 20.0 and row["executable_rate"] == 0.75
    assert row["median_teaching_time_s"] == 150.0 and row["give_up_rate"] == 0.25
    assert row["mistakes"] == 1.5
    lo, hi = row["success_ci95"]
    assert lo < 0.75 < hi
    # more than half never learn: the median is "infinite" (null)
    for r in recs[:3]:
        r["signals_to_learn"] = None
    assert summarise(recs)[0]["median_signals_to_learn"] is None


def test_wilson_interval():
    lo, hi = wilson(50, 100)
    assert lo == pytest.approx(0.4038, abs=1e-3) and hi == pytest.approx(0.5962, abs=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0


def test_learning_curves_carry_the_last_answer_forward():
    recs = [{"algorithm": "a", "teacher": "t", "correct_after": [False, True],
             "signals_to_learn": 2},
            {"algorithm": "a", "teacher": "t", "correct_after": [True, True, False, True],
             "signals_to_learn": 4},
            {"algorithm": "a", "teacher": "t", "correct_after": [], "signals_to_learn": None}]
    right, learned = learning_curves(recs, "a", "t", 5)
    assert right.tolist() == pytest.approx([0, 1 / 3, 2 / 3, 1 / 3, 2 / 3, 2 / 3])
    assert learned.tolist() == pytest.approx([0, 0, 1 / 3, 1 / 3, 2 / 3, 2 / 3])


def test_command_writes_json_and_report(tmp_path):
    out, report = tmp_path / "eval.json", tmp_path / "EVALUATION.md"
    args = _parser().parse_args([
        "evaluate", "--algorithms", "bayes,append", "--teachers", "final-only,noisy",
        "--episodes", "2", "--seed", "3", "--max-teaching-s", "30", "--workers", "2",
        "--noisy-epsilon", "0.5", "--noisy-mu", "0.2", "--json", str(out),
        "--report", str(report), "--quiet"])
    assert args.func(args) == 0
    data = json.loads(out.read_text())
    assert data["config"]["noisy_epsilon"] == 0.5 and data["config"]["noisy_mu"] == 0.2
    assert data["config"]["max_teaching_s"] == 30.0
    # the packages the numbers depend on are recorded (another NumPy build may round sums
    # differently) and the report says which
    assert data["meta"]["numpy"] == np.__version__ and data["meta"]["scipy"]
    assert [(r["algorithm"], r["teacher"]) for r in data["rows"]] == [
        (BAYES, "final-only"), (BAYES, "noisy"), ("append", "final-only"),
        ("append", "noisy")]
    assert all(r["teaching_time_s"] <= 30.1 for r in data["episodes"])
    for row in data["rows"]:
        assert set(ROW_KEYS) <= set(row) and row["episodes"] == 2
    assert len(data["episodes"]) == 8
    text = report.read_text()
    assert text.startswith("# Evaluation: the Bayesian learner and the append baseline\n")
    assert f"| {BAYES} | final-only | 2 |" in text and "docs/eval_curves.png" in text
    assert f"NumPy {np.__version__}, SciPy " in " ".join(text.split())
    assert (tmp_path / "docs" / "eval_curves.png").stat().st_size > 10_000
    # the report can be rebuilt from the JSON without running anything
    report.unlink()
    args = _parser().parse_args(["evaluate", "--from-json", str(out), "--report", str(report)])
    assert args.func(args) == 0 and "| append | noisy | 2 |" in report.read_text()


def test_bad_algorithm_names_list_the_valid_ones():
    args = _parser().parse_args(["evaluate", "--algorithms", "bayes,sarsa", "--quiet"])
    with pytest.raises(ValueError, match=r"unknown algorithm 'sarsa'; valid: bayes, counting, "
                                         r"append, qlearning, tamer"):
        args.func(args)
    args = _parser().parse_args(["evaluate", "--teachers", "strict", "--quiet"])
    with pytest.raises(KeyError, match="unknown teacher 'strict'; valid: .*shaping"):
        args.func(args)
    with pytest.raises(KeyError, match="valid: append, bayes"):
        EvalConfig(algorithms=("nope",))


def test_teacher_error_model_is_validated_by_name():
    with pytest.raises(ValueError, match="NoisyParams.epsilon"):
        EvalConfig(noisy_epsilon=1.5)
    with pytest.raises(ValueError, match="NoisyParams.mu"):
        EvalConfig(noisy_mu=-0.1)
    with pytest.raises(ValueError, match="episodes"):
        EvalConfig(episodes=0)
    cfg = EvalConfig(noisy_epsilon=0.2, noisy_mu=0.3, delay_median_s=0.5)
    p = cfg.teacher_params("noisy")
    assert (p.epsilon, p.mu, p.shaping.delay_median_s) == (0.2, 0.3, 0.5)
    assert cfg.teacher_params("final-only").delay_median_s == 0.5


def test_report_from_records(tmp_path):
    recs = [{"algorithm": a, "teacher": "shaping", "episode": e, "signals_to_learn": 2 + e,
             "pair_signals_to_learn": 2, "task": {"mov": e, "wrt": 3, "distance_mm": 400.0},
             "learned": {"mov": e, "wrt": 3, "distance_mm": 400.0, "probability": 1.0},
             "success": True, "correct": True, "pair_correct": True, "confident": False,
             "completed": True, "signals": 4,
             "teaching_time_s": 50.0, "execution_error_mm": 5.0, "gave_up": False,
             "mistakes": 0, "policy": False, "correct_after": [False, True, True, True]}
            for a in ("bayes:woodward2009", "tamer") for e in range(3)]
    cfg = EvalConfig(algorithms=("bayes", "tamer"), models=("woodward2009",),
                     teachers=("shaping",), episodes=3)
    result = {"config": cfg.to_json(), "command": "bayesteach evaluate --episodes 3",
              "meta": {"wall_s": 60.0, "workers": 2}, "rows": summarise(recs),
              "episodes": recs}
    tuning = {"episodes": 10, "seed": 99, "teacher": "shaping", "command": "python -m x",
              "algorithms": {"tamer": {"grid": {"epsilon": [0.1, 0.3]}, "fixed": {"alpha": 0.5},
                                       "chosen": {"epsilon": 0.1},
                                       "results": [{"params": {"epsilon": 0.1}, "episodes": 10,
                                                    "successes": 4,
                                                    "median_signals_to_learn": None,
                                                    "median_teaching_time_s": 900.0}]}}}
    paths = write_report(result, tmp_path / "EVALUATION.md", tuning=tuning)
    text = paths[0].read_text()
    assert "bayesteach evaluate --episodes 3" in text
    # the title names what is compared: here one baseline
    assert text.startswith("# Evaluation: the Bayesian learner and the tamer baseline\n")
    assert "| tamer | shaping | 3 | 100 % |" in text
    assert "**Chosen: `epsilon` = 0.1**" in text and "| 0.1 | 4/10 | ?/10 | ∞ | 900 |" in text
    assert math.isfinite(result["rows"][0]["median_signals_to_learn"])
    # breakdown: episode 0 is a Mov = 0 task; paired: tamer vs bayes on the same 3 episodes
    assert "| bayes:woodward2009 | shaping | 100 % (n = 1) | 100 % (n = 2) |" in text
    assert "| shaping | bayes:woodward2009 | tamer | 3 | 0 | 0 | 1 | 3 | 3 | 3 | 0 | 0 |" in text
    # the by-teacher tables: success (pair rate); median signals to learn · teaching time
    assert "| shaping | 100 % (100 %) | 100 % (100 %) |" in text
    assert "| shaping | 3 · 50 s | 3 · 50 s |" in text
    # every episode succeeded: none to list; the baseline is not listed
    assert "- `bayes:woodward2009`, `shaping`: 0 of 3\n" in text
    assert "- `tamer`, `shaping`" not in text


def test_failed_episodes_are_listed_per_bayesian_cell():
    from bayesteach.evaluation import failed_episodes

    recs = [{"algorithm": a, "teacher": t, "episode": e, "success": ok}
            for a in ("bayes:progress", "counting") for t in ("shaping", "sabl")
            for e, ok in enumerate([True, False, True, False, False])]
    text = failed_episodes(recs, ["bayes:progress", "counting"], ["shaping", "sabl"])
    assert text == ("- `bayes:progress`, `shaping`: 3 of 5: 1, 3, 4\n"
                    "- `bayes:progress`, `sabl`: 3 of 5: 1, 3, 4")
    assert failed_episodes(recs, ["bayes:progress"], ["sabl"], limit=2) == \
        "- `bayes:progress`, `sabl`: 3 of 5: 1, 3, and 1 more"


def test_report_title_names_what_is_compared():
    from bayesteach.evaluation import report_title

    assert report_title(["bayes:progress"]) == "the Bayesian learner"
    assert report_title(["bayes:progress", "counting"]) == \
        "the Bayesian learner and the counting baseline"
    assert report_title(["bayes:progress", "bayes:woodward2009", "counting", "append",
                         "qlearning", "tamer"]) == "the Bayesian learner and 4 baselines"


def test_paired_and_breakdown_by_hand():
    from bayesteach.evaluation import breakdown, paired

    def rec(a, e, stl, success, mov=1, learned_mov=1):
        return {"algorithm": a, "teacher": "t", "episode": e, "signals_to_learn": stl,
                "success": success, "correct": success, "signals": 3,
                "pair_correct": success or learned_mov == mov,
                "task": {"mov": mov, "wrt": 2, "distance_mm": 300.0},
                "learned": {"mov": learned_mov, "wrt": 2, "distance_mm": 300.0,
                            "probability": 1.0}}

    recs = [rec("bayes", 0, 2, True), rec("bayes", 1, None, False, learned_mov=0),
            rec("bayes", 2, 4, True), rec("x", 0, 5, True), rec("x", 1, 3, True),
            rec("x", 2, 1, True)]
    (row,) = paired(recs, ["t"], ["bayes", "x"])
    assert (row["both"], row["only_reference"], row["only_other"]) == (2, 0, 1)
    assert row["p_value"] == pytest.approx(1.0)     # one episode changed: a coin toss
    # both learned in episodes 0 and 2: bayes 2 vs 5 (fewer), 4 vs 1 (more)
    assert row["both_learned"] == 2 and (row["reference_fewer"], row["reference_more"]) == (1, 1)
    assert row["median_signals_to_learn_reference"] == 3.0
    b = breakdown(recs, ["bayes"], ["t"])[0]
    assert b["mov0_lock"] == 1 and b["wrong_wrt"] == 0 and b["learned"] == 2
    assert b["wrong_distance"] == 0


# --------------------------------------------------------------------------------------
# Issue 10: success needs the separation; models; teacher specs; --max-teaching-s
# --------------------------------------------------------------------------------------


def _result(learned_after, policy=False, completed=False):
    from bayesteach.baselines import EpisodeResult
    from bayesteach.teaching import Task

    return EpisodeResult(
        algorithm="x", teacher="t", task=Task(1, 2, 400.0), learned=learned_after[-1],
        learned_after=tuple(learned_after), press_times=tuple(range(len(learned_after))),
        teaching_time_s=10.0, gave_up=False, execution_status="reached",
        execution_error_mm=None, completed=completed, policy=policy)


def test_success_needs_the_separation_within_50_mm():
    from bayesteach.models import LearnedTask

    def lt(d, mov=1):
        return LearnedTask(mov, 2, d, 0.9)

    off = _result([lt(480.0)])                   # right pair, 80 mm off
    assert off.pair_correct and not off.correct and not off.success
    rec = off.to_json()
    assert rec["pair_correct"] and not rec["success"] and rec["distance_error_mm"] == 80.0
    assert rec["signals_to_learn"] is None and rec["pair_signals_to_learn"] == 1
    assert not _result([lt(None)]).success       # no separation learned: a failure
    near = _result([lt(480.0), lt(None), lt(440.0), lt(360.0)])
    assert near.success and near.to_json()["correct_after"] == [False, False, True, True]
    assert near.signals_to_learn == 3 and near.pair_signals_to_learn == 1
    assert not _result([lt(400.0, mov=3)]).success
    # policy learners keep their definition: pair right and the greedy policy performs it
    assert _result([lt(480.0)], policy=True, completed=True).success
    assert not _result([lt(400.0)], policy=True, completed=False).success
    # the summary: success (pair and separation) beside the pair rate
    (row,) = summarise([dict(off.to_json(), episode=0), dict(near.to_json(), episode=1)])
    assert row["success_rate"] == 0.5 and row["pair_rate"] == 1.0
    assert row["confident_rate"] == 0.0


def test_models_run_as_their_own_arms(tmp_path):
    out = tmp_path / "eval.json"
    args = _parser().parse_args([
        "evaluate", "--algorithms", "bayes,counting", "--models", "progress,woodward2009",
        "--teachers", "shaping", "--episodes", "2", "--seed", "4", "--max-teaching-s", "25",
        "--json", str(out), "--report", str(tmp_path / "EVALUATION.md"), "--quiet"])
    assert args.func(args) == 0
    data = json.loads(out.read_text())
    assert data["config"]["arms"] == ["bayes:progress", "bayes:woodward2009", "counting"]
    assert [r["algorithm"] for r in data["rows"]] == data["config"]["arms"]
    models = {(r["algorithm"], r["model"]) for r in data["episodes"]}
    assert models == {("bayes:progress", "progress"), ("bayes:woodward2009", "woodward2009"),
                      ("counting", None)}
    # each model is paired with every baseline, and the two models with each other
    pairs = [(r["reference"], r["algorithm"]) for r in data["paired"]]
    assert pairs == [("bayes:progress", "bayes:woodward2009"), ("bayes:progress", "counting"),
                     ("bayes:woodward2009", "counting")]
    text = (tmp_path / "EVALUATION.md").read_text()
    assert "| teacher | bayes:progress | bayes:woodward2009 | counting |" in text
    assert "`progress`, `woodward2009`" in text
    # the same episodes for both models: the model is the only difference
    for e in range(2):
        ts = {r["task"]["distance_mm"] for r in data["episodes"] if r["episode"] == e}
        assert len(ts) == 1


def test_bayes_arm_names_a_model_and_models_are_validated():
    cfg = EvalConfig(algorithms=("bayes:woodward2009", "append"), teachers=("shaping",))
    assert cfg.arms == ("bayes:woodward2009", "append")
    assert EvalConfig(algorithms=("bayes",)).arms == (BAYES,)
    assert EvalConfig(algorithms=("bayes",), models=("bayesteach.models:Progress",)).arms \
        == ("bayes:bayesteach.models:Progress",)
    with pytest.raises(KeyError, match="unknown model 'nope'"):
        EvalConfig(models=("nope",))
    with pytest.raises(ValueError, match="only bayes takes a model"):
        EvalConfig(algorithms=("counting:progress",))
    with pytest.raises(ValueError, match="given twice"):
        EvalConfig(algorithms=("bayes", "bayes:woodward2009"), models=("woodward2009",))


PLAIN_TEACHER = """
from bayesteach.teaching.teachers import FinalOnlyTeacher

class Plain(FinalOnlyTeacher):
    name = "plain"

    def __init__(self, task, rng):          # no params= keyword
        super().__init__(task, rng)
"""


def test_teacher_import_path_and_sabl_spec(tmp_path, monkeypatch):
    from bayesteach.teaching.human_teachers import SablParams, SablTeacher

    (tmp_path / "my_teachers.py").write_text(PLAIN_TEACHER)
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = "sabl:mu=0.1,epsilon=0.01"
    cfg = EvalConfig(algorithms=("append",), teachers=("my_teachers:Plain", spec), **TINY)
    assert cfg.teacher_params("my_teachers:Plain") is None
    p = cfg.teacher_params(spec)
    assert type(p) is SablParams and (p.mu, p.epsilon) == (0.1, 0.01)
    teacher = cfg.make_teacher(spec, episode_setup(5, 0)[0], np.random.default_rng(0))
    assert isinstance(teacher, SablTeacher) and teacher.params == p
    records = run_grid(jobs_for(cfg))
    assert [r["teacher"] for r in records] == ["my_teachers:Plain"] * 2 + [spec] * 2
    assert [r["teacher"] for r in summarise(records)] == ["my_teachers:Plain", spec]


def test_teacher_specs_on_the_command_line():
    assert split_teachers("shaping, sabl:mu=0.1,epsilon=0.01,noisy,late:delay_median_s=1") \
        == ("shaping", "sabl:mu=0.1,epsilon=0.01", "noisy", "late:delay_median_s=1")
    args = _parser().parse_args(["evaluate", "--teachers", "shaping", "--sabl-grid",
                                 "--max-teaching-s", "60"])
    from bayesteach.evaluation import config_from_args

    cfg = config_from_args(args)
    assert cfg.max_teaching_s == 60.0
    assert len(cfg.teachers) == 1 + len(SABL_MU) * len(SABL_EPSILON)
    assert cfg.teachers[1] == "sabl:mu=0.1,epsilon=0.01"
    assert cfg.teachers[-1] == "sabl:mu=0.8,epsilon=0.3"
    ps = [cfg.teacher_params(t) for t in cfg.teachers[1:]]
    assert {(q.mu, q.epsilon) for q in ps} == {(m, e) for m in SABL_MU for e in SABL_EPSILON}
    # every registered teacher is usable with its defaults; the delay is not forced on late
    from bayesteach.teaching import TEACHERS

    cfg = EvalConfig(teachers=tuple(TEACHERS), delay_median_s=0.5)
    assert cfg.teacher_params("late").delay_median_s == 1.0
    assert cfg.teacher_params("raising-bar").shaping.progress_mm == 50.0
    assert cfg.teacher_params("raising-bar").shaping.delay_median_s == 0.5
    assert cfg.teacher_params("late:delay_median_s=1.5").delay_median_s == 1.5


@pytest.mark.parametrize("spec, message", [
    ("sabl:mu=2", "SablParams.mu must be a probability"),
    ("sabl:mu", "'mu' is not key=value"),
    ("sabl:sigma=0.1", "SablParams has no parameter 'sigma'; number parameters: epsilon, mu"),
    ("sabl:mu=abc", "mu must be a number, got 'abc'"),
    ("sabl:mu=0.1,mu=0.2", "'mu' given twice"),
    ("epsilon=0.1", "key=value must follow NAME:"),
    ("nobody:mu=0.1", "unknown teacher 'nobody'"),
    ("my_missing_module:Teacher", "cannot import module 'my_missing_module'"),
    ("shaping,shaping", "teacher 'shaping' given twice"),
])
def test_bad_teacher_spec_is_a_one_line_error(spec, message, capsys):
    assert main(["--teachers", spec, "--algorithms", "append", "--episodes", "1",
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bayesteach evaluate: ")
    assert message in err


def test_no_import_cycle_between_tuning_and_evaluation():
    code = ("import sys, bayesteach.evaluation, bayesteach.baselines; "
            "assert 'bayesteach.baselines.tuning' not in sys.modules; "
            "import bayesteach.baselines.tuning as t; "
            "from bayesteach.baselines import TUNING_RECORD; assert t.TUNING_RECORD == "
            "TUNING_RECORD")
    subprocess.run([sys.executable, "-c", code], check=True)
    import ast

    import bayesteach.evaluation as ev

    tree = ast.parse(Path(ev.__file__).read_text(encoding="utf-8"))
    imported = [(n.module or "") + ":" + ",".join(a.name for a in n.names)
                for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert imported and not [m for m in imported if "tuning" in m]


# ---- one episode of the grid, reproduced (evaluate --episode N [--sessions DIR]) ----------
def test_one_episode_is_the_full_runs_episode_and_its_session_replays(tmp_path):
    from bayesteach.evaluation import episode_lines, reproduce_episode, session_file_name
    from bayesteach.replay import infer_session
    from bayesteach.session import read_session

    cfg = EvalConfig(algorithms=("bayes", "counting"),
                     teachers=("shaping", "sabl:mu=0.3,epsilon=0.2"), **TINY)
    full = [r for r in run_grid(jobs_for(cfg)) if r["episode"] == 1]
    one = reproduce_episode(cfg, 1, tmp_path / "sessions")
    assert _strip(full) == [{k: v for k, v in r.items() if k != "session_file"}
                            for r in _strip(one)]
    for r in one:
        if r["algorithm"] == "counting":
            assert r["session_file"] is None       # a baseline has no session file
            continue
        path = Path(r["session_file"])
        assert path.name == session_file_name(r["algorithm"], r["teacher"], 1)
        # the file replays to the episode's answer (the engine reading the recorded events)
        session = read_session(path)
        report = infer_session(session, DEFAULT_MODEL, "collapsed")
        assert len(report.signals) == r["signals"]
        lt = report.learned
        assert (lt.mov, lt.wrt) == (r["learned"]["mov"], r["learned"]["wrt"])
        assert lt.distance_mm == pytest.approx(r["learned"]["distance_mm"], abs=1e-6)
    lines = episode_lines(one)
    assert len(lines) == 4 and lines[0].startswith(f"{BAYES} / shaping / episode 1: truth (")


def test_episode_on_the_command_line(tmp_path, capsys):
    assert main(["--algorithms", "bayes", "--teachers", "final-only", "--seed", "5",
                 "--max-teaching-s", "40", "--episode", "0", "--sessions",
                 str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{BAYES} / final-only / episode 0: truth (") and "; session " in out
    assert [p.name for p in tmp_path.iterdir()] == [
        session_name := f"bayes_{DEFAULT_MODEL}__final-only__ep0.jsonl"]
    assert (tmp_path / session_name).stat().st_size > 0


@pytest.mark.parametrize("argv, message", [
    (["--sessions", "x"], "--sessions needs --episode N"),
    (["--episode", "1", "--report", "r.md"], "it takes no --report"),
    (["--episode", "1", "--json", "r.json"], "it takes no --json"),
    (["--episode", "-1"], "--episode must be >= 0, got -1"),
])
def test_bad_episode_options_are_one_line_errors(argv, message, capsys, tmp_path,
                                                 monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["--algorithms", "append", "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not any(tmp_path.iterdir())        # nothing written
