"""``python -m dev.report``: the measured figures of the README and the guides (docs/) are
regenerated from a run, each in the page report.SECTIONS names, and the committed ones equal a
fresh run for the cheap deterministic sections (the rest: ``python -m dev.report --check``)."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

from dev import report

ROOT = Path(__file__).resolve().parent.parent


def test_every_section_is_marked_once_in_its_page():
    for name, s in report.SECTIONS.items():
        text = (ROOT / s.page).read_text(encoding="utf-8")
        assert text.count(f"<!-- symquad-report:{name} -->") == 1, name
        assert text.count(f"<!-- /symquad-report:{name} -->") == 1, name
    everywhere = [n for p in report.pages(ROOT)
                  for n in re.findall(r"<!-- symquad-report:([a-z0-9_]+) -->", p.read_text(encoding="utf-8"))]
    assert sorted(everywhere) == sorted(report.SECTIONS)      # once in all the pages together
    assert {p.relative_to(ROOT).as_posix() for p in report.pages(ROOT)} >= {s.page for s in report.SECTIONS.values()}


@pytest.mark.parametrize("name", [n for n, s in report.SECTIONS.items() if s.cheap and s.deterministic])
def test_committed_figures_equal_a_fresh_run(name):
    s = report.SECTIONS[name]
    committed = report.read_sections((ROOT / s.page).read_text(encoding="utf-8"))[name]
    assert committed == s.render().rstrip("\n"), \
        f"{s.page} section {name!r} is stale: run `python -m dev.report --only {name}`"


def _pages(tmp_path, **texts):
    for rel, text in texts.items():
        f = tmp_path / rel.replace("__", "/")
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text, encoding="utf-8")


def test_update_rewrites_only_the_sections_each_in_its_page(tmp_path, monkeypatch):
    _pages(tmp_path, **{"README.md": "# t\n\nprose 1\n\n<!-- symquad-report:sine -->\nstale 9.99\n"
                                     "<!-- /symquad-report:sine -->\n\nprose 2\n",
                        "docs__guides__g.md": "# g\n<!-- symquad-report:audit -->\n<!-- /symquad-report:audit -->\n"})
    f, g = tmp_path / "README.md", tmp_path / "docs/guides/g.md"
    calls = []
    monkeypatch.setitem(report.SECTIONS, "sine", report.Section("sine", "t", lambda: calls.append(1) or "fresh A",
                                                                page="README.md"))
    monkeypatch.setitem(report.SECTIONS, "audit", report.Section("audit", "t", lambda: "fresh B\nline 2\n",
                                                                 page="docs/guides/g.md"))
    assert report.check(tmp_path, only=["sine", "audit"]) == {"sine": ("stale 9.99", "fresh A"),
                                                              "audit": ("", "fresh B\nline 2")}
    assert report.update(tmp_path, only=["sine", "audit"]) == ["sine", "audit"]
    assert f.read_text(encoding="utf-8") == (
        "# t\n\nprose 1\n\n<!-- symquad-report:sine -->\nfresh A\n<!-- /symquad-report:sine -->\n\nprose 2\n")
    assert g.read_text(encoding="utf-8") == "# g\n<!-- symquad-report:audit -->\nfresh B\nline 2\n<!-- /symquad-report:audit -->\n"
    assert report.check(tmp_path, only=["sine", "audit"]) == {}
    assert report.marked(tmp_path) == {"sine": ["README.md"], "audit": ["docs/guides/g.md"]}
    # a page without a section's markers is an error before anything is measured
    monkeypatch.setitem(report.SECTIONS, "settle", report.Section("settle", "t", lambda: "x", page="docs/guides/g.md"))
    n = len(calls)
    with pytest.raises(report.ReportError, match="g.md: no <!-- symquad-report:settle"):
        report.update(tmp_path, only=["sine", "settle"])
    assert len(calls) == n
    with pytest.raises(report.ReportError, match="unknown section"):
        report.check(tmp_path, only=["nonsense"])
    # a section naming no page: refused, with where its markers are
    monkeypatch.setitem(report.SECTIONS, "audit", report.Section("audit", "t", lambda: "x"))
    with pytest.raises(report.ReportError, match="add page='docs/guides/g.md' to its line"):
        report.update(tmp_path, only=["audit"])


def test_machine_dependent_sections_are_not_compared(tmp_path, monkeypatch):
    f = tmp_path / "README.md"
    f.write_text("<!-- symquad-report:host_bench -->\nold ratio\n<!-- /symquad-report:host_bench -->\n")
    monkeypatch.setitem(report.SECTIONS, "host_bench",
                        report.Section("host_bench", "t", lambda: "new ratio", cheap=False, deterministic=False,
                                       page="README.md"))
    assert report.check(tmp_path, only=["host_bench"]) == {}
    report.update(tmp_path, only=["host_bench"])
    assert "new ratio" in f.read_text()


def test_cli_report_check_exit_codes(tmp_path):
    """`python -m dev.report` (the repository's tool, run from its root): exit 1 on a stale
    section, 0 once rewritten, 2 with one line on bad input."""
    page = tmp_path / report.SECTIONS["sine"].page
    page.parent.mkdir(parents=True)
    page.write_text("<!-- symquad-report:sine -->\nstale\n<!-- /symquad-report:sine -->\n")
    run = lambda *a: subprocess.run([sys.executable, "-m", "dev.report", "--root", str(tmp_path), *a],
                                    capture_output=True, text=True, cwd=ROOT)
    r = run("--check", "--only", "sine")
    assert r.returncode == 1 and "simulation.md section 'sine' differs" in r.stderr and "stale" in r.stderr
    r = run("--only", "sine")
    assert r.returncode == 0 and "docs/guides/simulation.md: regenerated sine" in r.stdout
    assert run("--check", "--only", "sine").returncode == 0
    r = run("--check", "--only", "settle")       # same page, no markers
    assert r.returncode == 2 and "no <!-- symquad-report:settle -->" in r.stderr and "Traceback" not in r.stderr
    r = run("--check", "--only", "audit")        # its page absent
    assert r.returncode == 2 and "audit.md: no such page" in r.stderr and r.stderr.count("\n") == 1
    r = run("--list")
    assert r.returncode == 0 and re.search(r"^law_table\s+docs/guides/models.md", r.stdout, re.M)
