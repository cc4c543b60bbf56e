"""RQ job entry points and the runs. They take JSON-able ids only; everything else is in the
database.

`run_job(job_id)` runs a goal or demonstration job: it loads the domain's head version (or, for
a domain without one, stores the scene's initial knowledge as version 1), opens the world,
plans with the head knowledge and executes the plan with verification. If the goal is reached,
the job ends "solved by planning" and no version is written. Otherwise exploration
(`workers.explore.api.run_goal`) runs, and an extension is committed as a new version
atomically with the job's success (`workers.job_commit`). A `certify` job audits a version's
soundness, a `practice` job explores the siblings of the meta-actions it names. The outcome is
stored in SQL, never only in RQ's result (which expires after 500 s by default).

While it runs, a heartbeat thread stamps the job row every `heartbeat_s` (the reconciler
declares a silent job lost), copies the latest progress into it, and turns a cancel request
into `should_stop()` (`workers.job_runtime`). Job rows are written by
`domains_store.db.lifecycle` only.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from redis import Redis
from rq.job import Job as RQJob
from rq.timeouts import JobTimeoutException
from sqlalchemy import select
from sqlalchemy.exc import DBAPIError

from domains_store.db import lifecycle
from domains_store.db.evidence import Execution, action_definition, add_evidence, add_soundness
from domains_store.db.lifecycle import end_event
from domains_store.db.models import Demonstration, Job, JobStatus, PracticeAttempt
from domains_store.db.store import commit_version, get_domain, head_version, load_kb
from domains_store.defaults import DEFAULT_BUDGET_S
from domains_store.methods import DEFAULT_METHOD
from domains_store.model import GoalRecord, KnowledgeBase
from domains_store.outcomes import JobKind, JobOutcome
from domains_store.pddl_parse import PDDLError, parse_literals
from domains_store.validation import Invalid, parse_goal
from scenarios.knowledge import with_current_skills
from workers import snapshots
from workers.job_commit import Run, commit_refinement, commit_verified
from workers.job_runtime import (
    SHUTTING_DOWN,
    Context,
    Ending,
    Heartbeat,
    JobError,
    MemoryWatch,
    Progress,
    ServerGone,
    claim_or_hand_back,
    close_run,
    context,
    interrupted,
    publish,
    record_ending,
)

if TYPE_CHECKING:
    from workers.explore.goal import GoalOutcome, GoalRequest
    from workers.explore.verification import PlanRun, Verifier, WorldPool
    from workers.planning import Planner
    from workers.practice import PracticeReport
    from workers.soundness import GoalAudit, SoundnessReport
    from workers.world import World

__all__ = [
    "SHUTTING_DOWN",
    "on_horse_killed",
    "on_rq_failure",
    "on_rq_stopped",
    "render_snapshot",
    "run_job",
]

log = logging.getLogger(__name__)

#: the outcomes of a goal that extended nothing: its failed plan may still refine the knowledge
_UNLEARNED = (JobOutcome.NOT_LEARNED, JobOutcome.REACHED_BY_SEARCH)


def on_horse_killed(rq_job: RQJob, retpid: int | None, ret_val: int | None, rusage: object) -> None:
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


def run_job(job_id: str) -> dict[str, Any]:
    """The RQ entry point: run job `job_id` and store its outcome in SQL."""
    ctx = context()
    claimed = claim_or_hand_back(ctx, job_id)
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
        ending = _run(ctx, job_id, progress, stop)
    except JobError as exc:
        ending = JobStatus.FAILED, None, str(exc)
    except ServerGone:
        beat.done.set()
        outcome = interrupted(ctx, job_id, "interrupted: the server stopped")
        return {"job_id": job_id, "interrupted": outcome}
    except JobTimeoutException as exc:
        # RQ's hard limit (budget + margin): record it, then let RQ see the timeout too.
        beat.done.set()
        error = f"timed out: {exc}"
        with ctx.sessions() as s:
            lifecycle.fail(s, job_id, error)
            s.commit()
        progress(end_event(JobStatus.FAILED, None, error))
        raise
    except Exception as exc:
        log.exception("job %s crashed", job_id)
        ending = JobStatus.FAILED, None, f"{type(exc).__name__}: {exc}"
    finally:
        beat.done.set()
    final = close_run(ctx, job_id, progress, record_ending(ctx, job_id, watch, ending))
    log.info("job %s ran to its end: %s", job_id, final.value)  # one line per completed run
    return {"job_id": job_id, "status": final.value}


@dataclass(frozen=True)
class Tools:
    """What a run plans and executes with: a pool of the scene's worlds (one per variant,
    opened when first asked for), the robot's planner and the soundness planners."""

    pool: WorldPool
    planner: Planner
    checkers: tuple[Planner, ...]


