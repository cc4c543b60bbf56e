"""A job's transitions (`domains_store.db.lifecycle`): each moves a job only from the states its
docstring names, so a finished job stays finished whoever comes late."""

from __future__ import annotations

import uuid
from datetime import timedelta
from typing import Any

import pytest
from sqlalchemy import delete
from sqlalchemy.orm import Session, sessionmaker

from domains_store.db import lifecycle, make_engine, make_sessionmaker
from domains_store.db.lifecycle import Claim
from domains_store.db.models import Domain, Job, JobStatus, Webhook, WebhookDelivery, utcnow
from domains_store.outcomes import JobKind, JobOutcome

CANCELLED = {"outcome": JobOutcome.CANCELLED, "message": "cancelled in a test"}


@pytest.fixture(scope="module")
def sessions(database_url: str) -> sessionmaker[Session]:
    return make_sessionmaker(make_engine(database_url))


@pytest.fixture
def domain(sessions: sessionmaker[Session]) -> str:
    name = f"life-{uuid.uuid4().hex[:8]}"
    with sessions() as s:
        s.add(Domain(name=name, scene="pantry"))
        s.commit()
    return name


def new_job(domain: str, submitted_by: str | None = "ann") -> Job:
    """A queued goal job's row on `domain`, not stored."""
    return lifecycle.queued_job(
        kind=JobKind.GOAL,
        domain=domain,
        scene="pantry",
        request={"goal": "(holding cube1)"},
        base_version=None,
        timeout_s=60.0,
        submitted_by=submitted_by,
    )


def queued(sessions: sessionmaker[Session], domain: str) -> str:
    """A new queued goal job on `domain`; its id."""
    job = new_job(domain)
    with sessions() as s:
        lifecycle.create(s, job)
        s.commit()
    return job.id


def claim(sessions: sessionmaker[Session], job_id: str, max_running: int = 5) -> Claim:
    with sessions() as s:
        return lifecycle.claim(s, job_id, worker="test:1", max_running=max_running, rq_id=None)


def running(sessions: sessionmaker[Session], domain: str) -> str:
    job_id = queued(sessions, domain)
    assert claim(sessions, job_id) is Claim.CLAIMED
    return job_id


def row(sessions: sessionmaker[Session], job_id: str) -> Job:
    with sessions() as s:
        job = s.get(Job, job_id)
        assert job is not None
        s.expunge(job)
        return job


def apply(sessions: sessionmaker[Session], step: Any, *args: Any, **kwargs: Any) -> Any:
    """`step(session, *args, **kwargs)`, committed; what it returned."""
    with sessions() as s:
        out = step(s, *args, **kwargs)
        s.commit()
        return out


def test_a_new_job_is_queued_under_its_own_rq_id(
    sessions: sessionmaker[Session], domain: str
) -> None:
    job = row(sessions, queued(sessions, domain))
    assert job.status == JobStatus.QUEUED and job.rq_id == job.id and job.attempts == 0
    assert job.submitted_by == "ann" and job.progress == {} and job.worker is None


def test_create_takes_only_a_queued_row(sessions: sessionmaker[Session], domain: str) -> None:
    job = lifecycle.queued_job(
        kind=JobKind.CERTIFY, domain=domain, scene="pantry", request={}, base_version=1,
        timeout_s=1.0,
    )  # fmt: skip
    job.status = JobStatus.RUNNING.value
    with sessions() as s, pytest.raises(ValueError):
        lifecycle.create(s, job)
    with sessions() as s, pytest.raises(ValueError):
        lifecycle.add_finished(
            s, kind=JobKind.GOAL, domain=domain, scene="pantry", status=JobStatus.RUNNING,
            outcome=None, request={}, result=None, base_version=None, result_version=None,
            started_at=utcnow(), finished_at=utcnow(),
        )  # fmt: skip


