"""Exact statuses of the generated input checks, one bit per error, at and just past every
bound and on every axis; ESC pulse rounding per rotor; the RC mapping per channel (issue 15:
the mutants these kill survived the suite before).  Through the host build of the firmware C."""
import ctypes
import math

import numpy as np
import pytest

from symquad import abi, compiled, params
from symquad import attitude as att
from symquad.codegen import generate
from symquad.laws import LAWS, allocation

S = abi.STATUS_VALUE
L = generate.LIMITS
F32 = np.float32


def up(x) -> float:
    """The next float32 above x (x as float32)."""
    return float(np.nextafter(F32(x), F32(np.inf)))


def down(x) -> float:
    return float(np.nextafter(F32(x), F32(-np.inf)))


@pytest.fixture(scope="module")
def lib():
    lib = compiled.library()
    for name in ("symquad_check_meas", "symquad_check_ref_euler", "symquad_check_ref_quat"):
        getattr(lib, name).restype = ctypes.c_int
        getattr(lib, name).argtypes = [ctypes.c_void_p]
    lib.symquad_check_common.restype = ctypes.c_int
    lib.symquad_check_common.argtypes = [ctypes.c_void_p, ctypes.c_float]
    lib.symquad_collective_thrust.restype = ctypes.c_float
    lib.symquad_collective_thrust.argtypes = [ctypes.c_void_p]
    return lib


def meas(q=(1.0, 0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0)):
    m = compiled.Meas()
    m.q[:] = [float(v) for v in q]
    m.omega[:] = [float(v) for v in w]
    return m


def ref(**fields):
    r = compiled.Ref()
    r.q[0] = 1.0
    r.thrust = 10.0
    for k, v in fields.items():
        if k == "thrust":
            r.thrust = v
        else:
            getattr(r, k)[:] = [float(x) for x in v]
    return r


def test_status_values_are_distinct_bits():
    vals = [v for _, v, _ in abi.STATUS]
    assert vals == [0] + [1 << i for i in range(len(vals) - 1)]      # OK, then one bit each
    assert abi.ERROR_MASK == sum(vals[2:]) and abi.VALID_MAX == "SATURATED"
    assert [n for n, _, _ in abi.STATUS][:2] == ["OK", "SATURATED"]
    h = generate.render(params.load(), __import__("symquad.laws.gains", fromlist=["load"]).load())
    header = h[f"{generate.SRC_DIR}/symquad.h"]
    for name, v, _ in abi.STATUS:
        assert f"#define SYMQUAD_{name:<12s} {v:3d}" in header
    assert "#define SYMQUAD_IS_ERROR(status) ((status) > SYMQUAD_SATURATED)" in header


def test_measurement_check_every_component_and_bound(lib):
    ck = lambda m: lib.symquad_check_meas(ctypes.byref(m))
    assert ck(meas()) == S["OK"]
    for i in range(4):
        q = [1.0, 0, 0, 0]
        q[i] = math.nan
        assert ck(meas(q=q)) == S["ERR_MEAS"], i
        q[i] = math.inf
        assert ck(meas(q=q)) == S["ERR_MEAS"], i
    for i in range(3):
        for sign in (1, -1):
            w = [0.0, 0.0, 0.0]
            w[i] = sign * float(F32(L["rate_max"]))              # exactly at the gyro range
            assert ck(meas(w=w)) == S["OK"], (i, sign)
            w[i] = sign * up(L["rate_max"])                       # one ulp past it
            assert ck(meas(w=w)) == S["ERR_MEAS"], (i, sign)
            w[i] = sign * math.nan
            assert ck(meas(w=w)) == S["ERR_MEAS"], (i, sign)


