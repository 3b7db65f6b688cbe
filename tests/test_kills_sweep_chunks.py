"""The sweep's chunking and its progress line, by behaviour: ``default_chunk`` gives eight chunks
per worker (a worker count of 0 — in-process — counts as one), never more than 500 runs per chunk
and never fewer than one; the progress bar is 30 characters wide, filled in proportion."""
import io
import math

import pytest

from symquad import sweep


@pytest.mark.parametrize("n, workers, expected", [
    (1000, 2, 63),        # ceil(1000 / 16)
    (64, 1, 8),           # eight chunks for one worker
    (40, 0, 5),           # in-process counts as one worker
    (10_000, 2, 500),     # 625 capped at 500 (memory)
    (8_000, 0, 500),      # 1000 capped
    (4_000, 1, 500),      # exactly the cap
    (3_992, 1, 499),      # just below it
    (1, 4, 1),            # at least one run per chunk
])
def test_default_chunk(n, workers, expected):
    assert sweep.default_chunk(n, workers) == expected
    # the documented rule, written independently
    assert expected == max(1, min(500, -(-n // (8 * max(workers, 1)))))


def test_progress_bar_fills_in_proportion(monkeypatch):
    buf = io.StringIO()
    monkeypatch.setattr(sweep.sys, "stderr", buf)
    p = sweep._Progress(10, enabled=True)
    p.update(5)
    line = buf.getvalue()
    assert line.startswith("\rsweep [" + "#" * 15 + " " * 15 + "] 5/10 runs, ")
    assert line.endswith(" runs/s")
    buf.truncate(0), buf.seek(0)
    p.update(10)
    assert buf.getvalue().startswith("\rsweep [" + "#" * 30 + "] 10/10 runs, ")
    buf.truncate(0), buf.seek(0)
    sweep._Progress(10, enabled=False).update(5)
    assert buf.getvalue() == ""
    assert math.isfinite(float(line.split("runs, ")[1].split(" ")[0].replace(",", "")))


def test_progress_survives_a_clock_that_has_not_moved(monkeypatch):
    """The rate divides by the elapsed time, kept above zero: a clock that has not advanced
    since the bar started (coarse timers) must not raise."""
    buf = io.StringIO()
    monkeypatch.setattr(sweep.sys, "stderr", buf)
    monkeypatch.setattr(sweep.time, "perf_counter", lambda: 100.0)
    p = sweep._Progress(4, enabled=True)
    p.update(2)
    assert "2/4 runs, " in buf.getvalue()
