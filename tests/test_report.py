"""``symquad report``: the README's measured figures are regenerated from a run, and the
committed ones equal a fresh run for the cheap deterministic sections (the rest:
``symquad report --check``)."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

from symquad import report

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"


def test_every_section_is_marked_once_in_the_readme():
    text = README.read_text(encoding="utf-8")
    for name in report.SECTIONS:
        assert text.count(f"<!-- symquad-report:{name} -->") == 1, name
        assert text.count(f"<!-- /symquad-report:{name} -->") == 1, name
    assert set(report.read_sections(text)) == set(report.SECTIONS)
    assert set(re.findall(r"<!-- symquad-report:([a-z0-9_]+) -->", text)) == set(report.SECTIONS)


@pytest.mark.parametrize("name", [n for n, s in report.SECTIONS.items() if s.cheap and s.deterministic])
def test_committed_figures_equal_a_fresh_run(name):
    committed = report.read_sections(README.read_text(encoding="utf-8"))[name]
    assert committed == report.SECTIONS[name].render().rstrip("\n"), \
        f"README section {name!r} is stale: run `symquad report --only {name}`"


def test_update_rewrites_only_the_sections(tmp_path, monkeypatch):
    f = tmp_path / "README.md"
    f.write_text("# t\n\nprose 1\n\n<!-- symquad-report:sine -->\nstale 9.99\n<!-- /symquad-report:sine -->\n\n"
                 "prose 2\n<!-- symquad-report:audit -->\n<!-- /symquad-report:audit -->\n", encoding="utf-8")
    calls = []
    monkeypatch.setitem(report.SECTIONS, "sine", report.Section("sine", "t", lambda: calls.append(1) or "fresh A"))
    monkeypatch.setitem(report.SECTIONS, "audit", report.Section("audit", "t", lambda: "fresh B\nline 2\n"))
    assert report.check(f, only=["sine", "audit"]) == {"sine": ("stale 9.99", "fresh A"),
                                                       "audit": ("", "fresh B\nline 2")}
    assert report.update(f, only=["sine", "audit"]) == ["sine", "audit"]
    assert f.read_text(encoding="utf-8") == (
        "# t\n\nprose 1\n\n<!-- symquad-report:sine -->\nfresh A\n<!-- /symquad-report:sine -->\n\n"
        "prose 2\n<!-- symquad-report:audit -->\nfresh B\nline 2\n<!-- /symquad-report:audit -->\n")
    assert report.check(f, only=["sine", "audit"]) == {}
    # a README without a section's markers is an error before anything is measured
    n = len(calls)
    with pytest.raises(report.ReportError, match="settle"):
        report.update(f, only=["sine", "settle"])
    assert len(calls) == n
    with pytest.raises(report.ReportError, match="unknown section"):
        report.check(f, only=["nonsense"])


def test_machine_dependent_sections_are_not_compared(tmp_path, monkeypatch):
    f = tmp_path / "README.md"
    f.write_text("<!-- symquad-report:host_bench -->\nold ratio\n<!-- /symquad-report:host_bench -->\n")
    monkeypatch.setitem(report.SECTIONS, "host_bench",
                        report.Section("host_bench", "t", lambda: "new ratio", cheap=False, deterministic=False))
    assert report.check(f, only=["host_bench"]) == {}
    report.update(f, only=["host_bench"])
    assert "new ratio" in f.read_text()


def test_cli_report_check_exit_codes(tmp_path):
    f = tmp_path / "README.md"
    f.write_text("<!-- symquad-report:sine -->\nstale\n<!-- /symquad-report:sine -->\n")
    run = lambda *a: subprocess.run([sys.executable, "-m", "symquad.cli", "report", "--readme", str(f), *a],
                                    capture_output=True, text=True)
    r = run("--check", "--only", "sine")
    assert r.returncode == 1 and "'sine' differs" in r.stderr and "stale" in r.stderr
    r = run("--only", "sine")
    assert r.returncode == 0 and "regenerated sine" in r.stdout
    assert run("--check", "--only", "sine").returncode == 0
    r = run("--check", "--only", "settle")
    assert r.returncode == 2 and "no section 'settle'" in r.stderr and "Traceback" not in r.stderr
