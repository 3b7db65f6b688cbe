"""One compiled run and a small sweep, by what they return (issue 29, survivors of the recorded
mutation run in symquad/sweep.py: simulate_compiled, run_chunk, run):

- ``simulate_compiled``'s closedloop.Result (what ``symquad simulate --compiled --plot`` draws)
  is the run its report describes: its time axes are k T, one saturation flag per control
  step, and closedloop.Result.metrics() of it -- computed in Python from the trajectory --
  gives the report's figures (computed by the sweep loop in C);
- a sweep's worker CPU time is the CPU its chunks took: positive and no more than the
  process spent while the sweep ran;
- a sweep on a Dask client reports its progress in runs done, rising to n."""
from __future__ import annotations

import io
import re
import time

import numpy as np
import pytest

from symquad import closedloop as cl
from symquad import sweep

START = {"roll0": 0.4, "pitch0": -0.3, "yaw0": 0.2, "rate": 250.0}


@pytest.fixture(params=[("bs_quat", "regulate"), ("bs_euler", "sine")])
def one_run(request):
    """Run again for each test (not once per module): the mutation tool's coverage map gives a
    fixture's lines to the first test that ran it only."""
    law, scenario = request.param
    rep, res = sweep.simulate_compiled(law, START, 3, scenario, 2.5)
    return rep, res


def test_the_result_time_axes_are_the_control_instants(one_run):
    rep, res = one_run
    T = 1.0 / 250.0
    m = round(2.5 * 250)
    assert res.rate_hz == rep["rate_hz"] == 250.0
    assert res.t.shape == (m + 1,) and res.x.shape == (m + 1, 13)
    assert np.allclose(res.t, np.arange(m + 1) * T, rtol=0, atol=1e-12)
    assert res.t[-1] == pytest.approx(2.5)
    assert np.array_equal(res.t_ctrl, res.t[:-1])
    assert res.omega_cmd.shape == (m, 4) and res.n_sat.shape == (m,)
    # the start attitude given, at t = 0
    assert np.allclose(res.euler[0], [0.4, -0.3, 0.2], atol=1e-12)


def test_the_result_flags_the_saturated_steps(one_run):
    """n_sat is 1 exactly at the steps the law reported SATURATED: as many as the report's
    saturated fraction says, the last of them where its saturation end says (a run that
    saturates for a while and then not: the fraction is neither 0 nor 1)."""
    rep, res = one_run
    assert set(np.unique(res.n_sat)) == {0, 1}
    m = len(res.t_ctrl)
    assert 0 < rep["saturated_fraction"] < 1
    assert res.n_sat.sum() == round(rep["saturated_fraction"] * m)
    last = np.nonzero(res.n_sat)[0][-1]
    assert (last + 1) / 250.0 == pytest.approx(rep["saturation_end_s"])


def test_the_result_gives_the_reports_metrics(one_run):
    """closedloop.Result.metrics() of the returned trajectory (Python, from the quaternions and
    the reference) equals the report (the sweep loop's C figures): the Result is that run."""
    rep, res = one_run
    mine = res.metrics()
    assert mine["saturated_fraction"] == pytest.approx(rep["saturated_fraction"], abs=1e-12)
    assert mine["saturation_end_s"] == pytest.approx(rep["saturation_end_s"], abs=1e-12)
    assert mine["max_omega"] == pytest.approx(rep["max_omega"], rel=1e-6)
    settled = 0
    for a in cl.AXES:
        for k in ("settle_s", "overshoot_rad", "iae", "final_error_rad", "max_error_rad"):
            assert mine["axes"][a][k] == pytest.approx(rep["axes"][a][k], rel=1e-6, abs=1e-9), (a, k)
        settled += np.isfinite(rep["axes"][a]["settle_s"])
    assert settled >= 2          # settle times that are numbers, so the time axis is checked


def test_the_worker_cpu_is_the_cpu_the_sweep_took():
    c0 = time.process_time()
    table, summary = sweep.run("bs_quat", 6, workers=0, chunk=2, duration=0.5, seed=4)
    spent = time.process_time() - c0
    assert summary["chunks"] == 3
    assert 0 < summary["worker_cpu_s"] <= spent
    steps = sum(round(0.5 * r) for r in table["rate"])
    assert summary["steps_per_cpu_s"] == pytest.approx(steps / summary["worker_cpu_s"])


def test_progress_on_a_dask_client_counts_the_runs_done(monkeypatch):
    """Chunks of 2, 2, 2, 1 runs on a client: the bar shows 2, 4, 6, 7 of 7 in the order the
    chunks finish, whatever that order (each count the sum of the chunks done)."""
    distributed = pytest.importorskip("dask.distributed")
    buf = io.StringIO()
    monkeypatch.setattr(sweep.sys, "stderr", buf)
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2,
                            dashboard_address=None) as client:
        table, summary = sweep.run("bs_quat", 7, chunk=2, duration=0.2, seed=9, client=client,
                                   progress=True)
    done = [int(d) for d, n in re.findall(r"\] (-?\d+)/(\d+) runs", buf.getvalue())]
    assert sorted(done) == done and done[-1] == 7 and len(done) == summary["chunks"] == 4
    assert set(np.diff([0] + done)) <= {1, 2}
    assert len(table["settle_s"]) == 7
