"""An independent, literal, scalar implementation of model.md, for tests only.

Plain Python and ``math``: every hypothesis (Mov, WRT, T_1..T_n) is scored from scratch from
the paper's formulas as model.md writes them (the set F of past final signals taken from the
history itself, the paper's own Θ condition rather than ``rel``). Slow on purpose and shares
no code with the package, so agreement means both read the spec the same way.
"""

from __future__ import annotations

import itertools
import math

FINAL, ATT, DIST = "final", "attention", "distance"
TYPES = (FINAL, ATT, DIST)


def _ramp(d, p_min, p_max, span):
    return max((p_min - p_max) / span * d + p_max, p_min)


def _normal(x, mu, s):
    return math.exp(-0.5 * ((x - mu) / s) ** 2) / (s * math.sqrt(2 * math.pi))


def _trunc_pos(x, mu, s):  # N(mu, s) renormalised on [0, inf)
    return _normal(x, mu, s) / (0.5 * math.erfc(-mu / (s * math.sqrt(2))))


def _feat(snap):
    rx, ry, h = snap["robot"]
    balls = snap["balls"]
    b = len(balls)
    D = [0.0] + [math.hypot(bx - rx, by - ry) for bx, by in balls]
    th = [0.0]
    for bx, by in balls:
        a = math.atan2(by - ry, bx - rx) - h
        while a <= -math.pi:
            a += 2 * math.pi
        while a > math.pi:
            a -= 2 * math.pi
        th.append(a)
    pts = [(rx, ry)] + [tuple(p) for p in balls]

    def dist(a, c):
        return math.hypot(pts[a][0] - pts[c][0], pts[a][1] - pts[c][1])

    return {"D": D, "th": th, "dist": dist, "H": snap["held"], "B": b}


def log_joint(mov, wrt, types, obs, p):
    """log p(Mov, WRT, T^n, O^n) for accepted observations ``obs[0..n]`` (obs[0] = start)."""
    b = obs[0]["B"]
    lp = math.log(1.0 / (b * b))
    sig_a = p.attention_sigma_rad
    theta_mass = math.erf(math.pi / (sig_a * math.sqrt(2)))
    for i in range(1, len(obs)):
        pr, cu, t = obs[i - 1], obs[i], types[i - 1]
        t_prev = types[i - 2] if i >= 2 else None
        # motion model
        if t_prev == FINAL:
            pt = 1.0 if t == FINAL else 0.0
        else:
            if pr["H"] == mov:
                d = pr["D"][wrt]
            else:
                d = pr["D"][mov] + pr["dist"](mov, wrt)
            pf = _ramp(d, p.final_p_min, p.final_p_max, p.final_span_mm)
            pt = pf if t == FINAL else (1 - pf) / 2
        # H
        if t == FINAL or pr["H"] == mov:
            ph = 1.0 if cu["H"] == mov else 0.0
        elif mov == 0:
            ph = 1.0 if cu["H"] == 0 else 0.0
        else:
            pm = _ramp(pr["D"][mov], p.hold_p_min, p.hold_p_max, p.hold_span_mm)
            ph = pm if cu["H"] == mov else (1 - pm) if cu["H"] == 0 else 0.0
        prob = pt * ph
        for j in range(1, b + 1):
            cond = (mov == j and cu["H"] != j) or (cu["H"] == mov and wrt == j)
            if t == ATT and cond:
                prob *= _normal(cu["th"][j], 0.0, sig_a) / theta_mass
            else:
                prob *= 1 / (2 * math.pi)
            x = cu["D"][j]
            if t == FINAL:
                past = [obs[k]["D"][j] for k in range(1, i) if types[k - 1] == FINAL]
                if not past:
                    prob *= _trunc_pos(x, pr["D"][j], p.default_sigma_mm)
                else:
                    mu = sum(past) / len(past)
                    ss = sum((v - mu) ** 2 for v in past)
                    s = math.sqrt((p.final_sigma0_mm**2 + ss) / (len(past) + 1))
                    prob *= _trunc_pos(x, mu, s)
            elif t == DIST and cond:
                prob *= _trunc_pos(x, max(pr["D"][j] - p.distance_step_mm, 0.0),
                                   p.distance_sigma_mm)
            else:
                prob *= _trunc_pos(x, pr["D"][j], p.default_sigma_mm)
        if prob == 0.0:
            return -math.inf
        lp += math.log(prob)
    return lp


def reference_run(start, signals, p):
    """Posterior summaries after each signal; rejected signals give None.

    ``start`` and ``signals`` are dicts ``{"robot": (x, y, h), "balls": [(x, y), ...],
    "held": k}``. Each summary: ``{"static": {(mov, wrt): p}, "latest": {type: p},
    "final": [P(T_k = final) for k = 1..n]}``.
    """
    obs = [_feat(start)]
    b = obs[0]["B"]
    pairs = [(m, w) for m in range(b + 1) for w in range(1, b + 1) if m != w]
    out = []
    for snap in signals:
        trial = obs + [_feat(snap)]
        n = len(trial) - 1
        joint = {}
        for mw in pairs:
            for ts in itertools.product(TYPES, repeat=n):
                joint[(mw, ts)] = log_joint(mw[0], mw[1], ts, trial, p)
        top = max(joint.values())
        if top == -math.inf:
            out.append(None)
            continue
        obs = trial
        w = {k: math.exp(v - top) for k, v in joint.items()}
        z = sum(w.values())
        static = {mw: 0.0 for mw in pairs}
        latest = {t: 0.0 for t in TYPES}
        final = [0.0] * n
        for (mw, ts), v in w.items():
            static[mw] += v / z
            latest[ts[-1]] += v / z
            for k in range(n):
                if ts[k] == FINAL:
                    final[k] += v / z
        out.append({"static": static, "latest": latest, "final": final})
    return out
