"""Measurements of the fixed-point backend against its computed bound (codegen/fixedpoint.py).

* :func:`sample`: valid step inputs of a law drawn over the declared domain (the box the input
  checks accept), in classes that reach the rotors' unclipped range (where the error shows):
  the whole box, small attitude and rate errors around a reference (hover), and a near-slab
  class scaled so that a rotor's Ω² lies near 0 (where √ amplifies an error most).
* :func:`exact_omega`: the law's kernel IR evaluated in float64 on the same float32 inputs
  (the "exact" of the bound; its own error, ≤ 1e-15 relative on Ω², is far below the bound).
* :func:`host_run`: the generated step (the library C of a rendered tree) built for the host
  (optionally with sanitizers) and run on the vectors through a small C driver: Ω and status.
* :func:`avr_run`: the same driver on the ATmega2560 in simavr (host ↔ AVR identity).
"""
from __future__ import annotations

import ctypes
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from symquad import params as params_mod
from symquad.laws import gains as gains_mod
from symquad.laws import registry

from . import generate

N_IN = 7 + 7 + 1 + 4 + 1       # meas, ref (quat kind), U1, omega_last, dt


def state_len(law: str) -> int:
    """The floats of the law's state vector s->x after the 20 inputs of a vector (the rule
    centres as stored, the other adaptive states, the centres' scale): 0 for a law without."""
    from symquad import laws as laws_mod
    n = laws_mod.MODULES[law].N_STATE
    return n + (1 if n and registry.get(law).scaled else 0)


def n_in(law: str) -> int:
    return N_IN + state_len(law)


def sample_state(law: str, n: int, rng, P, G=None) -> np.ndarray:
    """n states s->x the step's state check accepts, over its whole box: each adaptive state
    uniform in its projection box, the centres' scale in [1/2, 1], every stored centre x with
    |scale·x| within the centres' bound (x = η/scale, η uniform in the box, one vector in eight
    at the initial estimates)."""
    from symquad import laws as laws_mod
    G = G if G is not None else gains_mod.load()
    nx = state_len(law)
    X = np.zeros((n, nx))
    box = [(off, m, lo + (hi - lo) * 1e-6, hi - (hi - lo) * 1e-6)      # inside after float32 rounding
           for off, m, lo, hi in laws_mod.state_bounds(law, P, G)]
    for off, m, lo, hi in box:
        X[:, off:off + m] = rng.uniform(lo, hi, (n, m))
    if registry.get(law).scaled:
        s = rng.uniform(0.5, 1.0, n)
        nc = laws_mod.MODULES[law].N_STATE
        lk = generate.law_kernel(law, P, G)
        cs = lk.centres
        X[:, cs] = X[:, cs] * (1 - 1e-5) / s[:, None]      # |scale x| within the bound
        X[:, nc] = s
        init = rng.random(n) < 1 / 8                       # the initial centres and scale
        X[np.ix_(init, cs)] = 0.0
        X[init, nc] = 1.0
    return X


def sample(law: str, n: int, seed: int, P, G=None) -> np.ndarray:
    """n × :func:`n_in` float32 inputs [meas(7), ref(7), U1, omega_last(4), dt, the state s->x
    (:func:`sample_state`)] the step accepts."""
    if registry.get(law).ref_kind != "quat":
        raise ValueError(f"{law}: sampling of the quaternion laws only")
    L = generate.LIMITS
    rng = np.random.default_rng(seed)
    out = np.zeros((n, n_in(law)), np.float64)
    cls = rng.integers(0, 3, n)

    def quats(m, spread):
        base = rng.normal(size=(m, 4))
        base /= np.linalg.norm(base, axis=1, keepdims=True)
        return base, spread

    # reference attitude anywhere, norm within the check's limits
    qd = rng.normal(size=(n, 4))
    qd /= np.linalg.norm(qd, axis=1, keepdims=True)
    nrm_lo, nrm_hi = np.sqrt(L["quat_norm2_min"]) * 1.001, np.sqrt(L["quat_norm2_max"]) * 0.999
    q = np.where((cls == 0)[:, None], rng.normal(size=(n, 4)), qd + rng.normal(size=(n, 4)) * 10.0 **
                 rng.uniform(-7, -2, (n, 1)))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= rng.uniform(nrm_lo, nrm_hi, (n, 1))
    qd *= rng.uniform(nrm_lo, nrm_hi, (n, 1))
    wd = rng.uniform(-L["ref_rate_max"], L["ref_rate_max"], (n, 3)) * np.where(cls[:, None] == 0, 1.0, 0.1)
    w = np.where((cls == 0)[:, None], rng.uniform(-L["rate_max"], L["rate_max"], (n, 3)),
                 wd + rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-7, -1, (n, 1)))
    w = np.clip(w, -L["rate_max"] * 0.9999, L["rate_max"] * 0.9999)
    U1 = rng.uniform(0, float(P.thrust_total) * 0.9999, n)
    U1 = np.where(cls == 2, rng.uniform(0, 1e-3, n) * float(P.thrust_total), U1)   # Ω² near 0
    ol = rng.uniform(0, float(P.omega_max) * 0.9999, (n, 4))
    dt = rng.uniform(1e-4, L["dt_max"], n)
    out[:, 0:4], out[:, 4:7], out[:, 7:11], out[:, 11:14] = q, w, qd, wd
    out[:, 14], out[:, 15:19], out[:, 19] = U1, ol, dt
    if state_len(law):
        out[:, N_IN:] = sample_state(law, n, rng, P, G)
    return out.astype(np.float32)


