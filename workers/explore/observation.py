"""What the robot can observe: groundings of its predicates, measured in the world."""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence

from domains_store.model import Atom, KnowledgeBase
from workers.world import GeometricWorld, World


def relevant_atoms(
    kb: KnowledgeBase, objects: Sequence[str], predicates: Sequence[str] = ()
) -> tuple[Atom, ...]:
    """Every type-correct grounding of the allowed predicates (all if none are given) over
    `objects`, sorted."""
    return _relevant_atoms(kb, tuple(sorted(set(objects))), tuple(sorted(set(predicates))))


@functools.lru_cache(maxsize=128)
def _relevant_atoms(
    kb: KnowledgeBase, objects: tuple[str, ...], predicates: tuple[str, ...]
) -> tuple[Atom, ...]:
    allowed = set(predicates)
    out: list[Atom] = []
    for pred in kb.domain.predicates:
        if allowed and pred.name not in allowed:
            continue
        domains = [[o for o in objects if kb.fits(o, p.type)] for p in pred.params]
        out.extend(Atom(pred.name, tuple(args)) for args in itertools.product(*domains))
    return tuple(sorted(out))


def observe_state(
    world: World, kb: KnowledgeBase, objects: Sequence[str], skip: Sequence[str] = ()
) -> frozenset[Atom]:
    """The robot's view of the world now: every atom of its predicates (but those in `skip`,
    which are not even measured) over `objects` (plus constants and known positions) that
    holds. A world without geometry hands over its whole state, which is the same thing
    without the enumeration."""
    known = {p.name for p in kb.domain.predicates} - set(skip)
    if not isinstance(world, GeometricWorld):
        return frozenset(a for a in world.state() if a.predicate in known)
    for p in kb.positions:  # a geometric world must know where named positions are
        world.add_position(p)
    names = sorted(set(objects) | {c for c, _ in kb.domain.constants} | set(kb.position_index))
    atoms = relevant_atoms(kb, names)
    if skip:
        atoms = tuple(a for a in atoms if a.predicate in known)
    return world.state(atoms)


def observe_positions(
    world: World, kb: KnowledgeBase, objects: Sequence[str], positions: Sequence[str]
) -> frozenset[Atom]:
    """The atoms that mention one of `positions` and hold now (over `objects`, constants and
    those positions): what the robot learns by looking at freshly sampled positions."""
    if not positions or not isinstance(world, GeometricWorld):
        return frozenset()
    for name in positions:
        world.add_position(kb.position_index[name])
    wanted = set(positions)
    names = sorted(set(objects) | {c for c, _ in kb.domain.constants} | wanted)
    atoms = [a for a in relevant_atoms(kb, names) if wanted.intersection(a.args)]
    return world.state(atoms)
