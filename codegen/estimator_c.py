"""The estimators' generated C: their kernels (the registry's symbolic update through stage 2,
the same passes as the laws), what the template ``estimator.c.j2`` needs of each, and the
checks ``symquad generate`` makes of their gains before anything is rendered."""
from __future__ import annotations

import casadi as ca
import numpy as np

from symquad import abi
from symquad import estimators as est_mod

from . import c_printer, graph

KERNEL_OUTPUTS = est_mod.UPDATE_OUTPUTS


def kernel(name: str, P, G, reassociate: bool = True) -> graph.Kernel:
    """Stage 2 of ``name``'s update: CSE, constants inlined, divisions by constants as
    multiplications, exact power-of-two scalings, collapsed linear chains, shared products."""
    fn = est_mod.build_update(name, P, G)
    fn = ca.Function(f"symquad_{name}_kernel", fn.sx_in(), fn.call(fn.sx_in()),
                     list(est_mod.UPDATE_INPUTS), list(KERNEL_OUTPUTS))
    k = graph.standard_passes(graph.ssa(graph.optimise(fn, f"symquad_{name}_kernel")), reassociate)
    graph.flag_selects(k)
    graph.clamps(k)
    graph.finite_constants(k)
    return k


def writes_after_reads(k: graph.Kernel) -> bool:
    """True when the kernel reads every element of its state (input 0) before it writes any
    of its next state (output 0): the update can then let it write the state in place (when
    the result is rejected the state is reset anyway).  The inputs are read where they are used
    (kernel_code), so the last read is the last instruction using a state element."""
    state_slots = {ins.out for ins in k.body if ins.op == "input" and ins.args[0] == 0}
    reads = [i for i, ins in enumerate(k.body)
             if any(isinstance(a, graph.Operand) and a.kind == "w" and a.value in state_slots
                    for a in ins.args)]
    writes = [i for i, ins in enumerate(k.body) if ins.op == "output" and ins.out[0] == 0]
    return bool(writes) and (not reads or max(reads) < min(writes))


KERNEL_OPT = ("Os",)
"""GCC's optimisation of the estimator kernels: -Os spills fewer of their values than the laws'
O2 (measured in simavr, ``symquad bench --target avr``)."""


def kernel_code(k: graph.Kernel) -> str:
    """The kernel's C: ``gate``, a 0/1 flag, written as uint8_t (no conversion to float); the
    inputs read where they are used (the update passes arrays its outputs never alias)."""
    return c_printer.kernel_function(k, out_types={"gate": "uint8_t"}, opt=KERNEL_OPT,
                                     inline_inputs=True)


def discrete_bias_loop(name: str, P, G, rate_hz: float) -> dict:
    """The tilt loop of the update linearised at rest with the true attitude (q = identity,
    b = 0, gyro 0, accel = (0, 0, g)) at dt = 1/rate: the eigenvalues of ∂x⁺/∂x on the
    observable states (q1, q2, b1, b2; yaw and its bias have the eigenvalue 1 exactly: no
    measurement reaches them).  ``stable``: spectral radius < 1."""
    fn = est_mod.build_update(name, P, G)
    x = ca.SX.sym("x", len(est_mod.STATE))
    J = ca.Function("J", [x], [ca.jacobian(fn(x, ca.DM.zeros(3), ca.DM([0, 0, float(P.g)]),
                                              1.0 / rate_hz)[0], x)])
    Jn = np.array(J(ca.DM(est_mod.registry.get(name).initial_state())))
    idx = [1, 2, 4, 5]
    sub = Jn[np.ix_(idx, idx)]
    yaw = Jn[np.ix_([3, 6], [3, 6])]
    rho = float(max(abs(np.linalg.eigvals(sub))))
    return {"rate_hz": rate_hz, "spectral_radius": rho, "stable": rho < 1.0,
            "yaw_eigenvalues": [float(abs(v)) for v in np.linalg.eigvals(yaw)],
            "eigenvalues": [complex(v) for v in np.linalg.eigvals(sub)], "jacobian": sub}


def check_gains(P, G, rate_hz: float) -> list[tuple[str, str, str]]:
    """What is wrong with the estimators' gains at this control rate: (section, key, why)."""
    bad = []
    dt = 1.0 / rate_hz
    for name, spec in est_mod.ESTIMATORS.items():
        Ge = est_mod.estimator_gains(name, P, G)
        if name == "madgwick" or hasattr(spec, "S_MAX"):
            s_max = getattr(spec, "S_MAX", None)
            if s_max is not None and not Ge[spec.attitude_gain] * dt <= s_max:
                bad.append((name, spec.attitude_gain, f"{spec.attitude_gain} dt = "
                            f"{Ge[spec.attitude_gain] * dt:g} is above the step bound {s_max} of the "
                            f"renormalisation (symquad/estimators/common.py) at {rate_hz:g} Hz"))
                continue
        if spec.bias_gain and name == "mahony":
            loop = discrete_bias_loop(name, P, G, rate_hz)
            if not loop["stable"]:
                bad.append((name, spec.bias_gain, f"makes the discrete bias loop unstable at "
                            f"{rate_hz:g} Hz (spectral radius {loop['spectral_radius']:.6g} >= 1 of "
                            f"the update linearised at rest)"))
    return bad


def meta(name: str, P, G, limits: dict) -> dict:
    """What estimator.c.j2 and symquad.h.j2 need of one estimator."""
    spec = est_mod.get(name)
    Ge = est_mod.estimator_gains(name, P, G)
    lo, hi = est_mod.common.VALID_E
    n_lo, n_hi = float(np.float32(1.0 + lo)), float(np.float32(1.0 + hi))
    tol = est_mod.common.NORM_TOLERANCE * 2
    return {"name": name, "title": spec.title, "references": spec.references,
            "n_state": spec.n_state, "state_doc": ", ".join(spec.state),
            "struct": abi.estimator_state_struct(name, spec.n_state, ", ".join(spec.state)),
            "n_lo_bits": c_printer.f32_bits(n_lo), "n_hi_bits": c_printer.f32_bits(n_hi),
            "n_lo_doc": c_printer.float_literal(n_lo), "n_hi_doc": c_printer.float_literal(n_hi),
            "q2_lo": c_printer.float_literal(1.0 - tol), "q2_hi": c_printer.float_literal(1.0 + tol),
            "bias_bits": c_printer.f32_bits(float(np.float32(Ge["bias_max"]))),
            "bias_doc": c_printer.float_literal(float(np.float32(Ge["bias_max"]))),
            "rate_bits": c_printer.f32_bits(float(np.float32(limits["rate_max"]))),
            "accel_bits": c_printer.f32_bits(est_mod.common.ACCEL_MAX),
            "accel_doc": c_printer.float_literal(est_mod.common.ACCEL_MAX),
            "dt_bits": c_printer.f32_bits(float(np.float32(limits["dt_max"]))),
            "gains": [(k, v) for k, v in Ge.items() if k != "g"]}
