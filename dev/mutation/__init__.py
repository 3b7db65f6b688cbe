"""Mutation testing of symquad: do the tests catch the bugs a real change would make?

A development tool of the repository, not shipped in the wheel: ``python -m dev.mutation``
(from the repository root) builds every mutant of the configured scope, applies each alone in a
scratch copy of the repository (never in the user's tree), runs the tests that execute the
mutated lines (``pytest -x`` with a timeout; see "Test selection") and classifies it as killed,
survived or timed out.  It prints one JSON object
``{"mutants", "killed", "survived", "equivalent", "timeout", "errors", "score", ...}`` and writes
each survivor with its diff to the output folder.

Two kinds of mutants, both listed by the same command:

* Python: AST-based operators over ``symquad/`` and ``codegen/`` (see :data:`OPERATORS`): a
  comparison flipped at its boundary or negated, ``+``/``-`` and ``*``/``/`` swapped, an integer
  constant or index off by one, a unary minus or ``not`` dropped, a ``min``/``max``/``clip``
  bound dropped, the first two elements of a tuple swapped.  Each mutant's id names its file,
  function, operator and occurrence, so it survives unrelated edits.
* Templates (the Jinja2 sources of the emitted C, which no Python tester reaches): the
  project-owned list ``[[template]]`` of ``mutation.toml``, each an exact snippet, its
  replacement and the bug it stands for.  A snippet that is not found exactly once is an error.

Test selection (the full run): the tests mapped to a file (``[tests]``) are first run once
unmutated under a line tracer (:mod:`dev.mutation.cover`, lazily, one test file at a time,
cached under ``dev/mutation/.cache/`` by a hash of the tree); a Python mutant then runs only the
mapped tests that executed one of its lines (in the test process or in a subprocess it started),
every mapped test when its lines run at import time, and none when no test executes them (it
survives without a run: "not covered").  Template mutants run every mapped test.  The coverage
run is the baseline: its durations set the timeouts, and a test that fails unmutated is never
selected.

Resumable: the full run stores each result at once in ``[run] store``
(``dev/mutation/results.jsonl``, committed), keyed by the mutant id and a hash of its file; a
later run reuses a stored kill while the file is unchanged, and a stored survivor while the tests
are unchanged too.  An interrupted run (or one stopped by ``--max-seconds``) continues where it
stopped; ``--record-only`` writes the record of what is stored without running anything.

The configuration (``dev/mutation/mutation.toml``), the source → tests map, the reduced CI set with its recorded score and the
exclusion list of truly equivalent mutants (each with its reason) live in ``dev/mutation/mutation.toml``.  Tests that compare against the committed ``firmware_out/`` or committed
reports are deselected (``[run] deselect``): a hash/regeneration diff is not a kill; a mutant
of a template or of the generator is seen by the tests that render the firmware themselves
(in a temporary tree), and ``regenerate`` groups also rewrite the scratch ``firmware_out/``.

Score = (killed + timeout) / (mutants - equivalent).
"""
from __future__ import annotations

import argparse
import ast
import concurrent.futures
import dataclasses
import difflib
import fnmatch
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
import zlib
from pathlib import Path

CONFIG_NAME = "dev/mutation/mutation.toml"
HERE = Path(__file__).resolve().parent

OPERATORS = {
    "cmp": "comparison flipped at its boundary (< <=, > >=) or negated (== !=, in / not in, is / is not)",
    "arith": "+ and - swapped, * and / swapped (also in augmented assignments)",
    "num": "integer constant off by one (n -> n + 1)",
    "index": "constant subscript off by one (x[k] -> x[k+1], x[0] -> x[1], x[-1] -> x[-2])",
    "neg": "unary minus or `not` dropped",
    "bound": "a min/max/fmin/fmax/minimum/maximum/clip call replaced by its first argument",
    "swap": "the first two elements of a tuple or list display swapped (not of two strings, nor of "
            "the right side of `in`)",
}

_BOUND_CALLS = {"min", "max", "fmin", "fmax", "minimum", "maximum", "clip"}
_CMP = {ast.Lt: ("<", "<="), ast.LtE: ("<=", "<"), ast.Gt: (">", ">="), ast.GtE: (">=", ">"),
        ast.Eq: ("==", "!="), ast.NotEq: ("!=", "=="), ast.Is: ("is not", "is"),
        ast.IsNot: ("is not", "is"), ast.In: ("not in", "in"), ast.NotIn: ("not in", "in")}
_ARITH = {ast.Add: ("+", "-"), ast.Sub: ("-", "+"), ast.Mult: ("*", "/"), ast.Div: ("/", "*")}


class MutationError(RuntimeError):
    """Bad configuration or an operator that no longer applies (exit 2)."""


@dataclasses.dataclass
class Mutant:
    id: str
    package: str          # symquad, codegen or templates
    file: str             # relative to the repository root
    start: int            # byte offsets of the replaced segment
    end: int
    replacement: bytes
    line: int
    reason: str
    quick: bool = False
    sampled: bool = True  # in the full run (Python mutants: the [python] sample, see _sampled)
    first: int = 0        # the lines the replaced segment spans (first .. last)
    last: int = 0

    def apply(self, text: bytes) -> bytes:
        return text[:self.start] + self.replacement + text[self.end:]

    def diff(self, root: Path) -> str:
        old = (root / self.file).read_bytes()
        new = self.apply(old)
        return "".join(difflib.unified_diff(
            old.decode().splitlines(True), new.decode().splitlines(True),
            f"a/{self.file}", f"b/{self.file}", n=3))


# ---------------------------------------------------------------- configuration

def find_root(start: Path | None = None) -> Path:
    p = (start or Path.cwd()).resolve()
    for d in (p, *p.parents):
        if (d / CONFIG_NAME).is_file():
            return d
    raise MutationError(f"no {CONFIG_NAME} in {p} or above: run from the symquad repository")


def _sha(data: bytes) -> str:
    import hashlib
    return hashlib.sha256(data).hexdigest()[:16]


def tree_hash(root: Path, files: list[str], dirs=("symquad/", "codegen/", "tests/")) -> str:
    """A hash of the contents of ``files`` under ``dirs``: the key of the coverage map (any change
    of the code or the tests builds it again) and, over ``tests/``, of a stored survivor."""
    import hashlib
    h = hashlib.sha256()
    for f in sorted(files):
        if f.startswith(tuple(dirs)):
            h.update(f.encode() + b"\0" + (root / f).read_bytes() + b"\0")
    return h.hexdigest()[:16]


