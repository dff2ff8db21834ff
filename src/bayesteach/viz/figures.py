"""The paper's result figures (Woodward & Wood 2009, section VII, Figs. 3-6).

Every function builds and returns a :class:`matplotlib.figure.Figure` with an Agg canvas
attached; nothing goes through :mod:`matplotlib.pyplot` and no ``rcParams`` are changed, so
the figures can be made from several threads at once (a web server) and on a headless
machine.

* :func:`trajectory_figure` -- Fig. 3: the robot's path, the balls' paths and the places
  where the rewards were received, in the room (mm).
* :func:`execution_figure` -- Fig. 4: the same for the robot performing the learned task,
  with the final separation of the moved ball from its reference ball.
* :func:`distance_figure` -- Fig. 5: distance from the robot to each ball vs. time, with the
  reward times, for a teaching session and optionally an execution run.
* :func:`convergence_figure` -- Fig. 6: the posterior marginals of ``Mov`` and ``WRT`` and
  their entropies after each signal.
* :func:`save_figures` -- all of them as PNG files.

Colours are fixed per ball in every figure (:func:`ball_color`): ball 1 red, ball 2 green,
ball 3 blue, further balls from a qualitative palette; the robot is dark grey.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle
from matplotlib.ticker import MaxNLocator

from bayesteach.geometry import distances, separations
from bayesteach.models import LearnedTask
from bayesteach.replay import InferenceReport, SignalReport, make_model
from bayesteach.session import Session, SignalEvent

__all__ = [
    "ROBOT_COLOR",
    "ball_color",
    "convergence_figure",
    "distance_figure",
    "execution_figure",
    "save_figures",
    "trajectory_figure",
]

ROBOT_COLOR = "#404040"
"""The robot's colour (dark grey) in every figure."""

_BALL_COLORS = (
    "#d62728",  # ball 1: red
    "#2ca02c",  # ball 2: green
    "#1f77b4",  # ball 3: blue
    # further balls: the rest of matplotlib's qualitative "tab10", grey left out
    "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf",
)
_VARIABLE_NAMES = {"mov": "Mov", "wrt": "WRT"}  # as the paper writes them
_MAX_LINES = 8              # a variable with more values is drawn as a heat map (Fig. 6)
_VALUE_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                 "#e377c2", "#7f7f7f")
_REWARD_COLOR = "#f2b705"   # the reward squares (amber: none of the ball colours)
_REJECT_COLOR = "black"

# figure sizes in inches; the PNG is size * dpi pixels
_SIZE_TRAJECTORY = (9.0, 6.6)
_SIZE_DISTANCE = (7.5, 4.6)
_SIZE_DISTANCE_WITH_EXECUTION = (13.0, 4.6)
_SIZE_CONVERGENCE = (12.5, 7.2)

_REWARD_MARKER_PT = 9.0     # side of a reward square, points
_BALL_MARKER_PT = 10.0      # ball circles: about a 70 mm ball in a 3 m room on this figure


def ball_color(ball: int) -> str:
    """The colour of ball ``ball`` (1-based) in every figure; 0 is the robot.

    Parameters
    ----------
    ball : int
        A ball id ``1..B``, or 0 for the robot.

    Returns
    -------
    str
        A hex colour.
    """
    if ball < 0:
        raise ValueError(f"ball must be 0 (the robot) or a ball id >= 1, got {ball}")
    if ball == 0:
        return ROBOT_COLOR
    return _BALL_COLORS[(ball - 1) % len(_BALL_COLORS)]


def _new_figure(size: tuple[float, float], layout: str = "constrained") -> Figure:
    """A figure drawn by Agg (no pyplot, no global state).

    ``layout="compressed"`` is constrained layout for fixed-aspect axes (the room plots).
    """
    fig = Figure(figsize=size, layout=layout)
    FigureCanvasAgg(fig)
    return fig


# ---------------------------------------------------------------------------------------------
# What a session holds, as arrays
# ---------------------------------------------------------------------------------------------


