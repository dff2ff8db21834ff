"""The paper's figures (bayesteach.viz): they build, save as PNGs, and plot the right data."""

from __future__ import annotations

import math
import threading
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.image import imread

from bayesteach.geometry import distances, separations
from bayesteach.models import LearnedTask
from bayesteach.replay import infer_session
from bayesteach.session import Header, Session, SignalEvent, StateEvent, read_session
from bayesteach.snapshot import Snapshot
from bayesteach.viz import (
    ROBOT_COLOR,
    ball_color,
    convergence_figure,
    distance_figure,
    execution_figure,
    save_figures,
    trajectory_figure,
)
from bayesteach.viz.belief import (
    belief_history,
    comparison_figure,
    press_types_figure,
    separation_figure,
    session_truth,
)

EXAMPLE = Path(__file__).parents[1] / "examples" / "paper_session.jsonl"
RING = 63.5 + 35.0  # a held ball sits this far ahead of the robot's centre (physics.py)
BALLS = np.array([[700.0, 2000.0], [2300.0, 1000.0], [1550.0, 2550.0]])
DPI = 50  # small PNGs keep the suite fast; sizes scale with it


# ---------------------------------------------------------------------------------------------
# Sessions
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper() -> Session:
    return read_session(EXAMPLE)


@pytest.fixture(scope="module")
def paper_report(paper):
    return infer_session(paper)


def with_rejection(session: Session) -> Session:
    """The example with an impossible reward after the 4th: ball 2 held while ball 1 was.

    Once the robot holds Mov it keeps holding it (model.md, held-ball model), so every
    hypothesis gives this signal probability zero and the model rejects it.
    """
    events = list(session.events)
    where = [i for i, e in enumerate(events) if isinstance(e, SignalEvent)]
    fourth = events[where[3]]
    snap = fourth.snapshot
    bad = SignalEvent(fourth.t + 5.0, "reward", Snapshot(snap.robot, snap.balls, 2))
    events.insert(where[3] + 1, bad)
    return Session(session.header, events)


def single_signal() -> Session:
    """Start, one move towards ball 1, one reward."""
    start = Snapshot([1300.0, 1400.0, 0.0], BALLS, 0)
    there = Snapshot([1000.0, 1700.0, math.atan2(300.0, -300.0)], BALLS, 0)
    events = [StateEvent(0.0, start), StateEvent(4.0, there),
              SignalEvent(5.0, "reward", there), StateEvent(8.0, there)]
    return Session(Header(balls=(1, 2, 3), room=(3000.0, 3000.0)), events)


def execution_run(separation: float = 309.0, dt: float = 0.5) -> Session:
    """The robot performing "move ball 1 to about one foot from ball 2", by hand.

    It turns to ball 1 and drives until ball 1 is in the ring (98.5 mm ahead of its
    centre), captures it (``held = 1``; from then on ball 1 moves with the ring), turns
    towards ball 2 and drives until ball 1 is ``separation`` mm from ball 2.
    """
    speed, turn_rate = 200.0, 1.5  # mm/s, rad/s
    balls = BALLS.copy()
    pos = np.array([1300.0, 1400.0])
    heading, held, t = 0.0, 0, 0.0
    events: list = []

    def record() -> None:
        if held:
            balls[held - 1] = pos + RING * np.array([math.cos(heading), math.sin(heading)])
        events.append(StateEvent(t, Snapshot([*pos, heading], balls.copy(), held)))

    def turn_to(goal: float) -> None:
        nonlocal heading, t
        while abs(d := (goal - heading + math.pi) % (2 * math.pi) - math.pi) > 1e-9:
            heading += math.copysign(min(abs(d), turn_rate * dt), d)
            t += dt
            record()

    def drive(remaining: float) -> None:
        nonlocal pos, t
        while remaining > 1e-9:
            step = min(remaining, speed * dt)
            pos = pos + step * np.array([math.cos(heading), math.sin(heading)])
            remaining -= step
            t += dt
            record()

    record()
    to1 = BALLS[0] - pos
    turn_to(math.atan2(to1[1], to1[0]))
    drive(float(np.hypot(*to1)) - RING)
    held, t = 1, t + dt
    record()  # captured
    to2 = BALLS[1] - pos
    turn_to(math.atan2(to2[1], to2[0]))
    ball = pos + RING * np.array([math.cos(heading), math.sin(heading)])
    drive(float(np.hypot(*(BALLS[1] - ball))) - separation)
    header = Header(balls=(1, 2, 3), room=(3000.0, 3000.0), meta={"run": "execution"})
    return Session(header, events)


