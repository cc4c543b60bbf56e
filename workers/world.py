"""What a world the robot can act in provides: every world (`World`, PyBullet or
physics-free), and a world with geometry in addition (`GeometricWorld`, the PyBullet one)."""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

from domains_store.model import Atom, HiddenValue, Literal, Position

#: One argument of a basic action: an object name, or a named position with its coordinates.
Arg = str | Position
#: An axis-aligned box: ((x0, y0, z0), (x1, y1, z1)).
Box = tuple[tuple[float, float, float], tuple[float, float, float]]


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
    the planner never sees (e.g. `?direction` and `?distance` of `move`, declared by
    `continuous_parameters`), keyed by name. `holds` and `state` never change the world (no
    simulation steps in a query). `sim_time_s` is the simulated time so far (0 without physics).

    A world that is not a `GeometricWorld` has no places: every object is near every other
    (`objects_near`), and `state()` is its whole state, cheap to take.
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

    def continuous_parameters(self, action: str) -> tuple[ContinuousParam, ...]: ...

    @property
    def sim_time_s(self) -> float: ...

    def close(self) -> None: ...


class GeometricWorld(World):
    """A world with geometry (the PyBullet one): named positions have coordinates, entities
    have boxes, the arm has a base height, and a fixed camera takes pictures.

    Worlds declare it by inheritance; callers test `isinstance(world, GeometricWorld)`.
    """

    @abc.abstractmethod
    def add_position(self, position: Position) -> None:
        """Make a named position known (its coordinates), so actions and atoms can name it."""

    @abc.abstractmethod
    def remove_position(self, name: str) -> None:
        """Forget a named position made known by `add_position`; unknown names are ignored."""

    @abc.abstractmethod
    def bounding_box(self, entity: str) -> Box:
        """The entity's box now; KeyError for an unknown entity."""

    def receptacle(self, entity: str) -> Box | None:
        """Where a place into the entity puts things, when that is a part of its box that is
        not found by inflating the box (a drawer's bin, out of its cupboard, as it is now);
        None when it is the box. KeyError for an unknown entity."""
        self.bounding_box(entity)
        return None

    @property
    @abc.abstractmethod
    def arm_base_z(self) -> float:
        """Height of the arm's base above the floor."""

    @abc.abstractmethod
    def camera(self, width: int, height: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The picture camera's view and projection matrices (4x4, column-major, OpenGL)."""

    @abc.abstractmethod
    def snapshot_png(self, path: str | Path, width: int = 800, height: int = 600) -> None:
        """Render the current state from the camera to a PNG file."""

    @abc.abstractmethod
    def label_anchors(self) -> list[tuple[str, str, tuple[float, float, float]]]:
        """(name, kind, point) of what a picture names: objects and named positions."""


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