def exact_rules(lk, state: np.ndarray, fz_x: dict[int, np.ndarray]) -> np.ndarray:
    """f̂ (n × bases) of the law's rule bases in float64: Σₖ (scale·xₖ) µᵢ(x1) νⱼ(x2) over the
    nine rules, fuzzy.memberships' partition form (the exact estimate of the error bound,
    fixedpoint.RuleIsland.fhat_error)."""
    from . import fuzzy_rules
    _, per_base = fuzzy_rules.rule_inputs(lk)
    distinct = fuzzy_rules.rule_inputs(lk)[0]
    scale = state[:, lk.scale]
    out = np.zeros((state.shape[0], len(lk.bases)))
    for b, rb in enumerate(lk.bases):
        za, zb, zc, zd = rb.fuzzy["Z"]
        mus = []
        for u in per_base[b]:
            x = fz_x[distinct[u][0]]
            mn = np.minimum(np.maximum((zb - x) * (1.0 / (zb - za)), 0.0), 1.0)
            mp = np.minimum(np.maximum((x - zc) * (1.0 / (zd - zc)), 0.0), 1.0)
            mus.append([mn, 1.0 - mn - mp, mp])
        f = np.zeros(state.shape[0])
        for i in range(3):
            for j in range(3):
                f += state[:, rb.offset + 3 * i + j] * mus[0][i] * mus[1][j]
        out[:, b] = scale * f
    return out


def exact_omega(law: str, P, G, X: np.ndarray) -> np.ndarray:
    """Ω (n × 4) of the law's kernel IR evaluated in float64 on the inputs X (:func:`sample`),
    the rule bases' estimates (:func:`exact_rules`) in float64 too."""
    lk = generate.law_kernel(law, P, G)
    X = X.astype(np.float64)
    cols = {0: X[:, N_IN:], 1: X[:, 0:7], 2: X[:, 7:14], 3: X[:, 14:15], 4: X[:, 15:19], 5: X[:, 19:20]}
    names_out = [nm for nm, _ in lk.kernel.outputs]
    xo = names_out.index("fz_x") if lk.bases else None
    fz_x: dict[int, np.ndarray] = {}
    w: dict[int, np.ndarray] = {}
    out = np.zeros((X.shape[0], 4))

    def v(a):
        return np.float64(a.value) if a.is_const() else w[a.value]

    for pos, ins in enumerate(lk.body):
        if lk.bases and pos == len(lk.early):
            cols[[nm for nm, _ in lk.kernel.inputs].index("fz_fhat")] = exact_rules(lk, cols[0], fz_x)
        op = ins.op
        if op == "input":
            w[ins.out] = cols[ins.args[0]][:, ins.args[1]]
        elif op == "output":
            if ins.out[0] == 0:
                out[:, ins.out[1]] = v(ins.args[0])
            elif ins.out[0] == xo:
                fz_x[ins.out[1]] = v(ins.args[0])
        elif op == "neg":
            w[ins.out] = -v(ins.args[0])
        elif op == "zero_unless":
            w[ins.out] = np.where(v(ins.args[1]) == 0, v(ins.args[0]), 0.0)
        elif op == "add":
            w[ins.out] = v(ins.args[0]) + v(ins.args[1])
        elif op == "sub":
            w[ins.out] = v(ins.args[0]) - v(ins.args[1])
        elif op in ("mul", "mulpow2"):
            w[ins.out] = v(ins.args[0]) * v(ins.args[1])
        elif op == "assign":
            w[ins.out] = v(ins.args[0])
        elif op == "fmax":
            w[ins.out] = np.maximum(v(ins.args[0]), v(ins.args[1]))
        elif op == "fmin":
            w[ins.out] = np.minimum(v(ins.args[0]), v(ins.args[1]))
        elif op == "sqrt":
            w[ins.out] = np.sqrt(v(ins.args[0]))
        elif op == "lt":
            w[ins.out] = (v(ins.args[0]) < v(ins.args[1])).astype(np.float64)
        else:
            raise ValueError(f"exact_omega: {op}")
    return out