def _trajectory(session: Session) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``state`` events as arrays (session-format.md: later states are the trajectory).

    Returns
    -------
    t : (N,) ndarray of float64
        Seconds since the start.
    robot : (N, 3) ndarray of float64
        ``[x_mm, y_mm, heading_rad]``.
    balls : (N, B, 2) ndarray of float64
        Ball centres.
    """
    states = session.states
    if not states:
        raise ValueError("session has no 'state' events: nothing to plot")
    t = np.array([e.t for e in states])
    robot = np.array([e.snapshot.robot for e in states])
    balls = np.array([e.snapshot.balls for e in states])
    return t, robot, balls


# ---------------------------------------------------------------------------------------------
# Fig. 3 / Fig. 4: the room seen from above
# ---------------------------------------------------------------------------------------------


def _compact_numbers(numbers: Sequence[int]) -> str:
    """``[7]`` -> ``"7"``, ``[8, 9]`` -> ``"8,9"``, ``[7, 8, 9]`` -> ``"7-9"``."""
    if len(numbers) >= 3 and list(numbers) == list(range(numbers[0], numbers[-1] + 1)):
        return f"{numbers[0]}\u2013{numbers[-1]}"
    return ",".join(str(n) for n in numbers)


def _densify(polyline: np.ndarray, step: float) -> np.ndarray:
    """Points along ``polyline`` ((m, 2)) no more than ``step`` apart, vertices included."""
    out = [polyline[:1]]
    for a, b in zip(polyline[:-1], polyline[1:], strict=True):
        n = max(1, math.ceil(np.hypot(*(b - a)) / step))
        out.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.vstack(out)


def _label_rewards(ax: Axes, xy: np.ndarray, avoid: Sequence[np.ndarray]) -> list[str]:
    """Number the reward squares at ``xy`` ((n, 2), mm) 1..n, without labels overlapping.

    Squares that overlap on the page (the paper's "the last two overlap the 7th") share one
    label (``"8,9"``). Each label goes on the side of its square(s) farthest from the other
    squares, the polylines ``avoid`` (each (m, 2), mm: the robot's and the balls' paths) and
    the labels placed so far. Returns the label texts, in placement order.
    """
    fig = ax.get_figure()
    fig.draw_without_rendering()  # settle the layout so that transData is final
    px_per_pt = fig.dpi / 72.0
    pts = ax.transData.transform(xy)               # (n, 2) pixels
    side = _REWARD_MARKER_PT * px_per_pt
    fixed = np.vstack([np.empty((0, 2))]
                      + [_densify(ax.transData.transform(line), side / 3) for line in avoid])
    clusters: list[list[int]] = []
    for i, p in enumerate(pts):
        near = [c for c in clusters if np.hypot(*(pts[c[0]] - p)) < 0.9 * side]
        if near:
            near[0].append(i)
        else:
            clusters.append([i])
    fontsize = 9.0
    # label sides, as (x, y) signs: the four corners first, then above and below
    sides = [(1, 1), (1, -1), (-1, 1), (-1, -1), (0, 1), (0, -1)]
    placed: list[np.ndarray] = []                  # label centres, pixels
    texts = []
    for members in clusters:
        text = _compact_numbers([m + 1 for m in members])
        anchor = pts[members].mean(axis=0)
        half = np.array([0.3 * fontsize * len(text), 0.5 * fontsize]) * px_per_pt + 2.0
        others = np.vstack([np.delete(pts, members, axis=0), fixed, *placed])
        best, best_gap, best_centre = sides[0], -math.inf, anchor
        for sx, sy in sides:
            centre = anchor + np.array([sx, sy]) * (0.5 * side + half)
            gap = float(np.min(np.hypot(*(others - centre).T))) if len(others) else math.inf
            if gap > best_gap:
                best, best_gap, best_centre = (sx, sy), gap, centre
            if gap > 2.5 * side:
                break
        sx, sy = best
        pad = 0.5 * _REWARD_MARKER_PT + 1.5
        ax.annotate(
            text, xy=xy[members].mean(axis=0), xytext=(sx * pad, sy * pad),
            textcoords="offset points",
            ha={1: "left", -1: "right", 0: "center"}[sx], va="bottom" if sy > 0 else "top",
            fontsize=fontsize, fontweight="bold", color="black", zorder=8,
            bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.75},
        )
        placed.append(best_centre[None, :])
        texts.append(text)
    return texts


def _draw_room(ax: Axes, session: Session) -> tuple[list[Line2D], np.ndarray, list]:
    """Room, robot path and start, ball paths, reward squares on ``ax``.

    Returns
    -------
    handles : list of Line2D
        For the legend.
    rewards : (n, 2) ndarray of float64
        The reward squares (robot positions at the rewards), mm.
    paths : list of (N, 2) ndarray of float64
        The robot's path, then each ball's, mm.
    """
    width, height = session.header.room
    _, robot, balls = _trajectory(session)
    n_balls = balls.shape[1]

    ax.add_patch(Rectangle((0.0, 0.0), width, height, fill=False, ec="black", lw=1.5,
                           zorder=1))
    margin = 0.03 * max(width, height)
    ax.set_xlim(-margin, width + margin)
    ax.set_ylim(-margin, height + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_axisbelow(True)  # the grid under the room's outline
    ax.grid(True, color="0.92", lw=0.6)

    handles: list[Line2D] = []
    (path,) = ax.plot(robot[:, 0], robot[:, 1], color=ROBOT_COLOR, lw=1.6, zorder=3,
                      label="robot path")
    handles.append(path)
    x0, y0, h0 = robot[0]
    # a triangle pointing along the start heading (marker angle 0 points up, +y)
    start = Line2D([x0], [y0], ls="none", marker=(3, 0, math.degrees(h0) - 90.0),
                   ms=12, mfc=ROBOT_COLOR, mec="white", mew=0.8, zorder=7,
                   label=f"robot start ({x0:.0f}, {y0:.0f}) mm")
    ax.add_line(start)
    handles.append(start)

    for j in range(1, n_balls + 1):
        c = ball_color(j)
        bx, by = balls[:, j - 1, 0], balls[:, j - 1, 1]
        ax.plot(bx, by, ls=":", lw=1.8, color=c, zorder=2)
        ax.plot(bx[:1], by[:1], ls="none", marker="o", ms=_BALL_MARKER_PT, mfc="white",
                mec=c, mew=2.0, zorder=6, gid=f"ball {j} start")
        ax.plot(bx[-1:], by[-1:], ls="none", marker="o", ms=_BALL_MARKER_PT, mfc=c,
                mec=c, mew=2.0, zorder=6, gid=f"ball {j} end")
        handles.append(Line2D([], [], ls=":", lw=1.8, color=c, marker="o",
                              ms=_BALL_MARKER_PT * 0.8, mfc=c, mec=c, label=f"ball {j}"))
    handles.append(Line2D([], [], ls="none", marker="o", ms=_BALL_MARKER_PT * 0.8,
                          mfc="white", mec="0.35", mew=2.0, label="ball start"))
    handles.append(Line2D([], [], ls="none", marker="o", ms=_BALL_MARKER_PT * 0.8,
                          mfc="0.35", mec="0.35", mew=2.0, label="ball end"))

    rewards = session.signals("reward")
    xy = np.array([e.snapshot.robot[:2] for e in rewards]).reshape(-1, 2)
    if rewards:
        (squares,) = ax.plot(xy[:, 0], xy[:, 1], ls="none", marker="s", ms=_REWARD_MARKER_PT,
                             mfc=_REWARD_COLOR, mec="black", mew=1.0, alpha=0.9, zorder=5,
                             label="reward (robot position)" if len(rewards) == 1
                             else f"rewards 1..{len(rewards)} (robot position)")
        squares.set_gid("rewards")
        handles.append(squares)
    paths = [robot[:, :2]] + [balls[:, j] for j in range(n_balls)]
    return handles, xy, paths


def _finish_room(fig: Figure, ax: Axes, handles: list[Line2D], rewards: np.ndarray,
                 paths: list) -> None:
    """Legend outside on the right, then the reward numbers (they need the final layout)."""
    fig.legend(handles=handles, loc="outside right upper", fontsize=9, frameon=False)
    if len(rewards):
        _label_rewards(ax, rewards, paths)


def trajectory_figure(session: Session, *, title: str | None = None) -> Figure:
    """Fig. 3: the teaching session seen from above.

    The room outline (header ``room``), the robot's path from its ``state`` events with a
    triangle at the start pointing along the start heading, each ball's start (open circle)
    and end (filled circle) with its path dotted between, and a square at the robot's
    position for each ``reward`` signal, numbered 1..n in time order.

    Parameters
    ----------
    session : Session
    title : str, optional
        Defaults to one naming the number of rewards and the duration.

    Returns
    -------
    Figure
        One axes, equal aspect, in millimetres. The reward squares are the ``Line2D`` with
        gid ``"rewards"``.
    """
    fig = _new_figure(_SIZE_TRAJECTORY, layout="compressed")
    ax = fig.add_subplot()
    handles, rewards, paths = _draw_room(ax, session)
    n = len(rewards)
    if title is None:
        title = (f"Teaching session: trajectory and reinforcements "
                 f"({n} reward{'s' if n != 1 else ''}, {session.duration:.0f} s)")
    ax.set_title(title)
    _finish_room(fig, ax, handles, rewards, paths)
    return fig


def execution_figure(execution_session: Session, learned: LearnedTask) -> Figure:
    """Fig. 4: the robot performing the learned task, seen from above.

    As :func:`trajectory_figure`, plus, at the last state, the separation of ball
    ``learned.mov`` (the robot when ``mov == 0``) from ball ``learned.wrt``: a line between
    them labelled with its length, a dashed circle of radius ``learned.distance_mm`` around
    the reference ball, and the title's second line "ball 1 at 309 mm from ball 2, target
    305 mm".

    Parameters
    ----------
    execution_session : Session
        The execution run.
    learned : LearnedTask
        The task the run performs (``InferenceReport.learned``).

    Returns
    -------
    Figure
    """
    n_balls = execution_session.header.n_balls
    if not 0 <= learned.mov <= n_balls or not 1 <= learned.wrt <= n_balls:
        raise ValueError(
            f"learned task (mov={learned.mov}, wrt={learned.wrt}) names a ball the "
            f"execution session does not have (balls 1..{n_balls})"
        )
    fig = _new_figure(_SIZE_TRAJECTORY, layout="compressed")
    ax = fig.add_subplot()
    handles, rewards, paths = _draw_room(ax, execution_session)

    final = execution_session.states[-1].snapshot
    points = np.vstack([final.robot[:2], final.balls])  # index 0 the robot, as separations
    sep = float(separations(final)[learned.mov, learned.wrt])
    a, b = points[learned.mov], points[learned.wrt]
    mover = "robot" if learned.mov == 0 else f"ball {learned.mov}"
    (link,) = ax.plot([a[0], b[0]], [a[1], b[1]], color="black", lw=1.2, zorder=4,
                      label=f"final separation {sep:.0f} mm")
    handles.append(link)
    if learned.distance_mm is not None:
        ax.add_patch(Circle(b, learned.distance_mm, fill=False, ls="--", lw=1.2,
                            ec=ball_color(learned.wrt), zorder=2))
        handles.append(Line2D([], [], ls="--", lw=1.2, color=ball_color(learned.wrt),
                              label=f"target {learned.distance_mm:.0f} mm "
                                    f"from ball {learned.wrt}"))
        target = f"target {learned.distance_mm:.0f} mm"
        goal = f"move {mover} to {learned.distance_mm:.0f} mm from ball {learned.wrt}"
    else:
        target = "no target distance learned"
        goal = f"move {mover} with respect to ball {learned.wrt}"
    mid = 0.5 * (a + b)
    ax.annotate(f"{sep:.0f} mm", xy=mid, xytext=(6, 6), textcoords="offset points",
                fontsize=9, zorder=8,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                      "alpha": 0.8})
    ax.set_title(f"Execution of the learned task: {goal} (P = {learned.probability:.2f})\n"
                 f"{mover} at {sep:.0f} mm from ball {learned.wrt}, {target}", fontsize=11)
    _finish_room(fig, ax, handles, rewards, paths)
    return fig


# ---------------------------------------------------------------------------------------------
# Fig. 5: distances vs. time
# ---------------------------------------------------------------------------------------------


def _draw_distances(ax: Axes, session: Session, title: str) -> list[Line2D]:
    """``D(j)`` vs. time for each ball, and a numbered dashed line at each reward time."""
    t, _, _ = _trajectory(session)
    dist = np.array([distances(e.snapshot) for e in session.states])  # (N, B): D(j)
    handles = []
    for j in range(1, dist.shape[1] + 1):
        (line,) = ax.plot(t, dist[:, j - 1], color=ball_color(j), lw=1.8, label=f"ball {j}",
                          marker="o" if len(t) == 1 else None)  # a lone state: a dot
        line.set_gid(f"ball {j}")
        handles.append(line)
    rewards: list[SignalEvent] = session.signals("reward")
    trans = ax.get_xaxis_transform()  # x in data, y in axes fraction
    for i, ev in enumerate(rewards, start=1):
        ax.axvline(ev.t, color="0.45", ls="--", lw=0.9, zorder=1, gid="reward")
        ax.text(ev.t, 1.005, str(i), transform=trans, ha="center", va="bottom", fontsize=8,
                color="0.3")
    if rewards:
        handles.append(Line2D([], [], color="0.45", ls="--", lw=0.9, label="reward"))
    ax.set_xlim(0.0, session.duration if session.duration > 0 else 1.0)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("distance from robot to ball (mm)")
    ax.set_title(title, pad=14)
    ax.grid(True, color="0.92", lw=0.6)
    return handles


def distance_figure(session: Session, execution: Session | None = None) -> Figure:
    """Fig. 5: the distance from the robot to each ball vs. time.

    One line per ball, computed from the ``state`` events with
    :func:`bayesteach.geometry.distances`; a dashed vertical line (numbered at the top) at
    the time of each reward. With ``execution``, a second panel on the right shows the
    execution run the same way, on the same distance scale.

    Parameters
    ----------
    session : Session
        The teaching session (left panel).
    execution : Session, optional
        The robot performing the learned task (right panel).

    Returns
    -------
    Figure
        The ball lines carry gids ``"ball 1"``, ...; the reward lines gid ``"reward"``.
    """
    if execution is None:
        fig = _new_figure(_SIZE_DISTANCE)
        axes = [fig.add_subplot()]
    else:
        if execution.header.n_balls != session.header.n_balls:
            raise ValueError(
                f"execution has {execution.header.n_balls} balls but the teaching session "
                f"has {session.header.n_balls}"
            )
        fig = _new_figure(_SIZE_DISTANCE_WITH_EXECUTION)
        axes = list(fig.subplots(1, 2, sharey=True))
    handles = _draw_distances(axes[0], session, "Teaching session")
    if execution is not None:
        more = _draw_distances(axes[1], execution, "Execution run")
        if len(more) > len(handles):  # the teaching session had no rewards
            handles = more
        axes[1].tick_params(labelleft=True)
    fig.suptitle("Distance from the robot to each ball")
    fig.legend(handles=handles, loc="outside right upper", fontsize=9, frameon=False)
    return fig


# ---------------------------------------------------------------------------------------------
# Fig. 6: convergence of Mov and WRT
# ---------------------------------------------------------------------------------------------


def _check_report(signals: Sequence[SignalReport], n_balls: int,
                  want: dict[str, set[int]]) -> None:
    """``n_balls`` (the model built for it, ``want``) must be what the marginals range over."""
    for rep in signals:
        if not rep.accepted:
            continue
        for name, values in want.items():
            got = set((rep.marginals or {}).get(name, {}))
            if got != values:
                shown = (f"{sorted(values)}" if len(values) <= 8
                         else f"{len(values)} values {min(values)}..{max(values)}")
                raise ValueError(
                    f"n_balls={n_balls} does not match the report: signal {rep.signal} has "
                    f"P({name.upper()} = k) for k in "
                    f"{sorted(got) if len(got) <= 8 else f'{len(got)} values'}, "
                    f"expected {shown}"
                )


def _variable_label(name: str) -> str:
    """The paper's names for its variables (Mov, WRT); other variables as the model names them."""
    return _VARIABLE_NAMES.get(name, name)


def _mark_rejected(ax: Axes, rejected: Sequence[int]) -> Line2D | None:
    if not rejected:
        return None
    (mark,) = ax.plot(rejected, [0.0] * len(rejected), transform=ax.get_xaxis_transform(),
                      ls="none", marker="x", ms=9, mew=2.2, color=_REJECT_COLOR,
                      clip_on=False, zorder=6, gid="rejected",
                      label="rejected signal (skipped)")
    for s in rejected:
        ax.axvline(s, color="0.75", ls=":", lw=1.0, zorder=0)
    return mark


def _convergence_row(ax_p: Axes, ax_h: Axes, signals: Sequence[SignalReport], name: str,
                     values: Sequence[int], max_bits: float, model: Any) -> list[Any]:
    """One row of Fig. 6: ``P(name = k)`` per signal (left), its entropy (right).

    A variable with up to :data:`_MAX_LINES` values gets one line per value; one with more
    (a separation grid) a heat map, value on y, with its colour bar. Returns the row's legend
    handles.
    """
    label = _variable_label(name)
    accepted = [r for r in signals if r.accepted]
    rejected = [r.signal for r in signals if not r.accepted]
    x = [r.signal for r in accepted]
    n = max((r.signal for r in signals), default=1)
    handles: list[Any] = []
    if len(values) <= _MAX_LINES:
        for k in values:
            p = [r.marginals[name][k] for r in accepted]
            color = ball_color(k) if name in ("mov", "wrt") else \
                _VALUE_COLORS[list(values).index(k) % len(_VALUE_COLORS)]
            (line,) = ax_p.plot(x, p, color=color, marker="o", ms=5, lw=1.6,
                                label=f"{label} = {k} ({model.value_label(name, k)})",
                                gid=f"{name}={k}")
            handles.append(line)
        ax_p.set_ylim(-0.03, 1.03)
        ax_p.set_ylabel(f"P({label} = k)")
        ax_p.set_title(f"P({label} = k) after each signal")
    else:
        vals = np.asarray(values, dtype=float)
        step = float(np.min(np.diff(vals)))
        grid = np.full((vals.size, n), np.nan)
        for r in accepted:
            grid[:, r.signal - 1] = [r.marginals[name][k] for k in values]
        from matplotlib.colors import LogNorm

        im = ax_p.imshow(grid, origin="lower", aspect="auto", cmap="magma",
                         norm=LogNorm(vmin=1e-3, vmax=1.0, clip=True), interpolation="nearest",
                         extent=(0.5, n + 0.5, vals[0] - step / 2, vals[-1] + step / 2))
        im.set_gid(name)
        cb = ax_p.get_figure().colorbar(im, ax=ax_p, pad=0.01, fraction=0.05)
        cb.set_label(f"P({label}), log scale")
        unit = model.value_label(name, int(values[0])).split()[-1]
        ax_p.set_ylabel(f"{label} ({unit})" if unit != str(values[0]) else label)
        ax_p.set_title(f"P({label}) after each signal")
    h = [r.entropy_bits[name] for r in accepted]
    (hline,) = ax_h.plot(x, h, color="black", marker="o", ms=5, lw=1.6, label=f"H({label})",
                         gid=f"H({name})")
    top = ax_h.axhline(max_bits, color="0.4", ls="--", lw=1.2, gid="max entropy",
                       label=f"maximum: log\u2082({len(values)}) = {max_bits:.2f} bits")
    handles += [hline, top]
    ax_h.set_ylim(0.0, max(max_bits, 1e-9) * 1.12)
    ax_h.set_ylabel(f"entropy of {label} (bits)")
    ax_h.set_title(f"Entropy of {label} after each signal")
    for ax in (ax_p, ax_h):
        ax.set_xlim(0.5, n + 0.5)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
        ax.set_xlabel("reinforcement signal")
        if not ax.images:  # no grid over a heat map
            ax.grid(True, color="0.92", lw=0.6)
        mark = _mark_rejected(ax, rejected)
        if not accepted:
            ax.text(0.5, 0.5, "no accepted signal", transform=ax.transAxes, ha="center",
                    va="center", color="0.4")
    if mark is not None:
        handles.append(mark)
    return handles


def convergence_figure(report: InferenceReport, *, n_balls: int, model: Any = None) -> Figure:
    """Fig. 6: convergence of the model's task variables, one row each.

    For the paper's model the rows are ``Mov`` and ``WRT``; for ``progress`` also the
    target separation. Left column: ``P(Mov = k)`` for ``k = 0..B`` (0: the robot moves
    itself), ``P(WRT = l)`` for ``l = 1..B``, one line with markers per value (labelled by
    ``model.value_label``) after each signal; a variable with many values (the separation
    grid) is a heat map instead. Right column: their entropies
    (``SignalReport.entropy_bits``) with the maximum, the entropy of the uniform
    distribution (``Posterior.max_entropy``), dashed: ``log2(B + 1)`` for ``Mov`` and
    ``log2(B)`` for ``WRT`` (model.md, "Reported quantities"). Signals the model rejected
    (inconsistent evidence) are marked by an ``x`` on the time axis and a dotted line, and
    are left out of the curves.

    Parameters
    ----------
    report : InferenceReport
        From :func:`bayesteach.replay.infer_session`.
    n_balls : int
        B, the number of balls of the session.
    model : optional
        The model (a :class:`~bayesteach.models.base.Readout`); by default
        ``make_model(report.model, n_balls)``.

    Returns
    -------
    Figure
        Axes in row order, probabilities then entropy (then colour bars). Curves carry gids
        ``"mov=k"``, ``"H(mov)"``, ``"wrt=l"``, ``"H(wrt)"``, ``"max entropy"``,
        ``"rejected"``; a heat map carries the variable's name.

    Raises
    ------
    ValueError
        If ``n_balls`` is not what the report's marginals range over.
    """
    if isinstance(n_balls, bool) or not isinstance(n_balls, int) or n_balls < 1:
        raise ValueError(f"n_balls must be a positive integer, got {n_balls!r}")
    if model is None:
        model = make_model(report.model, n_balls)
    names = tuple(getattr(model, "task_names", None) or model.static_names)
    values = {n: [int(v) for v in np.unique(model.static_values[:, model.static_names.index(n)])]
              for n in names}
    _check_report(report.signals, n_balls, {n: set(v) for n, v in values.items()})
    fig = _new_figure((_SIZE_CONVERGENCE[0], _SIZE_CONVERGENCE[1] / 2 * len(names)))
    rows = fig.subplots(len(names), 2, squeeze=False)
    for (ax_p, ax_h), name in zip(rows, names, strict=True):
        handles = _convergence_row(ax_p, ax_h, report.signals, name, values[name],
                                   report.posterior.max_entropy(name), model)
        # one legend per row, outside the panels: curves of a converging posterior fill them
        ax_h.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                    fontsize=9, frameon=False, borderaxespad=0.0)
    n_rej = sum(not r.accepted for r in report.signals)
    extra = f", {n_rej} rejected" if n_rej else ""
    n = len(report.signals)
    labels = [_variable_label(v) for v in names]
    what = labels[0] if len(labels) == 1 else f"{', '.join(labels[:-1])} and {labels[-1]}"
    fig.suptitle(f"Convergence of {what} ({n} signal{'s' if n != 1 else ''}{extra}; "
                 f"learned: {model.describe(report.learned)})")
    return fig


