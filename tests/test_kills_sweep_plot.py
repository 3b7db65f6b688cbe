"""The sweep's figure (``symquad sweep --plot``) on a known table, read back from the figure
itself (issue 29, survivors of the recorded mutation run in symquad/sweep.py::plot): which
parameters get a panel, the grid and the size of the page, the settle-time histogram and its
limit line, and each panel's success rate per decile of its parameter -- the decile edges,
the bin centres and the rates computed here independently with numpy on the same arrays."""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from symquad import closedloop as cl
from symquad import sweep

N = 40
VARY = ("mass", "roll0", "rate")      # continuous, continuous, two-valued (one run at 500 Hz)


def _table():
    rng = np.random.default_rng(29)
    table = {p.name: np.full(N, 1.0) for p in sweep.PARAMETERS}       # the rest constant
    table["mass"] = rng.uniform(0.9, 1.1, N)
    table["roll0"] = rng.uniform(-0.3, 0.3, N)
    table["rate"] = np.where(np.arange(N) == 7, 500.0, 400.0)
    for i, axis in enumerate(cl.AXES):
        s = rng.uniform(0.2, 4.0, N)
        s[3 * i: 3 * i + 2] = math.inf                               # never settled on this axis
        table[f"settle_s_{axis}"] = s
    table["settle_s"] = np.max([table[f"settle_s_{a}"] for a in cl.AXES], axis=0)
    # success: settled within the limit -- and a few runs failed for other reasons (diverged)
    table["success"] = (table["settle_s"] <= sweep.SETTLE_LIMIT_S) & (np.arange(N) % 11 != 5)
    summary = {"duration_s": 5.0, "controller": "bs_euler", "scenario": "sine", "runs": N,
               "success_rate": float(np.mean(table["success"]))}
    return table, summary


@pytest.fixture
def drawn(tmp_path, monkeypatch):
    """Drawn again for each test (not once per module): the mutation tool's coverage map gives
    a fixture's lines to the first test that ran it only."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figs = []
    real_close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: (figs.append(fig), real_close(fig)))
    table, summary = _table()
    path = tmp_path / "sweep.png"
    sweep.plot(table, summary, str(path))
    (fig,) = figs
    return fig, table, summary, path


def test_only_the_parameters_that_vary_get_a_panel(drawn):
    fig, *_ = drawn
    panels = fig.axes[2:]
    # in PARAMETERS order: a constant parameter (range 0) has no panel
    order = [p.name for p in sweep.PARAMETERS if p.name in VARY]
    assert [a.get_xlabel().split(" (")[0] for a in panels] == order
    units = {p.name: p.unit for p in sweep.PARAMETERS}
    assert [a.get_xlabel() for a in panels] == [f"{n} ({units[n]})" for n in order]


def test_page_grid_and_size(drawn):
    """One row of summaries (histogram in columns 0-1, settled fraction in 2-3), then four
    parameter panels per row; each grid cell 3.6 x 2.6 inches plus 0.6 in for the title, at
    80 dpi in the PNG."""
    fig, _, _, path = drawn
    hist, cdf = fig.axes[:2]
    nrows = 1 + math.ceil(len(VARY) / 4)
    assert hist.get_subplotspec().get_geometry()[:2] == (nrows, 4)
    for a, cols in ((hist, range(0, 2)), (cdf, range(2, 4))):
        spec = a.get_subplotspec()
        assert (spec.rowspan, spec.colspan) == (range(0, 1), cols)
    assert tuple(fig.get_size_inches()) == pytest.approx((3.6 * 4, 2.6 * nrows + 0.6))
    with open(path, "rb") as f:       # PNG IHDR: width, height
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", head[16:24])
    assert (w, h) == (round(3.6 * 4 * 80), round((2.6 * nrows + 0.6) * 80))


def test_histogram_counts_the_settled_runs_and_titles_the_others(drawn):
    fig, table, _, _ = drawn
    hist = fig.axes[0]
    settle = table["settle_s"]
    fin = settle[np.isfinite(settle)]
    heights = np.array([b.get_height() for b in hist.patches])
    assert len(heights) == 60 and heights.sum() == fin.size
    counts, edges = np.histogram(fin, bins=60)
    assert heights.tolist() == counts.tolist()
    assert [b.get_x() for b in hist.patches] == pytest.approx(edges[:-1])
    assert f"({N - fin.size} runs never settled)" in hist.get_title()
    assert hist.get_xlabel() == "settle time, slowest axis (s)" and hist.get_ylabel() == "runs"


def test_the_limit_line_is_the_same_in_both_summaries(drawn):
    """The 3 s success limit: the same dashed red line of width 1 at x = SETTLE_LIMIT_S on
    the histogram and on the settled-fraction curves, named in the histogram's legend."""
    fig, *_ = drawn
    hist, cdf = fig.axes[:2]
    (h_line,) = [ln for ln in hist.lines if ln.get_linestyle() == "--"]
    (c_line,) = [ln for ln in cdf.lines if ln.get_linestyle() == "--"]
    for ln in (h_line, c_line):
        assert list(ln.get_xdata()) == [sweep.SETTLE_LIMIT_S] * 2
        assert ln.get_color() == "C3" and ln.get_linewidth() == 1
    assert [t.get_text() for t in hist.get_legend().get_texts()] == ["3 s limit"]
    # both legends in the same (small) type: 8 pt
    sizes = {t.get_fontsize() for a in (hist, cdf) for t in a.get_legend().get_texts()}
    assert sizes == {8.0}
    assert [t.get_text() for t in cdf.get_legend().get_texts()] == list(cl.AXES)