def test_quaternion_norm_both_bounds_and_every_component(lib):
    ck = lambda q: lib.symquad_check_meas(ctypes.byref(meas(q=q)))
    lo, hi = math.sqrt(L["quat_norm2_min"]), math.sqrt(L["quat_norm2_max"])
    for i in range(4):
        for scale, want in ((1.0, "OK"), (lo * 1.001, "OK"), (lo * 0.999, "ERR_QUAT"),
                            (hi * 0.999, "OK"), (hi * 1.001, "ERR_QUAT"), (0.0, "ERR_QUAT")):
            q = [0.0] * 4
            q[i] = scale
            assert ck(q) == S[want], (i, scale, want)
    # the norm is of all four components: (0.6, 0.6, 0.6, 0.6) has |Q|^2 = 1.44
    assert ck([0.6] * 4) == S["ERR_QUAT"] and ck([0.5] * 4) == S["OK"]
    # a rate error is reported before a quaternion error
    assert lib.symquad_check_meas(ctypes.byref(meas(q=[2, 0, 0, 0], w=[99, 0, 0]))) == S["ERR_MEAS"]


def _norm_rule(q) -> str:
    """The check's rule (codegen/generate.py norm_exact_bounds): L = sum floor(|qi| 2^14)^2
    within the float32 limits of |Q|^2 in units of 2^-28 (exact integers)."""
    lo, hi = generate.norm_exact_bounds()
    a = [abs(float(x)) for x in q]
    if not all(x < 2.0 for x in a):
        return "ERR_QUAT"
    n = sum(math.floor(x * 16384.0) ** 2 for x in a)
    return "OK" if lo <= n <= hi else "ERR_QUAT"


def test_quaternion_norm_fast_path_is_the_exact_rule(lib):
    """The integer fast path of the norm check decides only where it agrees with the exact
    integer rule, which decides everywhere else (no float operation): quaternions of every
    shape with |Q|^2 within a few 2^-10 of each limit, and within 2^-20 of it, checked
    against the rule in Python integers; the rule's bounds are the float32 limits."""
    lo, hi = generate.norm_exact_bounds()
    lo2, hi2 = F32(L["quat_norm2_min"]), F32(L["quat_norm2_max"])
    assert lo - 1 < float(lo2) * 2 ** 28 <= lo and hi <= float(hi2) * 2 ** 28 < hi + 1
    rng = np.random.default_rng(21)
    n_ok = n_bad = 0
    for target in (float(lo2), float(hi2)):
        for k in range(4000):
            d = rng.normal(size=4) * rng.choice([1.0, 0.05], 4)
            n2 = target + rng.uniform(-4, 4) * 2.0 ** (-10 if k % 2 else -20)
            q = (d / np.linalg.norm(d) * math.sqrt(n2)).astype(F32)
            want = _norm_rule(q)
            n_ok += want == "OK"
            n_bad += want != "OK"
            assert lib.symquad_check_meas(ctypes.byref(meas(q=q))) == S[want], q
    assert n_ok > 2500 and n_bad > 2500
    # quaternions on the fast path's own grid (components k/32: its lower bound is exact there)
    # with |Q|^2 within 8/1024 of a limit: where a shifted bound would decide wrongly
    grid = [(a, b, c, d) for a in range(36) for b in range(a + 1) for c in range(b + 1)
            for d in range(c + 1)
            if any(abs(a * a + b * b + c * c + d * d - 1024 * x) <= 8 for x in (lo2, hi2))]
    assert len(grid) > 100
    for k, t in enumerate(grid):
        q = np.array(t, F32)[np.random.default_rng(k).permutation(4)] / F32(32) * \
            np.where(np.arange(4) == k % 4, F32(-1), F32(1))
        assert lib.symquad_check_meas(ctypes.byref(meas(q=q))) == S[_norm_rule(q)], t


