"""The laws' equivalence and closed-loop tests again with a different gain on every axis and
an asymmetric fuzzy Z set (issue 15: with the shipped gains, equal on the three axes, and the
symmetric Z, an axis-index or set-side mix-up generates identical code and passes)."""
import numpy as np
import pytest

import test_laws as tl
from symquad import attitude as att
from symquad import compiled, laws
from symquad.laws import fuzzy
from symquad.ops import NUMPY

# a partition of unity whose Z peaks off centre (at 0.5, falling to 0 at -2 and at 1)
ASYM_FUZZY = {"N": [-1000.0, -999.0, -2.0, 0.5], "Z": [-2.0, 0.5, 0.5, 1.0], "P": [0.5, 1.0, 999.0, 1000.0]}


@pytest.fixture(scope="module")
def GA():
    g = laws.load_gains()
    g = g.replace("bs_euler", k=[2.0, 90.0, 3.0, 110.0, 1.5, 70.0])
    g = g.replace("bs_quat", k=[3.0, 4.5, 6.0, 80.0, 100.0, 130.0])
    g = g.replace("afibs_euler", ka=[8.0, 11.0, 14.0], k=[2.5, 95.0, 1.8, 120.0, 3.2, 80.0],
                  gamma=[40.0, 55.0, 70.0], sigma=[0.01, 0.02, 0.03], **{"lambda": [9.0, 12.0, 15.0]},
                  rho=[0.01, 0.015, 0.02])
    g = g.replace("afbs_quat", k=[3.5, 4.0, 5.5, 90.0, 105.0, 120.0], gamma=[45.0, 50.0, 65.0],
                  sigma=[0.012, 0.01, 0.02], **{"lambda": [8.0, 10.0, 13.0]}, rho=[0.02, 0.01, 0.03])
    g = g.replace("fuzzy", **ASYM_FUZZY)
    assert fuzzy.partition_of_unity(g.fuzzy)
    return g


def test_bs_euler_linear_error_dynamics_per_axis_gains(P, GA):
    tl.test_bs_euler_closed_loop_equals_linear_error_dynamics(P, GA)


def test_afibs_linear_error_dynamics_per_axis_gains(P, GA):
    tl.test_afibs_frozen_exact_closed_loop_is_linear(P, GA)


def test_afbs_quat_reduces_to_bs_quat_per_axis_gains(P, GA, rng):
    tl.test_afbs_quat_frozen_exact_reduces_to_bs_quat(P, GA, rng)


@pytest.mark.parametrize("law", laws.LAWS)
def test_optimised_forms_with_per_axis_gains_and_asymmetric_sets(law, P, GA, rng):
    tl.test_optimised_forms_equal_the_printed_forms(law, P, GA, rng)


def test_asymmetric_memberships_and_basis_by_hand():
    fz = ASYM_FUZZY
    # x = 0: muN = (0.5 - 0) / 2.5 = 0.2, muZ = 0.8, muP = 0; x = 0.75: muZ = muP = 0.5
    for shortcut in (True, False):
        assert np.allclose([float(v) for v in fuzzy.memberships(0.0, fz, NUMPY, shortcut)], [0.2, 0.8, 0.0])
        assert np.allclose([float(v) for v in fuzzy.memberships(0.75, fz, NUMPY, shortcut)], [0.0, 0.5, 0.5])
        assert np.allclose([float(v) for v in fuzzy.memberships(-3.0, fz, NUMPY, shortcut)], [1.0, 0.0, 0.0])
        # rule k = 3 i + j pairs set i of x1 with set j of x2
        S = np.asarray(fuzzy.basis(0.0, 0.75, fz, NUMPY, shortcut), float).ravel()
        assert np.allclose(S, [0, 0.1, 0.1, 0, 0.4, 0.4, 0, 0, 0]), (shortcut, S)
        S = np.asarray(fuzzy.basis(0.75, 0.0, fz, NUMPY, shortcut), float).ravel()
        assert np.allclose(S, [0, 0, 0, 0.1, 0.4, 0, 0.1, 0.4, 0]), (shortcut, S)
    # not a partition: the printed form divides by the sum D of the nine products
    np_fz = {"N": [-3.0, -2.0, -1.0, 0.0], "Z": [-1.0, 0.0, 0.0, 2.0], "P": [0.0, 1.0, 2.0, 3.0]}
    assert not fuzzy.partition_of_unity(np_fz)
    m = [float(v) for v in fuzzy.memberships(0.5, np_fz, NUMPY)]
    assert np.allclose(m, [0.0, 0.75, 0.5])
    S = np.asarray(fuzzy.basis(0.5, 0.5, np_fz, NUMPY), float).ravel()
    w = np.outer(m, m).ravel()
    assert np.allclose(S, w / w.sum()) and S.sum() == pytest.approx(1.0)
    assert fuzzy.estimate(list(range(9)), S, NUMPY) == pytest.approx(float(np.dot(range(9), S)))


