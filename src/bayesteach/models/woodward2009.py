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
from scipy.special import log_ndtr, ndtr
from scipy.stats import truncnorm

from ..geometry import separations, wrap_angle
from ..inference.posterior import Posterior
from ..snapshot import Snapshot
from .base import LearnedTask, describe_task

__all__ = ["Woodward2009", "Woodward2009Params", "LearnedTask", "Prediction", "ramp"]

FINAL, ATTENTION, DISTANCE = 0, 1, 2
TYPE_NAMES = ("final", "attention", "distance")
_LOG_2PI = math.log(2 * math.pi)
_HALF_LOG_2PI = 0.5 * _LOG_2PI


def ramp(d: np.ndarray, p_min: float, p_max: float, span: float) -> np.ndarray:
    """``f(d) = max((p_min - p_max) / span * d + p_max, p_min)`` (model.md, "Ramp f")."""
    return np.maximum((p_min - p_max) / span * d + p_max, p_min)


def log_normal_above_zero(x: np.ndarray, mu: np.ndarray, sigma: float) -> np.ndarray:
    """Log density at ``x >= 0`` of N(mu, sigma) truncated to [0, inf) and renormalised.

    ``log N(x; mu, sigma) - log P(X >= 0) = log N(x; mu, sigma) - log Phi(mu / sigma)``.
    """
    z = (x - mu) / sigma
    return -0.5 * z * z - _HALF_LOG_2PI - math.log(sigma) - log_ndtr(mu / sigma)


#: rows multiplied before one ``log`` in :func:`log_normal_above_zero_sum`: 16 variances of
#: at most ~2e10 mm^2 (positions within 1 m of a 100 m room, session.py "Bounds") and 16
#: normalisers in [1/2, 1] squared stay within float64 (1e165 and 2^-32)
_PROD_ROWS = 16


def log_normal_above_zero_sum(x: np.ndarray, mu: np.ndarray, var: np.ndarray) -> np.ndarray:
    """``sum_j`` of :func:`log_normal_above_zero` down axis 0, for ``mu >= 0`` (distances).

    With ``mu >= 0``, ``Phi(mu / sigma)`` lies in [1/2, 1], so the normalisers multiply
    without underflow and one ``log`` per column serves up to :data:`_PROD_ROWS` terms (a hot
    path: (B, m)). With more balls the rows are taken in blocks of :data:`_PROD_ROWS`, one
    ``log`` of a product per block, summed: a product of 60 or more variances overflowed to
    ``inf`` (issue 12). For ``B <= 16`` this is the one-block expression, bit for bit.

    Parameters
    ----------
    x : (B, 1) or (B, m) ndarray of float64
    mu, var : (B, m) ndarray of float64
        Means (``>= 0``) and variances (``> 0``).

    Returns
    -------
    (m,) ndarray of float64
    """
    norm = ndtr(mu / np.sqrt(var))
    z2 = (x - mu) ** 2 / var
    b = x.shape[0]
    if var.shape[0] <= _PROD_ROWS:
        log_prod = np.log(var.prod(axis=0) * norm.prod(axis=0) ** 2)
    else:
        log_prod = sum(np.log(var[i:i + _PROD_ROWS].prod(axis=0)
                              * norm[i:i + _PROD_ROWS].prod(axis=0) ** 2)
                       for i in range(0, var.shape[0], _PROD_ROWS))
    return -0.5 * (z2.sum(axis=0) + log_prod) - b * _HALF_LOG_2PI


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


@dataclass(frozen=True, eq=False)
class Prediction:
    """A sampled next signal (VI.J): what the robot should make the world look like."""

    mov: int
    wrt: int
    type: int          # index into TYPE_NAMES
    held: int          # H_{i+1}
    rel: int           # the relevant ball under (Mov, WRT, H_{i+1}); 0 if none
    dist: np.ndarray   # (B+1,) D_{i+1}(j), dist[0] = 0
    theta: np.ndarray  # (B+1,) Θ_{i+1}(j), theta[0] = 0

    @property
    def type_name(self) -> str:
        return TYPE_NAMES[self.type]