def test_euler_reference_bounds_per_axis(lib):
    ck = lambda **f: lib.symquad_check_ref_euler(ctypes.byref(ref(**f)))
    assert ck() == S["OK"]
    tilt, yaw = float(F32(L["tilt_max"])), float(F32(L["yaw_max"]))
    for i in range(2):                                            # roll and pitch: the tilt bound
        for sign in (1, -1):
            e = [0.0, 0.0, 0.0]
            e[i] = sign * tilt
            assert ck(euler=e) == S["OK"], (i, sign)
            e[i] = sign * up(tilt)
            assert ck(euler=e) == S["ERR_REF"], (i, sign)
    # yaw has its own, larger bound
    assert ck(euler=[0, 0, tilt + 0.5]) == S["OK"] and ck(euler=[0, 0, -yaw]) == S["OK"]
    assert ck(euler=[0, 0, up(yaw)]) == S["ERR_REF"] and ck(euler=[0, 0, -up(yaw)]) == S["ERR_REF"]
    for field, bound in (("euler_rate", L["ref_rate_max"]), ("euler_acc", L["ref_acc_max"])):
        for i in range(3):
            v = [0.0, 0.0, 0.0]
            v[i] = -float(F32(bound))
            assert ck(**{field: v}) == S["OK"], (field, i)
            v[i] = -up(bound)
            assert ck(**{field: v}) == S["ERR_REF"], (field, i)
            v[i] = math.nan
            assert ck(**{field: v}) == S["ERR_REF"], (field, i)
    for i in range(3):
        e = [0.0, 0.0, 0.0]
        e[i] = math.inf
        assert ck(euler=e) == S["ERR_REF"], i


def test_quaternion_reference_bounds_and_bits(lib):
    ck = lambda **f: lib.symquad_check_ref_quat(ctypes.byref(ref(**f)))
    assert ck() == S["OK"]
    for i in range(3):
        w = [0.0, 0.0, 0.0]
        w[i] = float(F32(L["ref_rate_max"]))
        assert ck(omega=w) == S["OK"], i
        w[i] = up(L["ref_rate_max"])
        assert ck(omega=w) == S["ERR_REF"], i
    assert ck(q=[1.2, 0, 0, 0]) == S["ERR_QUAT"]                # a unit-norm error, not a range one
    assert ck(q=[0, 0, 0, 0]) == S["ERR_QUAT"]
    assert ck(q=[1, 0, math.nan, 0]) == S["ERR_REF"]


def test_thrust_and_dt_bits_are_separate(lib):
    T = float(F32(params.load().thrust_total))
    ck = lambda thrust, dt: lib.symquad_check_common(ctypes.byref(ref(thrust=thrust)), dt)
    dt_max = float(F32(L["dt_max"]))
    assert ck(0.0, 0.0025) == S["OK"]
    assert ck(-0.0, 0.0025) == S["OK"]                             # -0.0 is zero thrust
    assert ck(T, 0.0025) == S["OK"] and ck(up(T), 0.0025) == S["ERR_THRUST"]
    assert ck(-1e-30, 0.0025) == S["ERR_THRUST"] and ck(math.nan, 0.0025) == S["ERR_THRUST"]
    assert ck(1.0, dt_max) == S["OK"] and ck(1.0, up(dt_max)) == S["ERR_DT"]
    assert ck(1.0, 0.0) == S["ERR_DT"] and ck(1.0, -0.0) == S["ERR_DT"]
    assert ck(1.0, 1e-40) == S["OK"]                               # the smallest positive dt passes
    assert ck(math.inf, math.nan) == S["ERR_THRUST"] | S["ERR_DT"]


def safe(P, U1):
    """The safe command of a rejected step with a valid thrust: every rotor at sqrt(U1 / 4b)."""
    return math.sqrt(min(max(U1, 0.0) / (4 * P.b), P.omega_max ** 2))


