"""The documentation: every runnable block of the README and the guides runs as written
(tests/docblocks.py: in a temporary folder, against the installed package; a non-zero exit or a
stated output that no longer matches fails), the README stays short, its first two commands are
the set-up commands, and each measured section sits in the page the report's table names."""
import re
from pathlib import Path

import pytest

import docblocks
from dev import report

ROOT = docblocks.ROOT
README_MAX_LINES = 250
PAGES = {p.relative_to(ROOT).as_posix(): docblocks.blocks(p) for p in docblocks.pages()}
FAST = [p for p, bs in PAGES.items() if any(not b.slow for b in bs)]
SLOW = [p for p, bs in PAGES.items() if any(b.slow for b in bs)]


@pytest.mark.parametrize("page", FAST)
def test_every_runnable_block_of_the_page_runs(page, tmp_path):
    for b in PAGES[page]:
        if not b.slow:
            docblocks.run(b, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("page", SLOW)
def test_every_runnable_block_of_the_page_runs_slow_ones_included(page, tmp_path):
    for b in PAGES[page]:
        docblocks.run(b, tmp_path)


def test_the_docs_have_runnable_blocks_in_the_readme_and_the_tutorial():
    assert sum(not b.slow for b in PAGES["README.md"]) >= 5
    assert sum(not b.slow for b in PAGES["docs/tutorial.md"]) >= 8
    assert any(b.slow for bs in PAGES.values() for b in bs)


def test_the_readme_is_short_and_starts_with_the_set_up_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= README_MAX_LINES
    commands = [l.split("#")[0].strip() for l in text.split("```sh\n", 1)[1].split("```")[0].splitlines()]
    assert commands[:2] == ["bash .ci/main-job", "bash .ci/test"]
    assert text.index("```sh\nbash .ci/main-job") < text.index("\n## ")   # before any other section


def test_the_readme_links_resolve():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)#\s]+)", text)
    assert links
    for link in links:
        assert (ROOT / link).exists(), link


def test_each_section_is_marked_once_in_the_page_it_names():
    marked = report.marked(ROOT)
    assert set(marked) == set(report.SECTIONS), "markers without a section, or sections without markers"
    for name, s in report.SECTIONS.items():
        assert s.page is not None, f"{name}: no page in report.SECTIONS"
        assert marked[name] == [s.page], f"{name}: marked in {marked[name]}, its page is {s.page}"


def test_a_section_naming_no_page_is_refused_with_where_its_markers_are(monkeypatch):
    monkeypatch.setitem(report.SECTIONS, "audit", report.Section("audit", "t", lambda: ""))
    with pytest.raises(report.ReportError, match=r"add page='docs/guides/audit.md' to its line"):
        report.check(ROOT, only=["audit"])


def test_the_markers_are_well_formed():
    bad = []
    for p in docblocks.pages():
        for m in re.finditer(r"<!-- (/?)runnable[^>]*-->", p.read_text(encoding="utf-8")):
            if not docblocks.MARKER.match(m.group(0)):
                bad.append(f"{p.name}: {m.group(0)}")
    assert not bad


def test_the_harness_fails_on_a_changed_output_and_on_an_exit(tmp_path):
    b = docblocks.Block("x.md", 1, "console", "$ echo 'roll 1.96'\nroll 1.97\n", False)
    with pytest.raises(AssertionError, match="no longer prints"):
        docblocks.run(b, tmp_path)
    docblocks.run(docblocks.Block("x.md", 1, "console", "$ echo 'a roll   1.96 b'\n...roll 1.96...\n", False),
                  tmp_path)
    with pytest.raises(AssertionError, match="exit 3"):
        docblocks.run(docblocks.Block("x.md", 1, "sh", "true\nexit 3\n", False), tmp_path)
    with pytest.raises(AssertionError, match="exit 1"):
        docblocks.run(docblocks.Block("x.md", 1, "python", ">>> 1 + 1\n3\n", False), tmp_path)
    docblocks.run(docblocks.Block("x.md", 1, "python", ">>> 1 + 1\n2\n", False), tmp_path)


def test_the_merge_aid_places_a_readme_hunk_in_the_one_guide_holding_its_text():
    import importlib.util
    spec = importlib.util.spec_from_file_location("readme_hunks", ROOT / "docs/tools/readme_hunks.py")
    rh = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rh)
    old = ["# symquad", "", "### Bad input", "", "Each step checks its inputs first.", "More.", "", "## Layout", "x"]
    pages = {Path("a.md"): ["# A", "", "## Bad input", "", "Each step checks its inputs first.", "More.", ""],
             Path("b.md"): ["# B", "", "## Layout", "x"]}
    assert rh.place(pages, old, 4, 5, ["Each step checks every input first."]) == (Path("a.md"), 4, 5)
    assert rh.place(pages, old, 8, 8, ["y"]) == (Path("b.md"), 3, 3)        # an insertion, by its context
    assert rh.place(pages, old, 0, 1, ["# symquad 2"]) is None              # the README's own head: not placed
