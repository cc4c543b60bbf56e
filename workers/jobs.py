"""RQ job entry points. They take JSON-able ids only; everything else is in the database.

`run_job(job_id)` runs a goal or demonstration job: it loads the domain's head version (or, for
a domain without one, stores the scene's initial knowledge as version 1), opens the world,
plans with the head knowledge and executes the plan with verification. If the goal is reached,
the job ends "solved by planning" and no version is written. Otherwise exploration
(`workers.explore.api.run_goal`) runs, and an extension is committed as a new version
atomically with the job's success. The outcome is stored in SQL, never only in RQ's result
(which expires after 500 s by default).

While it runs, a heartbeat thread stamps the job row every `heartbeat_s` (the reconciler
declares a silent job lost), copies the latest progress into it, and turns a cancel request
into `should_stop()`.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from redis import Redis
from rq.timeouts import JobTimeoutException
from sqlalchemy import func, select, update
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session, aliased, sessionmaker

from domains_store.db import make_engine, make_sessionmaker
from domains_store.db.background import (
    certify_job,
    enqueue_certify,
    enqueue_stored,
    practice_job,
)
from domains_store.db.diff import RebaseConflict
from domains_store.db.evidence import Execution, action_definition, add_evidence, add_soundness
from domains_store.db.lifecycle import MAX_EVENTS, end_event, finish, publish_event
from domains_store.db.models import (
    TERMINAL,
    Demonstration,
    Domain,
    Job,
    JobStatus,
    utcnow,
)
from domains_store.db.store import (
    CommitResult,
    commit_version,
    get_domain,
    head_version,
    load_kb,
)
from domains_store.defaults import DEFAULT_BUDGET_S
from domains_store.methods import DEFAULT_METHOD
from domains_store.model import GoalRecord, KnowledgeBase
from domains_store.outcomes import USER_KINDS, JobKind, JobOutcome
from domains_store.pddl_parse import PDDLError, parse_literals
from domains_store.settings import Settings
from domains_store.validation import Invalid, parse_goal
from scenarios.knowledge import with_current_skills
from workers import snapshots

log = logging.getLogger(__name__)

#: the outcomes of a goal that extended nothing: its failed plan may still refine the knowledge
_UNLEARNED = (JobOutcome.NOT_LEARNED, JobOutcome.REACHED_BY_SEARCH)


@dataclass
class Context:
    """Per-process resources of a worker (created after the fork, never inherited)."""

    settings: Settings
    sessions: sessionmaker[Session]
    redis: Redis
    pid: int


_CONTEXT: Context | None = None

#: set in a worker process once it stops its work horse for a shutdown
SHUTTING_DOWN = threading.Event()


def context() -> Context:
    global _CONTEXT
    if _CONTEXT is None or _CONTEXT.pid != os.getpid():
        settings = Settings()
        engine = make_engine(settings.resolved_database_url(), pool_size=2)
        redis = Redis.from_url(settings.resolved_redis_url())
        _CONTEXT = Context(settings, make_sessionmaker(engine), redis, os.getpid())
    return _CONTEXT


class JobError(RuntimeError):
    """The job cannot run as asked; the message is shown to the user."""


class ServerGone(RuntimeError):
    """`serve` stopped while the job ran: it is interrupted (re-queued or failed), not failed
    for what it asked."""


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
        publish_event(self.ctx.redis, self.ctx.settings.redis_prefix, self.job_id, event)


def _scalar(v: object) -> bool:
    return isinstance(v, str | int | float | bool) or v is None


class Heartbeat(threading.Thread):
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
                    with self.progress.lock:
                        latest = dict(self.progress.latest)
                    res = s.execute(
                        update(Job)
                        .where(Job.id == self.job_id, Job.status == JobStatus.RUNNING.value)
                        .values(heartbeat_at=utcnow(), progress=latest)
                    )
                    cancel = s.scalar(select(Job.cancel_requested).where(Job.id == self.job_id))
                    s.commit()
                if cancel or not getattr(res, "rowcount", 0):
                    self.stop_flag.set()
            except Exception as exc:  # a missed beat is tolerated; the next one retries
                log.warning("heartbeat of %s: %s", self.job_id, exc)


#: pauses between the tries of a claim that failed because the database did not answer
CLAIM_RETRY_S = (0.5, 1.0, 2.0)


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

    def measure(self) -> tuple[float, list[Any]]:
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
            error = memory_error(used_mb, limit_mb)
            with self.lock:
                if self.closed:
                    return  # the job's end has recorded it (and checked the limit itself)
                log.error("job %s: %s", self.job_id, error)
                with self.ctx.sessions() as s:
                    moved = finish(s, self.job_id, JobStatus.FAILED, error=error)
                    s.commit()
                if moved:
                    end = end_event(JobStatus.FAILED, None, error)
                    publish_event(self.ctx.redis, self.ctx.settings.redis_prefix, self.job_id, end)
                for p in procs[1:]:
                    with contextlib.suppress(psutil.Error):
                        p.kill()
                os._exit(1)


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


def interrupted(ctx: Context, job_id: str, reason: str) -> str:
    """A running job whose run was cut short (its work horse killed, a shutdown) is re-queued
    while it has attempts left (METASKILL_MAX_ATTEMPTS), else failed with `reason`. Returns
    "requeued", "failed", or "" if the job was not running (finished or moved meanwhile)."""
    from redis.exceptions import RedisError

    from domains_store.db.queue import enqueue_job, queue_for

    with ctx.sessions() as s:
        job = s.get(Job, job_id)
        if job is None or job.status != JobStatus.RUNNING.value:
            return ""
        attempts, limit = job.attempts, ctx.settings.max_attempts
        if attempts < limit and not job.cancel_requested:
            rq_id = f"{job_id}-a{attempts + 1}"
            res = s.execute(
                update(Job)
                .where(
                    Job.id == job_id,
                    Job.status == JobStatus.RUNNING.value,
                    Job.attempts == attempts,
                )
                .values(status=JobStatus.QUEUED.value, rq_id=rq_id, worker=None)
            )
            s.commit()
            if not getattr(res, "rowcount", 0):
                return ""
            log.warning("job %s: %s; re-queued as %s", job_id, reason, rq_id)
            try:
                queue = queue_for(job.kind, ctx.settings, ctx.redis)
                enqueue_job(queue, job_id, rq_id, job.timeout_s)
            except RedisError as exc:  # it stays queued in SQL: the reconciler enqueues it
                log.warning("job %s: could not enqueue it again: %s", job_id, exc)
            publish_event(
                ctx.redis,
                ctx.settings.redis_prefix,
                job_id,
                {"type": "status", "status": "requeued"},
            )
            return "requeued"
        error = f"{reason} (attempt {attempts} of {limit})"
        if not finish(s, job_id, JobStatus.FAILED, error=error):
            return ""
        s.commit()
    log.warning("job %s: %s", job_id, error)
    publish_event(
        ctx.redis, ctx.settings.redis_prefix, job_id, end_event(JobStatus.FAILED, None, error)
    )
    return "failed"


def on_horse_killed(rq_job: Any, retpid: Any, ret_val: Any, rusage: Any) -> None:
    """RQ's work-horse-killed handler (in the worker process): the job is interrupted, not
    left running until the reconciler notices its silence."""
    job_id = _our_id(rq_job)
    if job_id is None:
        return
    if SHUTTING_DOWN.is_set():
        reason = "interrupted by a worker shutdown"
    elif isinstance(ret_val, int) and os.WIFSIGNALED(ret_val):
        reason = f"the work horse was killed (signal {os.WTERMSIG(ret_val)})"
    else:
        reason = f"the work horse ended unexpectedly (status {ret_val})"
    interrupted(context(), job_id, reason)


#: a job whose domain has its maximum of jobs running goes back to the queue after this pause
DOMAIN_BUSY_PAUSE_S = 0.5


def _claim(ctx: Context, job_id: str, rq_id: str | None) -> bool | str:
    """queued -> running, unless cancelled meanwhile; False if someone else has it, "busy"
    if its domain has METASKILL_MAX_RUNNING_PER_DOMAIN jobs running. The row then names this
    RQ copy (`rq_id`), whichever of the job's copies it is."""
    now = utcnow()
    values: dict[str, Any] = {} if rq_id is None else {"rq_id": rq_id}
    with ctx.sessions() as s:
        domain = s.scalar(select(Job.domain).where(Job.id == job_id))
        if domain is None:
            return False
        # The domain's row is locked (PostgreSQL) so that claims of its jobs count one at a
        # time. The count is part of the UPDATE itself: on SQLite, where FOR UPDATE means
        # nothing, two claims could each read "none running" before either wrote, but one
        # statement is atomic.
        s.execute(select(Domain.id).where(Domain.name == domain).with_for_update())
        other = aliased(Job)
        running = (
            select(func.count())
            .select_from(other)
            .where(other.domain == domain, other.status == JobStatus.RUNNING.value)
            .scalar_subquery()
        )
        res = s.execute(
            update(Job)
            .where(
                Job.id == job_id,
                Job.status == JobStatus.QUEUED.value,
                Job.cancel_requested.is_(False),
                running < ctx.settings.max_running_per_domain,
            )
            .values(
                status=JobStatus.RUNNING.value,
                started_at=now,
                heartbeat_at=now,
                attempts=Job.attempts + 1,
                worker=f"{socket.gethostname()}:{os.getpid()}",
                **values,
            )
        )
        if getattr(res, "rowcount", 0):
            s.commit()
            return True
        s.rollback()
        row = s.execute(select(Job.status, Job.cancel_requested).where(Job.id == job_id)).first()
        if row is not None and row[0] == JobStatus.QUEUED.value and not row[1]:
            return "busy"  # still queued: only the domain's limit kept it
        return False


