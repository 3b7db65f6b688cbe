"""Measurements of the estimators' fixed-point backend against its computed bound
(codegen/fixed_estimator.py).

* :func:`sample`: update inputs [state(7), gyro(3), accel(3), dt] over the valid domain (states
  the update writes: |q|² within 1 ± 2·NORM_TOLERANCE, the bias within its bound; every rate of
  the gyro range; the accelerometer inside and outside the gate; 0 < dt ≤ dt_max), in classes:
  hover, the whole envelope, the gate's edges and closed gate, long dt with the increment clamps.
* :func:`exact`: the estimator's kernel IR evaluated in float64 on the same float32 inputs (the
  "exact" of the bound; its own error, ~1e-16 relative, is far below it), the gate too.
* :func:`build_host` / :func:`host_run`: the generated ``symquad_<est>_update`` of a rendered
  tree built for the host (optionally with sanitizers) and run through a small C driver.
* :func:`measure`: the measured max |q_fixed − q_exact| (Euclidean), bias and rate errors and the
  dequantised |q|² of the outputs over n vectors, against the bound.
"""
from __future__ import annotations

import ctypes
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from symquad import estimators as est_mod
from symquad import params as params_mod
from symquad.laws import gains as gains_mod

from . import estimator_c, fixed_estimator, generate

N_IN = 7 + 3 + 3 + 1
N_OUT = 4 + 3 + 1 + 7 + 1     # q, omega, status, state, gate (status bit)


def sample(name: str, n: int, seed: int, P, G) -> np.ndarray:
    """n × 14 float32 update inputs of the valid domain (module docstring)."""
    L = generate.LIMITS
    Ge = est_mod.estimator_gains(name, P, G)
    g = float(P.g)
    lo, hi = Ge["accel_gate"]
    rng = np.random.default_rng(seed)
    cls = rng.integers(0, 5, n)
    q = rng.normal(size=(n, 4))
    # hover: near level
    lev = cls == 0
    q[lev] = np.c_[np.ones(lev.sum()) * 8, rng.normal(size=(lev.sum(), 3))]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    t = 2 * est_mod.common.NORM_TOLERANCE * 0.9
    q *= np.sqrt(1 + rng.uniform(-t, t, (n, 1)))
    b = rng.uniform(-1, 1, (n, 3)) * Ge["bias_max"] * 0.9999
    w = rng.uniform(-1, 1, (n, 3)) * L["rate_max"] * 0.9999
    w[lev] *= 0.02
    b[lev] *= 0.1
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    norm = rng.uniform(lo * 1.0001, hi * 0.9999, n) * g
    norm[lev] = g * rng.uniform(0.9, 1.1, lev.sum())
    d[lev] = np.c_[rng.normal(scale=0.1, size=(lev.sum(), 2)), np.ones(lev.sum())]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    edge = cls == 2        # the gate's edges, free fall, beyond the range (component >= hi g)
    k = rng.integers(0, 5, edge.sum())
    norm[edge] = np.choose(k, [lo * g * 1.00001, hi * g * 0.99999, lo * g * 0.9, hi * g * 1.2, 8 * g])
    d[edge & (rng.random(n) < 0.3)] = [0, 0, 1]
    a = d * norm[:, None]
    a[edge & (rng.random(n) < 0.1)] = 0.0
    dt = np.where(rng.random(n) < 0.5, 1.0 / G.rate_hz, rng.uniform(1e-6, L["dt_max"], n))
    dt[cls == 3] = L["dt_max"] * rng.uniform(0.5, 1.0, (cls == 3).sum())     # the clamps act
    X = np.c_[q, b, w, a, dt].astype(np.float32)
    return X


