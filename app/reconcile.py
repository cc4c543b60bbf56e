"""The reconciler: no job stays "running" or "queued" forever.

- A running job whose heartbeat is older than `lost_after_s` belongs to a dead worker (killed,
  out of memory, machine gone): it is re-queued while it has attempts left, else failed.
  Versions are committed atomically with the job's success, so a lost job leaves no partial
  version behind.
- A running job asked to cancel that has not stopped after `cancel_grace_s` is killed through
  RQ's stop command and marked cancelled.
- The database is the truth for queued jobs: every job it says is queued and that is not
  waiting in the RQ queue (its RQ job vanished with a Redis restart, or RQ filed it as failed
  or finished without it having run, e.g. its claim failed while the database was down) is
  enqueued again under a new RQ id, oldest first, ahead of the jobs waiting, all of them
  (page by page, in creation order, so no backlog is starved). A stray copy that runs anyway
  finds the job claimed and skips it: one run per job.
"""

from __future__ import annotations

import logging
import threading
import uuid
from datetime import datetime, timedelta

from rq.command import send_stop_job_command
from rq.job import Job as RQJob
from rq.serializers import JSONSerializer
from rq.utils import utcparse
from sqlalchemy import Row, select, tuple_

from app.state import Services
from domains_store.db.engine import aware
from domains_store.db.lifecycle import (
    attempt_rq_id,
    declare_lost,
    end_event,
    fail,
    finish,
    renew_rq_id,
    retries_left,
)
from domains_store.db.models import Job, JobStatus, utcnow
from domains_store.db.queue import BACKGROUND_KINDS, JobSpec, enqueue_job, enqueue_jobs
from domains_store.outcomes import JobOutcome

log = logging.getLogger(__name__)

#: a queued job younger than this may be between its commit and its enqueue: not checked yet
QUEUED_CHECK_AFTER_S = 15.0
#: queued jobs read per query (keyset pages: every queued job is looked at in every pass)
QUEUED_PAGE = 500
#: an RQ job "started" this long ago whose SQL row is still queued never got claimed
STARTED_GRACE_S = 30.0

#: a queued job as `requeue_stray` reads it: id, RQ id, timeout, created, kind
QueuedRow = Row[str, str | None, float, datetime, str]


def requeue_id(job_id: str) -> str:
    """A fresh RQ id for job `job_id` (the job id is its first 36 characters)."""
    return f"{job_id}-r{uuid.uuid4().hex[:8]}"


def reconcile_once(services: Services) -> dict[str, int]:
    """One pass; returns counts of what it did."""
    s = services.settings
    now = utcnow()
    counts = {"lost_failed": 0, "lost_requeued": 0, "cancelled": 0, "reenqueued": 0}
    with services.sessions() as session:
        running = session.scalars(select(Job).where(Job.status == JobStatus.RUNNING.value)).all()
        for job in running:
            beat = aware(job.heartbeat_at or job.started_at) or now
            asked = aware(job.cancel_requested_at)
            if job.cancel_requested and asked and now - asked > timedelta(seconds=s.cancel_grace_s):
                try:
                    send_stop_job_command(services.redis, job.rq_id or job.id, JSONSerializer)
                except Exception as exc:  # not running on any worker any more
                    log.info("stop command for %s: %s", job.id, exc)
                if finish(
                    session,
                    job.id,
                    JobStatus.CANCELLED,
                    result={
                        "outcome": JobOutcome.CANCELLED,
                        "message": "stopped after a cancel request",
                    },
                ):
                    session.commit()
                    services.publish(job.id, end_event(JobStatus.CANCELLED, None, None))
                    counts["cancelled"] += 1
                continue
            silent = (now - beat).total_seconds()
            if silent <= s.lost_after_s:
                continue
            if retries_left(job, s.max_attempts):
                rq_id = attempt_rq_id(job.id, job.attempts)
                moved = declare_lost(session, job.id, rq_id, heartbeat_at=job.heartbeat_at)
                session.commit()
                if moved:
                    enqueue_job(services.queue_of(job.kind), job.id, rq_id, job.timeout_s)
                    services.publish(job.id, {"type": "status", "status": "requeued"})
                    log.warning("job %s: worker lost, re-queued as %s", job.id, rq_id)
                    counts["lost_requeued"] += 1
                continue
            error = f"worker lost: no heartbeat for {silent:.0f} s (attempt {job.attempts})"
            if fail(session, job.id, error):
                session.commit()
                services.publish(job.id, end_event(JobStatus.FAILED, None, error))
                log.warning("job %s: %s", job.id, error)
                counts["lost_failed"] += 1
    counts["reenqueued"] = requeue_stray(services, now)
    return counts


