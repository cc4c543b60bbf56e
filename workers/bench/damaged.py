"""Damaged domains: a true domain with one effect or precondition taken away, for exploration.

The world runs the true domain; the robot's knowledge has the damaged copy, so a goal that needs
the lost effect has no plan (case C1) and exploration must find it again. Used by the exploration
tests and by `workers.bench.compare_mcts`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from domains_store import (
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
    actions = tuple(
        replace(a, effects=tuple(e for e in a.effects if e.atom.predicate != predicate))
        if a.name == action
        else a
        for a in domain.actions
    )
    return replace(domain, actions=actions)


def remove_precondition(domain: Domain, action: str, predicate: str) -> Domain:
    """`domain` with `action` no longer requiring atoms of `predicate`."""
    actions = tuple(
        replace(a, preconditions=tuple(p for p in a.preconditions if p.atom.predicate != predicate))
        if a.name == action
        else a
        for a in domain.actions
    )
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