@pytest.fixture(scope="module")
def execution() -> Session:
    return execution_run()


def test_execution_run_is_what_it_claims(execution):
    last = execution.states[-1].snapshot
    assert last.held == 1
    assert separations(last)[1, 2] == pytest.approx(309.0, abs=1e-6)
    for e in execution.states:
        if e.snapshot.held == 1:
            assert distances(e.snapshot)[0] == pytest.approx(RING, abs=1e-9)
    # time strictly increases, so the run is a valid session
    t = [e.t for e in execution.events]
    assert all(b > a for a, b in zip(t, t[1:], strict=False))


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------


def png_ok(path: Path, size_in: tuple[float, float], dpi: int = DPI) -> np.ndarray:
    """Assert ``path`` is a non-empty PNG of ``size_in * dpi`` pixels, not blank."""
    assert path.is_file() and path.stat().st_size > 1000
    img = imread(path)
    assert img.shape[:2] == (round(size_in[1] * dpi), round(size_in[0] * dpi))
    assert img[..., :3].std() > 0.05  # not one flat colour
    return img


def lines_with_gid(ax, gid: str) -> list:
    return [ln for ln in ax.get_lines() if ln.get_gid() == gid]


# ---------------------------------------------------------------------------------------------
# Colours
# ---------------------------------------------------------------------------------------------


def test_ball_colours_are_fixed_and_distinct():
    rgb = [matplotlib.colors.to_rgb(ball_color(j)) for j in (1, 2, 3)]
    assert np.argmax(rgb[0]) == 0 and np.argmax(rgb[1]) == 1 and np.argmax(rgb[2]) == 2
    many = [ball_color(j) for j in range(0, 10)]
    assert len(set(many)) == 10 and many[0] == ROBOT_COLOR
    with pytest.raises(ValueError, match="ball must be"):
        ball_color(-1)


# ---------------------------------------------------------------------------------------------
# Fig. 3
# ---------------------------------------------------------------------------------------------


def test_trajectory_plots_path_rewards_and_balls(paper):
    fig = trajectory_figure(paper)
    (ax,) = fig.axes
    robot = np.array([e.snapshot.robot[:2] for e in paper.states])
    path = [ln for ln in ax.get_lines() if ln.get_label() == "robot path"]
    assert len(path) == 1
    np.testing.assert_array_equal(np.column_stack(path[0].get_data()), robot)

    rewards = paper.signals("reward")
    (squares,) = lines_with_gid(ax, "rewards")
    assert squares.get_marker() == "s"
    xy = np.column_stack(squares.get_data())
    assert len(xy) == len(rewards) == 9
    np.testing.assert_array_equal(xy, [e.snapshot.robot[:2] for e in rewards])

    # every reward number 1..9 appears exactly once among the labels
    numbers = []
    for text in ax.texts:
        for part in text.get_text().split(","):
            if "\u2013" in part:
                lo, hi = part.split("\u2013")
                numbers += range(int(lo), int(hi) + 1)
            else:
                numbers.append(int(part))
    assert sorted(numbers) == list(range(1, 10))
    # the 8th and 9th rewards are 5 mm apart: one label
    assert "8,9" in [t.get_text() for t in ax.texts]

    # balls: dotted path in the ball's colour from start to end; ball 1 moved
    for j in (1, 2, 3):
        dotted = [ln for ln in ax.get_lines()
                  if ln.get_linestyle() == ":" and ln.get_color() == ball_color(j)]
        assert len(dotted) == 1
        want = np.array([e.snapshot.balls[j - 1] for e in paper.states])
        np.testing.assert_array_equal(np.column_stack(dotted[0].get_data()), want)
    assert ax.get_aspect() == 1.0
    assert ax.get_xlim()[0] < 0 < 3000 < ax.get_xlim()[1]
    assert "mm" in ax.get_xlabel() and "mm" in ax.get_ylabel()


