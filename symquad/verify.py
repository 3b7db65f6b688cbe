"""``symquad verify-firmware``: the same inputs through (a) the CasADi step in double, (b) the
host build of the firmware C, (c) the AVR build run in simavr, compared output by output."""
from __future__ import annotations

import numpy as np

from . import attitude as att
from . import laws as laws_mod
from . import params as params_mod

N_DEFAULT = 1000
AVR_ARRAY_BYTES = 30000  # a PROGMEM array must stay below 32 KB (16-bit size_t on the AVR)


def vectors(law: str, P, G, n: int = N_DEFAULT, seed: int = 7) -> list[list[float]]:
    """Seeded inputs: random within the flight envelope, plus edge cases (zero rates, rotor
    saturation, for the Euler laws attitudes near ±90° pitch), in the bench harness layout."""
    from symquad.codegen import bench
    rng = np.random.default_rng(seed)
    x0 = np.array(laws_mod.initial_state(law, P, G), float)
    euler_law = laws_mod.MODULES[law].REF == laws_mod.common.EULER_REF
    out = []
    for k in range(n):
        kind = k % 10
        tilt = 1.2 if kind < 6 else 0.3
        eta = np.r_[rng.uniform(-tilt, tilt, 2), rng.uniform(-np.pi, np.pi)]
        w = rng.uniform(-3, 3, 3)
        eta_d = rng.uniform(-0.5, 0.5, 3)
        eta_dd = rng.uniform(-1, 1, 3)
        if kind == 6:                                  # zero rates, at the reference
            w[:] = 0.0
            eta_d = eta.copy()
            eta_d[:2] = np.clip(eta_d[:2], -1.3, 1.3)
            eta_dd[:] = 0.0
        elif kind == 7:                                # far from the reference: saturation
            eta_d = -eta
            eta_d[:2] = np.clip(eta_d[:2], -1.3, 1.3)
        elif kind == 8 and euler_law:                  # near the ±90° pitch singularity,
            eta[1] = rng.choice([-1, 1]) * (np.pi / 2 - rng.uniform(0.1, 0.2))  # inside the 85° limit
        elif kind == 9:                                # small errors, small rates
            eta_d = eta + rng.normal(scale=0.02, size=3)
            eta_d[:2] = np.clip(eta_d[:2], -1.3, 1.3)
            w *= 0.05
        q = att.euler_to_quaternion(*eta)
        ref = laws_mod.reference(law, eta_d, eta_dd * 0.5)
        full = [*eta_d, *(eta_dd * 0.5), 0.0, 0.0, 0.0] + list(laws_mod.reference("bs_quat", eta_d, eta_dd * 0.5))
        state = x0.copy()
        if state.size:
            state[:-3] = rng.uniform(-0.2, 0.2, state.size - 3)
            state[-3:] *= rng.uniform(0.5, 2.0, 3)
        u1 = P.mass * P.g * rng.uniform(0.5, 1.5)
        wl = rng.uniform(0, P.omega_max, 4)
        if not euler_law:
            full[9:16] = ref
        else:
            full[0:9] = ref
        out.append([*state, *q, *w, *ref, u1, *wl, 1.0 / G.rate_hz, *full])
    f32 = np.array(out, dtype=np.float32).astype(np.float64)  # every path sees float32 inputs
    assert len(f32[0]) == bench.layout(law)["n_in"]
    return f32.tolist()


