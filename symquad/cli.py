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


def _floats3(text: str):
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) not in (1, 3):
        raise argparse.ArgumentTypeError(f"expected V or X,Y,Z (numbers), got {text!r}")
    return tuple(vals * 3 if len(vals) == 1 else vals)


def _run_values(args) -> dict:
    """The run parameters (symquad.sweep.PARAMETERS) given by simulate options."""
    from .sweep import SIMULATE_OPTIONS
    out = {}
    for opt, names in SIMULATE_OPTIONS:
        val = getattr(args, opt[2:].replace("-", "_"))
        if val is None:
            continue
        for name, v in zip(names, val if isinstance(val, tuple) else (val,)):
            out[name] = float(v)
    return out


def _cmd_simulate(args) -> int:
    import math

    from . import closedloop as cl
    from . import sweep
    P = params_mod.load(args.params)
    G = _load_gains(args)
    values = _run_values(args)
    sweep.check_values(values)
    if args.compiled and not args.find_min_rate:
        # the compiled closed loop: the firmware step and the plant in C (the sweep loop)
        from . import compiled
        ctl = compiled.load(args.controller, params=P, gains=G)
        m, res = sweep.simulate_compiled(args.controller, values, args.seed, args.scenario,
                                         args.duration, params=P, gains=G, controller=ctl)
        return _report_simulate(args, m, res)
    plant = sweep.scaled_params(P, values)
    kw = dict(params=P, plant_params=plant, gains=G, noise_gyro=values.get("gyro_noise", 0.0),
              noise_attitude=values.get("attitude_noise", 0.0), motor_tau=values.get("motor_tau", 0.0),
              seed=args.seed, gyro_bias=tuple(values.get(f"gyro_bias_{a}", 0.0) for a in "xyz"))
    if "roll0" in values:
        kw["eta0"] = (values["roll0"], values["pitch0"], values["yaw0"])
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
    return _report_simulate(args, res.metrics(), res)


def _report_simulate(args, m, res) -> int:
    from . import closedloop as cl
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
    if "run" in m:
        r = m["run"]
        print(f"  compiled closed loop, seed {m['seed']}: diverged {r['diverged']}, success "
              f"{r['success']}, max |error| {r['max_error_rad']:.4f} rad")
    return 0


def _cmd_sweep(args) -> int:
    from . import sweep
    if args.out:
        sweep.check_out_path(args.out)
    table, summary = sweep.run(args.controller, args.n, args.scenario, args.uncertainty or (),
                               seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                               duration=args.duration, chunk=args.chunk, params_path=args.params,
                               gains_path=args.gains)
    if args.out:
        sweep.write_table(table, args.out)
    if args.plot:
        sweep.plot(table, summary, args.plot)
    if args.json:
        print(json.dumps(_finite(summary), allow_nan=False))
        return 0
    s = summary
    print(f"{s['controller']} / {s['scenario']}: {s['runs']} runs on {s['workers']} worker(s) in "
          f"{s['wall_s']:.2f} s ({s['runs_per_s']:,.0f} runs/s, {s['steps_per_s']:,.0f} steps/s)")
    print(f"  success {100 * s['success_rate']:.2f} % ({s['success_definition']}); "
          f"diverged {s['diverged']}")
    fmt = lambda v: "never" if v is None else f"{v:.3f} s"  # noqa: E731
    print(f"  settle time (slowest axis): p50 {fmt(s['settle_s']['p50'])}, p95 "
          f"{fmt(s['settle_s']['p95'])}, max {fmt(s['settle_s']['max'])}")
    print("  worst runs (reproduce each alone with its command):")
    for w in s["worst"]:
        print(f"    run {w['run']}: settle {fmt(w['settle_s'])}, diverged {w['diverged']}")
        print(f"      {w['command']}")
    return 0


def _finite(obj):
    """JSON has no infinity: a settle time that never came is written as null."""
    import math
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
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
    ss.add_argument("--plant-inertia-scale", type=_floats3, default=None, metavar="F|FX,FY,FZ",
                    help="plant inertias = F x the controller's (model uncertainty), or per axis")
    ss.add_argument("--plant-mass-scale", type=float, default=None, metavar="F")
    ss.add_argument("--plant-arm-scale", type=float, default=None, metavar="F")
    ss.add_argument("--plant-thrust-scale", type=float, default=None, metavar="F",
                    help="plant thrust factor b = F x the controller's")
    ss.add_argument("--plant-drag-scale", type=float, default=None, metavar="F",
                    help="plant drag factor k = F x the controller's")
    ss.add_argument("--gyro-bias", type=_floats3, default=None, metavar="BX,BY,BZ",
                    help="constant gyro offsets (rad/s)")
    ss.add_argument("--eta0", type=_floats3, default=None, metavar="ROLL,PITCH,YAW",
                    help="initial attitude (rad; default the thesis' 0.2,0.1,0.3)")
    ss.add_argument("--seed", type=int, default=0,
                    help="noise seed (with --compiled: the sweep loop's generator, as a sweep run)")
    ss.add_argument("--compiled", action="store_true",
                    help="the compiled closed loop: firmware C and plant in C (host build), "
                         "as one run of `symquad sweep`")
    ss.set_defaults(func=_cmd_simulate)

    sw = sub.add_parser("sweep", help="Monte Carlo robustness sweep of a compiled controller (Dask)")
    sw.add_argument("--controller", required=True, choices=LAWS)
    sw.add_argument("--n", type=int, required=True, metavar="N", help="number of runs")
    sw.add_argument("--scenario", default="regulate", choices=SCENARIOS)
    sw.add_argument("--uncertainty", action="append", metavar="NAME=SPEC",
                    help="e.g. mass=uniform:0.9,1.1, motor_tau=fixed:0.03, rate=choice:200,400, "
                         "gyro_noise=normal:0.005,0.001 (README 'Monte Carlo sweeps')")
    sw.add_argument("--seed", type=int, default=0, help="master seed of parameters and run seeds")
    grp = sw.add_mutually_exclusive_group()
    grp.add_argument("--workers", type=int, default=2, metavar="W",
                     help="LocalCluster worker processes (default 2; 0 = in this process, no Dask)")
    grp.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler")
    sw.add_argument("--duration", type=float, default=5.0, metavar="S")
    sw.add_argument("--chunk", type=int, default=None, metavar="RUNS", help="runs per Dask task")
    sw.add_argument("--json", action="store_true")
    sw.add_argument("--plot", metavar="FILE.png")
    sw.add_argument("--out", metavar="FILE", help="per-run results (.parquet or .csv)")
    sw.add_argument("--params", metavar="FILE")
    sw.add_argument("--gains", metavar="FILE")
    sw.set_defaults(func=_cmd_sweep)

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
    sc.add_argument("--report", metavar="FILE.md", help="also write the Markdown report")
    sc.add_argument("--only", action="append", metavar="ID", help="run only this check (repeatable)")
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