@dataclass(frozen=True, eq=False)
class Features:
    """What the model reads off one snapshot; index 0 of ``dist`` is the robot."""

    dist: np.ndarray   # (B+1,) D(j), D(0) = 0
    theta: np.ndarray  # (B+1,) Θ(j), Θ(0) unused
    sep: np.ndarray    # (B+1, B+1) dist(a, b), dist(0, b) = D(b)
    held: int          # H

    @classmethod
    def of(cls, snap: Snapshot) -> Features:
        sep = separations(snap)
        rel = snap.balls - snap.robot[:2]
        theta = np.empty(sep.shape[0])
        theta[0] = 0.0
        theta[1:] = wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - snap.robot[2])
        return cls(dist=sep[0], theta=theta, sep=sep, held=snap.held)


@dataclass(eq=False)
class Context:
    """Accepted signals so far, as the model needs them (mutable; owned by one engine).

    ``keys[:n_keys]`` are the merge keys the model still keeps, ascending: every key
    ``1..m`` until an engine calls :meth:`Woodward2009.retain_keys`. ``mean[:, j], m2[:, j]``
    (one row per ball) are Welford running statistics of ``D_k(j)`` over ``k = f..m``: the
    past final signals under merge key ``f = keys[j]``.
    ``pair_sep[k-1, s]`` is ``dist_k(Mov_s, WRT_s)``, for the learned separation.
    """

    prev: Features
    m: int = 0
    mean: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    m2: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    pair_sep: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    keys: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    n_keys: int = 0

    @property
    def kept_keys(self) -> np.ndarray:
        """``(n_keys,)`` view of the kept merge keys, ascending."""
        return self.keys[: self.n_keys]

    def inv_count(self) -> np.ndarray:
        """``(n_keys,)`` ``1 / (m - f + 2)`` for the kept keys f (count of finals incl. signal
        i = m + 1); the same divisions, bit for bit, whichever keys are kept."""
        return 1.0 / (self.m + 2 - self.kept_keys)

    def slots(self, key: np.ndarray) -> np.ndarray:
        """Positions of merge keys ``key`` (any shape) among the kept keys (:func:`_slots`)."""
        return _slots(self.kept_keys, key)


def _slots(kept: np.ndarray, key: np.ndarray) -> np.ndarray:
    """Positions of merge keys ``key`` (any int array) in the ascending ``kept : (n,)``.

    Raises
    ------
    KeyError
        For a key the model no longer keeps: an engine asked for a key it had said it would
        not ask for again (:meth:`Woodward2009.retain_keys`).
    """
    key = np.asarray(key)
    pos = np.searchsorted(kept, key)
    if key.size and (kept.size == 0
                     or not np.array_equal(kept[np.minimum(pos, kept.size - 1)], key)):
        raise KeyError("merge key(s) the model no longer keeps (retain_keys dropped them)")
    return pos


