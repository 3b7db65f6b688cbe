"""Gains validation at its edges and Gains.replace (issue 29, survivors of the recorded mutation
run): the integer range of control.failsafe_error_steps at both ends, the accelerometer gate's
three strict inequalities and its default, and a replaced entry that leaves every other entry of
its section -- the file's, not the law's or estimator's defaults -- as it was."""
from __future__ import annotations

import re

import pytest

from symquad.laws import gains as G
from symquad.laws import registry
from symquad.params import ParamError

DEFAULT_TEXT = G.DEFAULT_PATH.read_text()


def _file(tmp_path, text):
    f = tmp_path / "g.toml"
    f.write_text(text)
    return f


def _with(tmp_path, section, key, value):
    """The default gains file with ``section.key`` set to ``value`` (a TOML literal)."""
    pat = re.compile(rf"(^\[{section}\]\n(?:(?!^\[).*\n)*?)^{key} = .*$", re.M)
    text, n = pat.subn(lambda m: m.group(1) + f"{key} = {value}", DEFAULT_TEXT, count=1)
    assert n == 1, (section, key)
    return _file(tmp_path, text)


@pytest.mark.parametrize("value,ok", [(1, True), (2, True), (65535, True), (0, False), (65536, False),
                                      (1.5, False), (-1, False)])
def test_failsafe_steps_are_a_whole_number_from_1_to_65535(tmp_path, value, ok):
    """The firmware counts consecutive error steps in a uint16 and fails safe at this count:
    1 (the first error) .. 65535 are valid, both ends included."""
    f = _with(tmp_path, "control", "failsafe_error_steps", value)
    if ok:
        assert G.load(f).data["control"]["failsafe_error_steps"] == value
    else:
        with pytest.raises(ParamError, match="control.failsafe_error_steps: must be "
                           + ("> 0" if value <= 0 else "a whole number in 1..65535")):
            G.load(f)


@pytest.mark.parametrize("gate,ok", [
    ((0.5, 1.5), True), ((1e-6, 1.000001), True), ((0.999, 8.0), True),
    ((0.0, 1.5), False), ((-0.5, 1.5), False), ((1.0, 1.5), False), ((0.5, 1.0), False),
    ((1.2, 1.1), False), ((0.5, 0.9), False)])
def test_the_accelerometer_gate_needs_0_lt_lo_lt_1_lt_hi(tmp_path, gate, ok):
    """[lo, hi] x g must contain 1 g strictly inside and exclude free fall (0): each of the
    three strict inequalities refuses its equality; the error names the pair as written."""
    f = _with(tmp_path, "estimation", "accel_gate", list(gate))
    if ok:
        assert G.load(f).estimation["accel_gate"] == gate
    else:
        with pytest.raises(ParamError, match=re.escape(f"got {list(map(float, gate))}")):
            G.load(f)


def test_the_estimation_defaults_apply_to_a_file_that_leaves_them_out(tmp_path):
    text = re.sub(r"^(accel_gate|bias_max) = .*$", "", DEFAULT_TEXT, flags=re.M)
    g = G.load(_file(tmp_path, text))
    assert g.estimation["accel_gate"] == (0.5, 1.5)
    assert g.estimation["bias_max"] == 0.5
    assert g.estimation["default"] == "mahony"


def test_replace_keeps_the_files_other_entries_of_a_law(tmp_path):
    """A file that overrides afibs_euler.ka; replacing its gamma keeps ka = the file's value
    (not the law's default), and every other section is unchanged."""
    law = registry.get("afibs_euler")
    ka = tuple(1.25 * x for x in law.defaults()["ka"])
    g = G.load(_file(tmp_path, DEFAULT_TEXT + f"\n[afibs_euler]\nka = {list(ka)}\n"))
    assert g["afibs_euler"]["ka"] == ka
    gamma = tuple(2.0 * x for x in law.defaults()["gamma"])
    h = g.replace("afibs_euler", gamma=list(gamma))
    assert h["afibs_euler"]["gamma"] == gamma and h["afibs_euler"]["ka"] == ka
    assert {s: v for s, v in h.data.items() if s != "afibs_euler"} == \
        {s: v for s, v in g.data.items() if s != "afibs_euler"}
    assert g["afibs_euler"]["gamma"] == law.defaults()["gamma"]        # the original untouched


