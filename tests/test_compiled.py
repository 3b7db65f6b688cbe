"""Bindings of the generated firmware C: the very C of the ATmega2560, built for the host."""
import json
import subprocess
import sys

import numpy as np
import pytest

from symquad import attitude as att
from symquad import closedloop as cl
from symquad import compiled, laws, sim, verify
from symquad.laws import gains as gains_mod

AFIBS_PLATFORM = "afibs_euler.lambda=1e4"


@pytest.fixture(scope="module")
def platform_gains_file(tmp_path_factory):
    f = tmp_path_factory.mktemp("g") / "gains.toml"
    f.write_text(gains_mod.DEFAULT_PATH.read_text() + "\n[afibs_euler]\nlambda = [1e4, 1e4, 1e4]\n")
    return f


def test_library_is_cached_by_content():
    a = compiled.build_library()
    b = compiled.build_library()
    assert a == b and a.is_file()


def test_missing_compiler_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(compiled.shutil, "which", lambda name: None)
    with pytest.raises(compiled.CompileError, match="no C compiler.*gcc"):
        compiled.build_library()


@pytest.mark.parametrize("law", laws.LAWS)
def test_compiled_step_equals_casadi_step(law, P, rng):
    G = gains_mod.load()
    c = compiled.load(law)
    step = laws.build_step(law, P, G)
    s0 = np.array(laws.initial_state(law, P, G), np.float32)
    assert np.allclose(c.state, s0) and np.all(c.omega_last == 0)
    for _ in range(20):
        eta = rng.uniform(-0.4, 0.4, 3)
        meas = np.r_[att.euler_to_quaternion(*eta), rng.uniform(-1, 1, 3)].astype(np.float32)
        ref = np.array(laws.reference(law, rng.uniform(-0.2, 0.2, 3)), np.float32)
        u1 = np.float32(P.mass * P.g)
        c.reset()
        om, status = c.step(meas, ref, u1, 0.0025)
        r = step(s0, meas, ref, float(u1), np.zeros(4), 0.0025)
        assert status in (0, 1)
        assert status == int(float(r[3]) > 0)
        assert np.allclose(om, np.array(r[0]).ravel(), rtol=1e-4, atol=1e-2)
        if s0.size:
            assert np.allclose(c.state, np.array(r[1]).ravel(), rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("law", laws.LAWS)
def test_compiled_closed_loop_meets_the_regulate_claim(law, P, platform_gains_file):
    G = gains_mod.load(platform_gains_file)
    ctl = compiled.load(law, gains=platform_gains_file)
    rc = cl.run(law, "regulate", 4.0, params=P, gains=G, controller=ctl)
    rp = cl.run(law, "regulate", 4.0, params=P, gains=G)
    for axis, a in rc.metrics()["axes"].items():
        assert a["settle_s"] <= 3.0, (law, axis)
    # float32 firmware vs CasADi in double: trajectories agree to 1e-3 rad (measured: 1e-8
    # to 1e-5 rad; the saturated first 50 ms are where they part most)
    assert np.max(np.abs(rc.euler - rp.euler)) < 1e-3


def test_compiled_afibs_sine(P, platform_gains_file):
    """With the thesis' λ = 10 the rotors chatter between 0 and Ω_max (see the closed-loop
    tests) and the settle time depends on the last bit of every step; λ = 1e4 is smooth."""
    G = gains_mod.load(platform_gains_file)
    rc = cl.run("afibs_euler", "sine", 6.0, params=P, gains=G,
                controller=compiled.load("afibs_euler", gains=platform_gains_file))
    for a in rc.metrics()["axes"].values():
        assert a["settle_s"] <= 1.5


def test_batch_equals_the_python_loop(P):
    law = "bs_quat"
    ctl = compiled.load(law)
    x0 = np.array([sim.initial_state((0.2, 0.1, 0.3)), sim.initial_state((-0.1, 0.2, -0.3))])
    ref = laws.reference(law, (0.0, 0.0, 0.0))
    res = ctl.batch(x0, ref, 400, trajectory=True)
    r = cl.run(law, "regulate", 1.0, params=P, controller=ctl, rate_hz=400)
    assert np.allclose(res["traj"][0, -1], r.x[-1], atol=1e-9)
    assert np.allclose(res["x_final"][0], r.x[-1], atol=1e-9)
    assert np.allclose(res["traj"][0, :, :], r.x[::3], atol=1e-9)
    assert res["err_steps"].tolist() == [0, 0]
    assert res["sat_steps"][0] == round(r.metrics()["saturated_fraction"] * 400)


def test_batch_plant_uncertainty(P):
    ctl = compiled.load("afbs_quat")
    pd = P.plant_dict()
    base = [pd[k] for k in compiled.PLANT_PARAMS]
    heavy = [v * (1.3 if k in ("Ixx", "Iyy", "Izz") else 1.0) for k, v in zip(compiled.PLANT_PARAMS, base)]
    x0 = np.tile(sim.initial_state((0.2, 0.1, 0.3)), (2, 1))
    res = ctl.batch(x0, laws.reference("afbs_quat", (0, 0, 0)), 200, plant=np.array([base, heavy]))
    a, b = res["x_final"]
    assert not np.allclose(a, b)
    assert np.max(np.abs(a[10:13] - b[10:13])) > 1e-4


def test_verify_firmware_targets():
    res = verify.run(n=1000)
    for law, e in res["laws"].items():
        assert e["n"] == 1000 and e["rejected_by_firmware"] == 0
        h, a = e["host_vs_casadi"], e["avr_vs_host"]
        assert set(h) >= {"max_abs", "max_rel"} and set(a) >= {"max_abs", "max_rel", "max_ulp"}
        assert h["max_rel"] <= 2e-4, law
    q = res["laws"]
    # +, −, ×, ÷, √ and the generator's own atan2 (codegen/mathlib.py), no libm trigonometry:
    # AVR soft-float == host IEEE float32, bit for bit, for every law
    for law in laws.LAWS:
        assert q[law]["avr_vs_host"]["max_ulp"] == 0, law
        assert max(o["max_abs"] for o in q[law]["host_vs_casadi"]["outputs"].values()) <= 0.01, law
    for law in ("afibs_euler", "afbs_quat"):
        assert q[law]["host_vs_casadi"]["max_rel"] <= 1e-4
    # bs_euler: 5e-5 before atan2 added its constant as one float (issue 27: 0.2 ulp more on
    # average in each angle, amplified by the gains): still 20 times finer than the ESC's step
    # of Omega_max / 1000
    assert q["bs_euler"]["host_vs_casadi"]["max_rel"] <= 2e-4


def test_ulp_distance():
    one = np.float32(1.0)
    nxt = np.nextafter(one, np.float32(2))
    assert verify.ulp_distance(np.array([one]), np.array([nxt]))[0] == 1
    assert verify.ulp_distance(np.array([np.float32(-0.0)]), np.array([np.float32(0.0)]))[0] == 0
    assert verify.ulp_distance(np.array([-nxt]), np.array([nxt]))[0] == 2 * nxt.view(np.int32)


def run_cli(*args):
    r = subprocess.run([sys.executable, "-m", "symquad.cli", *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_cli_simulate_compiled():
    out = json.loads(run_cli("simulate", "--controller", "bs_quat", "--compiled", "--json",
                             "--duration", "3.5"))
    assert all(a["settle_s"] <= 3.0 for a in out["axes"].values())


def test_cli_bench_host():
    out = json.loads(run_cli("bench", "--target", "host", "--json"))
    for k in ("python_casadi_steps_per_s", "python_compiled_steps_per_s", "batch_steps_per_s"):
        assert out[k] > 0
    assert out["batch_steps_per_s"] > out["python_compiled_steps_per_s"]


def test_cli_verify_json():
    out = json.loads(run_cli("verify-firmware", "--json", "-n", "20", "--no-avr"))
    assert set(out["laws"]) == set(laws.LAWS)
    assert out["laws"]["bs_quat"]["n"] == 20
