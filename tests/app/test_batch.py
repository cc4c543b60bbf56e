"""Job creation on both paths (the plain one, and with METASKILL_FAST_SUBMIT the group commit
and the hot paths) and coalesced head reads: many concurrent requests all get their job, every
202 is a row and a queue entry, and a failure fails its own requests with a clear error."""

from __future__ import annotations

import asyncio
import json
import zlib
from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import httpx
import pytest
from rq.job import Job as RQJob
from sqlalchemy import delete, select
from sqlalchemy.exc import OperationalError

from app import fast_submit, submissions
from app.batcher import Batcher
from app.main import create_app
from app.routes.goals import _submission
from app.schemas import GoalIn
from app.state import Services
from domains_store.db.models import Demonstration, Job
from domains_store.db.store import commit_version
from domains_store.model import Position
from domains_store.settings import Settings
from scenarios.knowledge import initial_kb
from tests.app.conftest import free_port, new_domain, unique

GOAL = {"scene": "pantry", "goal": "(holding cube1)"}


@pytest.fixture()
def own_queue(settings: Settings) -> Iterator[Settings]:
    """The settings with a queue of their own: no worker of the session takes these jobs
    (they would delay the flow tests' jobs)."""
    mine = settings.model_copy(update={"redis_prefix": unique("batch")})
    yield mine
    services = Services.create(mine)
    ids = services.queue.get_job_ids()
    with services.sessions() as s:  # else the session's reconciler re-enqueues them later
        s.execute(delete(Demonstration).where(Demonstration.job_id.in_(ids)))
        s.execute(delete(Job).where(Job.id.in_(ids)))
        s.commit()
    services.queue.empty()
    for key in services.redis.scan_iter(f"{mine.redis_prefix}:*", count=1000):
        services.redis.delete(key)
    services.close()


@pytest.fixture(params=[False, True], ids=["plain", "fast"])
def both(request: pytest.FixtureRequest, own_queue: Settings) -> Settings:
    """The settings with the plain path, then with METASKILL_FAST_SUBMIT."""
    return own_queue.model_copy(update={"fast_submit": request.param})


@pytest.fixture()
def fast(own_queue: Settings) -> Settings:
    return own_queue.model_copy(update={"fast_submit": True})


def _app_services(settings: Settings) -> Iterator[tuple[Any, Services]]:
    app = create_app(settings, reconciler=False)
    services: Services = app.state.services
    yield app, services
    services.close()


@pytest.fixture()
def app_services(both: Settings) -> Iterator[tuple[Any, Services]]:
    """The app and its services, on each path."""
    yield from _app_services(both)


@pytest.fixture()
def fast_app_services(fast: Settings) -> Iterator[tuple[Any, Services]]:
    """The app and its services with METASKILL_FAST_SUBMIT."""
    yield from _app_services(fast)


def _create(services: Services, subs: list[Any]) -> list[str | BaseException]:
    """The jobs of `subs` as the app's path makes them: in the request, or as one batch."""
    if services.fast is None:
        return submissions.create_jobs(services, subs)
    fast = services.fast
    return fast_submit.create_batch(services, fast.template, subs)


async def _post_many(app: Any, bodies: list[dict[str, Any]], path: str = "/goals") -> list[Any]:
    transport = httpx.ASGITransport(app=app)
    async with httpx.AsyncClient(transport=transport, base_url="http://t") as c:
        return list(await asyncio.gather(*(c.post(path, json=b) for b in bodies)))


