"""Figures of the robot's belief about the task for any registered model.

The paper's Fig. 6 (:func:`bayesteach.viz.figures.convergence_figure`) shows the marginals
of the task variables after each press. This module adds what a model with a hidden target
separation (``progress``) and any model's press types need, talking to models only through
their protocol (``task_names``, ``static_names``, ``static_values``, ``type_names``,
``value_label``, ``describe``, ``learned_task``):

* :func:`belief_history` -- replay a session and keep, after each press, the joint posterior
  of the task variables and the learned task.
* :func:`separation_figure` -- P(target separation | the learned pair) after each press:
  the curves sharpening press by press, and the same as a heat map, the true separation
  marked when the session records it.
* :func:`press_types_figure` -- how each press was read: the marginal of its type, right
  after it, as stacked bars.
* :func:`comparison_figure` -- several models taught the same task: P(right pair) and the
  learned separation after each press, against press number and teaching time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from bayesteach.inference import InconsistentEvidence
from bayesteach.models import LearnedTask
from bayesteach.replay import InferenceReport, make_engine, make_model
from bayesteach.session import Session, SignalEvent, StateEvent

__all__ = [
    "BeliefHistory",
    "BeliefStep",
    "belief_history",
    "comparison_figure",
    "press_types_figure",
    "session_truth",
    "separation_figure",
]

_SIZE_SEPARATION = (12.5, 5.2)
_SIZE_TYPES = (10.0, 4.4)
_SIZE_COMPARISON = (12.5, 7.6)
#: one colour per press type, in the model's order (tab10 without red/green/blue, which
#: are the balls' colours)
_TYPE_COLORS = ("#7f7f7f", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#bcbd22",
                "#17becf", "#aec7e8", "#ffbb78", "#c5b0d5")
_MODEL_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")
_SEPARATION = "separation"


def _new_figure(size: tuple[float, float]) -> Figure:
    from bayesteach.viz.figures import _new_figure as new

    return new(size)


# ---------------------------------------------------------------------------------------------
# The belief after each press
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BeliefStep:
    """The posterior right after one press.

    ``joint`` is the posterior of the task variables, one axis per name of
    :attr:`BeliefHistory.names` over :attr:`BeliefHistory.values`; None for a rejected press.
    """

    signal: int
    t: float
    accepted: bool
    joint: np.ndarray | None = None
    learned: LearnedTask | None = None


@dataclass(frozen=True)
class BeliefHistory:
    """The belief about the task after each press of a session (:func:`belief_history`)."""

    model: Any                       # the model instance (Readout)
    names: tuple[str, ...]           # the task variables, the joint's axes
    values: tuple[np.ndarray, ...]   # the values of each, sorted
    steps: list[BeliefStep]
    duration_s: float = 0.0

    @property
    def accepted(self) -> list[BeliefStep]:
        return [s for s in self.steps if s.accepted]

    def axis(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"{name!r} is not a task variable of this model "
                           f"({', '.join(self.names)})") from None

    def conditional(self, step: BeliefStep, name: str, given: Mapping[str, int]) -> np.ndarray:
        """``P(name | given, data up to step)`` over ``values[name]``; NaN where P(given) = 0."""
        p = step.joint
        left = list(self.names)
        for var, value in given.items():
            k = left.index(var) if var in left else self.axis(var)
            hit = np.flatnonzero(self.values[self.axis(var)] == value)
            if not hit.size:
                raise KeyError(f"{var} = {value} is not a value of this model")
            p = np.take(p, int(hit[0]), axis=k)
            left.pop(k)
        keep = left.index(name)
        p = p.sum(axis=tuple(a for a in range(p.ndim) if a != keep))
        total = p.sum()
        return p / total if total > 0 else np.full(p.shape, np.nan)

    def probability(self, step: BeliefStep, values: Mapping[str, int]) -> float:
        """``P(values)`` (a value of some task variables) right after ``step``."""
        idx: list[Any] = [slice(None)] * len(self.names)
        for var, value in values.items():
            k = self.axis(var)
            hit = np.flatnonzero(self.values[k] == value)
            if not hit.size:
                return 0.0
            idx[k] = int(hit[0])
        return float(np.sum(step.joint[tuple(idx)]))


def _task_joint(posterior: Any, names: tuple[str, ...],
                values: tuple[np.ndarray, ...]) -> np.ndarray:
    """The posterior of the task variables as an array, one axis per name."""
    model = posterior.model
    cols = [model.static_names.index(n) for n in names]
    shape = tuple(v.size for v in values)
    flat = np.ravel_multi_index(
        tuple(np.searchsorted(v, model.static_values[:, c]) for v, c in zip(values, cols,
                                                                           strict=True)),
        shape)
    p = np.bincount(flat, weights=posterior.static_probs(), minlength=int(np.prod(shape)))
    return p.reshape(shape)


def _task_names(model: Any) -> tuple[str, ...]:
    return tuple(getattr(model, "task_names", None) or model.static_names)


def belief_history(session: Session, model: str = "woodward2009",
                   engine: str = "collapsed", *,
                   engine_options: dict[str, Any] | None = None) -> BeliefHistory:
    """Replay ``session`` as :func:`bayesteach.replay.infer_session` does, keeping after each
    press the joint posterior of the model's task variables and its learned task.

    Parameters
    ----------
    session : Session
    model : str
        A registered model name or an import path.
    engine : str
        A registered engine.

    Returns
    -------
    BeliefHistory
        One step per press the model reads (rejected ones included, with ``joint`` None).
    """
    m = make_model(model, session.header.n_balls)
    eng = make_engine(engine, m, session.start, **(engine_options or {}))
    names = _task_names(m)
    values = tuple(np.unique(m.static_values[:, m.static_names.index(n)]) for n in names)
    known = getattr(m, "signal_kinds", frozenset({"reward"}))
    steps: list[BeliefStep] = []
    for ev in session.events:
        if isinstance(ev, StateEvent):
            eng.watch(ev)
            continue
        if not isinstance(ev, SignalEvent) or ev.kind not in known:
            continue
        index = len(steps) + 1
        try:
            eng.update(ev)
        except InconsistentEvidence:
            steps.append(BeliefStep(index, ev.t, False))
            continue
        post = eng.posterior()
        steps.append(BeliefStep(index, ev.t, True, _task_joint(post, names, values),
                                m.learned_task(post, eng.context)))
    return BeliefHistory(m, names, values, steps, duration_s=session.duration)


@dataclass(frozen=True)
class _Truth:
    mov: int
    wrt: int
    distance_mm: float | None


def session_truth(session: Session) -> _Truth | None:
    """The task a simulated session taught (header ``meta.task``), or None if not recorded."""
    task = session.header.meta.get("task") if isinstance(session.header.meta, dict) else None
    if not isinstance(task, dict) or "mov" not in task or "wrt" not in task:
        return None
    d = task.get("distance_mm")
    return _Truth(int(task["mov"]), int(task["wrt"]), None if d is None else float(d))


# ---------------------------------------------------------------------------------------------
# P(separation | learned pair) after each press
# ---------------------------------------------------------------------------------------------


def _press_axis(ax: Any, n: int) -> None:
    ax.set_xlim(0.5, max(n, 1) + 0.5)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
    ax.set_xlabel("press")


def separation_figure(history: BeliefHistory, *, truth: Any = None,
                      pair: tuple[int, int] | None = None) -> Figure:
    """P(target separation | Mov, WRT = the learned pair, data) after each press.

    Left: a stack of curves, one row per accepted press (press 1 at the bottom), all on one
    probability scale, so the belief is seen sharpening; the learned separation after the
    last press is marked with a triangle. Right: the same as a heat map (log colour scale),
    press on x and separation on y, with the learned separation after each press as circles.
    ``truth`` (``mov``, ``wrt``, ``distance_mm``) adds the true separation as a dashed line.

    Parameters
    ----------
    history : BeliefHistory
        Of a model with a ``separation`` task variable.
    truth : object with mov, wrt, distance_mm, optional
    pair : (mov, wrt), optional
        The pair to condition on; by default the pair learned after the last press.

    Returns
    -------
    Figure
        Curves carry gids ``"press i"``; the true separation gid ``"truth"`` (both panels);
        the heat map is ``fig.axes[1].images[0]`` with rows the separations.
    """
    k = history.axis(_SEPARATION)
    values = history.values[k].astype(float)
    accepted = history.accepted
    fig = _new_figure(_SIZE_SEPARATION)
    ax_c, ax_h = fig.subplots(1, 2, width_ratios=[1.0, 1.15])
    n = max((s.signal for s in history.steps), default=0)
    if pair is None and accepted:
        lt = accepted[-1].learned
        pair = (lt.mov, lt.wrt)
    label = history.model.value_label
    if pair is not None:
        given = {"mov": pair[0], "wrt": pair[1]}
        cond = f"Mov = {label('mov', pair[0])}, WRT = {label('wrt', pair[1])}"
    else:
        given, cond = {}, "no press yet"
    curves = np.array([history.conditional(s, _SEPARATION, given) for s in accepted]) \
        if accepted else np.zeros((0, values.size))

    # left: a ridgeline, one row per press (press 1 at the bottom), each curve scaled to the
    # largest probability of any press, so a flat (uninformed) belief stays flat
    cmap = _colormap("viridis_r")
    norm = Normalize(vmin=0.5, vmax=max(n, 1) + 0.5)
    top = float(np.nanmax(curves)) if curves.size and np.isfinite(curves).any() else 1.0
    height = 1.6  # the highest peak spans this many rows
    for s, p in zip(accepted, curves, strict=True):
        base = float(s.signal)
        y = base + height * np.nan_to_num(p) / top
        color = cmap(norm(s.signal))
        ax_c.fill_between(values, base, y, color=color, alpha=0.35, lw=0, zorder=2 * n - s.signal)
        ax_c.plot(values, y, color=color, lw=1.4, gid=f"press {s.signal}",
                  zorder=2 * n - s.signal + 1)
        ax_c.text(values[-1], base + 0.08, f"max {np.nanmax(p):.2f}", ha="right", va="bottom",
                  fontsize=7.5, color="0.3", zorder=3 * n)
    if accepted and accepted[-1].learned.distance_mm is not None \
            and (accepted[-1].learned.mov, accepted[-1].learned.wrt) == pair:
        d = accepted[-1].learned.distance_mm
        ax_c.plot([d], [accepted[-1].signal], ls="none", marker="^", ms=9, color="black",
                  zorder=3 * n + 1, gid="learned",
                  label=f"learned after press {accepted[-1].signal}: {d:.0f} mm")
    handles = []
    if truth is not None and truth.distance_mm is not None:
        handles.append(ax_c.axvline(truth.distance_mm, color="black", ls="--", lw=1.2,
                                    gid="truth",
                                    label=f"true separation {truth.distance_mm:.0f} mm"))
        ax_h.axhline(truth.distance_mm, color="white", ls="--", lw=1.2, gid="truth")
    handles += [ln for ln in ax_c.get_lines() if ln.get_gid() == "learned"]
    if handles:
        ax_c.legend(handles=handles, loc="upper right", fontsize=9, framealpha=0.85)
    ax_c.set_xlim(values[0], values[-1])
    ax_c.set_ylim(0.6, max(n, 1) + height + 0.6)
    ax_c.yaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
    ax_c.set_xlabel("target separation (mm)")
    ax_c.set_ylabel("press (curve height: probability)")
    ax_c.set_title(f"P(separation | pair) after each press (peak {top:.2f})")
    ax_c.grid(True, axis="x", color="0.92", lw=0.6)

    step = values[1] - values[0] if values.size > 1 else 1.0
    if accepted:
        grid = np.full((values.size, n), np.nan)
        for s, p in zip(accepted, curves, strict=True):
            grid[:, s.signal - 1] = p
        im = ax_h.imshow(grid, origin="lower", aspect="auto", cmap="magma",
                         extent=(0.5, n + 0.5, values[0] - step / 2, values[-1] + step / 2),
                         interpolation="nearest", norm=_LOG_NORM())
        cb = fig.colorbar(im, ax=ax_h, pad=0.01, fraction=0.05)
        cb.set_label("P(separation | pair), log scale")
        xs = [s.signal for s in accepted if s.learned.distance_mm is not None
              and (s.learned.mov, s.learned.wrt) == pair]
        ds = [s.learned.distance_mm for s in accepted if s.learned.distance_mm is not None
              and (s.learned.mov, s.learned.wrt) == pair]
        ax_h.plot(xs, ds, ls="none", marker="o", ms=5, mfc="none", mec="#00e5ff", mew=1.4,
                  gid="learned per press", label="learned separation")
    else:
        for ax in (ax_c, ax_h):
            ax.text(0.5, 0.5, "no accepted press", transform=ax.transAxes, ha="center",
                    va="center", color="0.4")
        ax_h.set_ylim(values[0], values[-1])
    _press_axis(ax_h, n)
    ax_h.set_ylabel("target separation (mm)")
    ax_h.set_title("press by press (circles: learned separation, when this pair was learned)",
                   fontsize=11)
    fig.suptitle(f"P(target separation) after each press, given {cond}"
                 + ("" if pair is None or not accepted or
                    (accepted[-1].learned.mov, accepted[-1].learned.wrt) != pair
                    else " (the learned pair)"))
    return fig


def _LOG_NORM() -> Any:  # noqa: N802 - a norm factory, read as a constant
    """Colour scale of the separation heat maps: log, 1e-3 to 1 (uniform over the grid is
    about 0.02)."""
    from matplotlib.colors import LogNorm

    return LogNorm(vmin=1e-3, vmax=1.0, clip=True)


def _colormap(name: str) -> Any:
    from matplotlib import colormaps

    return colormaps[name]


# ---------------------------------------------------------------------------------------------
# How each press was read
# ---------------------------------------------------------------------------------------------


def press_types_figure(report: InferenceReport, *, type_names: Sequence[str] | None = None
                       ) -> Figure:
    """The marginal of each press's type, right after it, as stacked bars.

    Parameters
    ----------
    report : InferenceReport
    type_names : sequence of str, optional
        The model's press types in order; by default the keys of the first accepted press.

    Returns
    -------
    Figure
        One bar container per type, labelled with its name (``fig.axes[0].containers``), its
        bars with gid ``"type=<name>"``;
        rejected presses are marked with an ``x`` (gid ``"rejected"``).
    """
    accepted = [r for r in report.signals if r.accepted]
    rejected = [r.signal for r in report.signals if not r.accepted]
    if type_names is None:
        type_names = list(accepted[0].type) if accepted else []
    fig = _new_figure(_SIZE_TYPES)
    ax = fig.add_subplot()
    x = np.array([r.signal for r in accepted])
    bottom = np.zeros(len(accepted))
    for i, name in enumerate(type_names):
        p = np.array([r.type.get(name, 0.0) for r in accepted])
        bars = ax.bar(x, p, bottom=bottom, width=0.8, color=_TYPE_COLORS[i % len(_TYPE_COLORS)],
                      edgecolor="white", lw=0.5, label=name)
        for patch in bars:
            patch.set_gid(f"type={name}")
        bottom = bottom + p
    if rejected:
        ax.plot(rejected, [0.5] * len(rejected), ls="none", marker="x", ms=10, mew=2.2,
                color="black", gid="rejected", label="rejected press")
    n = max((r.signal for r in report.signals), default=0)
    _press_axis(ax, n)
    ax.set_ylim(0.0, 1.0)
    ax.set_ylabel("P(type of this press)")
    ax.grid(True, axis="y", color="0.92", lw=0.6)
    ax.set_axisbelow(True)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0),
              fontsize=9, frameon=False, title="read as")
    if not accepted:
        ax.text(0.5, 0.5, "no accepted press", transform=ax.transAxes, ha="center",
                va="center", color="0.4")
    ax.set_title(f"How each press was read ({report.model}: the type's marginal right after "
                 f"the press)")
    return fig


# ---------------------------------------------------------------------------------------------
# Several models on the same task
# ---------------------------------------------------------------------------------------------


def comparison_figure(runs: Mapping[str, BeliefHistory], truth: Any) -> Figure:
    """Models taught the same task: how fast each found it.

    Top row: P(Mov, WRT = the true pair) after each press; bottom row: the separation the
    model had learned after each press (hollow markers: learned for a wrong pair), the true
    separation dashed. Left column against press number, right column against teaching time
    (the last point carried to the session's end).

    Parameters
    ----------
    runs : mapping of str to BeliefHistory
        A label (the model's name) and its history, in display order.
    truth : object with mov, wrt, distance_mm

    Returns
    -------
    Figure
        Axes: pair-vs-press, pair-vs-time, separation-vs-press, separation-vs-time. Curves
        carry gids ``"<label> pair"`` and ``"<label> separation"``.
    """
    fig = _new_figure(_SIZE_COMPARISON)
    (ax_pp, ax_pt), (ax_sp, ax_st) = fig.subplots(2, 2, sharey="row")
    right = {"mov": truth.mov, "wrt": truth.wrt}
    n_max, t_max = 1, 1.0
    for i, (name, hist) in enumerate(runs.items()):
        color = _MODEL_COLORS[i % len(_MODEL_COLORS)]
        acc = hist.accepted
        x = np.array([s.signal for s in acc], dtype=float)
        t = np.array([s.t for s in acc], dtype=float)
        p = np.array([hist.probability(s, right) for s in acc])
        d = np.array([np.nan if s.learned.distance_mm is None else s.learned.distance_mm
                      for s in acc])
        ok = np.array([(s.learned.mov, s.learned.wrt) == (truth.mov, truth.wrt) for s in acc],
                      dtype=bool)
        n_max = max(n_max, max((s.signal for s in hist.steps), default=0))
        t_max = max(t_max, hist.duration_s, *(t.tolist() or [0.0]))
        n_press = len(hist.steps)
        label = f"{name} ({n_press} press{'es' if n_press != 1 else ''}, " \
                f"{hist.duration_s:.0f} s)"
        ax_pp.plot(x, p, color=color, marker="o", ms=5, lw=1.6, label=label,
                   gid=f"{name} pair")
        tt, pp = _carry(t, p, hist.duration_s)
        ax_pt.step(tt, pp, where="post", color=color, lw=1.6, gid=f"{name} pair")
        ax_pt.plot(t, p, ls="none", marker="o", ms=5, color=color)
        ax_sp.plot(x, d, color=color, lw=1.2, gid=f"{name} separation")
        tt, dd = _carry(t, d, hist.duration_s)
        ax_st.step(tt, dd, where="post", color=color, lw=1.2, gid=f"{name} separation")
        for ax, xs in ((ax_sp, x), (ax_st, t)):
            ax.plot(xs[ok], d[ok], ls="none", marker="o", ms=6, color=color)
            ax.plot(xs[~ok], d[~ok], ls="none", marker="o", ms=6, mfc="white", mec=color,
                    mew=1.5)
    for ax in (ax_sp, ax_st):
        if truth.distance_mm is not None:
            ax.axhline(truth.distance_mm, color="black", ls="--", lw=1.1, gid="truth")
        ax.set_ylim(bottom=0.0)
        ax.grid(True, color="0.92", lw=0.6)
    for ax in (ax_pp, ax_pt):
        ax.set_ylim(-0.03, 1.03)
        ax.grid(True, color="0.92", lw=0.6)
    for ax in (ax_pp, ax_sp):
        _press_axis(ax, n_max)
    for ax in (ax_pt, ax_st):
        ax.set_xlim(0.0, t_max * 1.02)
        ax.set_xlabel("teaching time (s)")
    ax_pt.tick_params(labelleft=True)
    ax_st.tick_params(labelleft=True)
    ax_pp.set_ylabel(f"P(Mov = {truth.mov}, WRT = {truth.wrt})")
    ax_sp.set_ylabel("learned separation (mm)")
    ax_pp.set_title("P(the right pair) after each press")
    ax_pt.set_title("P(the right pair) over teaching time")
    ax_sp.set_title("Learned separation after each press")
    ax_st.set_title("Learned separation over teaching time")
    handles = [ln for ln in ax_pp.get_lines() if ln.get_gid() and ln.get_gid().endswith("pair")]
    extra = [Line2D([], [], ls="none", marker="o", ms=6, color="0.3",
                    label="learned pair right"),
             Line2D([], [], ls="none", marker="o", ms=6, mfc="white", mec="0.3", mew=1.5,
                    label="learned pair wrong")]
    if truth.distance_mm is not None:
        extra.append(Line2D([], [], color="black", ls="--", lw=1.1,
                            label=f"true separation {truth.distance_mm:.0f} mm"))
    fig.legend(handles=handles + extra, loc="outside lower center", ncols=3, fontsize=9,
               frameon=False)
    what = "the robot itself" if truth.mov == 0 else f"ball {truth.mov}"
    where = "" if truth.distance_mm is None else f" to {truth.distance_mm:.0f} mm"
    fig.suptitle(f"Same task, same room, same teacher: move {what}{where} from ball "
                 f"{truth.wrt}")
    return fig


def _carry(t: np.ndarray, y: np.ndarray, end: float) -> tuple[np.ndarray, np.ndarray]:
    """A step curve's points: the value after each press, held to ``end``."""
    if not t.size:
        return t, y
    return np.append(t, max(end, float(t[-1]))), np.append(y, y[-1])