def test_replace_keeps_the_files_other_entries_of_an_estimator():
    """The default file's mahony section (k_P = 0.02, k_I = 1e-4) differs from the estimator's
    own defaults: replacing k_I keeps the file's k_P."""
    g = G.load()
    est = G._estimators()["mahony"]
    assert g["mahony"]["k_P"] != est.defaults()["k_P"]
    h = g.replace("mahony", k_I=g["mahony"]["k_I"] / 2)
    assert h["mahony"]["k_P"] == g["mahony"]["k_P"]
    assert h["mahony"]["k_I"] == g["mahony"]["k_I"] / 2


@pytest.mark.parametrize("section", ["bs_euler", "madgwick"])
def test_replace_fills_a_section_missing_from_the_gains_with_its_defaults(section):
    """Gains without a law's or estimator's section (one registered after loading): replace
    starts from that section's defaults; an unknown key is a KeyError naming it."""
    g = G.load()
    data = {s: dict(v) for s, v in g.data.items() if s != section}
    bare = G.Gains(g.path, data)
    own = (registry.get(section) if section in registry.REGISTRY else G._estimators()[section]).defaults()
    key = next(iter(own))
    val = own[key]
    new = tuple(1.5 * x for x in val) if isinstance(val, tuple) else val / 2
    h = bare.replace(section, **{key: list(new) if isinstance(new, tuple) else new})
    assert h.data[section] == {**own, key: new}
    with pytest.raises(KeyError, match=f"{section}.no_such_gain"):
        bare.replace(section, no_such_gain=1.0)


@pytest.mark.parametrize("value,want", [("0.4", 0.4), ("[0.4]", 0.4), ("2", 2.0)])
def test_the_bias_bound_is_a_positive_number_or_a_list_of_one(tmp_path, value, want):
    assert G.load(_with(tmp_path, "estimation", "bias_max", value)).estimation["bias_max"] == want


@pytest.mark.parametrize("value", ["0", "-0.1", "[0.4, 0.5]", "[]", '"0.4"'])
def test_the_bias_bound_refuses_anything_else(tmp_path, value):
    with pytest.raises(ParamError, match="estimation.bias_max"):
        G.load(_with(tmp_path, "estimation", "bias_max", value))


@pytest.mark.parametrize("sets,ok", [
    # N.b == Z.b and Z.c == P.c: the order holds with equality
    ({"N": [-2.0, 0.0, 0.5, 1.0], "Z": [-1.5, 0.0, 0.0, 1.5], "P": [-1.0, -0.5, 0.0, 2.0]}, True),
    # Z.c <= P.c although Z's falling edge ends beyond P.c: only the cores are ordered
    ({"Z": [-1.5, 0.0, 0.0, 1.5], "P": [0.0, 0.5, 1.0, 2.0]}, True),
    ({"N": [-2.0, 0.25, 0.5, 1.0]}, False),                      # N.b > Z.b
    ({"P": [-1.0, -0.5, -0.25, 2.0]}, False),                     # Z.c > P.c
])
def test_the_fuzzy_sets_are_ordered_by_their_cores(sets, ok):
    """check_fuzzy: N.b <= Z.b and Z.c <= P.c, equality included, nothing else between them."""
    g = G.load()
    if ok:
        h = g.replace("fuzzy", **sets)
        assert all(h.fuzzy[k] == tuple(v) for k, v in sets.items())
    else:
        with pytest.raises(ParamError, match="fuzzy sets out of order"):
            g.replace("fuzzy", **sets)


def test_control_backend_entry():
    """[control] backend: 'float' or 'fixed', also as a one-element list (the --gain form);
    anything else — another word, a number, a list of two — is refused naming the entry."""
    from symquad.laws import gains as gains_mod
    from symquad.params import ParamError
    where = "g.toml: control.backend"
    for val in ("fixed", ["fixed"], ("float",)):
        assert gains_mod.check_entry(where, "control", "backend", val) == (
            val if isinstance(val, str) else val[0])
    for bad in ("int", 1, ["fixed", "float"], [], None):
        with pytest.raises(ParamError, match="control.backend"):
            gains_mod.check_entry(where, "control", "backend", bad)