@pytest.mark.parametrize("law", LAWS)
def test_step_combines_the_bits_and_gives_the_safe_command(law):
    c = compiled.load(law)
    from symquad import laws
    r = laws.reference(law, [0.1, -0.05, 0.2])
    P = params.load()
    good = [1.0, 0, 0, 0, 0.3, -0.2, 0.1]
    cmd, st = c.step(good, r, P.mass * P.g, 0.0025)
    assert st in (S["OK"], S["SATURATED"]) and np.any(cmd != 0)
    steps = c._s.steps
    # measurement, thrust and dt all bad: their three bits; the thrust is unusable, so every
    # rotor gets the root mean square of the last valid command
    out, st = c.step([1.0, 0, 0, 0, math.nan, 0, 0], r, -5.0, 0.0)
    assert st == S["ERR_MEAS"] | S["ERR_THRUST"] | S["ERR_DT"]
    assert np.allclose(out, math.sqrt(np.mean(cmd ** 2)), rtol=1e-5) and c._s.steps == steps
    assert np.array_equal(c.omega_last, np.float32(cmd))          # the last valid command is kept
    # a quaternion error with a valid thrust: every rotor at sqrt(U1 / 4b)
    out, st = c.step([2.0, 0, 0, 0, 0, 0, 0], r, 7.0, 0.0025)
    assert st == S["ERR_QUAT"] and np.allclose(out, safe(P, 7.0), rtol=1e-5)
    out, st = c.step(good, r, 7.0, 0.5)
    assert st == S["ERR_DT"] and np.allclose(out, safe(P, 7.0), rtol=1e-5)
    # the step counter saturates instead of wrapping
    c._s.steps = 0xFFFF
    _, st = c.step(good, r, P.mass * P.g, 0.0025)
    assert st in (S["OK"], S["SATURATED"]) and c._s.steps == 0xFFFF


@pytest.mark.parametrize("law", ["bs_euler", "afibs_euler"])
def test_pitch_bit_joins_the_other_bits(law):
    """The Euler laws test the pitch in the kernel, which runs only when every other check
    passed; when another one failed the step still reports the pitch bit with it."""
    c = compiled.load(law)
    from symquad import laws
    r = laws.reference(law, [0.0, 0.0, 0.0])
    P = params.load()
    beyond = [math.cos(0.76), 0.0, math.sin(0.76), 0.0, 0.0, 0.0, 0.0]      # pitch 1.52 rad
    _, st = c.step(beyond, r, P.mass * P.g, 0.0025)
    assert st == S["ERR_PITCH"]
    _, st = c.step(beyond, r, P.mass * P.g, 0.0)
    assert st == S["ERR_PITCH"] | S["ERR_DT"]
    _, st = c.step(beyond, r, -1.0, 0.0025)
    assert st == S["ERR_PITCH"] | S["ERR_THRUST"]
    _, st = c.step([2.0, 0, 0, 0, 0, 0, 0], r, P.mass * P.g, 0.0)      # no pitch test on a bad q
    assert st == S["ERR_QUAT"] | S["ERR_DT"]


ADAPTIVE = [n for n in LAWS if compiled.load(n).n_state]


@pytest.mark.parametrize("law", ADAPTIVE)
def test_corrupt_adaptive_state_is_reset(law):
    """A NaN or a huge adaptive state: ERR_STATE, the state back to its initial estimates,
    the safe command; the next step with good inputs is valid again."""
    from symquad import laws
    c = compiled.load(law)
    P = params.load()
    G = laws.load_gains()
    s0 = np.array(laws.initial_state(law, P, G), np.float32)
    r = laws.reference(law, [0.3, -0.3, 0.3])
    w = [1.0, 0, 0, 0, 0.5, -0.5, 0.5]
    for bad in (np.nan, 3.0e38, -3.0e38):
        c.reset()
        c.step(w, r, P.mass * P.g, 0.0025)
        c.state = np.full(c.n_state, bad, np.float32)
        out, st = c.step(w, r, P.mass * P.g, 0.0025)
        assert st == S["ERR_STATE"], (bad, st)
        assert np.array_equal(c.state, s0) and np.allclose(out, safe(P, P.mass * P.g), rtol=1e-5)
        _, st = c.step(w, r, P.mass * P.g, 0.0025)
        assert st in (S["OK"], S["SATURATED"])