def _requeue_copy(ctx: Context, job_id: str, rq_job: Any, tag: str, front: bool) -> None:
    """Put a new RQ copy of job `job_id` (its row stays queued) on the queue."""
    from domains_store.db.queue import JobSpec, enqueue_jobs, make_background_queue, make_queue

    timeout = float(getattr(rq_job, "timeout", None) or ctx.settings.max_budget_s)
    spec = JobSpec(job_id, f"{job_id}-{tag}{uuid.uuid4().hex[:8]}", max(timeout - 1, 1))
    # back to the queue it came from (the database may be what is down)
    background = make_background_queue(ctx.settings, ctx.redis)
    origin = getattr(rq_job, "origin", None)
    queue = background if origin == background.name else make_queue(ctx.settings, ctx.redis)
    enqueue_jobs(queue, [spec], front=front)


def _claim_or_hand_back(ctx: Context, job_id: str) -> bool | None:
    """`_claim`, tried again while the database does not answer; if it still does not, the
    job goes back to the front of the queue under a new RQ id (None): a database outage
    delays jobs, it does not fail them. (The job's row stays queued; if this enqueue fails
    too, the reconciler enqueues it once the database is back.) A job whose domain is busy
    goes to the back of the queue (None), so that other domains' jobs run meanwhile."""
    from rq import get_current_job

    rq_job = get_current_job()
    rq_id = rq_job.id if rq_job is not None else None
    if server_gone():  # this worker is stopping: the job is not started, not an attempt used
        _requeue_copy(ctx, job_id, rq_job, "s", front=True)
        return None
    for pause in (*CLAIM_RETRY_S, None):
        try:
            claimed = _claim(ctx, job_id, rq_id)
        except DBAPIError as exc:
            if pause is None:
                log.warning("job %s: cannot claim it (%s); handing it back", job_id, exc.orig)
                break
            time.sleep(pause)
            continue
        if claimed != "busy":
            return bool(claimed)
        log.info("job %s: its domain has its maximum of jobs running; later", job_id)
        time.sleep(DOMAIN_BUSY_PAUSE_S)
        _requeue_copy(ctx, job_id, rq_job, "d", front=False)
        return None
    _requeue_copy(ctx, job_id, rq_job, "h", front=True)
    return None


