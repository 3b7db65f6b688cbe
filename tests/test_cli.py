"""The command line explains itself (description, examples, help for every option), ends
quietly when its reader goes away, reports a settle time that never comes the same way in
text and JSON, and `import symquad` exposes the API without loading the numerical stack."""
import argparse
import io
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from symquad import cli

PY = sys.executable


def run_cli(*args, **kw):
    return subprocess.run([PY, "-m", "symquad.cli", *args], capture_output=True, text=True, **kw)


def _subparsers(ap):
    for a in ap._actions:
        if isinstance(a, argparse._SubParsersAction):
            return a
    raise AssertionError("no subcommands")


def test_every_command_and_option_is_described():
    ap = cli.build_parser()
    assert "ATmega2560" in ap.description and "examples:" in ap.epilog
    sub = _subparsers(ap)
    helps = {c.dest: c.help for c in sub._choices_actions}
    assert set(helps) == set(sub.choices)
    for name, p in sub.choices.items():
        assert helps[name], name
        assert p.description and len(p.description) > 60, name
        assert p.epilog.startswith("examples:") and f"symquad {name}" in p.epilog, name
        for a in p._actions:
            if a.option_strings and a.dest != "help":
                assert a.help and len(a.help) > 8, (name, a.option_strings)
        text = p.format_help()                     # renders (no format errors in help strings)
        assert "examples:" in text


def test_every_example_parses():
    ap = cli.build_parser()
    for name, p in _subparsers(ap).choices.items():
        for line in p.epilog.splitlines()[1:]:
            words = line.split()
            if not words or words[0] != "symquad":
                continue
            cmd = words[1:words.index("&&")] if "&&" in words else words[1:]
            cmd = cmd[:cmd.index("|")] if "|" in cmd else cmd
            cmd = cmd[:cmd.index(">")] if ">" in cmd else cmd
            ap.parse_args(cmd)                      # SystemExit on a bad example


def test_params_show_prints_a_table():
    r = run_cli("params", "--show")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    header = [ln for ln in lines if ln.split()[:4] == ["name", "value", "unit", "source"]]
    assert len(header) == 2                         # derived, inputs
    mass = next(ln for ln in lines if ln.split()[:1] == ["mass"])
    assert mass.split()[1:3] == ["1.535", "kg"]
    assert any(ln.split()[:1] == ["vehicle.mass"] for ln in lines)
    assert run_cli("params").stdout == r.stdout     # --show is what happens without options


def test_broken_pipe_ends_quietly():
    rfd, wfd = os.pipe()
    os.close(rfd)                                   # the reader is gone before the first write
    try:
        r = subprocess.run([PY, "-m", "symquad.cli", "params", "--show"], stdout=wfd,
                           stderr=subprocess.PIPE, text=True)
    finally:
        os.close(wfd)
    assert r.returncode == 141 and r.stderr == ""


def test_a_settle_time_that_never_comes_reads_the_same():
    """0.1 s of bs_quat: no axis settles within the run (text: never, JSON: null); 3 s: all
    do, and text and JSON agree."""
    args = ("simulate", "--controller", "bs_quat", "--duration", "0.1")
    text = run_cli(*args)
    js = run_cli(*args, "--json")
    assert text.returncode == js.returncode == 0, text.stderr + js.stderr
    m = json.loads(js.stdout)
    rows = {ln.split()[0]: ln.split()[1] for ln in text.stdout.splitlines()[2:5]}
    assert [a["settle_s"] for a in m["axes"].values()] == [None] * 3
    assert list(rows.values()) == [cli.NEVER] * 3 == ["never"] * 3
    assert "inf" not in text.stdout and "None" not in text.stdout
    args = ("simulate", "--controller", "bs_quat", "--duration", "3")
    text, js = run_cli(*args), run_cli(*args, "--json")
    rows = {ln.split()[0]: ln.split()[1] for ln in text.stdout.splitlines()[2:5]}
    for axis, a in json.loads(js.stdout)["axes"].items():
        assert float(rows[axis]) == pytest.approx(a["settle_s"], abs=5e-4)


