"""`bayesteach infer`: the JSON contract (infer-json.md), the table, and bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from bayesteach.cli import main
from bayesteach.inference import CollapsedEngine
from bayesteach.replay import infer_session
from bayesteach.session import (
    Header,
    Session,
    SignalEvent,
    StateEvent,
    read_session,
    write_session,
)
from bayesteach.snapshot import Snapshot

EXAMPLE = Path(__file__).parents[1] / "examples" / "paper_session.jsonl"
BALLS = [[500.0, 800.0], [2200.0, 900.0], [1500.0, 2400.0]]


def _run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def _session_with_rejection(tmp_path):
    held1 = Snapshot([600, 800, math.pi], BALLS, 1)
    held2 = Snapshot([2100, 900, 0.0], BALLS, 2)
    events = [StateEvent(0.0, Snapshot([1300, 1400, 0.0], BALLS, 0)),
              SignalEvent(1.0, "reward", held1), SignalEvent(2.0, "reward", held1),
              SignalEvent(3.0, "point", held2),  # a kind this model does not know
              SignalEvent(4.0, "reward", held2),  # inconsistent: H_{i-1} = Mov forces H = 1
              SignalEvent(5.0, "reward", held1)]
    path = tmp_path / "s.jsonl"
    write_session(Session(Header(balls=(1, 2, 3), room=(3000.0, 3000.0)), events), path)
    return path


def test_json_contract_on_the_example(capsys):
    code, out, err = _run(capsys, "infer", str(EXAMPLE), "--model", "woodward2009",
                          "--engine", "collapsed", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["model"] == "woodward2009" and doc["engine"] == "collapsed"
    assert [s["signal"] for s in doc["signals"]] == list(range(1, 10))
    s1 = doc["signals"][0]
    assert set(s1) == {"signal", "t", "accepted", "mov", "wrt", "type", "entropy_bits"}
    assert list(s1["mov"]) == ["0", "1", "2", "3"] and list(s1["wrt"]) == ["1", "2", "3"]
    assert list(s1["type"]) == ["final", "attention", "distance"]
    assert set(s1["entropy_bits"]) == {"mov", "wrt"}
    for s in doc["signals"]:
        assert sum(s["mov"].values()) == pytest.approx(1.0, abs=1e-12)
        assert sum(s["type"].values()) == pytest.approx(1.0, abs=1e-12)
    learned = doc["learned"]
    assert (learned["mov"], learned["wrt"]) == (1, 2)
    assert 300 < learned["distance_mm"] < 340 and learned["probability"] > 0.99


def test_enumerate_and_collapsed_print_the_same_numbers(capsys):
    docs = []
    for engine in ("enumerate", "collapsed"):
        code, out, _ = _run(capsys, "infer", str(EXAMPLE), "--engine", engine, "--json")
        assert code == 0
        docs.append(json.loads(out))
    a, b = docs
    for sa, sb in zip(a["signals"], b["signals"], strict=True):
        for key in ("mov", "wrt", "type", "entropy_bits"):
            for k in sa[key]:
                assert sa[key][k] == pytest.approx(sb[key][k], abs=1e-9)
    assert a["learned"]["distance_mm"] == pytest.approx(b["learned"]["distance_mm"], abs=1e-9)


def test_rejected_signal_and_unknown_kind(capsys, tmp_path, caplog):
    code, out, _ = _run(capsys, "infer", str(_session_with_rejection(tmp_path)), "--json")
    assert code == 0
    sig = json.loads(out)["signals"]
    assert [s["accepted"] for s in sig] == [True, True, False, True]  # 'point' not numbered
    assert sig[2] == {"signal": 3, "t": 4.0, "accepted": False,
                      "reason": sig[2]["reason"]}
    assert sig[2]["reason"].startswith("inconsistent evidence")
    assert "unknown kind 'point'" in caplog.text


def test_table_output(capsys):
    code, out, _ = _run(capsys, "infer", str(EXAMPLE))
    assert code == 0
    lines = out.splitlines()
    assert lines[1].split()[:2] == ["signal", "t"]
    assert len([ln for ln in lines if ln[:6].strip().isdigit()]) == 9
    assert "learned: move ball 1 to" in out and "from ball 2" in out


def test_bad_file_exits_2_with_file_and_line(capsys, tmp_path):
    bad = tmp_path / "bad.jsonl"
    lines = EXAMPLE.read_text().splitlines()
    lines[3] = lines[3].replace('"held": 0', '"held": 7')
    bad.write_text("\n".join(lines) + "\n")
    code, out, err = _run(capsys, "infer", str(bad), "--json")
    assert code == 2 and out == ""
    assert err.startswith(f"{bad}:4: ") and "held" in err


def test_missing_file_and_version(capsys, tmp_path):
    code, out, err = _run(capsys, "infer", str(tmp_path / "nope.jsonl"))
    assert code == 2 and out == "" and "nope.jsonl" in err
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert "bayesteach 0.1.0" in capsys.readouterr().out


def test_console_script_runs_without_traceback(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text("not json\n")
    r = subprocess.run([sys.executable, "-m", "bayesteach.cli", "infer", str(bad)],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.startswith(f"{bad}:1: ")


def test_infer_builds_collapsed_without_type_histories(capsys, monkeypatch):
    """infer never samples: its collapsed engine keeps no type histories (memory flat, so a
    progress session is not stopped at 1,024 presses), and prints the same numbers."""
    built = []
    original = CollapsedEngine.__init__

    def spy(self, *args, **kwargs):
        built.append(kwargs.get("keep_type_history", True))
        original(self, *args, **kwargs)

    monkeypatch.setattr(CollapsedEngine, "__init__", spy)
    code, lean, _ = _run(capsys, "infer", str(EXAMPLE), "--json")
    assert code == 0 and built == [False]
    full = infer_session(read_session(EXAMPLE))           # the library default keeps them
    assert built == [False, True]
    assert json.loads(lean) == json.loads(json.dumps(full.to_json()))