def test_concurrent_goals_all_land_in_sql_and_on_the_queue(
    app_services: tuple[Any, Services],
) -> None:
    app, services = app_services
    name = new_domain(services, "many")
    n = 120
    bodies = [{**GOAL, "domain": name, "seed": i} for i in range(n)]
    bodies += [  # a few bad ones in the same batches: only they fail
        {**GOAL, "domain": name, "goal": "(flying cube1)"},
        {**GOAL, "domain": name, "goal": "(holding ghost)"},
    ]
    demo = {**GOAL, "domain": name, "sequence": ["grasp"], "parameters": [{"obj": "cube1"}]}
    responses = asyncio.run(_post_many(app, bodies))
    demos = asyncio.run(_post_many(app, [demo] * 5, "/demonstrations"))
    ok = responses[:n]
    assert all(r.status_code == 202 for r in ok), {r.status_code for r in ok}
    assert responses[n].status_code == 422 and "unknown predicate 'flying'" in responses[n].text
    assert responses[n + 1].status_code == 422 and "unknown object 'ghost'" in responses[n + 1].text
    assert all(r.status_code == 202 for r in demos), [r.text for r in demos]
    ids = [r.json()["job_id"] for r in ok]
    demo_ids = [r.json()["job_id"] for r in demos]
    assert len(set(ids)) == n
    if services.fast is not None:
        assert services.fast.jobs.batches < services.fast.jobs.items  # they shared batches
    with services.sessions() as s:
        rows = s.scalars(select(Job).where(Job.domain == name)).all()
        by_id = {j.id: j for j in rows}
        assert set(by_id) == set(ids) | set(demo_ids)
        assert {j.status for j in rows} == {"queued"}
        assert {j.base_version for j in rows} == {1}
        assert sorted(by_id[i].request["seed"] for i in ids) == list(range(n))
        assert all(by_id[i].kind == "demonstration" for i in demo_ids)
        assert (
            s.scalars(select(Demonstration.skills).where(Demonstration.job_id.in_(demo_ids))).all()
            == [["grasp"]] * 5
        )
    queued = set(services.queue.get_job_ids())
    assert set(ids) | set(demo_ids) <= queued
    rq_job = RQJob.fetch(ids[0], services.redis, serializer=services.queue.serializer)
    assert list(rq_job.args) == [ids[0]] and rq_job.func_name == "workers.jobs.run_job"
    events = services.redis.lrange(f"{services.settings.redis_prefix}:events:{ids[0]}", 0, -1)
    assert len(events) == 1 and b'"queued"' in events[0]


def test_database_failure_fails_the_batch_with_503_and_queues_nothing(
    app_services: tuple[Any, Services], monkeypatch: pytest.MonkeyPatch
) -> None:
    app, services = app_services
    name = new_domain(services, "dbfail")
    assert asyncio.run(_post_many(app, [{**GOAL, "domain": name}]))[0].status_code == 202
    before = set(services.queue.get_job_ids())

    def broken(*_a: Any, **_k: Any) -> None:
        raise OperationalError("INSERT", {}, Exception("disk I/O error"))

    monkeypatch.setattr(submissions, "_insert", broken)
    responses = asyncio.run(_post_many(app, [{**GOAL, "domain": name}] * 20))
    assert {r.status_code for r in responses} == {503}
    assert all("database is unavailable" in r.json()["detail"] for r in responses)
    assert set(services.queue.get_job_ids()) == before
    with services.sessions() as s:
        assert len(s.scalars(select(Job.id).where(Job.domain == name)).all()) == 1


def test_redis_failure_fails_the_batch_with_503_and_marks_the_jobs_failed(
    both: Settings,
) -> None:
    dead = both.model_copy(update={"redis_url": f"redis://127.0.0.1:{free_port()}/0"})
    app = create_app(dead, reconciler=False)
    services: Services = app.state.services
    name = new_domain(services, "redisfail")
    try:
        responses = asyncio.run(_post_many(app, [{**GOAL, "domain": name}] * 10))
        assert {r.status_code for r in responses} == {503}
        assert all("Redis" in r.json()["detail"] for r in responses)
        with services.sessions() as s:
            rows = s.scalars(select(Job).where(Job.domain == name)).all()
            assert len(rows) == 10
            assert {j.status for j in rows} == {"failed"}
            assert all("could not enqueue" in (j.error or "") for j in rows)
    finally:
        services.close()


def test_a_conflicting_job_fails_alone(app_services: tuple[Any, Services]) -> None:
    """One row of a batch violates a constraint: the batch is stored row by row, and only
    that request gets the 409."""
    app, services = app_services
    name = new_domain(services, "conflict")
    first = asyncio.run(_post_many(app, [{**GOAL, "domain": name}]))[0].json()["job_id"]
    body = GoalIn.model_validate({**GOAL, "domain": name})
    subs = [_submission(services, body) for _ in range(5)]
    subs[2] = replace(subs[2], job_id=first)  # the primary key of an existing job
    results = _create(services, subs)
    assert isinstance(results[2], Exception) and getattr(results[2], "status_code", 0) == 409
    good = [r for i, r in enumerate(results) if i != 2]
    assert all(isinstance(r, str) for r in good), results
    queued = set(services.queue.get_job_ids())
    assert set(good) <= queued  # type: ignore[arg-type]
    with services.sessions() as s:
        assert len(s.scalars(select(Job.id).where(Job.domain == name)).all()) == 5


