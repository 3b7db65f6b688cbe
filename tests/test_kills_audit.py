"""The audit's own data and checks, each against a property it must have (issue 15: mutants of
symquad/audit/ that survived the suite).  Cheap: no full audit run, one scope at most.

* the scopes' equation ranges hold exactly the transcription's entries of each scope and tile
  chapters 2–5;
* the consistency checks "mixing" and "propeller-factors" compute what they claim: the torques
  from the rotor layout, the relative error of b and k (a perturbation just inside / just
  outside the tolerance flips the verdict, and the reported figure is the perturbation);
* the symquad-side names of the rebuilt (5.144): b4 collects exactly the constant terms of the
  rebuilt (5.141) under the law (5.142)–(5.143), and Vt solves the comparison lemma;
* the report's symbol tables are paragraphs separated by one blank line."""

import numpy as np
import pytest
import sympy as sp

from symquad import audit, models
from symquad import params as params_mod
from symquad.audit import ch5, checks, engine, report
from symquad.audit.scopes import SCOPES

CHAPTERS = {2: 27, 3: 24, 4: 8, 5: 147}     # numbered equations per chapter of the thesis


def test_scope_ranges_hold_their_entries_and_tile_the_chapters():
    _, entries = engine.load_transcription()
    for e in entries.values():
        ch, num, _ = engine.number_key(e.id)
        c, first, last = SCOPES[e.scope].equations
        assert ch == c and first <= num <= last, (e.id, e.scope, SCOPES[e.scope].equations)
    for sid, sc in SCOPES.items():
        nums = {engine.number_key(e.id)[:2] for e in entries.values() if e.scope == sid}
        c, first, last = sc.equations
        assert nums == {(c, i) for i in range(first, last + 1)}, sid     # every number, no other
    covered = sorted((c, i) for c, f, l in (s.equations for s in SCOPES.values()) for i in range(f, l + 1))
    assert covered == [(c, i) for c, n in CHAPTERS.items() for i in range(1, n + 1)]   # no overlap, no gap


def test_mixing_check_derives_the_torques_from_the_rotor_layout(monkeypatch):
    """With rotor 2 on a 1.5× longer arm (Σ y ≠ 0) the '+' mixing (3.8) no longer passes, and
    the mixing of that layout does: the check is first principles, not a copy of (3.8)."""
    assert checks.CHECKS["mixing"]()[0]
    monkeypatch.setattr(models, "ROTOR_POSITIONS", ((-1, 0), (0, 1.5), (1, 0), (0, -1)))
    ok, detail = checks.CHECKS["mixing"]()
    assert not ok and detail != "at 100 random rotor speeds, max < 1e-09"

    def mixing_of_the_layout(w2, P, ops):
        b, l, k = P["b"], P["l"], P["k"]
        return ops.vector([b * (w2[0] + w2[1] + w2[2] + w2[3]), b * l * (1.5 * w2[1] - w2[3]),
                           b * l * (w2[0] - w2[2]), k * (w2[0] - w2[1] + w2[2] - w2[3])])

    monkeypatch.setattr(models, "mixing", mixing_of_the_layout)
    assert checks.CHECKS["mixing"]() == (True, "at 100 random rotor speeds, max < 1e-09")


@pytest.mark.parametrize("factor", ["thrust_factor", "drag_factor"])
def test_propeller_check_reports_the_relative_error(monkeypatch, factor):
    """b or k off by a relative 5e-13 passes (tolerance 1e-12), by 3e-12 fails, and the
    detail reports that relative error."""
    real = getattr(params_mod, factor)
    other = "< 1e-12"
    for rel, want_ok, shown in ((5e-13, True, "< 1e-12"), (3e-12, False, "3e-12")):
        monkeypatch.setattr(params_mod, factor, lambda c, rho, r, rel=rel: real(c, rho, r) * (1 + rel))
        ok, detail = checks.CHECKS["propeller-factors"]()
        assert ok == want_ok, (rel, detail)
        pair = (shown, other) if factor == "thrust_factor" else (other, shown)
        assert detail == f"relative {pair[0]}, {pair[1]}"


@pytest.fixture(scope="module")
def scope54():
    a = audit.Audit()
    sr = a.runs["5.4"]
    return a, sr, sr.env("symquad")


def test_b4_is_the_constant_part_of_the_rebuilt_5_141(scope54):
    """Under the law (5.142) the bracket of (5.141) vanishes, so the right-hand side of (5.141)
    equals that of (5.144)'s first relation exactly: b4 = Σ σΓ ηᵀη/2 + δ²/2 + λϱξ/2 is the whole
    constant part, not a bound of it."""
    a, sr, S = scope54
    r141 = sr.parse(a.entries["5.141"].rebuilt, "5.141", "rebuilt")[0]
    r144 = sr.parse(a.entries["5.144"].rebuilt, "5.144", "rebuilt")[0]
    ok, worst_abs, worst = engine.residual(sp.Eq(r141.rhs, r144.rhs, evaluate=False), S, 1e-9)
    assert ok, (worst_abs, worst)
    b4 = S.evaluate(sr.table.ns["b4"])
    assert np.all(b4 > 0) and np.ptp(b4) > 0          # a real, varying constant part


def test_vt_solves_the_comparison_lemma():
    """Vt(0) = V20, V̇t ≤ −a Vt + b (strictly with a slack c > 0), Vt → b/a."""
    syms = {n: sp.Symbol(n, positive=True) for n in ("V20", "b4", "a4", "cslack", "t")}
    Vt = ch5.AFBS["Vt"].builder(engine.Sym(lambda n: syms[n]))
    V20, b, a, c, t = (syms[n] for n in ("V20", "b4", "a4", "cslack", "t"))
    assert sp.simplify(Vt.subs(t, 0) - V20) == 0
    assert sp.limit(Vt, t, sp.oo) == b / a
    gap = sp.lambdify((V20, b, a, c, t), sp.diff(Vt, t) + a * Vt - b)
    rng = np.random.default_rng(1)
    for v20, bb, aa, cc, tt in rng.uniform(0.01, 3.0, (200, 5)):
        assert gap(v20, bb, aa, cc, tt) < 0
    assert gap(1.0, 0.5, 2.0, 0.0, 0.3) == pytest.approx(0.0, abs=1e-12)


def test_report_symbol_tables_are_separated_paragraphs():
    """Each scope: its heading, a blank line, the base symbols, a blank line, ... — never two
    blank lines in a row (a markdown paragraph per item)."""
    text = report.render(audit.Audit(), [], [])
    lines = text.split("\n")
    assert "\n\n\n" not in text
    heads = [i for i, s in enumerate(lines) if s.startswith("### scope ")]
    assert len(heads) == len(SCOPES)
    for i in heads:
        assert lines[i + 1] == "" and lines[i + 2].startswith("*Base symbols:* ") and lines[i + 3] == ""
    for i, s in enumerate(lines):
        if s.startswith("*"):
            assert lines[i - 1] == "" and lines[i + 1] == "", s
    # a unit vector is shown as one (its components lie in [-1, 1], in no box of their own)
    assert "(q0, q1, q2, q3) a unit vector" in text and "(kx, ky, kz) a unit vector" in text
    assert "q0 ∈" not in text and "kx ∈" not in text
