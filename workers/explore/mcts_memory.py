"""What keeps the MCTS baseline's memory bounded: a cache bounded in bytes, shared atom sets."""

from __future__ import annotations

import sys
from collections import OrderedDict
from collections.abc import Hashable
from typing import Generic, TypeVar

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


def approx_bytes(obj: object) -> int:
    """About the bytes `obj` holds: its own and, once each, those of the containers, strings and
    slotted or plain objects it reaches (what a cache entry keeps alive, counted high, since
    strings and atoms shared with the rest of the process are counted too)."""
    seen: set[int] = set()
    total = 0
    stack = [obj]
    while stack:
        o = stack.pop()
        if id(o) in seen:
            continue
        seen.add(id(o))
        total += sys.getsizeof(o)
        if isinstance(o, dict):
            stack.extend(o.keys())
            stack.extend(o.values())
        elif isinstance(o, tuple | list | set | frozenset):
            stack.extend(o)
        elif not isinstance(o, str | bytes | int | float | bool | type(None)):
            stack.extend(_attributes(o))
    return total


def _attributes(o: object) -> list[object]:
    """The values of `o`'s instance attributes (its `__dict__` and its `__slots__`)."""
    out: list[object] = list(getattr(o, "__dict__", {}).values())
    for cls in type(o).__mro__:
        for name in getattr(cls, "__slots__", ()):
            if hasattr(o, name):
                out.append(getattr(o, name))
    return out


class ByteBoundedCache(Generic[K, V]):
    """A least-recently-used memo whose entries together hold at most `max_bytes`
    (`approx_bytes` of key and value). A value larger than the bound is not kept."""

    def __init__(self, max_bytes: int) -> None:
        if max_bytes < 0:
            raise ValueError(f"max_bytes must be at least 0, got {max_bytes}")
        self.max_bytes = max_bytes
        self.bytes = 0
        self._entries: OrderedDict[K, tuple[V, int]] = OrderedDict()

    def __len__(self) -> int:
        return len(self._entries)

    def get(self, key: K) -> V | None:
        """The value kept for `key` (now the most recently used), or None."""
        got = self._entries.get(key)
        if got is None:
            return None
        self._entries.move_to_end(key)
        return got[0]

    def put(self, key: K, value: V) -> None:
        """Keep `value` for `key`, dropping the least recently used entries until the bound
        holds. After: `bytes` <= `max_bytes`."""
        size = approx_bytes(key) + approx_bytes(value)
        old = self._entries.pop(key, None)
        if old is not None:
            self.bytes -= old[1]
        if size > self.max_bytes:
            return
        self._entries[key] = (value, size)
        self.bytes += size
        while self.bytes > self.max_bytes:
            _, (_, dropped) = self._entries.popitem(last=False)
            self.bytes -= dropped


class SharedSets(Generic[V]):
    """One shared copy of each distinct frozenset that nodes hold (many nodes observe equal
    states), kept while some node holds it: `intern` when a node takes a set, `release` when
    the node lets it go."""

    def __init__(self) -> None:
        self._sets: dict[frozenset[V], tuple[frozenset[V], int]] = {}

    def __len__(self) -> int:
        return len(self._sets)

    def intern(self, items: frozenset[V]) -> frozenset[V]:
        """The shared copy of `items` (equal to it), now held once more."""
        shared, holders = self._sets.get(items, (items, 0))
        self._sets[items] = (shared, holders + 1)
        return shared

    def release(self, items: frozenset[V]) -> None:
        """One holder of `items` lets it go; the last one's release forgets it. Before: it
        was interned (a set never interned is ignored)."""
        got = self._sets.get(items)
        if got is None:
            return
        shared, holders = got
        if holders <= 1:
            del self._sets[items]
        else:
            self._sets[items] = (shared, holders - 1)


__all__ = ["ByteBoundedCache", "SharedSets", "approx_bytes"]
