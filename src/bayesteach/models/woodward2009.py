"""The paper's model, exactly as ``shared/spec/model.md`` states it ("woodward2009").

Static hypotheses are the ``B*B`` pairs (Mov, WRT), ``Mov`` in 0..B (0: the robot itself),
``WRT`` in 1..B, ``WRT != Mov``. Each reinforcement signal has a latent type in
(final, attention, distance); final is absorbing and the merge key is the index of the first
final signal (see :mod:`bayesteach.inference.protocol`).

Every factor is computed for all static hypotheses at once from small per-signal tables, so
an engine's cost per signal is a handful of NumPy operations on ``(S,)`` and ``(S, m)``
arrays. Marked **[interpretation]** in model.md and here: the readings the paper leaves open.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
from scipy.special import log_ndtr

from ..geometry import bearings, distances, separations
from ..inference.posterior import Posterior
from ..snapshot import Snapshot

__all__ = ["Woodward2009", "Woodward2009Params", "LearnedTask", "ramp"]

FINAL, ATTENTION, DISTANCE = 0, 1, 2
TYPE_NAMES = ("final", "attention", "distance")
_LOG_2PI = math.log(2 * math.pi)
_HALF_LOG_2PI = 0.5 * _LOG_2PI


def ramp(d: np.ndarray, p_min: float, p_max: float, span: float) -> np.ndarray:
    """``f(d) = max((p_min - p_max) / span * d + p_max, p_min)`` (model.md, "Ramp f")."""
    return np.maximum((p_min - p_max) / span * d + p_max, p_min)


def log_normal_above_zero(x: np.ndarray, mu: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Log density at ``x >= 0`` of N(mu, sigma) truncated to [0, inf) and renormalised.

    ``log N(x; mu, sigma) - log P(X >= 0) = log N(x; mu, sigma) - log Phi(mu / sigma)``.
    """
    z = (x - mu) / sigma
    return -0.5 * z * z - _HALF_LOG_2PI - np.log(sigma) - log_ndtr(mu / sigma)


@dataclass(frozen=True)
class Woodward2009Params:
    """Every number of model.md, in millimetres and radians. Defaults are the paper's."""

    n_balls: int = 3
    # motion model p(T_i = final): ramp over the distance still to cover (VI.G)
    final_p_min: float = 0.001
    final_p_max: float = 0.6
    final_span_mm: float = 2000.0
    # measurement model p(H_i = Mov): ramp over the distance to Mov (VI.F.3)
    hold_p_min: float = 0.001
    hold_p_max: float = 0.8
    hold_span_mm: float = 500.0
    # attention: Θ(rel) ~ N(0, 20°) truncated to (-pi, pi] (VI.F.1)
    attention_sigma_rad: float = math.radians(20.0)
    # distance: D(rel) ~ N(max(D_prev - 30, 0), 30) truncated to D >= 0 (VI.F.2)
    distance_step_mm: float = 30.0
    distance_sigma_mm: float = 30.0
    # every other distance: N(D_prev, 500) truncated to D >= 0
    default_sigma_mm: float = 500.0
    # [interpretation] final: sigma = sqrt((sigma0^2 + sum (D_k - mu)^2) / (n + 1))
    final_sigma0_mm: float = 100.0

    def __post_init__(self) -> None:
        if isinstance(self.n_balls, bool) or not isinstance(self.n_balls, int):
            raise TypeError(f"n_balls must be an int, got {self.n_balls!r}")
        if self.n_balls < 2:
            raise ValueError(f"n_balls must be >= 2, got {self.n_balls}")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name != "n_balls" and not (isinstance(v, int | float) and math.isfinite(v)):
                raise ValueError(f"{f.name} must be a finite number, got {v!r}")
        for prefix in ("final", "hold"):
            lo, hi = getattr(self, f"{prefix}_p_min"), getattr(self, f"{prefix}_p_max")
            if not 0 < lo <= hi < 1:
                raise ValueError(
                    f"need 0 < {prefix}_p_min <= {prefix}_p_max < 1, got {lo} and {hi}")
        for name in ("final_span_mm", "hold_span_mm", "attention_sigma_rad",
                     "distance_sigma_mm", "default_sigma_mm", "final_sigma0_mm"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.distance_step_mm < 0:
            raise ValueError(f"distance_step_mm must be >= 0, got {self.distance_step_mm}")


@dataclass(frozen=True)
class LearnedTask:
    """The task as model.md ("The learned task") defines it."""

    mov: int
    wrt: int
    distance_mm: float | None
    probability: float


@dataclass(frozen=True, eq=False)
class Features:
    """What the model reads off one snapshot; index 0 of ``dist`` is the robot."""

    dist: np.ndarray   # (B+1,) D(j), D(0) = 0
    theta: np.ndarray  # (B+1,) Θ(j), Θ(0) unused
    sep: np.ndarray    # (B+1, B+1) dist(a, b), dist(0, b) = D(b)
    held: int          # H

    @classmethod
    def of(cls, snap: Snapshot) -> Features:
        return cls(dist=np.concatenate([[0.0], distances(snap)]),
                   theta=np.concatenate([[0.0], bearings(snap)]),
                   sep=separations(snap), held=snap.held)


@dataclass(eq=False)
class Context:
    """Accepted signals so far, as the model needs them (mutable; owned by one engine).

    ``mean[f-1], m2[f-1]`` are Welford running statistics of ``D_k(j)`` over
    ``k = f..m``: the past final signals under merge key ``f`` (first final at signal f).
    ``pair_sep[k-1, s]`` is ``dist_k(Mov_s, WRT_s)``, for the learned separation.
    """

    prev: Features
    m: int = 0
    mean: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    m2: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    pair_sep: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))


