"""Problems measured in the live simulated scene (the initial knowledge is
`scenarios.knowledge`, from the scene's data)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from domains_store.model import Atom, KnowledgeBase, Literal, Problem

if TYPE_CHECKING:
    from workers.sim.world import SimWorld


def problem_from_world(
    world: SimWorld,
    kb: KnowledgeBase,
    goal: Sequence[Literal],
    atoms: Sequence[Atom] | None = None,
    name: str = "sim-problem",
) -> Problem:
    """A problem over the KB's objects and positions whose initial state is measured in
    `world` now: the true atoms among `atoms` (default: every typed grounding of the domain's
    predicates over the world's names). The world learns the KB's positions first."""
    for p in kb.positions:
        world.add_position(p)
    init = world.state(world.candidate_atoms() if atoms is None else tuple(atoms))
    constants = {c for c, _ in kb.domain.constants}
    objects = dict(kb.objects)
    for p in kb.positions:
        if p.name not in constants:
            objects.setdefault(p.name, ("position",))
    return Problem(
        name=name,
        domain_name=kb.domain.name,
        objects=tuple(sorted(objects.items())),
        init=init,
        goal=tuple(goal),
    )