@contextlib.contextmanager
def _opened(ctx: Context, scene: str, seed: int) -> Iterator[Tools]:
    """The `Tools` of a run on `scene` (worlds built with `seed`, no pictures), closed after."""
    from workers.explore.verification import WorldPool
    from workers.planning import make_checkers, make_planner
    from workers.worlds import open_scene

    def open_variant(name: str) -> tuple[World, KnowledgeBase]:
        return open_scene(scene, name or None, seed, pictures=False)

    pool = WorldPool(open_variant)
    planner = make_planner(ctx.settings.planner)
    checkers = make_checkers(ctx.settings.soundness_planner_names())
    try:
        yield Tools(pool, planner, checkers)
    finally:
        pool.close()
        planner.close()
        for checker in checkers:
            checker.close()


def _run(ctx: Context, job_id: str, progress: Progress, stop: threading.Event) -> Ending:
    """Run the job by its kind; how it ended (`Ending`)."""
    with ctx.sessions() as s:
        job = s.get(Job, job_id)
        assert job is not None
        if job.kind == JobKind.CERTIFY:
            return _run_certify(ctx, job_id, progress, stop)
        if job.kind == JobKind.PRACTICE:
            return _run_practice(ctx, job_id, progress, stop)
        demo = s.scalar(select(Demonstration).where(Demonstration.job_id == job_id))
        head = head_version(s, get_domain(s, job.domain))
        goal_job = GoalJob(
            job_id=job_id,
            kind=job.kind,
            domain=job.domain,
            scene=job.scene,
            request=dict(job.request),
            demonstration=(
                (list(demo.skills), list(demo.parameters)) if demo is not None else None
            ),
            # a version stored before the scene's skills changed plans with today's skills
            kb=with_current_skills(load_kb(head)) if head is not None else None,
            base=head.number if head is not None else None,
        )
    return _run_goal(ctx, goal_job, progress, stop)


@dataclass(frozen=True)
class GoalJob:
    """A goal or demonstration job as read when it starts: what it asks, and the domain's head
    knowledge (`kb`, version `base`; None if the domain has no version yet)."""

    job_id: str
    kind: str
    domain: str
    scene: str
    request: dict[str, Any]
    demonstration: tuple[list[Any], list[Any]] | None
    kb: KnowledgeBase | None
    base: int | None

    @property
    def seed(self) -> int:
        return int(self.request.get("seed", 0))

    @property
    def variant(self) -> str:
        return str(self.request.get("variant") or "")


def _run_goal(ctx: Context, job: GoalJob, progress: Progress, stop: threading.Event) -> Ending:
    """A goal or demonstration job: plan, execute, explore if planning fails, store the
    outcome (`_finish_outcome`)."""
    from workers.worlds import open_scene

    progress({"type": "phase", "phase": "opening", "scene": job.scene})
    world, scene_kb = open_scene(job.scene, job.variant or None, job.seed)
    try:
        with _opened(ctx, job.scene, job.seed) as tools:
            kb, base = _base_knowledge(ctx, job, scene_kb)
            goal_request = _goal_request(job, kb, scene_kb)
            if stop.is_set():
                return _cancelled()
            return _plan_and_learn(
                ctx, job, kb, base, tools, world, scene_kb, goal_request, progress, stop
            )
    finally:
        world.close()