@dataclass(frozen=True, eq=False)
class Step:
    """Per-signal tables: every factor of Eq. 5 for every hypothesis is a lookup in these."""

    features: Features
    open: np.ndarray      # (S, 3) log factors for merge key 0
    hold_mov: np.ndarray  # (S,)  log [H_i = Mov]
    absorbed: np.ndarray  # (m,)  key-dependent part of the final factor, key f at f-1


class Woodward2009:
    """The model of Woodward & Wood (2009), model.md. Implements :class:`TaskModel`.

    Parameters
    ----------
    params : Woodward2009Params, optional
        Every number of the model; the paper's defaults with 3 balls.
    """

    name = "woodward2009"
    static_names = ("mov", "wrt")
    type_names = TYPE_NAMES
    absorbing_type = FINAL
    signal_kinds = frozenset({"reward"})

    def __init__(self, params: Woodward2009Params | None = None) -> None:
        self.params = params if params is not None else Woodward2009Params()
        b = self.params.n_balls
        self.static_values = np.array(
            [(mov, wrt) for mov in range(b + 1) for wrt in range(1, b + 1) if mov != wrt],
            dtype=np.int64)
        self._mov, self._wrt = self.static_values.T
        # log mass of N(0, sigma) inside (-pi, pi]: the attention density's normaliser
        a = math.pi / (self.params.attention_sigma_rad * math.sqrt(2.0))
        self._log_theta_mass = math.log(math.erf(a))

    @property
    def n_balls(self) -> int:
        return self.params.n_balls

    def log_prior(self) -> np.ndarray:
        """Eq. 6: uniform over the ``B*B`` pairs (Mov, WRT)."""
        n = self.static_values.shape[0]
        return np.full(n, -math.log(n))

    # ---- context --------------------------------------------------------------------------
    def start(self, observation: Snapshot) -> Context:
        self._check(observation)
        b, s = self.n_balls, self.static_values.shape[0]
        return Context(prev=Features.of(observation), mean=np.empty((16, b)),
                       m2=np.empty((16, b)), pair_sep=np.empty((16, s)))

    def prepare(self, context: Context, observation: Snapshot) -> Step:
        """Tables of every factor of signal ``i = m + 1`` (model.md, "Posterior")."""
        self._check(observation)
        p, prev, cur = self.params, context.prev, Features.of(observation)
        mov, wrt, b = self._mov, self._wrt, self.n_balls

        # motion model p(T_i | ...), for merge key 0 (T_{i-1} not final; or i = 1)
        # d = D_{i-1}(WRT) if H_{i-1} = Mov else D_{i-1}(Mov) + dist_{i-1}(Mov, WRT)
        d = np.where(prev.held == mov, prev.dist[wrt], prev.dist[mov] + prev.sep[mov, wrt])
        p_final = ramp(d, p.final_p_min, p.final_p_max, p.final_span_mm)
        log_final = np.log(p_final)
        log_other = np.log1p(-p_final) - math.log(2.0)  # attention = distance = (1 - f) / 2

        # measurement model p(H_i | ...)
        with np.errstate(divide="ignore"):
            hold_mov = np.log((cur.held == mov).astype(np.float64))  # final or H_{i-1} = Mov
            p_hold = ramp(prev.dist[mov], p.hold_p_min, p.hold_p_max, p.hold_span_mm)
            ramp_h = np.where(cur.held == mov, np.log(p_hold),
                              np.where(cur.held == 0, np.log1p(-p_hold), -np.inf))
            # [interpretation] Mov = 0: both lines name H = 0, so p(H_i = 0) = 1
            robot_h = np.log(np.full(mov.shape, float(cur.held == 0)))
        log_h_open = np.where(prev.held == mov, hold_mov, np.where(mov == 0, robot_h, ramp_h))

        # rel_i = WRT if H_i = Mov else Mov; index 0 (the robot) is never a ball j in 1..B
        rel = np.where(cur.held == mov, wrt, mov)
        log_uniform_theta = -b * _LOG_2PI                       # Θ(j) ~ U(-pi, pi], all j
        sig_a = p.attention_sigma_rad
        z = cur.theta[1:] / sig_a
        log_att = -0.5 * z * z - _HALF_LOG_2PI - math.log(sig_a) - self._log_theta_mass
        att_gain = np.concatenate([[0.0], log_att + _LOG_2PI])  # swap U for N at j = rel

        # D(j) ~ N(D_{i-1}(j), 500) by default; distance: D(rel) ~ N(max(D_{i-1} - 30, 0), 30)
        x, x_prev = cur.dist[1:], prev.dist[1:]
        default = log_normal_above_zero(x, x_prev, p.default_sigma_mm)
        closer = log_normal_above_zero(x, np.maximum(x_prev - p.distance_step_mm, 0.0),
                                       p.distance_sigma_mm)
        dist_gain = np.concatenate([[0.0], closer - default])
        base = default.sum()

        open_ = np.empty((mov.size, 3))
        # [interpretation] final with no earlier final (n = 0): the default distance line
        open_[:, FINAL] = log_final + hold_mov + log_uniform_theta + base
        open_[:, ATTENTION] = log_other + log_h_open + log_uniform_theta + att_gain[rel] + base
        open_[:, DISTANCE] = log_other + log_h_open + log_uniform_theta + base + dist_gain[rel]

        # final after a first final at signal f: D(j) ~ N(mu_f(j), sigma_f(j)), n = m - f + 1
        m = context.m
        n = (m - np.arange(m))[:, None].astype(np.float64)
        sigma = np.sqrt((p.final_sigma0_mm**2 + context.m2[:m]) / (n + 1.0))
        absorbed = (log_normal_above_zero(x, context.mean[:m], sigma).sum(axis=1)
                    + log_uniform_theta)
        return Step(features=cur, open=open_, hold_mov=hold_mov, absorbed=absorbed)

    def log_open(self, step: Step, static: np.ndarray) -> np.ndarray:
        return step.open[static]

    def log_absorbed(self, step: Step, static: np.ndarray, key: np.ndarray) -> np.ndarray:
        # p(T_i = final | T_{i-1} = final) = 1; H_i = Mov; Θ uniform; D from past finals
        return step.hold_mov[static] + step.absorbed[np.asarray(key) - 1]

    def accept(self, context: Context, step: Step) -> None:
        m, x = context.m, step.features.dist[1:]
        if m == context.mean.shape[0]:
            for name in ("mean", "m2", "pair_sep"):
                arr = getattr(context, name)
                setattr(context, name, np.concatenate([arr, np.empty_like(arr)]))
        # Welford: every key f <= m gains D_m+1; key m+1 starts with it alone
        count = (m + 1 - np.arange(m))[:, None].astype(np.float64)  # counts after adding
        delta = x - context.mean[:m]
        context.mean[:m] += delta / count
        context.m2[:m] += delta * (x - context.mean[:m])
        context.mean[m] = x
        context.m2[m] = 0.0
        context.pair_sep[m] = step.features.sep[self._mov, self._wrt]
        context.m = m + 1
        context.prev = step.features

    # ---- the learned task -----------------------------------------------------------------
    def learned_task(self, posterior: Posterior, context: Context) -> LearnedTask:
        """Mov*, WRT* the most probable pair; d* the final-weighted mean separation.

        [interpretation] ``w_k = P(T_k = final | Mov*, WRT*, data)``,
        ``d* = sum_k w_k dist_k(Mov*, WRT*) / sum_k w_k``; None while ``sum_k w_k < 0.5``.
        """
        s, prob = posterior.most_probable_static()
        mov, wrt = (int(v) for v in self.static_values[s])
        w = posterior.absorbing_probs(static=s)
        total = float(w.sum())
        d = None
        if total >= 0.5:
            d = float(w @ context.pair_sep[: posterior.n_signals, s] / total)
        return LearnedTask(mov=mov, wrt=wrt, distance_mm=d, probability=prob)

    def _check(self, snap: Snapshot) -> None:
        if not isinstance(snap, Snapshot):
            raise TypeError(f"woodward2009 observes Snapshot objects, got {type(snap).__name__}")
        if snap.n_balls != self.n_balls:
            raise ValueError(
                f"the model has {self.n_balls} balls but the snapshot has {snap.n_balls}")
