"""``bayesteach bench``'s progress section (issue 10): runs in --quick mode, sane numbers."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest

from bayesteach import benchmark as B
from bayesteach.inference.base import Engine
from bayesteach.models import DEFAULT_MODEL, MODELS
from bayesteach.teaching import TEACHERS, loop
from bayesteach.teaching.actions import InfoSelector, SampleSelector


@pytest.fixture(scope="module")
def result():
    cfg = replace(B.BenchConfig.quick(), sections=("progress",))
    return B.run_benchmarks(cfg, log=lambda s: None)


def _positive(x) -> bool:
    return isinstance(x, float | int) and math.isfinite(x) and x > 0


def test_quick_progress_section_rows(result):
    rows = result["rows"]
    assert {r["kind"] for r in rows} == {"session_speed", "session_breakdown",
                                         "progress_scaling", "progress_growth"}
    speed = {r["model"]: r for r in rows if r["kind"] == "session_speed"}
    assert set(speed) == {DEFAULT_MODEL, "progress", "woodward2009"}
    assert speed[DEFAULT_MODEL]["selector"] == speed["progress"]["selector"] == "info"
    assert speed["woodward2009"]["selector"] == "sample"
    for r in speed.values():
        assert r["sessions"] == len(B.BenchConfig.quick().progress_seeds)
        for k in ("simulated_s", "wall_s", "simulated_s_per_wall_s",
                  "simulated_s_per_wall_s_median"):
            assert _positive(r[k]), (r["model"], k, r[k])
        assert r["presses"] > 0


def test_quick_breakdown_adds_up(result):
    rows = result["rows"]
    presses = {r["model"]: r["presses"] for r in rows if r["kind"] == "session_speed"}
    for model in B.SESSION_MODELS:
        br = {r["part"]: r for r in rows
              if r["kind"] == "session_breakdown" and r["model"] == model}
        assert list(br) == list(B.PARTS)
        assert sum(r["share"] for r in br.values()) == pytest.approx(1.0, abs=1e-9)
        # the instrumented re-run is the same session: one update per press
        assert br["engine.update"]["calls"] == presses[model]
        for part in ("controller", "physics", "teacher", "engine.watch", "engine.update",
                     "select", "execution"):
            assert br[part]["calls"] > 0 and _positive(br[part]["per_call_us_median"])
            assert _positive(br[part]["ms_per_simulated_s"])
    # progress watches every recorded state; its watch costs more than the paper's no-op
    wp = {r["model"]: r for r in rows if r["kind"] == "session_breakdown"
          and r["part"] == "engine.watch"}
    assert wp[DEFAULT_MODEL]["per_call_us_median"] > wp["woodward2009"]["per_call_us_median"]


def test_quick_scaling_rows(result):
    sc = [r for r in result["rows"] if r["kind"] == "progress_scaling"]
    assert len(sc) == len(B.BenchConfig.quick().progress_grids)
    s = [r["n_static"] for r in sc]
    assert s == sorted(s) and len(set(s)) == len(s)
    for r in sc:
        assert r["n_static"] == r["n_tasks"] * r["n_habits"]
        assert r["n_tasks"] % 9 == 0          # 9 (mov, wrt) pairs with 3 balls
        for op in ("watch", "update", "select"):
            assert r[f"{op}_calls"] > 0
            assert _positive(r[f"{op}_us_median"]) and _positive(r[f"{op}_us_p90"])
    # the default model's own grid is among them
    assert {r["n_static"] for r in sc} >= {MODELS[DEFAULT_MODEL]().static_values.shape[0]}
    growth = {r["op"]: r for r in result["rows"] if r["kind"] == "progress_growth"}
    assert set(growth) == {"watch", "update", "select"}
    for r in growth.values():
        assert math.isfinite(r["exponent"])


def test_result_is_json_and_report_section(result, tmp_path):
    json.dumps(result)
    lines = B.progress_report_lines(result)
    text = "\n".join(lines)
    assert lines[0] == B.PROGRESS_HEADING
    assert f"| {DEFAULT_MODEL} | info |" in text and "| woodward2009 | sample |" in text
    n_static = MODELS[DEFAULT_MODEL]().static_values.shape[0]
    assert "| engine.watch |" in text and f"{n_static:,}" in text
    # spliced into an existing report: the rest is kept, a second run replaces, not repeats
    path = tmp_path / "BENCHMARKS.md"
    path.write_text("# Benchmarks\n\n## Simulator\n\n- fast\n\nReproduce: `x`.\n")
    B.update_report_section(result, path)
    B.update_report_section(result, path)
    out = path.read_text()
    assert out.count(B.PROGRESS_HEADING) == 1
    assert out.startswith("# Benchmarks\n\n## Simulator\n\n- fast\n")
    assert out.rstrip().endswith("Reproduce: `x`.")
    assert out.index(B.PROGRESS_HEADING) < out.index("Reproduce:")


def test_full_report_has_progress_section(result, tmp_path):
    written = B.write_report(result, tmp_path / "BENCHMARKS.md", "bayesteach bench --quick")
    assert B.PROGRESS_HEADING in (tmp_path / "BENCHMARKS.md").read_text()
    assert tmp_path / "BENCHMARKS.md" in written


def test_timing_wrappers_are_removed(result):
    # the breakdown patches classes and a module while it runs; nothing may stay patched
    assert Engine.watch.__qualname__ == "Engine.watch"
    assert Engine.update.__qualname__ == "Engine.update"
    assert InfoSelector.select.__qualname__ == "InfoSelector.select"
    assert SampleSelector.select.__qualname__ == "SampleSelector.select"
    assert loop.GoalFollower.step.__qualname__ == "GoalFollower.step"
    assert loop.signal_report.__name__ == "signal_report"
    assert loop.make_model.__name__ == "make_model"
    assert "observe" not in vars(TEACHERS["shaping"])


def test_unknown_section_is_refused():
    with pytest.raises(ValueError, match="unknown bench sections"):
        B.run_benchmarks(replace(B.BenchConfig.quick(), sections=("latncy",)))


def test_camera_section_rows_and_report():
    r = B.run_benchmarks(replace(B.BenchConfig.quick(), sections=("camera",)))
    rows = [x for x in r["rows"] if x["kind"] == "camera"]
    assert [x["case"] for x in rows] == [c[0] for c in B.CAMERA_CASES]
    for x in rows:
        assert x["frames"] == B.BenchConfig.quick().camera_frames
        assert x["track_ms_median"] > 0 and x["render_ms_median"] > 0
        # what the tracker read is the simulated world (the accuracy bounds)
        assert x["robot_mm"][1] <= 25.0 and x["heading_deg"][1] <= 5.0
        assert x["balls_mm"][1] <= 30.0 and x["held_right"] >= 0.9
    text = "\n".join(B.camera_report_lines(r))
    assert text.startswith(B.CAMERA_HEADING) and text.count("\n| ") == 1 + len(rows)