def run_job(job_id: str) -> dict[str, Any]:
    """The RQ entry point: run job `job_id` and store its outcome in SQL."""
    ctx = context()
    claimed = _claim_or_hand_back(ctx, job_id)
    if claimed is None:
        return {"job_id": job_id, "handed_back": True}
    if not claimed:
        log.info("job %s is not queued any more; skipping", job_id)
        return {"job_id": job_id, "skipped": True}
    progress = Progress(ctx, job_id)
    progress({"type": "status", "status": "running", "pid": os.getpid()})
    stop = threading.Event()
    beat = Heartbeat(ctx, job_id, progress, stop)
    beat.start()
    watch = MemoryWatch(ctx, job_id, beat.done)
    watch.start()
    try:
        status, result, error = _run(ctx, job_id, progress, stop)
    except JobError as exc:
        status, result, error = JobStatus.FAILED, None, str(exc)
    except ServerGone:
        beat.done.set()
        outcome = interrupted(ctx, job_id, "interrupted: the server stopped")
        return {"job_id": job_id, "interrupted": outcome}
    except JobTimeoutException as exc:
        # RQ's hard limit (budget + margin): record it, then let RQ see the timeout too.
        beat.done.set()
        error = f"timed out: {exc}"
        with ctx.sessions() as s:
            finish(s, job_id, JobStatus.FAILED, error=error)
            s.commit()
        progress(end_event(JobStatus.FAILED, None, error))
        raise
    except Exception as exc:
        log.exception("job %s crashed", job_id)
        status, result, error = JobStatus.FAILED, None, f"{type(exc).__name__}: {exc}"
    finally:
        beat.done.set()
    with watch.lock:  # the watch cannot fail the job between this check and the record
        watch.closed = True
        over = watch.over_limit()
        if over is not None and status is not None:
            log.error("job %s: %s", job_id, over)
            status, result, error = JobStatus.FAILED, None, over
        if status is not None:  # None: already finished together with a new version
            with ctx.sessions() as s:
                finish(s, job_id, status, result=result, error=error)
                s.commit()
    with ctx.sessions() as s:
        job = s.get(Job, job_id)
        final = JobStatus(job.status) if job else JobStatus.FAILED
        final_result, final_error = (job.result, job.error) if job else (result, error)
        if job is not None:
            # the last progress summary says how the job ended, not "running"
            with progress.lock:
                latest = {**progress.latest, "status": final.value}
            if job.outcome:
                latest["outcome"] = job.outcome
            s.execute(update(Job).where(Job.id == job_id).values(progress=latest))
            s.commit()
    progress(end_event(final, final_result, final_error))
    log.info("job %s ran to its end: %s", job_id, final.value)  # one line per completed run
    return {"job_id": job_id, "status": final.value}


def _planned_goals(ctx: Context, domain_name: str, base: int | None) -> list[GoalRecord]:
    """Goals jobs on `domain_name` solved by planning alone with version `base`: a new version
    must keep solving them too, so they are re-checked and recorded with it."""
    if base is None:
        return []
    with ctx.sessions() as s:
        rows = s.execute(
            select(Job.request)
            .where(
                Job.domain == domain_name,
                Job.outcome == JobOutcome.SOLVED_BY_PLANNING.value,
                Job.base_version == base,
            )
            .order_by(Job.created_at)
            .limit(200)
        ).all()
    out: dict[tuple[str, str], GoalRecord] = {}
    for (request,) in rows:
        try:
            goal = tuple(parse_literals(str(request.get("goal", ""))))
            record = GoalRecord(goal, str(request.get("variant") or ""), "planned")
        except (PDDLError, ValueError):
            continue
        out.setdefault(record.key, record)
    return list(out.values())