def test_esc_pulses_per_rotor_round_to_nearest(lib):
    P = params.load()
    wm = P.omega_max
    fr = [0.1003, 0.2507, 0.5, 1.5]                               # 1100.3, 1250.7, 1500, clipped
    om = (ctypes.c_float * 4)(*[f * wm for f in fr])
    us = (ctypes.c_uint16 * 4)()
    lib.symquad_esc_pulses(om, us)
    assert list(us) == [1100, 1251, 1500, 2000]
    om = (ctypes.c_float * 4)(-1.0, 0.0, 0.0004 * wm, 0.9996 * wm)
    lib.symquad_esc_pulses(om, us)
    assert list(us) == [1000, 1000, 1000, 2000]
    # the numpy form of the same mapping (symquad.laws.allocation.esc_pulse_us) agrees
    from symquad.ops import NUMPY
    got = [float(allocation.esc_pulse_us(f * wm, P.model_dict(), 1000.0, 2000.0, NUMPY)) for f in fr]
    assert np.allclose(got, [1100.3, 1250.7, 1500.0, 2000.0])


def test_rc_mapping_per_channel(lib):
    P = params.load()
    ppm = (ctypes.c_uint16 * 4)(1400, 1300, 1800, 1100)           # throttle, roll, pitch, yaw
    r = compiled.Ref()
    lib.symquad_rc_to_ref(ppm, ctypes.byref(r))
    lo, hi = P.get("rc", "ppm_min"), P.get("rc", "ppm_max")
    a, ay = P.get("rc", "max_angle"), P.get("rc", "max_yaw_angle")
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    eta = [a * (1300 - mid) / half, a * (1800 - mid) / half, ay * (1100 - mid) / half]
    assert np.allclose(r.euler[:], eta, rtol=1e-5)
    assert eta[0] < 0 < eta[1] and eta[2] < eta[0]                # distinct channels
    assert np.allclose(r.q[:], att.euler_to_quaternion(*eta), atol=1e-6)
    assert math.isclose(r.thrust, (1400 - lo) / (hi - lo) * P.thrust_total, rel_tol=1e-5)
    assert r.euler_rate[:] == [0, 0, 0] and r.euler_acc[:] == [0, 0, 0] and r.omega[:] == [0, 0, 0]


def test_collective_thrust_at_large_tilt(lib):
    P = params.load()
    mg = P.mass * P.g
    for phi, theta, want in ((0, 0, mg), (0.5, 0, mg / math.cos(0.5)),
                             (0.4, -0.6, mg / (math.cos(0.4) * math.cos(0.6))),
                             (math.radians(60), 0, 2 * mg), (0, math.radians(75), 2 * mg),
                             (0, math.pi / 2, 2 * mg), (math.pi, 0, 2 * mg)):
        q = att.euler_to_quaternion(phi, theta, 0.7)
        got = lib.symquad_collective_thrust((ctypes.c_float * 4)(*q))
        assert math.isclose(got, want, rel_tol=2e-5), (phi, theta, got, want)
        from symquad.ops import NUMPY
        assert math.isclose(float(allocation.collective_thrust(q, P.model_dict(), NUMPY)), want, rel_tol=1e-9)


@pytest.mark.parametrize("law", LAWS)
def test_one_clipped_rotor_is_saturated(law):
    """A step where exactly one rotor clips (nsat = 1 in the CasADi step) reports SATURATED,
    and one where none clips reports OK."""
    from symquad import laws
    P = params.load()
    G = laws.load_gains()
    step = laws.build_step(law, P, G)
    c = compiled.load(law)
    s0 = np.array(laws.initial_state(law, P, G), np.float32)
    found = set()
    rng = np.random.default_rng(1)
    for _ in range(300):
        eta, w = rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.3, 0.3, 3)
        meas = np.r_[att.euler_to_quaternion(*eta), w].astype(np.float32)
        ref = np.array(laws.reference(law, [0.0, 0.0, 0.0]), np.float32)
        u1 = np.float32(P.mass * P.g)
        r = step(s0, meas, ref, float(u1), np.zeros(4), 0.0025)
        nsat = int(round(float(r[3])))
        if nsat in (0, 1) and nsat not in found:
            c.reset()
            _, st = c.step(meas, ref, u1, 0.0025)
            assert st == (S["SATURATED"] if nsat else S["OK"]), (law, nsat, st)
            found.add(nsat)
        if found == {0, 1}:
            break
    assert found == {0, 1}, (law, found)


