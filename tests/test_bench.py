"""The AVR bench (simavr, cycle-exact, deterministic): vector classes and per-law cycle bounds.

The bounds are the measured maxima of the whole public step over every class, the searched
one included (README "Benchmark"), plus 1 %:
a change to the generator, the laws or the wrapper that costs cycles fails here."""
from __future__ import annotations

import pytest

from symquad import laws
from symquad.codegen import bench, harness, search

# law: (step cycles max, kernel / baseline max ratio), measured by `symquad bench --target avr`
MEASURED = {"bs_euler": (17647, 0.457), "afibs_euler": (35494, 0.38), "bs_quat": (13538, 0.549), "afbs_quat": (27718, 0.364)}


@pytest.fixture(scope="module")
def res():
    return bench.run_avr_bench()   # the README run: 60 hover + 40 envelope/edge vectors


@pytest.mark.parametrize("law", laws.LAWS)
def test_step_cycles_within_the_measured_bound(res, law):
    e = res["laws"][law]
    bound, ratio = MEASURED[law]
    assert e["cycles"]["max"] <= bound * 1.01, e["cycles"]
    assert e["cycles"]["max"] > bound * 0.9        # the bound is the measurement, not slack
    # the searched class (committed winners of `symquad bench --search`) is the worst case,
    # above the hover class (every √ and 4 rules per fuzzy basis), within 1 % the worst of the
    # drawn ones (bs_euler's envelope class edges it by 0.5 % on the target's own soft-float)
    assert e["classes"]["hover"]["n"] >= 50
    assert e["classes"]["searched"]["n"] == search.KEEP
    assert e["classes"]["searched"]["cycles"]["max"] == e["cycles"]["max"]
    assert e["classes"]["hover"]["cycles"]["max"] >= 0.99 * max(
        c["cycles"]["max"] for k, c in e["classes"].items() if k != "searched")
    assert {"hover", "envelope", "saturating", "small_error", "searched"} <= set(e["classes"]) <= \
        {"hover", *harness.CLASSES, "envelope_low_tilt", "searched"}
    assert sum(c["n"] for c in e["classes"].values()) == res["vectors"]
    assert e["kernel_vs_baseline"]["max"] <= ratio + 0.01
    assert e["kernel_vs_baseline"]["max"] == pytest.approx(
        e["kernel_cycles"]["max"] / e["baseline"]["cycles"]["max"], abs=1e-3)
    # the static bound (tests/test_wcet.py checks it per vector) and its ratio are reported
    assert e["wcet_cycles"] >= e["cycles"]["max"]
    assert e["wcet_vs_measured"] == pytest.approx(e["wcet_cycles"] / e["cycles"]["max"], abs=1e-3)


def test_hover_vectors_clip_no_rotor(res):
    assert all(s == [0] for s in (sorted({st for st in res["laws"][l]["statuses"]})[:1]
                                  for l in laws.LAWS))


def test_whole_loop_per_law(res):
    """The example firmware's whole loop with each law (issue 22): this bench's step maximum +
    the estimator's and the board's I/O of target.toml [timing] (the searched figures), and the
    control rate it reaches."""
    from symquad.codegen import targets
    tgt = targets.get(res["target"])
    t = tgt.timing
    for law in laws.LAWS:
        lp = res["laws"][law]["loop"]
        assert lp["law_cycles"] == res["laws"][law]["cycles"]["max"]
        assert lp["cycles"] == lp["law_cycles"] + t["estimator_update_max"][lp["estimator"]] + t["board_io_max"]
        assert lp["max_rate_hz"] == tgt.f_cpu // lp["cycles"]
        assert lp["fits_rate"] == (lp["cycles"] <= tgt.f_cpu / res["rate_hz"])
