"""``symquad bench --search``: a deterministic, seeded search for the slowest valid inputs of
each law's public step, in simavr on the firmware's own objects (the bench harness).

An input is a point of the flight's physical parameters — attitude, body rates, the Euler
reference and its rates, the adapted state (rule centres, inertia estimates), thrust, the
last rotor speeds, and the measured quaternion's norm within the check's limits — encoded as
the bench encodes its vectors (:func:`symquad.codegen.harness.encode`, float32).  The search
starts from seeds of the classes where the step is slow (level hover, a banked attitude with
small errors, a large rate error next to tiny components, the measured and the reference
quaternion's norms near a limit of the check, the envelope, subnormal rates and rule centres)
and hill-climbs: each generation mutates the best inputs at three step sizes (now and then
moving a norm next to a limit, so that the classes combine) and keeps the slowest.  Only inputs the step accepts (status OK or SATURATED) count.
A law the fixed-point backend emits (:func:`law_backend`) is searched in its own program, with
genes aimed at the slow paths of integer code: its float -> Q input conversions
(``symquad_fx_in``) shift by a count that follows the input's exponent, so each converted input
may be set to one of the exponent classes that are slowest for its format (every exponent and
both signs timed in simavr, :func:`conversion_classes`; within the input's declared interval),
and the measured and reference quaternions may change sign (q and -q are one attitude; the
products' two's-complement corrections run for negative operands).  A tiny thrust in such a
class puts the rotors' Omega^2 near 0, where the square root's normalisation shifts most.
The winners are committed (``codegen/targets/<target>/searched.json``, the fixed-point ones
under ``fixed``) and run by every bench as its ``searched`` class; this module re-runs the
search that found them."""
from __future__ import annotations

import json
import math
import re
import tempfile
from pathlib import Path

import numpy as np

from symquad import attitude as att
from symquad import laws as laws_mod
from symquad import params as params_mod
from symquad.laws import gains as gains_mod

from . import avr, costtable, fixedpoint, generate, harness
from . import targets as targets_mod
from symquad.laws import registry

SEED = 27
GENERATIONS = {"float": 12, "fixed": 40}   # per backend: the fixed search's classes combine slowly
PARENTS = 6
KEEP = 8                       # winners committed per law
NORM2 = (0.81, 1.21)           # the check's limits of |q|^2 (symquad_config.h)
FILE = "searched.json"
BACKENDS = ("float", "fixed")
SLOW_CLASSES = 6               # exponent classes per converted input the fixed search draws from


def law_backend(law: str, P, G, kernel=None) -> str:
    """The arithmetic the firmware's step of ``law`` has under the gains ``G``: ``fixed`` where
    the gains ask for it and the backend emits the law's kernel, else ``float``."""
    if G.backend != "fixed":
        return "float"
    kernel = kernel if kernel is not None else generate.law_kernel(law, P, G)
    return "fixed" if fixedpoint.supports(kernel) else "float"


_IN = re.compile(r"^(x\d+) = symquad_fx_in_(\d+)\((\w+)\[(\d+)\]\);$")


def converted_inputs(law: str, P, G) -> list[tuple[int, int, tuple[float, float]]]:
    """(harness position, fraction bits n, (lo, hi) of its declared interval) of every float
    input the law's fixed-point kernel converts (its ``symquad_fx_in_<n>(name[j])`` lines, the
    value's interval from the analysis); [] for a float law."""
    lk = generate.law_kernel(law, P, G)
    if law_backend(law, P, G, lk) != "fixed":
        return []
    fk = fixedpoint.law_bound(law, lk, P, G, generate.LIMITS, registry.get(law).ref_kind)
    lay = harness.layout(law)
    pos = {k: (v if isinstance(v, list) else [v]) for k, v in lay.split(range(lay.n_in)).items()}
    by_var = {v.c: v for v in fk.vals.values()}
    out = []
    for line in fk.c_body:
        m = _IN.match(line)
        if m and m.group(3) in pos:          # (a kernel's internal inputs are no harness field)
            var, n, name, j = m.group(1), int(m.group(2)), m.group(3), int(m.group(4))
            r = by_var[var].rng
            out.append((pos[name][j], n, (float(r.lo), float(r.hi))))
    return out


