"""What bounds the MCTS baseline's memory: the cache bounded in bytes, the shared atom sets."""

from __future__ import annotations

import sys

import pytest

from domains_store import Atom
from workers.explore.mcts_memory import ByteBoundedCache, SharedSets, approx_bytes


def test_approx_bytes_counts_what_an_entry_reaches_once() -> None:
    atom = Atom("on", ("cube1", "table"))
    one = approx_bytes((atom, True))
    assert one > sys.getsizeof((atom, True)) + sys.getsizeof("cube1")
    # The same atom twice is counted once, a second equal atom twice.
    assert approx_bytes(((atom, True), (atom, False))) < 2 * one
    twin = Atom("on", ("cube1", "table"))
    assert approx_bytes(((atom, True), (twin, False))) > approx_bytes(((atom, True), (atom, False)))
    assert approx_bytes({"a": [1, 2]}) > sys.getsizeof({"a": [1, 2]})


def test_the_cache_keeps_its_bytes_under_the_bound_dropping_the_least_recently_used() -> None:
    entry = approx_bytes(("k0",)) + approx_bytes((0,) * 10)
    cache: ByteBoundedCache[tuple[str], tuple[int, ...]] = ByteBoundedCache(3 * entry + entry // 2)
    for i in range(3):
        cache.put((f"k{i}",), (i,) * 10)
    assert len(cache) == 3 and cache.bytes <= cache.max_bytes
    assert cache.get(("k0",)) == (0,) * 10  # now the most recently used
    cache.put(("k3",), (3,) * 10)
    assert len(cache) == 3 and cache.bytes <= cache.max_bytes
    assert cache.get(("k1",)) is None  # the least recently used went
    assert cache.get(("k0",)) == (0,) * 10 and cache.get(("k3",)) == (3,) * 10
    cache.put(("big",), tuple(range(1000)))  # larger than the bound: not kept, nothing dropped
    assert cache.get(("big",)) is None and len(cache) == 3
    cache.put(("k0",), (7,) * 10)  # a new value for a key replaces the old one's bytes
    assert cache.get(("k0",)) == (7,) * 10 and len(cache) == 3
    assert cache.bytes == sum(approx_bytes((k,)) + approx_bytes(v) for k, v in _items(cache))
    with pytest.raises(ValueError):
        ByteBoundedCache(-1)


def _items(cache: ByteBoundedCache[tuple[str], tuple[int, ...]]) -> list[tuple[str, object]]:
    return [(k[0], v) for k, (v, _) in cache._entries.items()]


def test_shared_sets_give_one_copy_while_it_is_held() -> None:
    shared: SharedSets[str] = SharedSets()
    first = frozenset({"a", "b"})
    again = frozenset({"b", "a"})
    assert shared.intern(first) is first
    assert shared.intern(again) is first and len(shared) == 1
    shared.release(again)
    assert len(shared) == 1  # one holder left
    shared.release(first)
    assert len(shared) == 0  # the last holder let it go
    assert shared.intern(again) is again  # a new copy from then on
    shared.release(frozenset({"never"}))  # ignored
    assert len(shared) == 1