def _pitched(theta, scale=1.0):
    """A quaternion of pitch theta (rotation about y), scaled: |q|^2 = scale^2."""
    return [scale * math.cos(theta / 2), 0.0, scale * math.sin(theta / 2), 0.0]


@pytest.mark.parametrize("law", LAWS)
def test_a_rejected_quaternion_gives_its_own_bit_and_no_pitch_bit(law):
    """Issue 29: a measured quaternion off unit norm is ERR_QUAT, a non-finite one ERR_MEAS,
    and neither is tested for its pitch, even when its direction is beyond the pitch limit (the
    pitch of a rejected attitude means nothing); a bad body rate (ERR_MEAS) with a valid
    quaternion beyond the limit: the Euler laws skip the pitch test too.  Each with the bits of
    the other failed checks, the safe command of the thrust, the last valid command and the
    step counter kept.  The quaternion laws never report ERR_PITCH."""
    from symquad import laws
    c = compiled.load(law)
    P = params.load()
    U1 = P.mass * P.g
    r = laws.reference(law, [0.0, 0.0, 0.0])
    beyond = 1.52                                      # above SYMQUAD_LIMIT_PITCH_MAX = 1.4835
    assert L["pitch_max"] < beyond < math.pi / 2
    euler = laws.MODULES[law].ref_kind == "euler"
    w0 = [0.0, 0.0, 0.0]
    _, st = c.step(_pitched(beyond) + w0, r, U1, 0.0025)
    assert st == (S["ERR_PITCH"] if euler else st) and (euler or st in (S["OK"], S["SATURATED"])), st
    _, st = c.step([1.0, 0, 0, 0] + w0, r, U1, 0.0025)
    assert st in (S["OK"], S["SATURATED"])
    last, steps = c.omega_last.copy(), c._s.steps
    # off-norm quaternions that the pitch test itself (symquad_check_pitch, the kernel's guard)
    # flags: a step that tested them would add ERR_PITCH
    pitch = c.lib.symquad_check_pitch
    pitch.restype, pitch.argtypes = ctypes.c_int, [ctypes.c_void_p]
    flagged = [q for sc in (0.7, 0.75, 0.8, 0.85, 0.88, 1.12, 1.2) for th in np.linspace(1.49, 3.1, 24)
               for q in [_pitched(th, sc)] if pitch((ctypes.c_float * 4)(*q)) == S["ERR_PITCH"]]
    assert len(flagged) >= 3, "no off-norm quaternion that the pitch test flags"
    cases = [(q, S["ERR_QUAT"]) for q in flagged[:3]] + [
        (_pitched(beyond, 1.15), S["ERR_QUAT"]),             # |q|^2 = 1.3225 > 1.21
        (_pitched(beyond, 0.85), S["ERR_QUAT"]),             # |q|^2 = 0.7225 < 0.81
        (_pitched(-beyond, 1.2), S["ERR_QUAT"]),
        ([0.0, 0.0, 0.0, 0.0], S["ERR_QUAT"]),
        ([math.cos(0.76), math.nan, math.sin(0.76), 0.0], S["ERR_MEAS"]),
        ([math.cos(0.76), 0.0, math.inf, 0.0], S["ERR_MEAS"]),
        ([math.cos(0.76), 0.0, math.sin(0.76), -math.inf], S["ERR_MEAS"]),
    ]
    for q, bit in cases:
        for dt, U, extra in ((0.0025, U1, 0), (0.0, U1, S["ERR_DT"]), (0.0025, 7.0, 0)):
            out, st = c.step(q + w0, r, U, dt)
            assert st == bit | extra, (q, dt, U, st)
            assert np.allclose(out, safe(P, U), rtol=1e-5), (q, out)
            assert c._s.steps == steps and np.array_equal(c.omega_last, last)
    # a gyro rate beyond its range (or NaN) with a quaternion beyond the pitch limit: ERR_MEAS alone
    for w in ([math.nan, 0.0, 0.0], [0.0, 0.0, 1e6]):
        _, st = c.step(_pitched(beyond) + w, r, U1, 0.0025)
        assert st == S["ERR_MEAS"], (w, st)
    # a valid quaternion beyond the limit with a bad reference: the Euler laws add ERR_PITCH
    bad_ref = list(np.asarray(r, float))
    bad_ref[-1] = 1e6                      # ddpsi_d (Euler) or wd3 (quaternion) beyond its bound
    _, st = c.step(_pitched(beyond) + w0, bad_ref, U1, 0.0025)
    assert st == S["ERR_REF"] | (S["ERR_PITCH"] if euler else 0), st