def test_batcher_runs_alone_when_idle_and_fails_each_item_of_a_broken_batch() -> None:
    seen: list[list[int]] = []

    def process(items: list[int]) -> list[int | BaseException]:
        seen.append(items)
        if 13 in items:
            raise RuntimeError("boom")
        return [x * 2 if x >= 0 else ValueError(f"negative: {x}") for x in items]

    batcher: Batcher[int, int] = Batcher("t", process, lambda e: LookupError(f"batch: {e}"))

    async def run() -> None:
        assert await batcher.submit(1) == 2  # idle: a batch of one, at once
        assert seen == [[1]]
        results = await asyncio.gather(
            *(batcher.submit(x) for x in (2, 3, -4, 5)), return_exceptions=True
        )
        assert results[0] == 4 and results[1] == 6 and results[3] == 10
        assert isinstance(results[2], ValueError) and "negative: -4" in str(results[2])
        broken = await asyncio.gather(
            *(batcher.submit(x) for x in (12, 13)), return_exceptions=True
        )
        assert all(isinstance(e, LookupError) and "boom" in str(e) for e in broken)
        assert broken[0] is not broken[1]  # each request raises its own exception
        assert await batcher.submit(7) == 14  # and the batcher goes on
        await batcher.aclose()

    asyncio.run(run())
    batcher.shutdown()
    assert seen[1] in ([2, 3, -4, 5], [2]) and len(seen) >= 4


def test_batcher_with_two_batches_in_flight() -> None:
    import threading
    import time

    running = 0
    peak = 0
    lock = threading.Lock()

    def process(items: list[int]) -> list[int | BaseException]:
        nonlocal running, peak
        with lock:
            running += 1
            peak = max(peak, running)
        time.sleep(0.02)
        with lock:
            running -= 1
        return [x + 1 for x in items]

    batcher: Batcher[int, int] = Batcher("t2", process, RuntimeError, concurrency=2)

    async def run() -> list[int]:
        async def one(x: int) -> int:
            await asyncio.sleep(0.001 * (x % 7))  # arrivals spread over the batches
            return await batcher.submit(x)

        out = await asyncio.gather(*(one(x) for x in range(200)))
        await batcher.aclose()
        return list(out)

    assert asyncio.run(run()) == [x + 1 for x in range(200)]
    batcher.shutdown()
    assert peak == 2 and batcher.items == 200 and batcher.batches < 200


def test_versions_page_sees_a_new_head_and_readers_share_queries(
    app_services: tuple[Any, Services],
) -> None:
    app, services = app_services
    name = new_domain(services, "heads")
    assert asyncio.run(_post_many(app, [{**GOAL, "domain": name}]))[0].status_code == 202

    async def get_many(n: int) -> list[Any]:
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://t") as c:
            return list(
                await asyncio.gather(*(c.get(f"/domains/{name}/versions") for _ in range(n)))
            )

    pages = asyncio.run(get_many(60))
    assert {r.status_code for r in pages} == {200}
    assert {r.json()["head"] for r in pages} == {1}
    assert services.heads.batches < services.heads.items
    kb = initial_kb("pantry")
    assert kb is not None
    kb2 = replace(kb, positions=(*kb.positions, Position("p-new", (0.1, 0.2, 0.5))))
    assert commit_version(services.sessions, name, kb2, base_number=1).number == 2
    after = asyncio.run(get_many(3))
    assert all(r.json()["head"] == 2 and r.json()["items"][0]["number"] == 2 for r in after)
    assert asyncio.run(get_many(1))[0].json()["total"] == 2
    transport = httpx.ASGITransport(app=app)

    async def missing() -> int:
        async with httpx.AsyncClient(transport=transport, base_url="http://t") as c:
            return (await c.get("/domains/nowhere-at-all/versions")).status_code

    assert asyncio.run(missing()) == 404


