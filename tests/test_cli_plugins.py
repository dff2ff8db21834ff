"""Plug-ins by import path on the command line: ``--teacher pkg.mod:Name``, ``--model``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from bayesteach.cli import main
from bayesteach.models import DEFAULT_MODEL
from bayesteach.session import read_session

PAPER_SESSION = Path(__file__).resolve().parents[1] / "examples" / "paper_session.jsonl"

PLUGIN = textwrap.dedent('''
    """A teacher and a model written outside bayesteach."""
    import numpy as np

    from bayesteach.models import Woodward2009


    class NearBall1:
        """Press when the robot is within 300 mm of ball 1 (at most every 2 s)."""

        name = "near-ball-1"

        def __init__(self, task, rng):
            self.task, self.presses, self.gave_up = task, [], False

        @property
        def satisfied(self):
            return len(self.presses) >= 3 or self.gave_up

        def observe(self, t, snapshot):
            if t > 300.0:
                self.gave_up = True
                return False
            near = np.hypot(*(snapshot.robot[:2] - snapshot.balls[0])) < 300.0
            if near and (not self.presses or t - self.presses[-1] >= 2.0):
                self.presses.append(t)
                return True
            return False


    def paper_model(n_balls):
        """A model factory without ``for_balls``: called as ``paper_model(n_balls=B)``."""
        return Woodward2009.for_balls(n_balls)
''')

SIM = ["simulate", "--mov", "1", "--wrt", "2", "--distance", "305", "--seed", "0",
       "--no-store"]


@pytest.fixture
def plugin(tmp_path, monkeypatch) -> str:
    """The name of a fresh plug-in module importable from a temporary directory."""
    name = f"bt_plugin_{os.getpid()}"
    (tmp_path / f"{name}.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, name, raising=False)
    yield name
    sys.modules.pop(name, None)


def _one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith(f"bayesteach {command}: ")
    return err.strip()


def test_simulate_with_a_teacher_by_import_path(plugin, tmp_path, capsys) -> None:
    out = tmp_path / "s.jsonl"
    assert main([*SIM, "--teacher", f"{plugin}:NearBall1", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["signals"] == 3
    session = read_session(out)
    assert session.header.meta["teacher"] == "near-ball-1"
    assert len(list(session.signals("reward"))) == 3


def test_simulate_teacher_plugin_as_a_subprocess(plugin, tmp_path) -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    out = tmp_path / "s.jsonl"
    proc = subprocess.run(
        [sys.executable, "-m", "bayesteach.cli", *SIM, "--teacher", f"{plugin}:NearBall1",
         "--out", str(out), "--json"], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["signals"] == 3
    assert read_session(out).header.meta["teacher"] == "near-ball-1"


def test_simulate_model_by_import_path_is_passed_through(plugin, tmp_path, capsys) -> None:
    out = tmp_path / "s.jsonl"
    path = f"{plugin}:paper_model"
    assert main([*SIM, "--teacher", f"{plugin}:NearBall1", "--model", path,
                 "--out", str(out), "--json"]) == 0
    by_path = json.loads(capsys.readouterr().out)
    assert read_session(out).header.meta["model"] == path
    assert main([*SIM, "--teacher", f"{plugin}:NearBall1", "--model", "woodward2009",
                 "--out", str(tmp_path / "w.jsonl"), "--json"]) == 0
    by_name = json.loads(capsys.readouterr().out)
    assert main([*SIM, "--teacher", f"{plugin}:NearBall1", "--out", str(tmp_path / "d.jsonl"),
                 "--json"]) == 0
    capsys.readouterr()
    assert read_session(tmp_path / "d.jsonl").header.meta["model"] == DEFAULT_MODEL
    assert by_path["learned"] == by_name["learned"]


def test_infer_model_by_import_path(plugin, capsys) -> None:
    # no --model: the session's own (the example records none: the paper's model)
    assert main(["infer", str(PAPER_SESSION), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["model"] == "woodward2009" != DEFAULT_MODEL
    assert main(["infer", str(PAPER_SESSION), "--json", "--model", "woodward2009"]) == 0
    default = json.loads(capsys.readouterr().out)
    assert main(["infer", str(PAPER_SESSION), "--json", "--model",
                 "bayesteach.models:Woodward2009"]) == 0
    by_class = json.loads(capsys.readouterr().out)
    assert main(["infer", str(PAPER_SESSION), "--json", "--model", f"{plugin}:paper_model"]) == 0
    by_factory = json.loads(capsys.readouterr().out)
    assert by_factory["model"] == f"{plugin}:paper_model"
    for other in (by_class, by_factory):
        assert other["signals"] == default["signals"]
        assert other["learned"] == default["learned"]


def test_bad_teacher_module(tmp_path, capsys) -> None:
    code = main([*SIM, "--teacher", "nosuch.mod:X", "--out", str(tmp_path / "s.jsonl")])
    assert code == 2
    assert _one_line_error(capsys, "simulate") == (
        "bayesteach simulate: --teacher: cannot import module 'nosuch.mod' "
        "(from 'nosuch.mod:X'): no module named 'nosuch'")
    assert not (tmp_path / "s.jsonl").exists()


def test_bad_teacher_attribute(plugin, tmp_path, capsys) -> None:
    assert main([*SIM, "--teacher", f"{plugin}:Nope", "--out", str(tmp_path / "s.jsonl")]) == 2
    assert _one_line_error(capsys, "simulate") == (
        f"bayesteach simulate: --teacher: module {plugin!r} has no attribute 'Nope' "
        f"('Nope' not found in {plugin})")


def test_unknown_teacher_name_lists_valid(tmp_path, capsys) -> None:
    assert main([*SIM, "--teacher", "lazy", "--out", str(tmp_path / "s.jsonl")]) == 2
    from bayesteach.teaching import TEACHERS

    assert _one_line_error(capsys, "simulate") == (
        f"bayesteach simulate: --teacher: unknown teacher 'lazy'; valid: "
        f"{', '.join(sorted(TEACHERS))}, or an import path package.module:Name")


@pytest.mark.parametrize("command", ["infer", "simulate", "demo"])
def test_unknown_model(command, tmp_path, capsys) -> None:
    argv = {"infer": ["infer", str(PAPER_SESSION)],
            "simulate": [*SIM, "--out", str(tmp_path / "s.jsonl")],
            "demo": ["demo", "--quiet", "--no-store", "--out", str(tmp_path / "out")]}[command]
    from bayesteach.models import MODELS

    assert main([*argv, "--model", "nosuch"]) == 2
    assert _one_line_error(capsys, command) == (
        f"bayesteach {command}: --model: unknown model 'nosuch'; valid: "
        f"{', '.join(sorted(MODELS))}, or an import path package.module:Name")
    assert not (tmp_path / "s.jsonl").exists() and not (tmp_path / "out").exists()


def test_bad_model_path(capsys) -> None:
    assert main(["infer", str(PAPER_SESSION), "--model", "nosuch.mod:Model"]) == 2
    assert _one_line_error(capsys, "infer").endswith(": no module named 'nosuch'")


def test_help_names_the_defaults(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "package.module:Name" in text and f"(default: {DEFAULT_MODEL})" in text
    assert "(default: shaping)" in text