def exact(name: str, P, G, X: np.ndarray) -> dict:
    """The kernel IR in float64 on X: {"x_next": n × 7, "omega": n × 3, "n": n, "gate": n}."""
    k = estimator_c.kernel(name, P, G)
    X = X.astype(np.float64)
    cols = {0: X[:, 0:7], 1: X[:, 7:10], 2: X[:, 10:13], 3: X[:, 13:14]}
    w: dict[int, np.ndarray] = {}
    outs = {nm: np.zeros((X.shape[0], m)) for nm, m in k.outputs}

    def v(a):
        return np.float64(a.value) if a.is_const() else w[a.value]

    for ins in k.body:
        op = ins.op
        if op == "input":
            w[ins.out] = cols[ins.args[0]][:, ins.args[1]]
            continue
        if op == "output":
            outs[k.outputs[ins.out[0]][0]][:, ins.out[1]] = v(ins.args[0])
            continue
        a = [v(x) for x in ins.args]
        if op == "add":
            r = a[0] + a[1]
        elif op == "sub":
            r = a[0] - a[1]
        elif op in ("mul", "mulpow2"):
            r = a[0] * a[1]
        elif op == "sq":
            r = a[0] * a[0]
        elif op == "fmax":
            r = np.maximum(a[0], a[1])
        elif op == "clamp_abs":
            r = np.clip(a[0], -a[1], a[1])
        elif op == "select_flag":
            r = np.where(a[0] != 0, a[1], 0.0)
        elif op == "lt":
            r = (a[0] < a[1]).astype(np.float64)
        elif op == "and":
            r = ((a[0] != 0) & (a[1] != 0)).astype(np.float64)
        elif op == "sqrt":
            r = np.sqrt(a[0])
        elif op == "inv":
            r = 1.0 / a[0]
        elif op == "div":
            r = a[0] / a[1]
        elif op == "assign":
            r = a[0]
        else:
            raise ValueError(f"exact: operation {op!r}")
        w[ins.out] = np.broadcast_to(r, (X.shape[0],)).astype(np.float64)
    return {"x_next": outs["x_next"], "omega": outs["omega"], "n": outs["n"][:, 0], "gate": outs["gate"][:, 0]}


def driver_source(name: str) -> str:
    return f"""\
#include <stdint.h>
#include <string.h>
#include "symquad.h"
/* each vector: a fresh state set to x[0..6], one update; out: q, omega, status, state */
int symquad_fxe_run(int n, const float *X, float *Y)
{{
  int v;
  uint8_t i;
  for (v = 0; v < n; ++v) {{
    const float *x = X + (long)v * {N_IN};
    float *y = Y + (long)v * {N_OUT};
    symquad_{name}_state s;
    symquad_imu imu;
    symquad_meas m;
    int st;
    for (i = 0; i < 7; ++i) s.x[i] = x[i];
    for (i = 0; i < 3; ++i) {{ imu.gyro[i] = x[7 + i]; imu.accel[i] = x[10 + i]; }}
    memset(&m, 0, sizeof m);
    st = symquad_{name}_update(&s, &imu, x[13], &m);
    for (i = 0; i < 4; ++i) y[i] = m.q[i];
    for (i = 0; i < 3; ++i) y[4 + i] = m.omega[i];
    y[7] = (float)st;
    for (i = 0; i < 7; ++i) y[8 + i] = s.x[i];
    y[15] = 0.0f;
  }}
  return n;
}}
"""


def _write_sources(files: dict[str, str], name: str, work: Path) -> list[Path]:
    work = Path(work)
    srcs = generate.library_sources(files)
    for fn, text in srcs.items():
        (work / fn).write_text(text)
    (work / "fxe_driver.c").write_text(driver_source(name))
    return [work / f"symquad_{name}.c", work / "fxe_driver.c"]


def build_host(files: dict[str, str], name: str, work: Path, extra_flags=()) -> ctypes.CDLL:
    from symquad import compiled
    c = _write_sources(files, name, work)
    so = Path(work) / f"fxe_{name}.so"
    tgt = compiled.host_target()
    r = subprocess.run([tgt.cc, *compiled.host_cflags(), *extra_flags, "-I", str(work), "-o", str(so),
                        *map(str, c), "-lm"], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"host build failed:\n{r.stderr}")
    lib = ctypes.CDLL(str(so))
    lib.symquad_fxe_run.restype = ctypes.c_int
    return lib