def test_compiled_step_equals_casadi_with_per_axis_gains(P, GA, rng):
    """The generated C (rendered with these gains) against the CasADi step: an axis or set
    mix-up in the generator or the templates shows here, not with equal gains."""
    for law in laws.LAWS:
        c = compiled.load(law, gains=GA)
        step = laws.build_step(law, P, GA)
        s0 = np.array(laws.initial_state(law, P, GA), np.float32)
        for _ in range(8):
            eta = rng.uniform(-0.5, 0.5, 3)
            meas = np.r_[att.euler_to_quaternion(*eta), rng.uniform(-1.5, 1.5, 3)].astype(np.float32)
            ref = np.array(laws.reference(law, rng.uniform(-0.3, 0.3, 3)), np.float32)
            u1 = np.float32(P.mass * P.g)
            c.reset()
            om, status = c.step(meas, ref, u1, 0.0025)
            r = step(s0, meas, ref, float(u1), np.zeros(4), 0.0025)
            assert status == int(float(r[3]) > 0), law
            assert np.allclose(om, np.array(r[0]).ravel(), rtol=1e-4, atol=1e-2), law
            if s0.size:
                assert np.allclose(c.state, np.array(r[1]).ravel(), rtol=1e-4, atol=1e-6), law


@pytest.mark.parametrize("law", ["afibs_euler", "afbs_quat"])
def test_each_rule_base_pairs_the_thesis_inputs(law, P):
    """S1(x2, x3), S2(x1, x3), S3(x1, x2) (5.23)–(5.25), (5.109)–(5.111): with the rates in
    three different sets (x1 in N, x2 in Z, x3 in P) exactly one rule fires per axis, rule
    k = 3 i + j of (set i of the first input, set j of the second): axis 1 (Z, P) = 5,
    axis 2 (N, P) = 2, axis 3 (N, Z) = 1.  Only that rule centre moves the torque."""
    G = laws.load_gains()
    ctl = laws.build_control(law, P, G)
    names = laws.MODULES[law].STATE
    s0 = np.array(laws.initial_state(law, P, G), float)
    meas = np.r_[1.0, 0.0, 0.0, 0.0, -3.0, 0.0, 3.0]        # level: Euler rates = body rates
    ref = laws.reference(law, (0.0, 0.0, 0.0))
    tau0 = np.array(ctl(s0, meas, ref, 0.0)[0]).ravel()
    for axis, rule in ((0, 5), (1, 2), (2, 1)):
        moved = []
        for j in range(9):
            s = s0.copy()
            s[names.index(f"eta{axis + 1}{j + 1}")] = 1.0
            d = np.array(ctl(s, meas, ref, 0.0)[0]).ravel() - tau0
            if np.abs(d).max() > 1e-12:
                moved.append(j)
                assert np.abs(np.delete(d, axis)).max() < 1e-12       # only its own axis
        assert moved == [rule], (law, axis, moved)


# -- issue 29: survivors of the recorded run in the adaptive laws and the laws' entry points --