def _waiting(services: Services) -> set[str]:
    """Ids of the jobs with an RQ copy waiting in a queue (whatever its RQ id)."""
    out: set[str] = set()
    for queue in (services.queue, services.background_queue):
        out |= {_text(raw)[:36] for raw in services.redis.lrange(queue.key, 0, -1)}
    return out


def _text(value: bytes | str) -> str:
    return value.decode() if isinstance(value, bytes) else value


def _in_hand(status: bytes | None, started: bytes | None, now: datetime) -> bool:
    """An RQ job a worker took recently (it may be claiming the job right now)."""
    if status != b"started" or not started:
        return False
    try:
        since = utcparse(started.decode())
    except ValueError:
        return False
    return (now - aware(since)).total_seconds() < STARTED_GRACE_S  # type: ignore[operator]


def requeue_stray(services: Services, now: datetime) -> int:
    """Enqueue again every queued job (older than `QUEUED_CHECK_AFTER_S`) with no RQ copy
    waiting or in a worker's hands; returns how many."""
    waiting = _waiting(services)
    old = now - timedelta(seconds=QUEUED_CHECK_AFTER_S)
    specs: list[JobSpec] = []
    kinds: dict[str, str] = {}
    after: tuple[datetime, str] | None = None
    while True:
        query = (
            select(Job.id, Job.rq_id, Job.timeout_s, Job.created_at, Job.kind)
            .where(
                Job.status == JobStatus.QUEUED.value,
                Job.created_at < old,
                Job.cancel_requested.is_(False),
            )
            .order_by(Job.created_at, Job.id)
            .limit(QUEUED_PAGE)
        )
        if after is not None:
            query = query.where(tuple_(Job.created_at, Job.id) > tuple_(*after))
        with services.sessions() as session:
            rows = session.execute(query).all()
        if not rows:
            break
        after = (rows[-1].created_at, rows[-1].id)
        kinds.update((r.id, r.kind) for r in rows)
        candidates = [r for r in rows if r.id not in waiting]
        if candidates:
            pipe = services.redis.pipeline(transaction=False)
            for r in candidates:
                pipe.hmget(RQJob.key_for(r.rq_id or r.id), "status", "started_at")
            states = pipe.execute()
            stray = [
                r
                for r, (status, started) in zip(candidates, states, strict=True)
                if not _in_hand(status, started, now)
            ]
            specs.extend(_new_ids(services, stray))
        if len(rows) < QUEUED_PAGE:
            break
    background = {r.job_id for r in specs if kinds.get(r.job_id) in BACKGROUND_KINDS}
    for queue, part in (
        (services.queue, [s for s in specs if s.job_id not in background]),
        (services.background_queue, [s for s in specs if s.job_id in background]),
    ):
        if part:  # one push for all pages: the oldest job ends up first
            enqueue_jobs(queue, part, front=True)  # by RQ itself: off the request path
    if specs:
        log.warning("re-enqueued %d queued jobs that were not on the queue", len(specs))
    return len(specs)


def _new_ids(services: Services, rows: list[QueuedRow]) -> list[JobSpec]:
    """Give each job of `rows` that is still queued under the same RQ id a new one."""
    specs: list[JobSpec] = []
    with services.sessions() as session:
        for r in rows:
            rq_id = requeue_id(r.id)
            if renew_rq_id(session, r.id, r.rq_id, rq_id):
                specs.append(JobSpec(r.id, rq_id, r.timeout_s))
        session.commit()
    return specs


class _Ticker:
    """Calls `tick` every `interval_s` on a daemon thread named `name` until stopped; a fault
    of one tick (a database or Redis hiccup) is logged and the next tick tries again."""

    def __init__(self, services: Services, name: str, interval_s: float) -> None:
        self.services = services
        self.interval_s = interval_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def tick(self) -> None:
        raise NotImplementedError

    def _run(self) -> None:
        while not self._stop.wait(self.interval_s):
            try:
                self.tick()
            except Exception as exc:  # a database or Redis hiccup: try again next round
                log.warning("%s: %s", self._thread.name, exc)


class Reconciler(_Ticker):
    """Runs `reconcile_once` every `reconcile_interval_s` on a daemon thread."""

    def __init__(self, services: Services) -> None:
        super().__init__(services, "reconciler", services.settings.reconcile_interval_s)

    def tick(self) -> None:
        reconcile_once(self.services)


class WebhookSender(_Ticker):
    """POSTs the webhooks' due deliveries (`domains_store.db.webhooks.deliver_due`) every
    `interval_s` on a daemon thread of its own, so a slow receiver never delays reconciling."""

    def __init__(self, services: Services, interval_s: float = 0.5) -> None:
        super().__init__(services, "webhooks", interval_s)

    def tick(self) -> None:
        from domains_store.db.webhooks import deliver_due

        deliver_due(self.services.sessions)
