"""The law's and the estimator's registry entries are looked up once, where a name enters, and
passed on through the layers (closedloop.run -> CasadiController -> laws.build_step ->
step_expressions -> update_step; the estimator's update at every step), while every public
function still takes a name."""
import pytest

from symquad import closedloop, estimators, laws
from symquad.estimators import registry as est_registry
from symquad.laws import registry


@pytest.fixture
def lookups(monkeypatch):
    calls = []
    for reg, kind in ((registry, "law"), (est_registry, "estimator")):
        real = reg.get
        monkeypatch.setattr(reg, "get", lambda name, real=real, kind=kind: calls.append((kind, name)) or real(name))
    return calls


@pytest.fixture(scope="module")
def PG():
    from symquad import compiled, params
    P, G = params.load(), laws.load_gains()     # loading the gains file validates every law
    # the board's C library (the firmware's start-up, compiled.Board) is built once per
    # parameter set, a generation that visits every law and estimator: built here, before the
    # run whose look-ups are counted
    compiled.library(P, G)
    return P, G


@pytest.mark.parametrize("law", ["afbs_quat", "afibs_euler"])
def test_one_look_up_per_closed_loop_run(law, PG, lookups):
    P, G = PG
    r = closedloop.run(law, "regulate", duration=0.1, params=P, gains=G, estimator="mahony")
    assert r.law == law
    assert lookups == [("law", law), ("estimator", "mahony")]


def test_the_entry_itself_is_accepted_and_never_looked_up(PG, lookups):
    P, G = PG
    spec, est = registry.get("bs_quat"), est_registry.get("madgwick")
    lookups.clear()
    r = closedloop.run(spec, "regulate", duration=0.1, params=P, gains=G, estimator=est)
    assert r.law == "bs_quat" and lookups == []
    assert laws.build_step(spec, P, G).name() == "bs_quat_step"
    assert laws.initial_state(spec, P, G) == [] and laws.reference(spec, (0.1, 0, 0))[:1] != []
    assert estimators.NumericEstimator(est, P, G).name == "madgwick" and lookups == []
    assert laws.initial_state("afbs_quat", P, G) == laws.initial_state(registry.REGISTRY["afbs_quat"], P, G)


def test_names_still_work_and_unknown_names_are_refused():
    assert laws.resolve("bs_euler") is registry.get("bs_euler")
    assert estimators.resolve("mahony") is est_registry.get("mahony")
    with pytest.raises(ValueError, match="unknown law 'nope'"):
        closedloop.run("nope", duration=0.1)
    with pytest.raises(ValueError, match="unknown estimator 'nope'"):
        estimators.NumericEstimator("nope")
