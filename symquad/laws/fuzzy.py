"""Fuzzy logic system of thesis 5.2.1 / 5.4.1: trapezoidal memberships and the 3×3 basis."""
from __future__ import annotations

from ..ops import CASADI

SETS = ("N", "Z", "P")
RATE_DOMAIN = 34.9
"""|rate| (rad/s) the fuzzy inputs can take: the MPU-6050's ±2000 °/s (thesis 4.2); the
firmware rejects larger rates."""


def partition_of_unity(fuzzy, domain: float = RATE_DOMAIN) -> bool:
    """True when N, Z, P sum to 1 on [−domain, domain]: N falls where Z rises, Z falls
    where P rises, and the outer edges of N and P lie beyond the domain."""
    n, z, p = fuzzy["N"], fuzzy["Z"], fuzzy["P"]
    return (n[2] == z[0] and n[3] == z[1] and z[2] == p[0] and z[3] == p[1]
            and n[1] <= -domain and p[2] >= domain)


def trapezoid(x, abcd, ops=CASADI):
    """µ(x; a, b, c, d) of (5.18): 0 outside [a, d], rising on [a, b], 1 on [b, c],
    falling on [c, d].  Written as max(0, min((x−a)/(b−a), 1, (d−x)/(d−c))), the same
    piecewise function without branches; b = c gives a triangle."""
    a, b, c, d = abcd
    rise = (x - a) * (1.0 / (b - a))
    fall = (d - x) * (1.0 / (d - c))
    return ops.fmax(0, ops.fmin(ops.fmin(rise, 1), fall))


def memberships(x, fuzzy, ops=CASADI, shortcut=True):
    """(µN(x), µZ(x), µP(x)) with the breakpoints of the gains file.

    For a partition of unity (:func:`partition_of_unity`) the same values on the rate
    domain are µN = clamp((Z.b − x)/(Z.b − Z.a)), µP = clamp((x − Z.c)/(Z.d − Z.c)) and
    µZ = 1 − µN − µP: the outer edges of N and P never act there."""
    if shortcut and partition_of_unity(fuzzy):
        z = fuzzy["Z"]
        mn = ops.fmin(ops.fmax((z[1] - x) * (1.0 / (z[1] - z[0])), 0), 1)
        mp = ops.fmin(ops.fmax((x - z[2]) * (1.0 / (z[3] - z[2])), 0), 1)
        return [mn, 1 - mn - mp, mp]
    return [trapezoid(x, fuzzy[s], ops) for s in SETS]


def basis(x1, x2, fuzzy, ops=CASADI, shortcut=True):
    """The nine fuzzy basis functions S_k(x1, x2) of (5.17), (5.23)–(5.25) / (5.109)–(5.111):
    rule k = 3 i + j pairs set i of x1 with set j of x2 (N, Z, P), product inference, divided
    by the sum D of all nine products.  ``shortcut=False`` keeps the printed form.  For a
    partition of unity D = (ΣµN,Z,P(x1))
    (ΣµN,Z,P(x2)) = 1 on the rate domain, and the division is left out."""
    m1 = memberships(x1, fuzzy, ops, shortcut)
    m2 = memberships(x2, fuzzy, ops, shortcut)
    w = [m1[i] * m2[j] for i in range(3) for j in range(3)]
    if shortcut and partition_of_unity(fuzzy):
        return ops.vector(w)
    D = w[0] + w[1] + w[2] + w[3] + w[4] + w[5] + w[6] + w[7] + w[8]
    inv = 1.0 / ops.fmax(D, 1e-6)  # guarded against 0 outside the sets' support
    return ops.vector([wk * inv for wk in w])


def estimate(eta_hat, S, ops=CASADI):
    """f̂ = η̂ᵀ S (5.19)."""
    return sum(eta_hat[k] * S[k] for k in range(9))


def estimator(state, offset: int, x1, x2, fuzzy, ops=CASADI, naive=False, rules=None):
    """(f̂, S) of one rule base: the nine rule centres η̂ = state[offset:offset + 9] (5.26),
    the basis S(x1, x2) (5.17) and f̂ = η̂ᵀS (5.19).

    ``rules`` is the recorder of the structure-aware generator
    (:mod:`symquad.codegen.fuzzy_rules`): it takes the rule base over (the estimate becomes
    a symbol the generator computes from the active rules only, S placeholders), so the law
    is still written once."""
    if rules is not None:
        return rules.estimate(offset, x1, x2, fuzzy)
    S = basis(x1, x2, fuzzy, ops, shortcut=not naive)
    return estimate([state[offset + j] for j in range(9)], S, ops), S


def adapt(rate, decay, gain, S, rules=None, bound=None):
    """The centres' law η̂̇ₖ = decay η̂ₖ + gain Sₖ (σ-modification, (5.60) / (5.131)) for the
    nine rules of the rule base ``S`` belongs to, appended to ``rate`` (a StateRate); with
    ``rules`` the recorder also learns decay and gain (the generator's sparse update).
    ``bound``: parameter projection |η̂ₖ| <= bound after each discrete step (the generator
    clamps the nine centres the same way)."""
    for j in range(9):
        rate.add(decay, gain, S[j], bound)
    if rules is not None:
        rules.adapt(S, decay, gain, bound)


def clamp(x, lo, hi, ops=CASADI):
    """x limited to [lo, hi] by min/max (generated as the firmware's NaN-propagating clamps)."""
    return ops.fmin(ops.fmax(x, lo), hi)


def project_estimates(state, groups, ops=CASADI):
    """Parameter projection of an adaptive state after its update step: element i of
    ``state`` limited to the box ``groups`` gives for it, a list of (offset, n, lo, hi)
    (symquad's bounded adaptation; docs/guides/simulation.md "Bounded adaptation")."""
    size = state.shape[0] if hasattr(state, "shape") else len(state)
    out = [state[i] for i in range(size)]
    for off, n, lo, hi in groups:
        for i in range(off, off + n):
            out[i] = clamp(state[i], lo, hi, ops)
    return ops.vector(out)
