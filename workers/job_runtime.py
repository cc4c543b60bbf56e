"""Around a job's run: the worker's resources, the claim, the heartbeat, the memory watch, the
progress, and what becomes of a run cut short. `workers.jobs` has the RQ entry points and the
runs; every job row is written by `domains_store.db.lifecycle`."""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import threading
import time
import uuid
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from redis import Redis
from rq.job import Job as RQJob
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session, sessionmaker

from domains_store.db import lifecycle, make_engine, make_sessionmaker
from domains_store.db.lifecycle import MAX_EVENTS, Claim, end_event, publish_event
from domains_store.db.models import Job, JobStatus
from domains_store.settings import Settings

if TYPE_CHECKING:
    import psutil

log = logging.getLogger(__name__)

#: pauses between the tries of a claim that failed because the database did not answer
CLAIM_RETRY_S = (0.5, 1.0, 2.0)
#: a job whose domain has its maximum of jobs running goes back to the queue after this pause
DOMAIN_BUSY_PAUSE_S = 0.5

#: set in a worker process once it stops its work horse for a shutdown
SHUTTING_DOWN = threading.Event()


class JobError(RuntimeError):
    """The job cannot run as asked; the message is shown to the user."""


class ServerGone(RuntimeError):
    """`serve` stopped while the job ran: it is interrupted (re-queued or failed), not failed
    for what it asked."""


@dataclass
class Context:
    """Per-process resources of a worker (created after the fork, never inherited)."""

    settings: Settings
    sessions: sessionmaker[Session]
    redis: Redis
    pid: int


_CONTEXT: Context | None = None


def context() -> Context:
    """This process's `Context`, made on first use in each process."""
    global _CONTEXT
    if _CONTEXT is None or _CONTEXT.pid != os.getpid():
        settings = Settings()
        engine = make_engine(settings.resolved_database_url(), pool_size=2)
        redis = Redis.from_url(settings.resolved_redis_url())
        _CONTEXT = Context(settings, make_sessionmaker(engine), redis, os.getpid())
    return _CONTEXT


def publish(ctx: Context, job_id: str, event: dict[str, Any]) -> None:
    """Append `event` to job `job_id`'s event list (best effort, never raises)."""
    publish_event(ctx.redis, ctx.settings.redis_prefix, job_id, event)


class Progress:
    """Publishes events and keeps the latest summary for the heartbeat to store."""

    def __init__(self, ctx: Context, job_id: str) -> None:
        self.ctx = ctx
        self.job_id = job_id
        self.latest: dict[str, Any] = {}
        self.count = 0
        self.lock = threading.Lock()

    def __call__(self, event: dict[str, Any]) -> None:
        with self.lock:
            self.count += 1
            kind = str(event.get("type", "event"))
            self.latest = {**self.latest, **{k: v for k, v in event.items() if _scalar(v)}}
            self.latest["events"] = self.count
            if self.count > MAX_EVENTS and kind not in ("phase", "result", "end"):
                return
        publish(self.ctx, self.job_id, event)

    def snapshot(self) -> dict[str, Any]:
        """A copy of the latest summary."""
        with self.lock:
            return dict(self.latest)


def _scalar(v: object) -> bool:
    return isinstance(v, str | int | float | bool) or v is None


class Heartbeat(threading.Thread):
    """Every `heartbeat_s`, stamps the running job's row with the time and the latest progress;
    sets `stop` once the job is asked to cancel or is no longer running (declared lost,
    finished elsewhere). Ends the process if `serve` is gone."""

    def __init__(self, ctx: Context, job_id: str, progress: Progress, stop: threading.Event):
        super().__init__(name=f"heartbeat-{job_id[:8]}", daemon=True)
        self.ctx, self.job_id, self.progress, self.stop_flag = ctx, job_id, progress, stop
        self.done = threading.Event()

    def run(self) -> None:
        while not self.done.wait(self.ctx.settings.heartbeat_s):
            if server_gone():
                # `serve` is gone (killed) and so is our worker: nobody is left to stop us.
                interrupted(self.ctx, self.job_id, "interrupted: the server stopped")
                os._exit(1)
            try:
                with self.ctx.sessions() as s:
                    go_on = lifecycle.heartbeat(s, self.job_id, self.progress.snapshot())
                    s.commit()
                if not go_on:
                    self.stop_flag.set()
            except Exception as exc:  # a missed beat is tolerated; the next one retries
                log.warning("heartbeat of %s: %s", self.job_id, exc)


def memory_error(used_mb: float, limit_mb: int) -> str:
    """The error of a job that held `used_mb` against its limit."""
    return f"memory limit: the job used {used_mb:.0f} MB, above METASKILL_JOB_MEMORY_MB={limit_mb}"


