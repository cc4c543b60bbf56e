"""The reconciler: no job stays "running" or "queued" forever.

- A running job whose heartbeat is older than `lost_after_s` belongs to a dead worker (killed,
  out of memory, machine gone): it is re-queued while it has attempts left, else failed.
  Versions are committed atomically with the job's success, so a lost job leaves no partial
  version behind.
- A running job asked to cancel that has not stopped after `cancel_grace_s` is killed through
  RQ's stop command and marked cancelled.
- A queued job whose RQ job vanished from Redis (e.g. Redis restarted) is enqueued again.
"""

from __future__ import annotations

import logging
import threading
from datetime import timedelta

from rq.command import send_stop_job_command
from rq.job import Job as RQJob
from rq.serializers import JSONSerializer
from sqlalchemy import select, update

from app.state import Services, enqueue_job
from domains_store.db.engine import aware
from domains_store.db.lifecycle import end_event, finish
from domains_store.db.models import Job, JobStatus, utcnow

log = logging.getLogger(__name__)

QUEUED_CHECK_AFTER_S = 30.0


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
                    result={"outcome": "cancelled", "message": "stopped after a cancel request"},
                ):
                    session.commit()
                    services.publish(job.id, end_event(JobStatus.CANCELLED, None, None))
                    counts["cancelled"] += 1
                continue
            silent = (now - beat).total_seconds()
            if silent <= s.lost_after_s:
                continue
            if job.attempts < s.max_attempts and not job.cancel_requested:
                rq_id = f"{job.id}-a{job.attempts + 1}"
                res = session.execute(
                    update(Job)
                    .where(Job.id == job.id, Job.status == JobStatus.RUNNING.value)
                    .where(Job.heartbeat_at == job.heartbeat_at)
                    .values(status=JobStatus.QUEUED.value, rq_id=rq_id, worker=None)
                )
                session.commit()
                if getattr(res, "rowcount", 0):
                    enqueue_job(services.queue, job.id, rq_id, job.timeout_s)
                    services.publish(job.id, {"type": "status", "status": "requeued"})
                    log.warning("job %s: worker lost, re-queued as %s", job.id, rq_id)
                    counts["lost_requeued"] += 1
                continue
            error = f"worker lost: no heartbeat for {silent:.0f} s (attempt {job.attempts})"
            if finish(session, job.id, JobStatus.FAILED, error=error):
                session.commit()
                services.publish(job.id, end_event(JobStatus.FAILED, None, error))
                log.warning("job %s: %s", job.id, error)
                counts["lost_failed"] += 1
        old = now - timedelta(seconds=QUEUED_CHECK_AFTER_S)
        queued = session.scalars(
            select(Job).where(Job.status == JobStatus.QUEUED.value, Job.created_at < old).limit(100)
        ).all()
        for job in queued:
            rq_id = job.rq_id or job.id
            if RQJob.exists(rq_id, services.redis):
                continue
            enqueue_job(services.queue, job.id, rq_id, job.timeout_s)
            counts["reenqueued"] += 1
    return counts


class Reconciler:
    """Runs `reconcile_once` every `reconcile_interval_s` on a daemon thread."""

    def __init__(self, services: Services) -> None:
        self.services = services
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="reconciler", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def _run(self) -> None:
        while not self._stop.wait(self.services.settings.reconcile_interval_s):
            try:
                reconcile_once(self.services)
            except Exception as exc:  # a database or Redis hiccup: try again next round
                log.warning("reconciler: %s", exc)
