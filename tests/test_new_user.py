"""What a new user hit (issue 28): each test holds one defect that was found by using symquad
as documented, from a wheel, as a firmware engineer, a researcher and a student.

Every command-line case asserts the promised one-line error (exit 2, no traceback, the option
and the value named) and that the work did not start."""
from __future__ import annotations

import ast
import inspect
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import symquad
from symquad import cli, options, params
from symquad.codegen import generate

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
PYTHON_API = (ROOT / "docs/guides/python-api.md").read_text(encoding="utf-8")   # the API guide


def run_cli(capsys, *argv):
    try:
        rc = cli.main(list(argv))
    except SystemExit as exc:          # argparse's own errors
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(rc, out, err, *needles):
    assert rc == 2, (rc, out, err)
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert "error:" in err, err
    for n in needles:
        assert n in err, (n, err)


def refuse_work(monkeypatch, module, name):
    """Make ``module.name`` (the work a command does) fail the test if it is reached."""
    def reached(*a, **k):
        raise AssertionError(f"{module.__name__}.{name} ran: the check came after the work")
    monkeypatch.setattr(module, name, reached)


# -------------------------------------------------------------- 1. documented Python API
def _docstring_example() -> str:
    doc = symquad.__doc__
    block = doc.split("::", 1)[1].split("\n\n", 2)[1]
    return textwrap.dedent(block)


def test_the_package_docstring_example_runs_as_written(tmp_path, monkeypatch):
    """Was: ``symquad.check()`` raised TypeError ('module' object is not callable).  Every
    line of help(symquad)'s example, run as written (in an empty folder: it generates)."""
    code = _docstring_example()
    assert "symquad.check()" in code and "symquad.generate(" in code
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    for node in ast.parse(code).body:         # statement by statement, keeping each value
        src = ast.unparse(node)
        if isinstance(node, ast.Expr):
            ns["_"] = eval(compile(ast.Expression(node.value), "<doc>", "eval"), ns)
        else:
            exec(compile(ast.Module([node], []), "<doc>", "exec"), ns)
        if "symquad.check()" in src:
            verdicts = ns["_"]
    assert generate.stale_files(tmp_path / "firmware_out") == []
    assert ns["r"].metrics()["axes"]["roll"]["settle_s"] < 3.0
    statuses = {v.id: v.status for v in verdicts}
    assert len(statuses) > 200 and statuses["3.14"] == "erratum" and "fail" not in statuses.values()


def test_check_takes_only_and_a_transcription():
    vs = symquad.check(only=["3.14", "5.30"])
    assert [(v.id, v.status) for v in vs] == [("3.14", "erratum"), ("5.30", "erratum")]
    assert vs[0].corrected == "Eq(Omega, -Omega1 + Omega2 - Omega3 + Omega4)"


def test_every_entry_point_of_the_readme_is_callable_as_documented(P):
    """The guide's 'Python API' (docs/guides/python-api.md): each documented call, with the
    documented arguments."""
    from symquad import attitude, closedloop, laws, models, ops, sim
    api = PYTHON_API.split("## Python API", 1)[1].split("\n## ", 1)[0]
    for name in ("symquad.params.load(path=None)", "symquad.sim.simulate(params, x0, rotor_speeds, duration",
                 "symquad.laws.build_step(law, params, gains)", "symquad.closedloop.run(law, scenario, duration",
                 "symquad.compiled.load(law, params=", "symquad.check(only=None, printed=None)",
                 "symquad.generate(out_dir"):
        assert name in api, name
    assert params.load(path=None).b == pytest.approx(P.b)
    R = np.asarray(attitude.euler_to_rotation(0.1, 0.2, 0.3), float)
    assert np.allclose(R @ R.T, np.eye(3))
    import sympy
    Rs = attitude.euler_to_rotation(*sympy.symbols("a b c"), ops=ops.SYMPY)
    assert sympy.simplify(Rs.subs({"a": 0.1, "b": 0.2, "c": 0.3}).evalf() - sympy.Matrix(R)).norm() < 1e-12
    for f, kw in ((models.newton_euler_quat, dict(inputs="rotor", rotor_dynamics=False)),
                  (models.newton_euler_quat, dict(inputs="wrench")), (models.newton_euler_euler, {}),
                  (models.euler_lagrange, dict(form="exact")), (models.euler_lagrange, dict(form="thesis"))):
        assert f(P, **kw) is not None
    # sim.simulate: rotor_speeds is a function (t, x) -> Omega, as the README now says
    assert "`rotor_speeds` is a function `(t, x) -> Ω`" in api
    x0 = sim.initial_state((0.0, 0.0, 0.0))
    tr = sim.simulate(P, x0, lambda t, x: np.full(4, P.omega_hover), 0.01, dt=1e-3)
    assert np.allclose(np.asarray(tr.x)[-1][:3] if hasattr(tr, "x") else 0.0, 0.0, atol=1e-6)
    step = laws.build_step("bs_quat", P, laws.load_gains())
    assert [step.name_out(i) for i in range(step.n_out())] == ["omega_cmd", "state_next", "tau", "n_sat"]
    assert inspect.signature(closedloop.run).parameters["rate_hz"]
    with pytest.raises(ValueError, match="shorter than one step"):
        sim.simulate(P, x0, lambda t, x: np.zeros(4), 1e-4, dt=1e-3)