class MemoryWatch(threading.Thread):
    """Fails the job when the work horse and its children hold more resident memory than
    METASKILL_JOB_MEMORY_MB, then ends the horse: a clear error instead of the machine's OOM
    killer (polled every `interval_s`; a spike between two looks is not seen).

    The job's own end takes `lock` and calls `over_limit` once more before it records how the
    job ended: a job that finishes just as the watch sees it over the limit fails either way,
    instead of whichever thread wrote first deciding."""

    def __init__(
        self, ctx: Context, job_id: str, done: threading.Event, interval_s: float = 0.25
    ) -> None:
        super().__init__(name=f"memory-{job_id[:8]}", daemon=True)
        self.ctx, self.job_id, self.done, self.interval_s = ctx, job_id, done, interval_s
        self.lock = threading.Lock()
        #: set under `lock` by the job's end: the watch no longer fails the job
        self.closed = False

    def measure(self) -> tuple[float, list[psutil.Process]]:
        """(resident MB of the horse and its children, those processes)."""
        import psutil

        me = psutil.Process()
        procs = [me, *me.children(recursive=True)]
        used = 0
        for p in procs:
            with contextlib.suppress(psutil.Error):
                used += p.memory_info().rss
        return used / 2**20, procs

    def over_limit(self) -> str | None:
        """The error if the job holds more than its limit now, else None."""
        import psutil

        limit_mb = self.ctx.settings.job_memory_mb
        try:
            used_mb, _ = self.measure()
        except psutil.Error:
            return None
        return None if used_mb <= limit_mb else memory_error(used_mb, limit_mb)

    def run(self) -> None:
        import psutil

        limit_mb = self.ctx.settings.job_memory_mb
        while not self.done.wait(self.interval_s):
            try:
                used_mb, procs = self.measure()
            except psutil.Error:
                continue
            if used_mb <= limit_mb:
                continue
            with self.lock:
                if self.closed:
                    return  # the job's end has recorded it (and checked the limit itself)
                self._fail(memory_error(used_mb, limit_mb))
                for p in procs[1:]:
                    with contextlib.suppress(psutil.Error):
                        p.kill()
                os._exit(1)

    def _fail(self, error: str) -> None:
        """running -> failed with `error`, and the job's `end` event if it moved."""
        log.error("job %s: %s", self.job_id, error)
        with self.ctx.sessions() as s:
            moved = lifecycle.fail(s, self.job_id, error)
            s.commit()
        if moved:
            publish(self.ctx, self.job_id, end_event(JobStatus.FAILED, None, error))


