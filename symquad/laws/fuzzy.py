"""Fuzzy logic system of thesis 5.2.1 / 5.4.1: trapezoidal memberships and the 3×3 basis."""
from __future__ import annotations

from ..ops import CASADI

SETS = ("N", "Z", "P")


def trapezoid(x, abcd, ops=CASADI):
    """µ(x; a, b, c, d) of (5.18): 0 outside [a, d], rising on [a, b], 1 on [b, c],
    falling on [c, d].  Written as max(0, min((x−a)/(b−a), 1, (d−x)/(d−c))), the same
    piecewise function without branches; b = c gives a triangle."""
    a, b, c, d = abcd
    rise = (x - a) * (1.0 / (b - a))
    fall = (d - x) * (1.0 / (d - c))
    return ops.fmax(0, ops.fmin(ops.fmin(rise, 1), fall))


def memberships(x, fuzzy, ops=CASADI):
    """(µN(x), µZ(x), µP(x)) with the breakpoints of the gains file."""
    return [trapezoid(x, fuzzy[s], ops) for s in SETS]


def basis(x1, x2, fuzzy, ops=CASADI):
    """The nine fuzzy basis functions S_k(x1, x2) of (5.17), (5.23)–(5.25) / (5.109)–(5.111):
    rule k = 3 i + j pairs set i of x1 with set j of x2 (N, Z, P), product inference, divided
    by the sum D of all nine products."""
    m1 = memberships(x1, fuzzy, ops)
    m2 = memberships(x2, fuzzy, ops)
    w = [m1[i] * m2[j] for i in range(3) for j in range(3)]
    D = w[0] + w[1] + w[2] + w[3] + w[4] + w[5] + w[6] + w[7] + w[8]
    inv = 1.0 / ops.fmax(D, 1e-6)  # D = 1 for a partition of unity; guarded against 0
    return ops.vector([wk * inv for wk in w])


def estimate(eta_hat, S, ops=CASADI):
    """f̂ = η̂ᵀ S (5.19)."""
    return sum(eta_hat[k] * S[k] for k in range(9))