def ulp_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance in units in the last place of float32 (ordered bit patterns)."""
    ia = np.asarray(a, np.float32).view(np.int32).astype(np.int64)
    ib = np.asarray(b, np.float32).view(np.int32).astype(np.int64)
    ia = np.where(ia < 0, -(ia & 0x7FFFFFFF), ia)
    ib = np.where(ib < 0, -(ib & 0x7FFFFFFF), ib)
    return np.abs(ia - ib)


def _diff(a: np.ndarray, b: np.ndarray, names, ulp: bool = False) -> dict:
    """Per output and overall: max_abs; max_rel over values above 1e-3 of that output's
    range (b is the reference); with ``ulp`` the float32 ulp distance."""
    d = np.abs(a - b)
    rng_ = np.ptp(b, axis=0) if b.shape[0] > 1 else np.abs(b).max(axis=0)
    big = np.abs(b) > 1e-3 * np.maximum(rng_, 1e-30)
    rel = np.where(big, d / np.maximum(np.abs(b), 1e-30), 0.0)
    u = ulp_distance(a, b) if ulp else None
    outs = {}
    for j, name in enumerate(names):
        o = {"max_abs": float(d[:, j].max()), "max_rel": float(rel[:, j].max())}
        if ulp:
            o["max_ulp"] = int(u[:, j].max())
        outs[name] = o
    res = {"max_abs": float(d.max()), "max_rel": float(rel.max())}
    if ulp:
        res["max_ulp"] = int(u.max())
        res["ulp_le_4_fraction"] = float(np.mean(u <= 4))
    worst = int(np.argmax(rel.max(axis=0)))
    res["worst_rel_output"] = names[worst]
    res["outputs"] = outs
    return res


def verify_law(law: str, P, G, n: int = N_DEFAULT, avr: bool = True) -> dict:
    from symquad.codegen import avr as avr_mod
    from symquad.codegen import bench, generate
    from . import compiled
    import tempfile
    from pathlib import Path
    vecs = vectors(law, P, G, n)
    lay = bench.layout(law)
    ns = lay["n_state"]
    step = laws_mod.build_step(law, P, G)
    host = compiled.load(law, P.path, G.path)
    cas, hst, hstatus = [], [], []
    for v in vecs:
        r = step(v[:ns], v[lay["o_meas"]:lay["o_ref"]], v[lay["o_ref"]:lay["o_u1"]], v[lay["o_u1"]],
                 v[lay["o_wl"]:lay["o_dt"]], v[lay["o_dt"]])
        cas.append(np.r_[np.array(r[0]).ravel(), np.array(r[1]).ravel()])
        host.reset()
        if ns:
            host.state = v[:ns]
        host.omega_last = v[lay["o_wl"]:lay["o_dt"]]
        om, st = host.step(v[lay["o_meas"]:lay["o_ref"]], v[lay["o_ref"]:lay["o_u1"]], v[lay["o_u1"]],
                           v[lay["o_dt"]])
        hst.append(np.r_[om, host.state])
        hstatus.append(st)
    cas, hst = np.array(cas), np.array(hst)
    ok = np.array([s <= 1 for s in hstatus])
    names = [f"omega{i + 1}" for i in range(4)] + list(laws_mod.MODULES[law].STATE)
    res = {"n": n, "rejected_by_firmware": int((~ok).sum()),
           "host_vs_casadi": _diff(hst[ok], cas[ok], names)}
    if avr:
        with tempfile.TemporaryDirectory(prefix="symquad-verify-") as d:
            work = Path(d)
            fw = work / "fw"
            generate.generate(fw, P.path, G.path)
            outs = []
            per_elf = max(1, AVR_ARRAY_BYTES // (4 * lay["n_in"]))
            for c in range(0, n, per_elf):
                chunk = vecs[c:c + per_elf]
                sub = work / f"c{c}"
                sub.mkdir()
                elf = bench.build_law_bench(law, fw, sub, chunk, G)
                steps, _ = avr_mod.simulate(elf)
                for s in steps:
                    o = bench.decode(s["out"], ns)
                    outs.append(np.r_[o["omega"], o["state"]])
        a = np.array(outs)
        res["avr_vs_host"] = _diff(a, hst.astype(np.float32).astype(np.float64), names, ulp=True)
    return res


def run(params_path=None, gains_path=None, laws=laws_mod.LAWS, n: int = N_DEFAULT, avr: bool = True) -> dict:
    P = params_mod.load(params_path)
    G = laws_mod.load_gains(gains_path)
    return {"laws": {law: verify_law(law, P, G, n, avr) for law in laws}}
