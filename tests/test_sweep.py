"""Monte Carlo sweeps (issue 13): the C sweep loop, determinism, Dask, reproduction of runs."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from symquad import cli, closedloop as cl, compiled, laws, sim, sweep

WIDE = ("motor_tau=uniform:0.02,0.12", "rate=choice:200,250,400")   # some runs fail


def _nominal_values(n, **overrides):
    vals = {p.name: np.full(n, sweep.nominal(p.name, 400.0)) for p in sweep.PARAMETERS}
    vals.update({k: np.full(n, v, float) for k, v in overrides.items()})
    return vals


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        assert x.dtype == y.dtype and x.shape == y.shape, k
        same = np.array_equal(x, y, equal_nan=x.dtype.kind == "f")
        assert same, k


def test_nominal_sweep_loop_is_the_batch_loop_bit_for_bit(P):
    """No uncertainty: the sweep loop's plant, measurement and reference reduce to those of
    compiled.batch exactly."""
    ctl = compiled.load("bs_quat")
    vals = _nominal_values(2, roll0=[0.2, -0.1], pitch0=[0.1, 0.2], yaw0=[0.3, -0.3])
    res, out, _ = sweep.run_vehicles(ctl, P, vals, [1, 2], "regulate", 1.0)
    x0 = np.array([sim.initial_state((0.2, 0.1, 0.3)), sim.initial_state((-0.1, 0.2, -0.3))])
    b = ctl.batch(x0, laws.reference("bs_quat", (0, 0, 0)), 400)
    assert np.array_equal(out["x_final"], b["x_final"])
    assert out["sat_steps"].tolist() == b["sat_steps"].tolist()
    assert res["rejected_steps"].tolist() == b["err_steps"].tolist() == [0, 0]


@pytest.mark.parametrize("law,scenario", [("bs_quat", "regulate"), ("bs_euler", "sine")])
def test_sweep_loop_follows_the_python_closed_loop(law, scenario, P):
    """Motor lag, gyro bias, a 250 Hz loop and the sine reference as closedloop.run has them:
    the same trajectory up to the float32 thrust rounding (as compiled.batch, ~1e-6).  (The
    adaptive laws with the thesis' λ chatter on the rotor limits, and there that rounding
    grows to 1e-2: not a test of the loop.)"""
    ctl = compiled.load(law)
    values = {"motor_tau": 0.03, "rate": 250.0, "gyro_bias_x": 0.01, "gyro_bias_y": -0.02,
              "gyro_bias_z": 0.005, "inertia_x": 1.2, "thrust_coef": 0.9}
    rep, res = sweep.simulate_compiled(law, values, 7, scenario, 2.0, params=P, controller=ctl)
    plant = sweep.scaled_params(P, values)
    r = cl.run(law, scenario, 2.0, rate_hz=250.0, params=P, plant_params=plant, controller=ctl,
               motor_tau=0.03, gyro_bias=(0.01, -0.02, 0.005))
    assert res.x.shape == (501, 13)
    xs = r.x[::cl.plant_substeps(250.0)]
    assert np.max(np.abs(xs - res.x)) < 1e-4
    assert np.max(np.abs(r.euler[::4] - res.euler)) < 1e-5
    # a plant 20 % heavier in roll and 10 % weaker in thrust is not the nominal one
    nom, _ = sweep.simulate_compiled(law, {"motor_tau": 0.03, "rate": 250.0}, 7, scenario, 2.0,
                                     params=P, controller=ctl)
    assert nom["axes"]["roll"]["iae"] != rep["axes"]["roll"]["iae"]


def test_noise_generator():
    z = compiled.sweep_normals(12345, 0, 40000)
    assert abs(z.mean()) < 4 / math.sqrt(len(z))
    assert abs(z.std() - 1) < 0.02
    assert np.array_equal(z[:10], compiled.sweep_normals(12345, 0, 10))
    assert not np.array_equal(z[:10], compiled.sweep_normals(12345, 1, 10))   # streams
    assert not np.array_equal(z[:10], compiled.sweep_normals(12346, 0, 10))   # seeds
    with pytest.raises(ValueError, match="stream"):
        compiled.sweep_normals(1, 2, 3)


def test_noise_depends_on_the_seed_only(P):
    ctl = compiled.load("bs_quat")
    vals = _nominal_values(3, gyro_noise=0.01, attitude_noise=0.003)
    res, out, _ = sweep.run_vehicles(ctl, P, vals, [5, 5, 6], "regulate", 1.0)
    assert np.array_equal(out["err"][0], out["err"][1])
    assert not np.array_equal(out["err"][0], out["err"][2])
    clean, _, _ = sweep.run_vehicles(ctl, P, _nominal_values(1), [5], "regulate", 1.0)
    assert clean["final_error_rad_roll"][0] != res["final_error_rad_roll"][0]


def test_settle_times_vectorised_and_nan():
    t = np.arange(6) * 0.5
    e = np.array([[1.0, 0.5, 0.01, 0.0, 0.0, 0.0], [1.0, 0.5, 0.01, np.nan, 0.0, 0.0],
                  [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]])
    s = cl.settle_times(t, e, np.full(3, 0.02))
    assert s.tolist() == [1.0, 2.0, math.inf]
    assert [cl.settle_time(t, row, 0.02) for row in e] == s.tolist()


def test_a_lost_vehicle_is_diverged(P):
    """A 10 Hz loop on a vehicle with a fifth of the modelled roll inertia tumbles: the gyro
    leaves its range and the firmware rejects the measurement.  At 10 Hz with the modelled
    inertia the vehicle swings (never settles) but is not lost; a 2 % roll inertia at 400 Hz
    flips it (error past 90 degrees)."""
    ctl = compiled.load("bs_quat")
    vals = _nominal_values(4, rate=[400.0, 10.0, 10.0, 400.0], inertia_x=[1.0, 1.0, 0.2, 0.02])
    res, out, _ = sweep.run_vehicles(ctl, P, vals, [1] * 4, "regulate", 3.0)
    assert res["diverged"].tolist() == [False, False, True, True]
    assert res["success"].tolist() == [True, False, False, False]
    assert res["settle_s"][1] == math.inf and res["max_error_rad"][1] < math.pi / 2
    assert res["rejected_steps"][2] > 0 and res["rejected_steps"][3] == 0
    assert res["max_error_rad"][3] > math.pi / 2


def test_determinism_across_chunks_workers_schedulers_and_a_local_cluster():
    kw = dict(uncertainty=WIDE, seed=3, duration=3.5)
    ref, s0 = sweep.run("bs_quat", 24, workers=0, chunk=24, **kw)
    one, _ = sweep.run("bs_quat", 24, workers=0, chunk=1, **kw)
    _same(ref, one)
    # an existing cluster by its address (--scheduler), one worker
    from dask.distributed import LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        single, s1 = sweep.run("bs_quat", 24, scheduler=cluster.scheduler_address, chunk=7, **kw)
    _same(ref, single)
    two, s2 = sweep.run("bs_quat", 24, workers=2, chunk=5, **kw)
    _same(ref, two)
    assert s1["workers"] == 1
    assert s2["workers"] == 2 and s2["chunks"] == 5 and s0["workers"] == 0
    assert s2["success_rate"] == s0["success_rate"]
    assert 0 < s0["success_rate"] < 1     # the wide spread fails some runs, not all
    assert len(set(ref["seed"].tolist())) == 24
    # a prefix of a sweep is the smaller sweep (parameters drawn per parameter, in order)
    part, _ = sweep.run("bs_quat", 10, workers=0, **kw)
    _same({k: v[:10] for k, v in ref.items()}, part)


def run_main(capsys, *argv):
    rc = cli.main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize("argv,needle", [
    (["--uncertainty", "masss=uniform:0.9,1.1"], "unknown parameter 'masss'"),
    (["--uncertainty", "mass=gauss:1,0.1"], "unknown distribution 'gauss'"),
    (["--uncertainty", "mass=uniform:1.1,0.9"], "LO < HI"),
    (["--uncertainty", "mass=uniform:0.9"], "uniform takes 2 value(s), got 1"),
    (["--uncertainty", "mass=uniform:a,b"], "'a,b' is not a list of numbers"),
    (["--uncertainty", "mass=uniform:-0.5,1.5"], "leave the domain (0, 10] scale"),
    (["--uncertainty", "gyro_noise=normal:0.001,0.001"], "leave the domain [0, 1] rad/s"),
    (["--uncertainty", "rate=5"], "rate=5: values from 5 to 5 leave the domain [10, 10000] Hz"),
    (["--uncertainty", "mass"], "expects NAME=SPEC"),
    (["--n", "0"], "--n must be at least 1"),
    (["--workers", "-1"], "--workers must be >= 0"),
    (["--out", "results.xlsx"], "expected a .parquet or .csv"),
    (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler tcp://127.0.0.1:1: cannot connect"),
])
def test_bad_specs_are_one_line_errors(capsys, monkeypatch, argv, needle):
    monkeypatch.setattr(sweep, "CONNECT_TIMEOUT", "1s")
    args = ["sweep", "--controller", "bs_quat", "--n", "2", "--duration", "0.5"]
    if "--scheduler" not in argv:
        args += ["--workers", "0"]
    rc, out, err = run_main(capsys, *args, *argv)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("symquad: error: ") and needle in err, err


@pytest.mark.parametrize("argv,needle", [
    (["--plant-mass-scale=-1"], "--plant-mass-scale: mass = -1.0 is outside (0, 10] scale"),
    (["--gyro-bias=0,2,0"], "--gyro-bias: gyro_bias_y = 2.0 is outside [-1, 1] rad/s"),
])
@pytest.mark.parametrize("compiled_", [["--compiled"], []])
def test_bad_simulate_options_are_one_line_errors(capsys, argv, needle, compiled_):
    rc, out, err = run_main(capsys, "simulate", *compiled_, "--controller", "bs_quat",
                            "--duration", "0.5", *argv)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and needle in err, err


def test_three_axis_options_take_one_or_three_values(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["simulate", "--controller", "bs_quat", "--eta0=0.1,0.2"])
    assert exc.value.code == 2 and "expected V or X,Y,Z" in capsys.readouterr().err
    args = cli.build_parser().parse_args(["simulate", "--controller", "bs_quat",
                                          "--plant-inertia-scale", "1.3", "--eta0=0.1,-0.2,0.3"])
    v = cli._run_values(args)
    assert [v[f"inertia_{a}"] for a in "xyz"] == [1.3, 1.3, 1.3]
    assert (v["roll0"], v["pitch0"], v["yaw0"]) == (0.1, -0.2, 0.3)


def test_worst_run_reproduced_by_simulate_compiled(capsys, tmp_path):
    """The command printed for the worst run, run as it is, gives that run's metrics exactly;
    the per-run table is a Parquet file."""
    out_file = tmp_path / "runs.parquet"
    rc, out, _ = run_main(capsys, "sweep", "--controller", "afbs_quat", "--n", "16", "--workers", "0",
                          "--duration", "2.0", "--seed", "11", "--json", "--out", str(out_file),
                          *sum((["--uncertainty", u] for u in WIDE), []))
    assert rc == 0
    summary = json.loads(out)
    assert summary["runs"] == 16 and len(summary["worst"]) == 5
    assert set(summary) >= {"controller", "n", "runs", "success_rate", "settle_s", "runs_per_s",
                            "workers", "worst"}
    import pyarrow.parquet as pq
    table = pq.read_table(out_file).to_pydict()
    worst = summary["worst"][0]
    if any(table["diverged"]):
        assert worst["diverged"]
    else:
        assert (math.inf if worst["settle_s"] is None else worst["settle_s"]) == max(table["settle_s"])
    cmd = worst["command"].split()
    assert cmd[:3] == ["symquad", "simulate", "--compiled"]
    rc, out, _ = run_main(capsys, *cmd[1:], "--json")
    assert rc == 0
    m = json.loads(out)
    i = worst["run"]
    assert m["seed"] == table["seed"][i] == worst["seed"]
    for axis in cl.AXES:
        got = m["axes"][axis]["settle_s"]
        assert (math.inf if got is None else got) == table[f"settle_s_{axis}"][i]
        assert m["axes"][axis]["overshoot_rad"] == table[f"overshoot_rad_{axis}"][i]
        assert m["axes"][axis]["final_error_rad"] == table[f"final_error_rad_{axis}"][i]
    assert m["run"]["diverged"] == table["diverged"][i] == worst["diverged"]
    assert m["saturated_fraction"] == table["saturated_fraction"][i]
    assert m["params"] == worst["params"]


def test_one_run_sweep_equals_simulate_compiled(tmp_path):
    """`symquad sweep --n 1` (default uncertainties, so noise, bias, lag all on) and
    `symquad simulate --compiled` with the run's parameters, as separate processes."""
    def run(*args):
        r = subprocess.run([sys.executable, "-m", "symquad.cli", *args], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        return r.stdout
    out_file = tmp_path / "one.csv"
    png = tmp_path / "one.png"
    s = json.loads(run("sweep", "--controller", "bs_euler", "--n", "1", "--workers", "0", "--seed", "5",
                       "--json", "--out", str(out_file), "--plot", str(png)))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import pyarrow.csv as pcsv
    row = {k: v[0] for k, v in pcsv.read_csv(out_file).to_pydict().items()}
    p = s["worst"][0]["params"]
    assert p["gyro_noise"] > 0 and p["motor_tau"] > 0 and p["attitude_noise"] > 0
    opts = []
    for opt, names in sweep.SIMULATE_OPTIONS:
        opts.append(f"{opt}=" + ",".join(repr(p[n]) for n in names))
    m = json.loads(run("simulate", "--compiled", "--controller", "bs_euler", "--seed", str(row["seed"]),
                       "--json", *opts))
    assert m["run"]["settle_s"] == (None if math.isinf(row["settle_s"]) else row["settle_s"])
    for axis in cl.AXES:
        assert m["run"][f"max_error_rad_{axis}"] == row[f"max_error_rad_{axis}"]
        assert m["run"][f"overshoot_rad_{axis}"] == row[f"overshoot_rad_{axis}"]
    assert m["run"]["success"] == row["success"]
    assert m["max_omega"] == row["max_omega"]


def test_readme_lists_the_parameters_as_the_code_has_them():
    from pathlib import Path
    guide = (Path(__file__).resolve().parents[1] / "docs/guides/simulation.md").read_text(encoding="utf-8")
    assert sweep.parameters_markdown() in guide
    specs = sweep.specifications((), 400.0)
    assert specs["rate"].text() == "fixed:400.0" and not specs["rate"].varies()
    assert all(specs[p.name].varies() for p in sweep.PARAMETERS if p.name != "rate")