def test_settled_fraction_curves(drawn):
    fig, table, summary, _ = drawn
    cdf = fig.axes[1]
    curves = [ln for ln in cdf.lines if ln.get_linestyle() != "--"]
    assert len(curves) == 3
    for line, axis in zip(curves, cl.AXES):
        s = np.sort(table[f"settle_s_{axis}"])
        assert np.array_equal(line.get_xdata(), s)
        assert np.allclose(line.get_ydata(), np.arange(1, N + 1) / N)
    assert cdf.get_xlim() == (0, summary["duration_s"])


def _rates_by_decile(x, success):
    """Independent of sweep.plot: the deciles by np.percentile, each run in the bin
    [e_i, e_i+1) (the last bin closed), the bin's success rate."""
    e = np.unique(np.percentile(x, np.arange(0, 101, 10)))
    centres, rates = [], []
    for i in range(len(e) - 1):
        last = i == len(e) - 2
        inside = (x >= e[i]) & ((x <= e[i + 1]) if last else (x < e[i + 1]))
        centres.append((e[i] + e[i + 1]) / 2)
        rates.append(success[inside].mean() if inside.any() else np.nan)
    return e, np.array(centres), np.array(rates)


@pytest.mark.parametrize("name", ["mass", "roll0"])
def test_success_rate_by_decile(drawn, name):
    fig, table, _, _ = drawn
    (panel,) = [a for a in fig.axes[2:] if a.get_xlabel().startswith(name + " ")]
    x = table[name]
    e, centres, rates = _rates_by_decile(x, table["success"].astype(float))
    assert len(e) == 11                           # 40 distinct values: ten bins
    # every run counted in exactly one bin: the bins' sizes are 4 each (40 runs, deciles)
    (line,) = panel.lines
    assert np.allclose(line.get_xdata(), centres, rtol=0, atol=1e-12)
    assert np.allclose(line.get_ydata(), rates, rtol=0, atol=1e-12)
    assert not np.allclose(rates, rates[0])       # a table where the bins differ
    assert panel.get_ylim() == pytest.approx((-0.02, 1.02))
    assert panel.get_ylabel() == "success rate"


def test_two_valued_parameter_plots_each_value(drawn):
    """A parameter with fewer than three distinct deciles (here 39 runs at 400 Hz, one at
    500 Hz): its success rate at each value."""
    fig, table, _, _ = drawn
    (panel,) = [a for a in fig.axes[2:] if a.get_xlabel().startswith("rate ")]
    (line,) = panel.lines
    ok = table["success"].astype(float)
    assert line.get_xdata().tolist() == [400.0, 500.0]
    assert line.get_ydata().tolist() == [ok[table["rate"] == 400.0].mean(), ok[7]]


def test_title_gives_the_success_percentage(drawn):
    fig, _, summary, _ = drawn
    pct = 100 * summary["success_rate"]
    assert 0 < pct < 100
    assert fig._suptitle.get_text() == (f"bs_euler, sine: {N} runs, success {pct:.1f} % "
                                        "(settled ≤ 3 s, not diverged)")
