"""The protocol every world the robot can act in implements (PyBullet or physics-free)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from domains_store.model import Atom, HiddenValue, Literal, Position

#: One argument of a basic action: an object name, or a named position with its coordinates.
Arg = str | Position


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

    `execute` takes the basic action's name, one value per PDDL parameter (an object name, or a
    `Position` for position parameters), and values for the skill's continuous parameters that
    the planner never sees (e.g. `?direction` and `?distance` of `move`), keyed by name.
    `holds` and `state` never change the world (no simulation steps in a query).
    """

    name: str

    def save(self) -> int: ...

    def restore(self, state_id: int) -> None: ...

    def free(self, state_id: int) -> None: ...

    def execute(
        self, action: str, args: Sequence[Arg], continuous: Mapping[str, HiddenValue] | None = None
    ) -> ExecResult: ...

    def holds(self, atom: Atom) -> bool: ...

    def state(self, atoms: Sequence[Atom] | None = None) -> frozenset[Atom]: ...

    def objects_near(self, entities: Sequence[str], radius: float) -> tuple[str, ...]: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class ContinuousParam:
    """A skill parameter the planner never sees, sampled by exploration.

    `kind` is "scalar" (a float in [low, high]) or "vector" (one of `choices`, e.g. unit
    directions). `default` is used when a plan step has no value for it.
    """

    name: str
    kind: str
    low: float = 0.0
    high: float = 0.0
    choices: tuple[tuple[float, ...], ...] = ()
    default: HiddenValue = 0.0