# -------------------------------------------------------------- 2. extras checked up front
def _blocked(*modules) -> str:
    return "import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in modules)


@pytest.mark.parametrize("argv,blocked,extra", [
    (["simulate", "--controller", "bs_quat", "--plot", "{tmp}/s.png"], ("matplotlib",), "plot"),
    (["sweep", "--controller", "bs_quat", "--n", "2", "--workers", "0", "--plot", "{tmp}/s.png"],
     ("matplotlib",), "plot"),
    (["sweep", "--controller", "bs_quat", "--n", "2", "--workers", "0", "--out", "{tmp}/r.parquet"],
     ("pyarrow",), "sweep"),
])
def test_a_missing_extra_is_refused_before_the_run(tmp_path, argv, blocked, extra):
    """Was: simulate --plot without matplotlib ran the whole simulation and then printed a
    ModuleNotFoundError traceback (exit 1, metrics lost)."""
    code = (_blocked(*blocked) + "from symquad import cli, closedloop, sweep\n"
            "def reached(*a, **k): raise SystemExit('the run started')\n"
            "closedloop.run = sweep.run = sweep.simulate_compiled = reached\n"
            f"sys.exit(cli.main({[a.format(tmp=tmp_path) for a in argv]!r}))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == "", (r.stdout, r.stderr)
    assert r.stderr.count("\n") == 1 and f"pip install 'symquad[{extra}]'" in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_readme_tells_pip_users_about_the_extras():
    for extra in ("plot", "sweep"):
        assert f"pip install 'symquad[{extra}]'" in README, extra
    import tomllib
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for extra, modules in options.EXTRAS.items():   # the checks name real extras
        assert extra in declared
        assert all(any(m in dep.replace("dask[distributed]", "dask distributed") for dep in declared[extra])
                   for m in modules), (extra, modules)


# -------------------------------------------------------------- 3. durations bounded
@pytest.mark.parametrize("cmd", ["simulate", "sweep"])
@pytest.mark.parametrize("value,needle", [("inf", "outside (0, 600]"), ("1e9", "outside (0, 600]"),
                                          ("nan", "outside (0, 600]"), ("0", "outside (0, 600]")])
def test_durations_are_bounded_in_every_command(capsys, monkeypatch, cmd, value, needle):
    """Was: sweep --duration inf -> OverflowError traceback, 1e9 -> 'Unable to allocate 8.73 TiB'."""
    from symquad import closedloop, sweep
    refuse_work(monkeypatch, sweep, "run")
    refuse_work(monkeypatch, closedloop, "run")
    extra = ["--n", "2", "--workers", "0"] if cmd == "sweep" else []
    rc, out, err = run_cli(capsys, cmd, "--controller", "bs_quat", *extra, "--duration", value)
    one_line_error(rc, out, err, "--duration", value, needle)


@pytest.mark.parametrize("cmd", ["simulate", "sweep"])
def test_a_duration_under_one_control_period_is_refused(capsys, monkeypatch, cmd):
    """Was: simulate --duration 0.001 ended in 'zero-size array to reduction operation maximum'
    (the step count rounds to 0 at 400 Hz); sweep shared it."""
    from symquad import closedloop, sweep
    refuse_work(monkeypatch, closedloop, "run")
    refuse_work(monkeypatch, sweep, "run_chunk")
    extra = ["--n", "2", "--workers", "0"] if cmd == "sweep" else []
    rc, out, err = run_cli(capsys, cmd, "--controller", "bs_quat", *extra, "--duration", "0.001")
    from symquad import laws
    rate = laws.load_gains().rate_hz
    one_line_error(rc, out, err, "--duration 0.001", f"shorter than one control period at {rate:g} Hz")
    with pytest.raises(params.ParamError, match="shorter than one control period"):
        options.duration("--duration", 0.001, 400.0)
    assert options.duration("--duration", 0.0019, 400.0) == 0.0019    # rounds to one step, as the loops count


def test_the_closed_loop_api_refuses_a_run_without_a_step():
    from symquad import closedloop
    with pytest.raises(ValueError, match="shorter than one control period"):
        closedloop.run("bs_quat", duration=0.001)
    r = closedloop.run("bs_quat", duration=0.0025)         # exactly one period: one step
    assert len(r.t_ctrl) == 1 and r.metrics()["axes"]["roll"]["iae"] >= 0


# -------------------------------------------------------------- 4. one seed type
@pytest.mark.parametrize("cmd", ["simulate", "sweep", "fuzz"])
@pytest.mark.parametrize("value", ["-1", str(2**63), str(2**64), "1.5", "abc"])
def test_one_seed_type_for_every_command(capsys, cmd, value):
    """Was: simulate --compiled --seed >= 2^63 -> OverflowError traceback; --seed -1 said
    'expected non-negative integer' without the option or the value; >= 2^64 was accepted."""
    extra = {"simulate": ["--controller", "bs_quat", "--compiled"],
             "sweep": ["--controller", "bs_quat", "--n", "2"], "fuzz": []}[cmd]
    rc, out, err = run_cli(capsys, cmd, *extra, "--seed", value)
    one_line_error(rc, out, err, "--seed", value)
    assert "[0, 2^63-1]" in err


@pytest.mark.parametrize("cmd", ["simulate", "sweep", "fuzz"])
def test_the_seed_range_is_in_the_help_and_its_ends_are_accepted(cmd):
    sub = {a.dest: a for a in cli.build_parser()._subparsers._group_actions}["command"].choices[cmd]
    seed = next(a for a in sub._actions if "--seed" in a.option_strings)
    assert "[0, 2^63-1]" in seed.help
    assert seed.type("0") == 0 and seed.type(str(2**63 - 1)) == 2**63 - 1
    from symquad import sweep
    with pytest.raises(params.ParamError, match=r"--seed 9223372036854775808: outside \[0, 2\^63-1\]"):
        sweep.run("bs_quat", 2, seed=2**63, workers=0, duration=0.01)


# -------------------------------------------------------------- 5. output paths first
@pytest.mark.parametrize("argv,work,needle", [
    (["sweep", "--controller", "bs_quat", "--n", "1000", "--workers", "0", "--out", "/nonexistent/r.csv"],
     ("sweep", "run"), "--out /nonexistent/r.csv: folder /nonexistent does not exist"),
    (["sweep", "--controller", "bs_quat", "--n", "1000", "--workers", "0", "--plot", "/nonexistent/s.png"],
     ("sweep", "run"), "--plot /nonexistent/s.png: folder /nonexistent does not exist"),
    (["sweep", "--controller", "bs_quat", "--n", "10", "--workers", "0", "--plot", "{tmp}/s.jpg"],
     ("sweep", "run"), "expected a .png file name"),
    (["simulate", "--controller", "bs_quat", "--plot", "{tmp}/s.jpg"], ("closedloop", "run"),
     "expected a .png file name"),
    (["check", "--report", "/nonexistent/a.md"], ("audit", "Audit"),
     "--report /nonexistent/a.md: folder /nonexistent does not exist"),
    (["check", "--report", "{tmp}"], ("audit", "Audit"), "is a folder"),
    (["arduino-build", "--keep", "{tmp}/file.txt/sub"], ("arduino", "build"), "is not a folder"),
    (["generate", "--out", ""], ("generate", "generate"), "--out: empty folder name"),
    (["generate", "--out", "{tmp}/file.txt/fw"], ("generate", "generate"), "is not a folder"),
    (["params", "--init", "/nonexistent/p.toml"], None, "folder /nonexistent does not exist"),
])
def test_every_output_path_is_checked_before_the_work(capsys, monkeypatch, tmp_path, argv, work, needle):
    """Was: sweep --n 1000 --out /nonexistent/r.csv ran the whole sweep, then failed; check
    --report after the whole audit; arduino-build --keep gave raw [Errno N] text;
    generate --out "" wrote ./firmware_out."""
    import importlib
    (tmp_path / "file.txt").write_text("x")
    monkeypatch.chdir(tmp_path)
    if work:
        mod = {"sweep": "symquad.sweep", "closedloop": "symquad.closedloop", "audit": "symquad.audit",
               "arduino": "symquad.codegen.arduino", "generate": "symquad.codegen.generate"}[work[0]]
        refuse_work(monkeypatch, importlib.import_module(mod), work[1])
    argv = [a.format(tmp=tmp_path) for a in argv]
    rc, out, err = run_cli(capsys, *argv)
    one_line_error(rc, out, err, needle.format(tmp=tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_an_os_error_is_one_line_naming_the_file(capsys, monkeypatch, tmp_path):
    """Was: '[Errno 13] Permission denied: ...' raw.  Now 'symquad: error: FILE: reason'."""
    from symquad.codegen import arduino

    def denied(*a, **k):
        raise PermissionError(13, "Permission denied", str(tmp_path / "keep" / "core.a"))
    monkeypatch.setattr(arduino, "build", denied)
    rc, out, err = run_cli(capsys, "arduino-build", "--keep", str(tmp_path / "keep"))
    assert rc == 2 and err == f"symquad: error: {tmp_path / 'keep' / 'core.a'}: Permission denied\n"


def test_outputs_say_where_they_went(capsys, tmp_path):
    rc, out, err = run_cli(capsys, "params", "--init", str(tmp_path / "p.toml"))
    assert rc == 0 and f"wrote a copy of default_params.toml to {tmp_path / 'p.toml'}" in err
    assert params.load(tmp_path / "p.toml").b == pytest.approx(params.load().b)
    rc, out, err = run_cli(capsys, "gains", "--init", str(tmp_path / "g.toml"))
    assert rc == 0 and (tmp_path / "g.toml").read_text() == (
        ROOT / "symquad" / "data" / "default_gains.toml").read_text()
    rc, out, err = run_cli(capsys, "gains", "--init", str(tmp_path / "g.toml"))
    one_line_error(rc, out, err, "exists; refusing to overwrite it")


# -------------------------------------------------------------- 6. files symquad did not write
@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    out = tmp_path_factory.mktemp("nu") / "fw"
    generate.generate(out)
    return out


def test_generation_keeps_the_files_it_did_not_write(fw, capsys):
    """Was: generate --out fw over an existing tree silently deleted a user's NOTES.txt and
    build/symquad.hex (after make hex).  Decided: kept, byte for byte (README)."""
    (fw / "NOTES.txt").write_text("my notes\n")
    (fw / "build").mkdir(exist_ok=True)
    (fw / "build" / "symquad.hex").write_bytes(b":00000001FF\n")
    (fw / "src" / "my_driver.c").write_text("int d;\n")
    os.symlink("NOTES.txt", fw / "notes-link")
    (fw / "empty-dir").mkdir()
    rc, out, err = run_cli(capsys, "generate", "--out", str(fw))
    assert rc == 0 and "kept 5 file(s) symquad does not write" in out, out
    assert (fw / "NOTES.txt").read_text() == "my notes\n"
    assert (fw / "build" / "symquad.hex").read_bytes() == b":00000001FF\n"
    assert (fw / "src" / "my_driver.c").read_text() == "int d;\n"
    assert os.readlink(fw / "notes-link") == "NOTES.txt" and (fw / "empty-dir").is_dir()
    assert generate.stale_files(fw) == []           # the user's files are not the tree's
    rc, out, err = run_cli(capsys, "generate", "--check", "--out", str(fw))
    assert rc == 0 and "up to date" in out
    # a generated file the user edited is stale, and regenerated (it is symquad's)
    (fw / "src" / "symquad_config.h").write_text("edited\n")
    assert generate.stale_files(fw) == ["src/symquad_config.h"]
    generate.generate(fw)
    assert generate.stale_files(fw) == [] and (fw / "NOTES.txt").is_file()


def test_a_user_file_where_the_tree_needs_a_folder_is_refused(tmp_path):
    out = tmp_path / "fw"
    generate.generate(out)
    import shutil
    shutil.rmtree(out / "examples")
    (out / "examples").write_text("not a folder")
    with pytest.raises(generate.GenerateError, match="examples stand"):
        generate.generate(out)
    assert (out / "examples").read_text() == "not a folder"


@pytest.mark.parametrize("make", ["foreign", "missing", "file"])
def test_check_on_a_folder_that_is_not_a_symquad_tree_says_what_it_is(capsys, tmp_path, make):
    """Was: generate --check on a non-symquad folder said 'stale' and exited 1."""
    d = tmp_path / "d"
    if make == "foreign":
        d.mkdir()
        (d / "README").write_text("another project")
        needle = "is not a symquad firmware tree"
    elif make == "file":
        d.write_text("x")
        needle = "is not a folder"
    else:
        needle = "does not exist"
    rc, out, err = run_cli(capsys, "generate", "--check", "--out", str(d))
    one_line_error(rc, out, err, str(d), needle)
    assert "stale" not in err


def test_a_refused_generation_leaves_no_lock_file(tmp_path, capsys):
    """Was: a refused generate left .NAME.lock beside the user's folder."""
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("keep me")
    rc, out, err = run_cli(capsys, "generate", "--out", str(d))
    one_line_error(rc, out, err, "not a symquad firmware tree")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]
    # a lock file that was there already (another run's) stays
    (tmp_path / ".mine.lock").write_text("")
    rc, out, err = run_cli(capsys, "generate", "--out", str(d))
    assert rc == 2 and (tmp_path / ".mine.lock").exists()


# -------------------------------------------------------------- 8. the audit's text rows
def test_check_text_rows_show_printed_corrected_reason_and_derivation(capsys):
    """Was: an erratum's row showed neither the printed nor the corrected form nor why, and
    docs/afbs_quat_derivation.md was not in the wheel and not referenced."""
    definition = next(v.id for v in symquad.check() if v.status == "definition")
    rc, out, err = run_cli(capsys, "check", "--only", "5.30", "--only", "5.143", "--only", definition)
    assert rc == 0
    lines = out.splitlines()
    i = next(n for n, l in enumerate(lines) if l.startswith("5.30 "))
    assert "erratum" in lines[i] and "printed form off by 0.693" in lines[i]
    assert lines[i + 1].split() == ["printed:", "Eq(u1,", "-Jr*dtheta*Omega", "+", "l*tau_phi)"]
    assert lines[i + 2].split() == ["corrected:", "Eq(u1,", "-Jr*dtheta*Omega", "+", "tau_phi)"]
    assert lines[i + 3].strip().startswith("derivation: symquad's laws.afibs_euler.control")
    j = next(n for n, l in enumerate(lines) if l.startswith("5.143 "))
    assert "the rebuilt form holds (worst relative residual" in lines[j]
    where = re.search(r"installed: (.+)\)$", lines[j + 3]).group(1)
    assert Path(where).read_text() == (ROOT / "docs" / "afbs_quat_derivation.md").read_text()
    k = next(n for n, l in enumerate(lines) if l.startswith(definition + " "))
    assert "definition" in lines[k] and not lines[k + 1].startswith(" ")


def test_the_derivation_is_package_data():
    import tomllib
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert "data/*.md" in data["symquad"]
    assert (ROOT / "symquad" / "data" / "afbs_quat_derivation.md").resolve() == \
        (ROOT / "docs" / "afbs_quat_derivation.md").resolve()


def test_the_report_header_names_the_command_and_a_path_a_pip_user_has(capsys, tmp_path):
    """Was: the header always said `--report docs/derivation_audit.md` and named a source path
    that means nothing to a pip user."""
    rep = tmp_path / "audit.md"
    rc, out, err = run_cli(capsys, "check", "--only", "3.14", "--report", str(rep))
    assert rc == 0 and f"wrote the report to {rep}" in err
    head = rep.read_text().splitlines()[2]
    assert head == f"Generated by `symquad check --only 3.14 --report {rep}`; do not edit."
    assert "transcribed once in the installed package's `symquad/data/thesis_equations.toml`" in rep.read_text()


# -------------------------------------------------------------- 9. smaller items
def test_the_gains_command_the_gains_file_mentions_exists(capsys):
    text = (ROOT / "symquad" / "data" / "default_gains.toml").read_text()
    assert "`symquad gains`" in text and "`symquad gains --init FILE`" in text
    rc, out, err = run_cli(capsys, "gains")
    from symquad import laws
    G = laws.load_gains()
    assert rc == 0 and "[afbs_quat]" in out
    assert f"dt*sigma max {max(G['afbs_quat']['sigma']) / G.rate_hz:.3g} < 1 (leak)" in out
    rc, out, err = run_cli(capsys, "gains", "--json", "--gain", "afbs_quat.sigma=0.5")
    assert json.loads(out)["afbs_quat"]["sigma"] == [0.5, 0.5, 0.5]


def test_plots_say_which_implementation_they_show(tmp_path, monkeypatch):
    """Was: the compiled and the CasADi plots had the same title."""
    pytest.importorskip("matplotlib")
    from symquad import closedloop
    titles = []
    import matplotlib.figure
    real = matplotlib.figure.Figure.suptitle
    monkeypatch.setattr(matplotlib.figure.Figure, "suptitle",
                        lambda self, t, **k: (titles.append(t), real(self, t, **k))[1])
    for compiled in (False, True):
        argv = ["simulate", "--controller", "bs_quat", "--duration", "0.05", "--plot",
                str(tmp_path / f"{compiled}.png")] + (["--compiled"] if compiled else [])
        assert cli.main(argv) == 0
    assert titles[0].startswith("bs_quat (CasADi step)") and titles[1].startswith(
        "bs_quat (compiled firmware C, C plant)")
    assert closedloop is not None


def test_find_min_rate_reports_a_rate_generate_accepts(P):
    """Was: --find-min-rate reported 49.6 Hz, a rate `symquad generate` then refused."""
    from symquad import closedloop, laws
    G = laws.load_gains()
    tried = []

    def accepted(r):
        tried.append(r)
        try:
            generate.validate(P, G.replace("control", rate_hz=float(r)))
            return True
        except (params.ParamError, generate.GenerateError):
            return False
    acc = [r for r in range(40, 121) if accepted(r)]
    r = closedloop.find_min_rate("bs_quat", lo=40, hi=120, accepted=accepted)
    assert closedloop.find_min_rate("bs_quat", lo=40, hi=120) == r      # the default: buildable
    assert r in acc and closedloop.meets_regulate_claim("bs_quat", r)
    assert not accepted(50)                     # dt * k = 2 for k = 100: refused
    lower = [x for x in acc if x < r]
    assert not lower or not closedloop.meets_regulate_claim("bs_quat", max(lower))


def test_bench_text_columns_are_labelled_maxima(capsys, monkeypatch):
    """Was: the kernel/baseline columns printed unlabelled medians while the README quotes maxima."""
    from symquad.codegen import bench
    c = lambda lo, med, hi: {"min": lo, "median": med, "max": hi}  # noqa: E731
    fake = {"mcu": "atmega2560", "f_cpu": 16e6, "vectors": 1, "budget_cycles": 40000, "rate_hz": 400.0,
            "laws": {"bs_quat": {"cycles": c(1, 2, 3), "kernel_cycles": c(4, 5, 6), "flash_bytes": 7,
                                 "wcet_cycles": 99, "wcet_vs_measured": 33.0,
                                 "sram_bytes": 8, "stack_bytes": 9,
                                 "baseline": {"cycles": c(10, 11, 12), "flash_bytes": 13}}},
            "firmware": {"example_law": "bs_quat", "flash_bytes": 1, "sram_bytes": 1}}
    monkeypatch.setattr(bench, "run_avr_bench", lambda *a, **k: fake)
    rc, out, err = run_cli(capsys, "bench", "--target", "avr")
    head, row = out.splitlines()[1:3]
    assert "kern max" in head and "base max" in head
    assert row.split()[7] == "6" and row.split()[-2] == "12"   # kern max, base max


# -------------------------------------------------------------- 11. cache key, record sizes
def test_the_host_cache_key_covers_every_flag(monkeypatch):
    """Was: compiled.source_key covered the float32 sources' flags only: a change of the
    double sources' flags or the link libraries reused a stale library."""
    from symquad import compiled
    srcs = {"a.c": "int a;", "plant.c": "double p;", "sweep_aux.c": "double s;"}
    k0 = compiled.build_key("gcc", ["-O2"], srcs)
    assert compiled.build_key("gcc", ["-O2"], srcs) == k0
    assert compiled.build_key("gcc", ["-O3"], srcs) != k0
    assert compiled.build_key("cc", ["-O2"], srcs) != k0
    monkeypatch.setattr(compiled, "DOUBLE_CFLAGS", compiled.DOUBLE_CFLAGS + ("-ffast-math",))
    assert compiled.build_key("gcc", ["-O2"], srcs) != k0
    monkeypatch.undo()
    monkeypatch.setattr(compiled, "LINK_LIBS", ("-lm", "-lpthread"))
    assert compiled.build_key("gcc", ["-O2"], srcs) != k0
    monkeypatch.undo()
    assert compiled.build_key("gcc", ["-O2"], dict(srcs, **{"a.c": "int b;"})) != k0
    # every argument of every command is in the key: the commands are what the key hashes
    cmds = compiled.build_commands("gcc", ["-O2"], srcs, Path("/d"), Path("/o"))
    assert any("-ffp-contract=off" in c for c in cmds) and cmds[-1][-1] == "-lm"


def test_the_edge_record_is_derived_from_the_abi(monkeypatch):
    """Was: fuzz.avr_vs_host copied meas and ref with fixed sizes (28, 68, '17 floats')."""
    import ctypes
    from symquad import abi, compiled, fuzz
    for n in (0, 31, 34):
        rec = fuzz.edge_record(n)
        assert 4 * rec["meas"][1] == ctypes.sizeof(compiled.Meas)
        assert 4 * rec["ref"][1] == ctypes.sizeof(compiled.Ref)
        assert rec["total"][1] == 2 * n + 4 + abi.MEAS.n_floats + abi.REF.n_floats + 1 + 4 + 1
        assert rec["omega_last"] == (n, 4) and rec["meas"][0] == n + 4
        spans = sorted(v for k, v in rec.items() if k in ("state", "meas", "ref", "dt", "omega_out",
                                                         "status", "state_out"))
        assert all(a[0] + a[1] == b[0] for a, b in zip(spans, spans[1:]))   # contiguous
    # the ref part follows the ABI: one more float in symquad_ref moves everything after it
    bigger = abi.Struct(abi.REF.name, abi.REF.doc, abi.REF.fields + (abi.Field("pad", "float", 1, ""),))
    monkeypatch.setattr(abi, "REF", bigger)
    rec = fuzz.edge_record(0)
    assert rec["ref"][1] == 18 and rec["dt"][0] == 4 + 7 + 18


# -------------------------------------------------------------- 10. every README figure in CI
def test_ci_checks_every_report_section():
    """Was: the suite compared only the cheap sections, and bench_328p and verify went stale.
    .ci/run now runs `python -m dev.report --check` on all of them (no --cheap, no --only)."""
    lines = [l.strip() for l in (ROOT / ".ci" / "run").read_text().splitlines()
             if l.strip() and not l.strip().startswith("#")]
    checks = [l for l in lines if "python -m dev.report" in l]
    assert checks == [".venv/bin/python -m dev.report --check"], checks
    assert "set -euo pipefail" in lines    # a stale section fails the run
    from dev import report
    assert {s.name for s in report.SECTIONS.values() if not s.cheap} >= {"bench_328p", "verify", "min_rate"}


@pytest.mark.parametrize("seed", [-1, 2**63, 2**64])
def test_the_python_api_takes_the_same_seeds(seed):
    """Was: a seed >= 2^64 was accepted by the Python loop and refused by the compiled one."""
    from symquad import closedloop
    with pytest.raises(params.ParamError, match=rf"seed {seed}: outside \[0, 2\^63-1\]"):
        closedloop.run("bs_quat", duration=0.01, seed=seed)
    assert closedloop.run("bs_quat", duration=0.01, seed=np.int64(2**63 - 1)).metrics()


def test_the_long_commands_show_progress_on_a_terminal(capsys, monkeypatch):
    """Was: check, bench and verify-firmware showed nothing on a terminal for 8-14 s.  Each
    runs its work inside cli._progress (the spinner on a terminal, tests/test_cli.py)."""
    import contextlib
    from symquad import verify
    from symquad.codegen import bench
    labels = []

    @contextlib.contextmanager
    def progress(label, after_s=2.0):
        labels.append(label)
        yield
    monkeypatch.setattr(cli, "_progress", progress)
    monkeypatch.setattr(verify, "run", lambda *a, **k: {"laws": {}})
    monkeypatch.setattr(bench, "run_avr_bench", lambda *a, **k: (_ for _ in ()).throw(RuntimeError("stop")))
    run_cli(capsys, "check", "--only", "2.1")
    run_cli(capsys, "verify-firmware", "-n", "1", "--no-avr")
    run_cli(capsys, "bench", "--target", "avr")
    assert [l.split(":")[0] for l in labels] == ["check", "verify-firmware", "bench"], labels
