"""symquad: quadrotor models and the thesis' four attitude laws (bs_euler, afibs_euler, bs_quat,
afbs_quat), checked equation by equation, simulated in closed loop, and generated as C for the
ATmega2560 of the APM 2.6 (an Arduino library with a bare-metal example beside it)."""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import shlex
import shutil
import sys
import threading
import time

from pathlib import Path

from . import __version__
from . import options
from . import params as params_mod

from .closedloop import NEVER   # how text writes a settle time that never comes (JSON: null)


def _settle_text(value, width: int = 0, digits: int = 3) -> str:
    import math
    text = NEVER if value is None or math.isinf(value) else f"{value:.{digits}f}"
    return f"{text:>{width}}" if width else text


@contextlib.contextmanager
def _progress(label: str, after_s: float = 2.0):
    """An elapsed-time indicator on stderr while a long command works: only when stderr is a
    terminal, and only once the command has run for ``after_s`` (short runs print nothing)."""
    if not sys.stderr.isatty():
        yield
        return
    done = threading.Event()

    def spin():
        t0 = time.monotonic()
        frames = "|/-\\"
        i = 0
        if done.wait(after_s):
            return
        while not done.wait(0.25):
            sys.stderr.write(f"\r{frames[i % 4]} {label}: {time.monotonic() - t0:5.0f} s")
            sys.stderr.flush()
            i += 1
        sys.stderr.write("\r\033[K")
        sys.stderr.flush()
    th = threading.Thread(target=spin, daemon=True)
    th.start()
    try:
        yield
    finally:
        done.set()
        th.join()


def _init_file(option: str, path: str, source) -> int:
    """Copy a shipped default file (parameters, gains) to ``path`` to edit; never overwrites."""
    import os
    options.out_file(option, path, (".toml",))
    if os.path.lexists(path):
        raise params_mod.ParamError(f"{option} {path}: exists; refusing to overwrite it")
    shutil.copyfile(source, path)
    _wrote(f"a copy of {source.name}", path)
    return 0


def _cmd_params(args) -> int:
    if args.init:
        return _init_file("--init", args.init, params_mod.DEFAULT_PATH)
    p = params_mod.load(args.params)
    if args.json:
        json.dump(p.as_json(), sys.stdout, indent=2, sort_keys=False)
        sys.stdout.write("\n")
        return 0
    rows = [("derived and model quantities (SI)", [(n, q) for n, q in p.derived.items()]),
            ("inputs", [(f"{sec}.{k}", q) for sec, entries in p.raw.items() for k, q in entries.items()])]
    width = max(len(n) for _, r in rows for n, _ in r)
    cols = shutil.get_terminal_size((100, 24)).columns if sys.stdout.isatty() else 0
    print(f"parameter file: {p.path}")
    for title, entries in rows:
        print(f"\n{title}:")
        print(f"  {'name':<{width}}  {'value':>12}  {'unit':<9}  source")
        for name, q in entries:
            line = f"  {name:<{width}}  {q.value:>12.6g}  {q.unit:<9}  {q.source}"
            print(line if not cols or len(line) <= cols else line[:cols - 3] + "...")
    return 0


