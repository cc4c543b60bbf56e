"""A memo of planner results keyed by (domain hash, objects, initial state, goal)."""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import replace

from domains_store.model import Domain
from domains_store.serialize import domain_hash
from workers.planning.base import Planner, PlanningTask, PlanResult, PlanStatus


class _DomainHashes:
    """Domain hash per domain object, so a cache hit never re-serialises the domain."""

    def __init__(self, size: int = 64) -> None:
        self._by_id: OrderedDict[int, tuple[Domain, str]] = OrderedDict()
        self._size = size

    def get(self, domain: Domain) -> str:
        hit = self._by_id.get(id(domain))
        if hit is not None and hit[0] is domain:
            self._by_id.move_to_end(id(domain))
            return hit[1]
        h = domain_hash(domain)
        self._by_id[id(domain)] = (domain, h)  # keeps `domain` alive, so its id stays unique
        if len(self._by_id) > self._size:
            self._by_id.popitem(last=False)
        return h


class CachingPlanner:
    """Wraps a planner; solved and unsolvable answers are memoised (timeouts and errors are
    not, since another try may succeed). Thread-safe; least recently used entries go first."""

    def __init__(self, inner: Planner, max_entries: int = 100_000) -> None:
        self.inner = inner
        self.name = inner.name
        self.max_entries = max_entries
        self._memo: OrderedDict[tuple[object, ...], PlanResult] = OrderedDict()
        self._hashes = _DomainHashes()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def key(self, task: PlanningTask) -> tuple[object, ...]:
        return (
            self._hashes.get(task.domain),
            task.objects,
            task.init,
            task.goal,
            task.function_values,
            task.minimize_cost,
        )

    def solve(self, task: PlanningTask, timeout_s: float = 10.0) -> PlanResult:
        t0 = time.perf_counter()
        key = self.key(task)
        with self._lock:
            hit = self._memo.get(key)
            if hit is not None:
                self._memo.move_to_end(key)
                self.hits += 1
                return replace(hit, cached=True, time_s=time.perf_counter() - t0)
        result = self.inner.solve(task, timeout_s)
        with self._lock:
            self.misses += 1
            if result.status in (PlanStatus.SOLVED, PlanStatus.UNSOLVABLE):
                self._memo[key] = result
                if len(self._memo) > self.max_entries:
                    self._memo.popitem(last=False)
        return result

    @property
    def hit_rate(self) -> float:
        total = self.hits + self.misses
        return self.hits / total if total else 0.0

    def clear(self) -> None:
        with self._lock:
            self._memo.clear()
            self.hits = self.misses = 0

    def close(self) -> None:
        self.inner.close()