def _base_knowledge(
    ctx: Context, job: GoalJob, scene_kb: KnowledgeBase
) -> tuple[KnowledgeBase, int | None]:
    """The knowledge the job runs with and its version, recorded as the job's base: the
    domain's head, or (a domain without versions) the scene's initial knowledge, stored now
    as version 1."""
    kb, base = job.kb, job.base
    if kb is None:
        first = commit_version(
            ctx.sessions,
            job.domain,
            scene_kb,
            base_number=None,
            message=f"initial knowledge of scene {job.scene}",
        )
        with ctx.sessions() as s:
            v = head_version(s, get_domain(s, job.domain))
            assert v is not None
            kb, base = load_kb(v), v.number
        log.info("domain %s: initial version %d", job.domain, first.number)
    with ctx.sessions() as s:
        lifecycle.set_base_version(s, job.job_id, base)
        s.commit()
    return kb, base


def _goal_request(job: GoalJob, kb: KnowledgeBase, scene_kb: KnowledgeBase) -> GoalRequest:
    """What `run_goal` is asked: the job's goal (parsed against the scene's objects; JobError
    if it is not valid), method, budget, seed and demonstration."""
    from workers.explore import api as explore_api

    try:
        goal = parse_goal(str(job.request["goal"]), kb.on_scene_objects(scene_kb))
    except Invalid as exc:
        raise JobError(str(exc)) from None
    demonstration = None
    if job.demonstration is not None:
        skills, params = job.demonstration
        demonstration = explore_api.Demonstration(
            skills=tuple(skills),
            parameters=tuple(dict(p) for p in params) if params else tuple({} for _ in skills),
        )
    return explore_api.GoalRequest(
        goal=goal,
        method=str(job.request.get("method", DEFAULT_METHOD)),
        budget_s=float(job.request.get("budget_s", DEFAULT_BUDGET_S)),
        seed=job.seed,
        demonstration=demonstration,
        variant=job.variant,
    )


def _plan_and_learn(
    ctx: Context,
    job: GoalJob,
    kb: KnowledgeBase,
    base: int | None,
    tools: Tools,
    world: World,
    scene_kb: KnowledgeBase,
    goal_request: GoalRequest,
    progress: Progress,
    stop: threading.Event,
) -> Ending:
    """`run_goal` in `world` with the knowledge `kb` (version `base`), its pictures and
    evidence stored, then its outcome (`_finish_outcome`)."""
    from workers.explore import api as explore_api
    from workers.explore.verification import Verifier

    verifier = Verifier(
        tools.pool, tools.planner, explore_api.volatile_predicates(kb), checkers=tools.checkers
    )
    initial = world.save()
    if snapshots.job_before(ctx.settings.data_dir, job.job_id, world):
        progress({"type": "picture", "which": "before"})  # a watching page shows it now
    tools.pool.register(job.variant, world, initial, scene_kb)
    progress({"type": "phase", "phase": "planning"})
    outcome = explore_api.run_goal(
        kb,
        world,
        goal_request,
        planner=tools.planner,
        on_event=progress,
        should_stop=stop.is_set,
        verifier=verifier,
        protect=_planned_goals(ctx, job.domain, base),
        initial_state=initial,
        scene_kb=scene_kb,
    )
    # before the outcome is stored: a finished job has its pictures
    snapshots.job_after(
        ctx.settings.data_dir, job.job_id, world, outcome.kb, outcome.plan, outcome.success, initial
    )
    _store_evidence(ctx, job.job_id, job.domain, kb, base, verifier)
    refined = None
    if outcome.status in _UNLEARNED and outcome.first is not None:
        protected = [*kb.goals, *_planned_goals(ctx, job.domain, base)]
        refined = explore_api.refine_from_failure(kb, outcome.first, verifier, protected)
    run = Run(ctx, job.job_id, job.kind, job.request, kb, base, verifier, progress)
    return _finish_outcome(run, outcome, refined)


