"""The mutation-testing tool (dev/mutation/, issues 15, 29): operators, ids, the repository's
own configuration, and one end-to-end run on a tiny repository."""
import ast
import json
import subprocess
import sys
import textwrap
from pathlib import Path


from dev import mutation as mu

ROOT = Path(__file__).resolve().parent.parent

SRC = textwrap.dedent('''\
    """docstring: 1 < 2 is not mutated"""
    LIMIT = 3


    def f(x: int = 4, *, y=(1, 2)) -> int:
        """also not mutated: a - b"""
        if x < LIMIT and not x == 0 and x not in (5, 6):
            return min(x, LIMIT) + y[0]
        return -x * 2


    if __name__ == "__main__":
        print(f(1 + 1))
    ''')


def _muts(tmp_path, src=SRC):
    (tmp_path / "symquad").mkdir(exist_ok=True)
    (tmp_path / "symquad" / "m.py").write_text(src)
    return mu.python_mutants(tmp_path, "symquad/m.py")


def test_python_operators_on_a_known_module(tmp_path):
    muts = _muts(tmp_path)
    got = {(m.id, m.apply(SRC.encode()).decode().splitlines()[m.line - 1].strip()) for m in muts}
    assert got == {
        ("symquad/m.py::<module>::num0", "LIMIT = 4"),
        ("symquad/m.py::f::cmp0", "if x <= LIMIT and not x == 0 and x not in (5, 6):"),
        ("symquad/m.py::f::cmp1", "if x < LIMIT and not x != 0 and x not in (5, 6):"),
        ("symquad/m.py::f::cmp2", "if x < LIMIT and not x == 0 and x in (5, 6):"),
        ("symquad/m.py::f::neg0", "if x < LIMIT and x == 0 and x not in (5, 6):"),
        ("symquad/m.py::f::num0", "if x < LIMIT and not x == 1 and x not in (5, 6):"),
        ("symquad/m.py::f::num1", "if x < LIMIT and not x == 0 and x not in (6, 6):"),
        ("symquad/m.py::f::num2", "if x < LIMIT and not x == 0 and x not in (5, 7):"),
        ("symquad/m.py::f::arith0", "return min(x, LIMIT) - y[0]"),
        ("symquad/m.py::f::bound0", "return (x) + y[0]"),
        ("symquad/m.py::f::index0", "return min(x, LIMIT) + y[1]"),
        ("symquad/m.py::f::arith1", "return -x / 2"),
        ("symquad/m.py::f::neg1", "return x * 2"),
        ("symquad/m.py::f::num3", "return -x * 3"),
    }, sorted(got)
    # defaults, annotations, docstrings, the __main__ block and the order of a membership
    # tuple are left alone; every mutant parses
    for m in muts:
        ast.parse(m.apply(SRC.encode()))
    assert mu._sampled("x", 1) and sum(mu._sampled(f"id{i}", 10) for i in range(1000)) in range(70, 130)


def test_no_swap_where_the_order_cannot_matter(tmp_path):
    """The types of isinstance/issubclass and of an except clause are sets: no swap mutant."""
    src = ("def f(x):\n    try:\n        return isinstance(x, (int, float)) or issubclass(x, (A, B))\n"
           "    except (TypeError, ValueError):\n        return (x, 2)\n")
    assert [m.id for m in _muts(tmp_path, src) if "swap" in m.id] == ["symquad/m.py::f::swap0"]


def test_ids_survive_unrelated_edits(tmp_path):
    before = {m.id: m.replacement for m in _muts(tmp_path)}
    edited = SRC.replace("LIMIT = 3\n", "LIMIT = 3\nOTHER = 'text'\n\n\ndef g(a):\n    return a\n")
    after = {m.id: m.replacement for m in _muts(tmp_path, edited)}
    assert before == after