_PROBE = r"""
#include <stdint.h>
%(helpers)s
__attribute__((noinline)) int32_t symquad_fx_in_probe(float x) { return symquad_fx_in_%(n)d(x); }
"""
_CONVERSIONS: dict[tuple, list[tuple[int, int, int]]] = {}


def conversion_elf(n: int, work: Path, target=None) -> tuple[Path, list[int]]:
    """The probe ``symquad_fx_in_probe(x)`` = ``symquad_fx_in_<n>(x)`` (the generated helper,
    :func:`fixedpoint.helpers_c`) run on every exponent, both signs and extreme significands of
    x: its ELF (in ``work``) and the operands' bit patterns in run order."""
    tgt = target if isinstance(target, targets_mod.Target) else targets_mod.get(target or targets_mod.DEFAULT)
    ops = [costtable._bits(e, m, sg) for e in range(256) for sg in (0, 1) for m in (0, 1, 0x7FFFFF)]
    src = work / f"conv{n}.c"
    rows = ",".join(f"{{{a:#x}UL,0x0UL}}" for a in ops)
    body = costtable.HARNESS % {"n": len(ops), "rows": rows,
                                "timed": costtable.TIMED % {"expr": "(float)symquad_fx_in_probe(a)"}}
    src.write_text(_PROBE % {"helpers": fixedpoint.helpers_c(set(), False, [n]), "n": n} + body)
    elf = work / f"conv{n}.elf"
    avr.compile_elf([src], elf, werror=False, target=tgt)
    return elf, ops


def conversion_classes(n: int, target=None) -> list[tuple[int, int, int]]:
    """(cycles, biased exponent, sign) of the float -> Q conversion into n fraction bits for
    every exponent and both signs (:func:`conversion_elf`), the maximum over the significands,
    timed in simavr; slowest first (ties: larger exponents first).  Its branches are on the
    exponent (the range tests, the shift count's bits) and the sign."""
    tgt = target if isinstance(target, targets_mod.Target) else targets_mod.get(target or targets_mod.DEFAULT)
    key = (n, tgt.name, fixedpoint.helpers_c(set(), False, [n]))
    if key not in _CONVERSIONS:
        with tempfile.TemporaryDirectory(prefix="symquad-conv-") as tmp:
            elf, ops = conversion_elf(n, Path(tmp), tgt)
            steps, _ = avr.simulate(elf, target=tgt, timed="symquad_fx_in_probe")
        worst: dict[tuple[int, int], int] = {}
        for a, st in zip(ops, steps):
            k = ((a >> 23) & 0xFF, a >> 31)
            worst[k] = max(worst.get(k, 0), st["kernel_cycles"])
        _CONVERSIONS[key] = sorted(((c, e, sg) for (e, sg), c in worst.items()),
                                   key=lambda t: (-t[0], -t[1], t[2]))
    return list(_CONVERSIONS[key])


def slow_classes(inputs, target=None) -> list[list[tuple[int, int]]]:
    """Per converted input (:func:`converted_inputs`): the SLOW_CLASSES slowest (exponent, sign)
    of its format with values in its interval (normal numbers: a sign the interval has, an
    exponent up to its magnitude's)."""
    out = []
    for _, n, (lo, hi) in inputs:
        top = {0: hi, 1: -lo}
        cl = [(e, sg) for _, e, sg in conversion_classes(n, target)
              if top[sg] > 0 and 1 <= e <= min(math.floor(math.log2(top[sg])) + 127, 254)]
        out.append(cl[:SLOW_CLASSES])
    return out

# genome: name -> (size, low, high)
def _genes(n_state: int, n_conv: int = 0) -> dict:
    """The genome; ``n_conv``: the fixed-point kernel's converted inputs, each with a class
    gene (floor of it: an index into its slow classes, negative: the input as encoded) and a
    significand, and the two quaternions' signs."""
    fx = {"fx": (n_conv, -1.0, SLOW_CLASSES - 1e-9), "fxm": (n_conv, 0.0, 0.999),
          "qsign": (2, -1.0, 1.0)} if n_conv else {}
    return fx | {"eta": (3, [-1.2, -1.2, -np.pi], [1.2, 1.2, np.pi]), "w": (3, -3.0, 3.0),
            "err": (3, -0.5, 0.5), "eta_dd": (3, -1.0, 1.0), "centres": (max(n_state - 3, 0), -1.0, 1.0),
            "inertia": (3 if n_state else 0, 0.5, 2.0), "thrust": (1, 0.5, 1.5),
            "wl": (4, 0.0, 1.0), "norm2": (1, NORM2[0] * 1.0005, NORM2[1] * 0.9995),
            "norm2d": (1, NORM2[0] * 1.0005, NORM2[1] * 0.9995)}