def _finish_outcome(
    run: Run, outcome: GoalOutcome, refined: tuple[KnowledgeBase, list[str]] | None = None
) -> Ending:
    """Store what `run_goal` gave: a learned extension becomes a new version (committed with
    the job's success), anything else only the job's result. A job fails unless its goal was
    reached; one whose plan failed in execution and that learned nothing may still leave the
    knowledge `refined` (the failing actions guarded), committed as a new version."""
    result = _goal_result(outcome, run.base)
    if outcome.status == JobOutcome.LEARNED:
        committed = commit_verified(run, outcome.kb, result)
        if committed is not None:
            run.progress({"type": "result", **committed})
            return None, None, None
        if result.get("superseded_by"):
            # another member of its portfolio committed first: this one stops, storing nothing
            result = {**result, "outcome": JobOutcome.CANCELLED, "learned": False}
            result["message"] = f"{outcome.message}; {result.pop('conflict')}"
            run.progress({"type": "result", **result})
            return JobStatus.CANCELLED, result, None
        result = {**result, "outcome": JobOutcome.NOT_LEARNED, "learned": False}
        result["message"] = f"{outcome.message}; {result.pop('conflict', 'not stored')}"
    if refined is not None and outcome.status in _UNLEARNED:
        result["refined"] = commit_refinement(run, refined)
    run.progress({"type": "result", **result})
    if outcome.status == JobOutcome.CANCELLED:
        return JobStatus.CANCELLED, result, None
    if outcome.status in (JobOutcome.SOLVED_BY_PLANNING, JobOutcome.REACHED_BY_SEARCH):
        return JobStatus.SUCCEEDED, result, None
    return JobStatus.FAILED, result, result["message"] or "the goal was not learned"


