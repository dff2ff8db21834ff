"""``bayesteach demo``: both models on the paper's task, side by side (short sessions)."""

from __future__ import annotations

import functools
import json

import pytest
from matplotlib.image import imread

from bayesteach.cli import DEMO_MODELS, main
from bayesteach.models import DEFAULT_MODEL
from bayesteach.session import read_session
from bayesteach.teaching import loop as loop_module

SHORT_S = 40.0  # teaching seconds per session: enough for a few presses, fast to run


@pytest.fixture
def short_sessions(monkeypatch):
    short = functools.partial(loop_module.LoopParams, max_teaching_s=SHORT_S)
    monkeypatch.setattr(loop_module, "LoopParams", short)


def _png(path) -> None:
    assert path.is_file() and path.stat().st_size > 1000
    img = imread(path)
    assert img[..., :3].std() > 0.05


def test_demo_teaches_both_models_side_by_side(tmp_path, short_sessions, capsys):
    out = tmp_path / "out"
    assert main(["demo", "--quiet", "--no-store", "--out", str(out)]) == 0
    assert DEMO_MODELS == ("woodward2009", DEFAULT_MODEL)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["models"] == list(DEMO_MODELS)
    assert summary["truth"] == {"mov": 1, "wrt": 2, "distance_mm": 305.0}
    assert (summary["seed"], summary["teacher"]) == (3, "shaping")
    _png(out / "comparison.png")
    selectors = {}
    for model in DEMO_MODELS:
        d = out / model
        run = summary["runs"][model]
        assert run == json.loads((d / "summary.json").read_text())
        session = read_session(d / "session.jsonl")
        assert session.header.meta["model"] == model
        assert session.header.meta["seed"] == 3
        selectors[model] = session.header.meta["selector"]
        assert run["signals"] == len(session.signals("reward"))
        assert run["teaching_time_s"] <= SHORT_S + 1.0
        assert read_session(d / "execution.jsonl").states
        want = {"trajectory", "distances", "convergence", "types", "execution"}
        if model != "woodward2009":
            want.add("separation")
        assert set(run["figures"]) == want
        for name in want:
            _png(d / f"{name}.png")
        lt = run["learned"]
        assert run["correct_pair"] == ((lt["mov"], lt["wrt"]) == (1, 2))
    assert selectors == {"woodward2009": "sample", DEFAULT_MODEL: "info"}
    # the same room and teacher for both: the same start layout
    starts = [read_session(out / m / "session.jsonl").start for m in DEMO_MODELS]
    assert (starts[0].robot == starts[1].robot).all()
    assert (starts[0].balls == starts[1].balls).all()

    text = capsys.readouterr().out
    lines = text.splitlines()
    assert lines[0] == "task: move ball 1 to 305 mm from ball 2"
    head = lines[1].split()
    assert head == list(DEMO_MODELS)
    rows = {ln.split("  ")[0].strip(): ln for ln in lines[2:10]}
    assert list(rows) == ["learned", "right pair", "separation", "P(pair)", "presses",
                          "teaching time", "execution", "wall time"]
    for model in DEMO_MODELS:
        run = summary["runs"][model]
        assert run["described"] in rows["learned"]
        assert f"{run['teaching_time_s']:.0f} s" in rows["teaching time"]
    presses = rows["presses"].split()[1:]
    assert presses == [str(summary["runs"][m]["signals"]) for m in DEMO_MODELS]


def test_demo_model_restricts_to_one(tmp_path, short_sessions, capsys):
    out = tmp_path / "out"
    assert main(["demo", "--quiet", "--no-store", "--model", "progress", "--seed", "5",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["models"] == ["progress"] and list(summary["runs"]) == ["progress"]
    assert summary["seed"] == 5
    assert not (out / "woodward2009").exists()
    _png(out / "comparison.png")
    assert capsys.readouterr().out.splitlines()[1].split() == ["progress"]


def test_demo_help_names_both_models(capsys):
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"default: both woodward2009 and {DEFAULT_MODEL}" in text
    assert "--quiet" in text and "--seed" in text and "--teacher" in text


@pytest.mark.parametrize("model", DEMO_MODELS)
def test_live_table_shows_the_models_task_variables(model):
    import numpy as np

    from bayesteach.replay import make_model
    from bayesteach.teaching import TEACHERS, Task, simulate
    from bayesteach.teaching.progress import LiveProgress

    readout = make_model(model, 3)
    live = LiveProgress(3, model=readout, enabled=False)
    task = Task(1, 2, 305.0)
    result = simulate(task, TEACHERS["shaping"](task, np.random.default_rng([3, 1])), 3,
                      model=model, on_signal=live.update,
                      params=loop_module.LoopParams(max_teaching_s=150.0))
    cols = live.columns()
    if model != "woodward2009":
        assert cols[2:5] == ["P(Mov=0..3)", "P(WRT=1..3)", "separation (mode, P)"]
        assert cols[5] == "H(Mov,WRT,sep)"
    else:
        assert cols[2:5] == ["P(Mov=0..3)", "P(WRT=1..3)", "H(Mov,WRT)"]
    assert len(live.rows) == len(result.reports) > 0
    for row, rep in zip(live.rows, result.reports, strict=True):
        assert len(row) == len(cols)
        assert row[2].split() == [("1.0" if p >= 0.995 else f"{p:.2f}"[1:])
                                  for p in rep.marginals["mov"].values()]
        kind = max(rep.type, key=rep.type.get)
        assert row[-2].startswith(kind)
    lt = result.learned
    assert live.rows[-1][-1].startswith(f"{lt.mov}->{lt.wrt} @")