def _run(
    ctx: Context, job_id: str, progress: Progress, stop: threading.Event
) -> tuple[JobStatus | None, dict[str, Any] | None, str | None]:
    from workers.explore import api as explore_api
    from workers.explore.verification import Verifier, WorldPool
    from workers.planning import make_checkers, make_planner
    from workers.worlds import open_scene

    with ctx.sessions() as s:
        job = s.get(Job, job_id)
        assert job is not None
        if job.kind == JobKind.CERTIFY:
            return _run_certify(ctx, job_id, progress, stop)
        if job.kind == JobKind.PRACTICE:
            return _run_practice(ctx, job_id, progress, stop)
        request = dict(job.request)
        kind, domain_name, scene = job.kind, job.domain, job.scene
        demo = s.scalar(select(Demonstration).where(Demonstration.job_id == job_id))
        demo_data = (list(demo.skills), list(demo.parameters)) if demo is not None else None
        domain = get_domain(s, domain_name)
        head = head_version(s, domain)
        # a version stored before the scene's skills changed plans with today's skills
        kb = with_current_skills(load_kb(head)) if head is not None else None
        base = head.number if head is not None else None

    progress({"type": "phase", "phase": "opening", "scene": scene})
    seed = int(request.get("seed", 0))
    variant = str(request.get("variant") or "")
    world, scene_kb = open_scene(scene, variant or None, seed)

    def open_variant(name: str) -> tuple[Any, KnowledgeBase]:
        return open_scene(scene, name or None, seed, pictures=False)

    pool = WorldPool(open_variant)
    planner = make_planner(ctx.settings.planner)
    checkers = make_checkers(ctx.settings.soundness_planner_names())
    try:
        if kb is None:
            first = commit_version(
                ctx.sessions,
                domain_name,
                scene_kb,
                base_number=None,
                message=f"initial knowledge of scene {scene}",
            )
            with ctx.sessions() as s:
                v = head_version(s, get_domain(s, domain_name))
                assert v is not None
                kb, base = load_kb(v), v.number
            log.info("domain %s: initial version %d", domain_name, first.number)
        with ctx.sessions() as s:
            s.execute(update(Job).where(Job.id == job_id).values(base_version=base))
            s.commit()
        try:
            goal = parse_goal(str(request["goal"]), kb.on_scene_objects(scene_kb))
        except Invalid as exc:
            raise JobError(str(exc)) from None
        if stop.is_set():
            return (
                JobStatus.CANCELLED,
                {"outcome": JobOutcome.CANCELLED, "message": "cancelled"},
                None,
            )
        demonstration = None
        if demo_data is not None:
            skills, params = demo_data
            demonstration = explore_api.Demonstration(
                skills=tuple(skills),
                parameters=tuple(dict(p) for p in params) if params else tuple({} for _ in skills),
            )
        goal_request = explore_api.GoalRequest(
            goal=goal,
            method=str(request.get("method", DEFAULT_METHOD)),
            budget_s=float(request.get("budget_s", DEFAULT_BUDGET_S)),
            seed=seed,
            demonstration=demonstration,
            variant=variant,
        )
        verifier = Verifier(pool, planner, explore_api.volatile_predicates(kb), checkers=checkers)
        initial = world.save()
        if snapshots.job_before(ctx.settings.data_dir, job_id, world):
            progress({"type": "picture", "which": "before"})  # a watching page shows it now
        pool.register(variant, world, initial, scene_kb)
        progress({"type": "phase", "phase": "planning"})
        outcome = explore_api.run_goal(
            kb,
            world,
            goal_request,
            planner=planner,
            on_event=progress,
            should_stop=stop.is_set,
            verifier=verifier,
            protect=_planned_goals(ctx, domain_name, base),
            initial_state=initial,
            scene_kb=scene_kb,
        )
        # before the outcome is stored: a finished job has its pictures
        snapshots.job_after(
            ctx.settings.data_dir, job_id, world, outcome.kb, outcome.plan, outcome.success, initial
        )
        _store_evidence(ctx, job_id, domain_name, kb, base, verifier)
        refined = None
        if outcome.status in _UNLEARNED and outcome.first is not None:
            protected = [*kb.goals, *_planned_goals(ctx, domain_name, base)]
            refined = explore_api.refine_from_failure(kb, outcome.first, verifier, protected)
        return _finish_outcome(
            ctx, job_id, kind, request, kb, base, outcome, verifier, progress, refined
        )
    finally:
        pool.close()
        planner.close()
        for checker in checkers:
            checker.close()
        world.close()


def _finish_outcome(
    ctx: Context,
    job_id: str,
    kind: str,
    request: dict[str, Any],
    base_kb: KnowledgeBase,
    base: int | None,
    outcome: Any,
    verifier: Any,
    progress: Progress,
    refined: tuple[KnowledgeBase, list[str]] | None = None,
) -> tuple[JobStatus | None, dict[str, Any] | None, str | None]:
    """Store what `run_goal` gave: a learned extension becomes a new version (committed with
    the job's success), anything else only the job's result. A job fails unless its goal was
    reached; one whose plan failed in execution and that learned nothing may still leave the
    knowledge `refined` (the failing actions guarded), committed as a new version."""
    result = {
        "outcome": outcome.status,
        "message": outcome.message,
        "plan": [list(step) for step in outcome.plan],
        "new_actions": list(outcome.new_actions),
        "changed_actions": list(outcome.changed_actions),
        "reached": bool(outcome.to_json()["reached"]),
        "learned": outcome.status == JobOutcome.LEARNED,
        "solved_by_planning_after": outcome.solved_by_planning_after,
        "checks": list(outcome.checks),
        "metrics": dict(outcome.metrics),
        "version": base,
    }
    if outcome.status == JobOutcome.LEARNED:
        committed = _commit_verified(
            ctx, job_id, kind, request, base_kb, base, outcome.kb, result, verifier, progress
        )
        if committed is not None:
            progress({"type": "result", **committed})
            return None, None, None
        if result.get("superseded_by"):
            # another member of its portfolio committed first: this one stops, storing nothing
            result = {**result, "outcome": JobOutcome.CANCELLED, "learned": False}
            result["message"] = f"{outcome.message}; {result.pop('conflict')}"
            progress({"type": "result", **result})
            return JobStatus.CANCELLED, result, None
        result = {**result, "outcome": JobOutcome.NOT_LEARNED, "learned": False}
        result["message"] = f"{outcome.message}; {result.pop('conflict', 'not stored')}"
    if refined is not None and outcome.status in _UNLEARNED:
        result["refined"] = _commit_refinement(ctx, job_id, request, base, refined, progress)
    progress({"type": "result", **result})
    if outcome.status == JobOutcome.CANCELLED:
        return JobStatus.CANCELLED, result, None
    if outcome.status in (JobOutcome.SOLVED_BY_PLANNING, JobOutcome.REACHED_BY_SEARCH):
        return JobStatus.SUCCEEDED, result, None
    return JobStatus.FAILED, result, result["message"] or "the goal was not learned"