def _clip(g: dict, genes: dict) -> dict:
    return {k: np.clip(v, genes[k][1], genes[k][2]) for k, v in g.items()}


def encode(law: str, g: dict, P, G, conv=None) -> list[float]:
    """The harness vector of the genome ``g``; ``conv``: (converted inputs, their slow classes)
    of a fixed-point law."""
    x0 = np.array(laws_mod.initial_state(law, P, G), float)
    state = x0.copy()
    if state.size:
        state[:-3] = g["centres"]
        state[-3:] = x0[-3:] * g["inertia"]
    eta = g["eta"]
    q = np.array(att.euler_to_quaternion(*eta)) * np.sqrt(g["norm2"][0])
    eta_d = eta + g["err"]
    eta_d[:2] = np.clip(eta_d[:2], -1.3, 1.3)
    ref = harness.ref_struct(eta_d, g["eta_dd"] * 0.5)
    ref["q"] = list(np.array(ref["q"]) * np.sqrt(g["norm2d"][0]))   # the quaternion laws' qd
    ref["thrust"] = P.mass * P.g * float(g["thrust"][0])
    if "qsign" in g:                 # q and -q: one attitude
        q = q * (1.0 if g["qsign"][0] >= 0 else -1.0)
        ref["q"] = list(np.array(ref["q"]) * (1.0 if g["qsign"][1] >= 0 else -1.0))
    v = harness.encode(law, state, [*q, *g["w"]], ref, g["wl"] * P.omega_max, 1.0 / G.rate_hz)
    if conv:
        for (p, _, (lo, hi)), cl, k, f in zip(conv[0], conv[1], g["fx"], g["fxm"]):
            if k >= 0 and int(k) < len(cl):
                e, sg = cl[int(k)]
                v[p] = min((1.0 + f) * 2.0 ** (e - 127), -lo if sg else hi) * (-1.0 if sg else 1.0)
    return np.array(v, np.float32).astype(np.float64).tolist()


