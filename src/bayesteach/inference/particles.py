"""Particle filtering over a :class:`TaskModel` (the paper's section VIII.B).

The paper keeps one probability per point of the ``S * T**m`` posterior space and suggests
particle filtering once that vector is too large. This engine keeps ``N`` weighted full
hypotheses ``(s, T_1..T_m)`` instead; it consumes the same model object as the exact engines
and knows nothing about balls.

Proposal
    ``T_i`` is discrete, so the *fully adapted* (optimal) proposal is available: for every
    particle evaluate the log factor of all ``T`` types (``log_open`` for particles with merge
    key 0; ``log_absorbed`` for the absorbing type of the others, every other type being
    impossible), draw ``T_i`` with probability proportional to them, and multiply the
    particle's weight by their sum, the predictive likelihood (model.md, Eq. 5)::

        F_i[j, t] = log p(T_i = t, O_i | s_j, T^{i-1}_j)
        log w_j  <- log w_j + logsumexp_t F_i[j, t],   T_i(j) ~ exp(F_i[j, :] - logsumexp)

    A signal that every particle gives probability zero raises
    :class:`~bayesteach.inference.errors.InconsistentEvidence` *before* anything is drawn:
    neither the particles nor the random generator change, and the engine goes on exactly as
    if the signal had never come. A particle approximation can reject a signal that the exact
    posterior accepts (its only explanations lay in hypotheses no particle holds), never the
    reverse.

Resampling
    by a scheme named in :data:`RESAMPLERS` (pure functions ``(rng, weights, n) -> indices``)
    when ``ESS / N < ess_threshold``, ``ESS = (sum w)^2 / sum w^2``. By default
    (``balance_static``) resampling happens *within* static hypotheses: it draws from
    ``u_j = w_j / W(s_j)`` (``W(s)``: the total weight of static ``s``, its posterior
    estimate), so every live static keeps ``N / S`` particles, and gives the offspring in ``s``
    weight ``W(s) / count(s)``; ESS is that of ``u``. The static posterior is carried by the
    weights and no static hypothesis is ever lost. Textbook SIR (``balance_static=False``)
    resamples on ``w`` and loses for good every static hypothesis whose posterior falls
    below ~1/N: on the paper's own session (examples/paper_session.jsonl) the right pair
    (Mov=1, WRT=2) drops to ~1e-6 after signal 6 and wins at signal 7, and SIR learns
    (Mov=1, WRT=3) for 20 seeds out of 20 even with N = 20,000.

What no particle filter does here
    Final is absorbing and its distance model is sharp, so a merge class ``(s, key)`` can
    fall to 1e-10 of its static's mass and carry it all a few signals later (a final that
    "was certain" until the robot moved away). Such a class has no particle left, whatever
    the resampling. The accuracy tests run on sessions where every class that later holds
    >= 1 % had conditional mass >= 0.1 at every earlier signal; of 60 random sessions
    (tests/sessions.py, B = 2, 3, 4, 12 signals) the default filter follows the exact
    marginals within 1.5 sqrt(S / N) at every step on 31 at N = 2,000 and 30 at N = 20,000
    (SIR: 20 and 20; Rao-Blackwellised: 27 and 28): more particles do not help the others.

Rao-Blackwellised variant (``rao_blackwellised=True``)
    Particles are type histories only; each carries its exact weight over the ``S`` static
    hypotheses, ``v_j[s] = p(s, T^m_j, O^m) / q(T^m_j)``. The proposal marginalises ``s``:
    ``g_j[t] = sum_s v_j[s] F_i[s, t]``, ``T_i(j) ~ g_j / Z_j``, ``Z_j = sum_t g_j[t]``,
    ``v_j[s] <- v_j[s] F_i[s, T_i(j)] Z_j / g_j[T_i(j)]``. Exact in ``s``, ``S`` times the
    work; but the key is drawn from the mixture over ``s``, so the minority statics get the
    majority's merge keys: it fails the paper session (20/20 seeds at every N) and, on the
    three test sessions below, rejects a signal the exact engine accepts in 5 runs of 15.

Measured
    TV to the exact (collapsed) posterior: the largest of the Mov, WRT and latest-type
    marginals at each accepted signal, on the three sessions of tests/test_particles.py
    (8 accepted, 4 rejected signals each) x 5 filter seeds; "false reject" counts runs that
    rejected a signal the exact engine accepted; paper: seeds (of 20) whose worst step is off
    by more than 0.1.

    ::

        variant             N       TV mean  TV worst  false rejects  paper wrong
        default            1,000    0.0055   0.050      0/15           9/20
        default            2,000    0.0048   0.049      0/15           4/20
        default            5,000    0.0032   0.033      0/15           0/20
        default           20,000    0.0015   0.017      0/15           0/20
        Rao-Blackwellised  2,000    0.0020*   --        5/15          20/20
        Rao-Blackwellised 20,000    0.0009*   --        5/15          20/20
        SIR                2,000     --       --       10/15          20/20
        SIR               20,000     --       --        9/15          20/20
        (* over the runs without a false reject)

    Update latency of every engine: BENCHMARKS.md ("Update latency"). Hence the default: the
    plain filter with ``balance_static``: as accurate as the Rao-Blackwellised one per unit
    time where both work, and the only one that gets the paper's session right.

Type histories: a pruned genealogy
    Each signal appends one generation of ``N`` nodes and, when the previous signal
    resampled (to anything but the identity), each node's parent index (``uint16`` for
    ``N <= 65,536``, else ``uint32``). Types take 2 bits per node, or nothing for nodes of the
    absorbing type when they are the large majority (only the others are listed), so an
    absorbed particle's history is free. An update therefore costs O(N) whatever ``m``:
    resampling never copies histories (and the model's ``prepare`` is told, through its
    optional ``retain_keys`` hook, the merge keys the particles still hold, so it need not
    work for all ``m``: protocol.py, "Forgetting merge keys"). When the stored nodes
    double, nodes without living descendant are dropped and the generations that every
    living particle shares move to a ``trunk`` of 1 byte per signal (path storage, Jacob,
    Murray & Rubenthaler 2015). ``Posterior.sample`` walks the tree back, one gather per
    stored generation. Measured after 1000 signals: 3-4 bytes per particle on the absorbed
    session, 258 bytes per particle (2 bits per open particle per signal) on the open one;
    N = 100,000: 0.4 MB and 24.5 MB.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._numeric import exp_below, logsumexp
from .base import Engine
from .enumerate import DEFAULT_MEMORY_CAP
from .errors import InconsistentEvidence, MemoryCapExceeded
from .posterior import Posterior, Samples
from .protocol import TaskModel
from .resampling import RESAMPLERS, multinomial, systematic

__all__ = ["ParticleEngine", "effective_sample_size", "DEFAULT_N_PARTICLES"]

DEFAULT_N_PARTICLES = 2000


def _ess_and_weights(log_w: np.ndarray) -> tuple[float, np.ndarray]:
    """Kish's ESS of ``log_w : (N,)`` and the weights ``w = exp(log_w - max)`` it used.

    One exponential pass, and no BLAS: OpenBLAS's threaded ``ddot`` was measured to stall
    for milliseconds per call on a loaded machine. Weights below ``1e-150`` of the largest
    are left out of ``sum w**2``: their squares (< 1e-300) cannot change a sum that contains 1,
    and squaring them would produce subnormal numbers, which cost the CPU 10-50x a normal
    multiply.
    """
    top = log_w.max()
    if not np.isfinite(top):
        raise ValueError("every weight is zero: the effective sample size is undefined")
    w = exp_below(log_w, top)
    v = np.where(w > 1e-150, w, 0.0)
    return float(w.sum() ** 2 / np.einsum("i,i->", v, v)), w


def effective_sample_size(log_w: np.ndarray) -> float:
    """Kish's ``(sum_j w_j)**2 / sum_j w_j**2`` from log weights ``log_w : (N,)``."""
    return _ess_and_weights(np.asarray(log_w, dtype=np.float64))[0]


