"""The protocol every world the robot can act in implements (PyBullet or physics-free)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from domains_store.model import Atom, Literal


@dataclass(frozen=True)
class ExecResult:
    """Outcome of executing one basic action.

    On failure `reason` says why in words and `failed` names the precondition (or, for
    verified execution, the effect) that did not hold, when there is one.
    """

    success: bool
    reason: str = ""
    failed: Literal | None = None
    sim_time_s: float = 0.0


@runtime_checkable
class World(Protocol):
    """A world: states can be saved and restored, basic actions executed, atoms tested.

    `execute` takes the basic action's name and one value per parameter (an object name, or
    for continuous parameters a number or a vector). `holds` never changes the world.
    """

    name: str

    def save(self) -> int: ...

    def restore(self, state_id: int) -> None: ...

    def free(self, state_id: int) -> None: ...

    def execute(self, action: str, args: Sequence[object]) -> ExecResult: ...

    def holds(self, atom: Atom) -> bool: ...

    def state(self, atoms: Sequence[Atom] | None = None) -> frozenset[Atom]: ...

    def objects_near(self, entities: Sequence[str], radius: float) -> tuple[str, ...]: ...

    def close(self) -> None: ...
