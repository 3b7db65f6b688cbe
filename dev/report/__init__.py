"""``python -m dev.report``: the documentation's measured figures, regenerated from a run.

A development tool of the repository, not shipped in the wheel (it rewrites the repository's
README and docs/ pages): ``python -m dev.report [--only NAME] [--check] [--cheap] [--list]
[--root DIR]`` from the repository root.

Each figure of the README and of the guides in ``docs/`` lives in a marked section::

    <!-- symquad-report:NAME -->
    ...generated Markdown...
    <!-- /symquad-report:NAME -->

and :data:`SECTIONS` is the one table of them: per NAME, the function that measures and renders
it and the page (a path from the repository root) whose markers hold it.  A new section is one
line of that table (its page named there) plus its two markers in that page.  ``update``
rewrites the sections in place (nothing else of a page changes); ``check`` compares them with
a fresh run.  Sections are *deterministic* (fixed-step simulations, simavr cycle counts, the
audit's counts, the Arduino-core build's sizes: the same on every run of the same tree) or
*machine-dependent* (host throughputs, written as ratios measured in one run, with the law and
the machine named); only the deterministic ones are compared.  The *cheap* ones (seconds) are
compared by the test suite (``tests/test_report.py``); ``python -m dev.report --check``
compares them all.
"""
from __future__ import annotations

import dataclasses
import functools
import json
import math
import platform
import re
from pathlib import Path
from typing import Callable

from symquad.closedloop import NEVER   # a settle time (or a minimum rate) that never comes


@dataclasses.dataclass(frozen=True)
class Section:
    name: str
    title: str
    render: Callable[[], str]
    cheap: bool = True
    deterministic: bool = True
    page: str | None = None     # the page holding its markers, from the repository root


# the pages the sections live in (README.md and the guides of the documentation site)
README = "README.md"
MODELS = "docs/guides/models.md"
SIMULATION = "docs/guides/simulation.md"
FIRMWARE = "docs/guides/firmware.md"
PERFORMANCE = "docs/guides/performance.md"
ESTIMATION = "docs/guides/estimation.md"
PYTHON_API = "docs/guides/python-api.md"
AUDIT = "docs/guides/audit.md"
DEVELOPMENT = "docs/guides/development.md"


def _fmt_s(v: float, digits: int = 2) -> str:
    return NEVER if v is None or math.isinf(v) else f"{v:.{digits}f}"


def _int(n: int) -> str:
    return f"{n:,}"


# -- the configurations the README's closed-loop tables are about -----------------------------

def _configs():
    from symquad.laws import gains as gains_mod
    G = gains_mod.load()
    lam = G["afibs_euler"]["lambda"]
    return [("bs_euler", "thesis", G), ("bs_quat", "symquad", G), ("afbs_quat", "symquad", G),
            ("afibs_euler", f"thesis (λ = {lam[0]:g}), bounded adaptation (default)", G),
            ("afibs_euler", f"thesis (λ = {lam[0]:g}), `projection=off` (thesis-exact)",
             G.replace("afibs_euler", projection=False)),
            ("afibs_euler", "λ = 1e4", G.replace("afibs_euler", **{"lambda": (1e4, 1e4, 1e4)}))]


def _metrics(law, G, scenario, duration=5.0):
    from symquad import closedloop as cl
    from symquad import params as params_mod
    return cl.run(law, scenario, duration=duration, params=params_mod.load(), gains=G).metrics()


def _saturation(m) -> str:
    frac = m["saturated_fraction"]
    if frac == 0.0:
        return "none"
    if frac >= 1.0:
        return "100 %"
    return f"{100 * frac:.1f} %, until {m['saturation_end_s']:.2f} s"


def settle() -> str:
    from symquad import closedloop as cl
    lines = ["| law | gains | regulate settle (s) roll / pitch / yaw | overshoot (rad) max | saturated |",
             "|---|---|---|---|---|"]
    for law, label, G in _configs():
        m = _metrics(law, G, "regulate")
        st = " / ".join(_fmt_s(a["settle_s"]) for a in m["axes"].values())
        ov = max(a["overshoot_rad"] for a in m["axes"].values())
        lines.append(f"| {law} | {label} | {st} | {ov:.3f} | {_saturation(m)} |")
    lines.append("")
    lines.append(f"(`symquad simulate --controller LAW [--gain ...] --json` at "
                 f"{_configs()[0][2].rate_hz:g} Hz for 5 s; settle: |error| stays below "
                 f"{100 * cl.REGULATE_SETTLE_FRACTION:g} % of its initial value; `{NEVER}`: not "
                 "within the run, null in JSON.)")
    return "\n".join(lines)


def sine() -> str:
    from symquad import closedloop as cl
    law, label, G = _configs()[3]
    m = _metrics(law, G, "sine")
    st = [a["settle_s"] for a in m["axes"].values()]
    met = all(s <= 1.5 for s in st)
    return (f"`sine`, {law} with the thesis gains: {' / '.join(_fmt_s(s) for s in st)} s "
            f"(band {cl.SINE_SETTLE_BAND:g} rad; claim: 1.5 s, {'met' if met else 'not met'}).")


def min_rate() -> str:
    from symquad import closedloop as cl
    from symquad import params as params_mod
    lines = ["| law | gains | min rate (Hz) |", "|---|---|---|"]
    for law, label, G in _configs():
        r = cl.find_min_rate(law, params=params_mod.load(), gains=G)
        lines.append(f"| {law} | {label} | {_fmt_s(r, 0)} |")
    lines.append("")
    lines.append("(`symquad simulate --controller LAW --find-min-rate`: the lowest whole rate, by bisection "
                 "on 10–1000 Hz, at which every axis settles within 3 s in `regulate`, among the rates "
                 "`symquad generate` accepts for the gains (whole rates the timer and the sensor can "
                 "run at, where the gains' discrete-time conditions hold: dt·k < 2 needs more than "
                 "50 Hz for k = 100).)")
    return "\n".join(lines)