@dataclass(frozen=True, eq=False)
class Step:
    """Per-signal tables: every factor of Eq. 5 for every hypothesis is a lookup in these."""

    features: Features
    open: np.ndarray      # (S, 3) log factors for merge key 0
    hold_mov: np.ndarray  # (S,)  log [H_i = Mov]
    keys: np.ndarray      # (n,) the kept merge keys, ascending (1..m until retain_keys)
    absorbed: np.ndarray  # (n+1,) key-dependent part of the final factor: [0] unused (nan),
    #                       [1 + j] for key keys[j]; by key itself while every key is kept
    dense: bool           # keys == 1..m: absorbed[key] directly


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
    default_selector = "sample"

    def __init__(self, params: Woodward2009Params | None = None) -> None:
        self.params = params if params is not None else Woodward2009Params()
        b = self.params.n_balls
        self.static_values = np.array(
            [(mov, wrt) for mov in range(b + 1) for wrt in range(1, b + 1) if mov != wrt],
            dtype=np.int64)
        self._mov, self._wrt = self.static_values.T
        # log mass of N(0, sigma) inside (-pi, pi]: the attention density's normaliser
        sig = self.params.attention_sigma_rad
        log_mass = math.log(math.erf(math.pi / (sig * math.sqrt(2.0))))
        # log N(θ; 0, σ) / mass - log U = -z²/2 + this
        self._log_att_const = -_HALF_LOG_2PI - math.log(sig) - log_mass + _LOG_2PI

    @classmethod
    def for_balls(cls, n_balls: int) -> Woodward2009:
        """The paper's parameters in a room with ``n_balls`` balls."""
        return cls(Woodward2009Params(n_balls=n_balls))

    @property
    def n_balls(self) -> int:
        return self.params.n_balls

    def log_prior(self) -> np.ndarray:
        """Eq. 6: uniform over the ``B*B`` pairs (Mov, WRT)."""
        n = self.static_values.shape[0]
        return np.full(n, -math.log(n))

    # ---- context --------------------------------------------------------------------------
    def start(self, observation: Snapshot) -> Context:
        observation = getattr(observation, "snapshot", observation)  # an event holding one
        self._check(observation)
        b, s = self.n_balls, self.static_values.shape[0]
        return Context(prev=Features.of(observation), mean=np.empty((b, 16)),
                       m2=np.empty((b, 16)), pair_sep=np.empty((16, s)),
                       keys=np.empty(16, dtype=np.int64))

    def prepare(self, context: Context, observation: Snapshot) -> Step:
        """Tables of every factor of signal ``i = m + 1`` (model.md, "Posterior").

        Per-ball quantities are computed once as ``(B+1,)`` vectors and gathered by
        hypothesis; H_{i-1} and H_i are scalars, so the branches on them are taken once.
        """
        observation = getattr(observation, "snapshot", observation)  # an event holding one
        self._check(observation)
        p, prev, cur = self.params, context.prev, Features.of(observation)
        mov, wrt, b = self._mov, self._wrt, self.n_balls
        h_prev, h_cur = prev.held, cur.held

        # motion model p(T_i | ...), for merge key 0 (T_{i-1} not final; or i = 1)
        # d = D_{i-1}(WRT) if H_{i-1} = Mov else D_{i-1}(Mov) + dist_{i-1}(Mov, WRT)
        d = prev.dist[mov] + prev.sep[mov, wrt]
        held_mov = mov == h_prev
        d[held_mov] = prev.dist[wrt[held_mov]]
        p_final = ramp(d, p.final_p_min, p.final_p_max, p.final_span_mm)
        log_final = np.log(p_final)
        log_other = np.log1p(-p_final)  # attention = distance = (1 - f) / 2; the 1/2 below

        # measurement model p(H_i | ...), as a table over Mov = 0..B
        h_final = np.full(b + 1, -np.inf)  # T_i = final (or H_{i-1} = Mov): H_i = Mov
        h_final[h_cur] = 0.0
        p_hold = ramp(prev.dist, p.hold_p_min, p.hold_p_max, p.hold_span_mm)
        h_open = np.full(b + 1, -np.inf)   # otherwise: f(D_{i-1}(Mov)) for H_i = Mov, else H = 0
        if h_cur == 0:
            h_open[1:] = np.log1p(-p_hold[1:])
            h_open[0] = 0.0  # [interpretation] Mov = 0: both lines name H = 0: p(H_i = 0) = 1
        else:
            h_open[h_cur] = math.log(p_hold[h_cur])
        h_open[h_prev] = h_final[h_prev]   # H_{i-1} = Mov: H_i = Mov with probability 1
        hold_mov = h_final[mov]

        # rel_i = WRT if H_i = Mov else Mov; gains are 0 at index 0 (the robot is no ball j)
        rel = np.where(mov == h_cur, wrt, mov)
        # Θ(j) ~ U(-pi, pi] for every j, except attention: Θ(rel) ~ N(0, 20°) on (-pi, pi]
        z = cur.theta / p.attention_sigma_rad
        att_gain = -0.5 * z * z + self._log_att_const
        att_gain[0] = 0.0
        # D(j) ~ N(D_{i-1}(j), 500) by default; distance: D(rel) ~ N(max(D_{i-1} - 30, 0), 30)
        default = log_normal_above_zero(cur.dist, prev.dist, p.default_sigma_mm)
        closer = log_normal_above_zero(
            cur.dist, np.maximum(prev.dist - p.distance_step_mm, 0.0), p.distance_sigma_mm)
        dist_gain = closer - default
        dist_gain[0] = 0.0
        const = default[1:].sum() - b * _LOG_2PI

        open_ = np.empty((mov.size, 3))
        # [interpretation] final with no earlier final (n = 0): the default distance line
        open_[:, FINAL] = log_final + hold_mov + const
        common = log_other + h_open[mov] + (const - math.log(2.0))
        open_[:, ATTENTION] = common + att_gain[rel]
        open_[:, DISTANCE] = common + dist_gain[rel]

        # final after a first final at signal f: D(j) ~ N(mu_f(j), sigma_f(j)), n = m - f + 1,
        # for every kept key f at once (every f = 1..m unless an engine called retain_keys:
        # O(kept keys), not O(m)); the Θ(j) stay uniform
        n, keys = context.n_keys, context.kept_keys
        var = (p.final_sigma0_mm**2 + context.m2[:, :n]) * context.inv_count()
        absorbed = np.empty(n + 1)  # [1 + j]: key keys[j]; [0] is not absorbed
        absorbed[0] = np.nan
        absorbed[1:] = log_normal_above_zero_sum(cur.dist[1:, None], context.mean[:, :n], var)
        absorbed[1:] -= b * _LOG_2PI
        return Step(features=cur, open=open_, hold_mov=hold_mov, keys=keys.copy(),
                    absorbed=absorbed, dense=n == context.m)

    def log_open(self, step: Step, static: np.ndarray) -> np.ndarray:
        return step.open[static]

    def log_absorbed(self, step: Step, static: np.ndarray, key: np.ndarray) -> np.ndarray:
        # p(T_i = final | T_{i-1} = final) = 1; H_i = Mov; Θ uniform; D from past finals
        if step.dense:
            return step.hold_mov[static] + step.absorbed[key]
        return step.hold_mov[static] + step.absorbed[1 + _slots(step.keys, key)]

    def accept(self, context: Context, step: Step) -> None:
        m, n, x = context.m, context.n_keys, step.features.dist[1:, None]
        if m == context.pair_sep.shape[0]:
            context.pair_sep = np.concatenate([context.pair_sep, np.empty_like(context.pair_sep)])
        if n == context.keys.size:
            context.mean = np.concatenate([context.mean, np.empty_like(context.mean)], axis=1)
            context.m2 = np.concatenate([context.m2, np.empty_like(context.m2)], axis=1)
            context.keys = np.concatenate([context.keys, np.empty_like(context.keys)])
        # Welford: every kept key f <= m gains D_{m+1}; key m+1 starts with it alone
        mean, m2 = context.mean[:, :n], context.m2[:, :n]
        delta = x - mean
        mean += delta * context.inv_count()   # counts after adding: m - f + 2
        m2 += delta * (x - mean)
        context.mean[:, n] = x[:, 0]
        context.m2[:, n] = 0.0
        context.keys[n] = m + 1
        context.n_keys = n + 1
        context.pair_sep[m] = step.features.sep[self._mov, self._wrt]
        context.m = m + 1
        context.prev = step.features

    def retain_keys(self, context: Context, keys: np.ndarray) -> None:
        """Forget the statistics of every merge key not in ``keys`` (optional protocol hook).

        The engine promises to ask for no other key ``1..m`` again (a key of a later signal
        may still come); ``prepare`` and :meth:`accept` then cost O(kept keys) per signal,
        not O(m). ``sample_next`` refuses a forgotten key. Engines that never call this
        keep every key, exactly as before.

        Parameters
        ----------
        context : Context
            Changed in place.
        keys : (k,) ndarray of int
            Merge keys still in use (``>= 1``; 0, no final yet, needs no statistics).
        """
        n, keys = context.n_keys, np.asarray(keys)
        kept = context.keys[:n]
        if n == 0 or (keys.size == n and np.array_equal(keys, kept)):
            return                                      # the usual case: nothing dropped
        keep = np.zeros(n, dtype=bool)
        pos = np.minimum(np.searchsorted(kept, keys), n - 1)
        keep[pos[kept[pos] == keys]] = True
        k = int(keep.sum())
        context.mean[:, :k] = context.mean[:, :n][:, keep]
        context.m2[:, :k] = context.m2[:, :n][:, keep]
        context.keys[:k] = context.keys[:n][keep]
        context.n_keys = k

    # ---- prediction (action selection, VI.J) -------------------------------------------
    def sample_next(self, static: int, key: int, context: Context,
                    rng: np.random.Generator) -> Prediction:
        """Sample ``T_{i+1}, H_{i+1}, D_{i+1}, Θ_{i+1}`` in that order (model.md, VI.J).

        Conditioned on a posterior sample: static hypothesis ``static`` and merge key ``key``
        (the index of its first final signal, 0 if none), and on the last accepted signal
        held in ``context``.
        """
        p, prev, b = self.params, context.prev, self.n_balls
        mov, wrt = (int(v) for v in self.static_values[static])
        # T_{i+1}: final is absorbing; otherwise the ramp over the distance still to cover
        if key >= 1:
            t = FINAL
        else:
            d = prev.dist[wrt] if prev.held == mov else prev.dist[mov] + prev.sep[mov, wrt]
            p_final = float(ramp(d, p.final_p_min, p.final_p_max, p.final_span_mm))
            t = int(rng.choice(3, p=[p_final, (1 - p_final) / 2, (1 - p_final) / 2]))
        # H_{i+1}
        if t == FINAL or prev.held == mov or mov == 0:
            held = mov
        else:
            p_hold = float(ramp(prev.dist[mov], p.hold_p_min, p.hold_p_max, p.hold_span_mm))
            held = mov if rng.random() < p_hold else 0
        rel = wrt if held == mov else mov
        # D_{i+1}(j): truncated normals; Θ_{i+1}(j): uniform, or N(0, 20°) at rel on attention
        mu = prev.dist[1:].copy()
        sigma = np.full(b, p.default_sigma_mm)
        if t == FINAL and key >= 1:
            n = context.m - key + 1
            j = int(context.slots(np.array(key)))
            mu = context.mean[:, j].copy()
            sigma = np.sqrt((p.final_sigma0_mm**2 + context.m2[:, j]) / (n + 1))
        elif t == DISTANCE and rel >= 1:
            mu[rel - 1] = max(prev.dist[rel] - p.distance_step_mm, 0.0)
            sigma[rel - 1] = p.distance_sigma_mm
        dist = np.zeros(b + 1)
        dist[1:] = truncnorm.rvs(-mu / sigma, np.inf, loc=mu, scale=sigma, random_state=rng)
        theta = np.zeros(b + 1)
        theta[1:] = rng.uniform(-math.pi, math.pi, size=b)
        if t == ATTENTION and rel >= 1:
            lim = math.pi / p.attention_sigma_rad
            theta[rel] = truncnorm.rvs(-lim, lim, scale=p.attention_sigma_rad, random_state=rng)
        return Prediction(mov=mov, wrt=wrt, type=t, held=held, rel=rel, dist=dist, theta=theta)

    def sample_goals(self, posterior: Posterior, context: Context, snap: Snapshot,
                     rng: np.random.Generator) -> tuple:
        """Goals, label and prediction for the ``sample`` selector (woodward2009_acts.py)."""
        from .woodward2009_acts import sample_goals

        return sample_goals(self, posterior, context, snap, rng)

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

    # ---- readout (the model protocol above the factors, models/base.py) ----------------------
    task_names = ("mov", "wrt")

    def value_label(self, name: str, value: int) -> str:
        """How a value of a static variable reads to a person."""
        if name == "mov":
            return "the robot itself" if value == 0 else f"ball {value}"
        if name == "wrt":
            return f"ball {value}"
        raise KeyError(f"unknown variable {name!r}; this model has mov, wrt")

    def describe(self, lt: LearnedTask) -> str:
        return describe_task(lt.mov, lt.wrt, lt.distance_mm)

    def _check(self, snap: Snapshot) -> None:
        if not isinstance(snap, Snapshot):
            raise TypeError(f"woodward2009 observes Snapshot objects, got {type(snap).__name__}")
        if snap.n_balls != self.n_balls:
            raise ValueError(
                f"the model has {self.n_balls} balls but the snapshot has {snap.n_balls}")