def step_one_c(law: str) -> str:
    """C: one step of the law on a vector x (:func:`sample`'s layout) from a fresh state with
    x's omega_last (and x's adaptive state); FIXED_MARK(k) around the step (the AVR driver's
    GPIOR0 markers)."""
    nx = state_len(law)
    set_x = f"\n  for (i = 0; i < {nx}; ++i) s.x[i] = x[{N_IN} + i];" if nx else ""
    return f"""\
#ifndef FIXED_MARK
#define FIXED_MARK(k)
#endif
static int symquad_fixed_step1(const float *x, float *om)
{{
  symquad_{law}_state s;
  symquad_meas m;
  symquad_ref r;
  uint8_t i;
  int st;
  memset(&r, 0, sizeof r);
  symquad_{law}_init(&s);
  for (i = 0; i < 4; ++i) m.q[i] = x[i];
  for (i = 0; i < 3; ++i) m.omega[i] = x[4 + i];
  for (i = 0; i < 4; ++i) r.q[i] = x[7 + i];
  for (i = 0; i < 3; ++i) r.omega[i] = x[11 + i];
  r.thrust = x[14];
  for (i = 0; i < 4; ++i) s.omega_last[i] = x[15 + i];{set_x}
  FIXED_MARK(1);
  st = symquad_{law}_step(&s, &m, &r, x[19], om);
  FIXED_MARK(2);
  return st;
}}
"""


def driver_source(law: str) -> str:
    """C: run(n, X, omega, status): :func:`step_one_c` on each vector."""
    return f"""\
#include <stdint.h>
#include <string.h>
#include "symquad.h"
{step_one_c(law)}
int symquad_fixed_run(int n, const float *X, float *omega, int *status)
{{
  int v;
  for (v = 0; v < n; ++v) status[v] = symquad_fixed_step1(X + (long)v * {n_in(law)}, omega + 4 * v);
  return n;
}}
"""


def render(backend: str, params=None, gains=None) -> dict[str, str]:
    P = params_mod.load(params)
    G = gains_mod.load(gains).with_backend(backend)
    return generate.render(P, G, budget=False)


def build_host(files: dict[str, str], law: str, work: Path, extra_flags=()) -> ctypes.CDLL:
    """The law's step and symquad_io.c of a rendered tree plus the driver, as a shared library."""
    from symquad import compiled
    srcs = generate.library_sources(files)
    work = Path(work)
    for name in srcs:
        (work / name).write_text(srcs[name])
    (work / "fixed_driver.c").write_text(driver_source(law))
    c = [work / "symquad_io.c", work / f"symquad_{law}.c", work / "fixed_driver.c"]
    so = work / f"fixed_{law}.so"
    tgt = compiled.host_target()
    cmd = [tgt.cc, *compiled.host_cflags(), *extra_flags, "-I", str(work), "-o", str(so), *map(str, c), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"host build failed:\n{r.stderr}")
    lib = ctypes.CDLL(str(so))
    lib.symquad_fixed_run.restype = ctypes.c_int
    return lib