RC_Q_BOUND = 7 * 2.0 ** -24 / (1 - 7 * 2.0 ** -24)
"""The RC reference quaternion's error bound per component against (2.27) of the exact stick
angles: each component is a*b*c + d*e*f of table values with relative errors <= u = 2^-24
(correctly rounded), two multiplications and the sum rounded (<= u each): gamma_7 times
|a b c| + |d e f| <= 1 (Cauchy-Schwarz on unit half-angle pairs) bounds the error."""


class NUMPY_ARRAYS:
    """(2.27) on arrays of angles (the library's numpy ops make a vector of scalars)."""
    vector = staticmethod(np.array)


def _rc_call(lib, rows):
    r = compiled.Ref()
    out = np.empty((len(rows), 4))
    eul = np.empty((len(rows), 3))
    buf = (ctypes.c_uint16 * 4)()
    for k, row in enumerate(rows):
        buf[:] = [int(v) for v in row]
        lib.symquad_rc_to_ref(buf, ctypes.byref(r))
        out[k] = r.q[:]
        eul[k] = r.euler[:]
    return eul, out


def test_rc_reference_tables_within_their_bound_over_every_stick(lib):
    """symquad_rc_to_ref reads its angles and half-angle cosines and sines from tables (no sine
    on the target): over every uint16 width of each stick channel (the others at their ends,
    centre and a random value) and 20,000 random combinations inside the range, each Euler angle
    is the float32 nearest the exact a (p - mid) / half (clamped), and each quaternion component
    lies within RC_Q_BOUND of (2.27) of the exact angles; the bound is attained to within a
    factor of 3 (it is not loose by orders of magnitude)."""
    P = params.load()
    lo, hi = int(P.get("rc", "ppm_min")), int(P.get("rc", "ppm_max"))
    a, ay = P.get("rc", "max_angle"), P.get("rc", "max_yaw_angle")
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    rng = np.random.default_rng(5)
    full = np.arange(0, 65536, dtype=np.int64)
    rows = []
    for ch in (1, 2, 3):
        for other in (lo, hi, int(mid), int(rng.integers(lo, hi + 1))):
            blk = np.full((len(full), 4), other, dtype=np.int64)
            blk[:, 0] = 1400
            blk[:, ch] = full
            rows.append(blk if other == lo else blk[lo - 10:hi + 11])
    rows.append(rng.integers(lo, hi + 1, size=(20_000, 4)))
    rows = np.unique(np.concatenate(rows), axis=0)
    eul, q = _rc_call(lib, rows)
    stick = np.clip((rows[:, 1:] - mid) / half, -1.0, 1.0)
    exact = stick * np.array([a, a, ay])
    assert np.array_equal(eul.astype(np.float32), exact.astype(np.float32))
    h = 0.5 * exact.T
    qx = np.asarray(att.quaternion_from_half_angles(np.cos(h[0]), np.sin(h[0]), np.cos(h[1]), np.sin(h[1]),
                                                    np.cos(h[2]), np.sin(h[2]), NUMPY_ARRAYS)).T
    assert np.allclose(qx[::997], [att.euler_to_quaternion(*e) for e in exact[::997]], atol=1e-15)
    err = np.abs(q - qx).max()
    assert err <= RC_Q_BOUND, err
    assert err > RC_Q_BOUND / 3, err
