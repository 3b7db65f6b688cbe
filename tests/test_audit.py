"""The derivation audit: every check's verdict, coverage, the report, and mutation tests that
show the checks fail when symquad's own models or laws are perturbed."""
import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from symquad import attitude, audit, models, params
from symquad.laws import afbs_quat, afibs_euler, allocation, bs_euler, bs_quat

ROOT = Path(__file__).resolve().parent.parent

EXPECTED = {
    "rotations-2.4": "holds", "euler-matrix-2.5": "erratum", "orthogonality-2.6-2.7": "holds",
    "quaternion-product-2.14": "holds", "quaternion-error-2.15-2.16": "holds",
    "quaternion-identity-2.17": "approximation", "axis-angle-2.9": "holds",
    "rotation-quaternion-2.20": "holds", "skew-2.21": "erratum", "skew-identities-2.22-2.25": "holds",
    "euler-quaternion-2.27": "holds", "lagrangian-thesis-3.2-3.12": "erratum", "el-exact-vs-ne": "holds",
    "model-3.12-small-angle": "approximation", "input-scaling-3.12": "erratum",
    "translation-3.11-3.16": "erratum", "residual-speed-3.13-3.14": "erratum",
    "gyroscopic-3.18-3.20": "holds", "mixing-3.8": "holds", "rotor-3.21-3.22": "holds",
    "kinematics-3.23-3.24": "holds", "thrust-factor-4.1-4.3": "erratum", "drag-factor-4.2-4.4": "erratum",
    "battery-4.5-4.6": "holds", "max-speed-4.7": "erratum", "max-thrust-4.8": "erratum",
    "bs_euler-lyapunov-5.1-5.11": "erratum", "bs_euler-control-5.12-5.13": "approximation",
    "allocation-5.14": "erratum", "fuzzy-5.16-5.25": "holds", "afibs-lyapunov-5.36-5.72": "erratum",
    "afibs-virtual-5.82-5.83": "holds", "young-5.64-5.69": "holds", "bound-5.72-5.78": "erratum",
    "quaternion-error-kinematics-5.88-5.90": "approximation", "bs_quat-lyapunov-5.91-5.104": "holds",
    "afbs_quat-model-5.116-5.121": "holds", "afbs_quat-lyapunov-5.122-5.147": "holds",
    "afbs_quat-xi-law-5.132": "erratum", "afbs_quat-allocation-5.105": "erratum",
}


@pytest.fixture(scope="module")
def results():
    return {r.id: r for r in audit.run()}


def test_every_check_is_pinned(results):
    assert set(results) == set(EXPECTED)


@pytest.mark.parametrize("cid", sorted(EXPECTED))
def test_check_verdict(cid, results):
    r = results[cid]
    assert r.status == EXPECTED[cid], r.detail
    assert r.equations and r.claim and r.detail
    if r.status == "erratum":
        assert r.corrected or "symquad uses" in r.detail or "no formula" in r.detail


def test_errata_carry_their_numbers(results):
    assert "1.43787e-05" in results["thrust-factor-4.1-4.3"].detail
    assert "929.91" in results["max-speed-4.7"].detail
    assert "61.2 N" in results["max-thrust-4.8"].detail
    assert "−7.8 %" in results["drag-factor-4.2-4.4"].detail.replace("-", "−")


def required_equations():
    req = set()
    for ch, ranges in {2: [(4, 27)], 3: [(2, 24)], 4: [(1, 8)],
                       5: [(1, 14), (33, 83), (84, 105), (119, 147)]}.items():
        for a, b in ranges:
            req |= {f"{ch}.{i}" for i in range(a, b + 1)}
    return req


def test_coverage_of_the_equation_groups(results):
    covered = {e for r in results.values() for e in r.equations}
    assert required_equations() - covered == set()


def test_report_is_current(results):
    text = audit.report_markdown(list(results.values())) + "\n"
    assert (ROOT / "docs" / "derivation_audit.md").read_text(encoding="utf-8") == text, \
        "docs/derivation_audit.md is stale: run `symquad check --report docs/derivation_audit.md`"