def load_config(root: Path) -> dict:
    path = root / CONFIG_NAME
    try:
        cfg = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise MutationError(f"{path}: {exc}") from None
    for key in ("run", "python", "tests", "quick"):
        if key not in cfg:
            raise MutationError(f"{path}: missing section [{key}]")
    return cfg


def tests_for(cfg: dict, file: str) -> list[str]:
    """The test files mapped to a source file ([tests]: glob -> list; the first match wins)."""
    for pattern, tests in cfg["tests"].items():
        if fnmatch.fnmatch(file, pattern):
            return list(tests)
    raise MutationError(f"{CONFIG_NAME}: no [tests] entry matches {file}")


def regenerates(cfg: dict, file: str) -> bool:
    return any(fnmatch.fnmatch(file, p) for p in cfg["run"].get("regenerate", []))


# ---------------------------------------------------------------- Python operators

class _Collector(ast.NodeVisitor):
    """Walk one module and record (function, operator, start, end, replacement, line)."""

    def __init__(self, src: bytes):
        self.src = src
        self.lines = [0]
        for ln in src.splitlines(True):
            self.lines.append(self.lines[-1] + len(ln))
        self.scope: list[str] = []
        self.found: list[tuple[str, str, int, int, bytes, int, str]] = []
        self.skip: set[int] = set()          # ids of nodes not to mutate (annotations, defaults)
        self.noswap: set[int] = set()        # tuples whose order cannot matter
        self.stmts: list[int] = []

    def off(self, lineno: int, col: int) -> int:
        return self.lines[lineno - 1] + col

    def seg(self, node) -> tuple[int, int]:
        return self.off(node.lineno, node.col_offset), self.off(node.end_lineno, node.end_col_offset)

    def text(self, node) -> bytes:
        a, b = self.seg(node)
        return self.src[a:b]

    def add(self, op: str, a: int, b: int, repl: bytes, line: int, what: str):
        self.found.append((".".join(self.scope) or "<module>", op, a, b, repl, line, what,
                           self.stmts[-1] if self.stmts else line))

    def visit(self, node):
        # the innermost statement's first line: the line a tracer sees when the mutated code
        # runs (a multi-line literal of constants produces no event on its other lines)
        if isinstance(node, ast.stmt):
            self.stmts.append(node.lineno)
            try:
                return super().visit(node)
            finally:
                self.stmts.pop()
        return super().visit(node)

    def _mark(self, node):
        if node is not None:
            for n in ast.walk(node):
                self.skip.add(id(n))

    # scopes ------------------------------------------------------------
    def visit_FunctionDef(self, node):
        for d in node.decorator_list:
            self._mark(d)
        a = node.args
        for arg in [*a.posonlyargs, *a.args, *a.kwonlyargs, a.vararg, a.kwarg]:
            if arg is not None:
                self._mark(arg.annotation)
        for d in [*a.defaults, *a.kw_defaults]:
            self._mark(d)
        self._mark(node.returns)
        self.scope.append(node.name)
        self.generic_visit(node)
        self.scope.pop()

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_ClassDef(self, node):
        for d in node.decorator_list:
            self._mark(d)
        self.scope.append(node.name)
        self.generic_visit(node)
        self.scope.pop()

    def visit_AnnAssign(self, node):
        self._mark(node.annotation)
        self.generic_visit(node)

    def visit_If(self, node):
        # `if __name__ == "__main__":` is not behaviour under test
        t = node.test
        if (isinstance(t, ast.Compare) and isinstance(t.left, ast.Name) and t.left.id == "__name__"):
            self._mark(node)
        self.generic_visit(node)

    def visit_Expr(self, node):
        if isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            return                                  # docstring
        self.generic_visit(node)

    # operators ---------------------------------------------------------
    def _gap_replace(self, left, right, old: str, new: str, op: str, what: str):
        a, b = self.off(left.end_lineno, left.end_col_offset), self.off(right.lineno, right.col_offset)
        gap = self.src[a:b].decode()
        pat = r"\bnot\s+in\b|\bin\b" if old in ("in", "not in") else (
            r"\bis\s+not\b|\bis\b" if old in ("is", "is not") else re.escape(old))
        hits = [m for m in re.finditer(pat, gap) if m.group(0).split() == old.split()]
        if len(hits) != 1 or "#" in gap:
            return
        m = hits[0]
        new_gap = gap[:m.start()] + new + gap[m.end():]
        self.add(op, a, b, new_gap.encode(), right.lineno, f"{old} -> {new}")

    def visit_Compare(self, node):
        for cop, right in zip(node.ops, node.comparators):
            if isinstance(cop, (ast.In, ast.NotIn)) and isinstance(right, (ast.Tuple, ast.List, ast.Set)):
                self.noswap.add(id(right))         # the order of a membership tuple never matters
        if id(node) not in self.skip:
            operands = [node.left, *node.comparators]
            for i, cop in enumerate(node.ops):
                pair = _CMP[type(cop)]
                old = pair[0] if type(cop) in (ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.Eq, ast.NotEq) else (
                    "is not" if isinstance(cop, ast.IsNot) else "is" if isinstance(cop, ast.Is) else
                    "not in" if isinstance(cop, ast.NotIn) else "in")
                new = pair[1] if old == pair[0] else pair[0]
                self._gap_replace(operands[i], operands[i + 1], old, new, "cmp", "comparison")
        self.generic_visit(node)

    @staticmethod
    def _stringish(n) -> bool:
        return (isinstance(n, ast.JoinedStr) or (isinstance(n, ast.Constant) and isinstance(n.value, (str, bytes)))
                or isinstance(n, (ast.List, ast.Tuple, ast.ListComp)))

    def visit_BinOp(self, node):
        if id(node) not in self.skip and type(node.op) in _ARITH and not (
                self._stringish(node.left) or self._stringish(node.right)):
            old, new = _ARITH[type(node.op)]
            self._gap_replace(node.left, node.right, old, new, "arith", "arithmetic")
        self.generic_visit(node)

    def visit_AugAssign(self, node):
        if id(node) not in self.skip and type(node.op) in _ARITH and not self._stringish(node.value):
            old, new = _ARITH[type(node.op)]
            self._gap_replace(node.target, node.value, old + "=", new + "=", "arith", "arithmetic")
        self.generic_visit(node)

    def visit_UnaryOp(self, node):
        if id(node) not in self.skip and isinstance(node.op, (ast.USub, ast.Not)):
            a, b = self.seg(node)
            inner = self.text(node.operand)
            if isinstance(node.op, ast.USub) and isinstance(node.operand, ast.Constant):
                pass                                 # -1 as a literal: handled by num
            else:
                self.add("neg", a, b, inner if inner[:1] != b" " else inner.lstrip(), node.lineno,
                         "unary operator dropped")
        self.generic_visit(node)

    def visit_Subscript(self, node):
        if id(node) not in self.skip:
            s = node.slice
            neg = isinstance(s, ast.UnaryOp) and isinstance(s.op, ast.USub) and isinstance(s.operand, ast.Constant)
            c = s.operand if neg else s
            if isinstance(c, ast.Constant) and type(c.value) is int:
                k = -c.value if neg else c.value
                new = k - 1 if k < 0 else k + 1
                a, b = self.seg(s)
                self.add("index", a, b, str(new).encode(), node.lineno, f"index {k} -> {new}")
                self._mark(s)
        self.generic_visit(node)

    def visit_Constant(self, node):
        if id(node) not in self.skip and type(node.value) is int:
            a, b = self.seg(node)
            self.add("num", a, b, str(node.value + 1).encode(), node.lineno,
                     f"{node.value} -> {node.value + 1}")

    def visit_ExceptHandler(self, node):
        if isinstance(node.type, ast.Tuple):
            self.noswap.add(id(node.type))         # except (A, B): the order never matters
        self.generic_visit(node)

    def visit_Call(self, node):
        if id(node) not in self.skip:
            f = node.func
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            if name in ("isinstance", "issubclass") and len(node.args) == 2 and isinstance(node.args[1], ast.Tuple):
                self.noswap.add(id(node.args[1]))  # a tuple of types: the order never matters
            if (name in _BOUND_CALLS and len(node.args) >= 2 and not node.keywords
                    and not isinstance(node.args[0], ast.Starred)):
                a, b = self.seg(node)
                self.add("bound", a, b, b"(" + self.text(node.args[0]) + b")", node.lineno,
                         f"{name}(...) -> its first argument")
        self.generic_visit(node)

    def _swap(self, node):
        if id(node) in self.skip or id(node) in self.noswap or len(node.elts) < 2:
            return
        x, y = node.elts[0], node.elts[1]
        if isinstance(x, ast.Starred) or isinstance(y, ast.Starred):
            return
        if all(isinstance(e, ast.Constant) and isinstance(e.value, str) for e in (x, y)):
            return                                   # names/choices: order rarely matters
        tx, ty = self.text(x), self.text(y)
        if tx == ty:
            return
        a, _ = self.seg(x)
        _, b = self.seg(y)
        between = self.src[self.seg(x)[1]:self.seg(y)[0]]
        if b"#" in between:
            return
        self.add("swap", a, b, ty + between + tx, node.lineno, "first two elements swapped")

    def visit_Tuple(self, node):
        self._swap(node)
        self.generic_visit(node)

    def visit_List(self, node):
        self._swap(node)
        self.generic_visit(node)