def bench_avr() -> str:
    from symquad.codegen import bench
    res = bench.run_avr_bench()
    lines = ["| law | step cycles min / median / max | hover max | envelope max | edge max | searched max "
             "| max rate (Hz) | kernel max | baseline max | kernel / baseline | flash (B) | SRAM (B) | stack (B) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for law, e in res["laws"].items():
        c, b, cl = e["cycles"], e["baseline"], e["classes"]
        edge = max(v["cycles"]["max"] for k, v in cl.items() if k not in ("hover", "envelope", "searched"))
        found = _int(cl["searched"]["cycles"]["max"]) if "searched" in cl else "—"
        lines.append(f"| {law} | {_int(c['min'])} / {_int(c['median'])} / {_int(c['max'])} | "
                     f"{_int(cl['hover']['cycles']['max'])} | {_int(cl['envelope']['cycles']['max'])} | "
                     f"{_int(edge)} | {found} | {res['f_cpu'] / c['max']:.0f} | {_int(e['kernel_cycles']['max'])} | "
                     f"{_int(b['cycles']['max'])} | {e['kernel_vs_baseline']['max']:.2f} | "
                     f"{_int(e['flash_bytes'])} | {e['sram_bytes']} | {e['stack_bytes']} |")
    lines += ["", "Timing guarantee per step (`symquad bench --target avr --json`: `wcet_cycles`, the "
              "static bound of `symquad.codegen.wcet` on the bench ELF linked from the firmware's "
              "own objects; leaves from the cost table `codegen/targets/atmega2560/costs.json`):", "",
              f"| law | bound (cycles) | measured max | bound / measured | within 400 Hz (40,000) "
              f"| budget at {res['rate_hz']:g} Hz | bound within it | rate the bound allows (Hz) "
              "| worst path: mul / add+sub / div / sqrt calls (their cycles) | not proven not subnormal |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for law, e in res["laws"].items():
        w = e["wcet_cycles"]
        pc, pn = e["wcet_path_cycles"], e["wcet_path"]

        def calls(*names):
            return f"{sum(pn.get(n, 0) for n in names)} ({_int(sum(pc.get(n, 0) for n in names))})"
        lines.append(f"| {law} | {_int(w)} | {_int(e['cycles']['max'])} | {e['wcet_vs_measured']:.2f} | "
                     f"{'yes' if w <= res['f_cpu'] / 400 else 'no'} | "
                     f"{_int(res['budget_cycles'])} | {'yes' if w <= res['budget_cycles'] else 'no'} | "
                     f"{res['f_cpu'] / w:.0f} | {calls('__mulsf3')} / {calls('__addsf3', '__subsf3')} / "
                     f"{calls('__divsf3')} / {calls('sqrt')} | "
                     f"{sum((e.get('wcet_unproven') or {}).values())} |")
    lines += ["", "(The bound is the longest path through the step's machine code with each soft-float "
              "call at its cost-table worst case — a product by a constant the code loads at its "
              "exponent's figure, a call whose operands the analysis proves not subnormal at the "
              "figure over not-subnormal operands (the firmware's arithmetic flushes tiny results "
              "to zero and the kernels read their inputs flushed; the last column counts the calls "
              "on the worst path charged over subnormal operands too); `wcet_cycles` is also in each "
              "law file's header.  The gap to the measured maximum is the routines' slowest "
              "not-subnormal classes summed along the path (long alignments, deep cancellations), "
              "which no input need reach all at once; add, subtract, multiply, divide and square "
              "root are the target's own routines (`fplib.S`, emitted into `symquad_io.c`: shifts "
              "by whole bytes and at most 7 single bits, the root from a table, one Newton step and "
              "its exact remainder).)"]
    fw = res["firmware"]
    n = {k: v["n"] for k, v in next(iter(res["laws"].values()))["classes"].items()}
    within = [law for law, e in res["laws"].items() if e["cycles"]["max"] <= res["budget_cycles"]]
    lines += ["", f"Vectors per law: {res['vectors']} ({', '.join(f'{v} {k}' for k, v in n.items())}). "
              f"Budget ({res['rate_hz']:g} Hz = {_int(res['budget_cycles'])} cycles per step, at the "
              f"slowest vector): within it {', '.join(within) or 'none'}; above it "
              f"{', '.join(l for l in res['laws'] if l not in within) or 'none'}.  The four law "
              f"objects take {_int(sum(e['flash_bytes'] for e in res['laws'].values()))} B of flash together, "
              f"plus {_int(res['shared_flash_bytes'])} B they share (`symquad_io.c`: input checks, "
              "safe command, ESC/RC mappings, the Euler laws' atan2).",
              "", f"Example firmware ({fw['example_law']}, all four laws compiled, unused code "
              f"garbage-collected): {_int(fw['flash_bytes'])} B flash, {fw['sram_bytes']} B static SRAM "
              "(the whole image `make -C firmware_out` builds: board support and estimators included, "
              "the states static in `symquad_apm26.c`)."]
    return "\n".join(lines)


FIXED_LAWS = ("bs_quat", "afbs_quat")
FIXED_FUZZ_N = 1_000_000


def _f2(x: float) -> str:
    """x to 2 decimals, or — where no bound exists (float32_bound has no form of rule bases)."""
    return "—" if math.isnan(x) else f"{x:.2f}"


def fixed_backend() -> str:
    """The fixed-point backend (codegen/fixedpoint.py) against float32 per law it covers: the
    bench's step cycles (simavr, all vectors), flash, the computed bounds on |Ω − Ω_exact| and
    the errors measured on 1e6 valid vectors (codegen/fixed_check.py), the formats."""
    import tempfile
    from symquad import sweep
    from symquad.codegen import bench, fixed_check
    from symquad.laws import gains as gains_mod
    fl = bench.run_avr_bench()
    fx = bench.run_avr_bench(laws=FIXED_LAWS, backend="fixed")
    lines = ["| law | float32 step max | fixed step max | fixed / float | float32 flash (B) | fixed flash (B) "
             "| float32 bound (rad/s) | float32 measured | fixed bound (rad/s) | fixed measured | measured / bound "
             "| formats (narrowest .. widest) | sweep success float32 / fixed |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory(prefix="symquad-report-") as d:
        gp = Path(d) / "fixed_gains.toml"
        gp.write_text(gains_mod.DEFAULT_PATH.read_text(encoding="utf-8").replace(
            "[control]\n", '[control]\nbackend = "fixed"\n', 1), encoding="utf-8")
        success = {law: (sweep.run(law, SWEEP_N, workers=0)[1]["success_rate"],
                         sweep.run(law, SWEEP_N, workers=0, gains_path=str(gp))[1]["success_rate"])
                   for law in FIXED_LAWS}
    for law in FIXED_LAWS:
        a, b = fl["laws"][law], fx["laws"][law]
        mf = fixed_check.measure(law, FIXED_FUZZ_N, backend="float")
        mx = fixed_check.measure(law, FIXED_FUZZ_N, backend="fixed")
        eb = b["error_bound"]
        lines.append(f"| {law} | {_int(a['cycles']['max'])} | {_int(b['cycles']['max'])} | "
                     f"{b['cycles']['max'] / a['cycles']['max']:.2f} | {_int(a['flash_bytes'])} | "
                     f"{_int(b['flash_bytes'])} | {_f2(max(mf['bound_rad_s']))} | "
                     f"{max(mf['measured_max_rad_s']):.3f} | {eb['max_rad_s']:.2f} | "
                     f"{max(mx['measured_max_rad_s']):.3f} | {max(mx['ratio']):.2f} | "
                     f"{eb['formats']['narrowest']} .. {eb['formats']['widest']} | "
                     f"{100 * success[law][0]:.2f} % / {100 * success[law][1]:.2f} % |")
    lines += ["", "Static timing bound (`symquad bench --target avr --backend fixed --json`: `wcet_cycles`, "
              "`kernel_wcet_cycles`) and where the error bound comes from (`error_budget`: the worst rotor's "
              "√ radicand error E in (rad/s)², the share of the float → Q input conversions, the largest "
              "single contributions, reverse-mode sensitivity × each operation's own rounding, "
              "`fixedpoint.contributions`):", "",
              "| law | step bound (cycles) | step measured max | kernel bound | kernel measured max | "
              "kernel bound / measured | E ((rad/s)²) | input conversions alone (rad/s) | largest contributions (±(rad/s)²) |",
              "|---|---|---|---|---|---|---|---|---|"]
    for law in FIXED_LAWS:
        b = fx["laws"][law]
        bud = b["error_bound"]["error_budget"]
        top = ", ".join(f"{t['op'].split()[0]} {t['format']} {t['half_width']:.3f}" for t in bud["top"][:3])
        lines.append(f"| {law} | {_int(b['wcet_cycles'])} | {_int(b['cycles']['max'])} | "
                     f"{_int(b['kernel_wcet_cycles'])} | {_int(b['kernel_cycles']['max'])} | "
                     f"{b['kernel_wcet_vs_measured']:.3f} | {bud['radicand_error']:.3f} | "
                     f"{bud['input_conversions_rad_s']:.3f} | {top} |")
    lines += ["", f"Bounds: per rotor, the largest of the four, over the whole declared input domain; measured: "
              f"the largest |Ω − Ω_exact| over {FIXED_FUZZ_N:,} valid vectors (seed 23), Ω_exact the kernel "
              f"evaluated in float64; sweep: `symquad sweep --controller LAW --n {SWEEP_N:,}` (default "
              "uncertainties, `regulate`, seed 0) with each backend's gains file; afbs_quat's vectors carry its adaptive state "
              "(every centre, scale and gain estimate of the state check's box), its float32 bound is — (the analysis has no "
              "form of the rule bases' C).  The issue's target, 0.46 rad/s (half an ESC step), is not met: see "
              "\"What limits the bound\" below."]
    return "\n".join(lines)


SWEEP_N = 10_000
FIXED_EST_FUZZ_N = 1_000_000


def fixed_estimators() -> str:
    """The estimators' fixed-point backend (codegen/fixed_estimator.py) against float32: worst
    update cycles (simavr, vectors and the bench's search), flash, SRAM, the computed per-update
    bounds and the errors measured on 1e6 valid vectors (codegen/fixed_est_check.py), formats."""
    from symquad.codegen import est_bench, fixed_est_check
    from symquad.laws import gains as gains_mod
    fl = _est_bench()["estimators"]
    fx = est_bench.run(gains=gains_mod.load().with_backend("fixed"))["estimators"]
    from symquad import params as params_mod
    from symquad.codegen import fixed_estimator, generate
    P, G = params_mod.load(), gains_mod.load()
    lines = ["| estimator | float32 worst | fixed worst | fixed / float | target | float32 flash (B) | "
             "fixed flash (B) | SRAM (B) | bound \\|q − q_exact\\| | measured | measured / bound | "
             "bound at the control rate | bias bound / measured (rad/s) | \\|q\\|² − 1 bound / measured | "
             "fixed vs float32 after 200 s: angle / tilt (rad) | products 32-bit / 16-bit "
             "| formats (narrowest .. widest) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, b in fx.items():
        if b.get("backend") != "fixed":
            continue
        a = fl[name]
        eb = b["error_bound"]
        m = fixed_est_check.measure(name, FIXED_EST_FUZZ_N)
        got, bd = m["measured"], m["bound"]
        fe = fixed_estimator.accumulation(name, P, G, generate.LIMITS,
                                          fixed_estimator.fixed_estimator(name, P, G, generate.LIMITS))
        dr = fixed_est_check.drift(name, int(200 * G.rate_hz))
        lines.append(f"| {name} | {_int(a['worst_cycles'])} | {_int(b['worst_cycles'])} | "
                     f"{b['worst_cycles'] / a['worst_cycles']:.2f} | {_int(b['budget_cycles'])} | "
                     f"{_int(a['flash_bytes'])} | {_int(b['flash_bytes'])} | {b['sram_bytes']} | "
                     f"{bd['q']:.2e} | {got['q']:.2e} | {m['ratio']['q']:.3f} | {fe.q_bound_at_rate:.2e} | "
                     f"{bd['bias']:.1e} / {got['bias']:.1e} | {bd['norm2']:.2e} / {got['norm2']:.2e} | "
                     f"{dr['angle']:.1e} / {dr['tilt']:.1e} | "
                     f"{eb['ops']['mul']} / {eb['ops']['mul16']} | "
                     f"{eb['formats']['narrowest']} .. {eb['formats']['widest']} |")
    others = [n for n, b in fx.items() if b.get("backend") != "fixed"]
    lines += ["", f"Cycles: `symquad bench --target avr --backend fixed --json` (the whole update with its "
              f"checks, the largest of the vectors and of the search); bounds: per update, on the states the "
              f"update writes, every input it accepts; measured: the largest error over "
              f"{FIXED_EST_FUZZ_N:,} valid vectors (seed 23) against the kernel evaluated in float64, "
              f"\\|q\\|² of every dequantised output; at the control rate: the same program's bound with dt = "
              f"1/rate_hz; after 200 s: `fixed_est_check.drift`, the same noisy motion through both compiled "
              f"updates (the accumulated difference: yaw is unobserved, the tilt's slow modes sum the "
              f"per-update bound {fe.gain_sum:,.0f} times in the worst case, Σ‖Jᵏ‖ of the update linearised at rest, "
              f"so no useful worst-case bound over time exists at these gains)." + (f"  Not in this backend yet (float32 under "
              f"`backend = \"fixed\"`): {', '.join(others)}." if others else "")]
    return "\n".join(lines)


def sweeps() -> str:
    """10,000 runs per law of ``symquad sweep`` with the default uncertainties (seeded:
    deterministic), in this process."""
    import tempfile
    import numpy as np
    from symquad import sweep
    from symquad.laws import gains as gains_mod
    lines = ["| law | gains | success | diverged | settle p50 (s) | final error p95 / max, not "
             "diverged (rad) | runs not settled in 3 s, roll / pitch / yaw |",
             "|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory(prefix="symquad-report-") as d:
        lam = Path(d) / "lambda1e4.toml"
        lam.write_text(gains_mod.DEFAULT_PATH.read_text(encoding="utf-8")
                       + "\n[afibs_euler]\nlambda = [1e4, 1e4, 1e4]\n", encoding="utf-8")
        for law, label, gp in (("bs_euler", "thesis", None), ("bs_quat", "symquad", None),
                               ("afbs_quat", "symquad", None),
                               ("afibs_euler", "thesis (λ = 10), bounded adaptation", None),
                               ("afibs_euler", "λ = 1e4, bounded adaptation", str(lam))):
            t, s = sweep.run(law, SWEEP_N, workers=0, gains_path=gp)
            ok = ~np.asarray(t["diverged"], bool)
            fe = np.asarray(t["final_error_rad"] if "final_error_rad" in t else
                            np.max([t[f"final_error_rad_{a}"] for a in ("roll", "pitch", "yaw")], axis=0))[ok]
            late = [int(np.sum(~(np.asarray(t[f"settle_s_{a}"], float) <= 3.0))) for a in ("roll", "pitch", "yaw")]
            fe_txt = f"{np.percentile(fe, 95):.4f} / {fe.max():.4f}" if fe.size else "—"
            lines.append(f"| {law} | {label} | {100 * s['success_rate']:.2f} % | {_int(s['diverged'])} | "
                         f"{_fmt_s(s['settle_s']['p50'])} | {fe_txt} | {' / '.join(_int(x) for x in late)} |")
    lines += ["", f"(`symquad sweep --controller LAW --n {SWEEP_N:,} --json`, default uncertainties, "
              "`regulate`, 5 s, seed 0.)"]
    return "\n".join(lines)


def _gain_text(v) -> str:
    vals = v if isinstance(v, (list, tuple)) else [v]
    return "[" + ", ".join(f"{x:.3g}" for x in vals) + "]" if isinstance(v, (list, tuple)) else f"{v:.3g}"


def tuning() -> str:
    """Per law with a tuned gains file (symquad/data/tuned/LAW.toml, written by ``symquad
    tune``): shipped vs tuned gains (the searched entries), the held-out sweep figures that
    ``symquad tune`` recorded in the file's provenance (both gains on the same fresh sweep),
    and the thesis' nominal claims recomputed here with the tuned gains."""
    from symquad import params as params_mod
    from symquad import tune
    from symquad.laws import gains as gains_mod
    from symquad.laws import registry
    P = params_mod.load()
    shipped = gains_mod.load()
    lines = ["| law | trials × runs | gains: shipped → tuned | held-out success: shipped → tuned | "
             "diverged | settle p50 / p95 (s): shipped → tuned | tuned: regulate / sine settle, "
             "slowest axis (s) |", "|---|---|---|---|---|---|---|"]
    fmt = lambda v: NEVER if v is None else f"{v:.2f}"  # noqa: E731
    rates = set()
    for law in registry.names():
        path = tune.TUNED_DIR / f"{law}.toml"
        if not path.is_file():
            continue
        prov = tune.read_provenance(path)
        G = gains_mod.load(path)
        rates.add(G.rate_hz)
        searched = [g.name for g in registry.get(law).gains
                    if G[law][g.name] != shipped[law][g.name]]
        gains_txt = "<br>".join(f"{k} {_gain_text(shipped[law][k])} → {_gain_text(G[law][k])}"
                                for k in searched)
        h = prov["holdout"]
        a, b = h["shipped"], h["tuned"]
        c = tune.claims(law, P, G)
        cl_txt = " / ".join(f"{max(c[sc]['settle_s']):.2f} ({'met' if c[sc]['met'] else 'NOT met'})"
                            for sc, _ in tune.CLAIMS)
        lines.append(
            f"| {law} | {prov['trials']} × {_int(prov['runs_per_trial'])} | {gains_txt} | "
            f"{100 * a['success_rate']:.2f} % → **{100 * b['success_rate']:.2f} %** | "
            f"{_int(a['diverged'])} → {_int(b['diverged'])} | "
            f"{fmt(a['settle_s']['p50'])} / {fmt(a['settle_s']['p95'])} → "
            f"{fmt(b['settle_s']['p50'])} / {fmt(b['settle_s']['p95'])} | {cl_txt} |")
    lines += ["", f"(Held-out: {_int(tune.HOLDOUT_MIN)} runs of `symquad sweep --controller LAW "
              f"--n 10000 --seed {tune.HOLDOUT_OFFSET} [--gains symquad/data/tuned/LAW.toml]`, "
              "default uncertainties, `regulate`, 5 s, at the file's control rate (all "
              f"{', '.join(sorted({f'{r:g} Hz' for r in rates}))}) — a seed no trial saw; the figures are those "
              "recorded in each file's provenance, the command in its header (a file tuned at another "
              "rate says so in its provenance's rate_note, with the held-out rerun). "
              f"Claims: `symquad simulate --controller LAW --gains symquad/data/tuned/LAW.toml "
              "[--scenario sine]`, limits 3 s / 1.5 s.)"]
    return "\n".join(lines)


ESTIMATOR_SWEEP_N = 1000
ESTIMATOR_AHRS_GAIN = (1.0, 0.3)    # mahony (k_P rad/s, k_I rad/s^2): the ahrs package's defaults
ESTIMATOR_EXACT_ACCEL = tuple(f"accel_{k}_{a}=fixed:0" for k in ("bias", "scale") for a in "xyz")
"""The accelerometer without bias or scale error (the estimator's tilt reference exact)."""
ESTIMATOR_EXACT_GYRO = tuple(f"gyro_scale_{a}=fixed:0" for a in "xyz")
"""The gyro without scale error (its offset the start-up calibration removes anyway)."""
ESTIMATOR_QUIET = ("gyro_noise_density=fixed:8.73e-5", "accel_noise_density=fixed:0.00392")
"""The datasheet's noise densities in flight (no frame vibration)."""


@functools.lru_cache(maxsize=None)
def _est_bench() -> dict:
    """``symquad bench --target avr``'s estimator figures (est_bench.run), once per report run
    (the sections estimators and estimator_figures share it)."""
    from symquad.codegen import est_bench
    return est_bench.run()


@functools.lru_cache(maxsize=None)
def _loop_figures(law: str, est, unc: tuple = ()) -> tuple[dict, dict | None]:
    """(simulate --compiled's metrics, seed 0, regulate 5 s; the sweep's summary of
    ESTIMATOR_SWEEP_N runs with ``unc``, None when ``unc`` is None) of ``law`` with the shipped
    parameters and gains, through ``est`` (None: the attitude-noise model); once per report run."""
    from symquad import compiled, sweep
    from symquad import laws as laws_mod
    from symquad import params as params_mod
    P = params_mod.load()
    G = laws_mod.load_gains()
    ctl = compiled.load(law, params=P, gains=G)
    m, _ = sweep.simulate_compiled(law, {}, 0, "regulate", 5.0, params=P, gains=G, controller=ctl,
                                   estimator=est)
    summ = None
    if unc is not None:
        _, summ = sweep.run(law, ESTIMATOR_SWEEP_N, uncertainty=unc, workers=0, estimator=est)
    return m, summ


def estimator_loop() -> str:
    """Closed-loop settle and sweep success per law with each estimator in the loop (through
    the IMU model, sim_imu.c, on the plant with its rotor drag; started as the firmware, with
    the gyro calibration at rest and the estimate at the accelerometer's tilt, yaw 0) against
    the attitude-noise model, all in the compiled sweep loop (``symquad simulate --compiled``,
    ``symquad sweep``; seeded: deterministic), and what limits the sweep with an estimator:
    the same sweep with the accelerometer's errors, then the gyro's scale errors, then the
    flight vibration taken out."""
    from symquad import compiled, sweep
    from symquad import laws as laws_mod
    from symquad import params as params_mod
    P = params_mod.load()
    G = laws_mod.load_gains()
    ests = compiled.estimator_names()
    default_est = G.data.get("estimation", {}).get("default", "mahony")
    noisy = {"attitude_noise": 0.003, "gyro_noise": 0.0009}
    # (label, estimator, run values for the settle, gains, sweep uncertainties or None: no sweep)
    loops = ([("attitude-noise model, truth", None, {}, G, ()),
              ("attitude-noise model, 0.003 rad + gyro 0.0009 rad/s", None, noisy, G, None)]
             + [(f"IMU (MPU-6000 datasheet) + `{e}`", e, {}, G, ()) for e in ests])
    if default_est in ests:
        loops += [(f"IMU + `{default_est}`, accelerometer exact (bias, scale 0)", default_est, {}, G,
                   ESTIMATOR_EXACT_ACCEL),
                  (f"IMU + `{default_est}`, accelerometer exact, gyro scale exact", default_est, {}, G,
                   ESTIMATOR_EXACT_ACCEL + ESTIMATOR_EXACT_GYRO),
                  (f"IMU + `{default_est}`, as above, no vibration (datasheet noise in flight)",
                   default_est, {}, G, ESTIMATOR_EXACT_ACCEL + ESTIMATOR_EXACT_GYRO + ESTIMATOR_QUIET),
                  (f"IMU + `{default_est}`, the thesis' plant (rotor_drag = 0)", default_est,
                   {"rotor_drag": 0.0}, G, None)]
    if "mahony" in ests:
        ahrs = {"k_P": ESTIMATOR_AHRS_GAIN[0], "k_I": ESTIMATOR_AHRS_GAIN[1]}
        loops.append((f"IMU + `mahony`, k_P = {ahrs['k_P']:g}, k_I = {ahrs['k_I']:g} (the ahrs "
                      "package's)", "mahony", {}, G.replace("mahony", **ahrs), None))
    lines = ["| law | measurement | regulate settle (s) roll / pitch / yaw | final error max (rad) | "
             f"sweep success ({ESTIMATOR_SWEEP_N:,} runs) | diverged |", "|---|---|---|---|---|---|"]
    for law in laws_mod.LAWS:
        for label, est, values, g, unc in loops:
            if not values and g is G:
                m, summ = _loop_figures(law, est, unc)
            else:
                ctl = compiled.load(law, params=P, gains=g)
                m, _ = sweep.simulate_compiled(law, values, 0, "regulate", 5.0, params=P, gains=g,
                                               controller=ctl, estimator=est)
                summ = None
                if unc is not None:
                    _, summ = sweep.run(law, ESTIMATOR_SWEEP_N, uncertainty=unc, workers=0,
                                        estimator=est)
            st = " / ".join(_fmt_s(m["axes"][a]["settle_s"]) for a in ("roll", "pitch", "yaw"))
            fe = max(m["axes"][a]["final_error_rad"] for a in ("roll", "pitch", "yaw"))
            if summ is None:
                sw = dv = "—"
            else:
                sw = f"{100 * summ['success_rate']:.1f} %"
                dv = _int(summ["diverged"])
            lines.append(f"| {law} | {label} | {st} | {fe:.4f} | {sw} | {dv} |")
    fmt = lambda u: ", ".join(f"`{x}`" for x in u)  # noqa: E731
    lines += ["", "(Settle: `symquad simulate --compiled --controller LAW [--estimator EST] "
              "[--plant-rotor-drag-scale 0]`, the IMU at the parameter file's datasheet figures, "
              "seed 0; sweep: `symquad sweep --controller LAW --n "
              f"{ESTIMATOR_SWEEP_N} [--estimator EST] [--uncertainty ...]`, default uncertainties "
              "(with an estimator the IMU's raw gyro offsets, accelerometer biases, scale errors "
              "and noise densities replace the attitude and gyro noise), `regulate`, 5 s, seed 0; "
              f"accelerometer exact: {fmt(ESTIMATOR_EXACT_ACCEL)}; gyro scale exact: "
              f"{fmt(ESTIMATOR_EXACT_GYRO)}; no vibration: {fmt(ESTIMATOR_QUIET)}.  Estimators "
              "built: " + (", ".join(f"`{e}`" for e in ests) or "none") + ".)",
              "", "Every run with an estimator starts as the firmware: the gyro offsets calibrated "
              "at rest (so the raw offset, however large, is gone but for the noise's mean over the "
              "samples), the estimate at the accelerometer's tilt with yaw 0, the law's reference "
              "relative to that heading.  What then keeps a run out of the 2 % band (1–6 mrad) is "
              "the sensors' accuracy, not the law: the accelerometer's residual bias and ±3 % scale "
              "error tilt the start and the slow correction's reference by milliradians, the "
              "gyro's ±3 % scale error turns the 0.1–0.45 rad of the transient into as many "
              "milliradians of error that the slow accelerometer correction (and, in yaw, "
              "nothing) takes back within the run, and frame vibration (noise up to 10× the "
              "datasheet's) adds its own; the rows above take them out one by one."]
    return "\n".join(lines)


def law_table() -> str:
    """The law table, from the law registry."""
    from symquad.laws import registry
    return registry.markdown_table()


def wcet_costs() -> str:
    """The ATmega2560's cost table of runtime routines (codegen/costtable.py), as stored."""
    import json
    from symquad.codegen import costtable
    t = json.loads(costtable.path().read_text(encoding="utf-8"))
    lines = ["| routine | worst case (cycles) | best (cycles) | operand vectors | worst operands (bits) "
             "| no operand subnormal: worst (vectors) | subnormal results |",
             "|---|---|---|---|---|---|---|"]
    for r, e in t["routines"].items():
        ns = e.get("not_subnormal")
        ns_txt = f"{_int(ns['cycles'])} ({_int(ns['vectors'])})" if ns else "—"
        sub = e.get("subnormal_results")
        lines.append(f"| `{r}` | {_int(e['cycles'])} | {e['min']} | {_int(e['vectors'])} | "
                     f"`{e['worst_operands'][0]}`, `{e['worst_operands'][1]}` | {ns_txt} | "
                     f"{'—' if sub is None else _int(sub)} |")
    lines += ["", "With a known constant operand (the figure the bound uses at a call where the code "
              "loads the constant; min–max over the constant's exponent range, the value at 1.0 and "
              "at 2^14):", "",
              "| routine | constant operand | exponents | cycles min–max | constant ≈ 1 | constant ≈ 2^14 "
              "| other operand not subnormal: ≈ 1 / ≈ 2^14 |",
              "|---|---|---|---|---|---|---|"]
    for r, e in t["routines"].items():
        for c in e.get("constant_operand", ()):
            lo, hi = c["exponents"]
            cyc = c["cycles"]
            nsc = c["cycles_not_subnormal"]
            lines.append(f"| `{r}` | {'first' if c['position'] == 0 else 'second'} | {lo}–{hi} | "
                         f"{min(cyc)}–{max(cyc)} | {cyc[127 - lo]} | {cyc[141 - lo]} | "
                         f"{nsc[127 - lo]} / {nsc[141 - lo]} |")
    lines += ["", f"({t['toolchain']['cc']}, libm.a {t['toolchain']['libm_sha256']}; {t['simulator']}; "
              f"{t['method']}; cycles: {t['cycles']}"
              + (f"; `__addsf3`, `__subsf3`, `__mulsf3`, `__divsf3`, `sqrt` the target's own (`fplib.S` {t['toolchain']['runtime_sha256']}, "
                 "tiny results flushed to zero: no subnormal result over the classes, so the bound "
                 "knows their results are not subnormal)"
                 if "runtime_sha256" in t["toolchain"] else "")
              + ".  Re-measured by tests/test_wcet.py.)"]
    return "\n".join(lines)


def bench_328p() -> str:
    """The ATmega328P target (Arduino Uno/Nano): which laws fit its 2 KB SRAM with their stack."""
    from symquad.codegen import bench
    res = bench.run_avr_bench(target="atmega328p", baseline=False)
    lines = ["| law | step cycles max | flash (B) | state (B) | stack (B) | fits 2 KB |",
             "|---|---|---|---|---|---|"]
    for law, e in res["laws"].items():
        lines.append(f"| {law} | {_int(e['cycles']['max'])} | {_int(e['flash_bytes'])} | "
                     f"{e['sram_bytes']} | {e['stack_bytes']} | {'yes' if e['fits_sram'] else 'no'} |")
    fw = res["firmware"]
    lines += ["", f"Example firmware ({fw['example_law']}, all laws compiled, unused code "
              f"garbage-collected): {_int(fw['flash_bytes'])} B of the {_int(res['flash_bytes_total'])} B "
              f"flash, {fw['sram_bytes']} B static SRAM."]
    return "\n".join(lines)


def arduino() -> str:
    import tempfile
    from symquad.codegen import arduino as ard, generate
    with tempfile.TemporaryDirectory(prefix="symquad-report-") as d:
        generate.generate(Path(d) / "symquad")       # the shipped defaults = firmware_out/
        r = ard.build(Path(d) / "symquad")
    version = ard.read_properties(ard.HARDWARE / "platform.txt").get("version", "?")
    return (f"`{r['sketch']}` ({generate.EXAMPLE_LAW}), built by `symquad arduino-build` for the "
            f"Mega 2560 with the Arduino AVR core {version} ({r['warning_flags']}): "
            f"{_int(r['flash_bytes'])} B flash of {_int(r['flash_max'])}, {_int(r['sram_bytes'])} B "
            f"static SRAM of {_int(r['sram_max'])}; {len(r['symquad_warnings'])} warnings from "
            f"symquad's files ({len(r['warnings']) - len(r['symquad_warnings'])} from the core).")


GOAL_RATE_HZ = 400
"""The control rate the firmware's timing guarantee aims at (the mission; issue 22: laws whose
loop does not fit it are named with the rate they reach)."""


def loop_budget() -> str:
    """The example firmware's loop on the ATmega2560 per law (generate.loop_cycles: target.toml
    [timing])."""
    from symquad import params as params_mod
    from symquad.codegen import generate, targets
    from symquad.laws import gains as gains_mod
    P, G = params_mod.load(), gains_mod.load()
    tgt = targets.get("atmega2560")
    rate = G.rate_hz
    goal = int(tgt.f_cpu // GOAL_RATE_HZ)
    lines = ["| law | step max | estimator max | board I/O | loop (cycles) | max rate (Hz) | "
             f"fits {rate:g} Hz | fits {GOAL_RATE_HZ:g} Hz ({_int(goal)} cycles) |",
             "|---|---|---|---|---|---|---|---|"]
    slow = []
    for law in generate.registry.names():
        c = generate.loop_cycles(tgt, P, G, law)
        reach = int(tgt.f_cpu // c['total'])
        fits = c["total"] <= goal
        verdict = "yes" if fits else f"no, {_int(c['total'] - goal)} cycles over"
        if not fits:
            slow.append(f"{law} ({reach} Hz)")
        lines.append(f"| {law} | {_int(c['law'])} | {c['estimator_name']} {_int(c['estimator'])} | "
                     f"{_int(c['io'])} | {_int(c['total'])} | {reach} | "
                     f"{'yes' if c['total'] <= tgt.f_cpu / rate else 'no'} | "
                     f"{verdict} |")
    lines += ["", f"Laws whose whole loop does not fit {GOAL_RATE_HZ:g} Hz, with the rate they reach: "
              + (", ".join(slow) if slow else "none") + "."]
    lines += ["", "(step and estimator maxima: `symquad bench --target avr`; board I/O: the image's own "
              "figure flying in PIL, rounded up; `symquad generate` refuses a rate a law's loop does not fit.)"]
    return "\n".join(lines)


def verify() -> str:
    from symquad import verify as verify_mod
    res = verify_mod.run()
    lines = ["| law | host vs CasADi max_rel (output) | AVR vs host max_ulp (output) | within 4 ulp |",
             "|---|---|---|---|"]
    for law, e in res["laws"].items():
        h, a = e["host_vs_casadi"], e["avr_vs_host"]
        worst = max(a["outputs"], key=lambda o: a["outputs"][o]["max_ulp"])
        ulp = f"{_int(a['max_ulp'])} ({worst})" if a["max_ulp"] else "0"
        lines.append(f"| {law} | {h['max_rel']:.1e} ({h['worst_rel_output']}) | {ulp} | "
                     f"{100 * a['ulp_le_4_fraction']:.1f} % |")
    n = next(iter(res["laws"].values()))["n"]
    lines += ["", f"(`symquad verify-firmware`, {_int(n)} seeded vectors per law.)"]
    return "\n".join(lines)


def audit() -> str:
    from symquad import audit as audit_mod
    a = audit_mod.Audit()
    out = audit_mod.as_json(a, a.run())
    s, ids = out["summary"], list(out["equations"])
    claims = sum("+" in i for i in ids)
    methods = {}
    for e in out["equations"].values():
        methods[e["method"]] = methods.get(e["method"], 0) + 1
    return (f"{len(ids)} entries ({len(ids) - claims} numbered equations, {claims} prose claims): "
            + ", ".join(f"{s[k]} {k}" for k in audit_mod.STATUSES) + ". By method: "
            + ", ".join(f"{methods.get(m, 0)} {m}" for m in ("certified", "searched", "sampled-identity", "notation"))
            + ".")


def estimators() -> str:
    """The estimator registry, its audit figures and its AVR cost (symquad/estimators/)."""
    from symquad.audit import estimators as audit_est
    from symquad.estimators import registry as est_registry
    checks = audit_est.run()
    bench = _est_bench()
    lines = [est_registry.markdown_table(), "",
             "| estimator | update cycles worst | hover worst | median | kernel worst | budget | flash (B) | SRAM (B) | stack (B) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, e in bench["estimators"].items():
        b = e["budget_cycles"]
        lines.append(f"| {name} | {_int(e['worst_cycles'])} | {_int(e['hover_cycles'])} | "
                     f"{_int(e['cycles']['median'])} | {_int(e['kernel_cycles']['max'])} | "
                     f"{_int(b)} ({'met' if e['within_budget'] else 'not met'}) | {_int(e['flash_bytes'])} | "
                     f"{e['sram_bytes']} | {e['stack_bytes']} |")
    lines += ["", "(`symquad bench --target avr`: worst = the slowest of the seeded vectors and of a "
              "search of mutated inputs within each class; hover: level ± 10°, |ω| < 0.5 rad/s, "
              "|a| = g ± 10 %.)", "",
              "| estimator | check | verdict | figure |", "|---|---|---|---|"]
    for c in checks:
        lines.append(f"| {c['estimator']} | {c['id']} | {c['status']} | {c['detail'].replace('|', '∣')} |")
    lines += ["", "(`symquad check`, section \"estimators\".)"]
    return "\n".join(lines)


def estimator_figures() -> str:
    """Issue 21's closing-note figures, per estimator: AVR cycles (worst, hover class), flash and
    SRAM (``symquad bench --target avr``), AVR vs host and host vs the double update
    (``symquad verify-firmware``), the agreement with the ahrs package's filters and of the
    float32 C with the double update over 10,000-step plant sequences
    (symquad.audit.estimator_oracle), the audit's verdicts (``symquad check``); per law the
    closed loop's regulate settle and sweep success with each estimator against the
    attitude-noise model (the runs of the estimator_loop section)."""
    from symquad import compiled
    from symquad import laws as laws_mod
    from symquad import params as params_mod
    from symquad import verify as verify_mod
    from symquad.audit import estimators as audit_est
    try:
        from symquad.audit import estimator_oracle as oracle
        import ahrs  # noqa: F401
    except ImportError:
        raise ReportError("estimator_figures: the oracle needs the ahrs package "
                          "(pip install 'symquad[test]')") from None
    P = params_mod.load()
    G = laws_mod.load_gains()
    bench = _est_bench()["estimators"]
    checks = audit_est.run()
    names = list(bench)
    lines = ["| estimator | cycles worst / hover (budget) | flash / SRAM (B) | AVR vs host: max ulp, "
             "status mismatches | host vs double: max abs (q) | vs ahrs, max ∣Δq∣ (bound) flight / "
             "gimbal | float32 C vs double, max ∣Δq∣ (bound) flight / gimbal | audit |",
             "|---|---|---|---|---|---|---|---|"]
    for name in names:
        b = bench[name]
        v = verify_mod.verify_estimator(name, P, G)
        hq = max(v["host_vs_double"]["outputs"][f"q{i}"]["max_abs"] for i in range(4))
        ora = [oracle.agreement(name, k, P) for k in oracle.SEQUENCES]
        cag = [oracle.c_agreement(name, k, P) for k in oracle.SEQUENCES]
        mine = [c for c in checks if c["estimator"] == name]
        passed = sum(c["status"] == "pass" for c in mine)
        budget = (f"{_int(b['budget_cycles'])}, {'met' if b['within_budget'] else 'not met'}"
                  if b["budget_cycles"] else "no budget")
        lines.append(
            f"| {name} | {_int(b['worst_cycles'])} / {_int(b['hover_cycles'])} ({budget}) | "
            f"{_int(b['flash_bytes'])} / {b['sram_bytes']} | {v['avr_vs_host']['max_ulp']}, "
            f"{v['avr_vs_host']['status_mismatches']} of {_int(v['n'])} | {hq:.1e} | "
            + " / ".join(f"{r['max_diff']:.1e} ({r['bound']:.1e})" for r in ora) + " | "
            + " / ".join(f"{r['max_diff']:.1e}" for r in cag) + f" ({cag[0]['bound']:g}) | "
            f"{passed} of {len(mine)} pass ({', '.join(c['id'] for c in mine)}) |")
    ests = compiled.estimator_names()
    lines += ["", "| law | regulate settle, slowest axis (s): attitude-noise model / "
              + " / ".join(f"`{e}`" for e in ests) + f" | sweep success ({ESTIMATOR_SWEEP_N:,} runs): "
              "attitude-noise model / " + " / ".join(f"`{e}`" for e in ests) + " |", "|---|---|---|"]
    for law in laws_mod.LAWS:
        figs = [_loop_figures(law, e, ()) for e in (None, *ests)]
        st = " / ".join(_fmt_s(max(m["axes"][a]["settle_s"] if m["axes"][a]["settle_s"] is not None
                                   else float("inf") for a in ("roll", "pitch", "yaw")))
                        for m, _ in figs)
        sw = " / ".join(f"{100 * s['success_rate']:.1f} %" for _, s in figs)
        lines.append(f"| {law} | {st} | {sw} |")
    lines += ["", "(Cycles: `symquad bench --target avr` (worst: seeded vectors and a search of "
              "mutants; hover: level ± 10°, |ω| < 0.5 rad/s, |a| = g ± 10 %); ulp: `symquad "
              "verify-firmware` (AVR in simavr vs the host build, bit for bit expected); oracle: "
              f"{_int(oracle.N)} steps at {oracle.RATE:g} Hz, the plant flown around hover and on a "
              "gimbal, the bound of symquad.audit.estimator_oracle; audit: `symquad check`, section "
              "\"estimators\"; closed loop: `symquad simulate --compiled --controller LAW "
              "[--estimator EST]` (seed 0, 5 s) and `symquad sweep --controller LAW --n "
              f"{ESTIMATOR_SWEEP_N} [--estimator EST]` (default uncertainties, seed 0), every "
              "estimator run started as the firmware: section estimator_loop.)"]
    return "\n".join(lines)


MUTATION_CONFIG = "dev/mutation/mutation.toml"


def mutation(root: Path | None = None) -> str:
    """The recorded full mutation run (``python -m dev.mutation``, a development tool of the
    repository, writes ``[score] record`` of its configuration; ``root``: the repository)."""
    import tomllib
    root = root or Path(__file__).resolve().parents[2]
    conf = root / MUTATION_CONFIG
    if not conf.is_file():
        raise ReportError(f"mutation: no {MUTATION_CONFIG} in {root} (run `python -m dev.report` "
                          "in the repository)")
    cfg = tomllib.loads(conf.read_text(encoding="utf-8"))
    rec = json.loads((root / cfg["score"]["record"]).read_text(encoding="utf-8"))

    def row(name, c):
        # a score only where a mutant has run: nothing run is no evidence, not 100 %
        ran = c["killed"] + c["timeout"] + c["survived"] + c.get("errors", 0)
        score = f"{100 * c['score']:.1f} %" if ran else "— (none run)"
        return (f"| {name} | {c['mutants']} | {c['killed']} | {c['timeout']} | {c['survived']} | "
                f"{c['equivalent']} | {c.get('pending', 0)} | {score} |")
    head = ["| {} | mutants | killed | timeout | survived | equivalent | pending | score |",
            "|---|---|---|---|---|---|---|---|"]
    lines = [head[0].format("package"), head[1]]
    for name, c in list(rec["packages"].items()) + [("all", rec)]:
        lines.append(row(name, c))
    surv = ", ".join(f"`{s}`" for s in rec["survivors"]) or "none"
    sample = f"Python mutants 1 in {rec['sample_every']}"
    if "enumerated" in rec:
        sample += " of " + " + ".join(f"{_int(n)} {p}" for p, n in rec["enumerated"].items()
                                      if p != "templates")
    if "rotation" in rec:
        sample += f" (class {rec['rotation']} of the id hash)"
    if rec.get("changed"):
        n = len(rec["changed"])
        sample += f" plus every mutant of the {n} changed file{'s' if n != 1 else ''}"
    files = ""
    if "files" in rec:
        rows = [head[0].format("file"), head[1]]
        for name, c in rec["files"].items():
            if c["killed"] + c["timeout"] + c["survived"] + c["errors"]:
                rows.append(row(f"`{name}`", c))
        files = "Per file (the files with a finished mutant):\n\n" + "\n".join(rows) + "\n\n"
    pending = rec.get("pending", 0)
    live = rec["mutants"] - rec["equivalent"]
    state = (f"**partial: {_int(live - pending)} of the {_int(live)} non-equivalent mutants run, "
             f"{_int(pending)} pending** (the score is that of the finished ones; "
             "`python -m dev.mutation` continues from `[run] store`).  " if pending else "")
    took = (f"{_int(round(rec['seconds_stored']))} s of mutant runs (stored)" if "seconds_stored" in rec
            else f"{_int(round(rec['seconds']))} s")
    how = (" with test selection (coverage map)" if rec.get("selection") else
           f"{'' if rec['baseline'] else ' --no-baseline'}")
    nc = rec.get("not_covered")
    return ("\n".join(lines) + "\n\n" + files + state +
            f"Full run ({sample}, every template operator): "
            f"{took} with `--jobs {rec['jobs']}`{how}; {rec['errors']} errors; survivors: {surv}"
            + (f" (of which not executed by any mapped test: {len(nc)})" if nc else "") + ".  "
            f"Threshold `[score] full` = {cfg['score']['full']}, quick set `[quick] score` = "
            f"{cfg['quick']['score']} ({len(cfg['quick']['ids'])} mutants).")


def machine() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"


def host_bench() -> str:
    from symquad import hostbench
    r = hostbench.run()
    base = r["python_casadi_steps_per_s"]
    return (f"Measured in one run of `symquad bench --target host` with {r['law']} on {machine()}: "
            f"the Python loop with the compiled controller runs "
            f"{r['python_compiled_steps_per_s'] / base:.1f}× as many steps per second as with the "
            f"CasADi step, the C batch loop ({r['batch_vehicles']} vehicles; each step one controller "
            f"step and {r['plant_substeps']} RK4 plant steps) {r['batch_steps_per_s'] / base:,.0f}×.")


def _pil_figures():
    from symquad import pil
    law = pil.firmware_law("firmware_out")
    if law is None:
        raise ReportError("firmware_out: no example firmware law found (run symquad generate)")
    return pil.figures(law, "firmware_out")


def pil_section() -> str:
    """The image `make -C firmware_out` builds, flown in simavr on the board model (``symquad
    pil``): size, loop timing, failsafes (all simulated cycles: deterministic)."""
    f = _pil_figures()
    tm, a = f["timing"], f["arming"]

    def s(v, digits=4):
        return NEVER if v is None else f"{v:.{digits}f} s"
    rows = [
        "| figure | value |", "|---|---|",
        f"| image (`make -C firmware_out`, {f['law']}) | {_int(f['image']['flash_bytes'])} B flash, "
        f"{_int(f['image']['sram_bytes'])} B static SRAM |",
        f"| armed after the gesture (throttle low + yaw right from {a['gesture_at_s']:g} s) | "
        f"{s(a['arming_time_s'])} |",
        f"| control period (burst read to burst read), mean | {tm['period_s']['mean'] * 1e3:.4f} ms |",
        f"| jitter (largest deviation from the {1e3 / f['rate_hz']:g} ms period) | {tm['jitter_s'] * 1e6:.1f} µs |",
        f"| loop: data-ready to the last ESC write, max | {_int(tm['loop_cycles']['max'])} cycles "
        f"(CPU load {tm['cpu_load']:.3f}) |",
        f"| overruns (samples lost + periods without an ESC write) | {tm['overruns']} |",
        f"| ESC frame period | {f['esc']['esc1']['period_us']:.1f} µs |",
        f"| PPM lost at 2 s of flight: failsafe reported after | {s(f['ppm_lost']['reported_after_s'])} |",
        f"| PPM lost at 2 s of flight: every ESC at its minimum after | {s(f['ppm_lost']['all_esc_min_after_s'])} |",
        f"| IMU dead at 2 s of flight: failsafe reported after | {s(f['imu_lost']['reported_after_s'])} |",
        f"| IMU dead at 2 s of flight: every ESC at its minimum after | {s(f['imu_lost']['all_esc_min_after_s'])} |",
        f"| WHO_AM_I 0x70: reported at / armed | {s(f['wrong_who_am_i']['reported_at_s'])} / "
        f"{'yes' if f['wrong_who_am_i']['armed'] else 'never'} |",
    ]
    return "\n".join(rows)


def pil_laws() -> str:
    """Every law's image (the tree `symquad generate` makes for it at pil.LAW_RATE_HZ) through
    pil.figures (the ``pil`` section's flights): 3 s in the regulate scenario, the arming, PPM
    lost and IMU dead at 2 s of flight, a wrong WHO_AM_I."""
    from symquad import pil
    from symquad.laws import LAWS

    def s(v):
        return NEVER if v is None else f"{v:.4f} s"
    rows = ["| law | rate | flash / SRAM | loop max (cycles) | CPU load | jitter | "
            "settle roll / pitch / yaw | final error roll / pitch / yaw (rad) | armed after the gesture | "
            "PPM lost: E6 after / every ESC at its minimum after | IMU dead: E7 after / every ESC at "
            "its minimum after | WHO_AM_I 0x70 |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for law in LAWS:
        f = pil.law_figures(law, 3.0)
        tm, ax = f["timing"], f["axes"]
        settle = " / ".join(_fmt_s(ax[a]["settle_s"]) if ax[a]["settle_s"] is not None
                            and math.isfinite(ax[a]["settle_s"]) else NEVER for a in ("roll", "pitch", "yaw"))
        final = " / ".join(f"{ax[a]['final_error_rad']:.3f}" for a in ("roll", "pitch", "yaw"))
        fs = [f"{s(f[k]['reported_after_s'])} / {s(f[k]['all_esc_min_after_s'])}"
              for k in ("ppm_lost", "imu_lost")]
        who = "arms" if f["wrong_who_am_i"]["armed"] else "never arms"
        rows.append(f"| {law} | {f['rate_hz']:g} Hz | {_int(f['image']['flash_bytes'])} / "
                    f"{_int(f['image']['sram_bytes'])} B | {_int(tm['loop_cycles']['max'])} | "
                    f"{tm['cpu_load']:.3f} | {tm['jitter_s'] * 1e6:.1f} µs | {settle} | {final} | "
                    f"{s(f['arming']['arming_time_s'])} | {fs[0]} | {fs[1]} | {who} |")
    return "\n".join(rows)


def pil_vs_simulate() -> str:
    """Per law and axis, the PIL settle times (regulate, 3 s, seed 0) against `simulate
    --compiled --estimator` plain and with its board model fed the PIL run's timeline, and
    the decomposition: the board model with each of its effects left out (pil.BOARD_EFFECTS);
    the sine flights' IAE (1.5 s)."""
    from symquad import pil
    from symquad.laws import LAWS
    axes = ("roll", "pitch", "yaw")

    def st(v):
        return f"{v:.3f}" if v is not None and math.isfinite(v) else NEVER

    def trio(d):
        return " / ".join(st(d[a]["settle_s"]) for a in axes)
    head = ["PIL", "simulate (plain)", "simulate + board model"] + [f"board model without {n}"
                                                                     for n, _ in pil.BOARD_EFFECTS]
    rows = ["Settle roll / pitch / yaw (regulate, 3 s of flight, seed 0, the default estimator; "
            "a settle time that never comes: " + NEVER + "):", "",
            "| law | " + " | ".join(head) + " | PIL = board model (2 % or 10 ms) |",
            "|---|" + "---|" * (len(head) + 1)]
    sine = ["", "Sine tracking, IAE roll / pitch / yaw (rad s, 1.5 s of flight; the firmware's "
            "reference comes from the sticks, without the feed-forward of `simulate`'s):", "",
            "| law | PIL | simulate (plain) | simulate + board model |", "|---|---|---|---|"]
    for law in LAWS:
        r = pil.compare_simulate(law, "regulate", 3.0, 0, effects=True)
        ok = all(pil.settle_agrees(r["pil"][a]["settle_s"], r["board"][a]["settle_s"]) for a in axes)
        cells = [trio(r["pil"]), trio(r["simulate"]), trio(r["board"])] + \
            [trio(r["without"][n]) for n, _ in pil.BOARD_EFFECTS]
        rows.append(f"| {law} ({r['rate_hz']:g} Hz) | " + " | ".join(cells) + f" | {'yes' if ok else 'no'} |")
        q = pil.compare_simulate(law, "sine", 1.5, 0)
        sine.append(f"| {law} | " + " | ".join(" / ".join(f"{q[k][a]['iae']:.4f}" for a in axes)
                                             for k in ("pil", "simulate", "board")) + " |")
    legend = ["", "The board model's effects (each column above leaves one out):", ""]
    legend += [f"- `{n}`: {d}" for n, d in pil.BOARD_EFFECTS]
    return "\n".join(rows + legend + sine)


def pil_wall() -> str:
    """Wall (and CPU) time per simulated second, one 5 s regulate flight of each law's image
    (pil.law_flight)."""
    from symquad import pil
    from symquad.laws import LAWS
    rows = [f"Measured on {machine()}, one run of `symquad pil --controller LAW` (5 s of flight) "
            "per law's image:", "",
            "| law | rate | simulated (with the start-up and the arming) | wall time per simulated s | "
            "CPU time per simulated s |", "|---|---|---|---|---|"]
    for law in LAWS:
        rep, _ = pil.law_flight(law, 5.0)
        rows.append(f"| {law} | {rep['rate_hz']:g} Hz | {rep['simulated_s']:.2f} s | "
                    f"{rep['wall_per_simulated_s']:.2f} s | {rep['cpu_per_simulated_s']:.2f} s |")
    return "\n".join(rows)


SECTIONS = {s.name: s for s in (
    Section("law_table", "the control laws (the law registry)", law_table, page=MODELS),
    Section("settle", "closed-loop settle times and saturation (regulate, the gains file's rate)", settle,
            page=SIMULATION),
    Section("sine", "sine tracking, afibs_euler with the thesis gains", sine, page=SIMULATION),
    Section("min_rate", "lowest control rates meeting the regulate claim", min_rate, cheap=False,
            page=SIMULATION),
    Section("bench_avr", "AVR step cycles, flash, SRAM, stack (simavr)", bench_avr, page=PERFORMANCE),
    Section("wcet_costs", "worst-case cycles of the soft-float routines (cost table)", wcet_costs,
            page=PERFORMANCE),
    Section("fixed_backend", "the fixed-point backend against float32: cycles, flash, error bounds",
            fixed_backend, cheap=False, page=PERFORMANCE),
    Section("fixed_estimators", "the estimators' fixed-point backend against float32: cycles, flash, "
            "error bounds", fixed_estimators, cheap=False, page=PERFORMANCE),
    Section("sweeps", "Monte Carlo sweeps, 10,000 runs per law", sweeps, cheap=False, page=SIMULATION),
    Section("tuning", "tuned gains against the shipped ones on a held-out sweep (symquad tune)",
            tuning, cheap=False, page=SIMULATION),
    Section("estimator_loop", "settle and sweep success with the estimators in the loop (IMU model)",
            estimator_loop, cheap=False, page=SIMULATION),
    Section("bench_328p", "ATmega328P step cycles, flash, state and stack (simavr)", bench_328p,
            cheap=False, page=FIRMWARE),
    Section("arduino", "the Arduino example's flash and SRAM (Arduino core build)", arduino, page=ESTIMATION),
    Section("loop_budget", "the example firmware's loop per law against the control period", loop_budget,
            page=ESTIMATION),
    Section("verify", "CasADi vs host vs AVR errors (verify-firmware)", verify, cheap=False, page=PYTHON_API),
    Section("audit", "derivation audit counts", audit, page=AUDIT),
    Section("estimators", "the estimators: registry, AVR cycles, audit verdicts", estimators, cheap=False,
            page=ESTIMATION),
    Section("estimator_figures", "issue 21's closing-note figures per estimator and per law",
            estimator_figures, cheap=False, page=ESTIMATION),
    Section("mutation", "the recorded full mutation run (python -m dev.mutation)", mutation, page=DEVELOPMENT),
    Section("host_bench", "host throughput ratios", host_bench, cheap=False, deterministic=False,
            page=PYTHON_API),
    Section("pil", "the firmware image flown in simavr (symquad pil)", pil_section, cheap=False,
            page=ESTIMATION),
    Section("pil_laws", "every law's image flown 3 s (symquad pil)", pil_laws, cheap=False, page=ESTIMATION),
    Section("pil_vs_simulate", "PIL settle times against simulate --compiled --estimator, and the "
            "board model's effects", pil_vs_simulate, cheap=False, page=ESTIMATION),
    Section("pil_wall", "PIL wall time per simulated second", pil_wall, cheap=False,
            deterministic=False, page=ESTIMATION),
)}


class ReportError(RuntimeError):
    pass


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- symquad-report:{re.escape(name)} -->\n)(.*?)(\n?<!-- /symquad-report:{re.escape(name)} -->)",
                      re.S)


def read_sections(text: str) -> dict[str, str]:
    """The generated text of each marked section of one page."""
    found = {}
    for m in re.finditer(r"<!-- symquad-report:([a-z0-9_]+) -->\n(.*?)\n?<!-- /symquad-report:\1 -->", text, re.S):
        if m.group(1) in found:
            raise ReportError(f"section {m.group(1)!r} is marked twice")
        found[m.group(1)] = m.group(2)
    return found


def pages(root: str | Path = ".") -> list[Path]:
    """Every page that may hold sections: the README and the Markdown of docs/ (sorted)."""
    root = Path(root)
    docs = sorted((root / "docs").rglob("*.md")) if (root / "docs").is_dir() else []
    return [p for p in [root / README, *docs] if p.is_file()]


def page_of(section: Section, root: str | Path = ".") -> Path:
    """The page a section names; a section naming none is refused with where its markers are."""
    if section.page is None:
        where = [str(p.relative_to(root)) for p in pages(root)
                 if f"<!-- symquad-report:{section.name} -->" in p.read_text(encoding="utf-8")]
        hint = f"page={where[0]!r}" if len(where) == 1 else "page=\"docs/guides/PAGE.md\""
        raise ReportError(f"section {section.name!r} names no page: add {hint} to its line in "
                          f"dev/report/__init__.py SECTIONS (markers found in: {', '.join(where) or 'no page'})")
    return Path(root) / section.page


def marked(root: str | Path = ".") -> dict[str, list[str]]:
    """Section name -> the pages (from the root) whose markers hold it, over every page."""
    out: dict[str, list[str]] = {}
    for p in pages(root):
        for name in read_sections(p.read_text(encoding="utf-8")):
            out.setdefault(name, []).append(p.relative_to(root).as_posix())
    return out


def _select(only, cheap: bool, deterministic_only: bool = False) -> list[Section]:
    names = list(only) if only else list(SECTIONS)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        raise ReportError(f"unknown section {', '.join(unknown)}; expected one of {', '.join(SECTIONS)}")
    return [SECTIONS[n] for n in names if (not cheap or SECTIONS[n].cheap)
            and (not deterministic_only or SECTIONS[n].deterministic)]


def replace_section(text: str, name: str, body: str, page: str | Path = "the README") -> str:
    pat = _pattern(name)
    if not pat.search(text):
        raise ReportError(f"{page}: no <!-- symquad-report:{name} --> ... <!-- /symquad-report:{name} --> "
                          "markers (the page SECTIONS names for it)")
    return pat.sub(lambda m: m.group(1) + body.rstrip("\n") + "\n" + m.group(3).lstrip("\n"), text, count=1)


def _texts(root, sections) -> dict[Path, str]:
    """Each page the sections name, read, every marker checked present (before any measuring)."""
    texts: dict[Path, str] = {}
    for s in sections:
        path = page_of(s, root)
        if path not in texts:
            if not path.is_file():
                raise ReportError(f"{path}: no such page (section {s.name!r})")
            texts[path] = path.read_text(encoding="utf-8")
        replace_section(texts[path], s.name, "", path)
    return texts


def update(root: str | Path = ".", only=None, cheap: bool = False) -> list[str]:
    """Measure and write the sections into their pages; returns the names written."""
    sections = _select(only, cheap)
    texts = _texts(root, sections)
    for s in sections:
        path = page_of(s, root)
        texts[path] = replace_section(texts[path], s.name, s.render(), path)
    for path, text in texts.items():
        if text != path.read_text(encoding="utf-8"):
            path.write_text(text, encoding="utf-8")
    return [s.name for s in sections]


def check(root: str | Path = ".", only=None, cheap: bool = False) -> dict[str, tuple[str, str]]:
    """Deterministic sections whose committed text differs from a fresh run: name -> (old, new)."""
    sections = _select(only, cheap, deterministic_only=True)
    committed = {path: read_sections(text) for path, text in _texts(root, sections).items()}
    stale = {}
    for s in sections:
        fresh = s.render().rstrip("\n")
        old = committed[page_of(s, root)][s.name]
        if old != fresh:
            stale[s.name] = (old, fresh)
    return stale


def main(argv=None) -> int:
    """The command line: write the sections in place, or with ``--check`` compare them with a
    fresh run (exit 1 on a difference); bad input (an unknown section, a page without its
    markers) is one line on stderr and exit 2."""
    import argparse
    import sys
    ap = argparse.ArgumentParser(
        prog="python -m dev.report",
        description="Measure every figure of the marked sections (<!-- symquad-report:NAME --> ... "
                    "<!-- /symquad-report:NAME -->) of the README and the guides in docs/ (each "
                    "section's page: --list) and write them in place, or with --check compare them "
                    "with a fresh run (exit 1 on a difference).  Machine-dependent throughputs are "
                    "written as ratios, with the law and the machine named.",
        epilog="examples:\n  python -m dev.report\n  python -m dev.report --check\n"
               "  python -m dev.report --only settle --only audit",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", metavar="DIR", default=".",
                    help="the repository whose README.md and docs/ pages to update (default: .)")
    ap.add_argument("--only", action="append", metavar="NAME",
                    help="only this section (repeatable); names: see --list")
    ap.add_argument("--cheap", action="store_true",
                    help="only the sections that take seconds (what the test suite checks)")
    ap.add_argument("--check", action="store_true",
                    help="compare instead of writing: exit 1 when a section differs")
    ap.add_argument("--list", action="store_true", help="list the sections and exit")
    args = ap.parse_args(argv)
    try:
        return _command(args)
    except BrokenPipeError:
        # the reader went away (`python -m dev.report --list | head`): end quietly
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


def _command(args) -> int:
    import sys
    from symquad.cli import _progress
    if args.list:
        for s in SECTIONS.values():
            kind = ("cheap" if s.cheap else "slow") + (", deterministic" if s.deterministic
                                                        else ", machine-dependent (not compared)")
            print(f"{s.name:<14} {s.page or '(no page)':<30} {s.title} ({kind})")
        return 0
    try:
        with _progress("report: measuring the documentation's figures"):
            if args.check:
                stale = check(args.root, only=args.only, cheap=args.cheap)
                if stale:
                    for name, (old, new) in stale.items():
                        print(f"dev.report: {SECTIONS[name].page} section {name!r} differs from a "
                              f"fresh run:\n--- committed\n{old}\n--- measured\n{new}", file=sys.stderr)
                    return 1
                checked = sorted({SECTIONS[n].page for n in SECTIONS if not args.only or n in args.only})
                print(f"every checked section matches a fresh run ({', '.join(checked)})")
                return 0
            names = update(args.root, only=args.only, cheap=args.cheap)
    except KeyboardInterrupt:
        print("dev.report: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"dev.report: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except (ValueError, RuntimeError) as exc:
        print(f"dev.report: error: {exc}", file=sys.stderr)
        return 2
    for page in dict.fromkeys(SECTIONS[n].page for n in names):
        print(f"{page}: regenerated {', '.join(n for n in names if SECTIONS[n].page == page)}")
    return 0