def test_cli_json_and_exit_code():
    r = subprocess.run([sys.executable, "-m", "symquad.cli", "check", "--json", "--only",
                        "max-speed-4.7", "--only", "mixing-3.8"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["summary"] == {"holds": 1, "erratum": 1, "approximation": 0, "fail": 0}
    c = {x["id"]: x for x in out["checks"]}
    assert c["max-speed-4.7"]["equations"] == ["4.7"]
    assert set(c["mixing-3.8"]) == {"id", "equations", "claim", "status", "detail", "corrected"}


# ---- mutation tests: perturb symquad itself, the matching check must report `fail` ----
def run_one(cid):
    return audit.run(only={cid})[0]


def test_mutation_quaternion_product_index(monkeypatch):
    real = attitude.quaternion_multiply

    def swapped(q, p, ops=attitude.NUMPY):
        r = real(q, p, ops)
        return ops.vector([r[0], r[2], r[1], r[3]])
    monkeypatch.setattr(attitude, "quaternion_multiply", swapped)
    assert run_one("quaternion-product-2.14").status == "fail"


def test_mutation_gyroscopic_sign(monkeypatch):
    real = models.gyroscopic_torque
    monkeypatch.setattr(models, "gyroscopic_torque", lambda w, o, P, ops=models.CASADI: -1 * real(w, o, P, ops))
    assert run_one("gyroscopic-3.18-3.20").status == "fail"


def test_mutation_inertia_index_in_newton_euler(monkeypatch):
    real = models.angular_accel

    def swapped(w, tau, om, P, ops=models.CASADI):
        return real(w, tau, om, dict(P, Iyy=P["Izz"], Izz=P["Iyy"]), ops)
    monkeypatch.setattr(models, "angular_accel", swapped)
    assert run_one("el-exact-vs-ne").status == "fail"


def test_mutation_mixing_factor(monkeypatch):
    real = models.mixing
    monkeypatch.setattr(models, "mixing", lambda sq, P, ops=models.CASADI: real(sq, dict(P, l=P["l"] * 1.01), ops))
    assert run_one("mixing-3.8").status == "fail"


def test_mutation_allocation_sign(monkeypatch):
    real = allocation.rotor_speeds_squared

    def bad(U1, tau, P, ops=allocation.CASADI):
        r = real(U1, tau, P, ops)
        return ops.vector([r[2], r[1], r[0], r[3]])  # rotors 1 and 3 swapped: pitch sign
    monkeypatch.setattr(allocation, "rotor_speeds_squared", bad)
    assert run_one("allocation-5.14").status == "fail"


def test_mutation_bs_euler_gain_factor(monkeypatch):
    real = bs_euler.control
    monkeypatch.setattr(bs_euler, "control", lambda *a, **k: (1.01 * real(*a, **k)[0], real(*a, **k)[1]))
    assert run_one("bs_euler-lyapunov-5.1-5.11").status == "fail"


def test_mutation_bs_quat_virtual_control_sign(monkeypatch):
    real = bs_quat.errors

    def bad(meas, ref, k, ops=bs_quat.CASADI):
        qe, we, ws, wsd, w = real(meas, ref, k, ops)
        return qe, we, -1 * ws, -1 * wsd, w
    monkeypatch.setattr(bs_quat, "errors", bad)
    assert run_one("bs_quat-lyapunov-5.91-5.104").status == "fail"


def _flip_xi_gain(mod, monkeypatch, idx):
    real = mod.control

    def bad(*a, **k):
        tau, rate = real(*a, **k)
        for i in idx:
            rate.gain[i] = -1 * rate.gain[i]
        return tau, rate
    monkeypatch.setattr(mod, "control", bad)


def test_mutation_afbs_quat_adaptation_sign(monkeypatch):
    _flip_xi_gain(afbs_quat, monkeypatch, [27, 28, 29])
    assert run_one("afbs_quat-lyapunov-5.122-5.147").status == "fail"


def test_mutation_afibs_rule_centre_sign(monkeypatch):
    _flip_xi_gain(afibs_euler, monkeypatch, range(3, 30))
    assert run_one("afibs-lyapunov-5.36-5.72").status == "fail"


def test_mutation_thrust_factor(monkeypatch):
    monkeypatch.setattr(params, "thrust_factor", lambda ct, rho, r: 4 * ct * rho * r**4 / np.pi**4)
    assert run_one("thrust-factor-4.1-4.3").status == "fail"


def test_exit_code_is_nonzero_on_fail(monkeypatch, capsys):
    from symquad import cli
    _flip_xi_gain(afbs_quat, monkeypatch, [27])
    args = argparse.Namespace(only=["afbs_quat-lyapunov-5.122-5.147"], report=None, json=False)
    assert cli._cmd_check(args) == 1
    assert "fail" in capsys.readouterr().out
