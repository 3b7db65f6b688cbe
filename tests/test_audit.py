"""The per-equation audit (issue 12): every numbered equation of chapters 2–5 has exactly one
computed status; the report and the README are current; the CLI's JSON, --printed, --only and
exit codes."""
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from symquad import audit
from symquad.audit import engine, report

ROOT = Path(__file__).resolve().parent.parent
CHAPTER_SIZES = {2: 27, 3: 24, 4: 8, 5: 147}


@pytest.fixture(scope="module")
def run():
    a = audit.Audit()
    verdicts = a.run()
    return a, verdicts, audit.as_json(a, verdicts)


def test_every_numbered_equation_has_one_status(run):
    a, verdicts, out = run
    numbers = {f"{ch}.{i}" for ch, n in CHAPTER_SIZES.items() for i in range(1, n + 1)}
    assert len(numbers) == 206
    ids = [v.id for v in verdicts]
    assert len(ids) == len(set(ids)), "an equation got two statuses"
    assert numbers <= set(ids)
    claims = set(ids) - numbers
    assert claims and all(re.fullmatch(r"\d\.\d+\+\w+", c) for c in claims)
    assert all(out["equations"][i]["status"] in audit.STATUSES for i in ids)
    assert out["summary"]["fail"] == 0, [i for i in ids if out["equations"][i]["status"] == "fail"]
    assert sum(out["summary"].values()) == len(ids)


def test_json_shape(run):
    a, verdicts, out = run
    assert set(out) == {"transcription", "equations", "checks", "summary", "methods"}
    assert sum(out["methods"].values()) == len(out["equations"])
    for eid, e in out["equations"].items():
        assert {"status", "printed", "corrected", "method", "how", "counterexample", "detail", "used_in",
                "checks"} <= set(e), eid
        assert e["method"] in ("certified", "searched", "sampled-identity", "notation", "none"), eid
        assert e["detail"] and e["method"]
        if e["status"] == "erratum":
            assert e["corrected"], f"{eid}: an erratum without a verified corrected form"
    from symquad.audit import checks
    assert {c["id"] for c in out["checks"]} == set(checks.CHECKS)
    assert all(c["status"] == "holds" for c in out["checks"])


def test_lost_equations_are_the_rebuilt_ones(run):
    a, verdicts, out = run
    lost = sorted((i for i, e in out["equations"].items() if e["status"] == "lost"), key=engine.number_key)
    assert lost == [f"5.{i}" for i in range(139, 148)]
    for i in lost:
        assert "docs/afbs_quat_derivation.md" in out["equations"][i]["detail"]
        assert "the rebuilt form holds" in out["equations"][i]["detail"]


def test_known_errata_and_their_effect(run):
    """A few verdicts with their numbers (each could be wrong: they are computed)."""
    a, verdicts, out = run
    E = out["equations"]
    for eid in ("2.5", "3.12", "3.14", "3.16", "3.20", "4.3", "4.7", "5.10", "5.11", "5.105", "5.132",
                "5.78+claim", "5.16+claim", "2.21+claim"):
        assert E[eid]["status"] == "erratum", (eid, E[eid]["detail"])
    for eid in ("2.14", "2.16", "3.8", "3.18", "5.6", "5.9", "5.72", "5.131", "5.133"):
        assert E[eid]["status"] == "holds", (eid, E[eid]["detail"])
    assert E["3.3"]["status"] == "approximation" and "W = eye(3)" in E["3.3"]["detail"]
    assert E["5.71"]["status"] == "approximation"
    assert "Under its assumption W = eye(3)" in E["3.12"]["detail"]   # the l remains with ω ≈ η̇
    assert "(5.80)" in E["5.81"]["detail"]            # the l of (5.81) is carried from the printed law
    assert "929.91" in E["4.7"]["corrected"]


def test_report_is_current(run):
    a, verdicts, out = run
    text = report.render(a, verdicts, out["checks"])
    assert (ROOT / "docs" / "derivation_audit.md").read_text(encoding="utf-8") == text, \
        "docs/derivation_audit.md is stale: run `symquad check --report docs/derivation_audit.md`"
    rows = [line.split(" | ")[0].lstrip("| ") for line in text.splitlines()
            if re.match(r"\| \d\.\d+(\+\w+)? \|", line)]
    assert rows == [v.id for v in verdicts]         # one row per equation, in thesis order
    assert rows == sorted(rows, key=engine.number_key)


def test_readme_reports_the_counts(run):
    a, verdicts, out = run
    s = out["summary"]
    section = (ROOT / "docs/guides/audit.md").read_text(encoding="utf-8")   # the audit guide
    for k in audit.STATUSES:
        assert f"{s[k]} {k}" in section, f"docs/guides/audit.md lacks the computed count '{s[k]} {k}'"


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "symquad.cli", "check", *args], capture_output=True, text=True)


def test_cli_only_and_exit_codes(tmp_path):
    r = _cli("--json", "--only", "4.7", "--only", "4.6")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert set(out["equations"]) == {"4.6", "4.7"}
    assert out["summary"]["erratum"] == 1 and out["summary"]["holds"] == 1
    r = _cli("--only", "5.999")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "5.999" in r.stderr


def test_cli_printed_file(tmp_path):
    """--printed audits another transcription: here (4.7) with its corrected form and (4.6) broken."""
    text = engine.DEFAULT_TRANSCRIPTION.read_text(encoding="utf-8")
    a = audit.Audit()
    text = text.replace(a.entries["4.7"].printed, a.entries["4.7"].corrected, 1)
    text = text.replace('printed = "Eq(99, 30*3.3)"', 'printed = "Eq(99, 31*3.3)"', 1)
    f = tmp_path / "t.toml"
    f.write_text(text, encoding="utf-8")
    r = _cli("--json", "--printed", str(f), "--only", "4.7", "--only", "4.6")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["transcription"] == str(f)
    assert out["equations"]["4.7"]["status"] == "holds"
    assert out["equations"]["4.6"]["status"] == "erratum"


@pytest.mark.parametrize("bad, message", [
    ("[equations]\n\"2.1\" = { scope = \"2\", line = 1, printed = \"Eq(nosuch, 1)\" }\n", "unknown symbol 'nosuch'"),
    ("[equations]\n\"2.1\" = { scope = \"9\", line = 1, printed = \"Eq(1, 1)\" }\n", "unknown scope '9'"),
    ("[equations]\n\"2.1\" = { scope = \"2\", line = 1 }\n", "missing field 'printed'"),
    ("[equations\n", "not valid TOML"),
])
def test_bad_transcription_is_a_one_line_error(tmp_path, bad, message):
    f = tmp_path / "bad.toml"
    f.write_text(bad, encoding="utf-8")
    r = _cli("--printed", str(f))
    assert r.returncode == 2
    assert message in r.stderr and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