def test_hiredis_packer_matches_redis_py(redis_url: str) -> None:
    from redis.exceptions import DataError

    from app.state import HiredisPacker, make_redis

    packer = HiredisPacker()
    assert packer.pack("CLIENT SETNAME", "x") == [
        b"*3\r\n$6\r\nCLIENT\r\n$7\r\nSETNAME\r\n$1\r\nx\r\n"
    ]
    r = make_redis(redis_url, hiredis_packer=True)
    key = unique("packer")
    try:
        r.hset(key, mapping={"s": "é", "i": 7, "f": 0.1 + 0.2, "b": b"\x00\xff"})
        assert r.hgetall(key) == {
            b"s": "é".encode(),
            b"i": b"7",
            b"f": b"0.30000000000000004",
            b"b": b"\x00\xff",
        }
        with pytest.raises(DataError):
            r.set(key, True)  # type: ignore[arg-type]
    finally:
        r.delete(key)
        r.close()


def test_hot_route_fast_path_and_fallbacks(fast: Settings) -> None:
    """POST /goals is served before the routing only for a valid JSON body; anything else is
    FastAPI's own handling, with its usual answers; the token is checked first."""
    from fastapi.testclient import TestClient
    from pydantic import SecretStr

    app = create_app(fast.model_copy(update={"api_token": SecretStr("tok")}), reconciler=False)
    with TestClient(app) as c:
        ok = {"Authorization": "Bearer tok"}
        r = c.post(
            "/goals", json={**GOAL, "domain": new_domain(app.state.services, "hot")}, headers=ok
        )
        assert r.status_code == 202 and r.json()["status"] == "queued"
        hot = _hot_paths(app)
        assert (hot.served, hot.passed) == (1, 0)  # the fast path
        # invalid body without a token: 401 first, as with FastAPI's dependencies
        assert c.post("/goals", json={"scene": "pantry"}).status_code == 401
        r = c.post("/goals", json={"scene": "pantry"}, headers=ok)
        assert r.status_code == 422 and "goal" in r.text and hot.passed == 2
        r = c.post(
            "/goals",
            content=b"{nope",
            headers={**ok, "content-type": "application/json"},
        )
        assert r.status_code == 400 and hot.passed == 3
        r = c.post(
            "/goals",
            content=b'{"scene": "pantry", "goal": "(holding cube1)"}',
            headers={**ok, "content-type": "application/json; charset=utf-8"},
        )
        assert r.status_code == 202 and hot.passed == 4  # other content types: FastAPI
        r = c.post("/goals", json={**GOAL, "goal": "(flying cube1)"}, headers=ok)
        assert r.status_code == 422 and "unknown predicate" in r.text
        assert (hot.served, hot.passed) == (2, 4)  # valid body, invalid goal: the endpoint's 422


def test_connections_survive_the_database_dropping_them(
    app_services: tuple[Any, Services],
) -> None:
    """PostgreSQL terminates the backends of the pool's connections (as a restart would): the
    next requests are answered 202 on new connections (the pool's ping), not 503."""
    from sqlalchemy import text

    from domains_store.db import make_engine

    app, services = app_services
    if services.sqlite:
        pytest.skip("PostgreSQL only: SQLite has no server to drop a connection")
    name = new_domain(services, "dropped")
    for _ in range(4):
        assert asyncio.run(_post_many(app, [{**GOAL, "domain": name}] * 4))[0].status_code == 202
    pool: Any = services.engine.pool
    pids = [rec.dbapi_connection.info.backend_pid for rec in list(pool._pool.queue)]
    assert pids
    other = make_engine(services.settings.resolved_database_url())
    with other.connect() as admin:  # not one of the pool's
        for pid in pids:
            assert admin.scalar(text("SELECT pg_terminate_backend(:p)"), {"p": pid})
    other.dispose()
    for _ in range(4):
        responses = asyncio.run(_post_many(app, [{**GOAL, "domain": name}] * 4))
        assert {r.status_code for r in responses} == {202}, [r.text for r in responses]
    with services.sessions() as s:
        assert len(s.scalars(select(Job.id).where(Job.domain == name)).all()) == 32