def _commit_verified(
    ctx: Context,
    job_id: str,
    kind: str,
    request: dict[str, Any],
    base_kb: KnowledgeBase,
    base: int | None,
    kb: KnowledgeBase,
    result: dict[str, Any],
    verifier: Any,
    progress: Progress,
    message: str = "",
) -> dict[str, Any] | None:
    """Commit `kb` (verified against version `base`'s goals) as the new head, with the job's
    success in the same transaction (the version's message: `message`, or what the job asked).
    If the head moved meanwhile, the change is rebased onto it and the merge re-checked against
    every goal it records before it is committed. Returns the job's result, or None (and
    `result["conflict"]` says why) if nothing could be stored."""
    from domains_store.db.diff import rebase
    from domains_store.db.queue import make_background_queue
    from domains_store.db.store import HeadMoved

    with ctx.sessions() as s:
        scene = get_domain(s, request["domain"]).scene
    target, number = kb, base
    for _ in range(5):
        with ctx.sessions() as s:
            winner = portfolio_winner(s, request, job_id)
            if winner is not None:
                _superseded(result, winner)
                return None
            head = head_version(s, get_domain(s, request["domain"]))
            head_number = head.number if head is not None else None
            head_kb = load_kb(head) if head is not None else None
        if head_number != number and head_kb is not None:
            try:
                target = rebase(base_kb, head_kb, kb)
            except RebaseConflict as exc:
                result["conflict"] = f"cannot be combined with version {head_number}: {exc}"
                return None
            progress({"type": "phase", "phase": "rechecking", "head": head_number})
            checks = verifier.check_all(target, list(target.goals))
            for check in checks.checks:
                progress({"type": "verification", **check.to_json(), "role": "rebase"})
            if not checks.ok:
                bad = checks.failed[0]
                result["conflict"] = (
                    f"combined with version {head_number}, {bad.goal} fails: {bad.message}"
                )
                return None
            target = verifier.stamp(target)
            number = head_number
        stored: dict[str, Any] = {}
        certs: list[tuple[str, float]] = []

        def mark(
            session: Session,
            commit: CommitResult,
            number: int | None = number,
            stored: dict[str, Any] = stored,
            certs: list[tuple[str, float]] = certs,
        ) -> None:
            out = {
                **result,
                "version": commit.number,
                "new_version": commit.created,
                "rebased": number != base,
                "changes": commit.changes.get("summary", []),
            }
            out.pop("conflict", None)
            # a portfolio's members commit to one domain, whose row the commit holds: the
            # first one's success is seen here by any other
            winner = portfolio_winner(session, request, job_id)
            if winner is not None:
                raise PortfolioLost(winner)
            if server_gone():  # nothing is written once `serve` has stopped
                raise ServerGone("the server stopped; the extension is not stored")
            if not commit.created:
                out["message"] = (
                    f"{result['message']}; the head (version {commit.number}) already had it"
                )
            else:  # the new version's certification (and practice), queued with it
                certs.clear()
                cert = certify_job(request["domain"], scene, commit.number, ctx.settings)
                if cert is not None:
                    session.add(cert)
                    out["certify_job"] = cert.id
                    certs.append((cert.id, cert.timeout_s))
                # what a user's job learned is practised; what practice kept is not again
                practice = (
                    practice_job(
                        request["domain"],
                        scene,
                        commit.number,
                        _new_meta_actions(commit.changes),
                        ctx.settings,
                    )
                    if kind in USER_KINDS
                    else None
                )
                if practice is not None:
                    session.add(practice)
                    out["practice_job"] = practice.id
                    certs.append((practice.id, practice.timeout_s))
            if not finish(
                session, job_id, JobStatus.SUCCEEDED, result=out, result_version=commit.number
            ):
                # Declared lost or cancelled meanwhile: roll the version back with the job.
                raise JobError("the job was finished elsewhere; its extension is not stored")
            stored.update(out)

        try:
            commit = commit_version(
                ctx.sessions,
                request["domain"],
                target,
                base_number=number,
                job_id=job_id,
                message=message
                or f"{kind} {request['goal']} ({request.get('method', DEFAULT_METHOD)})",
                on_commit=mark,
                rebase=False,
            )
        except HeadMoved:
            continue
        except PortfolioLost as lost:
            _superseded(result, lost.winner)
            return None
        for cert_id, timeout in certs if commit.created else ():
            enqueue_stored(make_background_queue(ctx.settings, ctx.redis), cert_id, timeout)
        stop_portfolio(ctx, request, job_id)
        return stored
    result["conflict"] = "the head kept moving; nothing stored"
    return None


