"""Polach's creep force for one wheel as a scalar function with its rates: the hot path that the law's reference
step (`polach_step.py`) and its compiled loop (`polach_loop.py`) share, below `polach.py` (the law and its
constants), which hands these names on.  The formulas are in `polach`'s docstring.
"""

from __future__ import annotations

import math

#: below this speed the creep is referred to it: s = w / max(|v|, MIN_SPEED) (docs/contact_models.md,
#: "Low speed").  At rest the law is then a linear damper F ~ kalker_slope w / MIN_SPEED for small w.
MIN_SPEED = 0.1  # [m/s]


def creep_force_rates(w: float, v: float, p0: float, pinf: float, decay: float, ka: float, ks: float,
                      kappa: float, min_speed: float = MIN_SPEED) -> tuple[float, float, float]:
    """(F [N], dF/dw at fixed v [N·s/m], dF/dv at fixed w [N·s/m]) for one wheel, the step's hot path.

    P = Q mu(w) = pinf + (p0 - pinf) exp(-B |w|) with p0 = mu0 Q, pinf = A mu0 Q [N] (the grip); s = w / V,
    V = max(|v|, min_speed).  F = (2 P / pi) g(eps), eps = kappa s / P: dF/ds = (2 kappa / pi) g'(eps) and
    dF/dP = (2 / pi)(g - eps g')."""
    speed = abs(v)
    ref = speed if speed > min_speed else min_speed
    s = w / ref
    decayed = (p0 - pinf) * math.exp(-decay * abs(w))
    P = pinf + decayed
    eps = kappa * s / P
    x_a, x_s = ka * eps, ks * eps
    den_a = 1.0 + x_a * x_a
    g = x_a / den_a + math.atan(x_s)
    dg = ka * (1.0 - x_a * x_a) / (den_a * den_a) + ks / (1.0 + x_s * x_s)
    F = 2.0 / math.pi * P * g
    dF_ds = 2.0 / math.pi * kappa * dg
    dF_dP = 2.0 / math.pi * (g - eps * dg)
    dP_dw = -decay * decayed * (1.0 if w > 0.0 else -1.0 if w < 0.0 else 0.0)
    dF_dw = dF_ds / ref + dF_dP * dP_dw
    dF_dv = -dF_ds * s / speed * (1.0 if v > 0.0 else -1.0) if speed > min_speed else 0.0
    return F, dF_dw, dF_dv


def falling(w: float, dF_dw: float) -> bool:
    """Beyond the peak of the creep-force curve at this speed (macro-slip): |F| falls as |w| grows.  F is odd in
    w, so d|F|/d|w| = dF/dw on either side: traction and braking alike."""
    return w != 0.0 and dF_dw < 0.0