def test_claim_runs_a_queued_job_once(sessions: sessionmaker[Session], domain: str) -> None:
    job_id = queued(sessions, domain)
    assert claim(sessions, job_id) is Claim.CLAIMED
    job = row(sessions, job_id)
    assert job.status == JobStatus.RUNNING and job.attempts == 1 and job.worker == "test:1"
    assert job.started_at is not None and job.heartbeat_at is not None
    assert claim(sessions, job_id) is Claim.GONE  # a second copy of it skips it
    assert row(sessions, job_id).attempts == 1
    assert claim(sessions, str(uuid.uuid4())) is Claim.GONE  # no such job


def test_a_finished_job_cannot_be_claimed(sessions: sessionmaker[Session], domain: str) -> None:
    job_id = running(sessions, domain)
    assert apply(sessions, lifecycle.finish, job_id, JobStatus.SUCCEEDED, result={"x": 1})
    assert claim(sessions, job_id) is Claim.GONE
    job = row(sessions, job_id)
    assert job.status == JobStatus.SUCCEEDED and job.attempts == 1 and job.result == {"x": 1}


def test_a_job_asked_to_cancel_is_not_claimed(sessions: sessionmaker[Session], domain: str) -> None:
    job_id = queued(sessions, domain)
    apply(sessions, lifecycle.request_cancel, [job_id], "bob")
    assert claim(sessions, job_id) is Claim.GONE
    assert row(sessions, job_id).status == JobStatus.QUEUED


def test_a_busy_domain_keeps_its_job_queued(sessions: sessionmaker[Session], domain: str) -> None:
    running(sessions, domain)
    job_id = queued(sessions, domain)
    assert claim(sessions, job_id, max_running=1) is Claim.BUSY
    assert row(sessions, job_id).status == JobStatus.QUEUED
    assert claim(sessions, job_id, max_running=2) is Claim.CLAIMED


def test_cancel_drops_a_queued_job_at_once(sessions: sessionmaker[Session], domain: str) -> None:
    job_id = queued(sessions, domain)
    assert apply(sessions, lifecycle.cancel, [job_id], by="bob", result=CANCELLED) == [job_id]
    job = row(sessions, job_id)
    assert job.status == JobStatus.CANCELLED and job.outcome == JobOutcome.CANCELLED
    assert job.cancel_requested and job.cancelled_by == "bob" and job.finished_at is not None


def test_cancel_asks_a_running_job_to_stop(sessions: sessionmaker[Session], domain: str) -> None:
    job_id = running(sessions, domain)
    assert apply(sessions, lifecycle.cancel, [job_id], by="bob", result=CANCELLED) == []
    job = row(sessions, job_id)
    assert job.status == JobStatus.RUNNING and job.cancel_requested
    # its next heartbeat tells the run to stop
    assert not apply(sessions, lifecycle.heartbeat, job_id, {"events": 3})
    assert row(sessions, job_id).progress == {"events": 3}


def test_a_cancel_of_a_finished_job_does_not_move_it(
    sessions: sessionmaker[Session], domain: str
) -> None:
    job_id = running(sessions, domain)
    assert apply(sessions, lifecycle.fail, job_id, "it broke")
    assert apply(sessions, lifecycle.cancel, [job_id], by="bob", result=CANCELLED) == []
    job = row(sessions, job_id)
    assert job.status == JobStatus.FAILED and job.error == "it broke"
    assert not job.cancel_requested and job.cancelled_by is None


def test_heartbeat_only_stamps_a_running_job(sessions: sessionmaker[Session], domain: str) -> None:
    job_id = running(sessions, domain)
    assert apply(sessions, lifecycle.heartbeat, job_id, {"iteration": 2})
    assert row(sessions, job_id).progress == {"iteration": 2}
    apply(sessions, lifecycle.finish, job_id, JobStatus.SUCCEEDED)
    beat = row(sessions, job_id).heartbeat_at
    assert not apply(sessions, lifecycle.heartbeat, job_id, {"iteration": 3})
    job = row(sessions, job_id)
    assert job.heartbeat_at == beat and job.progress == {"iteration": 2}