def test_compiled_accepts_gain_overrides():
    """--compiled with --gain: a fresh build for the overridden gains, which agrees with the
    CasADi loop under the same override (and differs from the default gains' run)."""
    base = ("simulate", "--controller", "bs_quat", "--duration", "0.5", "--json",
            "--gain", "bs_quat.k=3,3,3,60,60,60")
    comp, cas, default = run_cli(*base, "--compiled"), run_cli(*base), run_cli(*base[:-2], "--compiled")
    assert comp.returncode == cas.returncode == default.returncode == 0, comp.stderr
    mc, ms, md = (json.loads(r.stdout)["axes"] for r in (comp, cas, default))
    for axis in mc:
        assert mc[axis]["iae"] == pytest.approx(ms[axis]["iae"], rel=1e-4)
        assert abs(mc[axis]["iae"] - md[axis]["iae"]) > 1e-3


def test_compiled_load_takes_in_memory_gains():
    from symquad import compiled, laws
    G = laws.load_gains()
    tuned = G.replace("bs_quat", k=[3, 3, 3, 60, 60, 60])
    meas = np.r_[np.cos(0.1), np.sin(0.1), 0.0, 0.0, 0.0, 0.0, 0.0]
    ref = laws.reference("bs_quat", (0.0, 0.0, 0.0))
    a, _ = compiled.load("bs_quat", gains=tuned).step(meas, ref, 15.0, 1 / 400)
    b, _ = compiled.load("bs_quat", gains=G).step(meas, ref, 15.0, 1 / 400)
    c = laws.build_step("bs_quat", __import__("symquad").params.load(), tuned)(
        [], meas, ref, 15.0, [0, 0, 0, 0], 1 / 400)[0]
    assert np.allclose(a, np.array(c).ravel(), rtol=1e-5)
    assert not np.allclose(a, b, rtol=1e-3)


def test_progress_only_on_a_terminal(monkeypatch):
    class Tty(io.StringIO):
        def isatty(self):
            return True
    err = Tty()
    monkeypatch.setattr(sys, "stderr", err)
    import time
    with cli._progress("working", after_s=0.0):
        time.sleep(0.6)
    out = err.getvalue()
    assert "working:" in out and out.endswith("\r\033[K")
    pipe = io.StringIO()                            # not a terminal: nothing at all
    monkeypatch.setattr(sys, "stderr", pipe)
    with cli._progress("working", after_s=0.0):
        time.sleep(0.4)
    assert pipe.getvalue() == ""
    err = Tty()                                     # a short command prints nothing either
    monkeypatch.setattr(sys, "stderr", err)
    with cli._progress("working", after_s=5.0):
        pass
    assert err.getvalue() == ""


def test_import_symquad_is_light_and_exposes_the_api():
    code = ("import sys, symquad\n"
            "heavy = [m for m in ('casadi', 'numpy', 'sympy', 'jinja2') if m in sys.modules]\n"
            "print(heavy)\n"
            "print(symquad.params.load().mass, symquad.laws.LAWS[0], symquad.compiled.load.__doc__ is not None)\n"
            "print(sorted(set(['params', 'models', 'laws', 'simulate', 'compiled', 'generate', 'check']) - set(dir(symquad))))\n")
    r = subprocess.run([PY, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    heavy, api, missing = r.stdout.splitlines()
    assert heavy == "[]" and api == "1.535 bs_euler True" and missing == "[]"
    import symquad
    for name in ("simulate", "generate", "check"):
        assert getattr(symquad, name).__doc__, name
    assert symquad.__doc__ and "symquad.simulate" in symquad.__doc__
    with pytest.raises(AttributeError):
        symquad.not_a_module
    m = symquad.simulate("bs_quat", duration=0.2).metrics()
    assert m["controller"] == "bs_quat" and m["duration_s"] == 0.2