class PortfolioLost(Exception):
    """Another member of the job's portfolio committed its extension first."""

    def __init__(self, winner: str) -> None:
        super().__init__(winner)
        self.winner = winner


def portfolio_members(request: dict[str, Any], job_id: str) -> list[str]:
    """The other members of the job's portfolio (none if it is alone)."""
    portfolio = request.get("portfolio")
    if not isinstance(portfolio, dict):
        return []
    return [str(m) for m in portfolio.get("members", []) if str(m) != job_id]


def portfolio_winner(session: Session, request: dict[str, Any], job_id: str) -> str | None:
    """The member of the job's portfolio that learned (committed) already, if one has."""
    others = portfolio_members(request, job_id)
    if not others:
        return None
    return session.scalar(
        select(Job.id).where(Job.id.in_(others), Job.outcome == JobOutcome.LEARNED.value)
    )


def _superseded(result: dict[str, Any], winner: str) -> None:
    """Say in `result` that `winner`, of the same portfolio, learned first."""
    result["conflict"] = f"job {winner} of its portfolio learned first; nothing stored"
    result["superseded_by"] = winner


def stop_portfolio(ctx: Context, request: dict[str, Any], winner: str) -> None:
    """After `winner` committed: its portfolio's other members stop (a queued one at once, a
    running one at its next heartbeat, as a cancel), and commit nothing."""
    others = portfolio_members(request, winner)
    if not others:
        return
    why = {
        "outcome": JobOutcome.CANCELLED,
        "message": f"job {winner} of its portfolio learned first",
    }
    with ctx.sessions() as s:
        s.execute(
            update(Job)
            .where(Job.id.in_(others), Job.status.notin_(TERMINAL))
            .values(
                cancel_requested=True,
                cancel_requested_at=utcnow(),
                cancelled_by=f"portfolio ({winner[:8]})",
            )
        )
        dropped = [
            job_id
            for job_id in others
            if finish(s, job_id, JobStatus.CANCELLED, from_statuses=(JobStatus.QUEUED,), result=why)
        ]
        s.commit()
    for job_id in dropped:
        publish_event(
            ctx.redis, ctx.settings.redis_prefix, job_id, end_event(JobStatus.CANCELLED, why, None)
        )
    log.info("portfolio of %s: %d members asked to stop", winner, len(others))


def _our_id(rq_job: Any) -> str | None:
    """Our job id, if `rq_job` is the current run of it (not an earlier, re-queued one)."""
    args = getattr(rq_job, "args", None) or ()
    if not args:
        return None
    job_id = str(args[0])
    with context().sessions() as s:
        current = s.scalar(select(Job.rq_id).where(Job.id == job_id))
    return job_id if current in (None, getattr(rq_job, "id", None)) else None


def on_rq_failure(rq_job: Any, connection: Any, exc_type: Any, value: Any, tb: Any) -> None:
    """RQ failure callback (timeouts, a killed work horse): the job row fails too."""
    job_id = _our_id(rq_job)
    if job_id is None:
        return
    ctx = context()
    name = getattr(exc_type, "__name__", str(exc_type))
    error = f"{name}: {value}" if value else name
    with ctx.sessions() as s:
        moved = finish(s, job_id, JobStatus.FAILED, from_statuses=(JobStatus.RUNNING,), error=error)
        s.commit()
    if moved:
        publish_event(
            ctx.redis, ctx.settings.redis_prefix, job_id, end_event(JobStatus.FAILED, None, error)
        )


def on_rq_stopped(rq_job: Any, connection: Any) -> None:
    """RQ stopped callback (our cancel killed the work horse): the job row is cancelled."""
    job_id = _our_id(rq_job)
    if job_id is None:
        return
    ctx = context()
    with ctx.sessions() as s:
        moved = finish(
            s,
            job_id,
            JobStatus.CANCELLED,
            from_statuses=(JobStatus.RUNNING, JobStatus.QUEUED),
            result={"outcome": JobOutcome.CANCELLED, "message": "stopped"},
        )
        s.commit()
    if moved:
        publish_event(
            ctx.redis,
            ctx.settings.redis_prefix,
            job_id,
            end_event(JobStatus.CANCELLED, None, None),
        )


def _new_meta_actions(changes: dict[str, Any]) -> list[str]:
    """The meta-actions a commit's `changes` added or changed."""
    metas = changes.get("meta_actions") or {}
    names = list(metas.get("added", []))
    names += [c["name"] for c in metas.get("changed", []) if c["name"] not in names]
    return names


def _certify_later(ctx: Context, domain: str, number: int) -> str | None:
    """Enqueue the certify job of the version just committed (its id; None if off or if it
    could not be made: the version stands, uncertified)."""
    from domains_store.db.queue import make_background_queue

    with ctx.sessions() as s:
        scene = get_domain(s, domain).scene
    queue = make_background_queue(ctx.settings, ctx.redis)
    return enqueue_certify(ctx.sessions, queue, ctx.settings, domain, scene, number)