def test_trajectory_title_and_single_signal():
    fig = trajectory_figure(single_signal(), title="one press")
    (ax,) = fig.axes
    assert ax.get_title() == "one press"
    (squares,) = lines_with_gid(ax, "rewards")
    assert len(squares.get_xdata()) == 1
    assert [t.get_text() for t in ax.texts] == ["1"]


# ---------------------------------------------------------------------------------------------
# Fig. 5
# ---------------------------------------------------------------------------------------------


def check_distance_panel(ax, session: Session) -> None:
    t = np.array([e.t for e in session.states])
    want = np.array([distances(e.snapshot) for e in session.states])
    for j in range(1, session.header.n_balls + 1):
        (line,) = lines_with_gid(ax, f"ball {j}")
        np.testing.assert_array_equal(line.get_xdata(), t)
        np.testing.assert_allclose(line.get_ydata(), want[:, j - 1], rtol=0, atol=1e-9)
        assert line.get_color() == ball_color(j)
    vertical = lines_with_gid(ax, "reward")
    assert [ln.get_xdata()[0] for ln in vertical] == [e.t for e in session.signals("reward")]


def test_distance_figure_teaching_only(paper):
    fig = distance_figure(paper)
    (ax,) = fig.axes
    check_distance_panel(ax, paper)
    assert len(lines_with_gid(ax, "reward")) == 9
    assert "(s)" in ax.get_xlabel() and "(mm)" in ax.get_ylabel()


def test_distance_figure_with_execution(paper, execution):
    fig = distance_figure(paper, execution)
    left, right = fig.axes
    check_distance_panel(left, paper)
    check_distance_panel(right, execution)
    assert left.get_ylim() == right.get_ylim()
    # the execution run ends with ball 1 in the ring
    (ball1,) = lines_with_gid(right, "ball 1")
    assert ball1.get_ydata()[-1] == pytest.approx(RING)


def test_distance_figure_refuses_other_ball_count(paper):
    one = Session(Header(balls=(1,), room=(3000.0, 3000.0)),
                  [StateEvent(0.0, Snapshot([0.0, 0.0, 0.0], [[5.0, 5.0]], 0))])
    with pytest.raises(ValueError, match="balls"):
        distance_figure(paper, one)


# ---------------------------------------------------------------------------------------------
# Fig. 6
# ---------------------------------------------------------------------------------------------


def test_convergence_plots_the_report(paper_report):
    fig = convergence_figure(paper_report, n_balls=3)
    ax_mp, ax_mh, ax_wp, ax_wh = fig.axes[:4]
    x = [r.signal for r in paper_report.signals]
    for k in range(4):
        (line,) = lines_with_gid(ax_mp, f"mov={k}")
        assert list(line.get_xdata()) == x
        assert list(line.get_ydata()) == [r.marginals["mov"][k] for r in paper_report.signals]
    for k in (1, 2, 3):
        (line,) = lines_with_gid(ax_wp, f"wrt={k}")
        assert list(line.get_ydata()) == [r.marginals["wrt"][k] for r in paper_report.signals]
    (h,) = lines_with_gid(ax_mh, "H(mov)")
    assert list(h.get_ydata()) == [r.entropy_bits["mov"] for r in paper_report.signals]
    (hmax,) = lines_with_gid(ax_mh, "max entropy")
    assert hmax.get_ydata()[0] == pytest.approx(2.0)           # log2(B + 1)
    (hmax,) = lines_with_gid(ax_wh, "max entropy")
    assert hmax.get_ydata()[0] == pytest.approx(math.log2(3))  # log2(B)
    assert hmax.get_linestyle() == "--"
    assert not lines_with_gid(ax_mp, "rejected")