def _goal_result(outcome: GoalOutcome, base: int | None) -> dict[str, Any]:
    """The job's result for `run_goal`'s `outcome` with version `base`, before it is stored."""
    return {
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


def _our_id(rq_job: RQJob) -> str | None:
    """Our job id, if `rq_job` is the current run of it (not an earlier, re-queued one)."""
    args = getattr(rq_job, "args", None) or ()
    if not args:
        return None
    job_id = str(args[0])
    with context().sessions() as s:
        current = s.scalar(select(Job.rq_id).where(Job.id == job_id))
    return job_id if current in (None, getattr(rq_job, "id", None)) else None


def on_rq_failure(
    rq_job: RQJob,
    connection: Redis,
    exc_type: type[BaseException] | None,
    value: BaseException | None,
    tb: TracebackType | None,
) -> None:
    """RQ failure callback (timeouts, a killed work horse): the job row fails too."""
    job_id = _our_id(rq_job)
    if job_id is None:
        return
    ctx = context()
    name = getattr(exc_type, "__name__", str(exc_type))
    error = f"{name}: {value}" if value else name
    with ctx.sessions() as s:
        moved = lifecycle.fail(s, job_id, error)
        s.commit()
    if moved:
        publish(ctx, job_id, end_event(JobStatus.FAILED, None, error))


def on_rq_stopped(rq_job: RQJob, connection: Redis) -> None:
    """RQ stopped callback (our cancel killed the work horse): the job row is cancelled."""
    job_id = _our_id(rq_job)
    if job_id is None:
        return
    ctx = context()
    with ctx.sessions() as s:
        moved = lifecycle.finish(
            s,
            job_id,
            JobStatus.CANCELLED,
            from_statuses=(JobStatus.RUNNING, JobStatus.QUEUED),
            result={"outcome": JobOutcome.CANCELLED, "message": "stopped"},
        )
        s.commit()
    if moved:
        publish(ctx, job_id, end_event(JobStatus.CANCELLED, None, None))


def executions(
    kb_base: KnowledgeBase,
    base: int | None,
    runs: list[tuple[KnowledgeBase, GoalRecord, PlanRun]],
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
    ctx: Context,
    job_id: str,
    domain: str,
    kb: KnowledgeBase,
    base: int | None,
    verifier: Verifier,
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


@dataclass(frozen=True)
class VersionJob:
    """A certify or practice job as read when it starts: what it asks, and the version it works
    on (`kb`, number `version`)."""

    job_id: str
    domain: str
    scene: str
    request: dict[str, Any]
    kb: KnowledgeBase
    version: int

    @property
    def seed(self) -> int:
        return int(self.request.get("seed", 0))


def _run_certify(ctx: Context, job_id: str, progress: Progress, stop: threading.Event) -> Ending:
    """A certify job: goals sampled from the version's own language, planned by the robot's
    planner and the soundness planners, every distinct plan executed
    (`workers.soundness.certify`); the report is stored with the version."""
    from scenarios.knowledge import scene_kb as initial_kb
    from workers.explore.scene_info import scene_vocabulary, volatile_predicates
    from workers.soundness import certify

    job = _version_to_certify(ctx, job_id)
    samples = int(job.request.get("samples", ctx.settings.certify_samples))
    progress({"type": "phase", "phase": "certifying", "version": job.version, "samples": samples})
    with _opened(ctx, job.scene, job.seed) as tools:
        report = certify(
            job.kb,
            tools.pool,
            [tools.planner, *tools.checkers],
            volatile_predicates(job.kb),
            scene_vocabulary(job.kb),
            frozenset(t.name for t in initial_kb(job.scene).domain.types),
            samples=samples,
            seed=job.seed,
            on_goal=_audit_progress(progress),
            should_stop=stop.is_set,
        )
    if stop.is_set():
        return _cancelled()
    return _store_certification(ctx, job, report, progress)


def _version_to_certify(ctx: Context, job_id: str) -> VersionJob:
    """The certify job `job_id` and the version it asks for (JobError if there is none)."""
    from domains_store.db.store import VersionNotFound, get_version

    with ctx.sessions() as s:
        job = s.get(Job, job_id)
        assert job is not None
        request = dict(job.request)
        number = int(request.get("version", 0))
        try:
            version = get_version(s, get_domain(s, job.domain), number)
        except VersionNotFound as exc:
            raise JobError(str(exc.args[0])) from None
        return VersionJob(job_id, job.domain, job.scene, request, load_kb(version), number)


def _audit_progress(progress: Progress) -> Callable[[GoalAudit], None]:
    """A `certify` callback: one `iteration` event per audited goal."""
    done = [0]

    def on_goal(audit: GoalAudit) -> None:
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

    return on_goal


def _store_certification(
    ctx: Context, job: VersionJob, report: SoundnessReport, progress: Progress
) -> Ending:
    """Store the soundness `report` with the version, and the evidence in its executed plans;
    the job succeeds with the report as its result."""
    data = report.to_json()
    runs = [(job.kb, a.goal, r) for a in report.audits for r in a.runs]
    with ctx.sessions() as s:
        add_soundness(s, get_domain(s, job.domain), job.version, job.job_id, data)
        add_evidence(s, job.domain, job.job_id, executions(job.kb, job.version, runs))
        s.commit()
    sound = "sound" if data["sound"] else f"{len(data['failures'])} plan(s) failed"
    message = (
        f"version {job.version}: {data['executed_ok']} of {data['plans']} plans reached their "
        f"goal ({data['planned']} of {data['sampled']} sampled goals planned; {sound})"
    )
    result = {
        "outcome": JobOutcome.CERTIFIED,
        "message": message,
        "version": job.version,
        "soundness": data,
    }
    progress({"type": "result", **result})
    return JobStatus.SUCCEEDED, result, None


def _run_practice(ctx: Context, job_id: str, progress: Progress, stop: threading.Event) -> Ending:
    """A practice job: the sibling goals of the meta-actions it names, explored with the
    domain's head knowledge (`workers.practice.practise`); what verifies is committed as one
    new version, whose message says what was practised. Every goal tried is recorded, and one
    that failed is not tried again for the same action definition."""
    from workers.practice import practice_world, practise
    from workers.worlds import open_scene

    job, tried = _head_to_practise(ctx, job_id)
    kb = job.kb
    names = [n for n in job.request.get("actions", []) if kb.domain.meta_action(str(n)) is not None]
    budget = float(job.request.get("budget_s", ctx.settings.practice_budget_s))
    progress({"type": "phase", "phase": "practising", "actions": names, "version": job.version})
    world, scene_kb = open_scene(job.scene, None, job.seed, pictures=False)  # practice: none taken
    definitions = {n: action_definition(kb.domain, n) for n in names}
    attempts: list[tuple[str, str, bool]] = []
    try:
        with _opened(ctx, job.scene, job.seed) as tools:
            ready = practice_world(
                kb, job.scene, world, scene_kb, tools.pool, tools.planner, tools.checkers
            )
            verifier = ready.verifier
            report = practise(
                kb,
                ready.world,
                ready.initial,
                names,
                vocabulary=ready.vocabulary,
                scene_types=ready.scene_types,
                budget_s=budget,
                planner=tools.planner,
                verifier=verifier,
                seed=job.seed,
                skip=lambda a, g: (a, definitions.get(a, ""), g) in tried,
                scene_kb=ready.scene_kb,
                init=ready.init,
                protect=_planned_goals(ctx, job.domain, job.version),
                on_goal=_practice_progress(progress, attempts),
                should_stop=stop.is_set,
            )
            _store_evidence(ctx, job_id, job.domain, kb, job.version, verifier)
    finally:
        world.close()
    _record_attempts(ctx, job, definitions, attempts)
    return _practice_ending(ctx, job, report, verifier, progress, stop)


def _head_to_practise(ctx: Context, job_id: str) -> tuple[VersionJob, set[tuple[str, str, str]]]:
    """The practice job `job_id` with its domain's head (JobError if it has none), and the
    (action, definition, goal) practice tried on that domain and failed."""
    with ctx.sessions() as s:
        job = s.get(Job, job_id)
        assert job is not None
        head = head_version(s, get_domain(s, job.domain))
        if head is None:
            raise JobError(f"domain {job.domain!r} has no version to practise")
        kb = with_current_skills(load_kb(head))
        tried = {
            (a, d, g)
            for a, d, g in s.execute(
                select(
                    PracticeAttempt.action, PracticeAttempt.definition, PracticeAttempt.goal
                ).where(PracticeAttempt.domain == job.domain, PracticeAttempt.ok.is_(False))
            ).all()
        }
        return VersionJob(job_id, job.domain, job.scene, dict(job.request), kb, head.number), tried


def _practice_progress(
    progress: Progress, attempts: list[tuple[str, str, bool]]
) -> Callable[[str, str, str], None]:
    """A `practise` callback: each goal tried goes to `attempts` (action, goal, ok) and makes
    one `iteration` event."""

    def on_goal(action: str, goal: str, status: str) -> None:
        ok = status in (JobOutcome.LEARNED, JobOutcome.SOLVED_BY_PLANNING)
        attempts.append((action, goal, ok))
        progress(
            {"type": "iteration", "iteration": len(attempts), "action": action, "goal": goal,
             "outcome": status}
        )  # fmt: skip

    return on_goal


def _record_attempts(
    ctx: Context,
    job: VersionJob,
    definitions: dict[str, str],
    attempts: list[tuple[str, str, bool]],
) -> None:
    """Store each goal practice tried, with the definition of its action."""
    with ctx.sessions() as s:
        s.add_all(
            PracticeAttempt(
                domain=job.domain,
                action=a,
                definition=definitions.get(a, ""),
                goal=g,
                ok=ok,
                job_id=job.job_id,
                version=job.version,
            )
            for a, g, ok in attempts
        )
        s.commit()


def _practice_ending(
    ctx: Context,
    job: VersionJob,
    report: PracticeReport,
    verifier: Verifier,
    progress: Progress,
    stop: threading.Event,
) -> Ending:
    """How a practice job ends: cancelled, or succeeded with what it changed committed as one
    new version (or, if that could not be stored, with the reason in its message)."""
    result: dict[str, Any] = {
        "outcome": JobOutcome.PRACTISED,
        "message": report.message,
        "version": job.version,
        "practice": report.to_json(),
    }
    if stop.is_set():
        return JobStatus.CANCELLED, {**result, "outcome": JobOutcome.CANCELLED}, None
    if report.changed and report.kb != job.kb:
        run = Run(
            ctx, job.job_id, JobKind.PRACTICE, job.request, job.kb, job.version, verifier, progress
        )
        committed = commit_verified(run, report.kb, result, message=report.message)
        if committed is not None:
            progress({"type": "result", **committed})
            return None, None, None
        result["message"] += f"; not stored: {result.pop('conflict', 'a conflict')}"
    progress({"type": "result", **result})
    return JobStatus.SUCCEEDED, result, None


def _cancelled() -> Ending:
    """How a run stopped by a cancel ends."""
    return JobStatus.CANCELLED, {"outcome": JobOutcome.CANCELLED, "message": "cancelled"}, None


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
