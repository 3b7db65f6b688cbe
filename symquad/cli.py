"""The ``symquad`` command line."""
from __future__ import annotations

import argparse
import json
import sys

from . import __version__
from . import params as params_mod


def _cmd_params(args) -> int:
    p = params_mod.load(args.params)
    if args.json:
        json.dump(p.as_json(), sys.stdout, indent=2, sort_keys=False)
        sys.stdout.write("\n")
        return 0
    print(f"parameter file: {p.path}")
    print("\nderived and model quantities (SI):")
    for name, q in p.derived.items():
        print(f"  {name:<22} {q.value:<14.6g} {q.unit:<9} {q.source}")
    print("\ninputs:")
    for section, entries in p.raw.items():
        for key, q in entries.items():
            print(f"  {section + '.' + key:<32} {q.value:<12.6g} {q.unit:<9} {q.source}")
    return 0


# Limits of the resource-bounded options (README "Command line")
SIM_MAX_DURATION_S = 600.0
SIM_RATE_HZ = (1.0, 10000.0)
SIM_MAX_STEPS = 2_000_000         # duration x rate (memory of the recorded trajectory)
VERIFY_MAX_N = 100_000
BENCH_MAX_VECTORS = 200           # PROGMEM vectors of one bench ELF (64 KB near flash)
NOISE_GYRO_MAX = 34.9             # rad/s: the gyro range
NOISE_ATTITUDE_MAX = 3.1416       # rad
MOTOR_TAU_MAX = 10.0              # s
INERTIA_SCALE = (0.01, 100.0)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2), the same for every subcommand."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _number(lo: float, hi: float, lo_open: bool = False):
    """An argparse type: a finite float within [lo, hi] (lo excluded when ``lo_open``)."""
    import math

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(v) or v > hi or (v <= lo if lo_open else v < lo):
            raise argparse.ArgumentTypeError(
                f"{text!r} is outside {'(' if lo_open else '['}{lo:g}, {hi:g}]")
        return v
    return parse