def test_job_template_writes_the_hash_rq_writes(own_queue: Settings) -> None:
    """A job enqueued from the `JobTemplate` is stored exactly as RQ's `enqueue_many` stores it
    (but for the enqueue times), sits on the queue in order, and RQ reads it back."""
    from domains_store.db.queue import JobSpec, JobTemplate, enqueue_jobs

    services = Services.create(own_queue)
    try:
        template = JobTemplate(services.queue)
        ours = [JobSpec(unique("tpl"), "", 61.5) for _ in range(3)]
        ours = [j._replace(rq_id=j.job_id) for j in ours]
        ours.append(JobSpec(unique("tpl"), unique("tpl-a2"), 3600.0))  # a re-queued attempt
        theirs = [JobSpec(unique("rq"), "", j.timeout_s) for j in ours]
        theirs = [j._replace(rq_id=f"{j.job_id}-rq") for j in theirs]
        enqueue_jobs(services.queue, ours, None, template)
        enqueue_jobs(services.queue, theirs)
        for mine, rq in zip(ours, theirs, strict=True):
            a = services.redis.hgetall(RQJob.key_for(mine.rq_id))
            b = services.redis.hgetall(RQJob.key_for(rq.rq_id))
            for h, spec in ((a, mine), (b, rq)):
                h[b"data"] = zlib.decompress(h[b"data"]).replace(spec.job_id.encode(), b"ID")
                h[b"description"] = h[b"description"].replace(spec.job_id.encode(), b"ID")
                assert set(h) >= {b"created_at", b"enqueued_at"}
                del h[b"created_at"], h[b"enqueued_at"]
            assert a == b
            job = RQJob.fetch(mine.rq_id, services.redis, serializer=services.queue.serializer)
            assert job.func_name == "workers.jobs.run_job" and list(job.args) == [mine.job_id]
            assert job.timeout == int(mine.timeout_s) + 1 and job.get_status() == "queued"
            assert job.failure_callback is not None and job.origin == services.queue.name
            theirs_job = RQJob.fetch(rq.rq_id, services.redis, serializer=services.queue.serializer)
            assert _as_rq_reads_it(job, mine.job_id) == _as_rq_reads_it(theirs_job, rq.job_id)
        ids = services.queue.get_job_ids()
        assert ids[: len(ours)] == [j.rq_id for j in ours]
        assert services.queue.name.encode() in {
            q.rsplit(b":", 1)[-1] for q in services.redis.smembers("rq:queues")
        }
    finally:
        services.close()


def _as_rq_reads_it(job: Any, job_id: str) -> dict[str, Any]:
    """What RQ's `Job.fetch` read of a job, its id replaced (the enqueue times left out)."""
    names = [
        "func_name",
        "kwargs",
        "origin",
        "timeout",
        "result_ttl",
        "failure_ttl",
        "ttl",
        "meta",
        "dependency_ids",
        "retries_left",
        "retry_intervals",
        "repeats_left",
        "group_id",
        "serializer",
        "success_callback",
        "failure_callback",
        "stopped_callback",
        "success_callback_timeout",
        "failure_callback_timeout",
        "stopped_callback_timeout",
    ]
    read = {name: getattr(job, name) for name in names}
    read["args"] = [("ID" if a == job_id else a) for a in job.args]
    read["description"] = (job.description or "").replace(job_id, "ID")
    read["status"] = job.get_status()
    read["enqueued"] = job.enqueued_at is not None and job.created_at is not None
    return read


def test_the_plain_path_has_none_of_the_throughput_pieces(own_queue: Settings) -> None:
    """Without METASKILL_FAST_SUBMIT, POST /goals is FastAPI's own route: no hot paths in the
    middleware, no group commit, redis-py's own command packer; the RQ job is RQ's own."""
    from fastapi.testclient import TestClient

    from app.hotroute import HotPaths
    from app.state import HiredisPacker

    app = create_app(own_queue, reconciler=False)
    services: Services = app.state.services
    assert not own_queue.fast_submit and services.fast is None
    assert all(m.cls is not HotPaths for m in app.user_middleware)
    with TestClient(app) as c:
        r = c.post("/goals", json={**GOAL, "domain": new_domain(services, "plain")})
        assert r.status_code == 202
        job_id = r.json()["job_id"]
        packers = {type(conn._command_packer) for conn in _connections(services)}
        assert packers and HiredisPacker not in packers
    job = RQJob.fetch(job_id, services.redis, serializer=services.queue.serializer)
    assert list(job.args) == [job_id] and job.get_status() == "queued"


def _connections(services: Services) -> list[Any]:
    """The Redis connections the services' client has made so far."""
    pool = services.redis.connection_pool
    return [*pool._available_connections, *pool._in_use_connections]


