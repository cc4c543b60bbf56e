"""Event streams that hold nothing: many open streams of a queued job leave the database pool
free for every other route, and the caps answer 429 and 503 with Retry-After. A real server
(uvicorn in a thread) and real concurrent clients."""

from __future__ import annotations

import asyncio
import threading
import time
import uuid
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import uvicorn

from app.main import create_app
from domains_store.db.models import Job
from domains_store.settings import Settings
from tests.app.conftest import free_port, new_domain

#: streams opened at once: more than the pool's 10 + 20 connections
STREAMS = 60


@pytest.fixture(scope="module")
def server(settings: Settings) -> Iterator[tuple[str, Any]]:
    capped = settings.model_copy(
        update={"max_streams": STREAMS + 5, "max_streams_per_client": STREAMS}
    )
    app = create_app(capped, reconciler=False)
    port = free_port()
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning")
    srv = uvicorn.Server(config)
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    for _ in range(200):
        if srv.started:
            break
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}", app.state.services
    srv.should_exit = True
    thread.join(10)


def _queued_job(services: Any) -> str:
    domain = new_domain(services, "streams")
    job_id = str(uuid.uuid4())
    with services.sessions() as s:
        s.add(
            Job(
                id=job_id,
                kind="goal",
                domain=domain,
                scene="pantry",
                status="queued",
                request={"goal": "(inside container1 cube1)", "domain": domain, "scene": "pantry"},
                progress={},
            )
        )
        s.commit()
    return job_id


async def _open(client: httpx.AsyncClient, url: str, opened: asyncio.Event) -> int:
    async with client.stream("GET", url) as r:
        if r.status_code != 200:
            return r.status_code
        async for line in r.aiter_lines():
            if line.startswith("retry:"):
                opened.set()
                await asyncio.sleep(30)  # stays open until cancelled
    return 200


def test_open_streams_hold_no_connection_and_the_caps_answer(server) -> None:  # type: ignore[no-untyped-def]
    base, services = server
    job_id = _queued_job(services)
    url = f"{base}/jobs/{job_id}/events"
    pool = services.engine.pool

    async def run() -> None:
        limits = httpx.Limits(max_connections=STREAMS + 20)
        async with httpx.AsyncClient(timeout=20, limits=limits) as client:
            events = [asyncio.Event() for _ in range(STREAMS)]
            tasks = [asyncio.create_task(_open(client, url, e)) for e in events]
            await asyncio.wait_for(asyncio.gather(*(e.wait() for e in events)), 20)
            assert services.streams.open_streams == STREAMS
            # the pool is free: nothing checked out while the streams wait
            assert pool.checkedout() <= 1, pool.status()
            t0 = time.perf_counter()
            r = await client.get(f"{base}/domains")
            assert r.status_code == 200 and time.perf_counter() - t0 < 2.0
            r = await client.get(f"{base}/jobs/{job_id}")
            assert r.status_code == 200
            # this client has its share
            over = await client.get(url)
            assert over.status_code == 429 and over.headers["Retry-After"], over.text
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
        for _ in range(100):
            if services.streams.open_streams == 0:
                break
            await asyncio.sleep(0.05)
        assert services.streams.open_streams == 0, "closed streams are let go"

    asyncio.run(run())


def test_the_service_wide_cap_answers_503(server) -> None:  # type: ignore[no-untyped-def]
    base, services = server
    hub = services.streams
    hub.max_streams, saved = hub.open_streams, hub.max_streams
    try:
        r = httpx.get(f"{base}/jobs/{_queued_job(services)}/events", timeout=10)
        assert r.status_code == 503 and "maximum" in r.json()["detail"]
        assert r.headers["Retry-After"]
    finally:
        hub.max_streams = saved


def test_a_stream_ends_with_its_job(server) -> None:  # type: ignore[no-untyped-def]
    from domains_store.db.lifecycle import publish_event

    base, services = server
    job_id = _queued_job(services)
    prefix = services.settings.redis_prefix
    publish_event(services.redis, prefix, job_id, {"type": "status", "status": "running"})

    def later() -> None:
        time.sleep(0.5)
        publish_event(services.redis, prefix, job_id, {"type": "result", "outcome": "learned"})
        publish_event(services.redis, prefix, job_id, {"type": "end", "status": "succeeded"})

    threading.Thread(target=later, daemon=True).start()
    with httpx.stream("GET", f"{base}/jobs/{job_id}/events", timeout=20) as r:
        kinds = [
            line.removeprefix("event: ") for line in r.iter_lines() if line.startswith("event:")
        ]
    assert kinds == ["status", "result", "end"]
    # resumed after the first: only what came later
    headers = {"Last-Event-ID": "0"}
    with httpx.stream("GET", f"{base}/jobs/{job_id}/events", headers=headers, timeout=20) as r:
        ids = [line for line in r.iter_lines() if line.startswith("id:")]
    assert ids == ["id: 1", "id: 2"]
