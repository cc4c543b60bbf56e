"""Quotas and admission: a full queue answers 429 with Retry-After, the number of domains is
bounded, a domain runs at most METASKILL_MAX_RUNNING_PER_DOMAIN jobs at once (others' jobs run
meanwhile), and a job above its memory limit fails with a clear error."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from domains_store.settings import Settings
from tests.app.conftest import Workers, fresh_database, settings_env, wait_job


@pytest.fixture
def own_settings(settings: Settings, tmp_path: Path) -> Iterator[Settings]:
    """Settings of a service of its own: its database (quotas count it all) and queue."""
    with fresh_database(tmp_path) as url:
        yield settings.model_copy(
            update={
                "database_url": url,
                "redis_prefix": f"qt-{uuid.uuid4().hex[:8]}",
                "data_dir": tmp_path / "data",
            }
        )


def _app(settings: Settings, **limits: Any) -> TestClient:
    return TestClient(create_app(settings.model_copy(update=limits), reconciler=False))


GOAL = {"scene": "pantry", "goal": "(holding cube1)"}


def test_a_full_queue_answers_429_with_retry_after(own_settings: Settings) -> None:
    with _app(own_settings, max_queued_jobs=3) as c:
        for _ in range(3):
            assert c.post("/goals", json=GOAL).status_code == 202
        r = c.post("/goals", json=GOAL)
        assert r.status_code == 429 and r.headers["retry-after"] == "10", r.text
        assert "METASKILL_MAX_QUEUED_JOBS=3" in r.json()["detail"]
        assert c.get("/jobs", params={"status": "queued"}).json()["total"] == 3


def test_the_number_of_domains_is_bounded(own_settings: Settings) -> None:
    with _app(own_settings, max_domains=2) as c:
        for name in ("d1", "d2"):
            assert c.post("/domains", json={"name": name, "scene": "pantry"}).status_code == 201
        r = c.post("/domains", json={"name": "d3", "scene": "pantry"})
        assert r.status_code == 403 and "METASKILL_MAX_DOMAINS" in r.json()["detail"], r.text
        # a scene's default domain made on first use counts too
        r = c.post("/goals", json=GOAL)
        assert r.status_code == 403 and "METASKILL_MAX_DOMAINS" in r.json()["detail"], r.text
        assert c.post("/goals", json={**GOAL, "domain": "d1"}).status_code == 202


def _t(job: dict[str, Any], key: str) -> datetime:
    return datetime.fromisoformat(job[key].replace("Z", "+00:00"))


def test_a_domain_runs_at_most_its_limit_at_once(own_settings: Settings) -> None:
    env = settings_env(own_settings)
    env["METASKILL_MAX_RUNNING_PER_DOMAIN"] = "1"
    workers = Workers(env)
    with _app(own_settings) as c:
        for name in ("busy", "other"):
            assert c.post("/domains", json={"name": name, "scene": "pantry"}).status_code == 201
        slow = {"scene": "pantry", "variant": "large", "goal": "(holding item7)"}
        ids = [
            c.post("/goals", json={**slow, "domain": d}).json()["job_id"]
            for d in ("busy", "busy", "other")
        ]
        workers.start()
        workers.start()
        try:
            a, b, other = (wait_job(c, j, 120) for j in ids)
        finally:
            workers.stop_all()
    assert a["status"] == b["status"] == other["status"] == "succeeded", (a, b, other)
    first, second = sorted((a, b), key=lambda j: _t(j, "started_at"))
    assert _t(second, "started_at") >= _t(first, "finished_at")  # one at a time
    # the other domain's job did not wait for the busy domain's two
    assert _t(other, "started_at") < _t(second, "started_at")


def test_a_job_above_its_memory_limit_fails_clearly(own_settings: Settings) -> None:
    env = settings_env(own_settings)
    env["METASKILL_JOB_MEMORY_MB"] = "100"  # a work horse starts at about 70 MB
    workers = Workers(env)
    with _app(own_settings) as c:
        big = {"scene": "pantry", "variant": "large", "goal": "(holding item7)"}
        big_id = c.post("/goals", json=big).json()["job_id"]
        small_id = c.post("/goals", json={**GOAL, "goal": "(holding duck)"}).json()["job_id"]
        workers.start()
        try:
            big_job, small_job = wait_job(c, big_id, 60), wait_job(c, small_id, 60)
        finally:
            workers.stop_all()
    assert big_job["status"] == "failed", big_job
    assert big_job["error"].startswith("memory limit: the job used "), big_job["error"]
    assert "above METASKILL_JOB_MEMORY_MB=100" in big_job["error"]
    assert small_job["status"] == "succeeded", small_job  # the worker goes on


def test_the_jobs_end_checks_the_limit_itself() -> None:
    """The job's end measures once more under the watch's lock, so a job that finishes just as
    the watch sees it over the limit fails whichever thread comes first."""
    import threading
    from types import SimpleNamespace

    from workers.job_runtime import MemoryWatch

    def watch(limit_mb: int) -> MemoryWatch:
        ctx = SimpleNamespace(settings=SimpleNamespace(job_memory_mb=limit_mb))
        return MemoryWatch(ctx, "job-1", threading.Event())  # type: ignore[arg-type]

    over = watch(16).over_limit()  # this test process holds more than 16 MB
    assert over is not None and over.endswith("above METASKILL_JOB_MEMORY_MB=16")
    assert watch(10**6).over_limit() is None