def _count(lo: int, hi: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{v} is outside [{lo}, {hi}]")
        return v
    return parse


def _parse_gain(text: str):
    try:
        lhs, rhs = text.split("=", 1)
        law, key = lhs.split(".", 1)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--gain expects LAW.KEY=V[,V...], e.g. afibs_euler.lambda=1e4,1e4,1e4; got {text!r}")
    return law, key, [v.strip() for v in rhs.split(",")]


def _load_gains(args):
    """The gains file with the --gain overrides, each through the file's validation
    (symquad.laws.gains.check_entry)."""
    from .laws import gains as gains_mod
    g = gains_mod.load(args.gains)
    for law, key, texts in args.gain or []:
        if law not in g.data or key not in g.data[law]:
            raise params_mod.ParamError(f"--gain: unknown gain {law}.{key}")
        where = f"--gain {law}.{key}"
        kind = gains_mod.SCHEMA[law][key]
        cur = g.data[law][key]
        if kind == "bool":
            if len(texts) != 1:
                raise params_mod.ParamError(f"{where}: expected on or off, got {','.join(texts)!r}")
            g = g.replace(law, **{key: gains_mod.check_entry(where, law, key, texts[0])})
            continue
        try:
            vals = [float(t) for t in texts]
        except ValueError:
            raise params_mod.ParamError(f"{where}: expected numbers, got {','.join(texts)!r}") from None
        if isinstance(cur, tuple) and len(vals) == 1:
            vals = vals * len(cur)
        val = vals if isinstance(cur, tuple) else (vals[0] if len(vals) == 1 else vals)
        g = g.replace(law, **{key: gains_mod.check_entry(where, law, key, val)})
    return g


def _check_plot_path(path: str) -> None:
    """--plot is checked before the run: a writable folder and a .png name."""
    import os
    from pathlib import Path
    p = Path(path)
    if p.suffix.lower() != ".png":
        raise params_mod.ParamError(f"--plot {path}: expected a .png file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise params_mod.ParamError(f"--plot {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise params_mod.ParamError(f"--plot {path}: folder {parent} is not writable")


def _cmd_simulate(args) -> int:
    import math

    from . import closedloop as cl
    if args.plot:
        _check_plot_path(args.plot)
    P = params_mod.load(args.params)
    G = _load_gains(args)
    rate = args.rate if args.rate is not None else G.rate_hz
    if not SIM_RATE_HZ[0] <= rate <= SIM_RATE_HZ[1]:
        raise params_mod.ParamError(f"rate {rate:g} Hz is outside [{SIM_RATE_HZ[0]:g}, {SIM_RATE_HZ[1]:g}]")
    if args.duration * rate > SIM_MAX_STEPS:
        raise params_mod.ParamError(f"--duration {args.duration:g} s at {rate:g} Hz is "
                                    f"{args.duration * rate:.0f} steps; the limit is {SIM_MAX_STEPS}")
    plant = P.with_inertia_scale(args.plant_inertia_scale) if args.plant_inertia_scale != 1.0 else P
    kw = dict(params=P, plant_params=plant, gains=G, noise_gyro=args.noise_gyro,
              noise_attitude=args.noise_attitude, motor_tau=args.motor_tau, seed=args.seed)
    if args.compiled:
        from . import compiled
        kw["controller"] = compiled.load(args.controller, params=P, gains=G)
    if args.find_min_rate:
        rate = cl.find_min_rate(args.controller, **kw)
        out = {"controller": args.controller, "min_rate_hz": None if math.isinf(rate) else rate,
               "settle_limit_s": 3.0}
        if args.json:
            print(json.dumps(out))
        else:
            print(f"{args.controller}: lowest rate meeting the regulate claim: {out['min_rate_hz']} Hz")
        return 0
    res = cl.run(args.controller, args.scenario, duration=args.duration, rate_hz=args.rate, **kw)
    m = res.metrics()
    if args.plot:
        cl.plot(res, args.plot)
    if args.json:
        print(json.dumps(_finite(m), allow_nan=False))
        return 0
    print(f"{m['controller']} / {m['scenario']} at {m['rate_hz']:g} Hz for {m['duration_s']:g} s")
    print(f"  {'axis':<6} {'settle_s':>9} {'overshoot':>10} {'iae':>9} {'final_err':>10}")
    for name, a in m["axes"].items():
        print(f"  {name:<6} {a['settle_s']:>9.3f} {a['overshoot_rad']:>10.4f} {a['iae']:>9.4f} "
              f"{a['final_error_rad']:>10.2e}")
    print(f"  saturated_fraction {m['saturated_fraction']:.3f} (saturation ends at "
          f"{m['saturation_end_s']:.3f} s), max_omega {m['max_omega']:.1f} rad/s")
    return 0


def _finite(obj):
    """JSON has no infinity: a settle time that never came is written as null."""
    import math
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _cmd_generate(args) -> int:
    from symquad.codegen import generate
    out = args.out or str(generate.DEFAULT_OUT)
    if args.check:
        stale = generate.stale_files(out, args.params, args.gains)
        if stale:
            print(f"symquad: {out} is stale: {', '.join(stale)} differ from a fresh generation "
                  "(run `symquad generate`)", file=sys.stderr)
            return 1
        print(f"{out}: up to date")
        return 0
    files = generate.generate(out, args.params, args.gains)
    desc = json.loads(files["build.json"])
    print(f"generated {len(files)} files into {out} (build description {desc['description_hash']})")
    return 0


def _cmd_bench(args) -> int:
    if args.target == "avr":
        from symquad.codegen import bench
        res = bench.run_avr_bench(args.params, args.gains, n_vectors=args.vectors)
        if args.json:
            print(json.dumps(res, indent=2))
            return 0
        print(f"ATmega2560 at {res['f_cpu'] / 1e6:g} MHz, {res['vectors']} input vectors, budget "
              f"{res['budget_cycles']} cycles per step at {res['rate_hz']:g} Hz")
        print(f"  {'law':<12} {'min':>7} {'median':>7} {'max':>7} {'max Hz':>7} {'kernel':>7} {'flash':>6} "
              f"{'sram':>5} {'stack':>5} | {'baseline':>8} {'flash':>6}")
        for law, e in res["laws"].items():
            c, b = e["cycles"], e.get("baseline", {})
            print(f"  {law:<12} {c['min']:>7} {c['median']:>7} {c['max']:>7} "
                  f"{res['f_cpu'] / c['max']:>7.0f} {e['kernel_cycles']['median']:>7} "
                  f"{e['flash_bytes']:>6} {e['sram_bytes']:>5} "
                  f"{e['stack_bytes']:>5} | {b.get('cycles', {}).get('median', '-'):>8} "
                  f"{b.get('flash_bytes', '-'):>6}")
        print("  (cycles: the whole public step with its input checks; kernel: law + allocation "
              "alone, comparable with the baseline)")
        fw = res["firmware"]
        print(f"  example firmware ({fw['example_law']}): {fw['flash_bytes']} B flash, "
              f"{fw['sram_bytes']} B static SRAM")
        return 0
    from . import hostbench
    res = hostbench.run(args.params, args.gains)
    print(json.dumps(res, indent=2) if args.json else
          "\n".join(f"{k}: {v:,.0f}" if isinstance(v, float) else f"{k}: {v}" for k, v in res.items()))
    return 0


def _cmd_verify(args) -> int:
    from . import verify
    res = verify.run(args.params, args.gains, n=args.n, avr=not args.no_avr)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    for law, e in res["laws"].items():
        h = e["host_vs_casadi"]
        line = (f"{law:<12} n={e['n']}  host vs CasADi: max_abs {h['max_abs']:.3g}, "
                f"max_rel {h['max_rel']:.3g} ({h['worst_rel_output']})")
        if "avr_vs_host" in e:
            a = e["avr_vs_host"]
            line += (f"  |  AVR vs host: max_abs {a['max_abs']:.3g}, max_rel {a['max_rel']:.3g}, "
                     f"max_ulp {a['max_ulp']} ({100 * a['ulp_le_4_fraction']:.1f} % within 4 ulp)")
        print(line)
    return 0


def _cmd_check(args) -> int:
    from . import audit
    if args.only:
        known = {c[0] for c in audit.CHECKS}
        unknown = sorted(set(args.only) - known)
        if unknown:
            raise params_mod.ParamError(f"--only: unknown check(s) {', '.join(unknown)} "
                                        "(`symquad check --json` lists the ids)")
    results = audit.run(only=set(args.only) if args.only else None)
    if args.report:
        from pathlib import Path
        Path(args.report).write_text(audit.report_markdown(results) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps(audit.as_json(results), indent=2, ensure_ascii=False))
    else:
        print(f"{'check':<38} {'equations':<22} {'status':<14} detail")
        for r in results:
            eqs = ", ".join(r.equations)
            eqs = eqs if len(eqs) <= 22 else eqs[:19] + "..."
            print(f"{r.id:<38} {eqs:<22} {r.status:<14} {r.detail}")
        s = audit.summary(results)
        print(f"\n{s['holds']} hold, {s['erratum']} errata, {s['approximation']} approximations, "
              f"{s['fail']} failures")
    return 1 if any(r.status == "fail" for r in results) else 0


def _cmd_fuzz(args) -> int:
    from . import fuzz
    res = fuzz.run(args.n, args.seed, args.params, args.gains)
    ok = fuzz.passed(res)
    if args.json:
        print(json.dumps(res["laws"] | {"helpers": res["helpers"]}, indent=2))
        return 0 if ok else 1
    print(f"fuzz: {res['n']} cases per law (seed {res['seed']}), ASan + UBSan")
    print(f"  {'law':<12} {'accepted':>9} {'rejected':>9} {'resets':>7} {'non-fin':>7} {'range':>6} "
          f"{'chg-rej':>7} {'sanit':>5} {'max|x|':>9}  bounds")
    for law, e in res["laws"].items():
        b = e.get("state_within_projection_bounds")
        print(f"  {law:<12} {e['accepted']:>9} {e['rejected']:>9} {e['state_resets']:>7} "
              f"{e['non_finite_outputs']:>7} {e['out_of_range_outputs']:>6} "
              f"{e['state_changed_on_reject']:>7} {e['sanitizer_errors']:>5} {e['max_abs_state']:>9.4g}  "
              f"{'-' if b is None else ('within' if b else 'VIOLATED')}")
    h = res["helpers"]
    print(f"  helpers: esc {h['esc']['bad_pulses']} bad pulses / {h['esc']['bad_masks']} bad masks, "
          f"thrust {h['thrust']['bad']} bad, rc {h['rc']['rejected_references']} rejected references, "
          f"{h['sanitizer_errors']} sanitizer errors ({h['esc']['cases']} cases each)")
    print("passed" if ok else "FAILED")
    return 0 if ok else 1


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="symquad", description=__doc__)
    ap.add_argument("--version", action="version", version=f"symquad {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    sp = sub.add_parser("params", help="show the parameters, derived values included")
    sp.add_argument("--params", metavar="FILE", help="parameter file (default: thesis platform)")
    sp.add_argument("--show", action="store_true", help="print every value (the default action)")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=_cmd_params)

    from .closedloop import SCENARIOS
    from .laws.gains import LAWS
    ss = sub.add_parser("simulate", help="closed-loop simulation of one law")
    ss.add_argument("--controller", required=True, choices=LAWS)
    ss.add_argument("--scenario", default="regulate", choices=SCENARIOS)
    ss.add_argument("--duration", type=_number(0.0, SIM_MAX_DURATION_S, lo_open=True), default=5.0,
                    metavar="S", help=f"simulated time, (0, {SIM_MAX_DURATION_S:g}] s")
    ss.add_argument("--rate", type=_number(*SIM_RATE_HZ), default=None, metavar="HZ",
                    help="controller rate (default: control.rate_hz of the gains file), "
                         f"[{SIM_RATE_HZ[0]:g}, {SIM_RATE_HZ[1]:g}] Hz, duration x rate <= {SIM_MAX_STEPS}")
    ss.add_argument("--plot", metavar="FILE.png")
    ss.add_argument("--json", action="store_true")
    ss.add_argument("--find-min-rate", action="store_true",
                    help="lowest rate (bisection) meeting the regulate claim (3.0 s)")
    ss.add_argument("--params", metavar="FILE")
    ss.add_argument("--gains", metavar="FILE")
    ss.add_argument("--gain", action="append", type=_parse_gain, metavar="LAW.KEY=V[,V...]",
                    help="override a gain, e.g. afibs_euler.lambda=1e4")
    ss.add_argument("--noise-gyro", type=_number(0.0, NOISE_GYRO_MAX), default=0.0, metavar="RAD_S")
    ss.add_argument("--noise-attitude", type=_number(0.0, NOISE_ATTITUDE_MAX), default=0.0, metavar="RAD")
    ss.add_argument("--motor-tau", type=_number(0.0, MOTOR_TAU_MAX), default=0.0, metavar="S")
    ss.add_argument("--plant-inertia-scale", type=_number(*INERTIA_SCALE), default=1.0, metavar="F",
                    help="plant inertias = F x the controller's (model uncertainty)")
    ss.add_argument("--seed", type=int, default=0)
    ss.add_argument("--compiled", action="store_true",
                    help="close the loop through the compiled firmware C (host build)")
    ss.set_defaults(func=_cmd_simulate)

    sg = sub.add_parser("generate", help="regenerate the firmware sources (firmware_out/)")
    sg.add_argument("--params", metavar="FILE")
    sg.add_argument("--gains", metavar="FILE")
    sg.add_argument("--out", metavar="DIR", help="output folder (default: firmware_out/)")
    sg.add_argument("--check", action="store_true",
                    help="exit 1 when the folder differs from a fresh generation (stale)")
    sg.set_defaults(func=_cmd_generate)

    sb = sub.add_parser("bench", help="step timing and sizes: avr (simavr) or host")
    sb.add_argument("--target", choices=("avr", "host"), required=True)
    sb.add_argument("--json", action="store_true")
    sb.add_argument("--params", metavar="FILE")
    sb.add_argument("--gains", metavar="FILE")
    sb.add_argument("--vectors", type=_count(1, BENCH_MAX_VECTORS), default=24,
                    help=f"input vectors per law (avr), 1..{BENCH_MAX_VECTORS}")
    sb.set_defaults(func=_cmd_bench)

    sv = sub.add_parser("verify-firmware", help="CasADi vs host C vs AVR (simavr), per output")
    sv.add_argument("--json", action="store_true")
    sv.add_argument("--params", metavar="FILE")
    sv.add_argument("--gains", metavar="FILE")
    sv.add_argument("-n", type=_count(1, VERIFY_MAX_N), default=1000,
                    help=f"input vectors per law (default 1000), 1..{VERIFY_MAX_N}")
    sv.add_argument("--no-avr", action="store_true", help="skip the simavr runs")
    sv.set_defaults(func=_cmd_verify)

    from .fuzz import N_DEFAULT as FUZZ_N, N_MAX as FUZZ_N_MAX, SEED as FUZZ_SEED
    sz = sub.add_parser("fuzz", help="every step and I/O helper under ASan + UBSan on edge-class inputs")
    sz.add_argument("--n", type=_count(1, FUZZ_N_MAX), default=FUZZ_N,
                    help=f"cases per law (default {FUZZ_N}), 1..{FUZZ_N_MAX}")
    sz.add_argument("--seed", type=_count(0, 2**63 - 1), default=FUZZ_SEED)
    sz.add_argument("--json", action="store_true")
    sz.add_argument("--params", metavar="FILE")
    sz.add_argument("--gains", metavar="FILE")
    sz.set_defaults(func=_cmd_fuzz)

    sc = sub.add_parser("check", help="verify the thesis equation by equation")
    sc.add_argument("--json", action="store_true")
    sc.add_argument("--report", metavar="FILE.md", help="also write the Markdown report")
    sc.add_argument("--only", action="append", metavar="ID", help="run only this check (repeatable)")
    sc.set_defaults(func=_cmd_check)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (params_mod.ParamError, ValueError, RuntimeError, OSError) as exc:
        print(f"symquad: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