def server_gone() -> bool:
    """True if this process was started under `metaskill serve` (METASKILL_PARENT_PID) and
    that process is gone."""
    parent = os.environ.get("METASKILL_PARENT_PID", "")
    if not parent.isdigit():
        return False
    try:
        os.kill(int(parent), 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def interrupted(ctx: Context, job_id: str, reason: str) -> Literal["requeued", "failed", ""]:
    """A running job whose run was cut short (its work horse killed, a shutdown) is re-queued
    while it has attempts left (METASKILL_MAX_ATTEMPTS), else failed with `reason`. Returns
    "requeued", "failed", or "" if the job was not running (finished or moved meanwhile)."""
    with ctx.sessions() as s:
        job = s.get(Job, job_id)
        if job is None or job.status != JobStatus.RUNNING.value:
            return ""
        attempts, limit = job.attempts, ctx.settings.max_attempts
        if lifecycle.retries_left(job, limit):
            kind, timeout_s = job.kind, job.timeout_s
            rq_id = lifecycle.attempt_rq_id(job_id, attempts)
            moved = lifecycle.requeue(s, job_id, rq_id, attempts=attempts)
            s.commit()
            if not moved:
                return ""
            log.warning("job %s: %s; re-queued as %s", job_id, reason, rq_id)
            _enqueue_again(ctx, job_id, kind, rq_id, timeout_s)
            return "requeued"
        error = f"{reason} (attempt {attempts} of {limit})"
        if not lifecycle.fail(s, job_id, error):
            return ""
        s.commit()
    log.warning("job %s: %s", job_id, error)
    publish(ctx, job_id, end_event(JobStatus.FAILED, None, error))
    return "failed"


def _enqueue_again(ctx: Context, job_id: str, kind: str, rq_id: str, timeout_s: float) -> None:
    """Enqueue the re-queued job `job_id` as `rq_id` and say so in its events (a Redis fault
    leaves it queued in SQL, where the reconciler finds it)."""
    from redis.exceptions import RedisError

    from domains_store.db.queue import enqueue_job, queue_for

    try:
        enqueue_job(queue_for(kind, ctx.settings, ctx.redis), job_id, rq_id, timeout_s)
    except RedisError as exc:  # it stays queued in SQL: the reconciler enqueues it
        log.warning("job %s: could not enqueue it again: %s", job_id, exc)
    publish(ctx, job_id, {"type": "status", "status": "requeued"})


def worker_name() -> str:
    """This process, as a job's row names the worker running it."""
    return f"{socket.gethostname()}:{os.getpid()}"


def claim(ctx: Context, job_id: str, rq_id: str | None) -> Claim:
    """`lifecycle.claim` of job `job_id` for this worker, its RQ copy `rq_id`."""
    with ctx.sessions() as s:
        return lifecycle.claim(
            s,
            job_id,
            worker=worker_name(),
            max_running=ctx.settings.max_running_per_domain,
            rq_id=rq_id,
        )


def _requeue_copy(ctx: Context, job_id: str, rq_job: RQJob | None, tag: str, front: bool) -> None:
    """Put a new RQ copy of job `job_id` (its row stays queued) on the queue."""
    from domains_store.db.queue import JobSpec, enqueue_jobs, make_background_queue, make_queue

    timeout = float(getattr(rq_job, "timeout", None) or ctx.settings.max_budget_s)
    spec = JobSpec(job_id, f"{job_id}-{tag}{uuid.uuid4().hex[:8]}", max(timeout - 1, 1))
    # back to the queue it came from (the database may be what is down)
    background = make_background_queue(ctx.settings, ctx.redis)
    origin = getattr(rq_job, "origin", None)
    queue = background if origin == background.name else make_queue(ctx.settings, ctx.redis)
    enqueue_jobs(queue, [spec], front=front)


def claim_or_hand_back(ctx: Context, job_id: str) -> bool | None:
    """`claim`, tried again while the database does not answer; if it still does not, the
    job goes back to the front of the queue under a new RQ id (None): a database outage
    delays jobs, it does not fail them. (The job's row stays queued; if this enqueue fails
    too, the reconciler enqueues it once the database is back.) A job whose domain is busy
    goes to the back of the queue (None), so that other domains' jobs run meanwhile. True if
    this worker runs it, False if it is not queued any more."""
    from rq import get_current_job

    rq_job = get_current_job()
    rq_id = rq_job.id if rq_job is not None else None
    if server_gone():  # this worker is stopping: the job is not started, not an attempt used
        _requeue_copy(ctx, job_id, rq_job, "s", front=True)
        return None
    for pause in (*CLAIM_RETRY_S, None):
        try:
            claimed = claim(ctx, job_id, rq_id)
        except DBAPIError as exc:
            if pause is None:
                log.warning("job %s: cannot claim it (%s); handing it back", job_id, exc.orig)
                break
            time.sleep(pause)
            continue
        if claimed is not Claim.BUSY:
            return claimed is Claim.CLAIMED
        log.info("job %s: its domain has its maximum of jobs running; later", job_id)
        time.sleep(DOMAIN_BUSY_PAUSE_S)
        _requeue_copy(ctx, job_id, rq_job, "d", front=False)
        return None
    _requeue_copy(ctx, job_id, rq_job, "h", front=True)
    return None


#: how a run ended, to be stored: None for the status when it is stored already (with a new
#: version, in that commit's transaction)
Ending = tuple[JobStatus | None, dict[str, Any] | None, str | None]


def record_ending(ctx: Context, job_id: str, watch: MemoryWatch, ending: Ending) -> Ending:
    """Store how the run ended (`ending`; running -> its status), unless the job holds more
    memory than its limit now: then it fails for that. The watch is closed first, under its
    lock, so that it cannot fail the job between this check and the record. Returns what was
    stored."""
    status, result, error = ending
    with watch.lock:
        watch.closed = True
        over = watch.over_limit()
        if over is not None and status is not None:
            log.error("job %s: %s", job_id, over)
            status, result, error = JobStatus.FAILED, None, over
        if status is not None:
            with ctx.sessions() as s:
                lifecycle.finish(s, job_id, status, result=result, error=error)
                s.commit()
    return status, result, error


def close_run(ctx: Context, job_id: str, progress: Progress, ending: Ending) -> JobStatus:
    """After the run's end is stored: its last progress summary says how the job ended (not
    "running") and its `end` event is published. Returns the job's final status (failed if
    its row is gone; then `ending` is what the event says)."""
    _, result, error = ending
    with ctx.sessions() as s:
        job = s.get(Job, job_id)
        final = JobStatus(job.status) if job else JobStatus.FAILED
        final_result, final_error = (job.result, job.error) if job else (result, error)
        if job is not None:
            latest = {**progress.snapshot(), "status": final.value}
            if job.outcome:
                latest["outcome"] = job.outcome
            lifecycle.record_progress(s, job_id, latest)
            s.commit()
    progress(end_event(final, final_result, final_error))
    return final