def test_convergence_marks_and_skips_rejected(paper):
    report = infer_session(with_rejection(paper))
    assert [r.signal for r in report.signals if not r.accepted] == [5]
    fig = convergence_figure(report, n_balls=3)
    for ax in fig.axes[:4]:
        (mark,) = lines_with_gid(ax, "rejected")
        assert list(mark.get_xdata()) == [5] and mark.get_marker() == "x"
    (line,) = lines_with_gid(fig.axes[0], "mov=1")
    assert 5 not in list(line.get_xdata()) and len(line.get_xdata()) == 9
    assert "1 rejected" in fig.get_suptitle()


def test_convergence_single_signal():
    report = infer_session(single_signal())
    fig = convergence_figure(report, n_balls=3)
    (line,) = lines_with_gid(fig.axes[0], "mov=1")
    assert list(line.get_xdata()) == [1]


def test_convergence_checks_n_balls(paper_report):
    with pytest.raises(ValueError, match="n_balls=4 does not match"):
        convergence_figure(paper_report, n_balls=4)
    with pytest.raises(ValueError, match="positive integer"):
        convergence_figure(paper_report, n_balls=0)


# ---------------------------------------------------------------------------------------------
# Fig. 4
# ---------------------------------------------------------------------------------------------


def test_execution_figure_annotates_separation(execution):
    learned = LearnedTask(mov=1, wrt=2, distance_mm=305.0, probability=0.99)
    fig = execution_figure(execution, learned)
    (ax,) = fig.axes
    assert ax.get_title().endswith("\nball 1 at 309 mm from ball 2, target 305 mm")
    assert "309 mm" in [t.get_text() for t in ax.texts]
    final = execution.states[-1].snapshot
    (link,) = [ln for ln in ax.get_lines() if ln.get_label().startswith("final separation")]
    np.testing.assert_allclose(np.column_stack(link.get_data()), final.balls[:2])
    assert not lines_with_gid(ax, "rewards")


def test_execution_figure_without_distance_and_bad_ball(execution):
    fig = execution_figure(execution, LearnedTask(mov=0, wrt=3, distance_mm=None,
                                                  probability=0.4))
    robot_to_3 = separations(execution.states[-1].snapshot)[0, 3]
    assert fig.axes[0].get_title().endswith(
        f"\nrobot at {robot_to_3:.0f} mm from ball 3, no target distance learned")
    with pytest.raises(ValueError, match="names a ball"):
        execution_figure(execution, LearnedTask(mov=1, wrt=4, distance_mm=1.0,
                                                probability=1.0))


# ---------------------------------------------------------------------------------------------
# PNGs
# ---------------------------------------------------------------------------------------------


def test_save_figures_writes_pngs(tmp_path, paper, paper_report, execution):
    out = tmp_path / "a" / "b"
    paths = save_figures(out, paper, paper_report, execution, dpi=DPI)
    assert set(paths) == {"trajectory", "distances", "convergence", "types", "execution"}
    assert {p.name for p in out.iterdir()} == {f"{n}.png" for n in paths}
    png_ok(paths["trajectory"], (9.0, 6.6))
    png_ok(paths["execution"], (9.0, 6.6))
    png_ok(paths["distances"], (13.0, 4.6))
    png_ok(paths["convergence"], (12.5, 7.2))


def test_save_figures_without_execution(tmp_path, paper):
    session = with_rejection(paper)
    paths = save_figures(tmp_path, session, infer_session(session), dpi=DPI)
    assert set(paths) == {"trajectory", "distances", "convergence", "types"}
    png_ok(paths["distances"], (7.5, 4.6))
    single = single_signal()
    paths = save_figures(tmp_path / "one", single, infer_session(single), dpi=DPI)
    for p in paths.values():
        assert p.stat().st_size > 1000