def test_the_repository_configuration_applies():
    """Every template operator's snippet is found exactly once, every [quick] and [[equivalent]]
    id is a mutant, every mutated file maps to tests that exist.  A failure here after a merge
    means: re-anchor the operator in mutation.toml."""
    cfg = mu.load_config(ROOT)
    muts, errors = mu.all_mutants(ROOT, cfg)
    assert errors == []
    assert {m.package for m in muts} == {"symquad", "codegen", "templates"}
    quick = [m for m in muts if m.quick]
    assert quick and {m.package for m in quick} >= {"templates"}
    for m in muts:
        for t in mu.tests_for(cfg, m.file):
            assert (ROOT / t.split("::")[0]).exists(), (m.file, t)
    assert cfg["quick"]["score"] > 0.5 and 0 < cfg["score"]["full"] <= 1


def test_a_snippet_that_no_longer_matches_is_an_error(tmp_path):
    (tmp_path / "t.j2").write_text("a < b\na < b\n")
    cfg = {"template": [
        {"id": "gone", "file": "t.j2", "snippet": "a > b", "replacement": "x", "reason": "r"},
        {"id": "twice", "file": "t.j2", "snippet": "a < b", "replacement": "x", "reason": "r"},
        {"id": "second", "file": "t.j2", "snippet": "a < b", "replacement": "a <= b", "reason": "r",
         "occurrence": 2},
    ]}
    muts, errors = mu.template_mutants(tmp_path, cfg)
    assert [m.id for m in muts] == ["templates::second"]
    assert muts[0].apply(b"a < b\na < b\n") == b"a < b\na <= b\n" and muts[0].line == 2
    assert "gone: snippet not found" in errors[0] and "twice: snippet occurs 2 times" in errors[1]


def test_scratch_copy_imports_its_own_sources(tmp_path):
    sc = mu.Scratch(ROOT, tmp_path, 0, mu._repo_files(ROOT))
    r = subprocess.run([sys.executable, "-c", "import symquad, symquad.codegen.generate as g, "
                        "symquad.laws.fuzzy as f; print(symquad.__file__, g.__file__, f.__file__)"],
                       cwd=sc.dir, env=sc.env, capture_output=True, text=True, check=True)
    paths = r.stdout.split()
    assert len(paths) == 3 and all(p.startswith(str(sc.dir)) for p in paths), paths


def _tiny_repo(tmp_path) -> Path:
    root = tmp_path / "repo"
    (root / "symquad").mkdir(parents=True)
    (root / "codegen").mkdir()
    (root / "tests").mkdir()
    (root / "symquad" / "__init__.py").write_text("")
    (root / "codegen" / "__init__.py").write_text("")
    (root / "symquad" / "clamp.py").write_text(textwrap.dedent('''\
        def clamp(x, lo, hi):
            return max(lo, min(x, hi))


        def scale(x):
            return x * 1
        '''))
    (root / "codegen" / "t.c.j2").write_text("if (x > 3) return 1;\n")
    (root / "tests" / "test_clamp.py").write_text(textwrap.dedent('''\
        from pathlib import Path
        from symquad.clamp import clamp, scale
        def test_clamp():
            assert clamp(5, 0, 3) == 3 and clamp(-1, 0, 3) == 0 and clamp(2, 0, 3) == 2
            assert scale(2) == 2
        def test_template():
            assert "x > 3" in (Path(__file__).parent.parent / "codegen" / "t.c.j2").read_text()
        '''))
    (root / "dev" / "mutation").mkdir(parents=True)
    (root / "dev" / "mutation" / "mutation.toml").write_text(textwrap.dedent('''\
        [run]
        min_timeout = 30
        [score]
        full = 0.5
        [python]
        files = ["symquad/**/*.py"]
        [quick]
        score = 1.0
        ids = ["templates::flip"]
        [tests]
        "*" = ["tests/test_clamp.py"]
        [[template]]
        id = "flip"
        file = "codegen/t.c.j2"
        snippet = "x > 3"
        replacement = "x >= 3"
        reason = "boundary"
        [[equivalent]]
        id = "symquad/clamp.py::scale::arith0"
        reason = "x * 1 == x / 1"
        '''))
    subprocess.run(["git", "init", "-q", str(root)], check=True)
    return root


