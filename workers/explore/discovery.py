"""Precondition discovery (Algorithm 3): unmodelled side effects that later actions rely on."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from domains_store.model import Atom, KnowledgeBase, Literal
from workers.explore.completion import Completion
from workers.explore.context import ExplorationContext
from workers.explore.observation import relevant_atoms
from workers.explore.step import Step


@dataclass(frozen=True, order=True)
class Candidate:
    """A side effect seen after the action at `index` of the main sequence (-1: the fill
    before the first key action), as the literal that became true."""

    index: int
    literal: Literal


def _declared(kb: KnowledgeBase, steps: Sequence[Step]) -> set[Literal]:
    out: set[Literal] = set()
    for s in steps:
        out.update(kb.domain.action(s.action).ground(s.args).effects)
    return out


def _changes(
    before: frozenset[Atom], after: frozenset[Atom], atoms: Sequence[Atom]
) -> list[Literal]:
    out = []
    for a in atoms:
        was, now = a in before, a in after
        if was != now:
            out.append(Literal(a, now))
    return out


def discover_preconditions(
    ctx: ExplorationContext,
    kb: KnowledgeBase,
    completion: Completion,
    objects: Sequence[str],
    predicates: Sequence[str] = (),
) -> list[Candidate]:
    """Side effects of a successful sequence that are candidates for preconditions.

    Measures the relevant atoms before the sequence, after its fill and after each main
    action (restoring saved states, so nothing is simulated twice); a change that is not a
    declared effect of what just ran is a candidate. Then the three filters: goal atoms,
    side effects of the last action, and toggled candidates (set and later unset, or the
    reverse) are removed, as are duplicates."""
    atoms = relevant_atoms(kb, objects, predicates)
    ctx.counters["discovery_atoms"] = len(atoms)
    run = ctx.run_sequence(kb, (), stop_at_goal=False)
    measured = ctx.world.state(atoms)
    raw: list[Candidate] = []
    prefix: list[Step] = []
    blocks: list[tuple[int, list[Step]]] = []
    if completion.pre:
        blocks.append((-1, list(completion.pre)))
    blocks.extend((i, [s]) for i, s in enumerate(completion.main))
    for index, block in blocks:
        prefix.extend(block)
        run = ctx.run_sequence(kb, prefix, stop_at_goal=False)
        if run.failed_at is not None:
            raise RuntimeError(f"sequence failed during discovery: {run.reason}")
        after = ctx.world.state(atoms)
        declared = _declared(kb, block)
        for lit in _changes(measured, after, atoms):
            if lit not in declared:
                raw.append(Candidate(index, lit))
        measured = after
    return filter_candidates(raw, ctx.goal, len(completion.main) - 1)


def filter_candidates(
    raw: Sequence[Candidate], goal: Sequence[Literal], last_index: int
) -> list[Candidate]:
    """The paper's three filters plus duplicate removal, in that order."""
    goal_set = set(goal)
    kept = [c for c in raw if c.literal not in goal_set]
    kept = [c for c in kept if c.index != last_index]
    toggled: set[int] = set()
    for j, c in enumerate(kept):
        for i in range(j):
            if i not in toggled and kept[i].literal == c.literal.negate():
                toggled.update((i, j))
                break
    kept = [c for k, c in enumerate(kept) if k not in toggled]
    seen: set[Literal] = set()
    out = []
    for c in kept:
        if c.literal not in seen:
            seen.add(c.literal)
            out.append(c)
    return out
