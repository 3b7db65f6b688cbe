"""The wheel's contents follow the folders: every package and every file the tools read at run
time is listed in pyproject.toml (CI also installs the built wheel outside the clone:
.ci/wheel-check)."""
import fnmatch
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONF = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _folder(pkg: str) -> Path:
    for name, d in sorted(CONF["package-dir"].items(), key=lambda kv: -len(kv[0])):
        if pkg == name or pkg.startswith(name + "."):
            return ROOT / d / Path(*pkg[len(name):].lstrip(".").split(".") if pkg != name else ())
    return ROOT / Path(*pkg.split("."))


def test_every_python_package_is_listed():
    listed = set(CONF["packages"])
    found = {"symquad." + ".".join(p.parent.relative_to(ROOT / "symquad").parts)
             if p.parent != ROOT / "symquad" else "symquad"
             for p in (ROOT / "symquad").rglob("__init__.py")}
    found |= {"symquad.codegen" + "".join("." + x for x in p.parent.relative_to(ROOT / "codegen").parts)
              for p in (ROOT / "codegen").rglob("__init__.py")}
    assert listed == found
    for pkg in listed:
        assert (_folder(pkg) / "__init__.py").is_file(), pkg


def test_every_data_file_is_package_data():
    data = CONF["package-data"]
    for pkg, root in (("symquad", ROOT / "symquad"), ("symquad.codegen", ROOT / "codegen")):
        for f in root.rglob("*"):
            if not f.is_file() or f.suffix in (".py", ".pyc") or "__pycache__" in f.parts:
                continue
            rel = f.relative_to(root).as_posix()
            assert any(fnmatch.fnmatch(rel, pat) for pat in data[pkg]), f"{pkg}: {rel} is not package data"


def test_no_generic_top_level_module():
    assert "codegen" not in CONF["packages"]
    assert CONF["package-dir"] == {"symquad.codegen": "codegen"}


def test_the_development_tools_are_not_in_the_package():
    """Issue 26: mutation testing is a development tool (dev/mutation/, `python -m dev.mutation`):
    no package module, no packaged configuration, no CLI command of the installed tool."""
    assert not (ROOT / "symquad" / "mutation.py").exists() and not (ROOT / "mutation.toml").exists()
    assert (ROOT / "dev" / "mutation" / "__init__.py").is_file()
    assert (ROOT / "dev" / "mutation" / "mutation.toml").is_file()
    assert not any(p == "dev" or p.startswith("dev.") for p in CONF["packages"])
    from symquad import cli
    sub = next(a for a in cli.build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    assert "mutate" not in sub.choices


def test_the_report_generator_is_a_development_tool():
    """Issue 26: the generator of the README's and the guides' figures rewrites the repository's
    pages, so it lives in dev/report/ (`python -m dev.report`), not in the package or its CLI."""
    assert not (ROOT / "symquad" / "report.py").exists()
    assert (ROOT / "dev" / "report" / "__init__.py").is_file()
    assert (ROOT / "dev" / "report" / "__main__.py").is_file()
    from symquad import cli
    sub = next(a for a in cli.build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    assert "report" not in sub.choices
    assert r"^symquad/report\.py$" in (ROOT / ".ci" / "wheel-check").read_text()   # refused in the wheel
