"""Carry a branch's README edits into the guide pages the README's text moved to (a merge aid).

The long README was split into docs/guides/*.md (the text moved as it was, headings ``###``
promoted to ``##`` where a chunk began with one).  A branch that forked before the split and
edited README.md conflicts with the short README; this script replays that branch's README
edits onto the guides instead::

    python docs/tools/readme_hunks.py BRANCH            # edits the guides of the work tree
    python docs/tools/readme_hunks.py BRANCH --dry-run  # where each hunk would go

Each hunk (difflib, README at the merge base -> README on BRANCH) is placed where its old lines,
with as much unchanged context as needed to be unique, appear in exactly one guide page;
hunks it cannot place are printed (exit 1) for a hand edit.  A new report section arrives with
its markers; give it ``page=`` in dev/report/__init__.py SECTIONS (``python -m dev.report`` says which).
"""
from __future__ import annotations

import argparse
import difflib
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
GUIDES = sorted((ROOT / "docs" / "guides").glob("*.md"))


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], check=True, capture_output=True, text=True).stdout


def _key(line: str) -> str:
    return line.lstrip("#").strip() if line.startswith("#") else line.rstrip()


def _find(pages: dict[Path, list[str]], seq: list[str]) -> list[tuple[Path, int]]:
    want = [_key(l) for l in seq]
    hits = []
    for path, lines in pages.items():
        keys = [_key(l) for l in lines]
        for i in range(len(keys) - len(want) + 1):
            if keys[i:i + len(want)] == want:
                hits.append((path, i))
    return hits


def place(pages, old: list[str], i1: int, i2: int, new: list[str]):
    """(page, start, end) in that page's lines for base lines [i1, i2), or None."""
    for ctx in range(0, 8):
        before, after = old[max(0, i1 - ctx):i1], old[i2:i2 + ctx]
        seq = before + old[i1:i2] + after
        if not seq or (i1 == i2 and not (before and after) and ctx < 7):
            continue
        hits = _find(pages, seq)
        if len(hits) == 1:
            path, at = hits[0]
            return path, at + len(before), at + len(before) + (i2 - i1)
        if not hits and ctx > 0:
            break
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("branch")
    ap.add_argument("--base", help="the README's base commit (default: the merge base of HEAD and BRANCH)")
    ap.add_argument("--dry-run", action="store_true")
    a = ap.parse_args(argv)
    base = a.base or _git("merge-base", "HEAD", a.branch).strip()
    old = _git("show", f"{base}:README.md").splitlines()
    new = _git("show", f"{a.branch}:README.md").splitlines()
    pages = {p: p.read_text(encoding="utf-8").splitlines() for p in GUIDES}
    edits, lost = [], []
    for tag, i1, i2, j1, j2 in difflib.SequenceMatcher(None, old, new, autojunk=False).get_opcodes():
        if tag == "equal":
            continue
        where = place(pages, old, i1, i2, new[j1:j2])
        if where is None:
            lost.append((i1, i2, new[j1:j2]))
        else:
            edits.append((where, new[j1:j2]))
    # apply bottom-up per page so earlier offsets hold
    for (path, s, e), repl in sorted(edits, key=lambda x: (x[0][0], -x[0][1])):
        print(f"{path.relative_to(ROOT)}:{s + 1}: {e - s} line(s) -> {len(repl)}")
        pages[path][s:e] = repl
    if not a.dry_run:
        for path, lines in pages.items():
            text = "\n".join(lines) + "\n"
            if text != path.read_text(encoding="utf-8"):
                path.write_text(text, encoding="utf-8")
    for i1, i2, repl in lost:
        print(f"not placed: README lines {i1 + 1}-{i2} at the base -> {len(repl)} line(s):", file=sys.stderr)
        for line in repl[:12]:
            print(f"    + {line}", file=sys.stderr)
    return 1 if lost else 0


if __name__ == "__main__":
    sys.exit(main())