def test_figures_from_threads(paper, paper_report):
    """No pyplot: figures made in parallel threads do not interfere."""
    sizes: dict[int, tuple] = {}
    errors: list[BaseException] = []

    def work(i: int) -> None:
        try:
            fig = convergence_figure(paper_report, n_balls=3) if i % 2 else \
                distance_figure(paper)
            fig.canvas.draw()
            sizes[i] = fig.canvas.get_width_height()
        except BaseException as exc:  # reported below, so the test fails on it
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    assert sizes[0] == sizes[2] and sizes[1] == sizes[3] and sizes[0] != sizes[1]


# ---------------------------------------------------------------------------------------------
# Any registered model: the progress model's task variables, separation, press types
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def progress_report(paper):
    return infer_session(paper, "progress")


@pytest.fixture(scope="module")
def progress_history(paper):
    return belief_history(paper, "progress")


def test_convergence_rows_are_the_models_task_variables(progress_report):
    fig = convergence_figure(progress_report, n_balls=3)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[:6] == [
        "P(Mov = k) after each signal", "Entropy of Mov after each signal",
        "P(WRT = k) after each signal", "Entropy of WRT after each signal",
        "P(separation) after each signal", "Entropy of separation after each signal"]
    ax_mp, _, _, _, ax_sp, ax_sh = fig.axes[:6]
    (line,) = lines_with_gid(ax_mp, "mov=0")
    assert line.get_label() == "Mov = 0 (the robot itself)"
    # the separation grid (59 values) is a heat map: one column per signal
    (im,) = ax_sp.images
    grid = im.get_array()
    n = len(progress_report.signals)
    assert grid.shape == (59, n)
    np.testing.assert_allclose(grid[:, -1],
                               list(progress_report.signals[-1].marginals["separation"].values()))
    (hmax,) = lines_with_gid(ax_sh, "max entropy")
    assert hmax.get_ydata()[0] == pytest.approx(math.log2(59))
    want = progress_report.posterior.max_entropy("separation")
    assert hmax.get_ydata()[0] == pytest.approx(want)
    assert fig.get_suptitle().startswith("Convergence of Mov, WRT and separation (9 signals")
    described = progress_report.posterior.model.describe(progress_report.learned)
    assert fig.get_suptitle().endswith(f"; learned: {described})")


def test_belief_history_matches_the_report(paper, progress_report, progress_history):
    h = progress_history
    assert h.names == ("mov", "wrt", "separation")
    assert len(h.steps) == len(progress_report.signals) == 9
    for step, rep in zip(h.steps, progress_report.signals, strict=True):
        assert step.joint.sum() == pytest.approx(1.0)
        sep = step.joint.sum(axis=(0, 1))
        np.testing.assert_allclose(sep, list(rep.marginals["separation"].values()), atol=1e-12)
        mov = step.joint.sum(axis=(1, 2))
        np.testing.assert_allclose(mov, list(rep.marginals["mov"].values()), atol=1e-12)
    # right after the last press: the posterior of the session cut there (the report's own
    # posterior has also seen the silence after it)
    events = list(paper.events)
    cut = max(i for i, e in enumerate(events) if isinstance(e, SignalEvent))
    upto = infer_session(Session(paper.header, events[: cut + 1]), "progress")
    last = h.steps[-1]
    assert last.learned == upto.learned
    cond = h.conditional(last, "separation", {"mov": last.learned.mov, "wrt": last.learned.wrt})
    _, want = h.model.separation_curve(upto.posterior, last.learned.mov, last.learned.wrt)
    np.testing.assert_allclose(cond, want, atol=1e-12)


