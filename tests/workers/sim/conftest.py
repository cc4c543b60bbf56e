"""Fixtures of the simulation tests: one scene build per module, reset by restoreState."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from domains_store.model import Atom, KnowledgeBase, Position
from scenarios.table import get_scenario
from workers.sim.oracle import open_for
from workers.sim.world import SimWorld


@dataclass
class Sim:
    """A world, its KB, and the id of its initial state."""

    world: SimWorld
    kb: KnowledgeBase
    initial: int

    def reset(self) -> SimWorld:
        self.world.restore(self.initial)
        return self.world

    def holds(self, predicate: str, *args: str) -> bool:
        return self.world.holds(Atom(predicate, tuple(args)))

    def run(self, action: str, *args: str | Position, **continuous: object) -> bool:
        res = self.world.execute(action, list(args), continuous or None)  # type: ignore[arg-type]
        assert res.success, f"{action} {args}: {res.reason}"
        return res.success


def _open(scenario: str) -> Sim:
    world, kb = open_for(get_scenario(scenario))
    return Sim(world, kb, world.save())


@pytest.fixture(scope="module")
def sim() -> Iterator[Sim]:
    """The base scene (scenario c1's world, with the positions of the scenario table)."""
    s = _open("c1")
    yield s
    s.world.close()


@pytest.fixture
def fresh(sim: Sim) -> Sim:
    """The module's world, restored to its initial state."""
    sim.reset()
    return sim
