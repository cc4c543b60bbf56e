"""The API's caches are bounded in bytes (METASKILL_CACHE_MB), not only in entries."""

from __future__ import annotations

from fastapi.testclient import TestClient

from app.main import create_app
from app.state import LRU, deep_size
from domains_store.settings import Settings


def test_an_lru_drops_the_least_recently_used_beyond_its_bytes() -> None:
    cache = LRU(100, max_bytes=1000, weigh=len)
    for i in range(5):
        cache.put(i, b"x" * 300)
    # three of 300 bytes fit in 1000; the oldest two went
    assert len(cache) == 3 and cache.bytes == 900
    assert cache.get(0) is None and cache.get(1) is None and cache.get(4) is not None
    cache.get(2)  # used: kept over 3
    cache.put("new", b"y" * 300)
    assert cache.get(3) is None and cache.get(2) is not None
    cache.put("huge", b"z" * 5000)  # heavier than the whole cache: not kept, nothing dropped
    assert cache.get("huge") is None and len(cache) == 3
    cache.put(2, b"w" * 10)  # replacing a key reweighs it
    assert cache.bytes == 610


def test_an_lru_is_also_bounded_in_entries() -> None:
    cache = LRU(2)
    for i in range(4):
        cache.put(i, i)
    assert len(cache) == 2 and cache.get(3) == 3 and cache.get(0) is None


def test_deep_size_counts_what_an_object_holds() -> None:
    small = {"a": [1, 2, 3]}
    big = {"a": ["x" * 10_000 for _ in range(10)]}
    assert deep_size(big) > 100_000 > deep_size(small) > 0
    shared = "s" * 50_000
    assert deep_size([shared, shared]) < deep_size([shared, "t" * 50_000])


def test_the_services_caches_share_the_configured_budget(settings: Settings) -> None:
    app = create_app(settings.model_copy(update={"cache_mb": 8}), reconciler=False)
    with TestClient(app) as client:
        services = client.app.state.services  # type: ignore[attr-defined]
        budgets = [
            c.max_bytes for c in (services.kb_cache, services.page_cache, services.goal_cache)
        ]
        assert sum(budgets) == 8 * 2**20
        # many distinct version pages: the page cache stays within its share
        for offset in range(60):
            assert client.get(f"/domains/pantry/versions?offset={offset}&limit=1").status_code in (
                200,
                404,
            )
        assert services.page_cache.bytes <= services.page_cache.max_bytes
        page = services.page_cache
        page.put("filler", b"x" * (page.max_bytes - 10))
        assert page.bytes <= page.max_bytes and page.get("filler") is not None