def python_mutants(root: Path, file: str, operators=None) -> list[Mutant]:
    src = (root / file).read_bytes()
    tree = ast.parse(src, filename=file)
    col = _Collector(src)
    col.visit(tree)
    seen: dict[tuple[str, str], int] = {}
    out = []
    pkg = file.split("/", 1)[0]
    for func, op, a, b, repl, line, what, stmt in col.found:
        if operators and op not in operators:
            continue
        k = seen.get((func, op), 0)
        seen[(func, op)] = k + 1
        out.append(Mutant(f"{file}::{func}::{op}{k}", pkg, file, a, b, repl, line, what,
                          first=min(stmt, src.count(b"\n", 0, a) + 1),
                          last=src.count(b"\n", 0, max(a, b - 1)) + 1))
    return out


def python_files(root: Path, cfg: dict) -> list[str]:
    out = []
    excl = cfg["python"].get("exclude", [])
    for pattern in cfg["python"]["files"]:
        hits = sorted(p.relative_to(root).as_posix() for p in root.glob(pattern) if p.is_file())
        if not hits:
            raise MutationError(f"{CONFIG_NAME}: [python] files entry {pattern!r} matches no file")
        out += [h for h in hits if h not in out and not any(fnmatch.fnmatch(h, e) for e in excl)]
    return out


# ---------------------------------------------------------------- template operators

def template_mutants(root: Path, cfg: dict) -> tuple[list[Mutant], list[str]]:
    out, errors, ids = [], [], set()
    for i, t in enumerate(cfg.get("template", [])):
        where = f"{CONFIG_NAME}: [[template]] #{i + 1}"
        missing = [k for k in ("id", "file", "snippet", "replacement", "reason") if k not in t]
        if missing:
            raise MutationError(f"{where}: missing {', '.join(missing)}")
        if t["id"] in ids:
            raise MutationError(f"{where}: duplicate id {t['id']!r}")
        ids.add(t["id"])
        path = root / t["file"]
        if not path.is_file():
            errors.append(f"{t['id']}: file {t['file']} not found")
            continue
        src = path.read_bytes()
        snip = t["snippet"].encode()
        n = src.count(snip)
        occ = t.get("occurrence")
        if n == 0:
            errors.append(f"{t['id']}: snippet not found in {t['file']}: {t['snippet']!r} (re-anchor it)")
            continue
        if occ is None and n != 1:
            errors.append(f"{t['id']}: snippet occurs {n} times in {t['file']}: add `occurrence`")
            continue
        k = 1 if occ is None else int(occ)
        if not 1 <= k <= n:
            errors.append(f"{t['id']}: occurrence {k} of {n} in {t['file']}")
            continue
        a = -1
        for _ in range(k):
            a = src.index(snip, a + 1)
        out.append(Mutant(f"templates::{t['id']}", "templates", t["file"], a, a + len(snip),
                          t["replacement"].encode(), src[:a].count(b"\n") + 1, t["reason"]))
    return out, errors


# ---------------------------------------------------------------- selection

def _sampled(mid: str, every: int, rotation: int = 0) -> bool:
    """Deterministic 1-in-``every`` sample by a hash of the id: a mutant's membership does not
    change when other code is edited (ids name function, operator and occurrence, not lines).
    ``rotation`` (0 .. every - 1) picks which of the ``every`` disjoint classes is run, so that
    successive recorded runs with rotation 0, 1, ... cover every mutant."""
    return every <= 1 or zlib.crc32(mid.encode()) % every == rotation % every