def _cmd_gains(args) -> int:
    from .laws import gains as gains_mod
    from .laws import registry
    if args.init:
        return _init_file("--init", args.init, gains_mod.DEFAULT_PATH)
    g = _load_gains(args)
    if args.json:
        json.dump({"file": g.path, **g.as_json()}, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    dt = 1.0 / g.rate_hz
    print(f"gains file: {g.path}")
    print(f"control.rate_hz = {g.rate_hz:g} (dt = {dt:g} s); fuzzy sets: "
          + ", ".join(f"{k} = {list(v)}" for k, v in g.fuzzy.items()))
    for law in registry.REGISTRY.values():
        print(f"\n[{law.name}]  {law.title}")
        for gn in law.gains:
            val = g[law.name][gn.name]
            shown = ("on" if val else "off") if gn.kind == "bool" else (
                "[" + ", ".join(f"{x:g}" for x in val) + "]" if isinstance(val, tuple) else f"{val:g}")
            cond = ""
            if gn.per_step:
                xs = val if isinstance(val, tuple) else (val,)
                limit = registry.PER_STEP[gn.per_step][0]
                cond = f"  dt*{gn.name} max {max(xs) * dt:.3g} < {limit:g} ({gn.per_step})"
            rng = "" if gn.kind == "bool" else f" in {gn.describe()}"
            print(f"  {gn.name:<22} {shown:<34}{rng}{cond}")
            if gn.doc:
                print(f"  {'':<22} {gn.doc}")
    return 0


# Limits of the resource-bounded options (docs/guides/safety.md)
SIM_MAX_DURATION_S = options.MAX_DURATION_S
SIM_RATE_HZ = (1.0, 10000.0)
SIM_MAX_STEPS = options.MAX_STEPS  # duration x rate (memory of the recorded trajectory)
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


def _seed(text: str) -> int:
    """The one seed type of every command (options.seed: a whole number in [0, 2^63 - 1])."""
    try:
        return options.seed("", text)
    except params_mod.ParamError as exc:
        raise argparse.ArgumentTypeError(str(exc).lstrip()) from None


SEED_HELP = f"a whole number in {options.SEED_RANGE}"


def _wrote(what: str, path) -> None:
    """Say where an output file went (stderr: stdout may be JSON)."""
    import os
    print(f"symquad: wrote {what} to {os.path.abspath(path)}", file=sys.stderr)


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
        kind = gains_mod.schema()[law][key]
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
    if args.plot:
        options.plot_file("--plot", args.plot)
    P = params_mod.load(args.params)
    G = _load_gains(args)
    rate = args.rate if args.rate is not None else G.rate_hz
    if not SIM_RATE_HZ[0] <= rate <= SIM_RATE_HZ[1]:
        raise params_mod.ParamError(f"rate {rate:g} Hz is outside [{SIM_RATE_HZ[0]:g}, {SIM_RATE_HZ[1]:g}]")
    if not args.find_min_rate:
        options.duration("--duration", args.duration, rate)
    values = _run_values(args)
    board = None
    if args.board is not None:
        from . import pil
        board, eta0 = pil.board_from_report(args.board, args, rate, P)
        if "roll0" not in values:       # the PIL flight's initial attitude
            values.update(zip(("roll0", "pitch0", "yaw0"), eta0))
    sweep.check_values(values)
    sweep.check_estimator(args.estimator)
    plant = sweep.scaled_params(P, values)
    if args.compiled and not args.find_min_rate:
        # the compiled closed loop: the firmware step and the plant in C (the sweep loop)
        from . import compiled
        ctl = compiled.load(args.controller, params=P, gains=G)
        m, res = sweep.simulate_compiled(args.controller, values, args.seed, args.scenario,
                                         args.duration, params=P, gains=G, controller=ctl,
                                         estimator=args.estimator, board=board)
        return _report_simulate(args, m, res, plant.omega_max)
    kw = dict(params=P, plant_params=plant, gains=G, noise_gyro=values.get("gyro_noise", 0.0),
              noise_attitude=values.get("attitude_noise", 0.0), motor_tau=values.get("motor_tau", 0.0),
              seed=args.seed, gyro_bias=tuple(values.get(f"gyro_bias_{a}", 0.0) for a in "xyz"))
    if args.estimator:
        # the Python twin of the IMU model and the estimator's double-precision update (with
        # --compiled: the firmware's estimator C) instead of the attitude-noise model
        from . import compiled as compiled_mod
        kw["estimator"] = (compiled_mod.load_estimator(args.estimator, params=P, gains=G)
                           if args.compiled else args.estimator)
        full = sweep.run_values_full(values, P, G, args.estimator)
        kw["imu_params"] = sweep.imu_arrays(P, {k: [v] for k, v in full.items()})[0]
    if "roll0" in values:
        kw["eta0"] = (values["roll0"], values["pitch0"], values["yaw0"])
    if args.compiled:
        from . import compiled
        kw["controller"] = compiled.load(args.controller, params=P, gains=G)
    if args.find_min_rate:
        with _progress(f"{args.controller}: bisecting the control rate"):
            rate = cl.find_min_rate(args.controller, accepted=cl.buildable(P, G), **kw)
        out = {"controller": args.controller, "min_rate_hz": None if math.isinf(rate) else rate,
               "settle_limit_s": 3.0}
        if args.json:
            print(json.dumps(out))
        elif out["min_rate_hz"] is None:
            print(f"{args.controller}: no rate up to 1000 Hz meets the regulate claim "
                  f"(settle within {out['settle_limit_s']:g} s): min rate {NEVER}")
        else:
            print(f"{args.controller}: lowest rate meeting the regulate claim: {out['min_rate_hz']:.0f} Hz "
                  "(a whole rate `symquad generate` accepts for these gains)")
        return 0
    with _progress(f"{args.controller}/{args.scenario}: simulating"):
        res = cl.run(args.controller, args.scenario, duration=args.duration, rate_hz=args.rate, **kw)
    m = res.metrics()
    if args.estimator:
        m["estimator"] = args.estimator
    return _report_simulate(args, m, res, plant.omega_max)


def _report_simulate(args, m, res, omega_max: float) -> int:
    from . import closedloop as cl
    if args.plot:
        cl.plot(res, args.plot, omega_max=omega_max,
                implementation="compiled firmware C, C plant" if args.compiled else "CasADi step")
        _wrote("the plot", args.plot)
    if args.json:
        print(json.dumps(_finite(m), allow_nan=False))
        return 0
    via = f" through the IMU and {m['estimator']}" if m.get("estimator") else ""
    print(f"{m['controller']}{via} / {m['scenario']} at {m['rate_hz']:g} Hz for {m['duration_s']:g} s")
    print(f"  {'axis':<6} {'settle_s':>9} {'overshoot':>10} {'iae':>9} {'final_err':>10}")
    for name, a in m["axes"].items():
        print(f"  {name:<6} {_settle_text(a['settle_s'], 9)} {a['overshoot_rad']:>10.4f} {a['iae']:>9.4f} "
              f"{a['final_error_rad']:>10.2e}")
    print(f"  saturated_fraction {m['saturated_fraction']:.3f} (saturation ends at "
          f"{m['saturation_end_s']:.3f} s), max_omega {m['max_omega']:.1f} rad/s")
    if "run" in m:
        r = m["run"]
        print(f"  compiled closed loop, seed {m['seed']}: diverged {r['diverged']}, success "
              f"{r['success']}, max |error| {r['max_error_rad']:.4f} rad")
    return 0


def _cmd_pil(args) -> int:
    from . import pil
    if args.plot:
        options.plot_file("--plot", args.plot)
    from .laws import load_gains
    P = params_mod.load(args.params)
    G = load_gains(args.gains)
    if args.firmware is not None:
        pil.check_inputs(args.controller, args.scenario, args.duration, args.seed, args.firmware,
                         args.estimator)
    else:
        pil.check_inputs(args.controller, args.scenario, args.duration, args.seed, None, args.estimator)
        with _progress(f"{args.controller}: generating its firmware tree"):
            args.firmware = str(pil.image_tree(args.controller, None, args.params, args.gains))
        pil.check_inputs(args.controller, args.scenario, args.duration, args.seed, args.firmware,
                         args.estimator)
    if args.search_io:
        with _progress(f"{args.controller}: the board's I/O over {args.search_io + 5} flights"):
            res = pil.search_board_io(args.controller, args.search_io, args.seed, args.firmware,
                                      params=P, gains=G)
        if args.json:
            print(json.dumps(res))
        else:
            print(f"{args.controller}: board I/O of a step that ran the law, worst of {res['flights']} "
                  f"flights: {res['board_io_max']} cycles ({res['worst_scenario']}); worst loop "
                  f"{res['busy_max']} cycles")
        return 0
    sc = pil.builtin_scenario(args.scenario, args.duration, P, None) if args.scenario in pil.cl.SCENARIOS \
        else pil.load_scenario(args.scenario)
    with _progress(f"{args.controller}/{sc.name}: flying the image in simavr"):
        rep, tr = pil.run(args.controller, sc, args.duration, args.seed, args.firmware, P, G,
                          motor_tau=args.motor_tau)
    rep["estimator"] = pil.image_estimator(args.firmware)
    if args.plot and len(tr.rec) > 1:
        from . import closedloop as cl
        cl.plot(pil.result(rep, tr, sc), args.plot, omega_max=P.model_dict()["omega_max"])
    if args.json:
        print(json.dumps(_finite(rep), allow_nan=False))
        return 0
    a, tm = rep["arming"], rep["timing"]
    print(f"{rep['controller']} / {rep['scenario']}: the image of {args.firmware} in simavr "
          f"({rep['image']['flash_bytes']} B flash, {rep['image']['sram_bytes']} B static SRAM), "
          f"seed {rep['seed']}")
    armed = "never" if a["arming_time_s"] is None else f"{a['arming_time_s']:.4f} s after the gesture"
    print(f"  armed: {armed}; released at {a['released_at_s']:.4f} s")
    if rep["axes"]:
        print(f"  {'axis':<6} {'settle_s':>9} {'overshoot':>10} {'iae':>9} {'final_err':>10}")
        for name, ax in rep["axes"].items():
            print(f"  {name:<6} {_settle_text(ax['settle_s'], 9)} {ax['overshoot_rad']:>10.4f} "
                  f"{ax['iae']:>9.4f} {ax['final_error_rad']:>10.2e}")
    if "period_s" in tm:
        print(f"  control period {tm['period_s']['mean'] * 1e3:.4f} ms (jitter {tm['jitter_s'] * 1e6:.1f} us), "
              f"loop {tm['loop_cycles']['max']} cycles max = CPU load {tm['cpu_load']:.3f}, "
              f"overruns {tm['overruns']}, samples lost {tm['samples_lost']}")
    for k, e in rep["esc"].items():
        if e:
            print(f"  {k}: {e['pulses']} pulses, {e['min_us']:.2f} .. {e['max_us']:.2f} us, "
                  f"period {e['period_us']:.1f} us")
    for what, f in rep.get("failsafe", {}).items():
        lat = NEVER if f["latency_s"] is None else f"{f['latency_s']:.4f} s"
        cause = "PPM stopped" if what == "ppm" else "IMU stopped answering"
        print(f"  failsafe: {cause} at {f['at_s']:.4f} s, every ESC at its minimum after {lat}")
    print(f"  wall {rep['wall_s']:.2f} s (CPU {rep['cpu_s']:.2f} s) for {rep['simulated_s']:.2f} s "
          f"simulated: {rep['wall_per_simulated_s']:.3f} s of wall time ({rep['cpu_per_simulated_s']:.3f} s "
          f"of CPU) per simulated s")
    print("  serial:")
    for line in rep["serial"]:
        print(f"    {line['t_s']:9.4f}  {line['text']}")
    return 0


def _cmd_sweep(args) -> int:
    from . import sweep
    if args.out:
        sweep.check_out_path(args.out)
    if args.plot:
        options.plot_file("--plot", args.plot)
    table, summary = sweep.run(args.controller, args.n, args.scenario, args.uncertainty or (),
                               seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                               duration=args.duration, chunk=args.chunk, params_path=args.params,
                               gains_path=args.gains, estimator=args.estimator)
    if args.out:
        sweep.write_table(table, args.out)
        _wrote("the per-run table", args.out)
    if args.plot:
        sweep.plot(table, summary, args.plot)
        _wrote("the plot", args.plot)
    if args.json:
        print(json.dumps(_finite(summary), allow_nan=False))
        return 0
    s = summary
    via = f" through the IMU and {s['estimator']}" if s.get("estimator") else ""
    print(f"{s['controller']}{via} / {s['scenario']}: {s['runs']} runs on {s['workers']} worker(s) in "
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


def _cmd_tune(args) -> int:
    from . import tune
    tune.check_options(args.controller, args.trials, args.runs_per_trial, args.objective,
                       args.holdout_runs, args.workers, args.out, args.plot, args.estimator)
    if args.plot:
        options.plot_file("--plot", args.plot)
    tune.read_space(args.controller, args.space)      # the space file, before any work
    command = "symquad " + " ".join(shlex.quote(a) for a in (args.argv or sys.argv[1:]))
    res = tune.run(args.controller, args.trials, args.runs_per_trial, args.objective, args.space,
                   seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                   estimator=args.estimator, uncertainty=args.uncertainty or (),
                   holdout_runs=args.holdout_runs, params_path=args.params,
                   gains_path=args.gains, command=command)
    G = res.pop("_gains")
    if args.out:
        Path(args.out).write_text(tune.gains_text(G, res["provenance"]), encoding="utf-8")
    if args.plot:
        tune.plot(res, args.plot)
    if args.json:
        print(json.dumps(_finite(res), allow_nan=False))
        return 0
    h = res["holdout"]
    fmt = lambda v: "never" if v is None else f"{v:.3f} s"  # noqa: E731
    print(f"{res['controller']}: {res['trials']} trials x {res['runs_per_trial']} runs "
          f"({res['feasible_trials']} feasible), best trial {res['best_trial']} "
          f"({res['objective']} {res['best_value']:.4f}) in {res['wall_s']['tuning']:.0f} s")
    print(f"  tuned gains: " + ", ".join(f"{k} = {v}" for k, v in res["tuned_gains"].items()))
    print(f"  discrete closed loop: spectral radius {res['spectral_radius']:.6f} (worst at "
          f"{res['spectral_radius_at']['rate_hz']:g} Hz, motor_tau {res['spectral_radius_at']['motor_tau_s']:g} s)")
    for label in ("shipped", "tuned"):
        s = h[label]
        print(f"  held-out ({s['runs']} runs, seed {s['seed']}) {label}: success "
              f"{100 * s['success_rate']:.2f} %, diverged {s['diverged']}, settle p50 "
              f"{fmt(s['settle_s']['p50'])}, p95 {fmt(s['settle_s']['p95'])}")
    if args.out:
        print(f"  gains file: {args.out} (symquad generate --gains {args.out})")
    return 0


def _finite(obj):
    """JSON has no infinity: a settle time that never came is written as null (text: never)."""
    import math
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _backend(parser) -> None:
    from symquad.laws.gains import BACKENDS
    parser.add_argument("--backend", choices=BACKENDS, default=None,
                        help="the laws' arithmetic: float (float32) or fixed (the fixed-point backend "
                             "with its computed error bound, codegen/fixedpoint.py); default: the gains "
                             "file's [control] backend (float)")


def _cmd_generate(args) -> int:
    from symquad.codegen import generate
    out = str(generate.DEFAULT_OUT) if args.out is None else args.out
    options.out_dir("--out", out)
    gains = None
    if args.backend is not None:      # --backend: the gains file's [control] backend overridden
        from symquad.laws import gains as gains_mod
        gains = gains_mod.load(args.gains).with_backend(args.backend)
    if args.check:
        stale = generate.stale_files(out, args.params, args.gains, target=args.target, gains=gains)
        if stale:
            print(f"symquad: {out} is stale: {', '.join(stale)} differ from a fresh generation "
                  "(run `symquad generate`)", file=sys.stderr)
            return 1
        print(f"{out}: up to date")
        return 0
    files = generate.generate(out, args.params, args.gains, target=args.target, gains=gains)
    desc = json.loads(files["build.json"])
    print(f"generated {len(files)} files for {desc['target']['name']} into {out} "
          f"(build description {desc['description_hash']})")
    kept = generate.user_files(out, files)
    if kept:
        print(f"  kept {len(kept)} file(s) symquad does not write: {', '.join(kept[:8])}"
              + (", ..." if len(kept) > 8 else ""))
    return 0


def _cmd_bench(args) -> int:
    if args.target != "host":
        from symquad.codegen import bench, targets
        tgt = targets.get(args.target)
        if tgt.family != "avr":
            raise ValueError(f"--target {args.target}: no simulator bench for this target")
        if args.measure_costs:
            from symquad.codegen import costtable
            with _progress(f"bench: measuring the runtime routines' cost table in simavr ({tgt.name})"):
                p = costtable.write(tgt)
            print(f"bench: cost table written to {p}", file=sys.stderr)
        if args.search:
            from symquad.codegen import search
            from symquad.laws import gains as gains_mod
            backend = args.backend or gains_mod.load(args.gains).backend
            gens = args.generations or search.GENERATIONS[backend]
            with _progress(f"bench: searching the slowest valid inputs ({gens} generations per "
                           f"law, seed {search.SEED}, {backend} backend)"):
                t0 = time.monotonic()
                found = search.run(args.params, args.gains, laws=args.law, target=tgt.name,
                                   generations=args.generations, backend=args.backend,
                                   log=lambda m: print(m, file=sys.stderr))
            print(f"bench: winners of {', '.join(found['laws']) or 'no law'} written to "
                  f"{search.path(tgt)} ({time.monotonic() - t0:.0f} s)", file=sys.stderr)
        with _progress(f"bench: building and running the laws in simavr ({tgt.name})"):
            res = bench.run_avr_bench(args.params, args.gains, laws=args.law, n_vectors=args.vectors,
                                      target=tgt.name, backend=args.backend)
        from symquad.codegen import est_bench
        with _progress(f"bench: the estimators in simavr with a worst-case search ({tgt.name})"):
            est_gains = None
            if args.backend is not None:      # --backend: the estimators follow [control] backend too
                from symquad.laws import gains as gains_mod
                est_gains = gains_mod.load(args.gains).with_backend(args.backend)
            res["estimators"] = est_bench.run(args.params, args.gains, target=tgt.name,
                                              gains=est_gains)["estimators"]
        if args.json:
            print(json.dumps(res, indent=2))
            return 0
        print(f"{res['mcu']} at {res['f_cpu'] / 1e6:g} MHz, {res['vectors']} input vectors, budget "
              f"{res['budget_cycles']} cycles per step at {res['rate_hz']:g} Hz")
        print(f"  {'law':<12} {'min':>7} {'median':>7} {'max':>7} {'max Hz':>7} {'wcet':>7} {'ratio':>5} "
              f"{'kern max':>8} {'flash':>6} {'sram':>5} {'stack':>5} | {'base max':>8} {'flash':>6}")
        for law, e in res["laws"].items():
            c, b = e["cycles"], e.get("baseline", {})
            print(f"  {law:<12} {c['min']:>7} {c['median']:>7} {c['max']:>7} "
                  f"{res['f_cpu'] / c['max']:>7.0f} {e['wcet_cycles'] or '-':>7} "
                  f"{'-' if e['wcet_vs_measured'] is None else format(e['wcet_vs_measured'], '.2f'):>5} "
                  f"{e['kernel_cycles']['max']:>8} "
                  f"{e['flash_bytes']:>6} {e['sram_bytes']:>5} "
                  f"{e['stack_bytes']:>5} | {b.get('cycles', {}).get('max', '-'):>8} "
                  f"{b.get('flash_bytes', '-'):>6}")
        print("  (cycles: the whole public step with its input checks, measured; wcet: its static "
              "bound over all inputs (symquad.codegen.wcet), ratio = wcet / measured max; kern max: "
              "law + allocation inside the step, the slowest vector, comparable with base max: the "
              "CasADi-codegen baseline's slowest)")
        for law, e in res["laws"].items():
            if e.get("error_bound"):
                eb = e["error_bound"]
                print(f"  {law}: fixed-point backend, computed bound |Omega_fixed - Omega_exact| <= "
                      f"{eb['max_rad_s']:.3f} rad/s per rotor (must {eb['must_rad_s']}); formats "
                      f"{eb['formats']['narrowest']} .. {eb['formats']['widest']}")
        fw = res["firmware"]
        print(f"  example firmware ({fw['example_law']}): {fw['flash_bytes']} B flash, "
              f"{fw['sram_bytes']} B static SRAM")
        print(f"  {'estimator':<12} {'worst':>7} {'hover':>7} {'median':>7} {'kernel':>7} {'budget':>7} "
              f"{'flash':>6} {'sram':>5} {'stack':>5}")
        for name, e in res["estimators"].items():
            b = e["budget_cycles"]
            name = name if e.get("backend", "float") == "float" else f"{name} ({e['backend']})"
            print(f"  {name:<12} {e['worst_cycles']:>7} {e['hover_cycles']:>7} {e['cycles']['median']:>7} "
                  f"{e['kernel_cycles']['max']:>7} {b if b else '-':>7} {e['flash_bytes']:>6} "
                  f"{e['sram_bytes']:>5} {e['stack_bytes']:>5}"
                  + ("" if e["within_budget"] is None else ("  within budget" if e["within_budget"]
                                                             else "  OVER BUDGET")))
        print("  (estimators: symquad_<est>_update with its checks; worst and hover: the largest of "
              "the vectors and of a search of mutated inputs within each class)")
        for name, e in res["estimators"].items():
            if e.get("error_bound"):
                eb = e["error_bound"]
                print(f"  {name}: fixed-point backend, computed bound per update |q_fixed - q_exact| <= "
                      f"{eb['q_bound']:.3g}, ||q|^2 - 1| <= {eb['q_norm2_bound']:.3g}; formats "
                      f"{eb['formats']['narrowest']} .. {eb['formats']['widest']}")
        return 0
    from . import hostbench
    with _progress("bench: timing the host loops"):
        res = hostbench.run(args.params, args.gains)
    print(json.dumps(res, indent=2) if args.json else
          "\n".join(f"{k}: {v:,.0f}" if isinstance(v, float) else f"{k}: {v}" for k, v in res.items()))
    return 0


def _cmd_verify(args) -> int:
    from . import verify
    with _progress(f"verify-firmware: {args.n} vectors per law"):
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
    for name, e in res.get("estimators", {}).items():
        h = e["host_vs_double"]
        line = (f"{name:<12} n={e['n']}  host vs double: max_abs {h['max_abs']:.3g} "
                f"({h['worst_rel_output']})")
        if "avr_vs_host" in e:
            a = e["avr_vs_host"]
            line += (f"  |  AVR vs host: max_ulp {a['max_ulp']}, {a['status_mismatches']} status "
                     "mismatches")
        print(line)
    return 0


def _cmd_check(args) -> int:
    from . import audit
    if args.report:
        options.out_file("--report", args.report)
    with _progress("check: running the derivation audit"):
        a = audit.Audit(args.printed)
        verdicts = a.run(only=args.only)
        out = audit.as_json(a, verdicts)
    est_checks = []
    if not args.only:
        from .audit import estimators as audit_est
        with _progress("check: the estimators' section"):
            est_checks = audit_est.run()
        out["estimators"] = est_checks
    if args.report:
        from pathlib import Path
        from .audit import report
        Path(args.report).write_text(report.render(a, verdicts, out["checks"], command=_check_command(args)),
                                     encoding="utf-8")
        _wrote("the report", args.report)
    if args.json:
        print(json.dumps(out, indent=2, ensure_ascii=False))
    else:
        from .audit import report
        print(f"transcription: {out['transcription']}")
        for line in report.text(a, verdicts):
            print(line)
        for c in out["checks"]:
            if c["status"] == "fail":
                print(f"check {c['id']}: fail: {c['detail']}")
        if est_checks:
            print(f"\nestimators (symquad/estimators/, not thesis equations):")
            print(f"{'estimator':<10} {'check':<18} {'status':<7} detail")
            for c in est_checks:
                print(f"{c['estimator']:<10} {c['id']:<18} {c['status']:<7} {c['detail']}")
        s = out["summary"]
        print("\n" + ", ".join(f"{s[k]} {k}" for k in audit.STATUSES))
    return 1 if any(v.status == "fail" for v in verdicts) or any(
        c["status"] == "fail" for c in est_checks) else 0


def _check_command(args) -> str:
    """The command that wrote a derivation report (its header says how to regenerate it)."""
    import shlex
    parts = ["symquad", "check"]
    if args.printed:
        parts += ["--printed", args.printed]
    for i in args.only or ():
        parts += ["--only", i]
    return shlex.join(parts + ["--report", args.report])


def _target_names() -> list[str]:
    from .codegen import targets
    return [n for t in targets.all_targets().values() for n in (t.name, *t.aliases)]


def _cmd_arduino_build(args) -> int:
    from symquad.codegen import arduino, generate
    fw = args.fw or str(generate.DEFAULT_OUT)
    if args.keep is not None:
        options.out_dir("--keep", args.keep)
    with _progress("arduino-build: compiling the core, the library and the sketch"):
        res = arduino.build(fw, args.keep)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        for w in res["warnings"]:
            print(w)
        print(f"{res['sketch']} for {res['board']} with the Arduino core at {res['core']} "
              f"(without {', '.join(res['core_excluded'])}; {res['warning_flags']})")
        print(f"  flash {res['flash_bytes']} B of {res['flash_max']}, SRAM (static) "
              f"{res['sram_bytes']} B of {res['sram_max']}")
        print(f"  warnings: {len(res['symquad_warnings'])} from symquad's files, "
              f"{len(res['warnings']) - len(res['symquad_warnings'])} from the core")
    return 1 if res["symquad_warnings"] else 0


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions and examples as written; an option's default after its help, unless the
    help names it already or there is none to show."""

    def _get_help_string(self, action):
        h = action.help or ""
        if ("default" not in h and action.default not in (None, False, argparse.SUPPRESS)
                and action.option_strings):
            h += " (default: %(default)s)"
        return h


def _command(sub, name: str, help: str, description: str, examples: list[str]):
    import textwrap
    epilog = "examples:\n" + "\n".join(f"  {e}" for e in examples)
    return sub.add_parser(name, help=help, description=textwrap.fill(description, 88),
                          epilog=epilog, formatter_class=_Formatter)


def _files(p, gains: bool = True):
    p.add_argument("--params", metavar="FILE",
                   help="parameter file (TOML; default: the thesis platform, symquad/data/default_params.toml)")
    if gains:
        p.add_argument("--gains", metavar="FILE",
                       help="gains file (TOML; default: symquad/data/default_gains.toml)")


def _cmd_fuzz(args) -> int:
    from . import fuzz
    res = fuzz.run(args.n, args.seed, args.params, args.gains)
    ok = fuzz.passed(res)
    if args.json:
        print(json.dumps(res["laws"] | {"helpers": res["helpers"], "estimators": res["estimators"]},
                         indent=2))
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
    print(f"  estimators ({res['n_estimators']} cases each):")
    print(f"  {'estimator':<12} {'updated':>9} {'skipped':>8} {'rejected':>8} {'resets':>7} {'non-fin':>7} "
          f"{'|q|2 bad':>8} {'max||q|2-1|':>11} {'status':>6} {'sanit':>5}")
    for name, e in res["estimators"].items():
        print(f"  {name:<12} {e['updated']:>9} {e['accel_skipped']:>8} {e['rejected']:>8} "
              f"{e['state_resets']:>7} {e['non_finite_outputs']:>7} "
              f"{e['norm_violations'] + e['state_norm_violations']:>8} {e['max_norm_deviation']:>11.3g} "
              f"{e['wrong_status']:>6} {e['sanitizer_errors']:>5}")
    print("passed" if ok else "FAILED")
    return 0 if ok else 1


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(
        prog="symquad", description=__doc__, formatter_class=_Formatter,
        epilog="examples:\n  symquad simulate --controller bs_quat --plot bs_quat.png\n"
               "  symquad generate && make -C firmware_out hex\n"
               "  symquad <command> --help    (each command's options and examples)")
    ap.add_argument("--version", action="version", version=f"symquad {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sp = _command(sub, "params", "show the parameters, derived values included",
                  "Print every parameter of the file with its unit and source, and the quantities "
                  "derived from them (b, k, Omega_max, inertias, ...) with their provenance.",
                  ["symquad params --show", "symquad params --json | python3 -m json.tool",
                   "symquad params --params my_frame.toml"])
    _files(sp, gains=False)
    sp.add_argument("--show", action="store_true",
                    help="print the table of every value (also what happens without options)")
    sp.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    sp.add_argument("--init", metavar="FILE.toml",
                    help="write a copy of the default parameter file to FILE.toml (to edit), and exit")
    sp.set_defaults(func=_cmd_params)

    sgn = _command(sub, "gains", "show the gains (every law's, with ranges and provenance)",
                   "Print the control rate, the fuzzy sets and every law's gains from the gains "
                   "file (the law registry's defaults for the keys it leaves out) with their valid "
                   "ranges, their discrete-time condition at the control rate and their provenance.",
                   ["symquad gains", "symquad gains --gains tuned.toml --json",
                    "symquad gains --init my_gains.toml"])
    sgn.add_argument("--gains", metavar="FILE",
                     help="gains file (TOML; default: symquad/data/default_gains.toml)")
    sgn.add_argument("--gain", action="append", type=_parse_gain, metavar="LAW.KEY=V[,V...]",
                     help="override a gain (as simulate's --gain)")
    sgn.add_argument("--show", action="store_true", help="print the table (also without options)")
    sgn.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    sgn.add_argument("--init", metavar="FILE.toml",
                     help="write a copy of the default gains file to FILE.toml (to edit), and exit")
    sgn.set_defaults(func=_cmd_gains)

    from .closedloop import SCENARIOS
    from .laws import LAWS
    ss = _command(sub, "simulate", "closed-loop simulation of one law",
                  "Close the loop of one law around the double-precision RK4 plant (>= 1 kHz) and "
                  "print settle time, overshoot, IAE and final error per axis.  A settle time that "
                  f"never comes prints as '{NEVER}' (JSON: null).  --compiled closes the loop "
                  "through the generated firmware C instead of the CasADi step (all other options "
                  "apply, --gain included: a fresh build for the overridden gains).",
                  ["symquad simulate --controller bs_quat",
                   "symquad simulate --controller afibs_euler --gain afibs_euler.lambda=1e4 --plot out.png",
                   "symquad simulate --controller afbs_quat --compiled --scenario sine --json",
                   "symquad simulate --controller bs_euler --find-min-rate"])
    ss.add_argument("--controller", required=True, choices=list(LAWS), help="the control law")
    ss.add_argument("--scenario", default="regulate", choices=SCENARIOS,
                    help="regulate: from (0.2, 0.1, 0.3) rad to level; sine: 0.2 sin(2 pi t / 4 s) "
                         "references on all three angles")
    ss.add_argument("--duration", type=_number(0.0, SIM_MAX_DURATION_S, lo_open=True), default=5.0,
                    metavar="S", help=f"simulated time, (0, {SIM_MAX_DURATION_S:g}] s")
    ss.add_argument("--rate", type=_number(*SIM_RATE_HZ), default=None, metavar="HZ",
                    help="controller rate (default: control.rate_hz of the gains file), "
                         f"[{SIM_RATE_HZ[0]:g}, {SIM_RATE_HZ[1]:g}] Hz, duration x rate <= {SIM_MAX_STEPS}")
    ss.add_argument("--plot", metavar="FILE.png",
                    help="write the thesis-style figure (angles and references, errors, body rates, "
                         "rotor speeds; settle band, saturated intervals shaded)")
    ss.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    ss.add_argument("--find-min-rate", action="store_true",
                    help="lowest rate (bisection) meeting the regulate claim (3.0 s)")
    _files(ss)
    ss.add_argument("--gain", action="append", type=_parse_gain, metavar="LAW.KEY=V[,V...]",
                    help="override a gain (repeatable; one value sets every component), "
                         "e.g. afibs_euler.lambda=1e4")
    ss.add_argument("--noise-gyro", type=_number(0.0, NOISE_GYRO_MAX), default=0.0, metavar="RAD_S",
                    help=f"standard deviation of the gyro noise, [0, {NOISE_GYRO_MAX:g}] rad/s")
    ss.add_argument("--noise-attitude", type=_number(0.0, NOISE_ATTITUDE_MAX), default=0.0, metavar="RAD",
                    help="standard deviation of the attitude noise (a random small rotation), "
                         f"[0, {NOISE_ATTITUDE_MAX:g}] rad")
    ss.add_argument("--motor-tau", type=_number(0.0, MOTOR_TAU_MAX), default=0.0, metavar="S",
                    help=f"first-order motor lag time constant, [0, {MOTOR_TAU_MAX:g}] s (0 = none)")
    ss.add_argument("--plant-inertia-scale", type=_floats3, default=None, metavar="F|FX,FY,FZ",
                    help="plant inertias = F x the controller's (model uncertainty), or per axis")
    ss.add_argument("--plant-mass-scale", type=float, default=None, metavar="F",
                    help="plant mass = F x the controller's")
    ss.add_argument("--plant-arm-scale", type=float, default=None, metavar="F",
                    help="plant arm length = F x the controller's")
    ss.add_argument("--plant-thrust-scale", type=float, default=None, metavar="F",
                    help="plant thrust factor b = F x the controller's")
    ss.add_argument("--plant-drag-scale", type=float, default=None, metavar="F",
                    help="plant drag factor k = F x the controller's")
    ss.add_argument("--plant-rotor-drag-scale", type=float, default=None, metavar="F",
                    help="plant linear rotor drag (aero.rotor_drag_x/_y) = F x the parameter "
                         "file's (0 = the thesis' thrust-only plant)")
    ss.add_argument("--gyro-bias", type=_floats3, default=None, metavar="BX,BY,BZ",
                    help="constant gyro offsets (rad/s)")
    ss.add_argument("--estimator", default=None, metavar="NAME",
                    help="close the loop through the IMU model (MPU-6000, [imu] of the parameter "
                         "file) and this estimator: the law gets the estimate")
    ss.add_argument("--accel-bias", type=_floats3, default=None, metavar="BX,BY,BZ",
                    help="accelerometer offsets (m/s^2; --estimator)")
    ss.add_argument("--gyro-scale-error", type=_floats3, default=None, metavar="SX,SY,SZ",
                    help="gyro scale errors (fractions; --estimator)")
    ss.add_argument("--accel-scale-error", type=_floats3, default=None, metavar="SX,SY,SZ",
                    help="accelerometer scale errors (fractions; --estimator)")
    ss.add_argument("--noise-density-gyro", type=float, default=None, metavar="RAD_S_RTHZ",
                    help="gyro rate-noise density (rad/s/sqrt(Hz); --estimator; default the "
                         "parameter file's)")
    ss.add_argument("--noise-density-accel", type=float, default=None, metavar="M_S2_RTHZ",
                    help="accelerometer noise density (m/s^2/sqrt(Hz); --estimator; default the "
                         "parameter file's)")
    ss.add_argument("--eta0", type=_floats3, default=None, metavar="ROLL,PITCH,YAW",
                    help="initial attitude (rad; default the thesis' 0.2,0.1,0.3)")
    ss.add_argument("--seed", type=_seed, default=0,
                    help=f"noise seed, {SEED_HELP} (with --compiled: the sweep loop's generator, as a sweep run)")
    ss.add_argument("--compiled", action="store_true",
                    help="the compiled closed loop: firmware C and plant in C (host build), "
                         "as one run of `symquad sweep`")
    ss.add_argument("--board", default=None, metavar="PIL_JSON",
                    help="with --compiled --estimator: the sweep loop's board model fed the timeline "
                         "of a PIL flight (the JSON of `symquad pil --json`: the stand before the "
                         "release, the receiver's frames, whole-us ESC pulses at their frames' "
                         "falling edges, the MPU-6000's noise stream); the initial attitude the "
                         "flight's unless --eta0")
    ss.set_defaults(func=_cmd_simulate)

    sl = _command(sub, "pil", "processor in the loop: the firmware image in simavr on a board model",
                  "Build the firmware tree with its Makefile and run the unmodified ELF in simavr "
                  "against a model of the APM 2.6 (MPU-6000 on SPI with its data-ready on INT6, "
                  "the receiver's PPM on ICP5, ESC pulses measured on outputs 1-4, UART0), closed "
                  "through the plant and IMU model of `simulate --compiled`.  The vehicle is held on "
                  "a stand at the scenario's initial attitude until the firmware arms on the gesture "
                  "(throttle low + yaw right), then flies; prints simulate's metrics from the release "
                  "plus control period, jitter, CPU load, overruns, ESC pulses, arming time, the "
                  "serial log and the wall time per simulated second.  A scenario FILE (TOML/JSON) "
                  "gives initial_euler, sticks [[t, throttle|\"hover\", roll, pitch, yaw], ...] and "
                  "faults ppm_stop_s, imu_dead_s, who_am_i.",
                  ["symquad pil --controller bs_quat",
                   "symquad pil --controller bs_quat --scenario sine --duration 4 --json",
                   "symquad pil --controller bs_quat --scenario failsafe.toml --plot pil.png"])
    sl.add_argument("--controller", required=True, choices=list(LAWS), help="the law the image flies")
    sl.add_argument("--estimator", default=None,
                    help="the attitude estimator the image runs (checked against the image; default: its own)")
    sl.add_argument("--scenario", default="regulate", metavar="regulate|sine|FILE",
                    help="regulate: released at (0.2, 0.1, 0.3) rad, sticks centred; sine: the sine "
                         "references as stick inputs; or a scenario file")
    sl.add_argument("--duration", type=_number(0.0, 60.0, lo_open=True), default=5.0, metavar="S",
                    help="flight time after the release, (0, 60] s")
    sl.add_argument("--seed", type=_seed, default=0, help="the IMU model's noise seed, [0, 2^63)")
    sl.add_argument("--motor-tau", type=_number(0.0, MOTOR_TAU_MAX), default=0.0, metavar="S",
                    help=f"first-order motor lag time constant, [0, {MOTOR_TAU_MAX:g}] s (0 = none)")
    sl.add_argument("--firmware", default=None, metavar="DIR",
                    help="the firmware tree to build and fly (default: firmware_out when it flies "
                         "the law from the default files, else a tree `symquad generate` makes for "
                         "the law, --params and --gains in the cache)")
    sl.add_argument("--search-io", type=int, choices=range(0, 101), default=0, metavar="N",
                    help="instead of one flight: the board's I/O cycles of a step that ran the law, "
                         "the worst over regulate, sine, the status paths and N random-stick flights "
                         "(target.toml [timing] board_io_max), [0, 100]")
    sl.add_argument("--json", action="store_true", help="print the report as one JSON object")
    sl.add_argument("--plot", metavar="FILE.png", help="write the simulate figure of the flight")
    _files(sl)
    sl.set_defaults(func=_cmd_pil)

    sw = _command(sub, "sweep", "Monte Carlo robustness sweep of a compiled controller (Dask)",
                  "Run N vehicles of the compiled controller around the C plant, with the "
                  "parameters drawn from the uncertainty specs (docs/guides/simulation.md 'Monte Carlo sweeps'), "
                  "split into chunks on a Dask LocalCluster or an existing scheduler, and "
                  "print the success rate, settle-time percentiles and the worst runs, each "
                  "with the simulate command that reproduces it.",
                  ["symquad sweep --controller bs_quat --n 2000 --json",
                   "symquad sweep --controller afbs_quat --n 10000 --workers 2 --plot sweep.png",
                   "symquad sweep --controller bs_euler --n 500 --uncertainty motor_tau=fixed:0.03"])
    sw.add_argument("--controller", required=True, choices=list(LAWS), help="the control law")
    sw.add_argument("--n", type=int, required=True, metavar="N", help="number of runs")
    sw.add_argument("--scenario", default="regulate", choices=SCENARIOS,
                    help="regulate (default) or sine, as in simulate")
    sw.add_argument("--uncertainty", action="append", metavar="NAME=SPEC",
                    help="e.g. mass=uniform:0.9,1.1, motor_tau=fixed:0.03, rate=choice:200,400, "
                         "gyro_noise=normal:0.005,0.001 (docs/guides/simulation.md 'Monte Carlo sweeps')")
    sw.add_argument("--seed", type=_seed, default=0,
                    help=f"master seed of parameters and run seeds, {SEED_HELP}")
    sw.add_argument("--estimator", default=None, metavar="NAME",
                    help="close every run's loop through the IMU model and this estimator (the "
                         "IMU parameters join the uncertainties); default the attitude-noise model")
    grp = sw.add_mutually_exclusive_group()
    grp.add_argument("--workers", type=int, default=2, metavar="W",
                     help="LocalCluster worker processes (default 2; 0 = in this process, no Dask)")
    grp.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler")
    sw.add_argument("--duration", type=_number(0.0, SIM_MAX_DURATION_S, lo_open=True), default=5.0,
                    metavar="S", help=f"simulated time per run, (0, {SIM_MAX_DURATION_S:g}] s, at least "
                    f"one control period, duration x rate <= {SIM_MAX_STEPS}")
    sw.add_argument("--chunk", type=int, default=None, metavar="RUNS", help="runs per Dask task")
    sw.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    sw.add_argument("--plot", metavar="FILE.png",
                    help="settle-time distribution and success rate against each parameter")
    sw.add_argument("--out", metavar="FILE", help="per-run results (.parquet or .csv)")
    _files(sw)
    sw.set_defaults(func=_cmd_sweep)

    st = _command(sub, "tune", "choose a law's gains for robustness: an optimiser over sweeps (Dask)",
                  "Search the law's gains (the registry's schema; --space narrows or fixes "
                  "entries) with Optuna's TPE, each candidate checked against the law's "
                  "constraints (ranges, bounded adaptation, discrete-time stability of the "
                  "linearised loop at the control rate) and then scored by a sweep of the "
                  "compiled firmware; validate the best on a held-out sweep and write a gains "
                  "file with its provenance (docs/guides/simulation.md 'Tuning').",
                  ["symquad tune --controller bs_quat --trials 24 --runs-per-trial 300 --out bs_quat.toml",
                   "symquad tune --controller afibs_euler --trials 16 --runs-per-trial 200 --space space.toml --json",
                   "symquad tune --controller bs_euler --trials 8 --runs-per-trial 100 --plot tune.png"])
    st.add_argument("--controller", required=True, choices=list(LAWS), help="the control law")
    st.add_argument("--estimator", default=None, metavar="NAME",
                    help="close every run's loop through the IMU model and this estimator")
    st.add_argument("--trials", type=int, required=True, metavar="N", help="candidates evaluated")
    st.add_argument("--runs-per-trial", type=int, required=True, metavar="M",
                    help="sweep runs per candidate (the same seed for every candidate)")
    st.add_argument("--objective", default="success", metavar="NAME",
                    help="success (default), settle_p95, settle_p50 or final_error_p95")
    st.add_argument("--space", metavar="FILE",
                    help="TOML: KEY = value (fixed) or KEY = {lo = .., hi = ..} (searched, log-uniform)")
    st.add_argument("--seed", type=_seed, default=0,
                    help="optimiser and tuning-sweep seed; the held-out sweep uses seed + 1000003")
    st.add_argument("--holdout-runs", type=int, default=10_000, metavar="N",
                    help="runs of the held-out sweep (>= 10,000)")
    st.add_argument("--uncertainty", action="append", metavar="NAME=SPEC",
                    help="as in sweep (default: the default uncertainties)")
    grp = st.add_mutually_exclusive_group()
    grp.add_argument("--workers", type=int, default=2, metavar="W",
                     help="LocalCluster worker processes (default 2; 0 = in this process)")
    grp.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler")
    st.add_argument("--out", metavar="FILE.toml", help="the tuned gains file (with provenance)")
    st.add_argument("--json", action="store_true", help="print the result as one JSON object")
    st.add_argument("--plot", metavar="FILE.png", help="optimisation history and objective vs each gain")
    _files(st)
    st.set_defaults(func=_cmd_tune, argv=None)

    sg = _command(sub, "generate", "regenerate the firmware (firmware_out/, an Arduino library)",
                  "Render the four laws, the allocation and the ESC/RC mappings as C into an "
                  "Arduino library (library.properties, src/, examples/APM26Attitude/) with the "
                  "bare-metal example (main_avr.c, Makefile: make, make hex, make flash) beside it. "
                  "Deterministic and atomic: a failure leaves the folder as it was.",
                  ["symquad generate", "symquad generate --check",
                   "symquad generate --target atmega328p --out fw-uno",
                   "symquad generate --gains tuned.toml --out /tmp/fw && make -C /tmp/fw hex"])
    _files(sg)
    sg.add_argument("--out", metavar="DIR", help="output folder (default: ./firmware_out); files in it "
                    "that symquad does not write (notes, make's build/) are kept")
    sg.add_argument("--target", default="atmega2560", metavar="TARGET",
                    help="MCU the build is for (codegen/targets/): " + ", ".join(_target_names())
                    + " (default atmega2560)")
    sg.add_argument("--check", action="store_true",
                    help="exit 1 when the folder differs from a fresh generation (stale)")
    _backend(sg)
    sg.set_defaults(func=_cmd_generate)

    sa = _command(sub, "arduino-build", "compile the example sketch with the Arduino AVR core",
                  "Build examples/APM26Attitude of a generated tree for the Arduino Mega 2560 with "
                  "Debian's Arduino AVR core (arduino-core-avr), with the core's own compiler "
                  "recipes at warning level 'all', and print flash/SRAM and the warnings.  Exit 1 "
                  "when symquad's files (src/, the sketch) give any warning.",
                  ["symquad arduino-build", "symquad arduino-build --json",
                   "symquad arduino-build --fw /tmp/fw --keep /tmp/fw-arduino"])
    sa.add_argument("--fw", metavar="DIR", help="the generated tree (default: ./firmware_out)")
    sa.add_argument("--keep", metavar="DIR",
                    help="build in DIR and keep the ELF and the HEX (default: a temporary folder)")
    sa.add_argument("--json", action="store_true", help="print the result as one JSON object")
    sa.set_defaults(func=_cmd_arduino_build)

    sb = _command(sub, "bench", "step timing and sizes: an AVR target (simavr) or the host",
                  "MCU (avr = atmega2560, atmega328p, ...): cycle-exact step timing, flash, SRAM and "
                  "stack per law in simavr against a naive CasADi-codegen baseline.  host: "
                  "closed-loop steps per second of the Python + CasADi, Python + compiled and C "
                  "batch loops, measured in one run.",
                  ["symquad bench --target avr", "symquad bench --target atmega328p --json",
                   "symquad bench --target avr --vectors 8 --json",
                   "symquad bench --target avr --backend fixed --search --law bs_quat",
                   "symquad bench --target host"])
    sb.add_argument("--target", required=True, metavar="TARGET",
                    help="host, or an MCU run in simavr: "
                    + ", ".join(n for n in _target_names() if n != "host"))
    sb.add_argument("--json", action="store_true", help="print the result as one JSON object")
    _files(sb)
    sb.add_argument("--vectors", type=_count(1, BENCH_MAX_VECTORS), default=40,
                    help="envelope + edge vectors per law (avr; plus the 60 hover vectors), "
                         f"1..{BENCH_MAX_VECTORS}")
    sb.add_argument("--search", action="store_true",
                    help="first re-run the seeded search for the slowest valid inputs (avr) and "
                         "write its winners, the bench's `searched` class, to the target folder")
    _backend(sb)
    sb.add_argument("--generations", type=_count(1, 200), default=None,
                    help="hill-climbing generations per law of --search, 1..200 (96 inputs each; "
                         "default 12 for float, 40 for fixed)")
    sb.add_argument("--law", action="append", choices=list(LAWS), default=None, metavar="LAW",
                    help="bench (and with --search, search) only this law; repeatable "
                         "(default: every law; " + ", ".join(LAWS) + ")")
    sb.add_argument("--measure-costs", action="store_true",
                    help="first re-measure the target's cost table of soft-float routines (avr; "
                         "the leaves of the static bound wcet_cycles) over their operand classes "
                         "and write it to the target folder (a few minutes)")
    sb.set_defaults(func=_cmd_bench)

    sv = _command(sub, "verify-firmware", "CasADi vs host C vs AVR (simavr), per output",
                  "Send seeded input vectors per law (envelope and edge cases) through the CasADi "
                  "step in double, the host build of the firmware C and the AVR build in simavr, "
                  "and report max_abs, max_rel and (AVR vs host) float32 ulps per output.",
                  ["symquad verify-firmware", "symquad verify-firmware -n 200 --no-avr",
                   "symquad verify-firmware --json > verify.json"])
    sv.add_argument("--json", action="store_true", help="print the result as one JSON object")
    _files(sv)
    sv.add_argument("-n", type=_count(1, VERIFY_MAX_N), default=1000,
                    help=f"input vectors per law, 1..{VERIFY_MAX_N}")
    sv.add_argument("--no-avr", action="store_true", help="skip the simavr runs")
    sv.set_defaults(func=_cmd_verify)

    from .fuzz import N_DEFAULT as FUZZ_N, N_MAX as FUZZ_N_MAX, SEED as FUZZ_SEED
    sz = _command(sub, "fuzz", "every step and I/O helper under ASan + UBSan on edge-class inputs",
                  "Build the generated steps and the ESC/RC/thrust helpers for the host with "
                  "AddressSanitizer and UndefinedBehaviorSanitizer and drive them with seeded "
                  "edge-class inputs (NaN, +-Inf, denormals, huge values, dt <= 0, non-unit "
                  "quaternions, exact gimbal lock, garbage state, long noisy runs); print per law "
                  "the accepted/rejected counts, non-finite and out-of-range outputs, state "
                  "changes on reject, sanitizer errors and the largest adaptive state.  Exit 1 "
                  "on any violation.",
                  ["symquad fuzz", "symquad fuzz --n 1000000 --json", "symquad fuzz --seed 7"])
    sz.add_argument("--n", type=_count(1, FUZZ_N_MAX), default=FUZZ_N,
                    help=f"cases per law, 1..{FUZZ_N_MAX}")
    sz.add_argument("--seed", type=_seed, default=FUZZ_SEED, help=f"seed of the case generator, {SEED_HELP}")
    sz.add_argument("--json", action="store_true", help="print the result as one JSON object")
    _files(sz)
    sz.set_defaults(func=_cmd_fuzz)

    sc = _command(sub, "check", "verify the thesis equation by equation",
                  "Run the derivation audit: every numbered equation of chapters 2-5 (and the prose "
                  "claims a derivation rests on) as transcribed in symquad/data/thesis_equations.toml, "
                  "compared with symquad's own models, laws and parameters and with the thesis' own "
                  "printed forms; one computed status each: holds / erratum / approximation / "
                  "definition / lost / fail.  Exit 1 when an equation is 'fail' (symquad's models "
                  "or laws disagree with each other).",
                  ["symquad check", "symquad check --only 3.14 --only 5.132 --json",
                   "symquad check --printed my_transcription.toml",
                   "symquad check --report docs/derivation_audit.md"])
    sc.add_argument("--json", action="store_true", help="print the results as one JSON object")
    sc.add_argument("--printed", metavar="FILE", help="transcription to audit (default: the thesis', "
                    "symquad/data/thesis_equations.toml)")
    sc.add_argument("--report", metavar="FILE.md", help="also write the Markdown report")
    sc.add_argument("--only", action="append", metavar="ID", help="audit only this equation, e.g. 3.14 "
                    "(repeatable)")
    sc.set_defaults(func=_cmd_check)


    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if argv is not None and hasattr(args, "argv"):
        args.argv = list(argv)      # the command recorded in a tuned gains file
    try:
        rc = args.func(args)
        sys.stdout.flush()
        return rc
    except BrokenPipeError:
        # the reader went away (`symquad ... | head`): end quietly, as a tool killed by SIGPIPE
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print("symquad: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"symquad: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except (params_mod.ParamError, ValueError, RuntimeError) as exc:
        print(f"symquad: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
