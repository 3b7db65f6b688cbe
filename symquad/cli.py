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


def _parse_gain(text: str):
    try:
        lhs, rhs = text.split("=", 1)
        law, key = lhs.split(".", 1)
        vals = [float(v) for v in rhs.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--gain expects LAW.KEY=V[,V...], e.g. afibs_euler.lambda=1e4,1e4,1e4; got {text!r}")
    return law, key, vals


def _load_gains(args):
    from .laws import gains as gains_mod
    g = gains_mod.load(args.gains)
    for law, key, vals in args.gain or []:
        if law not in g.data or key not in g.data[law]:
            raise params_mod.ParamError(f"--gain: unknown gain {law}.{key}")
        cur = g.data[law][key]
        if isinstance(cur, tuple) and len(vals) == 1:
            vals = vals * len(cur)
        if isinstance(cur, tuple) and len(vals) != len(cur):
            raise params_mod.ParamError(f"--gain: {law}.{key} needs {len(cur)} values, got {len(vals)}")
        g = g.replace(law, **{key: vals if isinstance(cur, tuple) else vals[0]})
    return g


def _cmd_simulate(args) -> int:
    import math

    from . import closedloop as cl
    P = params_mod.load(args.params)
    G = _load_gains(args)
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
    a = audit.Audit(args.printed)
    verdicts = a.run(only=args.only)
    out = audit.as_json(a, verdicts)
    if args.report:
        from pathlib import Path
        from .audit import report
        Path(args.report).write_text(report.render(a, verdicts, out["checks"]), encoding="utf-8")
    if args.json:
        print(json.dumps(out, indent=2, ensure_ascii=False))
    else:
        print(f"transcription: {out['transcription']}")
        print(f"{'eq.':<12} {'status':<14} detail")
        for v in verdicts:
            print(f"{v.id:<12} {v.status:<14} {v.detail}")
        for c in out["checks"]:
            if c["status"] == "fail":
                print(f"check {c['id']}: fail: {c['detail']}")
        s = out["summary"]
        print("\n" + ", ".join(f"{s[k]} {k}" for k in audit.STATUSES))
    return 1 if any(v.status == "fail" for v in verdicts) else 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="symquad", description=__doc__)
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
    ss.add_argument("--duration", type=float, default=5.0, metavar="S")
    ss.add_argument("--rate", type=float, default=None, metavar="HZ",
                    help="controller rate (default: control.rate_hz of the gains file)")
    ss.add_argument("--plot", metavar="FILE.png")
    ss.add_argument("--json", action="store_true")
    ss.add_argument("--find-min-rate", action="store_true",
                    help="lowest rate (bisection) meeting the regulate claim (3.0 s)")
    ss.add_argument("--params", metavar="FILE")
    ss.add_argument("--gains", metavar="FILE")
    ss.add_argument("--gain", action="append", type=_parse_gain, metavar="LAW.KEY=V[,V...]",
                    help="override a gain, e.g. afibs_euler.lambda=1e4")
    ss.add_argument("--noise-gyro", type=float, default=0.0, metavar="RAD_S")
    ss.add_argument("--noise-attitude", type=float, default=0.0, metavar="RAD")
    ss.add_argument("--motor-tau", type=float, default=0.0, metavar="S")
    ss.add_argument("--plant-inertia-scale", type=float, default=1.0, metavar="F",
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
    sb.add_argument("--vectors", type=int, default=24, help="input vectors per law (avr)")
    sb.set_defaults(func=_cmd_bench)

    sv = sub.add_parser("verify-firmware", help="CasADi vs host C vs AVR (simavr), per output")
    sv.add_argument("--json", action="store_true")
    sv.add_argument("--params", metavar="FILE")
    sv.add_argument("--gains", metavar="FILE")
    sv.add_argument("-n", type=int, default=1000, help="input vectors per law (default 1000)")
    sv.add_argument("--no-avr", action="store_true", help="skip the simavr runs")
    sv.set_defaults(func=_cmd_verify)

    sc = sub.add_parser("check", help="verify the thesis equation by equation")
    sc.add_argument("--json", action="store_true")
    sc.add_argument("--printed", metavar="FILE", help="transcription to audit (default: the thesis', "
                    "symquad/data/thesis_equations.toml)")
    sc.add_argument("--report", metavar="FILE.md", help="also write the Markdown report")
    sc.add_argument("--only", action="append", metavar="ID", help="audit only this equation, e.g. 3.14 "
                    "(repeatable)")
    sc.set_defaults(func=_cmd_check)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (params_mod.ParamError, ValueError, RuntimeError) as exc:
        print(f"symquad: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