def changed_files(root: Path, ref: str) -> list[str]:
    """Files changed since the git revision ``ref`` (committed, staged, unstaged, untracked)."""
    r = subprocess.run(["git", "-C", str(root), "diff", "--name-only", ref, "--"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise MutationError(f"--changed {ref}: {r.stderr.strip() or 'not a git revision'}")
    u = subprocess.run(["git", "-C", str(root), "ls-files", "--others", "--exclude-standard"],
                       capture_output=True, text=True)
    return sorted({f for f in r.stdout.split() + u.stdout.split() if f})


def all_mutants(root: Path, cfg: dict, changed=()) -> tuple[list[Mutant], list[str]]:
    """Every mutant; ``sampled`` marks the full run's: the ``[python]`` sample (1 in
    ``sample_every``, class ``rotation``), every mutant of the ``changed`` files, every template
    operator."""
    ops = cfg["python"].get("operators")
    muts = []
    for f in python_files(root, cfg):
        muts += python_mutants(root, f, ops)
    every = int(cfg["python"].get("sample_every", 1))
    rotation = int(cfg["python"].get("rotation", 0))
    if every < 1 or not 0 <= rotation < every:
        raise MutationError(f"{CONFIG_NAME}: [python] needs sample_every >= 1 and "
                            f"0 <= rotation < sample_every, got {every} and {rotation}")
    changed = set(changed)
    for m in muts:
        m.sampled = m.file in changed or _sampled(m.id, every, rotation)
    tm, errors = template_mutants(root, cfg)
    muts += tm
    quick = set(cfg["quick"].get("ids", []))
    by_id = {m.id: m for m in muts}
    for q in quick:
        if q in by_id:
            by_id[q].quick = True
        else:
            errors.append(f"[quick] id {q!r} is not a mutant (re-anchor it)")
    for q, tests in cfg["quick"].get("tests", {}).items():
        if q not in quick:
            errors.append(f"[quick] tests: {q!r} is not in [quick] ids")
        elif not isinstance(tests, list) or not tests or not all(isinstance(t, str) for t in tests):
            errors.append(f"[quick] tests: {q!r} needs a non-empty list of test ids")
        else:
            missing = [t for t in tests if not (root / t.split("::")[0]).exists()]
            if missing:
                errors.append(f"[quick] tests: {q!r}: no such test file {', '.join(missing)}")
    for e in cfg.get("equivalent", []):
        if e.get("id") not in by_id:
            errors.append(f"[[equivalent]] id {e.get('id')!r} is not a mutant (re-anchor or remove it)")
        elif not e.get("reason"):
            errors.append(f"[[equivalent]] {e['id']}: a reason is required")
    return muts, errors


# ---------------------------------------------------------------- running

_SITE = '''\
# written by dev.mutation: import symquad and symquad.codegen from this scratch copy
import importlib.util, sys
_MAP = {{"symquad": {sq!r}, "symquad.codegen": {cg!r}}}
class _ScratchFinder:
    @classmethod
    def find_spec(cls, name, path=None, target=None):
        if name in _MAP:
            return importlib.util.spec_from_file_location(
                name, _MAP[name] + "/__init__.py", submodule_search_locations=[_MAP[name]])
        return None
sys.meta_path.insert(0, _ScratchFinder)
import os
if os.environ.get("SYMQUAD_MUT_COVER_TEST"):
    import _symquad_mut_cover
    _symquad_mut_cover.from_site()
'''


def _repo_files(root: Path) -> list[str]:
    r = subprocess.run(["git", "-C", str(root), "ls-files", "-z", "--cached", "--others",
                        "--exclude-standard"], capture_output=True)
    if r.returncode != 0:
        raise MutationError(f"{root} is not a git checkout: {r.stderr.decode().strip()}")
    return [f for f in r.stdout.decode().split("\0") if f and (root / f).is_file()]


class Scratch:
    """A copy of the repository's files (tracked and untracked, not ignored) in a temp folder."""

    def __init__(self, root: Path, base: Path, n: int, files: list[str]):
        self.root, self.dir = root, base / f"work{n}"
        for f in files:
            dst = self.dir / f
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(root / f, dst)
        site = self.dir / ".mutation_site"
        site.mkdir()
        (site / "sitecustomize.py").write_text(_SITE.format(sq=str(self.dir / "symquad"),
                                                            cg=str(self.dir / "codegen")))
        shutil.copy2(HERE / "cover.py", site / "_symquad_mut_cover.py")
        self.env = dict(os.environ, PYTHONPATH=str(site), PYTHONDONTWRITEBYTECODE="1",
                        XDG_CACHE_HOME=str(base / "cache"), MPLBACKEND="Agg",
                        SYMQUAD_MUT_ROOT=str(self.dir))
        for k in ("SYMQUAD_MUT_COVER_DIR", "SYMQUAD_MUT_COVER_TEST"):
            self.env.pop(k, None)

    def restore(self, file: str, regenerated: bool):
        shutil.copy2(self.root / file, self.dir / file)
        if regenerated:
            fw = self.dir / "firmware_out"
            shutil.rmtree(fw, ignore_errors=True)
            shutil.copytree(self.root / "firmware_out", fw)


def _run(cmd, cwd, env, timeout) -> tuple[str, int, str, float]:
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         start_new_session=True)
    try:
        out, _ = p.communicate(timeout=timeout)
        return "done", p.returncode, out.decode(errors="replace"), time.monotonic() - t0
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, _ = p.communicate()
        return "timeout", -9, out.decode(errors="replace"), time.monotonic() - t0


def pytest_cmd(cfg: dict, tests: list[str]) -> list[str]:
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--no-header",
           "-o", "addopts="]
    for d in cfg["run"].get("deselect", []):
        cmd += ["--deselect", d]
    return cmd + tests


def _entry_files(root: Path, entry: str) -> list[str]:
    """The test files of one ``[tests]`` entry (a folder, a file or a node id)."""
    path = entry.split("::")[0]
    if (root / path).is_dir():
        return sorted(p.relative_to(root).as_posix() for p in (root / path).rglob("test_*.py"))
    return [path]


