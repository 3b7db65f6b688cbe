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
