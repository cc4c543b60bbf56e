"""Lost jobs are re-queued when attempts are left, and a missing Redis is a 503, not a 500."""

from __future__ import annotations

import uuid
from datetime import timedelta

from fastapi.testclient import TestClient

from app.main import create_app
from app.reconcile import reconcile_once
from app.state import Services
from domains_store.db.models import Job, JobStatus, utcnow
from domains_store.settings import Settings
from tests.app.conftest import Workers, free_port, new_domain, wait_job


def test_lost_job_is_requeued_and_completed(
    client: TestClient, workers: Workers, settings: Settings
) -> None:
    if not any(p.poll() is None for p in workers.procs):
        workers.start()
    domain = new_domain(client.app.state.services, "requeue")
    r = client.post("/goals", json={"scene": "pantry", "domain": domain, "goal": "(holding duck)"})
    first = wait_job(client, r.json()["job_id"])
    assert first["status"] == "succeeded"
    # A job a dead worker left "running" a second ago, with one attempt used of two.
    job_id = str(uuid.uuid4())
    services = Services.create(settings.model_copy(update={"max_attempts": 2, "lost_after_s": 0.5}))
    try:
        with services.sessions() as s:
            stale = utcnow() - timedelta(seconds=1)
            s.add(
                Job(
                    id=job_id,
                    kind="goal",
                    domain=domain,
                    scene="pantry",
                    status=JobStatus.RUNNING.value,
                    request={**first["request"], "goal": "(holding cube2)"},
                    progress={},
                    attempts=1,
                    started_at=stale,
                    heartbeat_at=stale,
                    timeout_s=60,
                    rq_id=job_id,
                )
            )
            s.commit()
        counts = reconcile_once(services)
        assert counts["lost_requeued"] == 1, counts
    finally:
        services.close()
    job = wait_job(client, job_id)
    assert job["status"] == "succeeded" and job["attempts"] == 2, job
    assert job["result"]["plan"] == [["grasp", "cube2"]]


def test_redis_down_is_503(settings: Settings) -> None:
    dead = settings.model_copy(update={"redis_url": f"redis://127.0.0.1:{free_port()}/0"})
    with TestClient(create_app(dead, reconciler=False)) as c:
        h = c.get("/health")
        assert h.status_code == 503 and h.json()["redis"].startswith("error")
        assert h.json()["database"] == "ok" and h.json()["status"] == "degraded"
        assert any("Redis" in reason for reason in h.json()["reasons"]), h.json()
        r = c.post("/goals", json={"scene": "pantry", "goal": "(holding cube1)"})
        assert r.status_code == 503 and "Redis" in r.text
        assert c.get("/domains").status_code == 200  # reads do not need Redis


def test_database_down_is_503(settings: Settings, tmp_path) -> None:  # type: ignore[no-untyped-def]
    missing = tmp_path / "no" / "such" / "dir" / "db.sqlite"
    dead = settings.model_copy(update={"database_url": f"sqlite:///{missing}"})
    with TestClient(create_app(dead, reconciler=False)) as c:
        h = c.get("/health")
        assert h.status_code == 503 and h.json()["status"] == "degraded"
        assert any("database" in reason for reason in h.json()["reasons"]), h.json()
        assert c.get("/domains").status_code == 503
        assert (
            c.post("/goals", json={"scene": "pantry", "goal": "(holding cube1)"}).status_code == 503
        )


def test_rq_job_timeout_fails_the_job(
    client: TestClient, workers: Workers, settings: Settings
) -> None:
    """job_timeout = budget + margin is a hard limit: a job over it is killed and fails."""
    if not any(p.poll() is None for p in workers.procs):
        workers.start()
    tight = settings.model_copy(update={"job_margin_s": 0.5})
    with TestClient(create_app(tight, reconciler=False)) as c:
        r = c.post(
            "/goals",
            json={
                "scene": "pantry",
                "domain": new_domain(c.app.state.services, "timeout"),
                "variant": "large",
                "goal": "(holding item7)",
                "budget_s": 1,
            },
        )
        assert r.status_code == 202, r.text
        job = wait_job(c, r.json()["job_id"], 60)
    assert job["status"] == "failed" and "timed out" in job["error"], job
    assert job["finished_at"] is not None