def executions(
    kb_base: KnowledgeBase, base: int | None, runs: list[tuple[KnowledgeBase, GoalRecord, Any]]
) -> list[Execution]:
    """The evidence in executed plans (`Verifier.runs`): each learned action a plan ran, ok if
    its steps ran and its effects showed, failed at the step that did not. Plans of the base
    knowledge give evidence of version `base`; a candidate's, of no version (its actions'
    definitions still tell which version has them)."""
    out: list[Execution] = []
    for kb, record, run in runs:
        version = base if kb.domain == kb_base.domain else None
        for i, step in enumerate(run.steps):
            if run.failed_at is not None and i > run.failed_at:
                break
            if kb.domain.meta_action(step[0]) is None:
                continue
            failed = run.failed_at == i
            out.append(
                Execution(
                    step[0],
                    action_definition(kb.domain, step[0]),
                    not failed,
                    str(record),
                    " ".join(step),
                    run.message if failed else "",
                    version,
                )
            )
    return out


def _store_evidence(
    ctx: Context, job_id: str, domain: str, kb: KnowledgeBase, base: int | None, verifier: Any
) -> None:
    """Store the job's executions of learned actions (best effort: evidence lost to a database
    fault does not fail the job)."""
    rows = executions(kb, base, list(verifier.runs))
    if not rows:
        return
    try:
        with ctx.sessions() as s:
            add_evidence(s, domain, job_id, rows)
            s.commit()
    except DBAPIError as exc:
        log.warning("job %s: its evidence was not stored: %s", job_id, exc)


def _commit_refinement(
    ctx: Context,
    job_id: str,
    request: dict[str, Any],
    base: int | None,
    refined: tuple[KnowledgeBase, list[str]],
    progress: Progress,
) -> dict[str, Any]:
    """Commit the knowledge refined from the job's failed plan as a new version (named after
    the job, which its row links); what was done, for the job's result."""
    kb, guarded = refined
    try:
        commit = commit_version(
            ctx.sessions,
            request["domain"],
            kb,
            base_number=base,
            job_id=job_id,
            message=f"refined {', '.join(guarded)} from the failed plan for {request['goal']}",
        )
    except Exception as exc:  # the job's own outcome stands; the refinement is lost
        log.warning("job %s: the refinement was not stored: %s", job_id, exc)
        return {"actions": guarded, "stored": False, "message": str(exc)}
    out = {"actions": guarded, "stored": commit.created, "version": commit.number}
    progress({"type": "refined", **out})
    if commit.created:
        out["certify_job"] = _certify_later(ctx, request["domain"], commit.number)
    return out


def _run_certify(
    ctx: Context, job_id: str, progress: Progress, stop: threading.Event
) -> tuple[JobStatus | None, dict[str, Any] | None, str | None]:
    """A certify job: goals sampled from the version's own language, planned by the robot's
    planner and the soundness planners, every distinct plan executed
    (`workers.soundness.certify`); the report is stored with the version."""
    from domains_store.db.store import VersionNotFound, get_version
    from scenarios.knowledge import scene_kb as initial_kb
    from workers.explore.scene_info import scene_vocabulary, volatile_predicates
    from workers.explore.verification import WorldPool
    from workers.planning import make_checkers, make_planner
    from workers.soundness import certify
    from workers.worlds import open_scene

    with ctx.sessions() as s:
        job = s.get(Job, job_id)
        assert job is not None
        request = dict(job.request)
        domain_name, scene = job.domain, job.scene
        number = int(request.get("version", 0))
        try:
            version = get_version(s, get_domain(s, domain_name), number)
        except VersionNotFound as exc:
            raise JobError(str(exc.args[0])) from None
        kb = load_kb(version)
    seed = int(request.get("seed", 0))
    samples = int(request.get("samples", ctx.settings.certify_samples))
    progress({"type": "phase", "phase": "certifying", "version": number, "samples": samples})

    def open_variant(name: str) -> tuple[Any, KnowledgeBase]:
        return open_scene(scene, name or None, seed, pictures=False)

    pool = WorldPool(open_variant)
    planners = [make_planner(ctx.settings.planner)]
    planners += make_checkers(ctx.settings.soundness_planner_names())
    scene_types = frozenset(t.name for t in initial_kb(scene).domain.types)
    done = [0]

    def on_goal(audit: Any) -> None:
        done[0] += 1
        progress(
            {
                "type": "iteration",
                "iteration": done[0],
                "goal": str(audit.goal),
                "planned": audit.planned,
                "ok": audit.ok,
            }
        )

    try:
        report = certify(
            kb,
            pool,
            planners,
            volatile_predicates(kb),
            scene_vocabulary(kb),
            scene_types,
            samples=samples,
            seed=seed,
            on_goal=on_goal,
            should_stop=stop.is_set,
        )
    finally:
        pool.close()
        for p in planners:
            p.close()
    if stop.is_set():
        return JobStatus.CANCELLED, {"outcome": JobOutcome.CANCELLED, "message": "cancelled"}, None
    data = report.to_json()
    runs = [(kb, a.goal, r) for a in report.audits for r in a.runs]
    with ctx.sessions() as s:
        add_soundness(s, get_domain(s, domain_name), number, job_id, data)
        add_evidence(s, domain_name, job_id, executions(kb, number, runs))
        s.commit()
    sound = "sound" if data["sound"] else f"{len(data['failures'])} plan(s) failed"
    message = (
        f"version {number}: {data['executed_ok']} of {data['plans']} plans reached their goal "
        f"({data['planned']} of {data['sampled']} sampled goals planned; {sound})"
    )
    result = {
        "outcome": JobOutcome.CERTIFIED,
        "message": message,
        "version": number,
        "soundness": data,
    }
    progress({"type": "result", **result})
    return JobStatus.SUCCEEDED, result, None