class CoverMap:
    """Which unmutated test executes which line (see :mod:`dev.mutation.cover`), built lazily
    one test file at a time in an unmutated scratch copy and cached in ``cache`` (one JSON file
    per test file, under a folder named by the tree hash)."""

    def __init__(self, cfg: dict, cache: Path | None, progress=None):
        self.cfg, self.cache, self.progress = cfg, cache, progress
        self.data: dict[str, dict] = {}          # test file -> its map
        self.locks: dict[str, threading.Lock] = {}
        self.lock = threading.Lock()

    def ensure(self, files, sc: "Scratch", timeout: float):
        for f in files:
            with self.lock:
                lk = self.locks.setdefault(f, threading.Lock())
            with lk:
                if f not in self.data:
                    self.data[f] = self._load_or_build(f, sc, timeout)

    def _load_or_build(self, f: str, sc: "Scratch", timeout: float) -> dict:
        # one map per test file and version of it (the folder: the version of everything else)
        name = re.sub(r"[^A-Za-z0-9_.-]+", "_", f) + "-" + _sha((sc.dir / f).read_bytes()) + ".json"
        path = self.cache / name if self.cache else None
        if path is not None and path.is_file():
            return json.loads(path.read_text())
        out = Path(tempfile.mkdtemp(prefix="cover-", dir=sc.dir.parent))
        env = dict(sc.env, SYMQUAD_MUT_COVER_DIR=str(out))
        cmd = [c for c in pytest_cmd(self.cfg, [f]) if c != "-x"] + ["-p", "_symquad_mut_cover"]
        st, rc, log, dt = _run(cmd, sc.dir, env, timeout)
        merged = {"nodes": [], "durations": {}, "failed": [], "lines": {}, "import": {},
                  "seconds": round(dt, 1), "status": st, "rc": rc}
        for p in sorted(out.glob("*.json")):
            d = json.loads(p.read_text())
            if d["nodes"]:
                merged["nodes"], merged["durations"], merged["failed"] = d["nodes"], d["durations"], d["failed"]
            for ctx, fl in d["contexts"].items():
                tgt = merged["lines"].setdefault(ctx, {})
                for file, lines in fl.items():
                    tgt[file] = sorted(set(tgt.get(file, [])) | set(lines))
            for file, lines in d["import"].items():
                merged["import"][file] = sorted(set(merged["import"].get(file, [])) | set(lines))
        shutil.rmtree(out, ignore_errors=True)
        if st != "done" or not merged["nodes"]:
            # no usable map (the run timed out or collected nothing): the file is run whole for
            # every mutant that maps to it, as without selection
            merged["error"] = f"{st}, exit {rc}: " + log.strip()[-1500:]
        if self.progress:
            self.progress(f"coverage {f}: {len(merged['nodes'])} tests in {dt:.1f} s"
                          + (f", failing unmutated: {merged['failed']}" if merged["failed"] else ""))
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            ign = path.parent.parent / ".gitignore"      # the cache is never part of a scratch copy
            if not ign.exists():
                ign.write_text("*\n")
            path.write_text(json.dumps(merged))
        return merged

    def candidates(self, root: Path, entries: list[str]) -> list[str]:
        """The node ids of ``entries`` that pass unmutated, in the entries' order."""
        out, seen = [], set()
        for e in entries:
            for f in _entry_files(root, e):
                d = self.data[f]
                if d.get("error"):
                    if e not in seen:
                        seen.add(e)
                        out.append(e)
                    continue
                bad = set(d["failed"])
                for n in d["nodes"]:
                    if n in seen or n in bad:
                        continue
                    if "::" in e and not (n == e or n.startswith(e + "[") or n.startswith(e + "::")):
                        continue
                    seen.add(n)
                    out.append(n)
        return out

    def select(self, root: Path, entries: list[str], m: Mutant) -> tuple[list[str], str]:
        """The candidates that execute a line of ``m`` and why: ``covered``, ``import`` (in some
        test file its lines run outside any test -- at collection or as module or class body --
        so every candidate of that file is taken: its state is shared by them all) or ``none``."""
        lines = set(range(m.first or m.line, (m.last or m.line) + 1))
        take, shared = set(), False
        for f in {f for e in entries for f in _entry_files(root, e)}:
            d = self.data[f]
            if d.get("error"):
                take.update(e for e in entries if e.split("::")[0] == f or f in _entry_files(root, e))
                shared = True
                continue
            if lines & set(d["import"].get(m.file, ())) or lines & set(d["lines"].get("<collect>", {}).get(m.file, ())):
                take.update(d["nodes"])
                shared = True
                continue
            for node, fl in d["lines"].items():
                if lines & set(fl.get(m.file, ())):
                    take.add(node)
        sel = [n for n in self.candidates(root, entries) if n in take]
        return sel, "import" if shared and sel else "covered" if sel else "none"

    def seconds(self, nodes: list[str]) -> float:
        """The unmutated time of ``nodes`` (a file without a map: its whole traced run)."""
        dur, whole = {}, {}
        for f, d in self.data.items():
            dur.update(d["durations"])
            if d.get("error"):
                whole[f] = d["seconds"]
        return sum(dur.get(n, whole.get(n.split("::")[0], 0.0)) for n in nodes)


def _at(m: Mutant) -> str:
    """Where a mutant is and what it writes: an id whose operator numbering shifted (an operator
    that no longer applies to an earlier node) names another mutant, and its result is stale."""
    return f"{m.start}:{m.end}:{_sha(m.replacement)[:8]}"


class Store:
    """The full run's results, one JSON line per finished mutant (appended at once, the last line
    of an id wins): ``{"id", "key", "tests", "status", ...}``, ``key`` = hash of the mutated
    file, ``tests`` = hash of ``tests/``.  A stored result is reused while its file is unchanged
    (a survivor only while the tests are unchanged too; an error never)."""

    def __init__(self, path: Path):
        self.path, self.rows, self.lock = path, {}, threading.Lock()
        if path.is_file():
            for ln in path.read_text(encoding="utf-8").splitlines():
                if ln.strip():
                    r = json.loads(ln)
                    self.rows[r["id"]] = r

    def get(self, mid: str, key: str, tests: str, at: str | None = None) -> dict | None:
        r = self.rows.get(mid)
        if r is None or r["key"] != key or r["status"] in ("error", "equivalent"):
            return None
        if r.get("selection") == "none":
            return None                            # not covered: the map decides again (no run)
        if at is not None and r.get("at", at) != at:
            return None                            # the id now names another mutant of the file
        if r["status"] == "survived" and r["tests"] != tests:
            return None
        return {k: v for k, v in r.items() if k not in ("id", "key", "tests", "at")}

    def put(self, mid: str, key: str, tests: str, result: dict, at: str | None = None):
        row = {"id": mid, "key": key, "tests": tests, **({"at": at} if at else {}), **result}
        with self.lock:
            self.rows[mid] = row
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open("a", encoding="utf-8") as fh:
                fh.write(json.dumps(row, sort_keys=True) + "\n")