def _log_rows(log_f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row-wise ``logsumexp`` of ``log_f : (n, K)``, keeping the terms for a draw.

    ``K`` (the number of types) is small, so the reductions run down the ``K`` columns of a
    column-major copy: NumPy reduces a short inner axis 5-10x slower than it combines columns.

    Returns
    -------
    log_norm : (n,) ndarray of float64
        ``logsumexp`` of each row, ``-inf`` for a row that is all ``-inf``.
    e : (K, n) ndarray of float64
        ``exp(log_f - top)`` *transposed*: each row's terms relative to its largest (0 in a
        dead row).
    top : (n,) ndarray of float64
        Each row's maximum, 0 for a dead row.
    """
    cols = np.ascontiguousarray(log_f.T)                           # (K, n)
    top = cols[0].copy()
    for c in cols[1:]:
        np.maximum(top, c, out=top)
    top[~np.isfinite(top)] = 0.0
    e = exp_below(cols, top)
    total = e[0].copy()
    for c in e[1:]:
        total += c
    with np.errstate(divide="ignore"):
        log_norm = np.log(total) + top
    return log_norm, e, top


def _draw_rows(rng: np.random.Generator, e: np.ndarray) -> np.ndarray:
    """One index per column of ``e : (K, n)``, with probability ``e[k, j] / sum_k e[k, j]``.

    Inverse CDF with one uniform per draw: a live column's sum is positive, and ``U * sum``
    is then strictly below it in floating point, so the first cumulative sum above ``u`` has
    positive mass: an impossible entry is never drawn. A dead column (all 0) gives ``K - 1``.
    """
    running = [e[0]]
    for c in e[1:]:
        running.append(running[-1] + c)
    u = rng.random(e.shape[1]) * running[-1]
    idx = np.zeros(e.shape[1], dtype=np.int64)
    for r in running[:-1]:
        idx += r <= u
    return idx


def _group_logsumexp(log_w: np.ndarray, group: np.ndarray, n_groups: int) -> np.ndarray:
    """``(n_groups,)`` ``logsumexp`` of ``log_w : (N,)`` over each group (``-inf`` if empty).

    Each group is shifted by its own maximum, so a group far below the others keeps its exact
    log mass instead of underflowing.
    """
    top = np.full(n_groups, -np.inf)
    np.maximum.at(top, group, log_w)
    top[~np.isfinite(top)] = 0.0
    total = np.bincount(group, weights=exp_below(log_w, top[group]), minlength=n_groups)
    with np.errstate(divide="ignore"):
        return np.log(total) + top


def _index_dtype(n: int) -> type[np.unsignedinteger]:
    return np.uint16 if n <= 2**16 else np.uint32


# ---- type histories ---------------------------------------------------------------------------
def _pack2(types: np.ndarray) -> np.ndarray:
    """Four 2-bit types per byte: ``(ceil(n / 4),)`` uint8."""
    t = np.zeros(-(-types.size // 4) * 4, dtype=np.uint8)
    t[: types.size] = types
    t = t.reshape(-1, 4)
    return t[:, 0] | (t[:, 1] << 2) | (t[:, 2] << 4) | (t[:, 3] << 6)


def _unpack2(packed: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    shift = ((nodes & 3) << 1).astype(np.uint8)
    return ((packed[nodes >> 2] >> shift) & 3).astype(np.int8)


@dataclass(frozen=True, eq=False)
class _Generation:
    """The nodes one signal added to the genealogy: their types and parents (read-only).

    Types are stored densely, 2 bits per node (``packed``, when there are at most 4 types) or
    1 byte (``dense``); or, when most nodes are of the absorbing type ``a``, sparsely: only the
    nodes of other types (``pos`` sorted, ``vals``), every other node being of type ``a``, so
    that an absorbed particle's later types cost nothing. ``parent`` maps each node to its
    parent in the previous generation; None is the identity (no resampling in between), and it
    is ignored in the first generation kept.
    """

    size: int
    a: int | None
    dense: np.ndarray | None = None
    packed: np.ndarray | None = None
    pos: np.ndarray | None = None
    vals: np.ndarray | None = None
    parent: np.ndarray | None = None

    @classmethod
    def of(cls, types: np.ndarray, a: int | None, parent: np.ndarray | None) -> _Generation:
        n = types.size
        small = n == 0 or int(types.max()) < 4
        dense_bytes = -(-n // 4) if small else n
        if a is not None:
            other = np.flatnonzero(types != a)
            dt = _index_dtype(n)
            if other.size * (1 + np.dtype(dt).itemsize) < dense_bytes:
                return cls(n, a, pos=other.astype(dt), vals=types[other], parent=parent)
        if small:
            return cls(n, a, packed=_pack2(types), parent=parent)
        return cls(n, a, dense=types, parent=parent)

    @property
    def nbytes(self) -> int:
        return sum(x.nbytes for x in (self.dense, self.packed, self.pos, self.vals, self.parent)
                   if x is not None)

    def lookup(self, nodes: np.ndarray) -> np.ndarray:
        """``(n,)`` int8 types of the given nodes."""
        if self.packed is not None:
            return _unpack2(self.packed, nodes)
        if self.dense is not None:
            return self.dense[nodes]
        out = np.full(nodes.shape, self.a, dtype=np.int8)
        if self.pos.size:
            i = np.minimum(np.searchsorted(self.pos, nodes), self.pos.size - 1)
            hit = self.pos[i] == nodes
            out[hit] = self.vals[i[hit]]
        return out

    def keep(self, alive: np.ndarray, parent: np.ndarray | None) -> _Generation:
        """The nodes ``alive`` (sorted unique), renumbered ``0..len(alive)-1``, new parents."""
        if self.pos is None:
            return _Generation.of(self.lookup(alive), self.a, parent)
        inv = np.full(self.size, -1, dtype=np.int64)
        inv[alive] = np.arange(alive.size)
        new = inv[self.pos]
        kept = new >= 0
        types = np.full(alive.size, self.a, dtype=np.int8)
        types[new[kept]] = self.vals[kept]
        return _Generation.of(types, self.a, parent)

    def with_parent(self, parent: np.ndarray | None) -> _Generation:
        return _Generation(self.size, self.a, self.dense, self.packed, self.pos, self.vals,
                           parent)


def _as_parent(sel: np.ndarray, n_prev: int) -> np.ndarray | None:
    """Parent indices in their smallest dtype, or None when they are the identity."""
    if sel.size == n_prev and np.array_equal(sel, np.arange(n_prev)):
        return None
    return sel.astype(_index_dtype(n_prev))


@dataclass(frozen=True, eq=False)
class _Lineage:
    """A read-only snapshot of a :class:`_Genealogy` (what a posterior keeps)."""

    trunk: np.ndarray                       # (c,) int8: types shared by every living particle
    gens: tuple[_Generation, ...]
    pending: np.ndarray | None              # current particle -> node of the last generation

    def histories(self, particles: np.ndarray) -> np.ndarray:
        """``(n, m)`` int8 type histories of the given current particles (indices ``(n,)``)."""
        c, n_gen = self.trunk.size, len(self.gens)
        out = np.empty((c + n_gen, particles.size), dtype=np.int8)
        out[:c] = self.trunk[:, None]
        cur = particles if self.pending is None else self.pending[particles]
        for g in range(n_gen - 1, -1, -1):
            gen = self.gens[g]
            out[c + g] = gen.lookup(cur)
            if g and gen.parent is not None:
                cur = gen.parent[cur]
        return np.ascontiguousarray(out.T)


class _Genealogy:
    """The type histories of ``N`` particles as an ancestry tree with path-storage pruning.

    Generation ``g`` holds one node per particle as it was right after signal ``g`` (before
    that signal's resampling): see :class:`_Generation`. ``pending`` maps current particles to
    nodes of the last generation (None: identity). When the stored nodes double, nodes with
    no living descendant are dropped and the leading generations reduced to a single node
    (every living particle descends from it) move to ``trunk``, one byte per signal
    (path storage; Jacob, Murray & Rubenthaler, 2015). Generations are replaced, never
    modified, so snapshots stay valid; the trunk is written only past every snapshot's end.
    """

    def __init__(self, n: int, absorbing: int | None) -> None:
        self.n = n
        self.a = absorbing
        self._trunk = np.empty(16, dtype=np.int8)
        self._n_trunk = 0
        self._gens: list[_Generation] = []
        self.pending: np.ndarray | None = None
        self._clean = 0     # in generations 1..clean-1 every node of the previous one has a child
        self._nodes = 0     # nodes stored (trunk excluded)
        self._budget = 4 * n

    @property
    def n_signals(self) -> int:
        return self._n_trunk + len(self._gens)

    @property
    def nbytes(self) -> int:
        """Bytes held by the histories (trunk capacity included)."""
        pend = 0 if self.pending is None else self.pending.nbytes
        return self._trunk.nbytes + pend + sum(g.nbytes for g in self._gens)

    def append(self, types: np.ndarray, resampled: np.ndarray | None) -> None:
        """Add generation ``m + 1``: ``types (N,)`` of the particles *before* resampling, and
        the resampling indices ``resampled (N,)`` applied after it (``None``: not resampled)."""
        self._gens.append(_Generation.of(types, self.a, self.pending))
        self.pending = None if resampled is None else _as_parent(resampled, self.n)
        self._nodes += types.size
        if self._nodes > self._budget:
            self.prune()
            self._budget = max(2 * self._nodes, 4 * self.n)

    def prune(self) -> None:
        """Drop nodes without living descendants; move coalesced generations to the trunk."""
        gens = self._gens
        if not gens:
            return
        alive = None  # sorted alive nodes of generation g; None: all of them
        if self.pending is not None:
            mask = np.zeros(gens[-1].size, dtype=bool)
            mask[self.pending] = True
            if not mask.all():
                alive = np.flatnonzero(mask)
                self.pending = _as_parent((np.cumsum(mask) - 1)[self.pending], alive.size)
        for g in range(len(gens) - 1, -1, -1):
            gen = gens[g]
            if alive is None and g < self._clean:
                break  # this generation and every earlier one are already minimal
            if g == 0:
                if alive is not None:
                    gens[0] = gen.keep(alive, None)
                break
            # parents of the alive nodes, in the previous generation's numbering
            if alive is None:
                sel = np.arange(gen.size) if gen.parent is None else gen.parent
            else:
                sel = alive if gen.parent is None else gen.parent[alive]
            mask = np.zeros(gens[g - 1].size, dtype=bool)
            mask[sel] = True
            prev_alive = None if mask.all() else np.flatnonzero(mask)
            n_prev = gens[g - 1].size if prev_alive is None else prev_alive.size
            parent = _as_parent(sel if prev_alive is None else (np.cumsum(mask) - 1)[sel],
                                n_prev)
            gens[g] = gen.with_parent(parent) if alive is None else gen.keep(alive, parent)
            alive = prev_alive
        self._clean = len(gens)
        # coalesced prefix: sizes never decrease forward, so the size-1 generations lead
        k = 0
        while k < len(gens) - 1 and gens[k].size == 1:
            k += 1
        if k:
            need = self._n_trunk + k
            if need > self._trunk.size:
                grown = np.empty(max(2 * self._trunk.size, need), dtype=np.int8)
                grown[: self._n_trunk] = self._trunk[: self._n_trunk]
                self._trunk = grown
            zero = np.zeros(1, dtype=np.intp)
            self._trunk[self._n_trunk : need] = [gens[i].lookup(zero)[0] for i in range(k)]
            self._n_trunk = need
            del gens[:k]
            gens[0] = gens[0].with_parent(None)
            self._clean -= k
        self._nodes = sum(g.size for g in gens)

    def snapshot(self) -> _Lineage:
        return _Lineage(trunk=self._trunk[: self._n_trunk], gens=tuple(self._gens),
                        pending=self.pending)


# ---- the engine -------------------------------------------------------------------------------
def _check_int(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an int, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


class ParticleEngine(Engine):
    """Sequential importance resampling over full hypotheses ``(s, T_1..T_m)``.

    Parameters
    ----------
    model : TaskModel
    start : observation
        The world state when teaching starts (index 0).
    n_particles : int, default 2000
        ``N``; ``None`` means the default (what ``bayesteach infer`` passes without
        ``--particles``).
    seed : int, optional
        Seed of a new ``numpy.random.default_rng``. At most one of ``seed`` and ``rng``; with
        neither, fresh OS entropy.
    rng : numpy.random.Generator, optional
        Generator to draw from (used, not copied).
    resampling : str, default "systematic"
        A name in :data:`RESAMPLERS`: systematic, stratified, residual or multinomial.
    ess_threshold : float in [0, 1], default 0.5
        Resample when ``ESS / N`` falls below it (0: never; 1: whenever the weights are not
        all equal).
    rao_blackwellised : bool, default False
        Particles over type histories only, each with its exact weight over the static
        hypotheses (module docstring). Measured 3-4x slower per particle, no more accurate per
        unit time, and wrong on the paper's session: not the default.
    balance_static : bool, optional
        Plain filter only (the default for it: True). Resample *within* static hypotheses:
        every static hypothesis with positive weight gets an equal share of the ``N``
        particles (floor or ceil with systematic resampling), weighted so that its total
        weight is unchanged; ESS is that of the within-static weights. False gives textbook
        SIR, which resamples on the joint weights and loses for good every static
        hypothesis whose posterior falls below ``~1/N``. ``balance_static=True`` with
        ``rao_blackwellised=True`` is an error (there is no per-particle static to balance).
    memory_cap_bytes : int, default 2 GiB (``enumerate.DEFAULT_MEMORY_CAP``)
        The filter refuses to start (:class:`MemoryCapExceeded`, before allocating) when
        :meth:`bytes_estimate` for ``N`` particles is over it.

    Notes
    -----
    Memory per particle, with ``S`` static hypotheses: the plain filter holds the static
    index (int32), the merge key (int32) and the log weight (float64), 16 bytes; the
    Rao-Blackwellised one a log weight per static hypothesis and the key, ``8 S + 4`` bytes
    (76 for S = 9). An update allocates temporaries of about 100 bytes (plain) or
    ``24 S T + 40`` bytes (Rao-Blackwellised) per particle. Type histories (module
    docstring) cost at most 2 bits per particle per signal for open particles, nothing for
    absorbed ones, plus 2 bytes per particle per resampling (``N <= 65,536``) until pruning
    drops the branches that died out; :attr:`history_nbytes` reports them.

    The random generator advances only on accepted signals: an update draws after it has
    checked that the evidence is consistent.

    The initial particles take the static hypotheses by systematic resampling (in proportion
    to the prior; uniformly over its support with ``balance_static``), weighted
    ``prior(s) / count(s)``, so the estimate is exactly the prior before any signal (with
    ``N < S``, some static hypotheses start with no particle).
    """

    name = "particles"

    def __init__(
        self,
        model: TaskModel,
        start: Any,
        *,
        n_particles: int | None = DEFAULT_N_PARTICLES,
        seed: int | None = None,
        rng: np.random.Generator | None = None,
        resampling: str = "systematic",
        ess_threshold: float = 0.5,
        rao_blackwellised: bool = False,
        balance_static: bool | None = None,
        memory_cap_bytes: int = DEFAULT_MEMORY_CAP,
    ) -> None:
        n = _check_int("n_particles", DEFAULT_N_PARTICLES if n_particles is None else n_particles,
                       1)
        cap = _check_int("memory_cap_bytes", memory_cap_bytes, 1)
        if not isinstance(rao_blackwellised, bool):
            raise ValueError(f"rao_blackwellised must be a bool, got {rao_blackwellised!r}")
        need = self.bytes_estimate(n, model.static_values.shape[0], len(model.type_names),
                                   rao_blackwellised=rao_blackwellised) \
            if isinstance(model, TaskModel) else 0     # not a model: Engine says so below
        if need > cap:
            raise MemoryCapExceeded("particles", need, cap, f"{n:,} particles")
        self.memory_cap_bytes = cap
        if seed is not None and rng is not None:
            raise ValueError("seed and rng: give at most one of them")
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {rng!r}")
        if seed is not None:
            rng = np.random.default_rng(_check_int("seed", seed, 0))
        elif rng is None:
            rng = np.random.default_rng()
        if not isinstance(resampling, str) or resampling not in RESAMPLERS:
            valid = ", ".join(sorted(RESAMPLERS))
            raise ValueError(f"resampling must be one of {valid}; got {resampling!r}")
        if (isinstance(ess_threshold, bool) or not isinstance(ess_threshold, numbers.Real)
                or not 0.0 <= float(ess_threshold) <= 1.0):
            raise ValueError(f"ess_threshold must be a number in [0, 1], got {ess_threshold!r}")
        if not isinstance(rao_blackwellised, bool):
            raise ValueError(f"rao_blackwellised must be a bool, got {rao_blackwellised!r}")
        if balance_static is None:
            balance_static = not rao_blackwellised
        elif not isinstance(balance_static, bool):
            raise ValueError(f"balance_static must be a bool, got {balance_static!r}")
        elif balance_static and rao_blackwellised:
            raise ValueError("balance_static applies to the plain filter only "
                             "(rao_blackwellised=True keeps every static hypothesis exactly)")
        super().__init__(model, start)
        self.n_particles = n
        self.rng = rng
        self.resampling = resampling
        self._resample = RESAMPLERS[resampling]
        self.ess_threshold = float(ess_threshold)
        self.rao_blackwellised = rao_blackwellised
        self.balance_static = balance_static
        #: resamplings so far (diagnostics)
        self.n_resampled = 0
        self._n_types = len(model.type_names)
        n_s = model.static_values.shape[0]
        self._all_s = np.arange(n_s)
        prior = np.asarray(model.log_prior(), dtype=np.float64)
        self._key = np.zeros(n, dtype=np.int32)
        if rao_blackwellised:
            self._static = None
            self._log_v = np.broadcast_to(prior - math.log(n), (n, n_s)).copy()  # (N, S)
            self._log_w = None
        else:
            alloc = np.isfinite(prior).astype(np.float64) if balance_static else np.exp(prior)
            static = systematic(rng, alloc, n)
            count = np.bincount(static, minlength=n_s)
            self._static = static.astype(np.int32)
            self._log_w = prior[static] - np.log(count[static])       # (N,), sums to 1
            self._log_v = None
        self._history = _Genealogy(n, model.absorbing_type)
        self._latest: np.ndarray | None = None

    @staticmethod
    def bytes_estimate(n_particles: int, n_static: int, n_types: int, *,
                       rao_blackwellised: bool = False) -> int:
        """Peak bytes of one update with ``n_particles`` particles (class Notes): the state
        (16 bytes a particle, or ``8 S + 4``) and an update's temporaries (about 100 bytes a
        particle, or ``24 S T + 40``); the type histories come on top (:attr:`history_nbytes`).
        """
        if rao_blackwellised:
            per = (8 * n_static + 4) + (24 * n_static * n_types + 40)
        else:
            per = 16 + 100
        return int(n_particles) * per

    @property
    def history_nbytes(self) -> int:
        """Bytes currently held by the particles' type histories."""
        return self._history.nbytes

    # ---- one signal ------------------------------------------------------------------------
    def _propose(self, step: Any) -> tuple[Any, float]:
        if self.rao_blackwellised:
            return self._propose_rb(step)
        return self._propose_plain(step)

    def _split(self) -> tuple[np.ndarray, np.ndarray]:
        """Indices of particles with merge key 0 and of the absorbed ones."""
        if self.model.absorbing_type is None or self.n_signals == 0:
            return np.arange(self.n_particles), np.empty(0, dtype=np.intp)
        is_open = self._key == 0
        return np.flatnonzero(is_open), np.flatnonzero(~is_open)

    def _propose_plain(self, step: Any) -> tuple[Any, float]:
        model, a, m = self.model, self.model.absorbing_type, self.n_signals
        n, log_w, static, key = self.n_particles, self._log_w, self._static, self._key
        open_i, abs_i = self._split()
        log_pred = np.empty(n)                                  # log p(O_i | s_j, T^{i-1}_j)
        if abs_i.size:
            # final is absorbing: one possible type, factor log p(O_i | s, key) (protocol.py)
            log_pred[abs_i] = model.log_absorbed(step, static[abs_i], key[abs_i])
        if open_i.size:
            f_open = model.log_open(step, static[open_i])      # (n_open, T)
            lp_open, e, top = _log_rows(f_open)
            log_pred[open_i] = lp_open
        # log p(O_i | O^{i-1}) ~ logsumexp_j (log w_j + log_pred_j), weights normalised
        joint = log_w + log_pred
        lse = float(logsumexp(joint))
        if not np.isfinite(lse):
            raise InconsistentEvidence(m + 1, "every particle gives it probability zero")
        types = np.empty(n, dtype=np.int8)
        latest = np.zeros(self._n_types)
        new_key = key
        if abs_i.size:
            types[abs_i] = a
            latest[a] = exp_below(joint[abs_i], lse).sum()
        if open_i.size:
            # T_i ~ p(T_i = t | s, T^{i-1}, O_i) ∝ F_i[j, t]: the fully adapted proposal
            t = _draw_rows(self.rng, e)
            types[open_i] = t
            # Rao-Blackwellised latest-type estimate: sum_j w_j F_i[j, t] / p(O_i | O^{i-1});
            # rows with no possible type have e = 0: weight them 0, not exp(large) * 0
            live_w = np.where(np.isfinite(lp_open), log_w[open_i] + top, -np.inf)
            latest += np.einsum("tj,j->t", e, exp_below(live_w, lse))
            if a is not None:
                new_key = key.copy()
                new_key[open_i[t == a]] = m + 1
        latest /= latest.sum()
        new_log_w = joint - lse
        if self.balance_static:
            idx, static, new_key, new_log_w = self._resample_within_static(
                new_log_w, static, new_key)
        else:
            idx = self._maybe_resample(new_log_w)
            if idx is not None:
                static, new_key = static[idx], new_key[idx]
                new_log_w = np.full(n, -math.log(n))
        return (new_log_w, static, new_key, None, types, idx, latest), lse

    def _resample_within_static(
        self, log_w: np.ndarray, static: np.ndarray, key: np.ndarray
    ) -> tuple[np.ndarray | None, np.ndarray, np.ndarray, np.ndarray]:
        """Resample from ``u_j = w_j / W(s_j) / S_live``: equal mass for every live static.

        ``W(s)`` is the total weight of static ``s`` (its posterior estimate), computed in log
        space per static so that a static far below the others is still resampled within
        itself. Offspring in ``s`` get weight ``W(s) / count(s)``: resampling leaves every
        static's posterior estimate exactly as it was.
        """
        n_s = self._all_s.size
        log_big_w = _group_logsumexp(log_w, static, n_s)                 # (S,) log W(s)
        live = np.isfinite(log_big_w)
        rel = np.where(live, log_big_w, 0.0)[static]
        idx = self._maybe_resample(log_w - rel)      # u_j ∝ w_j / W(s_j): 1 per live static
        if idx is None:
            return None, static, key, log_w
        static, key = static[idx], key[idx]
        count = np.bincount(static, minlength=n_s)
        log_share = log_big_w - np.log(np.maximum(count, 1))             # (S,)
        return idx, static, key, log_share[static]

    def _propose_rb(self, step: Any) -> tuple[Any, float]:
        model, a, m = self.model, self.model.absorbing_type, self.n_signals
        n, log_v, key, s_all = self.n_particles, self._log_v, self._key, self._all_s
        open_i, abs_i = self._split()
        log_z = np.empty(n)          # log sum_s v_j[s] p(O_i | s, T^{i-1}_j): new particle mass
        new_log_v = np.empty_like(log_v)
        if abs_i.size:
            f_abs = model.log_absorbed(step, s_all[None, :], key[abs_i][:, None])   # (n_abs, S)
            va = log_v[abs_i] + f_abs
            new_log_v[abs_i] = va
            log_z[abs_i] = logsumexp(va, axis=1)
        if open_i.size:
            f_open = model.log_open(step, s_all)                                    # (S, T)
            joint = log_v[open_i][:, :, None] + f_open[None, :, :]                 # (n_o, S, T)
            log_g = logsumexp(joint, axis=1)           # (n_o, T): log sum_s v_j[s] F_i[s, t]
            lz_open, e, top = _log_rows(log_g)
            log_z[open_i] = lz_open
        lse = float(logsumexp(log_z))
        if not np.isfinite(lse):
            raise InconsistentEvidence(m + 1, "every particle gives it probability zero")
        types = np.empty(n, dtype=np.int8)
        latest = np.zeros(self._n_types)
        new_key = key
        if abs_i.size:
            types[abs_i] = a
            latest[a] = exp_below(log_z[abs_i], lse).sum()
        if open_i.size:
            t = _draw_rows(self.rng, e)                # T_i ~ g_j[t] / Z_j
            types[open_i] = t
            latest += np.einsum("tj,j->t", e,
                                exp_below(np.where(np.isfinite(lz_open), top, -np.inf), lse))
            # v_j[s] <- v_j[s] F_i[s, t_j] Z_j / g_j[t_j]  (importance weight of the draw)
            r = np.arange(open_i.size)
            g_t = log_g[r, t]
            live = np.isfinite(g_t)
            corr = np.where(live, lz_open - np.where(live, g_t, 0.0), -np.inf)
            new_log_v[open_i] = joint[r, :, t] + corr[:, None]
            if a is not None:
                new_key = key.copy()
                new_key[open_i[t == a]] = m + 1
        latest /= latest.sum()
        new_log_v -= lse
        log_z -= lse
        idx = self._maybe_resample(log_z)
        if idx is not None:
            # each offspring keeps its parent's exact conditional over s, with weight 1 / N
            new_log_v = new_log_v[idx] - log_z[idx][:, None] - math.log(n)
            new_key = new_key[idx]
        return (None, None, new_key, new_log_v, types, idx, latest), lse

    def _maybe_resample(self, log_u: np.ndarray) -> np.ndarray | None:
        """Offspring indices drawn from ``exp(log_u)`` when ``ESS / N < ess_threshold``.

        ``None`` when the threshold is not crossed. Weights more than 700 nats below the
        largest are exactly 0 for the draw (probability below 1e-304).
        """
        ess, u = _ess_and_weights(log_u)
        if ess >= self.ess_threshold * self.n_particles:
            return None
        return self._resample(self.rng, u, self.n_particles)

    def _commit(self, proposal: Any) -> None:
        log_w, static, key, log_v, types, idx, latest = proposal
        self._log_w, self._static, self._key, self._log_v = log_w, static, key, log_v
        self._latest = latest
        self._history.append(types, idx)
        self.n_resampled += idx is not None

    def _retained_keys(self) -> np.ndarray | None:
        # a particle's key only ever goes from 0 to a new signal's index, and resampling
        # copies existing keys: no key that no particle holds is asked for again
        if self.model.absorbing_type is None:
            return None
        return np.unique(self._key[self._key > 0])

    def _propose_watch(self, step: Any) -> tuple[Any, float]:
        # reweighting only: no type is drawn; resampling waits for the next signal
        m = self.n_signals
        if self.rao_blackwellised:
            f = self.model.log_watch(step, self._all_s[None, :], self._key[:, None])
            new = self._log_v + f
        else:
            f = self.model.log_watch(step, self._static, self._key)
            new = self._log_w + f
        lse = float(logsumexp(new))
        if not np.isfinite(lse):
            raise InconsistentEvidence(m, "the watched trajectory rules out every particle")
        new = new - lse
        # the latest type's marginal moves with the weights; a factor equal for every
        # particle changes nothing, so the Rao-Blackwellised estimate of the signal stays
        latest = None
        f = np.asarray(f)
        if m and not np.all(f == f.flat[0]):
            latest = self._latest_given(new)
        return (new, latest), lse

    def _latest_given(self, log_w: np.ndarray) -> np.ndarray:
        """``(T,)`` weighted share of each type among the particles' latest types ``T_m``."""
        lw = logsumexp(log_w, axis=1) if self.rao_blackwellised else log_w
        hist = self._history
        nodes = np.arange(self.n_particles) if hist.pending is None else hist.pending
        types = hist._gens[-1].lookup(nodes)      # m >= 1: the last generation is stored
        w = exp_below(lw, lw.max())
        latest = np.bincount(types, weights=w, minlength=self._n_types)
        return latest / latest.sum()

    def _commit_watch(self, proposal: Any) -> None:
        new, latest = proposal
        if self.rao_blackwellised:
            self._log_v = new
        else:
            self._log_w = new
        if latest is not None:
            self._latest = latest

    def posterior(self) -> ParticlePosterior:
        return ParticlePosterior(self)


