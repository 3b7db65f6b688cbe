"""Command-line details: a usage error exits 2 with one line; the simulate help states the
accepted rate range (issue 15 mutants in symquad/cli.py)."""
import pytest

from symquad import cli


def test_usage_error_exits_2_with_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["simulate", "--controller", "no_such_law"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("symquad simulate: error: ") and err.count("\n") == 1


def test_simulate_help_states_the_rate_range():
    from symquad.cli import SIM_RATE_HZ
    sub = next(a for a in cli.build_parser()._actions if hasattr(a, "choices") and a.choices and "simulate" in a.choices)
    text = " ".join(sub.choices["simulate"].format_help().split())
    assert f"[{SIM_RATE_HZ[0]:g}, {SIM_RATE_HZ[1]:g}] Hz" in text
    assert SIM_RATE_HZ[0] < SIM_RATE_HZ[1]