def run_one(m: Mutant, sc: Scratch, cfg: dict, timeout: float, tests: list[str] | None = None,
            regenerate: bool | None = None) -> dict:
    """``regenerate``: None = as [run] regenerate says for the file; False: the tests render the
    templates themselves (the quick set's own tests, [quick] regenerate = false)."""
    target = sc.dir / m.file
    original = target.read_bytes()
    target.write_bytes(m.apply(original))
    regen = regenerates(cfg, m.file) and regenerate is not False
    try:
        if regen:
            st, rc, out, _ = _run([sys.executable, "-m", "symquad.cli", "generate"], sc.dir, sc.env, timeout)
            if st == "timeout":
                return {"status": "timeout", "detail": "symquad generate timed out"}
            if rc != 0:
                return {"status": "killed", "detail": "symquad generate failed: " + out.strip()[-300:]}
        st, rc, out, dt = _run(pytest_cmd(cfg, tests or tests_for(cfg, m.file)), sc.dir, sc.env, timeout)
        if st == "done" and rc == 4 and tests and "found no collectors" in out:
            # a selected node id that the mutant made disappear (a test module that no longer
            # imports, a parametrisation that changed): run the whole files of the selection
            files = list(dict.fromkeys(t.split("::")[0] for t in tests))
            st, rc, out, dt2 = _run(pytest_cmd(cfg, files), sc.dir, sc.env, timeout)
            dt += dt2
        if st == "timeout":
            return {"status": "timeout", "seconds": round(dt, 1)}
        if rc == 0:
            return {"status": "survived", "seconds": round(dt, 1)}
        if rc in (1, 2, 3):
            lines = [ln for ln in out.splitlines() if ln.startswith(("FAILED", "ERROR"))]
            return {"status": "killed", "seconds": round(dt, 1), "detail": (lines or [out.strip()[-200:]])[0]}
        # pytest -x: the first FAILED/ERROR line names the killing test
        return {"status": "error", "detail": f"pytest exit {rc}: {out.strip()[-300:]}"}
    finally:
        sc.restore(m.file, regen)


