"""The positions one exploration samples: temporary position objects and where each was drawn."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from domains_store.model import KnowledgeBase, Position


@dataclass(frozen=True)
class Anchor:
    """Where a sampled position was drawn: in the box of `entity` inflated by `inflation`, at
    `fractions` of each side, so it can be drawn again where that box is later."""

    entity: str
    fractions: tuple[float, float, float]
    inflation: float


class PositionPool:
    """Temporary positions (`sample-<n>`, numbered in the order they were made) of one run,
    with the anchor of each that was drawn in an entity's box. Positions are only ever added
    (MCTS forgets the tries that did not fit); a knowledge base learns of one only through
    `add_to`, as an object of the scene's `position_type`."""

    def __init__(self, position_type: str) -> None:
        self.position_type = position_type
        self._positions: dict[str, Position] = {}
        self._anchors: dict[str, Anchor] = {}
        self._made = 0

    def new(self, xyz: tuple[float, float, float], anchor: Anchor | None = None) -> Position:
        """A fresh temporary position at `xyz` (drawn at `anchor`, if given), now in the pool."""
        self._made += 1
        p = Position(f"sample-{self._made}", xyz)
        self._positions[p.name] = p
        if anchor is not None:
            self._anchors[p.name] = anchor
        return p

    def __contains__(self, name: object) -> bool:
        return name in self._positions

    def get(self, name: str) -> Position | None:
        """The temporary position `name`, or None if the pool has none of that name."""
        return self._positions.get(name)

    def anchor(self, name: str) -> Anchor | None:
        """Where position `name` was drawn, or None if it was not drawn in an entity's box."""
        return self._anchors.get(name)

    def forget(self, name: str) -> None:
        """Drop position `name` (and its anchor) from the pool; its number is not reused."""
        self._positions.pop(name, None)
        self._anchors.pop(name, None)

    def add_to(self, kb: KnowledgeBase, names: Iterable[str]) -> KnowledgeBase:
        """`kb` plus those of `names` that are temporary positions it lacks, as objects of
        `position_type` (added in name order, so the result does not depend on `names`'s)."""
        for name in sorted(set(names)):
            p = self._positions.get(name)
            if p is not None and name not in kb.position_index:
                kb = kb.with_position(p).with_object_types(name, [self.position_type])
        return kb