def test_requeue_only_from_the_run_that_was_cut_short(
    sessions: sessionmaker[Session], domain: str
) -> None:
    waiting = queued(sessions, domain)
    assert not apply(sessions, lifecycle.requeue, waiting, f"{waiting}-a1", attempts=0)
    assert row(sessions, waiting).rq_id == waiting
    job_id = running(sessions, domain)
    rq_id = lifecycle.attempt_rq_id(job_id, 1)
    assert rq_id == f"{job_id}-a2"
    assert not apply(sessions, lifecycle.requeue, job_id, rq_id, attempts=2)  # a newer run
    assert apply(sessions, lifecycle.requeue, job_id, rq_id, attempts=1)
    job = row(sessions, job_id)
    assert job.status == JobStatus.QUEUED and job.rq_id == rq_id and job.worker is None
    assert not apply(sessions, lifecycle.requeue, job_id, "again", attempts=1)  # queued now
    apply(
        sessions, lifecycle.finish, job_id, JobStatus.CANCELLED, from_statuses=(JobStatus.QUEUED,)
    )
    assert not apply(sessions, lifecycle.requeue, job_id, "again", attempts=1)
    assert row(sessions, job_id).status == JobStatus.CANCELLED


def test_declare_lost_yields_to_a_heartbeat(sessions: sessionmaker[Session], domain: str) -> None:
    job_id = running(sessions, domain)
    seen = row(sessions, job_id).heartbeat_at
    assert apply(sessions, lifecycle.heartbeat, job_id, {})  # it beat after it was seen silent
    assert not apply(sessions, lifecycle.declare_lost, job_id, "lost", heartbeat_at=seen)
    assert row(sessions, job_id).status == JobStatus.RUNNING
    beat = row(sessions, job_id).heartbeat_at
    assert apply(sessions, lifecycle.declare_lost, job_id, "lost", heartbeat_at=beat)
    assert row(sessions, job_id).status == JobStatus.QUEUED


def test_retries_left_counts_attempts_and_cancels(
    sessions: sessionmaker[Session], domain: str
) -> None:
    job = row(sessions, running(sessions, domain))
    assert lifecycle.retries_left(job, 2) and not lifecycle.retries_left(job, 1)
    job.cancel_requested = True
    assert not lifecycle.retries_left(job, 2)


def test_finish_and_fail_only_from_running_by_default(
    sessions: sessionmaker[Session], domain: str
) -> None:
    job_id = queued(sessions, domain)
    assert not apply(sessions, lifecycle.fail, job_id, "not started")
    assert not apply(sessions, lifecycle.finish, job_id, JobStatus.SUCCEEDED)
    assert row(sessions, job_id).status == JobStatus.QUEUED
    claim(sessions, job_id)
    assert apply(
        sessions, lifecycle.finish, job_id, JobStatus.SUCCEEDED, result={"outcome": "learned"},
        result_version=3,
    )  # fmt: skip
    job = row(sessions, job_id)
    assert job.outcome == JobOutcome.LEARNED and job.result_version == 3
    assert not apply(sessions, lifecycle.fail, job_id, "too late")
    assert row(sessions, job_id).status == JobStatus.SUCCEEDED


def test_renew_rq_id_only_while_queued_under_the_old_id(
    sessions: sessionmaker[Session], domain: str
) -> None:
    job_id = queued(sessions, domain)
    assert not apply(sessions, lifecycle.renew_rq_id, job_id, "another", "new")
    assert apply(sessions, lifecycle.renew_rq_id, job_id, job_id, f"{job_id}-r1")
    assert row(sessions, job_id).rq_id == f"{job_id}-r1"
    claim(sessions, job_id)
    assert not apply(sessions, lifecycle.renew_rq_id, job_id, f"{job_id}-r1", "newer")
    assert row(sessions, job_id).rq_id == f"{job_id}-r1"


def test_base_version_and_progress_are_recorded(
    sessions: sessionmaker[Session], domain: str
) -> None:
    job_id = running(sessions, domain)
    apply(sessions, lifecycle.set_base_version, job_id, 4)
    apply(sessions, lifecycle.record_progress, job_id, {"status": "succeeded"})
    job = row(sessions, job_id)
    assert job.base_version == 4 and job.progress == {"status": "succeeded"}


