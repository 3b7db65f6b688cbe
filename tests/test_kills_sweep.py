"""The sweep's reductions and drawing on known arrays (issue 15: the mutants
symquad/sweep.py::metrics::arith5, _Progress.update::neg0, plot::arith5 and plot::arith7
survived the suite).  No simulation: hand-made sweep-loop outputs with hand-computed metrics."""
import math

import numpy as np
import pytest

from symquad import closedloop as cl
from symquad import compiled, sweep


def _cfg(T, n_steps):
    cfg = np.zeros((len(T), len(compiled.SWEEP_CONFIG)))
    col = {c: i for i, c in enumerate(compiled.SWEEP_CONFIG)}
    cfg[:, col["T"]] = T
    cfg[:, col["n_steps"]] = n_steps
    cfg[:, col["n_sub"]] = 1
    cfg[:, col["h"]] = T
    return cfg


def test_metrics_of_known_arrays():
    """Three runs, two control periods (0.01 s, 0.005 s), 4 steps each; errors per axis at
    t = k T chosen so that every figure is known by hand."""
    T = np.array([0.01, 0.01, 0.005])
    err = np.zeros((3, 3, 5))
    # every axis starts off its reference (a zero initial error gives a zero settle band)
    err[0, 0] = [0.2, 0.1, 0.002, 0.001, 0.0]       # roll: settles at t[2] (band 2 % = 0.004)
    err[0, 1] = [0.1, 0.0, 0.0, 0.0, 0.0]           # pitch: settles at t[1]
    err[0, 2] = [-0.05, -0.01, 0.0005, 0.0, 0.0]    # yaw: settles at t[2] (band 0.001)
    err[1, 0] = [0.2, 0.2, 0.2, 0.2, 0.2]           # never settles
    err[1, 1:] = [0.1, 0.0, 0.0, 0.0, 0.0]
    err[2, 0] = [0.3, 1.0, 2.0, 0.0, 0.0]           # past 90 degrees: lost; settles at t[3]
    err[2, 1:] = [0.1, 0.0, 0.0, 0.0, 0.0]
    out = {"err": err,
           "sat_steps": np.array([2, 0, 4], np.int32),
           "last_sat": np.array([3, -1, 2], np.int32),      # the last saturated step, -1: none
           "rej_steps": np.array([0, 1, 0], np.int32),
           "max_omega": np.array([900.0, 500.0, 929.9]),
           "x_final": np.zeros((3, 13))}
    out["x_final"][:, 6] = 1.0
    res = sweep.metrics(out, _cfg(T, [4, 4, 4]), "regulate")
    assert res["settle_s_roll"] == pytest.approx([0.02, math.inf, 0.015])
    assert res["settle_s_pitch"] == pytest.approx([0.01, 0.01, 0.005])
    assert res["settle_s_yaw"] == pytest.approx([0.02, 0.01, 0.005])
    assert res["settle_s"] == pytest.approx([0.02, math.inf, 0.015])
    assert res["max_error_rad"] == pytest.approx([0.2, 0.2, 2.0])
    assert res["saturated_fraction"] == pytest.approx([0.5, 0.0, 1.0])
    # the end of the last saturated step: (last + 1) T; 0 without saturation
    assert res["saturation_end_s"] == pytest.approx([0.04, 0.0, 0.015])
    assert res["max_omega"].tolist() == [900.0, 500.0, 929.9]
    assert res["rejected_steps"].tolist() == [0, 1, 0]
    # run 1: a rejected step; run 2: an error past 90 degrees
    assert res["diverged"].tolist() == [False, True, True]
    assert res["success"].tolist() == [True, False, False]
    out["x_final"][0, 3] = math.nan
    assert sweep.metrics(out, _cfg(T, [4, 4, 4]), "regulate")["diverged"].tolist() == [True, True, True]


def test_progress_bar_only_when_enabled(capsys):
    bar = sweep._Progress(10, enabled=True)
    bar.update(5)
    bar.close()
    err = capsys.readouterr().err
    assert err.startswith("\rsweep [" + "#" * 15 + " " * 15 + "] 5/10 runs, ")
    assert err.endswith(" runs/s\n")
    off = sweep._Progress(10, enabled=False)
    off.update(5)
    off.close()
    assert capsys.readouterr().err == ""


def test_plot_layout_and_settled_fraction(tmp_path, monkeypatch):
    """The settled-fraction curves rise by 1/n per run to 1; the panel of the j-th varying
    parameter sits in row 1 + j // 4, column j % 4 of the grid (row 0: the two summaries)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figs = []
    real_close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: (figs.append(fig), real_close(fig)))
    rng = np.random.default_rng(3)
    n = 20
    table = {p.name: rng.uniform(0.5, 1.5, n) for p in sweep.PARAMETERS}      # all vary
    for i, axis in enumerate(cl.AXES):
        s = rng.uniform(0.1, 2.5, n)
        s[i] = math.inf                                   # one run never settles on each axis
        table[f"settle_s_{axis}"] = s
    table["settle_s"] = np.max([table[f"settle_s_{a}"] for a in cl.AXES], axis=0)
    table["success"] = np.isfinite(table["settle_s"])
    summary = {"duration_s": 5.0, "controller": "bs_quat", "scenario": "regulate", "runs": n,
               "success_rate": float(np.mean(table["success"]))}
    path = tmp_path / "sweep.png"
    sweep.plot(table, summary, str(path))
    assert path.stat().st_size > 0
    (fig,) = figs
    axes = fig.axes
    varying = list(sweep.PARAMETERS)
    assert len(axes) == 2 + len(varying)
    steps = axes[1].lines[:3]
    for line in steps:
        assert np.allclose(line.get_ydata(), np.arange(1, n + 1) / n)
    nrows = 1 + math.ceil(len(varying) / 4)
    assert axes[0].get_subplotspec().get_geometry()[:2] == (nrows, 4)
    for j, (a, p) in enumerate(zip(axes[2:], varying)):
        spec = a.get_subplotspec()
        assert (spec.rowspan.start, spec.colspan.start) == (1 + j // 4, j % 4), p.name
        assert a.get_xlabel().startswith(p.name)
