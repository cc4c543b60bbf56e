"""Damaged domains: a true domain with one effect or precondition taken away, for exploration.

The world runs the true domain; the robot's knowledge has the damaged copy, so a goal that needs
the lost effect has no plan (case C1) and exploration must find it again. Used by the exploration
tests and by `workers.bench.compare_mcts`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from domains_store import (
    Action,
    Domain,
    KnowledgeBase,
    Literal,
    Problem,
    parse_domain,
    parse_literals,
    parse_problem,
)
from workers.symbolic.world import SymbolicWorld


def remove_effect(domain: Domain, action: str, predicate: str) -> Domain:
    """`domain` with `action` no longer producing atoms of `predicate`."""
    return _without(domain, action, "effects", predicate)


def remove_precondition(domain: Domain, action: str, predicate: str) -> Domain:
    """`domain` with `action` no longer requiring atoms of `predicate`."""
    return _without(domain, action, "preconditions", predicate)


def _without(domain: Domain, action: str, part: str, predicate: str) -> Domain:
    """`domain` whose action `action` has none of its literals of `predicate` in `part`
    (`effects` or `preconditions`); the other actions and the order are unchanged."""

    def kept(a: Action) -> dict[str, Any]:
        return {part: tuple(x for x in getattr(a, part) if x.atom.predicate != predicate)}

    actions = tuple(replace(a, **kept(a)) if a.name == action else a for a in domain.actions)
    return replace(domain, actions=actions)


def damaged(
    folder: Path, instance: int, action: str, predicate: str, goal: str
) -> tuple[SymbolicWorld, KnowledgeBase, tuple[Literal, ...], Domain, Problem]:
    """The domain in `folder` (domain.pddl, instance-N.pddl) run as a physics-free world, and a
    knowledge base whose `action` lost its `predicate` effect: (world, kb, goal, truth, problem).
    The kb's scene is the folder's name."""
    truth = parse_domain((folder / "domain.pddl").read_text())
    problem = parse_problem((folder / f"instance-{instance}.pddl").read_text(), truth)
    robot = remove_effect(truth, action, predicate)
    world = SymbolicWorld(truth, problem)
    kb = KnowledgeBase(robot, problem.objects, scene=folder.name)
    return world, kb, tuple(parse_literals(goal)), truth, problem