def test_a_seeded_finished_job_keeps_its_history(
    sessions: sessionmaker[Session], domain: str
) -> None:
    start = utcnow() - timedelta(seconds=5)
    job_id = apply(
        sessions, lifecycle.add_finished, kind=JobKind.GOAL, domain=domain, scene="pantry",
        status=JobStatus.SUCCEEDED, outcome=JobOutcome.LEARNED, request={"goal": "g"},
        result={"outcome": "learned"}, base_version=1, result_version=2, started_at=start,
        finished_at=start + timedelta(seconds=1),
    )  # fmt: skip
    job = row(sessions, job_id)
    assert job.status == JobStatus.SUCCEEDED and job.outcome == JobOutcome.LEARNED
    assert job.result_version == 2 and job.started_at is not None
    assert claim(sessions, job_id) is Claim.GONE


def test_only_a_job_that_moved_is_announced(sessions: sessionmaker[Session], domain: str) -> None:
    """`finish` records `job.finished` for the webhooks when the job moved, and only then."""
    from sqlalchemy import select

    with sessions() as s:
        hook = Webhook(url="http://127.0.0.1:9/none", secret="s", events=["job.finished"])
        s.add(hook)
        s.commit()
        hook_id = hook.id
    try:
        job_id = running(sessions, domain)
        assert apply(sessions, lifecycle.fail, job_id, "first")
        assert not apply(sessions, lifecycle.fail, job_id, "second")
        with sessions() as s:
            sent = s.scalars(
                select(WebhookDelivery.payload).where(WebhookDelivery.webhook_id == hook_id)
            ).all()
        assert [(p["job_id"], p["status"], p["error"]) for p in sent] == [
            (job_id, "failed", "first")
        ]
    finally:
        with sessions() as s:
            s.execute(delete(WebhookDelivery).where(WebhookDelivery.webhook_id == hook_id))
            s.execute(delete(Webhook).where(Webhook.id == hook_id))
            s.commit()


def test_an_unqueued_job_is_failed_only_while_it_is_queued(
    sessions: sessionmaker[Session], domain: str
) -> None:
    waiting, started = queued(sessions, domain), running(sessions, domain)
    with sessions() as s:
        lifecycle.fail_unqueued(s.connection(), [waiting, started], "could not enqueue: down")
        s.commit()
    with sessions() as s:
        a, b = s.get(Job, waiting), s.get(Job, started)
        assert a is not None and b is not None
        assert (a.status, a.error) == (JobStatus.FAILED.value, "could not enqueue: down")
        assert b.status == JobStatus.RUNNING.value and b.error is None


def test_rows_inserted_at_once_must_be_queued(sessions: sessionmaker[Session], domain: str) -> None:
    job = new_job(domain, submitted_by=None)
    row = {
        c.name: getattr(job, c.key)
        for c in Job.__table__.columns
        if getattr(job, c.key) is not None
    }
    with sessions() as s, pytest.raises(ValueError, match="queued"):
        lifecycle.insert_queued(s.connection(), [{**row, "status": JobStatus.RUNNING.value}])
    with sessions() as s:
        lifecycle.insert_queued(s.connection(), [row])
        s.commit()
    with sessions() as s:
        stored = s.get(Job, job.id)
        assert stored is not None and stored.status == JobStatus.QUEUED.value


def test_a_renamed_domains_jobs_follow_it_and_a_domains_jobs_can_be_removed(
    sessions: sessionmaker[Session], domain: str
) -> None:
    job_id = queued(sessions, domain)
    with sessions() as s:
        lifecycle.follow_renamed_domain(s, domain, domain + "-new")
        s.commit()
    with sessions() as s:
        job = s.get(Job, job_id)
        assert job is not None and job.domain == domain + "-new"
    with sessions() as s:
        lifecycle.delete_domain_jobs(s, domain + "-new")
        s.commit()
    with sessions() as s:
        assert s.get(Job, job_id) is None
