"""symquad's bounded adaptation of the fuzzy adaptive laws (docs/guides/simulation.md "Bounded adaptation"), one
definition for afibs_euler and afbs_quat: the projection box of the state (integral errors,
rule centres, inertia estimates), the centres' bound applied by the rule bases' own update,
the projection of the rest after each explicit Euler step, and the freeze while a rotor clips.
The gains are the registry's ``registry.bounded_adaptation``; ``projection = false`` is the
thesis-exact law."""
from __future__ import annotations

import dataclasses
from typing import Mapping

from ..ops import CASADI
from . import fuzzy


def on(G: Mapping) -> bool:
    return bool(G.get("projection", False))


def state_bounds(P: Mapping, G: Mapping, integrals_at: int | None, centres_at: int,
                 xi_at: int) -> list[tuple[int, int, float, float]]:
    """The box of a state laid out as [3 integral errors at ``integrals_at`` (or none), 27 rule
    centres at ``centres_at``, 3 inertia estimates at ``xi_at``], (offset, n, lo, hi) per
    group; [] for the thesis-exact law."""
    if not on(G):
        return []
    groups = []
    if integrals_at is not None:
        groups += [(integrals_at + i, 1, -G["integral_max"][i], G["integral_max"][i]) for i in range(3)]
    groups += [(centres_at + 9 * i, 9, -G["eta_max"][i], G["eta_max"][i]) for i in range(3)]
    lo, hi = G["xi_bounds"]
    groups += [(xi_at + i, 1, lo * inertia, hi * inertia)
               for i, inertia in enumerate((P["Ixx"], P["Iyy"], P["Izz"]))]
    return groups


def centre_bound(G: Mapping, i: int):
    """|η̂ᵢₖ| <= eta_max[i], applied by the rule base's own update (``fuzzy.adapt(bound=...)``,
    which the generator's sparse update applies too); None for the thesis-exact law."""
    return G["eta_max"][i] if on(G) else None


def project(state_next, groups, centres_at: int, ops=CASADI):
    """The state after the update step projected onto ``groups``, except the rule centres
    (clamped by their update already: :func:`centre_bound`)."""
    centres = range(centres_at, centres_at + 27)
    rest = [g for g in groups if g[0] not in centres]
    return fuzzy.project_estimates(state_next, rest, ops) if rest else state_next


def freezes(G: Mapping) -> bool:
    """Adaptation (and integration) paused while a rotor clips: part of the bounded form."""
    return on(G) and bool(G.get("freeze_on_saturation", False))


@dataclasses.dataclass(frozen=True)
class Layout:
    """Where a law's state keeps what the bounded form bounds (declared with the law in the
    registry: ``Law(bounded=Layout(...))``)."""
    integrals_at: int | None
    centres_at: int
    xi_at: int

    def state_bounds(self, P: Mapping, G: Mapping) -> list[tuple[int, int, float, float]]:
        return state_bounds(P, G, self.integrals_at, self.centres_at, self.xi_at)

    def project(self, state_next, P: Mapping, G: Mapping, ops=CASADI):
        return project(state_next, self.state_bounds(P, G), self.centres_at, ops)
