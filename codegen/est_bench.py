"""The estimators on the AVR: ``symquad bench --target avr`` (cycles per update, max and per
class, flash, SRAM, stack) and the vectors of ``symquad verify-firmware``, run in simavr
through ``est_bench_main.c.j2``."""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

import symquad
from symquad import estimators as est_mod
from symquad import params as params_mod
from symquad.laws import gains as gains_mod

from . import avr, c_printer, estimator_c, fixed_estimator, generate
from . import targets as targets_mod

SEED = 2021
N_IN_EXTRA = 7      # gyro[3], accel[3], dt


def _unit(rng, n=4):
    v = rng.normal(size=n)
    return v / np.linalg.norm(v)


class _Domain:
    """The input classes of the bench, as samplers of (q, b, gyro, accel, dt):

    * ``hover``: near level (tilt < 10°), |gyro_i| < 0.5 rad/s, |a| = g ± 10 % plus noise, the
      bias within ±0.05 rad/s, dt = 1/rate — what the estimator meets in hover;
    * ``envelope``: any attitude, every gyro rate anywhere within the range, |a| anywhere
      inside the gate, the bias anywhere within its bound, dt anywhere in (0, dt_max] (the
      increment clamps act at long dt);
    * ``edge``: the gate's limits and beyond (free fall, 0, 8 g), rates at the range limit,
      dt = dt_max;
    * ``error``: inputs the update rejects (NaN gyro, dt = 0): not part of the timing figures,
      in the vectors so that verify-firmware compares their status bits."""

    def __init__(self, name, P, G):
        self.g = float(P.g)
        Ge = est_mod.estimator_gains(name, P, G)
        self.dt0 = 1.0 / G.rate_hz
        self.rmax = generate.LIMITS["rate_max"]
        self.dtmax = generate.LIMITS["dt_max"]
        self.bmax = Ge["bias_max"]
        self.lo, self.hi = Ge["accel_gate"]

    def sample(self, c, rng, k=0):
        g = self.g
        if c == "hover":
            ax = _unit(rng, 3)
            ang = math.radians(10) * rng.uniform()
            q = [math.cos(ang / 2), *(math.sin(ang / 2) * ax[:2]), 0.3 * rng.uniform(-1, 1)]
            a = np.array([0, 0, g]) * rng.uniform(0.9, 1.1) + rng.normal(scale=0.3, size=3)
            return q, rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.5, 0.5, 3), a, self.dt0
        if c == "envelope":
            a = _unit(rng, 3) * g * rng.uniform(self.lo * 1.001, self.hi * 0.999)
            dt = self.dt0 if rng.uniform() < 0.5 else rng.uniform(1e-6, self.dtmax)
            return (_unit(rng), rng.uniform(-self.bmax, self.bmax, 3),
                    rng.uniform(-self.rmax, self.rmax, 3), a, dt)
        if c == "edge":
            lo, hi = self.lo, self.hi
            edges = [(np.zeros(3), self.dt0), (np.array([0, 0, lo * g * 1.0001]), self.dt0),
                     (np.array([0, 0, hi * g * 0.9999]), self.dt0), (np.array([0, 0, 8 * g]), self.dt0),
                     (np.array([0, 0, lo * g * 0.99]), self.dt0), (np.array([0, 0, g]), self.dtmax),
                     (np.array([0, 0, g]), 2 * self.dt0), (np.array([0, 0, g]), 1e-6),
                     (np.array([g, 0, 0]), self.dt0), (np.array([0, 0, -g]), self.dt0)]
            a, dt = edges[k % len(edges)]
            w = rng.choice([-self.rmax, self.rmax], 3) if k % 2 else rng.uniform(-self.rmax, self.rmax, 3)
            return _unit(rng), rng.uniform(-self.bmax, self.bmax, 3), w, a, dt
        w = rng.uniform(-1, 1, 3)
        if k % 2:
            w[k % 3] = float("nan")
        return _unit(rng), np.zeros(3), w, np.array([0, 0, g]), self.dt0 if k % 2 else 0.0

    def mutate(self, parts, c, rng):
        """One part of a sample drawn again within its class, or all of it scaled slightly."""
        q, b, w, a, dt = (np.array(p, float) if np.ndim(p) else p for p in parts)
        fresh = self.sample(c, rng, int(rng.integers(0, 10)))
        j = int(rng.integers(0, 6))
        if j == 5:
            f = lambda x: x * (1 + rng.normal(scale=1e-3, size=np.shape(x)))  # noqa: E731
            q, b, w, a = f(q), np.clip(f(b), -self.bmax, self.bmax), np.clip(f(w), -self.rmax, self.rmax), f(a)
        else:
            parts = [q, b, w, a, dt]
            parts[j] = fresh[j]
            q, b, w, a, dt = parts
        return q, b, w, a, dt


