"""SQL is the truth for queued jobs: the reconciler puts back on the queue every queued job that
is not waiting there (Redis lost it, RQ filed it failed), oldest first and all of them, and a
claim that fails because the database is down hands the job back instead of failing it."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from datetime import timedelta
from typing import Any

import pytest
from fastapi.testclient import TestClient
from rq.job import Job as RQJob
from rq.utils import utcformat
from sqlalchemy import delete

from app import reconcile
from app.reconcile import requeue_stray
from app.state import Services
from domains_store.db.models import Job, JobStatus, utcnow
from domains_store.db.queue import JobSpec, enqueue_jobs
from domains_store.settings import Settings
from tests.app.conftest import Workers, free_port, fresh_database, new_domain, wait_job
from workers import job_runtime


@pytest.fixture(scope="module")
def own_database(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A database of this module's own: the session app's reconciler does not see its jobs."""
    with fresh_database(tmp_path_factory.mktemp("reconcile-db")) as url:
        yield url


@pytest.fixture
def quiet(settings: Settings, own_database: str) -> Iterator[Services]:
    """Services on their own database and a queue that no worker consumes."""
    update = {"redis_prefix": f"q-{uuid.uuid4().hex[:8]}", "database_url": own_database}
    services = Services.create(settings.model_copy(update=update))
    yield services
    services.redis.delete(services.queue.key)
    with services.sessions() as s:
        s.execute(delete(Job))
        s.commit()
    services.close()


def _queued(services: Services, n: int, age_s: float = 120.0, domain: str = "pantry") -> list[str]:
    """`n` queued job rows created `age_s` ago, one second apart (oldest first)."""
    ids = [str(uuid.uuid4()) for _ in range(n)]
    start = utcnow() - timedelta(seconds=age_s + n)
    with services.sessions() as s:
        for k, job_id in enumerate(ids):
            s.add(
                Job(
                    id=job_id,
                    kind="goal",
                    domain=domain,
                    scene="pantry",
                    status=JobStatus.QUEUED.value,
                    request={"scene": "pantry", "goal": "(holding duck)", "domain": domain},
                    progress={},
                    timeout_s=60,
                    rq_id=job_id,
                    created_at=start + timedelta(seconds=k),
                )
            )
        s.commit()
    return ids


def _queue_ids(services: Services) -> list[str]:
    return [raw.decode() for raw in services.redis.lrange(services.queue.key, 0, -1)]


def _rq_ids(services: Services, ids: list[str]) -> dict[str, str | None]:
    with services.sessions() as s:
        rows = s.query(Job.id, Job.rq_id).filter(Job.id.in_(ids)).all()
    return {r[0]: r[1] for r in rows}


def test_every_missing_job_is_enqueued_oldest_first(
    quiet: Services, monkeypatch: pytest.MonkeyPatch
) -> None:
    """More jobs than a page: all of those not waiting go back, in creation order, ahead of
    the ones still waiting; those waiting keep their RQ copy."""
    monkeypatch.setattr(reconcile, "QUEUED_PAGE", 7)
    ids = _queued(quiet, 40)
    present = ids[5::4]  # these still wait in the queue
    enqueue_jobs(quiet.queue, [JobSpec(j, j, 60) for j in present])
    assert requeue_stray(quiet, utcnow()) == len(ids) - len(present)
    missing = [j for j in ids if j not in present]
    rq_ids = _rq_ids(quiet, ids)
    for j in present:
        assert rq_ids[j] == j
    for j in missing:
        assert rq_ids[j] != j and rq_ids[j].startswith(j + "-r")  # type: ignore[union-attr]
    queue = _queue_ids(quiet)
    assert queue == [rq_ids[j] for j in missing] + present
    # a second pass finds nothing to do
    assert requeue_stray(quiet, utcnow()) == 0


def test_young_and_cancelled_jobs_are_left_alone(quiet: Services) -> None:
    young = _queued(quiet, 1, age_s=-reconcile.QUEUED_CHECK_AFTER_S)  # created just now
    cancelling = _queued(quiet, 1)
    with quiet.sessions() as s:
        s.get(Job, cancelling[0]).cancel_requested = True  # type: ignore[union-attr]
        s.commit()
    assert requeue_stray(quiet, utcnow()) == 0
    assert _rq_ids(quiet, young + cancelling) == {young[0]: young[0], cancelling[0]: cancelling[0]}


@pytest.mark.parametrize("status", ["failed", "finished", "stopped", "canceled"])
def test_job_filed_by_rq_without_running_is_enqueued(quiet: Services, status: str) -> None:
    """E.g. its claim failed while the database was down and RQ filed it as failed."""
    (job_id,) = _queued(quiet, 1)
    enqueue_jobs(quiet.queue, [JobSpec(job_id, job_id, 60)])
    quiet.redis.lpop(quiet.queue.key)  # a worker took it ...
    quiet.redis.hset(RQJob.key_for(job_id), "status", status)  # ... and RQ filed it
    assert requeue_stray(quiet, utcnow()) == 1
    (new,) = _queue_ids(quiet)
    assert new.startswith(job_id + "-r") and _rq_ids(quiet, [job_id])[job_id] == new


def test_job_in_a_workers_hands_waits_until_the_grace_is_over(quiet: Services) -> None:
    (job_id,) = _queued(quiet, 1)
    key = RQJob.key_for(job_id)
    quiet.redis.hset(key, mapping={"status": "started", "started_at": utcformat(utcnow())})
    assert requeue_stray(quiet, utcnow()) == 0
    long_ago = utcnow() - timedelta(seconds=reconcile.STARTED_GRACE_S + 5)
    quiet.redis.hset(key, "started_at", utcformat(long_ago))
    assert requeue_stray(quiet, utcnow()) == 1


def test_jobs_lost_with_redis_run_once_after_reconcile(
    client: TestClient, workers: Workers, settings: Settings
) -> None:
    """Queued jobs whose RQ copies are gone (as after a Redis restart) run, each once."""
    if not any(p.poll() is None for p in workers.procs):
        workers.start()
    services: Services = client.app.state.services
    domain = new_domain(services, "lost")
    ids = _queued(services, 5, domain=domain)  # the app's reconciler finds them
    for job_id in ids:
        job = wait_job(client, job_id)
        assert job["status"] == "succeeded" and job["attempts"] == 1, job


def test_claim_with_the_database_down_hands_the_job_back(
    quiet: Services, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(job_runtime, "CLAIM_RETRY_S", (0.0,))
    dead = quiet.settings.model_copy(
        update={"database_url": f"postgresql+psycopg://postgres@127.0.0.1:{free_port()}/none"}
    )
    from domains_store.db import make_engine, make_sessionmaker

    ctx = job_runtime.Context(
        dead, make_sessionmaker(make_engine(dead.database_url or "")), quiet.redis, 0
    )
    job_id = str(uuid.uuid4())
    enqueue_jobs(quiet.queue, [JobSpec(str(uuid.uuid4()), "other", 60)])
    assert job_runtime.claim_or_hand_back(ctx, job_id) is None
    first, *_rest = _queue_ids(quiet)
    assert first.startswith(job_id + "-h")  # at the front: it was the oldest
    copy: Any = RQJob.fetch(first, quiet.redis, serializer=quiet.queue.serializer)
    assert copy.args == [job_id] or tuple(copy.args) == (job_id,)
