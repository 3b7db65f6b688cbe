"""The runnable blocks of the documentation (README.md and docs/**/*.md), and how to run one.

A fenced block is runnable when the line before its opening fence is ``<!-- runnable -->``
(``<!-- runnable slow -->``: only in the slow test).  Per language:

* ``sh``/``bash``: the block is one ``bash -euo pipefail`` script; it must exit 0.
* ``console``: ``$ command`` lines, each followed by the output it states; each command runs in
  bash and must exit 0, and its stated output (if any) must match what it printed, stdout and
  stderr together (blank lines ignored, whitespace runs equal; a ``...`` line stands for any lines,
  ``...`` within a line for any text of that line).
* ``python``: ``>>>`` examples are run by doctest (ELLIPSIS, NORMALIZE_WHITESPACE); a block without
  them runs as a script and must exit 0.

The blocks of one page run in order in one temporary folder (a later block may use a file an
earlier one wrote), against the installed package (``symquad`` and ``python`` on the PATH are
those of the interpreter running the tests).
"""
from __future__ import annotations

import dataclasses
import doctest
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MARKER = re.compile(r"^<!-- runnable( slow)? -->\s*$")
FENCE = re.compile(r"^(```+)\s*([A-Za-z0-9_+-]*)\s*$")
LANGS = {"sh", "bash", "console", "python"}
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


@dataclasses.dataclass(frozen=True)
class Block:
    page: str          # from the repository root
    line: int          # of the opening fence, 1-based
    lang: str
    text: str
    slow: bool

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}"


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def blocks(path: Path) -> list[Block]:
    """The runnable blocks of one page, in order; a marker not followed by a fence of a known
    language is an error (a block meant to run that would silently not)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    rel = path.relative_to(ROOT).as_posix()
    out = []
    for i, line in enumerate(lines):
        m = MARKER.match(line)
        if not m:
            continue
        f = FENCE.match(lines[i + 1]) if i + 1 < len(lines) else None
        if not f or f.group(2) not in LANGS:
            raise ValueError(f"{rel}:{i + 1}: a runnable marker must precede a ```sh, ```bash, "
                             "```console or ```python block")
        end = next((j for j in range(i + 2, len(lines)) if lines[j].strip() == f.group(1)), None)
        if end is None:
            raise ValueError(f"{rel}:{i + 2}: unclosed block")
        out.append(Block(rel, i + 2, f.group(2), "\n".join(lines[i + 2:end]) + "\n", bool(m.group(1))))
    return out


def env() -> dict:
    e = dict(os.environ)
    e["PATH"] = str(Path(sys.executable).parent) + os.pathsep + e.get("PATH", "")
    e["MPLBACKEND"] = "Agg"
    e.pop("PYTHONPATH", None)
    return e


def _sh(cmd: str, cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-euo", "pipefail", "-c", cmd], cwd=cwd, env=env(), text=True,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=timeout)


def _norm(line: str) -> str:
    return " ".join(line.split())


def _mismatch(want: str, got: str) -> str | None:
    """None when got shows the stated lines: blank lines ignored, whitespace runs equal, a
    ``...`` line any number of lines, ``...`` within a line any text of that line."""
    pieces = []
    for line in (_norm(l) for l in want.splitlines() if l.strip()):
        if line == "...":
            pieces.append(r"(?:[^\n]*\n)*?")
        else:
            pieces.append("[^\n]*?".join(re.escape(x) for x in line.split("...")) + r"\n")
    text = "".join(_norm(l) + "\n" for l in got.splitlines() if l.strip())
    if re.fullmatch("".join(pieces), text):
        return None
    return f"Expected:\n{want}Got:\n{got[-4000:]}"


def console_steps(text: str) -> list[tuple[str, str]]:
    """(command, stated output) per ``$`` line of a console block."""
    steps: list[tuple[str, list[str]]] = []
    for line in text.splitlines():
        if line.startswith("$ "):
            steps.append((line[2:], []))
        elif steps:
            steps[-1][1].append(line)
        elif line.strip():
            raise ValueError(f"console block: output before the first '$ ' command: {line!r}")
    return [(c, "\n".join(w).strip("\n") + "\n" if any(x.strip() for x in w) else "") for c, w in steps]


def run(block: Block, cwd: Path, timeout: float = 900) -> None:
    """Run one block in cwd; AssertionError naming the page, line and command on a failure."""
    where = f"{block.id} ({block.lang})"
    if block.lang in ("sh", "bash"):
        r = _sh(block.text, cwd, timeout)
        assert r.returncode == 0, f"{where}: exit {r.returncode}\n{r.stdout[-4000:]}"
    elif block.lang == "console":
        for cmd, want in console_steps(block.text):
            r = _sh(cmd, cwd, timeout)
            assert r.returncode == 0, f"{where}: `{cmd}` exit {r.returncode}\n{r.stdout[-4000:]}"
            if want:
                diff = _mismatch(want, r.stdout)
                assert diff is None, f"{where}: `{cmd}` no longer prints what the page states:\n{diff}"
    elif block.lang == "python":
        script = cwd / f"_block_{block.line}.py"
        if ">>>" in block.text:
            script = script.with_suffix(".txt")
            script.write_text(block.text, encoding="utf-8")
            cmd = [sys.executable, "-m", "doctest", "-o", "ELLIPSIS", "-o", "NORMALIZE_WHITESPACE", script.name]
        else:
            script.write_text(block.text, encoding="utf-8")
            cmd = [sys.executable, script.name]
        r = subprocess.run(cmd, cwd=cwd, env=env(), text=True, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, timeout=timeout)
        assert r.returncode == 0, f"{where}: exit {r.returncode}\n{r.stdout[-4000:]}"
    else:   # pragma: no cover - blocks() refuses it
        raise ValueError(block.lang)
