"""The robot's initial knowledge of a simulated scene, and problems from the live scene."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

from domains_store.model import Action, Atom, Domain, KnowledgeBase, Literal, Position, Problem
from domains_store.pddl_parse import parse_domain
from scenarios.catalog import SceneInfo

if TYPE_CHECKING:
    from workers.sim.world import SimWorld

NAV_ACTIONS = ("nav-in-reach", "nav-at")
ORIGIN = Position("origin", (0.0, 0.0, 0.0))


def initial_domain(scene: SceneInfo, domain_file: str) -> Domain:
    """The scene's initial domain; the navigation actions' deletions of where the robot was
    become unchecked effects (the world cannot observe "not where I was")."""
    domain = parse_domain(scene.read(domain_file))
    actions: list[Action] = []
    for a in domain.actions:
        if a.name in NAV_ACTIONS:
            unchecked = tuple(
                lit for lit in a.effects if not lit.positive and "?current_pos" in lit.atom.args
            )
            a = replace(a, unchecked_effects=unchecked)
        actions.append(a)
    return replace(domain, actions=tuple(actions))


def initial_kb(
    domain: Domain, object_types: dict[str, tuple[str, ...]], scene: str
) -> KnowledgeBase:
    """The KB of the basic skills over the scene's entities (the constants robot1, origin,
    grasp0 and grasp1 stay in the domain), knowing the position `origin`."""
    constants = {c for c, _ in domain.constants}
    objects = tuple(
        sorted(
            (o, t) for o, t in object_types.items() if o not in constants and "position" not in t
        )
    )
    return KnowledgeBase(domain=domain, objects=objects, positions=(ORIGIN,), scene=scene)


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