def _by_name(law):
    """Indices of the rule centres (eta{axis}{k}) and inertia estimates (xi{axis}) of a law's
    state, from its STATE names: per axis 0..2, (centres, xi)."""
    names = laws.MODULES[law].STATE
    return [([j for j, nm in enumerate(names) if nm.startswith(f"eta{i + 1}")],
             names.index(f"xi{i + 1}")) for i in range(3)]


@pytest.mark.parametrize("law", ["afibs_euler", "afbs_quat"])
def test_at_zero_tracking_error_the_adaptive_state_only_leaks(law, P, GA, rng):
    """With the vehicle on its reference (attitude = reference, rates 0, integrals 0) every
    gradient term of the adaptation vanishes (it is proportional to the tracking error), and
    what is left is the sigma-modification: η̂̇ᵢ = −σᵢ η̂ᵢ ((5.60), (5.131)) and the inertia
    leakage ξ̂̇ᵢ = −ϱᵢ ξ̂ᵢ ((5.61), (5.132)), with the axis' own σᵢ, ϱᵢ (GA: a different one on
    each axis).  Rule centres of both signs: a leak of the wrong sign grows them."""
    ctl = laws.build_control(law, P, GA)
    g = laws.law_gains(law, GA)
    s = np.array(laws.initial_state(law, P, GA))
    idx = _by_name(law)
    for centres, xi in idx:
        assert len(centres) == 9
        s[centres] = rng.uniform(-2.0, 2.0, 9)
        s[xi] *= rng.uniform(0.7, 1.3)
    eta = (0.3, -0.2, 0.5)
    meas = np.r_[att.euler_to_quaternion(*eta), 0.0, 0.0, 0.0]
    _, sd = ctl(s, meas, laws.reference(law, eta), 123.0)
    sd = np.array(sd).ravel()
    want = np.zeros_like(s)
    for i, (centres, xi) in enumerate(idx):
        want[centres] = -g["sigma"][i] * s[centres]
        want[xi] = -g["rho"][i] * s[xi]
    assert np.all(want[[c for cs, _ in idx for c in cs]] != 0)
    assert np.allclose(sd, want, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("law", laws.LAWS)
def test_initial_state_needs_no_gains_file(law, P, GA):
    """laws.initial_state(law, P): the default gains when none are given; no law's start
    depends on its gains, and the inertia estimates start at the given vehicle's inertias."""
    s = laws.initial_state(law, P)
    assert s == laws.initial_state(law, P, laws.load_gains()) == laws.initial_state(law, P, GA)
    names = laws.MODULES[law].STATE
    assert len(s) == len(names)
    for i, I in enumerate((P.Ixx, P.Iyy, P.Izz)):
        if f"xi{i + 1}" in names:
            assert s[names.index(f"xi{i + 1}")] == I
    assert all(v == 0.0 for nm, v in zip(names, s) if not nm.startswith("xi"))


ETA_D = (0.3, -0.2, 0.5)         # three different angles: an index mix-up changes the reference


@pytest.mark.parametrize("law", laws.LAWS)
def test_on_its_reference_at_rest_every_law_commands_no_torque(law, P, GA):
    """The vehicle exactly at a non-zero reference attitude (built from the Euler angles by
    attitude.euler_to_quaternion, independently of laws.reference), at rest, with the law's
    initial state (integrals and rule centres 0, inertia estimates nominal): every error term of
    (5.1), (5.86)-(5.97) and of the adaptive laws is zero, and so is the commanded torque
    (there is no gyroscopic or coupling torque at zero rates) -- while 0.05 rad off the
    reference on each axis in turn it is not."""
    ctl = laws.build_control(law, P, GA)
    s0 = laws.initial_state(law, P, GA)
    ref = laws.reference(law, ETA_D)
    meas = np.r_[att.euler_to_quaternion(*ETA_D), 0.0, 0.0, 0.0]
    tau, _ = ctl(s0, meas, ref, 150.0)
    assert np.allclose(np.array(tau).ravel(), 0.0, atol=1e-12), law
    for i in range(3):
        off = list(ETA_D)
        off[i] += 0.05
        tau, _ = ctl(s0, np.r_[att.euler_to_quaternion(*off), 0.0, 0.0, 0.0], ref, 150.0)
        tau = np.array(tau).ravel()
        assert abs(tau[i]) > 1e-4, (law, i)
        # a positive attitude error is pushed back: the torque on that axis is negative
        assert tau[i] < 0, (law, i)


@pytest.mark.parametrize("law", ["afibs_euler", "afbs_quat"])
def test_the_bounded_step_brings_each_entry_back_into_its_box(law, P):
    """Bounded adaptation (projection on, the default): a state with every bounded entry 50 %
    beyond its box -- above and below, alternately, rule centres, integrals, inertia
    estimates -- is back on the box edge it crossed after one step (the centres by their
    rule base's update, the rest by the projection), from either side."""
    G = laws.load_gains()
    g = laws.law_gains(law, G)
    assert g["projection"]
    step = laws.build_step(law, P, G)
    names = laws.MODULES[law].STATE
    inertia = {"xi1": P.Ixx, "xi2": P.Iyy, "xi3": P.Izz}
    s = np.array(laws.initial_state(law, P, G), float)
    want = {}
    for j, nm in enumerate(names):
        if nm.startswith("eta"):
            lo, hi = -g["eta_max"][int(nm[3]) - 1], g["eta_max"][int(nm[3]) - 1]
        elif nm.startswith("xi"):
            lo, hi = g["xi_bounds"][0] * inertia[nm], g["xi_bounds"][1] * inertia[nm]
        else:                                           # ea, eb, ec
            b = g["integral_max"]["abc".index(nm[1])]
            lo, hi = -b, b
        above = j % 2 == 0
        s[j] = hi * 1.5 if above else (lo * 1.5 if lo < 0 else lo * 0.5)
        want[j] = hi if above else lo
    ref = laws.reference(law, (0.0, 0.0, 0.0))
    meas = np.r_[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    nxt = np.array(step(s, meas, ref, P.mass * P.g, np.zeros(4), 0.0025)[1]).ravel()
    for j, nm in enumerate(names):
        assert nxt[j] == pytest.approx(want[j], rel=1e-12), (nm, s[j], nxt[j])


@pytest.mark.parametrize("sets,unity", [
    ({}, True),                                                        # the shipped sets
    ({"P": "edge"}, True),        # P's core ends exactly at the domain: still 1 up to it
    ({"N": "edge"}, True),
    ({"P": "short"}, False),      # P's core ends inside the domain (its fall beyond it)
    ({"N": "short"}, False),
    ({"Z": "gap"}, False),        # Z falls before P rises: a dip in the middle
])
def test_partition_of_unity_is_what_the_memberships_sum_to(sets, unity):
    """fuzzy.partition_of_unity's verdict (which picks the basis without the division by D)
    against the sum of the three trapezoids (5.18) on a fine grid of [−domain, domain], the
    domain's ends included: 1 everywhere exactly when it says so."""
    d = fuzzy.RATE_DOMAIN
    fz = {k: list(v) for k, v in laws.load_gains().fuzzy.items()}
    z = fz["Z"]
    for name, kind in sets.items():
        if name == "P":
            fz["P"] = [z[2], z[3], d, d + 1.0] if kind == "edge" else [z[2], z[3], d - 1.0, d + 1.0]
        elif name == "N":
            fz["N"] = [-d - 1.0, -d, z[0], z[1]] if kind == "edge" else [-d - 1.0, -d + 1.0, z[0], z[1]]
        else:
            fz["P"] = [z[3] + 0.1, z[3] + 0.2, fz["P"][2], fz["P"][3]]
    x = np.r_[np.linspace(-d, d, 20001), -d, d]
    total = sum(np.array([float(fuzzy.trapezoid(v, fz[k], NUMPY)) for v in x]) for k in fuzzy.SETS)
    assert bool(np.allclose(total, 1.0, rtol=0, atol=1e-12)) is unity
    assert fuzzy.partition_of_unity(fz) is unity
