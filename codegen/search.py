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
The winners are committed (``codegen/targets/<target>/searched.json``) and run by every bench
as its ``searched`` class; this module re-runs the search that found them."""
from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from symquad import attitude as att
from symquad import laws as laws_mod
from symquad import params as params_mod
from symquad.laws import gains as gains_mod

from . import avr, generate, harness
from . import targets as targets_mod

SEED = 27
GENERATIONS = 12
PARENTS = 6
KEEP = 8                       # winners committed per law
NORM2 = (0.81, 1.21)           # the check's limits of |q|^2 (symquad_config.h)
FILE = "searched.json"

# genome: name -> (size, low, high)
def _genes(n_state: int) -> dict:
    return {"eta": (3, [-1.2, -1.2, -np.pi], [1.2, 1.2, np.pi]), "w": (3, -3.0, 3.0),
            "err": (3, -0.5, 0.5), "eta_dd": (3, -1.0, 1.0), "centres": (max(n_state - 3, 0), -1.0, 1.0),
            "inertia": (3 if n_state else 0, 0.5, 2.0), "thrust": (1, 0.5, 1.5),
            "wl": (4, 0.0, 1.0), "norm2": (1, NORM2[0] * 1.0005, NORM2[1] * 0.9995),
            "norm2d": (1, NORM2[0] * 1.0005, NORM2[1] * 0.9995)}


def _clip(g: dict, genes: dict) -> dict:
    return {k: np.clip(v, genes[k][1], genes[k][2]) for k, v in g.items()}


def encode(law: str, g: dict, P, G) -> list[float]:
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
    v = harness.encode(law, state, [*q, *g["w"]], ref, g["wl"] * P.omega_max, 1.0 / G.rate_hz)
    return np.array(v, np.float32).astype(np.float64).tolist()


def seeds(law: str, n_state: int, rng) -> list[dict]:
    genes = _genes(n_state)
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


def search(law: str, fw: Path, work: Path, objs, P, G, tgt, generations: int = GENERATIONS,
           seed: int = SEED, log=None, known=()) -> dict:
    """The ``KEEP`` slowest distinct valid inputs found; ``known``: earlier winners, timed again
    and kept where still among the slowest (a search is not monotone in its seed)."""
    rng = np.random.default_rng([seed, sorted(laws_mod.LAWS).index(law)])
    n_state = harness.layout(law).n_state
    genes = _genes(n_state)
    pop = seeds(law, n_state, rng)
    scored = []
    if known:
        known = [list(v) for v in known]
        scored = [(c, v, None) for c, v in zip(evaluate(law, known, fw, work, objs, tgt), known)
                  if c is not None]
    for gen in range(generations + 1):
        vecs = [encode(law, g, P, G) for g in pop]
        cyc = evaluate(law, vecs, fw, work, objs, tgt)
        scored += [(c, v, g) for c, v, g in zip(cyc, vecs, pop) if c is not None]
        scored.sort(key=lambda t: -t[0])
        scored = scored[:64]
        if log:
            log(f"search {law}: generation {gen}, slowest {scored[0][0]} cycles")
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


def load(law: str, target=None) -> list[list[float]]:
    """The committed winners of ``law`` (none where the law's layout changed)."""
    p = path(target)
    if not p.is_file():
        return []
    e = json.loads(p.read_text()).get("laws", {}).get(law)
    if not e:
        return []
    n = harness.layout(law).n_in
    return [v for v in e["vectors"] if len(v) == n]


def run(params_path=None, gains_path=None, laws=None, target=None, generations: int = GENERATIONS,
        seed: int = SEED, write: bool = True, log=None) -> dict:
    tgt = targets_mod.get(target or targets_mod.DEFAULT)
    P, G = params_mod.load(params_path), gains_mod.load(gains_path)
    laws = tuple(laws or laws_mod.LAWS)
    from . import bench
    with tempfile.TemporaryDirectory(prefix="symquad-search-") as tmp:
        work = Path(tmp)
        fw = work / "fw"
        example = generate.EXAMPLE_LAW if generate.EXAMPLE_LAW in laws else laws[0]
        generate.generate(fw, params_path, gains=G, laws=laws, example_law=example, target=tgt.name)
        objs = bench.firmware_objects(fw, work, laws, tgt)
        runs = work / "runs"
        runs.mkdir()
        res = {"seed": seed, "generations": generations, "children": PARENTS * 16,
               "method": "codegen/search.py: class seeds, then hill-climbing", "laws": {}}
        for law in laws:
            res["laws"][law] = search(law, fw, runs, objs, P, G, tgt, generations, seed, log,
                                      known=load(law, tgt) if write else ())
    if write:
        p = path(tgt)
        old = json.loads(p.read_text()) if p.is_file() else {"laws": {}}
        old.update({k: v for k, v in res.items() if k != "laws"})
        old["laws"].update(res["laws"])
        p.write_text(json.dumps(old, indent=1) + "\n")
    return res