def host_run(lib: ctypes.CDLL, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    X = np.ascontiguousarray(X, np.float32)
    n = X.shape[0]
    om = np.zeros((n, 4), np.float32)
    st = np.zeros(n, np.int32)
    lib.symquad_fixed_run(ctypes.c_int(n), X.ctypes.data_as(ctypes.c_void_p),
                          om.ctypes.data_as(ctypes.c_void_p), st.ctypes.data_as(ctypes.c_void_p))
    return om, st


def avr_run(files: dict[str, str], law: str, X: np.ndarray, work: Path) -> tuple[np.ndarray, np.ndarray]:
    """The same step on the ATmega2560 (simavr): Ω (float32 bits) and status per vector."""
    from . import avr
    work = Path(work)
    srcs = generate.library_sources(files)
    for name in srcs:
        (work / name).write_text(srcs[name])
    n = X.shape[0]
    bits = np.ascontiguousarray(X, np.float32).view(np.uint32)
    rows = ",\n".join("{" + ", ".join(f"0x{int(a):08x}UL" for a in row) + "}" for row in bits)
    (work / "avr_driver.c").write_text(f"""\
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <string.h>
#include "symquad.h"
#define FIXED_MARK(k) (GPIOR0 = (k))
{step_one_c(law)}
static const uint32_t V[{n}][{n_in(law)}] PROGMEM = {{   /* the float32 bit patterns */
{rows}
}};
volatile float bench_out[5];
int main(void)
{{
  uint16_t v;
  uint8_t i;
  for (v = 0; v < {n}U; ++v) {{
    float x[{n_in(law)}], om[4];
    int st;
    memcpy_P(x, V[v], sizeof x);
    st = symquad_fixed_step1(x, om);
    for (i = 0; i < 4; ++i) bench_out[i] = om[i];
    bench_out[4] = (float)st;
    GPIOR0 = 3;
  }}
  cli();
  sleep_enable();
  sleep_cpu();
  return 0;
}}
""")
    elf = work / "fixed_avr.elf"
    avr.compile_elf([work / "avr_driver.c", work / "symquad_io.c", work / f"symquad_{law}.c"], elf,
                    include=[work])
    steps, _ = avr.simulate(elf)
    out = np.frombuffer(b"".join(s["out"] for s in steps), "<f4").reshape(-1, 5)
    return out[:, :4].copy(), out[:, 4].astype(np.int32), [s["cycles"] for s in steps]


def measure(law: str, n: int = 1_000_000, seed: int = 23, params=None, gains=None,
            backend: str = "fixed") -> dict:
    """Measured max |Ω − Ω_exact| over n sampled valid vectors against the computed bound of the
    backend (fixed: codegen/fixedpoint.py's; float: fixedpoint.float32_bound, the same analysis
    for the float32 kernel)."""
    from . import fixedpoint, intervals
    P = params_mod.load(params)
    G = gains_mod.load(gains).with_backend(backend)
    files = generate.render(P, G, budget=False)
    lk = generate.law_kernel(law, P, G)
    kind = registry.get(law).ref_kind
    if backend == "fixed":
        bounds = fixedpoint.law_bound(law, lk, P, G, generate.LIMITS, kind).omega_bounds()
    elif lk.bases:
        bounds = [float("nan")] * 4      # float32_bound has no form of the rule bases' C
    else:
        bounds = fixedpoint.float32_bound(lk, intervals.step_domain(law, P, G, generate.LIMITS, 7, kind),
                                          intervals.step_bilinear(kind, generate.LIMITS))
    with tempfile.TemporaryDirectory(prefix="symquad-fixed-") as d:
        lib = build_host(files, law, Path(d))
        errs = np.zeros(4)
        chunk = 200_000
        statuses = set()
        for c in range(0, n, chunk):
            X = sample(law, min(chunk, n - c), seed + c, P)
            om, st = host_run(lib, X)
            statuses |= set(np.unique(st).tolist())
            ok = st <= 1
            ex = exact_omega(law, P, G, X[ok])
            errs = np.maximum(errs, np.abs(om[ok].astype(np.float64) - ex).max(axis=0))
    b = bounds
    return {"law": law, "backend": backend, "vectors": n, "measured_max_rad_s": errs.tolist(), "bound_rad_s": b,
            "ratio": [float(e / bb) for e, bb in zip(errs, b)], "statuses": sorted(statuses)}


def build_host_exe(files: dict[str, str], law: str, work: Path, extra_flags=()) -> Path:
    """A host program (for sanitizers: a trap ends it, not the caller): reads n × 20 float32
    vectors from argv[1], writes Ω (n × 4 float32) and status (n int32) to argv[2]."""
    from symquad import compiled
    work = Path(work)
    srcs = generate.library_sources(files)
    for name in srcs:
        (work / name).write_text(srcs[name])
    (work / "fixed_driver.c").write_text(driver_source(law))
    (work / "fixed_main.c").write_text(f"""\
#include <stdio.h>
#include <stdlib.h>
int symquad_fixed_run(int n, const float *X, float *omega, int *status);
int main(int argc, char **argv)
{{
  FILE *f = fopen(argv[1], "rb"), *g;
  long n;
  float *X, *om;
  int *st;
  if (!f || argc < 3) return 2;
  fseek(f, 0, SEEK_END);
  n = ftell(f) / (long)sizeof(float) / {n_in(law)};
  fseek(f, 0, SEEK_SET);
  X = malloc((size_t)n * {n_in(law)} * sizeof(float));
  om = malloc((size_t)n * 4 * sizeof(float));
  st = malloc((size_t)n * sizeof(int));
  if (fread(X, sizeof(float), (size_t)n * {n_in(law)}, f) != (size_t)n * {n_in(law)}) return 2;
  fclose(f);
  symquad_fixed_run((int)n, X, om, st);
  g = fopen(argv[2], "wb");
  fwrite(om, sizeof(float), (size_t)n * 4, g);
  fwrite(st, sizeof(int), (size_t)n, g);
  fclose(g);
  return 0;
}}
""")
    exe = work / f"fixed_{law}"
    tgt = compiled.host_target()
    c = [work / "symquad_io.c", work / f"symquad_{law}.c", work / "fixed_driver.c", work / "fixed_main.c"]
    flags = [f for f in compiled.host_cflags() if f not in ("-shared", "-fPIC")]
    r = subprocess.run([tgt.cc, *flags, *extra_flags, "-I", str(work), "-o", str(exe), *map(str, c), "-lm"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"host build failed:\n{r.stderr}")
    return exe


def corrupt(X: np.ndarray, seed: int) -> np.ndarray:
    """A copy of X with a third of the vectors broken the ways the step must reject: NaN and
    ±inf anywhere, rates beyond the gyro range, quaternions of norm 0, 0.5, 2 or huge, dt ≤ 0
    or beyond dt_max, a negative or huge thrust, an omega_last outside [0, Ω_max]."""
    rng = np.random.default_rng(seed)
    Y = X.copy()
    n = Y.shape[0]
    bad = rng.random(n) < 1 / 3
    idx = np.flatnonzero(bad)
    col = rng.integers(0, N_IN, idx.size)
    kind = rng.integers(0, 6, idx.size)
    vals = np.array([np.nan, np.inf, -np.inf, 1e30, -1e30, 0.0], np.float32)
    Y[idx, col] = vals[kind]
    k2 = idx[rng.random(idx.size) < 0.3]
    with np.errstate(over="ignore", invalid="ignore"):
        Y[k2, 0:4] *= rng.choice(np.array([0.0, 0.5, 2.0, 1e19], np.float32), (k2.size, 1))
    k3 = idx[rng.random(idx.size) < 0.2]
    Y[k3, 4] = rng.choice(np.array([35.0, -40.0, 1e6], np.float32), k3.size)
    k4 = idx[rng.random(idx.size) < 0.2]
    Y[k4, 19] = rng.choice(np.array([0.0, -1e-3, 0.2, 1e9], np.float32), k4.size)
    k5 = idx[rng.random(idx.size) < 0.2]
    Y[k5, 15] = rng.choice(np.array([-1.0, 1e4], np.float32), k5.size)
    return Y


def exe_run(exe: Path, X: np.ndarray, work: Path) -> tuple[np.ndarray, np.ndarray, subprocess.CompletedProcess]:
    work = Path(work)
    fin, fout = work / "in.bin", work / "out.bin"
    np.ascontiguousarray(X, np.float32).tofile(fin)
    r = subprocess.run([str(exe), str(fin), str(fout)], capture_output=True, text=True)
    if r.returncode != 0:
        return None, None, r
    raw = fout.read_bytes()
    n = X.shape[0]
    om = np.frombuffer(raw[:16 * n], np.float32).reshape(n, 4)
    st = np.frombuffer(raw[16 * n:], np.int32)
    return om, st, r