def build_host_exe(files: dict[str, str], name: str, work: Path, extra_flags=()) -> Path:
    """A host program (sanitizers: a trap ends it, not the caller): argv[1] n × 14 float32 in,
    argv[2] n × 16 float32 out."""
    from symquad import compiled
    c = _write_sources(files, name, work)
    main = Path(work) / "fxe_main.c"
    main.write_text(f"""\
#include <stdio.h>
#include <stdlib.h>
int symquad_fxe_run(int n, const float *X, float *Y);
int main(int argc, char **argv)
{{
  FILE *f, *g;
  long n;
  float *X, *Y;
  if (argc < 3 || !(f = fopen(argv[1], "rb"))) return 2;
  fseek(f, 0, SEEK_END);
  n = ftell(f) / (long)sizeof(float) / {N_IN};
  fseek(f, 0, SEEK_SET);
  X = malloc((size_t)n * {N_IN} * sizeof(float));
  Y = malloc((size_t)n * {N_OUT} * sizeof(float));
  if (fread(X, sizeof(float), (size_t)n * {N_IN}, f) != (size_t)n * {N_IN}) return 2;
  fclose(f);
  symquad_fxe_run((int)n, X, Y);
  g = fopen(argv[2], "wb");
  fwrite(Y, sizeof(float), (size_t)n * {N_OUT}, g);
  fclose(g);
  return 0;
}}
""")
    exe = Path(work) / f"fxe_{name}"
    tgt = compiled.host_target()
    flags = [f for f in compiled.host_cflags() if f not in ("-shared", "-fPIC")]
    r = subprocess.run([tgt.cc, *flags, *extra_flags, "-I", str(work), "-o", str(exe), *map(str, c + [main]), "-lm"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"host build failed:\n{r.stderr}")
    return exe


def exe_run(exe: Path, X: np.ndarray, work: Path):
    fin, fout = Path(work) / "in.bin", Path(work) / "out.bin"
    np.ascontiguousarray(X, np.float32).tofile(fin)
    r = subprocess.run([str(exe), str(fin), str(fout)], capture_output=True, text=True)
    if r.returncode != 0:
        return None, r
    return np.fromfile(fout, np.float32).reshape(-1, N_OUT), r


def host_run(lib: ctypes.CDLL, X: np.ndarray) -> np.ndarray:
    X = np.ascontiguousarray(X, np.float32)
    Y = np.zeros((X.shape[0], N_OUT), np.float32)
    lib.symquad_fxe_run(ctypes.c_int(X.shape[0]), X.ctypes.data_as(ctypes.c_void_p),
                        Y.ctypes.data_as(ctypes.c_void_p))
    return Y


def corrupt(X: np.ndarray, seed: int) -> np.ndarray:
    """A copy of X with a third of the vectors broken the ways the update must reject or repair:
    NaN, ±inf, huge values anywhere, rates beyond the gyro range, accelerometer beyond its
    reading limit, q of norm 0, 0.5, 2 or huge, |q_i| just above the box, dt ≤ 0 or beyond dt_max."""
    rng = np.random.default_rng(seed)
    Y = X.copy()
    idx = np.flatnonzero(rng.random(Y.shape[0]) < 1 / 3)
    col = rng.integers(0, N_IN, idx.size)
    vals = np.array([np.nan, np.inf, -np.inf, 1e30, -1e30, 0.0, 35.0, -1e7], np.float32)
    Y[idx, col] = vals[rng.integers(0, vals.size, idx.size)]
    k2 = idx[rng.random(idx.size) < 0.3]
    with np.errstate(over="ignore", invalid="ignore"):
        Y[k2, 0:4] *= rng.choice(np.array([0.0, 0.5, 1.0102, 2.0, 1e19], np.float32), (k2.size, 1))
    k3 = idx[rng.random(idx.size) < 0.2]
    Y[k3, 13] = rng.choice(np.array([0.0, -1e-3, 0.2, 1e9], np.float32), k3.size)
    return Y


def measure(name: str, n: int = 1_000_000, seed: int = 23, params=None, gains=None) -> dict:
    """Measured errors of the fixed update against the exact one on n valid vectors
    (:func:`sample`), where the fixed and the exact gate agree, and the bound."""
    P = params_mod.load(params)
    G = gains_mod.load(gains).with_backend("fixed")
    files = generate.render(P, G, budget=False)
    fe = fixed_estimator.fixed_estimator(name, P, G, generate.LIMITS)
    res = {"q": 0.0, "bias": 0.0, "omega": 0.0, "norm2": 0.0, "gate_differs": 0, "statuses": set(),
           "accel_skipped": 0, "rejected": 0}
    with tempfile.TemporaryDirectory(prefix="symquad-fxe-") as d:
        lib = build_host(files, name, Path(d))
        chunk = 200_000
        for c in range(0, n, chunk):
            X = sample(name, min(chunk, n - c), seed + c, P, G)
            Y = host_run(lib, X).astype(np.float64)
            st = Y[:, 7].astype(int)
            ex = exact(name, P, G, X)
            res["statuses"] |= set(np.unique(st).tolist())
            ok = (st & ~1) == 0
            res["rejected"] += int((~ok).sum())
            gate_fx = (st & 1) == 0
            same = ok & (gate_fx == (ex["gate"] != 0))
            res["gate_differs"] += int((ok & ~same).sum())
            res["accel_skipped"] += int((ok & ~gate_fx).sum())
            dq = np.linalg.norm(Y[same, 0:4] - ex["x_next"][same, 0:4], axis=1)
            res["q"] = max(res["q"], float(dq.max()))
            res["bias"] = max(res["bias"], float(np.abs(Y[same, 12:15] - ex["x_next"][same, 4:7]).max()))
            res["omega"] = max(res["omega"], float(np.abs(Y[same, 4:7] - ex["omega"][same]).max()))
            q2 = (Y[ok, 0:4] ** 2).sum(axis=1)
            res["norm2"] = max(res["norm2"], float(np.abs(q2 - 1).max()))
    res["statuses"] = sorted(res["statuses"])
    b = {"q": fe.q_bound(), "bias": fe.bias_bound(), "omega": fe.omega_bound(), "norm2": fe.norm2_bound()}
    return {"estimator": name, "vectors": n, "measured": res, "bound": b,
            "ratio": {k: res[k] / b[k] for k in b}}


def avr_run(files: dict[str, str], name: str, X: np.ndarray, work: Path) -> tuple[np.ndarray, list[int]]:
    """The driver of :func:`host_run` on the ATmega2560 (simavr), the vectors as float32 bit
    patterns (NaN and ±inf included): n × 16 outputs and the cycles of each vector."""
    from . import avr
    work = Path(work)
    c = _write_sources(files, name, work)
    n = X.shape[0]
    bits = np.ascontiguousarray(X, np.float32).view(np.uint32)
    rows = ",\n".join("{" + ", ".join(f"0x{int(a):08x}UL" for a in row) + "}" for row in bits)
    (work / "fxe_avr.c").write_text(f"""\
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <string.h>
int symquad_fxe_run(int n, const float *X, float *Y);
static const uint32_t V[{n}][{N_IN}] PROGMEM = {{
{rows}
}};
volatile float bench_out[{N_OUT}];
int main(void)
{{
  uint16_t v;
  uint8_t i;
  for (v = 0; v < {n}U; ++v) {{
    float x[{N_IN}], y[{N_OUT}];
    memcpy_P(x, V[v], sizeof x);
    GPIOR0 = 1;
    symquad_fxe_run(1, x, y);
    GPIOR0 = 2;
    for (i = 0; i < {N_OUT}; ++i) bench_out[i] = y[i];
    GPIOR0 = 3;
  }}
  cli();
  sleep_enable();
  sleep_cpu();
  return 0;
}}
""")
    elf = work / "fxe_avr.elf"
    avr.compile_elf([work / "fxe_avr.c", *c], elf, include=[work])
    steps, _ = avr.simulate(elf)
    out = np.frombuffer(b"".join(s["out"] for s in steps), "<f4").reshape(-1, N_OUT)
    return out.copy(), [s["cycles"] for s in steps]


def drift(name: str, steps: int = 100_000, seed: int = 13, params=None, gains=None) -> dict:
    """The accumulated difference in practice: the same noisy motion (gyro and accelerometer, the
    gate opening and closing) through the compiled float32 and fixed updates, from the same
    start: the largest angle between the two estimates (rad), split into tilt (the gravity
    direction R(q)ᵀ ẑ) and the whole rotation, and the fixed outputs' largest ||q|² − 1|."""
    import math
    from symquad import compiled
    P = params_mod.load(params)
    G = gains_mod.load(gains)
    ests = {b: compiled.load_estimator(name, P, G.with_backend(b)) for b in ("float", "fixed")}
    rng = np.random.default_rng(seed)
    dt = 1.0 / G.rate_hz
    worst = {"angle": 0.0, "tilt": 0.0, "norm2": 0.0}
    for k in range(steps):
        t = k * dt
        gyro = np.array([3 * math.sin(0.7 * t), 2 * math.cos(1.3 * t), 5 * math.sin(0.2 * t)]) + rng.normal(0, 0.05, 3)
        accel = np.array([0, 0, float(P.g)]) * (1 + 0.8 * math.sin(0.05 * t)) + rng.normal(0, 0.5, 3)
        qa, _, _ = ests["float"].update(gyro, accel, dt)
        qb, _, _ = ests["fixed"].update(gyro, accel, dt)
        d = min(1.0, abs(float(np.dot(qa, qb))) / (np.linalg.norm(qa) * np.linalg.norm(qb)))
        worst["angle"] = max(worst["angle"], 2 * math.acos(d))
        za = np.array([2 * (qa[1] * qa[3] - qa[0] * qa[2]), 2 * (qa[0] * qa[1] + qa[2] * qa[3]),
                       1 - 2 * (qa[1] ** 2 + qa[2] ** 2)])
        zb = np.array([2 * (qb[1] * qb[3] - qb[0] * qb[2]), 2 * (qb[0] * qb[1] + qb[2] * qb[3]),
                       1 - 2 * (qb[1] ** 2 + qb[2] ** 2)])
        c = float(np.dot(za, zb) / (np.linalg.norm(za) * np.linalg.norm(zb)))
        worst["tilt"] = max(worst["tilt"], math.acos(max(-1.0, min(1.0, c))))
        worst["norm2"] = max(worst["norm2"], abs(float(np.dot(qb, qb)) - 1))
    return {"steps": steps, "seconds": steps * dt, **worst}
