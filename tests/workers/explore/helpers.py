"""Damaged test domains (tests/pddl, or IPC ones when present) for exploration tests."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace

from domains_store import (
    Domain,
    KnowledgeBase,
    Literal,
    Problem,
    parse_domain,
    parse_literals,
    parse_problem,
)
from tests.conftest import domain_dir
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
    name: str, instance: int, action: str, predicate: str, goal: str
) -> tuple[SymbolicWorld, KnowledgeBase, tuple[Literal, ...], Domain, Problem]:
    folder = domain_dir(name)
    truth = parse_domain((folder / "domain.pddl").read_text())
    problem = parse_problem((folder / f"instance-{instance}.pddl").read_text(), truth)
    robot = remove_effect(truth, action, predicate)
    world = SymbolicWorld(truth, problem)
    kb = KnowledgeBase(robot, problem.objects, scene=name)
    return world, kb, tuple(parse_literals(goal)), truth, problem


def last_json_line_per_hashseed(
    script: str, hashseeds: tuple[str, ...], timeout: float
) -> list[dict[str, object]]:
    """Run `script` in a fresh interpreter per PYTHONHASHSEED; the JSON of each run's last line."""
    outs = []
    for hashseed in hashseeds:
        env = {**os.environ, "PYTHONHASHSEED": hashseed}
        proc = subprocess.run(
            [sys.executable, "-c", script],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
            check=True,
        )
        outs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return outs