def seeds(law: str, n_state: int, rng, n_conv: int = 0) -> list[dict]:
    genes = _genes(n_state, n_conv)
    out = []

    def base():
        return {"eta": np.r_[rng.uniform(-0.1, 0.1, 2), rng.uniform(-np.pi, np.pi)],
                "w": rng.uniform(-1.3, 1.3, 3), "err": rng.uniform(-0.05, 0.05, 3),
                "eta_dd": rng.uniform(-0.5, 0.5, 3),
                "centres": rng.uniform(-0.05, 0.05, genes["centres"][0]),
                "inertia": rng.uniform(0.8, 1.25, genes["inertia"][0]),
                "thrust": rng.uniform(0.9, 1.1, 1), "wl": rng.uniform(0.35, 0.45, 4),
                "norm2": np.array([1.0]), "norm2d": np.array([1.0])}
    for k in range(96):
        g = base()
        kind = k % 8
        if kind == 1:                                   # banked, small errors (steady turn)
            g["eta"][:2] = rng.uniform(-1.0, 1.0, 2)
            g["err"] = rng.normal(scale=0.01, size=3)
        elif kind == 2:                                 # a large rate next to tiny ones
            g["w"] = np.array([rng.uniform(-3, 3), rng.uniform(-1e-6, 1e-6),
                               rng.uniform(-1e-6, 1e-6)])[rng.permutation(3)]
        elif kind == 3:                                 # |q|^2 near a limit of the check
            g["norm2"] = _near_limit(rng)
            if k % 16 == 11:                            # ... and |qd|^2, banked, small errors
                g["norm2d"] = _near_limit(rng)
                g["eta"][:2] = rng.uniform(-1.0, 1.0, 2)
                g["err"] = rng.normal(scale=0.01, size=3)
        elif kind == 4:                                 # the envelope
            g["eta"] = np.r_[rng.uniform(-1.2, 1.2, 2), rng.uniform(-np.pi, np.pi)]
            g["w"] = rng.uniform(-3, 3, 3)
            g["err"] = rng.uniform(-0.5, 0.5, 3)
        elif kind == 5:                                 # tiny errors and rates
            g["err"] = rng.normal(scale=1e-4, size=3)
            g["w"] = rng.normal(scale=1e-3, size=3)
        elif kind == 6:                                 # subnormal body rates
            for i in rng.choice(3, size=int(rng.integers(1, 4)), replace=False):
                g["w"][i] = rng.choice([1e-40, -3e-39, 1e-45, -1e-42])
        elif kind == 7 and g["centres"].size:           # subnormal rule centres
            idx = rng.choice(g["centres"].size, size=min(8, g["centres"].size), replace=False)
            g["centres"][idx] = rng.choice([1e-40, -3e-39, 1e-45], size=idx.size)
        if n_conv:                                      # fixed point: slow conversions, signs
            share = (0.0, 0.25, 0.5, 1.0)[(k // 8) % 4]
            g["fx"] = np.where(rng.random(n_conv) < share, rng.integers(0, SLOW_CLASSES, n_conv), -1.0)
            g["fxm"] = rng.uniform(0.0, 0.999, n_conv)
            g["qsign"] = rng.choice([-1.0, 1.0], 2)
        out.append(_clip(g, genes))
    return out


def _near_limit(rng) -> np.ndarray:
    """A squared norm within 0.0006 (relative) of a limit of the check: inside the 2^-10 where
    quat_norm_ok computes the exact sum L (its longer path)."""
    return np.array([rng.choice(NORM2) * (1 + rng.choice([1, -1]) * 0.0006)])


def mutate(g: dict, genes: dict, rng) -> dict:
    scale = rng.choice([0.2, 0.02, 0.001])
    c = {}
    for k, v in g.items():
        lo, hi = np.broadcast_to(genes[k][1], v.shape), np.broadcast_to(genes[k][2], v.shape)
        mask = rng.random(v.shape) < 0.5
        c[k] = v + mask * rng.normal(scale=scale, size=v.shape) * (hi - lo)
    if rng.random() < 0.1:                       # a body rate made subnormal
        c["w"][rng.integers(3)] = rng.choice([1e-40, -3e-39, 1e-45])
    for key in ("norm2", "norm2d"):              # a norm moved next to a limit: the classes combine
        if rng.random() < 0.1:
            c[key] = _near_limit(rng)
    if "fx" in c:                                # fixed point: one input moved to another slow
        i = int(rng.integers(c["fx"].size))      # class (or back to its encoded value), a sign flipped
        c["fx"][i] = float(rng.integers(-1, SLOW_CLASSES))
        if rng.random() < 0.2:
            c["qsign"][int(rng.integers(2))] *= -1.0
    return _clip(c, genes)


def evaluate(law: str, vectors, fw: Path, work: Path, objs, tgt) -> list[int | None]:
    """Step cycles of each vector, None where the step rejects it."""
    from . import bench
    out = []
    per = bench.vectors_per_elf(law, tgt)
    for c in range(0, len(vectors), per):
        sub = work / f"{law}-{len(list(work.iterdir()))}"
        sub.mkdir()
        elf = bench.build_law_bench(law, fw, sub, vectors[c:c + per], target=tgt, objects=objs)
        steps, _ = avr.simulate(elf, target=tgt)
        for s in steps:
            st = int(harness.decode(s["out"], 0)["status"])
            out.append(s["cycles"] if st in (0, 1) else None)
    return out


def search(law: str, fw: Path, work: Path, objs, P, G, tgt, generations: int | None = None,
           seed: int = SEED, log=None, known=()) -> dict:
    """The ``KEEP`` slowest distinct valid inputs found; ``known``: earlier winners, timed again
    and kept where still among the slowest (a search is not monotone in its seed).  ``fw`` is
    the tree generated with ``G``: a fixed-point law is searched with its conversion genes."""
    inputs = converted_inputs(law, P, G)
    conv = (inputs, slow_classes(inputs, tgt)) if inputs else None
    if generations is None:
        generations = GENERATIONS["fixed" if conv else "float"]
    rng = np.random.default_rng([seed, sorted(laws_mod.LAWS).index(law)] + ([1] if conv else []))
    n_state = harness.layout(law).n_state
    genes = _genes(n_state, len(inputs))
    pop = seeds(law, n_state, rng, len(inputs))
    scored = []
    if known:
        known = [list(v) for v in known]
        scored = [(c, v, None) for c, v in zip(evaluate(law, known, fw, work, objs, tgt), known)
                  if c is not None]
    for gen in range(generations + 1):
        vecs = [encode(law, g, P, G, conv) for g in pop]
        cyc = evaluate(law, vecs, fw, work, objs, tgt)
        scored += [(c, v, g) for c, v, g in zip(cyc, vecs, pop) if c is not None]
        scored.sort(key=lambda t: -t[0])
        scored = scored[:64]
        if log:
            log(f"search {law}{' (fixed)' if conv else ''}: generation {gen}, slowest "
                f"{scored[0][0]} cycles")
        if gen == generations:
            break
        parents = [g for _, _, g in scored if g is not None][:PARENTS]
        pop = [mutate(p, genes, rng) for p in parents for _ in range(16)]
    best, seen = [], set()
    for c, v, _ in scored:
        if tuple(v) not in seen:
            seen.add(tuple(v))
            best.append((c, v))
        if len(best) == KEEP:
            break
    return {"cycles": [c for c, _ in best], "vectors": [v for _, v in best]}


def path(target=None) -> Path:
    t = target if isinstance(target, targets_mod.Target) else targets_mod.get(target or targets_mod.DEFAULT)
    return t.folder / FILE


def _section(data: dict, backend: str) -> dict:
    """The part of searched.json holding ``backend``'s winners (the fixed-point ones under
    ``fixed``)."""
    return data if backend == "float" else data.get(backend, {})


def load(law: str, target=None, backend: str = "float") -> list[list[float]]:
    """The committed winners of ``law`` for ``backend`` (none where the law's layout changed)."""
    p = path(target)
    if not p.is_file():
        return []
    e = _section(json.loads(p.read_text()), backend).get("laws", {}).get(law)
    if not e:
        return []
    n = harness.layout(law).n_in
    return [v for v in e["vectors"] if len(v) == n]


def run(params_path=None, gains_path=None, laws=None, target=None, generations: int | None = None,
        seed: int = SEED, write: bool = True, log=None, backend: str | None = None) -> dict:
    """The search of every law in ``laws`` (all by default) under the gains file (``backend``:
    its ``[control] backend`` overridden); the winners written per backend unless ``write`` is
    False.  Under ``fixed``, a law the backend does not emit is its float law: not searched
    again there."""
    tgt = targets_mod.get(target or targets_mod.DEFAULT)
    P, G = params_mod.load(params_path), gains_mod.load(gains_path)
    if backend is not None:
        G = G.with_backend(backend)
    laws = tuple(laws or laws_mod.LAWS)
    which = {law: law_backend(law, P, G) for law in laws}
    if G.backend == "fixed":
        laws = tuple(law for law in laws if which[law] == "fixed")
    generations = generations or GENERATIONS[G.backend]
    from . import bench
    res = {"seed": seed, "generations": generations, "children": PARENTS * 16,
           "method": "codegen/search.py: class seeds, then hill-climbing", "laws": {}}
    if not laws:
        return res
    with tempfile.TemporaryDirectory(prefix="symquad-search-") as tmp:
        work = Path(tmp)
        fw = work / "fw"
        example = generate.EXAMPLE_LAW if generate.EXAMPLE_LAW in laws else laws[0]
        generate.generate(fw, params_path, gains=G, laws=laws, example_law=example, target=tgt.name)
        objs = bench.firmware_objects(fw, work, laws, tgt)
        runs = work / "runs"
        runs.mkdir()
        for law in laws:
            res["laws"][law] = search(law, fw, runs, objs, P, G, tgt, generations, seed, log,
                                      known=load(law, tgt, which[law]) if write else ())
    if write:
        p = path(tgt)
        data = json.loads(p.read_text()) if p.is_file() else {"laws": {}}
        if G.backend == "fixed":
            data.setdefault("fixed", {"laws": {}})
        old = _section(data, G.backend)
        old.update({k: v for k, v in res.items() if k != "laws"})
        old.setdefault("laws", {}).update(res["laws"])
        p.write_text(json.dumps(data, indent=1) + "\n")
    return res