def _encode(parts):
    q, b, w, a, dt = parts
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q)
    return [float(np.float32(x)) for x in (*q, *b, *w, *a, dt)]


def vectors(name: str, P, G, n: int, seed: int = SEED) -> tuple[list[list[float]], list[str]]:
    """Seeded update inputs [state, gyro, accel, dt] of the classes of :class:`_Domain` (half
    hover, a third envelope, the rest edge cases and a few errors), and their classes."""
    rng = np.random.default_rng(seed)
    dom = _Domain(name, P, G)
    n_hover = n // 2
    n_env = (n - n_hover) * 2 // 3
    n_err = max(2, n // 50)
    cls = ["hover"] * n_hover + ["envelope"] * n_env
    cls += ["edge"] * (n - len(cls) - n_err) + ["error"] * n_err
    out = [_encode(dom.sample(c, rng, k)) for k, c in enumerate(cls)]
    return out, cls


def search_worst(name: str, P, G, fw: Path, work: Path, start, classes, domain: str,
                 rounds: int = 4, keep: int = 16, per: int = 25, seed: int = SEED, target=None) -> dict:
    """The largest update cycle count of a class found by a search, not a sample: from the
    seeded vectors of that class, ``rounds`` generations of ``per`` mutants (:meth:`_Domain.mutate`,
    each staying in the class) of the ``keep`` slowest so far, all run in simavr."""
    rng = np.random.default_rng(seed + sum(map(ord, domain)))
    dom = _Domain(name, P, G)
    ns = est_mod.get(name).n_state
    pool = [(s["cycles"], v) for s, v, c in zip(start["steps"], start["vectors"], classes) if c == domain]
    first = max(c for c, _ in pool)
    for r in range(rounds):
        pool.sort(key=lambda t: -t[0])
        parents = pool[:keep]
        kids = []
        for _, v in parents:
            parts = (v[:4], v[4:ns], v[ns:ns + 3], v[ns + 3:ns + 6], v[ns + 6])
            for _ in range(per):
                kids.append(_encode(dom.mutate(parts, domain, rng)))
        steps = run_vectors(name, P, G, kids, fw, work / f"search-{domain}-{r}", target)
        pool = parents + [(s["cycles"], v) for s, v in zip(steps, kids)]
    best = max(pool, key=lambda t: t[0])
    return {"max": best[0], "sampled_max": first, "evaluated": rounds * keep * per, "vector": best[1]}


def build_bench(name: str, fw: Path, work: Path, vecs, P, G, target=None) -> Path:
    k = estimator_c.kernel(name, P, G)
    src = work / f"bench_{name}.c"
    src.write_text(generate.template_env().get_template("est_bench_main.c.j2").render(
        version=symquad.__version__, est=name, vectors=vecs, n_vectors=len(vecs),
        n_state=est_mod.get(name).n_state, kernel_name=k.name,
        vlit=lambda x: "NAN" if math.isnan(x) else c_printer.float_literal(x)))
    elf = work / f"bench_{name}.elf"
    avr.compile_elf([src], elf, include=[generate.src(fw)], target=target)
    return elf


PER_ELF = 400


def run_vectors(name: str, P, G, vecs, fw: Path, work: Path, target=None) -> list[dict]:
    steps = []
    for c in range(0, len(vecs), PER_ELF):
        sub = work / f"{name}-{c}"
        sub.mkdir(parents=True, exist_ok=True)
        elf = build_bench(name, fw, sub, vecs[c:c + PER_ELF], P, G, target)
        steps += avr.simulate(elf, target=target)[0]
    return steps


def decode(out: bytes, n_state: int) -> dict:
    v = np.frombuffer(out, dtype="<f4").astype(float)
    return {"q": v[0:4], "omega": v[4:7], "status": int(v[7]), "state": v[8:8 + n_state]}


def _cycles(c) -> dict:
    c = list(c)
    return {"min": min(c), "median": int(np.median(c)), "max": max(c)}


BUDGET = {"mahony": 12_000, "madgwick": 19_000}
"""Issue 21's worst-case cycle budgets per update on the ATmega2560 (float)."""
FIXED_BUDGET = {"mahony": 5_000, "madgwick": 8_000}
"""Issue 23's worst-case cycle targets of the fixed-point backend (codegen/fixed_estimator.py)."""


def run(params_path=None, gains_path=None, n: int = 120, target: str = targets_mod.DEFAULT,
        gains=None, rounds: int = 4) -> dict:
    """Per estimator: cycles of the whole update (max, per class), of the kernel alone, the
    estimate from the operation counts, flash and SRAM of its object, stack."""
    tgt = targets_mod.get(target)
    P = params_mod.load(params_path)
    G = gains if gains is not None else gains_mod.load(gains_path)
    res = {"target": tgt.name, "rate_hz": G.rate_hz, "estimators": {}}
    with tempfile.TemporaryDirectory(prefix="symquad-estbench-") as d:
        work = Path(d)
        fw = work / "fw"
        generate.generate(fw, P.path, gains=G, target=tgt.name, budget=False)   # measures the estimators
        for name in est_mod.names():
            vecs, cls = vectors(name, P, G, n)
            steps = run_vectors(name, P, G, vecs, fw, work, tgt)
            obj = work / f"{name}.o"
            avr.compile_object(generate.src(fw) / f"symquad_{name}.c", obj,
                               include=[generate.src(fw)], target=tgt)
            sz = avr.section_sizes(obj)
            k = estimator_c.kernel(name, P, G)
            classes = {}
            for c in dict.fromkeys(cls):
                sel = [s for s, cc in zip(steps, cls) if cc == c]
                classes[c] = {"n": len(sel), "cycles": _cycles(s["cycles"] for s in sel)}
            valid = [s for s, cc in zip(steps, cls) if cc != "error"]
            start = {"steps": steps, "vectors": vecs}
            search = {c: search_worst(name, P, G, fw, work / name, start, cls, c, rounds=rounds, target=tgt)
                      for c in ("hover", "envelope")} if rounds else {}
            worst = max([max(s["cycles"] for s in valid)] + [v["max"] for v in search.values()])
            hover = max([classes["hover"]["cycles"]["max"]] + ([search["hover"]["max"]] if search else []))
            fixed = G.backend == "fixed" and fixed_estimator.supports(k)
            budget = (FIXED_BUDGET if fixed else BUDGET).get(name)
            res["estimators"][name] = {
                "backend": "fixed" if fixed else "float",
                "worst_cycles": worst, "hover_cycles": hover, "budget_cycles": budget,
                "within_budget": worst <= budget if budget else None,
                "search": {c: {k: v for k, v in e.items() if k != "vector"} for c, e in search.items()},
                "cycles": _cycles(s["cycles"] for s in valid), "classes": classes,
                "kernel_cycles": _cycles(s["kernel_cycles"] for s in steps),
                "estimated_kernel_cycles": k.estimated_cycles(tgt.costs), "ops": k.op_counts(),
                "flash_bytes": sz["text"] + sz["data"],
                "sram_bytes": 4 * est_mod.get(name).n_state + sz["data"] + sz["bss"],
                "stack_bytes": max(s["stack"] for s in steps),
                "statuses": sorted({decode(s["out"], 7)["status"] for s in steps})}
            if fixed:
                res["estimators"][name]["error_bound"] = fixed_estimator.fixed_estimator(
                    name, P, G, generate.LIMITS, k).summary()
    return res
