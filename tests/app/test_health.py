"""/health tells the truth: workers are counted from live heartbeats (also after Redis lost its
data), the status is `degraded` with the reason when a backend is down or no worker is alive,
and 503 only when no job can be accepted."""

from __future__ import annotations

import time
import uuid
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from domains_store.db.lifecycle import workers_alive_key
from domains_store.settings import Settings
from tests.app.conftest import Workers, settings_env, wait_for


@pytest.fixture
def own(settings: Settings) -> Iterator[TestClient]:
    """The app on a queue (and worker set) of its own."""
    mine = settings.model_copy(update={"redis_prefix": f"h-{uuid.uuid4().hex[:8]}"})
    with TestClient(create_app(mine, reconciler=False)) as c:
        yield c


def _health(c: TestClient) -> dict:  # type: ignore[type-arg]
    r = c.get("/health")
    body: dict = r.json()  # type: ignore[type-arg]
    body["code"] = r.status_code
    return body


def test_no_worker_alive_is_degraded_but_accepting(own: TestClient) -> None:
    h = _health(own)
    assert h["code"] == 200 and h["status"] == "degraded" and h["workers"] == 0, h
    assert any("no worker alive" in r for r in h["reasons"]), h


def test_workers_are_counted_from_heartbeats(own: TestClient) -> None:
    settings: Settings = own.app.state.services.settings  # type: ignore[attr-defined]
    redis = own.app.state.services.redis  # type: ignore[attr-defined]
    key = workers_alive_key(settings.redis_prefix)
    workers = Workers(settings_env(settings))
    workers.start()
    try:
        h = wait_for(lambda: (h := _health(own))["workers"] == 1 and h, 30, 0.2, "a worker")
        assert h["status"] == "ok" and h["reasons"] == [] and h["code"] == 200, h
        # Redis loses its data (restarted empty): the worker is counted again at its next
        # heartbeat (every 5 s), although RQ's own registry of workers is not rebuilt
        for k in redis.scan_iter(f"{settings.redis_prefix}:*"):
            redis.delete(k)
        redis.delete(key)
        assert _health(own)["workers"] == 0
        wait_for(lambda: _health(own)["workers"] == 1, 15, 0.2, "the worker counted again")
        # an entry whose heartbeat is older than the limit is not counted
        redis.zadd(key, {"dead-worker": time.time() - 1})
        assert _health(own)["workers"] == 1
    finally:
        workers.stop_all()