def test_end_to_end_on_a_tiny_repository(tmp_path, monkeypatch, capsys):
    root = _tiny_repo(tmp_path)
    cfg = mu.load_config(root)
    # without test selection (the quick set's way): every mapped test, after a baseline run
    s = mu.run(root, cfg, out_dir=tmp_path / "out", jobs=2, select=False)
    # clamp: bound0 (max dropped) and bound1 (min dropped) killed; scale: num0 (1 -> 2) killed,
    # arith0 (* -> /) listed as equivalent; the template flip is killed
    assert (s["mutants"], s["killed"], s["survived"], s["equivalent"]) == (5, 4, 0, 1)
    assert s["score"] == 1.0 and s["packages"]["templates"]["killed"] == 1
    # a weaker test lets a mutant through: it is written with its diff, and the score drops
    t = root / "tests" / "test_clamp.py"
    t.write_text(t.read_text().replace("clamp(5, 0, 3) == 3 and ", ""))
    s = mu.run(root, cfg, only=["symquad/clamp.py::clamp::*"], out_dir=tmp_path / "out", jobs=2)
    assert s["survivors"] == ["symquad/clamp.py::clamp::bound1"] and s["score"] == 0.5
    diff = (tmp_path / "out" / "survivors" / "symquad_clamp.py_clamp_bound1.diff").read_text()
    assert "-    return max(lo, min(x, hi))\n+    return max(lo, (x))\n" in diff
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    assert {m["status"] for m in res["mutants"]} == {"killed", "survived"}
    # the user's tree is never touched
    assert "max(lo, min(x, hi))" in (root / "symquad" / "clamp.py").read_text()
    # the command: below the recorded score exit 1, a stale operator exit 2 with one line
    monkeypatch.chdir(root)
    (root / "codegen" / "t.c.j2").write_text("if (x >= 4) return 1;\n")
    assert mu.main(["--quick", "--out", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "flip: snippet not found in codegen/t.c.j2" in err


def test_a_full_run_records_its_summary(tmp_path):
    """A full run writes its summary to `[score] record` (an `only` run does not); the README's
    mutation section is rendered from the repository's record, whose score the threshold
    `[score] full` must not exceed."""
    root = _tiny_repo(tmp_path)
    cfg = mu.load_config(root)
    mu.run(root, cfg, jobs=1, only=["symquad/clamp.py::clamp::*"], record="rec/m.json")
    assert not (root / "rec" / "m.json").exists()
    s = mu.run(root, cfg, jobs=2, baseline_runs=False, record="rec/m.json", select=False)
    rec = json.loads((root / "rec" / "m.json").read_text())
    assert rec["score"] == s["score"] == 1.0 and rec["mutants"] == 5 and rec["equivalent"] == 1
    assert rec["packages"]["templates"]["killed"] == 1 and rec["survivors"] == []
    assert rec["jobs"] == 2 and rec["baseline"] is False
    real = mu.load_config(ROOT)
    recorded = json.loads((ROOT / real["score"]["record"]).read_text())
    assert float(real["score"]["full"]) <= recorded["score"]
    assert recorded["errors"] == 0 and recorded["mutants"] > 100


def test_the_sample_classes_partition_the_mutants(tmp_path):
    """Issue 29: the full run takes at least 1 in 5 Python mutants; the `rotation` classes
    0 .. N-1 are disjoint and together every mutant (N recorded runs cover all of them), each
    about 1/N; a class outside 0 .. N-1 is a configuration error."""
    cfg = mu.load_config(ROOT)
    every = int(cfg["python"]["sample_every"])
    assert 1 <= every <= 5 and 0 <= int(cfg["python"].get("rotation", 0)) < every
    ids = [f"symquad/x.py::f{i}::cmp{i % 7}" for i in range(2000)]
    classes = [{i for i in ids if mu._sampled(i, 5, r)} for r in range(5)]
    assert set().union(*classes) == set(ids) and sum(map(len, classes)) == len(ids)
    assert all(300 <= len(c) <= 500 for c in classes), [len(c) for c in classes]
    root = _tiny_repo(tmp_path)
    for every, rot in ((5, 5), (5, -1), (0, 0)):
        bad = mu.load_config(root)
        bad["python"].update(sample_every=every, rotation=rot)
        try:
            mu.all_mutants(root, bad)
        except mu.MutationError as exc:
            assert "rotation" in str(exc)
        else:
            raise AssertionError(f"sample_every={every}, rotation={rot} accepted")


def test_per_file_scores_and_the_changed_files(tmp_path):
    """A full run records each file's counts (issue 29); `--changed REV` puts every mutant of the
    files changed since REV into the run, besides the sample (here: a sample that takes none)."""
    root = _tiny_repo(tmp_path)
    (root / "symquad" / "other.py").write_text("def two():\n    return 2\n")
    (root / "tests" / "test_other.py").write_text(
        "from symquad.other import two\ndef test_two():\n    assert two() == 2\n")
    toml = root / "dev" / "mutation" / "mutation.toml"
    toml.write_text(toml.read_text().replace('files = ["symquad/**/*.py"]',
                                             'files = ["symquad/**/*.py"]\nsample_every = 1000000\n'
                                             'rotation = 999999')
                    .replace('"*" = ', '"symquad/other.py" = ["tests/test_other.py"]\n"*" = '))
    git = ["git", "-C", str(root), "-c", "user.email=t@t", "-c", "user.name=t"]
    subprocess.run(git + ["add", "-A"], check=True)
    subprocess.run(git + ["commit", "-qm", "base"], check=True)
    cfg = mu.load_config(root)
    # nothing changed: the run is the template operator alone
    s = mu.run(root, cfg, jobs=1, baseline_runs=False, changed="HEAD", record="rec/m.json")
    assert s["mutants"] == 1 and s["changed"] == [] and list(s["files"]) == ["codegen/t.c.j2"]
    (root / "symquad" / "other.py").write_text("def two():\n    return 1 + 1\n")
    # the untracked record counts as a change too (it is no Python file of the run)
    assert mu.changed_files(root, "HEAD") == ["rec/m.json", "symquad/other.py"]
    s = mu.run(root, cfg, jobs=1, baseline_runs=False, changed="HEAD", record="rec/m.json")
    # other.py: num0 (1 -> 2), num1, arith0 (+ -> -): all killed; clamp.py is not in the run
    assert s["changed"] == ["symquad/other.py"] and s["mutants"] == 4 and s["killed"] == 4
    assert s["files"]["symquad/other.py"] == {"mutants": 3, "killed": 3, "survived": 0,
                                              "equivalent": 0, "timeout": 0, "errors": 0, "pending": 0,
                                              "score": 1.0}
    rec = json.loads((root / "rec" / "m.json").read_text())
    assert rec["files"] == s["files"] and rec["changed"] == ["symquad/other.py"]
    assert rec["rotation"] == 999999 and rec["sample_every"] == 1000000
    try:
        mu.changed_files(root, "no-such-revision")
    except mu.MutationError as exc:
        assert "--changed no-such-revision" in str(exc)
    else:
        raise AssertionError("an unknown revision accepted")


def test_the_readme_section_shows_the_per_file_scores(tmp_path):
    """`python -m dev.report --only mutation` renders the record's per-file counts and its sample."""
    from dev import report
    real = mu.load_config(ROOT)
    c = {"mutants": 4, "killed": 2, "survived": 1, "equivalent": 1, "timeout": 0, "errors": 0,
         "score": 0.6667}
    rec = {**c, "packages": {"symquad": c}, "files": {"symquad/a.py": c}, "survivors": ["symquad/a.py::f::cmp0"],
           "seconds": 12.4, "jobs": 2, "baseline": False, "sample_every": 5, "rotation": 3,
           "changed": ["symquad/a.py"], "enumerated": {"symquad": 4100, "codegen": 1700, "templates": 39}}
    conf = tmp_path / "dev" / "mutation" / "mutation.toml"
    conf.parent.mkdir(parents=True)
    conf.write_text((ROOT / mu.CONFIG_NAME).read_text().replace(
        f'record = "{real["score"]["record"]}"', 'record = "rec.json"'))
    (tmp_path / "rec.json").write_text(json.dumps(rec))
    text = report.mutation(tmp_path)
    assert "| `symquad/a.py` | 4 | 2 | 0 | 1 | 1 | 0 | 66.7 % |" in text and "partial" not in text
    assert ("Full run (Python mutants 1 in 5 of 4,100 symquad + 1,700 codegen (class 3 of the id "
            "hash) plus every mutant of the 1 changed file, every template operator): 12 s") in text
    assert "survivors: `symquad/a.py::f::cmp0`" in text


def _selection_repo(tmp_path) -> tuple[Path, Path]:
    """A tiny repository whose tests cover its code in known ways: ``test_nothing`` covers no
    line of symquad/ (it appends to a marker file each time it runs), ``test_sub`` reaches
    ``offset`` only through a subprocess, ``LIMIT`` is read at import time."""
    root = _tiny_repo(tmp_path)
    mark = tmp_path / "ran.txt"
    (root / "symquad" / "more.py").write_text(textwrap.dedent('''\
        LIMIT = 3


        def offset(x):
            return x + 10


        def capped(x):
            return x if x < LIMIT else 0
        '''))
    (root / "tests" / "test_more.py").write_text(textwrap.dedent(f'''\
        import subprocess, sys
        from symquad.more import capped
        def test_nothing():
            with open({str(mark)!r}, "a") as fh:
                fh.write("x\\n")
        def test_capped():
            assert capped(1) == 1 and capped(3) == 0
        def test_sub():
            out = subprocess.run([sys.executable, "-c", "from symquad.more import offset; print(offset(1))"],
                                 capture_output=True, text=True, check=True).stdout
            assert out.strip() == "11"
        '''))
    toml = root / "dev" / "mutation" / "mutation.toml"
    toml.write_text(toml.read_text().replace('"*" = ', '"symquad/more.py" = ["tests/test_more.py"]\n"*" = '))
    return root, mark


def test_each_mutant_runs_only_the_tests_that_execute_its_lines(tmp_path):
    """Issue 29: the coverage map selects per mutant the mapped tests that execute its lines (in
    the test process or in a subprocess it started); a test that covers nothing is never run for
    a mutant, a mutant is still killed by its covering tests, an import-time line takes every
    test of the file, and a line no test executes survives without a run."""
    root, mark = _selection_repo(tmp_path)
    cfg = mu.load_config(root)
    s = mu.run(root, cfg, jobs=1, only=["symquad/more.py::*"], out_dir=tmp_path / "out")
    res = {m["id"]: m for m in json.loads((tmp_path / "out" / "results.json").read_text())["mutants"]}
    # test_nothing ran in the coverage run and for the one import-time mutant (LIMIT), never
    # for a mutant of a function
    assert mark.read_text() == "x\n" * 2
    # offset: reached only through test_sub's subprocess, selected and killed
    assert res["symquad/more.py::offset::arith0"]["status"] == "killed"
    assert (res["symquad/more.py::offset::arith0"]["selected"], res["symquad/more.py::offset::num0"]["selected"]) == (1, 1)
    assert "test_sub" in res["symquad/more.py::offset::arith0"]["detail"]
    # capped: only test_capped executes it
    assert res["symquad/more.py::capped::cmp0"]["status"] == "killed"
    assert res["symquad/more.py::capped::cmp0"]["selection"] == "covered"
    assert "test_capped" in res["symquad/more.py::capped::cmp0"]["detail"]
    # LIMIT = 3 runs at import: every test of the file is selected (3), and it is killed
    assert res["symquad/more.py::<module>::num0"]["selection"] == "import"
    assert res["symquad/more.py::<module>::num0"]["selected"] == 3
    assert s["survived"] == 0 and s["killed"] == s["mutants"]


def test_a_mutant_inside_a_multi_line_literal_is_covered_by_its_statement(tmp_path):
    """A literal of constants spread over lines gives the tracer one event, on the statement's
    first line: the mutant of a later line is selected by that line (here: import time)."""
    root, mark = _selection_repo(tmp_path)
    (root / "symquad" / "more.py").write_text((root / "symquad" / "more.py").read_text().replace(
        "LIMIT = 3\n", 'TABLE = {\n    "a": (1, 2),\n    "b": (3, 4),\n}\nLIMIT = TABLE["b"][0]\n'))
    muts = {m.id: m for m in mu.python_mutants(root, "symquad/more.py")}
    m = muts["symquad/more.py::<module>::swap1"]
    assert (m.first, m.last) == (1, 3)
    cfg = mu.load_config(root)
    s = mu.run(root, cfg, jobs=1, only=["symquad/more.py::<module>::swap1"], out_dir=tmp_path / "out")
    res = json.loads((tmp_path / "out" / "results.json").read_text())["mutants"][0]
    assert res["selection"] == "import" and s["killed"] == 1


def test_a_line_no_test_executes_survives_without_a_run(tmp_path):
    root, mark = _selection_repo(tmp_path)
    (root / "symquad" / "more.py").write_text((root / "symquad" / "more.py").read_text()
                                              + "\n\ndef unused(x):\n    return x - 1\n")
    cfg = mu.load_config(root)
    s = mu.run(root, cfg, jobs=1, only=["symquad/more.py::unused::*"])
    assert s["survivors"] == s["not_covered"] == ["symquad/more.py::unused::arith0", "symquad/more.py::unused::num0"]


def test_a_run_resumes_from_its_stored_results(tmp_path):
    """A full run stores each result keyed by the mutant id and its file's hash: a second run
    runs nothing while nothing changed; a survivor runs again when the tests change, a kill only
    when its file changes.  ``record_only`` summarises the store, the rest counted pending."""
    root = _tiny_repo(tmp_path)
    t = root / "tests" / "test_clamp.py"
    t.write_text(t.read_text().replace("clamp(5, 0, 3) == 3 and ", ""))
    cfg = mu.load_config(root)
    s = mu.run(root, cfg, jobs=1, store="dev/mutation/results.jsonl", record_only=True)
    assert s["pending"] == 4 and s["equivalent"] == 1 and s["score"] == 1.0
    s = mu.run(root, cfg, jobs=1, store="dev/mutation/results.jsonl", max_seconds=0)
    assert s["pending"] == 4
    s = mu.run(root, cfg, jobs=1, store="dev/mutation/results.jsonl")
    assert (s["killed"], s["survived"], s["pending"]) == (3, 1, 0)
    rows = (root / "dev" / "mutation" / "results.jsonl").read_text().splitlines()
    assert len(rows) == 4 and all(json.loads(r)["key"] for r in rows)
    s = mu.run(root, cfg, jobs=1, store="dev/mutation/results.jsonl", out_dir=tmp_path / "o")
    res = json.loads((tmp_path / "o" / "results.json").read_text())["mutants"]
    assert all(m.get("stored") for m in res if m["status"] != "equivalent")
    assert len((root / "dev" / "mutation" / "results.jsonl").read_text().splitlines()) == 4
    # the test is strengthened again: only the survivor runs again, and is killed
    t.write_text(t.read_text().replace("assert clamp(", "assert clamp(5, 0, 3) == 3 and clamp("))
    s = mu.run(root, cfg, jobs=1, store="dev/mutation/results.jsonl")
    assert (s["killed"], s["survived"]) == (4, 0)
    assert len((root / "dev" / "mutation" / "results.jsonl").read_text().splitlines()) == 5


def test_the_readme_section_says_when_the_run_is_partial(tmp_path):
    """A record of an unfinished run (pending mutants) says how many ran; its score is that of
    the finished ones; a file with no finished mutant has no row."""
    from dev import report
    done = {"mutants": 3, "killed": 2, "survived": 0, "equivalent": 1, "timeout": 0, "errors": 0,
            "pending": 0, "score": 1.0}
    todo = {"mutants": 5, "killed": 0, "survived": 0, "equivalent": 0, "timeout": 0, "errors": 0,
            "pending": 5, "score": 1.0}
    rec = {"mutants": 8, "killed": 2, "survived": 0, "equivalent": 1, "timeout": 0, "errors": 0,
           "pending": 5, "score": 1.0, "packages": {"symquad": {**done, "mutants": 8, "pending": 5}},
           "files": {"symquad/a.py": done, "symquad/b.py": todo}, "survivors": [], "not_covered": [],
           "seconds": 3.0, "seconds_stored": 40.2, "jobs": 1, "baseline": True, "selection": True,
           "sample_every": 5}
    conf = tmp_path / "dev" / "mutation" / "mutation.toml"
    conf.parent.mkdir(parents=True)
    conf.write_text((ROOT / mu.CONFIG_NAME).read_text().replace(
        f'record = "{mu.load_config(ROOT)["score"]["record"]}"', 'record = "rec.json"'))
    (tmp_path / "rec.json").write_text(json.dumps(rec))
    text = report.mutation(tmp_path)
    assert "**partial: 2 of the 7 non-equivalent mutants run, 5 pending**" in text
    assert "`symquad/a.py`" in text and "`symquad/b.py`" not in text
    assert "40 s of mutant runs (stored) with `--jobs 1` with test selection" in text


def test_a_test_file_without_a_coverage_map_runs_whole(tmp_path):
    """A test file whose traced run does not finish (here: past `[run] cover_timeout`) gives no
    map: its mutants run the whole file, as without selection, and are still killed."""
    root = _tiny_repo(tmp_path)
    t = root / "tests" / "test_clamp.py"
    t.write_text(t.read_text().replace("def test_clamp():\n", "def test_clamp():\n    import time; time.sleep(3)\n"))
    cfg = mu.load_config(root)
    cfg["run"]["cover_timeout"] = 1
    s = mu.run(root, cfg, jobs=1, only=["symquad/clamp.py::clamp::*"], out_dir=tmp_path / "out")
    res = json.loads((tmp_path / "out" / "results.json").read_text())["mutants"]
    assert s["killed"] == 2 and {m["selection"] for m in res} == {"import"}


def test_the_quick_set_runs_a_mutants_own_tests(tmp_path):
    """[quick] tests: a quick mutant with its own tests runs those instead of its file's mapped
    tests (CI's time): the template flip is killed by test_template, and survives a list that
    only has test_clamp (which never reads the template); an entry for an id outside the quick
    set, or naming a test file that does not exist, is a configuration error."""
    root = _tiny_repo(tmp_path)
    cfg = mu.load_config(root)
    cfg["quick"]["tests"] = {"templates::flip": ["tests/test_clamp.py::test_template"]}
    s = mu.run(root, cfg, quick=True, out_dir=tmp_path / "o1", baseline_runs=False)
    assert (s["mutants"], s["killed"]) == (1, 1)
    cfg["quick"]["tests"] = {"templates::flip": ["tests/test_clamp.py::test_clamp"]}
    s = mu.run(root, cfg, quick=True, out_dir=tmp_path / "o2", baseline_runs=False)
    assert s["survivors"] == ["templates::flip"]
    # the full run ignores it: every mapped test
    s = mu.run(root, cfg, only=["templates::flip"], out_dir=tmp_path / "o3", select=False)
    assert s["killed"] == 1
    for bad, msg in (({"symquad/clamp.py::clamp::bound0": ["tests/test_clamp.py"]}, "is not in [quick] ids"),
                     ({"templates::flip": ["tests/test_gone.py"]}, "no such test file tests/test_gone.py"),
                     ({"templates::flip": []}, "needs a non-empty list")):
        cfg["quick"]["tests"] = bad
        _, errors = mu.all_mutants(root, cfg)
        assert len(errors) == 1 and msg in errors[0], errors
