"""Rotor allocation: (3.8) solved for Ωᵢ² in closed form, saturated, square-rooted; and the
I/O mappings of the firmware (rotor speed → ESC pulse, RC PPM → references, section 4.3)."""
from __future__ import annotations

from typing import Mapping

from ..ops import CASADI


def rotor_speeds_squared(U1, tau, P: Mapping, ops=CASADI, naive=False):
    """Ωᵢ² from (U1, τφ, τθ, τψ), the inverse of the mixing (3.8):
    Ω1,3² = U1/4b ± τθ/2bl + τψ/4k,  Ω2,4² = U1/4b ± τφ/2bl − τψ/4k, summed as
    (U1/4b + τψ/4k) ± τθ/2bl and (U1/4b − τψ/4k) ± τφ/2bl (6 additions instead of 8);
    ``naive`` sums left to right as printed."""
    b, l, k = P["b"], P["l"], P["k"]
    t = U1 * (0.25 / b)
    r = tau[0] * (0.5 / (b * l))
    p = tau[1] * (0.5 / (b * l))
    y = tau[2] * (0.25 / k)
    if naive:
        return ops.vector([t + p + y, t + r - y, t - p + y, t - r - y])
    ty, tny = t + y, t - y
    return ops.vector([ty + p, tny + r, ty - p, tny - r])


def allocate(U1, tau, P: Mapping, ops=CASADI, naive=False):
    """(Ω_cmd[4], number of saturated rotors): Ωᵢ² clipped to [0, Ω_max²], Ωᵢ = √Ωᵢ²."""
    sq = rotor_speeds_squared(U1, tau, P, ops, naive)
    wmax2 = P["omega_max"] ** 2
    out, nsat = [], 0
    for i in range(4):
        c = ops.fmin(ops.fmax(sq[i], 0), wmax2)
        out.append(ops.sqrt(c))
        nsat = nsat + (sq[i] < 0) + (sq[i] > wmax2)
    return ops.vector(out), nsat


def collective_thrust(q, P: Mapping, ops=CASADI):
    """U1 = m g / (cos φ cos θ) (issue: the thesis flies altitude by hand), with
    cos φ cos θ = R33 = 1 − 2(q1² + q2²) of (2.20), floored at 0.5 (60° tilt)."""
    r33 = 1 - 2 * (q[1] * q[1] + q[2] * q[2])
    return P["mass"] * P["g"] / ops.fmax(r33, 0.5)


def esc_pulse_us(omega, P: Mapping, pulse_min, pulse_max, ops=CASADI):
    """ESC pulse width (µs) for a rotor speed: linear from pulse_min at 0 to pulse_max at
    Ω_max (assumption: the ESC's throttle maps linearly to speed), clamped to the range: one
    multiplication and one addition (the span's factor folded into the slope)."""
    span = pulse_max - pulse_min
    return pulse_min + ops.fmin(ops.fmax(omega * (span / P["omega_max"]), 0), span)


def rc_stick(ppm, ppm_min, ppm_max, ops=CASADI):
    """A centred RC stick (section 4.3: 1001 … 2003, centre = 0) to [−1, 1], clamped."""
    mid = 0.5 * (ppm_min + ppm_max)
    half = 0.5 * (ppm_max - ppm_min)
    return ops.fmin(ops.fmax((ppm - mid) * (1.0 / half), -1), 1)


def rc_throttle(ppm, ppm_min, ppm_max, ops=CASADI, full=1.0):
    """The throttle stick (does not return to centre) to [0, full] (default [0, 1]), clamped:
    full = the thrust at full stick gives U1 in one multiplication."""
    return ops.fmin(ops.fmax((ppm - ppm_min) * (full / (ppm_max - ppm_min)), 0), full)