class ParticlePosterior(Posterior):
    """The weighted-particle posterior of a :class:`ParticleEngine` (a read-only snapshot).

    Static marginals and ``absorbing_probs`` are weighted particle averages (in the
    Rao-Blackwellised variant, of each particle's exact conditional over ``s``); the latest type
    marginal is the Rao-Blackwellised estimate ``sum_j w_j p(T_m = t | particle j, O_m)``
    computed when the signal was incorporated, before its types were drawn.
    """

    def __init__(self, engine: ParticleEngine) -> None:
        super().__init__(engine.model, engine.n_signals, engine.log_evidence)
        # the engine replaces these arrays on update, never writes into them
        self._log_w, self._static, self._key = engine._log_w, engine._static, engine._key
        self._log_v = engine._log_v
        self._latest = engine._latest
        self._lineage = engine._history.snapshot()
        self._n_static = engine.model.static_values.shape[0]

    def _particle_log_w(self) -> np.ndarray:
        return self._log_w if self._log_v is None else logsumexp(self._log_v, axis=1)

    def static_log_probs(self) -> np.ndarray:
        if self._log_v is not None:
            return logsumexp(self._log_v, axis=0)
        return _group_logsumexp(self._log_w, self._static, self._n_static)

    def latest_type_probs(self) -> np.ndarray:
        if self._latest is None:
            raise ValueError("no signal has been accepted yet: there is no latest type")
        return self._latest.copy()

    def absorbing_probs(self, static: int | None = None) -> np.ndarray:
        # P(T_k = a) = P(1 <= key <= k): cumulative weight over merge keys
        m = self.n_signals
        if self.model.absorbing_type is None:
            return np.zeros(m)
        if static is None:
            log_w = self._particle_log_w()
        elif self._log_v is not None:
            log_w = self._log_v[:, static]
        else:
            log_w = np.where(self._static == static, self._log_w, -np.inf)
        top = log_w.max()
        if not np.isfinite(top):
            raise ValueError(f"static hypothesis {static} has no particle with positive weight")
        w = exp_below(log_w, top)
        p_key = np.bincount(self._key, weights=w, minlength=m + 1) / w.sum()
        return np.cumsum(p_key[1:])

    def sample(self, rng: np.random.Generator, size: int) -> Samples:
        size = _check_int("size", size, 0)
        log_w = self._particle_log_w()
        j = multinomial(rng, exp_below(log_w, log_w.max()), size)
        if self._log_v is None:
            static = self._static[j].astype(np.int64)
        else:
            _, e, _ = _log_rows(self._log_v[j])                   # (S, size): s | particle j
            static = _draw_rows(rng, e).astype(np.int64)
        return Samples(static=static, types=self._lineage.histories(j))
