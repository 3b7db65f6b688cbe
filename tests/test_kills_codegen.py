"""Generator details that no firmware comparison sees: the build description records every
law's gains (a gains change makes the tree stale), and the simavr runner's output parser."""
import subprocess
from pathlib import Path

from symquad import params
from symquad.codegen import avr, generate
from symquad.laws import LAWS, gains as gains_mod


def test_description_records_each_laws_gains_and_its_hash_follows_them():
    P, G = params.load(), gains_mod.load()
    d = generate.describe(P, G)
    assert set(d["gains"]) == set(gains_mod.COMMON) | set(LAWS)
    assert d["gains"]["bs_euler"]["k"] == list(G["bs_euler"]["k"])
    h = generate.description_hash(d)
    for law, key in (("bs_euler", "k"), ("afbs_quat", "gamma")):
        vals = list(G[law][key])
        vals[-1] *= 1.5                                            # one component of one law
        d2 = generate.describe(P, G.replace(law, **{key: vals}))
        assert d2["gains"][law][key] == vals and generate.description_hash(d2) != h, law
    # only the generated laws' sections are described
    d1 = generate.describe(P, G, laws=["bs_quat"], example_law="bs_quat")
    assert set(d1["gains"]) == set(gains_mod.COMMON) | {"bs_quat"}


def test_simulate_parses_every_step_line(monkeypatch, tmp_path):
    out = "step 1200 31 900 0a0b\nstep 1300 33 950\nnoise\ndone 2500\n"
    monkeypatch.setattr(avr, "symbols", lambda elf: {"__heap_start": (0x800400, 0, "B"),
                                                      "bench_out": (0x800200, 2, "B")})
    monkeypatch.setattr(avr, "runner", lambda *a, **k: Path("/bin/true"))
    monkeypatch.setattr(avr, "run", lambda cmd, **k: subprocess.CompletedProcess(cmd, 0, out, ""))
    steps, total = avr.simulate(tmp_path / "x.elf")
    assert total == 2500
    assert steps == [{"cycles": 1200, "stack": 31, "kernel_cycles": 900, "out": b"\x0a\x0b"},
                     {"cycles": 1300, "stack": 33, "kernel_cycles": 950, "out": b""}]


def test_no_pow_call_in_the_kernels():
    """x^2 is printed as x * x: a powf() on the AVR costs thousands of cycles per call."""
    P, G = params.load(), gains_mod.load()
    files = generate.render(P, G)
    n = 0
    for name, text in files.items():
        if name.endswith(".c"):
            assert "pow" not in text, name
            n += 1
    assert n >= 5


def test_harness_vector_classes():
    """The verification vectors' classes are what harness.CLASSES says: envelope attitudes up
    to 1.2 rad of tilt, the others within 0.3 rad; zero rates at the reference; the reference
    opposite the attitude when saturating; near ±90° pitch for the Euler laws."""
    import numpy as np
    from symquad import attitude as att
    from symquad.codegen import harness
    P, G = params.load(), gains_mod.load()
    vecs, classes = harness.vectors("bs_euler", P, G, 60, with_classes=True)
    assert classes[:10] == list(harness.CLASSES)
    lay = harness.layout("bs_euler")
    tilt = {}
    for v, c in zip(vecs, classes):
        a = lay.split(v)
        eta = att.quaternion_to_euler(np.asarray(a["meas"][:4]))
        tilt.setdefault(c, []).append(np.abs(eta[:2]).max())
        if c == "at_reference":
            assert np.all(np.asarray(a["meas"][4:]) == 0)
        if c == "near_singular":
            assert np.pi / 2 - 0.21 < abs(eta[1]) < np.pi / 2 - 0.019
    assert max(tilt["envelope"]) > 0.6
    for c in ("at_reference", "saturating", "small_error"):
        assert max(tilt[c]) <= 0.3 + 1e-6, c


def test_batch_counts_error_steps_apart_from_saturated_ones():
    import numpy as np
    from symquad import compiled, laws
    c = compiled.load("bs_euler")
    x0 = np.zeros(13)
    x0[6] = 1.0
    bad = np.array(laws.reference("bs_euler", [0.0, 0.0, 0.0]), float)
    bad[6] = 1e3                                                    # reference acceleration out of range
    res = c.batch(np.array([x0]), bad, 12)
    assert res["err_steps"].tolist() == [12] and res["sat_steps"].tolist() == [0]


def test_ir_squares_but_keeps_other_powers():
    """Stage 2 prints x^2 as one multiplication and keeps a non-integer power a power."""
    import casadi as ca
    from symquad.codegen import graph
    x = ca.SX.sym("x")
    for p, want in ((2, "sq"), (2.5, "constpow")):
        k = graph.to_ir(ca.Function("f", [x], [ca.constpow(x, p)]))
        ops = [i.op for i in k.body if i.op not in ("input", "output")]
        assert ops == [want], (p, ops)


def test_ref_offset_only_for_contiguous_fields(monkeypatch):
    """The step passes symquad_ref to the kernel as it lies only when the kind's fields follow
    each other in the struct in the kind's order (offsets from symquad/abi.py)."""
    from symquad import abi
    assert generate.ref_offset("euler") == 0 and generate.ref_offset("quat") == 9
    kinds = dict(abi.REF_KINDS, rates=("euler_rate", "euler_acc"), gap=("euler", "q"),
                 swapped=("omega", "q"), tail=("omega", "thrust"))
    monkeypatch.setattr(abi, "REF_KINDS", kinds)
    assert generate.ref_offset("rates") == 3
    assert generate.ref_offset("tail") == 13
    assert generate.ref_offset("gap") is None
    assert generate.ref_offset("swapped") is None