def test_separation_figure_curves_and_truth(progress_history):
    h = progress_history
    truth = session_truth(Session(Header(balls=(1, 2, 3), room=(3000.0, 3000.0),
                                         meta={"task": {"mov": 1, "wrt": 2,
                                                        "distance_mm": 305.0}}), []))
    assert (truth.mov, truth.wrt, truth.distance_mm) == (1, 2, 305.0)
    fig = separation_figure(h, truth=truth)
    ax_c, ax_h = fig.axes[:2]
    lt = h.steps[-1].learned
    mov, wrt = h.model.value_label("mov", lt.mov), h.model.value_label("wrt", lt.wrt)
    assert fig.get_suptitle().endswith(f"given Mov = {mov}, WRT = {wrt} (the learned pair)")
    assert ax_c.get_xlabel() == "target separation (mm)"
    assert ax_h.get_ylabel() == "target separation (mm)"
    # one curve per press, stacked at its press number, on one scale
    for step in h.steps:
        (line,) = lines_with_gid(ax_c, f"press {step.signal}")
        np.testing.assert_array_equal(line.get_xdata(), h.values[2])
        p = h.conditional(step, "separation", {"mov": lt.mov, "wrt": lt.wrt})
        y = np.asarray(line.get_ydata()) - step.signal
        assert np.argmax(y) == np.argmax(p)
        assert y.min() >= 0.0
    (true_line,) = lines_with_gid(ax_c, "truth")
    assert true_line.get_xdata()[0] == 305.0
    (im,) = ax_h.images
    assert im.get_array().shape == (59, len(h.steps))


def test_press_types_figure_stacks_each_press(progress_report):
    fig = press_types_figure(progress_report, type_names=("mistake", "facing", "progress",
                                                          "capture", "target", "repeat"))
    (ax,) = fig.axes
    containers = ax.containers
    assert [c.get_label() for c in containers] == ["mistake", "facing", "progress",
                                                   "capture", "target", "repeat"]
    tops = np.zeros(len(progress_report.signals))
    for c in containers:
        heights = [b.get_height() for b in c]
        want = [r.type[c.get_label()] for r in progress_report.signals]
        np.testing.assert_allclose(heights, want)
        tops += heights
    np.testing.assert_allclose(tops, 1.0)
    assert ax.get_ylabel() == "P(type of this press)" and ax.get_xlabel() == "press"


def test_press_types_figure_woodward(paper_report):
    fig = press_types_figure(paper_report)
    assert [c.get_label() for c in fig.axes[0].containers] == ["final", "attention",
                                                               "distance"]


def test_comparison_figure(paper, progress_history):
    wood = belief_history(paper, "woodward2009")
    truth = LearnedTask(mov=1, wrt=2, distance_mm=305.0, probability=1.0)
    fig = comparison_figure({"woodward2009": wood, "progress": progress_history}, truth)
    ax_pp, ax_pt, ax_sp, ax_st = fig.axes
    for name, h in (("woodward2009", wood), ("progress", progress_history)):
        (line,) = lines_with_gid(ax_pp, f"{name} pair")
        want = [float(s.joint[1, 1].sum()) for s in h.steps]  # Mov = 1, WRT = 2
        np.testing.assert_allclose(line.get_ydata(), want)
        assert line.get_label().startswith(f"{name} (9 presses")
        (sep,) = lines_with_gid(ax_sp, f"{name} separation")
        got = np.asarray(sep.get_ydata(), dtype=float)
        want = [np.nan if s.learned.distance_mm is None else s.learned.distance_mm
                for s in h.steps]
        np.testing.assert_allclose(got, want)
    assert ax_pp.get_ylabel() == "P(Mov = 1, WRT = 2)"
    assert ax_pt.get_xlabel() == "teaching time (s)" and ax_sp.get_xlabel() == "press"
    (true_line,) = lines_with_gid(ax_st, "truth")
    assert true_line.get_ydata()[0] == 305.0


def test_save_figures_progress(tmp_path, paper, progress_report, progress_history, execution):
    paths = save_figures(tmp_path, paper, progress_report, execution, dpi=DPI,
                         history=progress_history)
    assert set(paths) == {"trajectory", "distances", "convergence", "types", "separation",
                          "execution"}
    png_ok(paths["convergence"], (12.5, 7.2 / 2 * 3))
    png_ok(paths["separation"], (12.5, 5.2))
    png_ok(paths["types"], (10.0, 4.4))