def run(root: Path, cfg: dict, quick: bool = False, only=None, jobs: int = 1, out_dir: Path | None = None,
        progress=None, keep: bool = False, baseline_runs: bool = True, record: str | None = None,
        changed: str | None = None, select: bool | None = None, store: str | None = None,
        max_seconds: float | None = None, first=(), record_only: bool = False) -> dict:
    """Every mutant of the set (full, ``quick`` or ``only``) in ``jobs`` scratch copies; the
    summary.  A full run writes it to ``record`` (relative to ``root``) as well; ``changed``
    (a git revision) adds every Python mutant of the files changed since it to the full run.

    ``select`` (default: on, except for the quick set): each Python mutant runs only the mapped
    tests that execute its lines (:class:`CoverMap`).  ``store`` (a path relative to ``root``):
    results are read from and appended to it (:class:`Store`), so a run resumes.  ``max_seconds``
    stops starting mutants after that time (the rest is ``pending``); ``first`` (globs) runs the
    matching mutants before the others; ``record_only`` runs nothing and summarises the store."""
    changed_list = changed_files(root, changed) if changed else []
    muts, errors = all_mutants(root, cfg, changed_list)
    if errors:
        raise MutationError("; ".join(errors))
    if only:
        unknown = [o for o in only if not any(fnmatch.fnmatch(m.id, o) for m in muts)]
        if unknown:
            raise MutationError(f"no mutant matches {', '.join(unknown)}")
        muts = [m for m in muts if any(fnmatch.fnmatch(m.id, o) for o in only)]
    elif quick:
        muts = [m for m in muts if m.quick]
    else:
        enumerated = _count(muts)
        muts = [m for m in muts if m.sampled]
    if select is None:
        select = not quick
    equivalent = {e["id"]: e["reason"] for e in cfg.get("equivalent", [])}
    results: dict[str, dict] = {m.id: {"status": "equivalent", "detail": equivalent[m.id]}
                                for m in muts if m.id in equivalent}
    files = _repo_files(root)
    st_obj = Store(root / store) if store else None
    keys = {f: _sha((root / f).read_bytes()) for f in {m.file for m in muts}}
    tests_key = tree_hash(root, files, ("tests/",))
    todo = []
    for m in muts:
        if m.id in equivalent:
            continue
        r = st_obj.get(m.id, keys[m.file], tests_key, _at(m)) if st_obj else None
        if r is not None:
            results[m.id] = {**r, "stored": True}
        else:
            todo.append(m)
    if first:
        todo.sort(key=lambda m: next((i for i, g in enumerate(first) if fnmatch.fnmatch(m.id, g)), len(first)))
    if record_only:
        for m in todo:
            results[m.id] = {"status": "pending"}
        todo = []
    t_start = time.monotonic()
    base = Path(tempfile.mkdtemp(prefix="symquad-mutation-"))
    rcfg = cfg["run"]
    cover = None
    skipped = True
    try:
        jobs = max(1, min(jobs, len(todo) or 1))
        scratches = [Scratch(root, base, i, files) for i in range(jobs)] if todo else []
        if select and todo:
            # the maps stay valid while the code and the tests' shared files are unchanged
            shared = [f for f in files if not re.match(r"tests/(.*/)?test_[^/]*\.py$", f)]
            cache = root / rcfg.get("cache", "dev/mutation/.cache") / f"cover-{tree_hash(root, shared)}"
            cover = CoverMap(cfg, cache, progress)
        free = list(scratches)
        lock = threading.Lock()
        sets = sorted({tuple(tests_for(cfg, m.file)) for m in todo})
        cover_timeout = float(rcfg.get("cover_timeout", 3600))
        fixed = float(rcfg.get("no_baseline_timeout", 300))
        quick_tests = {k: list(v) for k, v in cfg["quick"].get("tests", {}).items()}

        def baseline(tests: tuple):
            with lock:
                sc = free.pop()
            try:
                st, rc, out, dt = _run(pytest_cmd(cfg, list(tests)), sc.dir, sc.env,
                                       float(rcfg.get("baseline_timeout", 900)))
            finally:
                with lock:
                    free.append(sc)
            if st != "done" or rc != 0:
                raise MutationError(f"the unmutated tests fail ({' '.join(tests)}): fix them first\n"
                                    + out.strip()[-1500:])
            if progress:
                progress(f"baseline {' '.join(tests)}: {dt:.1f} s")
            return tests, max(float(rcfg.get("min_timeout", 60)), float(rcfg.get("timeout_factor", 3)) * dt)

        def timeout_of(seconds: float) -> float:
            return max(float(rcfg.get("min_timeout", 60)), float(rcfg.get("timeout_factor", 3)) * seconds)

        def work(m: Mutant):
            if max_seconds is not None and time.monotonic() - t_start > max_seconds:
                return m, {"status": "pending"}
            with lock:
                sc = free.pop()
            try:
                entries = tests_for(cfg, m.file)
                if cover is None:
                    # the quick set: a mutant's own tests ([quick] tests) when it has them
                    own = quick_tests.get(m.id) if quick else None
                    r = run_one(m, sc, cfg, timeouts[tuple(entries)], own,
                                False if own and not cfg["quick"].get("regenerate", True) else None)
                else:
                    cover.ensure(sorted({f for e in entries for f in _entry_files(root, e)}), sc, cover_timeout)
                    if m.package == "templates":
                        sel, why = cover.candidates(root, entries), "template"
                    else:
                        sel, why = cover.select(root, entries, m)
                    if not sel:
                        r = {"status": "survived", "seconds": 0.0, "selected": 0, "selection": why,
                             "detail": f"no mapped test executes lines {m.first}-{m.last} (coverage map)"}
                    else:
                        whole = sel == cover.candidates(root, entries)
                        t = timeout_of(cover.seconds(sel)) + (fixed if regenerates(cfg, m.file) else 0)
                        r = run_one(m, sc, cfg, t, None if whole else sel)
                        r.update(selected=len(sel), selection=why)
            finally:
                with lock:
                    free.append(sc)
            if st_obj is not None and r["status"] != "error":
                st_obj.put(m.id, keys[m.file], tests_key, r, _at(m))
            if progress:
                if r["status"] == "error":
                    progress(f"error {m.id}: {r.get('detail', '')[-400:]}")
                progress(f"{r['status']:9s} {m.id}  ({m.reason}) {r.get('seconds', '')}"
                         f"{' [' + str(r.get('selected')) + ' tests, ' + r.get('selection', '') + ']' if 'selection' in r else ''}")
            return m, r

        with concurrent.futures.ThreadPoolExecutor(jobs) as ex:
            skipped = not baseline_runs or (quick and not cfg["quick"].get("baseline", True))
            if cover is not None:
                timeouts = {}
            elif skipped:
                timeouts = {s: fixed for s in sets}
            else:
                timeouts = dict(ex.map(baseline, sets))
            for m, r in ex.map(work, todo):
                results[m.id] = r
        if skipped and cover is None and todo:
            _check_killers(cfg, scratches[0], todo, results, progress)
    finally:
        if not keep:
            shutil.rmtree(base, ignore_errors=True)
    summary = summarise(muts, results)
    if not (only or quick):
        summary["enumerated"] = enumerated
        summary["rotation"] = int(cfg["python"].get("rotation", 0))
        summary["changed"] = sorted({m.file for m in muts if m.file in changed_list})
    summary["seconds"] = round(time.monotonic() - t_start, 1)
    if st_obj is not None:
        summary["seconds_stored"] = round(sum(float(results[m.id].get("seconds", 0) or 0) for m in muts
                                              if m.id in results), 1)
    summary["set"] = "only" if only else "quick" if quick else "full"
    summary["jobs"] = jobs
    summary["baseline"] = baseline_runs
    summary["selection"] = bool(select)
    if out_dir is not None:
        write_report(root, out_dir, muts, results, summary)
    if summary["set"] == "full" and record is not None:
        write_record(root / record, summary, cfg)
    return summary


RECORD_KEYS = ("mutants", "killed", "survived", "equivalent", "timeout", "errors", "pending", "score",
               "packages", "files", "survivors", "not_covered", "seconds", "seconds_stored", "jobs",
               "baseline", "selection", "enumerated", "rotation", "changed")


def write_record(path: Path, summary: dict, cfg: dict) -> None:
    """The full run's summary as the repository records it (``[score] record``): the README's
    mutation section is rendered from it (``python -m dev.report --only mutation``) and the tests
    check that ``[score] full`` does not exceed its score."""
    rec = {k: summary[k] for k in RECORD_KEYS if k in summary}
    rec["sample_every"] = cfg.get("python", {}).get("sample_every")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rec, indent=1, sort_keys=True) + "\n", encoding="utf-8")


def _count(muts) -> dict:
    c: dict[str, int] = {}
    for m in muts:
        c[m.package] = c.get(m.package, 0) + 1
    return c


def _check_killers(cfg: dict, sc: Scratch, todo, results: dict, progress=None):
    """Without baselines: the tests that killed mutants are run once unmutated; a mutant whose
    killing test also fails without it is an error (a false kill), not a kill."""
    killer = {}
    for m in todo:
        d = results[m.id].get("detail", "")
        if results[m.id]["status"] == "killed" and d.startswith(("FAILED ", "ERROR ")):
            killer[m.id] = d.split()[1]
    ids = sorted(set(killer.values()))
    if not ids:
        return
    st, rc, out, dt = _run([c for c in pytest_cmd(cfg, ids) if c != "-x"], sc.dir, sc.env,
                           float(cfg["run"].get("baseline_timeout", 900)))
    cmd_ok = st == "done"
    bad = {ln.split()[1] for ln in out.splitlines() if ln.startswith(("FAILED ", "ERROR "))}
    if progress:
        progress(f"killing tests run unmutated: {len(ids)} in {dt:.1f} s, failing: {sorted(bad) or 'none'}")
    for mid, t in killer.items():
        if not cmd_ok or t in bad:
            results[mid] = {"status": "error", "detail": f"killed by {t}, which fails unmutated too"}