# ---------------------------------------------------------------------------------------------
# All of them
# ---------------------------------------------------------------------------------------------


def save_figures(
    out_dir: str | os.PathLike[str],
    session: Session,
    report: InferenceReport,
    execution: Session | None = None,
    *,
    dpi: int = 120,
    history: Any = None,
) -> dict[str, Path]:
    """Write the figures of a teaching session (and its execution run) as PNG files.

    Parameters
    ----------
    out_dir : str or path-like
        Created (with its parents) if missing; files in it are overwritten.
    session : Session
        The teaching session.
    report : InferenceReport
        ``infer_session(session)``.
    execution : Session, optional
        The robot performing ``report.learned``; adds ``execution.png`` and the right
        panel of ``distances.png``.
    dpi : int
        Pixels per inch.
    history : BeliefHistory, optional
        ``belief_history(session, report.model, report.engine)``, computed when needed and
        not given.

    Returns
    -------
    dict of str to Path
        ``"trajectory"``, ``"distances"``, ``"convergence"``, ``"types"`` (how each press
        was read), for a model with a ``separation`` task variable ``"separation"``, and,
        with ``execution``, ``"execution"``, each the path of its PNG.
    """
    from bayesteach.viz.belief import (
        belief_history,
        press_types_figure,
        separation_figure,
        session_truth,
    )

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n_balls = session.header.n_balls
    model = history.model if history is not None else make_model(report.model, n_balls)
    figures = {
        "trajectory": trajectory_figure(session),
        "distances": distance_figure(session, execution),
        "convergence": convergence_figure(report, n_balls=n_balls, model=model),
        "types": press_types_figure(report, type_names=model.type_names),
    }
    if "separation" in (getattr(model, "task_names", None) or model.static_names):
        if history is None:
            history = belief_history(session, report.model, report.engine)
        figures["separation"] = separation_figure(history, truth=session_truth(session))
    if execution is not None:
        figures["execution"] = execution_figure(execution, report.learned)
    paths = {}
    for name, fig in figures.items():
        path = out / f"{name}.png"
        fig.savefig(path, dpi=dpi, format="png")
        paths[name] = path
    return paths