def _run_practice(
    ctx: Context, job_id: str, progress: Progress, stop: threading.Event
) -> tuple[JobStatus | None, dict[str, Any] | None, str | None]:
    """A practice job: the sibling goals of the meta-actions it names, explored with the
    domain's head knowledge (`workers.practice.practise`); what verifies is committed as one
    new version, whose message says what was practised. Every goal tried is recorded, and one
    that failed is not tried again for the same action definition."""
    from domains_store.db.evidence import action_definition
    from domains_store.db.models import PracticeAttempt
    from scenarios.knowledge import scene_kb as initial_kb
    from workers.explore.observation import observe_state
    from workers.explore.scene_info import scene_vocabulary, volatile_predicates
    from workers.explore.verification import Verifier, WorldPool
    from workers.planning import make_checkers, make_planner
    from workers.practice import practise
    from workers.worlds import open_scene

    with ctx.sessions() as s:
        job = s.get(Job, job_id)
        assert job is not None
        request = dict(job.request)
        domain_name, scene = job.domain, job.scene
        head = head_version(s, get_domain(s, domain_name))
        if head is None:
            raise JobError(f"domain {domain_name!r} has no version to practise")
        kb, base = with_current_skills(load_kb(head)), head.number
        tried = {
            (a, d, g)
            for a, d, g in s.execute(
                select(
                    PracticeAttempt.action, PracticeAttempt.definition, PracticeAttempt.goal
                ).where(PracticeAttempt.domain == domain_name, PracticeAttempt.ok.is_(False))
            ).all()
        }
    names = [n for n in request.get("actions", []) if kb.domain.meta_action(str(n)) is not None]
    seed = int(request.get("seed", 0))
    budget = float(request.get("budget_s", ctx.settings.practice_budget_s))
    progress({"type": "phase", "phase": "practising", "actions": names, "version": base})
    world, scene_kb = open_scene(scene, None, seed, pictures=False)  # practice: none taken

    def open_variant(name: str) -> tuple[Any, KnowledgeBase]:
        return open_scene(scene, name or None, seed, pictures=False)

    pool = WorldPool(open_variant)
    planner = make_planner(ctx.settings.planner)
    checkers = make_checkers(ctx.settings.soundness_planner_names())
    definitions = {n: action_definition(kb.domain, n) for n in names}
    attempts: list[tuple[str, str, bool]] = []
    count = [0]

    def on_goal(action: str, goal: str, status: str) -> None:
        count[0] += 1
        ok = status in (JobOutcome.LEARNED, JobOutcome.SOLVED_BY_PLANNING)
        attempts.append((action, goal, ok))
        progress(
            {"type": "iteration", "iteration": count[0], "action": action, "goal": goal,
             "outcome": status}
        )  # fmt: skip

    try:
        initial = world.save()
        pool.register("", world, initial, scene_kb)
        volatile = volatile_predicates(kb)
        verifier = Verifier(pool, planner, volatile, checkers=checkers)
        work = kb.on_scene_objects(scene_kb)
        init = observe_state(world, work, sorted(o for o, _ in work.all_objects()), volatile)
        report = practise(
            kb,
            world,
            initial,
            names,
            vocabulary=scene_vocabulary(kb),
            scene_types=frozenset(t.name for t in initial_kb(scene).domain.types),
            budget_s=budget,
            planner=planner,
            verifier=verifier,
            seed=seed,
            skip=lambda a, g: (a, definitions.get(a, ""), g) in tried,
            scene_kb=scene_kb,
            init=init,
            protect=_planned_goals(ctx, domain_name, base),
            on_goal=on_goal,
            should_stop=stop.is_set,
        )
        _store_evidence(ctx, job_id, domain_name, kb, base, verifier)
    finally:
        pool.close()
        planner.close()
        for c in checkers:
            c.close()
        world.close()
    with ctx.sessions() as s:
        s.add_all(
            PracticeAttempt(
                domain=domain_name,
                action=a,
                definition=definitions.get(a, ""),
                goal=g,
                ok=ok,
                job_id=job_id,
                version=base,
            )
            for a, g, ok in attempts
        )
        s.commit()
    result: dict[str, Any] = {
        "outcome": JobOutcome.PRACTISED,
        "message": report.message,
        "version": base,
        "practice": report.to_json(),
    }
    if stop.is_set():
        return JobStatus.CANCELLED, {**result, "outcome": JobOutcome.CANCELLED}, None
    if report.changed and report.kb != kb:
        committed = _commit_verified(
            ctx, job_id, JobKind.PRACTICE, request, kb, base, report.kb, result, verifier, progress,
            message=report.message,
        )  # fmt: skip
        if committed is not None:
            progress({"type": "result", **committed})
            return None, None, None
        result["message"] += f"; not stored: {result.pop('conflict', 'a conflict')}"
    progress({"type": "result", **result})
    return JobStatus.SUCCEEDED, result, None


def render_snapshot(scene: str, path: str) -> dict[str, Any]:
    """RQ job: render a picture of `scene` in its initial state to `path` (PNG, with its label
    file), for GET /scenes/{name}/snapshot.png. Worlds without a camera (physics-free) render
    nothing."""
    from workers.worlds import open_scene

    world, _kb = open_scene(scene)
    try:
        if not snapshots.has_camera(world):
            return {"scene": scene, "rendered": False}
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        snapshots.render(world, target)  # atomic: the API never serves half a file
        return {"scene": scene, "rendered": True}
    finally:
        world.close()