def summarise(muts: list[Mutant], results: dict) -> dict:
    def count(ms):
        c = {k: 0 for k in ("mutants", "killed", "survived", "equivalent", "timeout", "errors", "pending")}
        for m in ms:
            c["mutants"] += 1
            s = results[m.id]["status"]
            c[{"error": "errors"}.get(s, s)] += 1
        # the score of what has run: a pending mutant (not run yet) counts in neither part
        live = c["mutants"] - c["equivalent"] - c["pending"]
        c["score"] = round((c["killed"] + c["timeout"]) / live, 4) if live else 1.0
        return c
    out = count(muts)
    out["packages"] = {p: count([m for m in muts if m.package == p])
                       for p in sorted({m.package for m in muts})}
    out["files"] = {f: count([m for m in muts if m.file == f]) for f in sorted({m.file for m in muts})}
    out["survivors"] = [m.id for m in muts if results[m.id]["status"] == "survived"]
    out["not_covered"] = [m.id for m in muts if results[m.id].get("selection") == "none"]
    return out


def write_report(root: Path, out_dir: Path, muts, results, summary):
    out_dir.mkdir(parents=True, exist_ok=True)
    sv = out_dir / "survivors"
    shutil.rmtree(sv, ignore_errors=True)
    sv.mkdir()
    for m in muts:
        if results[m.id]["status"] in ("survived", "error"):
            name = re.sub(r"[^A-Za-z0-9_.-]+", "_", m.id) + ".diff"
            (sv / name).write_text(f"# {m.id}: {m.reason} ({results[m.id]['status']})\n" + m.diff(root))
    detail = [{"id": m.id, "file": m.file, "line": m.line, "reason": m.reason, **results[m.id]} for m in muts]
    (out_dir / "results.json").write_text(json.dumps({"summary": summary, "mutants": detail}, indent=1) + "\n")


# ---------------------------------------------------------------- command line

def add_arguments(p: argparse.ArgumentParser):
    p.add_argument("--quick", action="store_true",
                   help="only the reduced set of mutation.toml [quick] (CI); exit 1 below its recorded score")
    p.add_argument("--only", action="append", metavar="ID",
                   help="only the mutants whose id matches this glob (repeatable)")
    p.add_argument("--list", action="store_true", help="list the mutants (id, line, reason) and exit")
    p.add_argument("--json", action="store_true", help="print only the JSON summary")
    p.add_argument("--out", metavar="DIR", default="mutation-out",
                   help="folder for results.json and survivors/*.diff")
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="mutants run at once (scratch copies)")
    p.add_argument("--keep", action="store_true", help="keep the scratch copies (their path is printed)")
    p.add_argument("--changed", metavar="REV",
                   help="the full run also takes every Python mutant of the files changed since "
                        "this git revision (e.g. main), besides the [python] sample")
    p.add_argument("--no-select", action="store_true",
                   help="run every mapped test for each mutant instead of the tests that execute its lines")
    p.add_argument("--fresh", action="store_true",
                   help="the full run ignores the stored results ([run] store) and runs every mutant again")
    p.add_argument("--max-seconds", type=float, metavar="S",
                   help="start no mutant after S seconds: the rest stays pending for the next run")
    p.add_argument("--first", action="append", metavar="GLOB", default=[],
                   help="run the mutants whose id matches this glob first (repeatable, in order)")
    p.add_argument("--record-only", action="store_true",
                   help="run nothing: write the record of the full run from the stored results")
    p.add_argument("--no-baseline", action="store_true",
                   help="skip the unmutated run of each test set (when the suite has just passed); "
                        "every mutant then gets [run] no_baseline_timeout seconds")


def command(args) -> int:
    try:
        root = find_root()
        cfg = load_config(root)
        if args.list:
            muts, errors = all_mutants(root, cfg, changed_files(root, args.changed) if args.changed else ())
            eq = {e["id"] for e in cfg.get("equivalent", [])}
            for m in muts:
                if (not args.quick or m.quick) and (not args.only or any(fnmatch.fnmatch(m.id, o) for o in args.only)):
                    flag = ("E" if m.id in eq else "-") + ("Q" if m.quick else "-") + ("S" if m.sampled else "-")
                    print(f"{flag} {m.id}  {m.file}:{m.line}  {m.reason}")
            print(json.dumps({"enumerated": _count(muts), "full_run": _count([m for m in muts if m.sampled]),
                              "quick": _count([m for m in muts if m.quick])}))
            for e in errors:
                print(f"python -m dev.mutation: error: {e}", file=sys.stderr)
            return 2 if errors else 0
        log = None if args.json else (lambda s: print(s, file=sys.stderr, flush=True))
        out = Path(args.out)
        full = not (args.quick or args.only)
        store = cfg["run"].get("store") if full and not args.fresh else None
        if args.fresh and full and cfg["run"].get("store"):
            (root / cfg["run"]["store"]).unlink(missing_ok=True)
            store = cfg["run"]["store"]
        summary = run(root, cfg, quick=args.quick, only=args.only, jobs=args.jobs,
                      out_dir=out if out.is_absolute() else Path.cwd() / out, progress=log, keep=args.keep,
                      baseline_runs=not args.no_baseline, record=cfg.get("score", {}).get("record"),
                      changed=args.changed, select=False if args.no_select else None, store=store,
                      max_seconds=args.max_seconds, first=args.first, record_only=args.record_only)
    except MutationError as exc:
        print(f"python -m dev.mutation: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary if args.json else {k: summary[k] for k in
                     ("mutants", "killed", "survived", "equivalent", "timeout", "errors", "pending", "score",
                      "packages", "enumerated", "seconds", "set") if k in summary}))
    if summary["errors"]:
        return 2
    if summary.get("pending"):
        print(f"python -m dev.mutation: {summary['pending']} of {summary['mutants']} mutants pending "
              "(run it again to continue)", file=sys.stderr)
        return 0
    recorded = (None if args.only else cfg["quick"].get("score") if args.quick
                else cfg.get("score", {}).get("full"))
    if recorded is not None and summary["score"] < float(recorded):
        print(f"python -m dev.mutation: score {summary['score']:.4f} is below the recorded {float(recorded):.4f} "
              f"({CONFIG_NAME}); survivors: {', '.join(summary['survivors'])}", file=sys.stderr)
        return 1
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dev.mutation", description=__doc__.split("\n\n")[0])
    add_arguments(ap)
    return command(ap.parse_args(argv))