def _hot_paths(app: Any) -> Any:
    """The app's `HotPaths` middleware (its stack is built by the first request)."""
    from app.hotroute import HotPaths

    layer = app.middleware_stack
    while layer is not None and not isinstance(layer, HotPaths):
        layer = getattr(layer, "app", None)
    assert layer is not None, "no HotPaths in the middleware stack"
    return layer


def test_hot_paths_serve_the_common_case_and_answer_the_rest_as_the_app(
    fast: Settings, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`HotPaths` serves a valid POST /goals before the routing; everything else is the app's
    answer, and an error of the endpoint gets the response the app's handler gives it."""
    from fastapi.testclient import TestClient
    from pydantic import SecretStr
    from redis.exceptions import ConnectionError as RedisConnectionError

    settings = fast.model_copy(update={"api_token": SecretStr("tok"), "max_body_bytes": 2000})
    app = create_app(settings, reconciler=False)
    ok = {"Authorization": "Bearer tok"}
    via_app = {**ok, "content-type": "application/json; charset=utf-8"}  # never served hot
    with TestClient(app, raise_server_exceptions=False) as c:
        r = c.post(
            "/goals", json={**GOAL, "domain": new_domain(app.state.services, "hotpath")}, headers=ok
        )
        assert r.status_code == 202 and r.json()["status_url"].startswith("/jobs/")
        hot = _hot_paths(app)
        assert (hot.served, hot.passed) == (1, 0)
        r = c.post("/demonstrations", json={**GOAL, "sequence": ["grasp"]}, headers=ok)
        assert r.status_code == 202 and hot.served == 2
        # passed on: the app's own answers
        r = c.post("/goals", json=GOAL, headers={"Authorization": "Bearer nope"})
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        assert c.post("/goals", json={"scene": "pantry"}, headers=ok).status_code == 422
        bad = c.post("/goals", content=b"{nope", headers={**ok, "content-type": "application/json"})
        assert bad.status_code == 400
        assert c.get("/goals").status_code == 405
        big = {**GOAL, "domain": "x" * 3000}
        assert c.post("/goals", json=big, headers=ok).status_code == 413  # the body limit
        assert hot.served == 2 and hot.passed == 4
        # an endpoint's HTTPException: the same response as through the app
        flying = {**GOAL, "goal": "(flying cube1)"}
        for path, extra in (("/goals", {}), ("/demonstrations", {"sequence": ["grasp"]})):
            served = c.post(path, json={**flying, **extra}, headers=ok)
            routed = c.post(path, content=json.dumps({**flying, **extra}).encode(), headers=via_app)
            assert served.status_code == routed.status_code == 422
            assert served.content == routed.content and b"unknown predicate" in served.content
            assert served.headers["content-type"] == routed.headers["content-type"]
            assert served.headers["content-length"] == routed.headers["content-length"]
        assert hot.served == 4

        # other exceptions: the app's handler by class (RedisError: 503), else a 500
        def down(*_args: Any) -> Any:
            raise RedisConnectionError("gone")

        monkeypatch.setattr(fast_submit, "submissions_of", down)
        r = c.post("/goals", json=GOAL, headers=ok)
        assert r.status_code == 503 and r.json() == {"detail": "Redis is unavailable"}

        def broken(*_args: Any) -> Any:
            raise RuntimeError("bug")

        monkeypatch.setattr(fast_submit, "submissions_of", broken)
        assert c.post("/goals", json=GOAL, headers=ok).status_code == 500


def test_hot_paths_match_their_routes() -> None:
    """Each hot path is a declared POST route with the same body model and dependencies (its
    check): a dependency added to the route must be added to the check."""
    from fastapi.params import Depends

    from app.routes import goals

    routes = {r.path: r for r in goals.router.routes if hasattr(r, "endpoint")}
    assert not goals.router.dependencies
    assert set(fast_submit.HOT_PATHS) == set(routes)
    for path, hot in fast_submit.HOT_PATHS.items():
        route = routes[path]
        assert route.methods == {"POST"}  # type: ignore[attr-defined]
        deps = route.dependencies  # type: ignore[attr-defined]
        assert [d.dependency for d in deps if isinstance(d, Depends)] == [hot.check]
        assert len(deps) == 1
        body = route.dependant.body_params  # type: ignore[attr-defined]
        assert [f.field_info.annotation for f in body] == [hot.model]
