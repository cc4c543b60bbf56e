"""Storing what a run learned: a verified extension committed as a new version together with
the job's success (rebased onto a head that moved, and re-checked), the knowledge refined from
a failed plan, the new version's certify and practice jobs, and the job's portfolio stopped
once one member learned."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from domains_store.db import lifecycle
from domains_store.db.background import certify_job, enqueue_certify, enqueue_stored, practice_job
from domains_store.db.diff import RebaseConflict, rebase
from domains_store.db.lifecycle import end_event
from domains_store.db.models import Job, JobStatus
from domains_store.db.store import CommitResult, commit_version, get_domain, head_version, load_kb
from domains_store.methods import DEFAULT_METHOD
from domains_store.model import KnowledgeBase
from domains_store.outcomes import USER_KINDS, JobOutcome
from workers.job_runtime import Context, JobError, Progress, ServerGone, publish, server_gone

if TYPE_CHECKING:
    from workers.explore.verification import Verifier

log = logging.getLogger(__name__)

#: tries of a commit whose head moved meanwhile (each rebases onto the new head)
COMMIT_TRIES = 5


@dataclass(frozen=True)
class Run:
    """What a run stores its result against: the job, the knowledge it ran with (version
    `base`), the verifier that checked it and the job's progress."""

    ctx: Context
    job_id: str
    kind: str
    request: dict[str, Any]
    base_kb: KnowledgeBase
    base: int | None
    verifier: Verifier
    progress: Progress

    @property
    def domain(self) -> str:
        return str(self.request["domain"])


class PortfolioLost(Exception):
    """Another member of the job's portfolio committed its extension first."""

    def __init__(self, winner: str) -> None:
        super().__init__(winner)
        self.winner = winner


def commit_verified(
    run: Run, kb: KnowledgeBase, result: dict[str, Any], message: str = ""
) -> dict[str, Any] | None:
    """Commit `kb` (verified against version `run.base`'s goals) as the new head, with the job's
    success in the same transaction (the version's message: `message`, or what the job asked).
    If the head moved meanwhile, the change is rebased onto it and the merge re-checked against
    every goal it records before it is committed. Returns the job's result, or None (and
    `result["conflict"]` says why) if nothing could be stored."""
    from domains_store.db.store import HeadMoved

    with run.ctx.sessions() as s:
        scene = get_domain(s, run.domain).scene
    target, number = kb, run.base
    for _ in range(COMMIT_TRIES):
        with run.ctx.sessions() as s:
            winner = portfolio_winner(s, run.request, run.job_id)
            if winner is not None:
                _superseded(result, winner)
                return None
            head = head_version(s, get_domain(s, run.domain))
            head_number = head.number if head is not None else None
            head_kb = load_kb(head) if head is not None else None
        if head_number != number and head_kb is not None:
            rebased = _rebased(run, kb, head_number, head_kb, result)
            if rebased is None:
                return None
            target, number = rebased, head_number
        mark = _Mark(run, scene, result, number)
        try:
            commit = commit_version(
                run.ctx.sessions,
                run.domain,
                target,
                base_number=number,
                job_id=run.job_id,
                message=message or _version_message(run),
                on_commit=mark,
                rebase=False,
            )
        except HeadMoved:
            continue
        except PortfolioLost as lost:
            _superseded(result, lost.winner)
            return None
        _enqueue_follow_ups(run.ctx, mark.follow_ups if commit.created else [])
        stop_portfolio(run.ctx, run.request, run.job_id)
        return mark.stored
    result["conflict"] = "the head kept moving; nothing stored"
    return None


def _version_message(run: Run) -> str:
    """A new version's message: what the job asked, by which method."""
    method = run.request.get("method", DEFAULT_METHOD)
    return f"{run.kind} {run.request['goal']} ({method})"


def _rebased(
    run: Run,
    kb: KnowledgeBase,
    head_number: int | None,
    head_kb: KnowledgeBase,
    result: dict[str, Any],
) -> KnowledgeBase | None:
    """The change from `run.base_kb` to `kb` applied to the head `head_kb` (version
    `head_number`), re-checked against every goal the merge records and stamped; None (and
    `result["conflict"]` says why) if it does not combine or a goal fails."""
    try:
        target = rebase(run.base_kb, head_kb, kb)
    except RebaseConflict as exc:
        result["conflict"] = f"cannot be combined with version {head_number}: {exc}"
        return None
    run.progress({"type": "phase", "phase": "rechecking", "head": head_number})
    checks = run.verifier.check_all(target, list(target.goals))
    for check in checks.checks:
        run.progress({"type": "verification", **check.to_json(), "role": "rebase"})
    if not checks.ok:
        bad = checks.failed[0]
        result["conflict"] = f"combined with version {head_number}, {bad.goal} fails: {bad.message}"
        return None
    return run.verifier.stamp(target)


@dataclass
class _Mark:
    """The `on_commit` hook of a run's commit onto version `number`: in the version's own
    transaction the job succeeds with the version, and a new version gets its certify and
    practice jobs (`follow_ups`, enqueued once the commit stands). `stored` is the job's
    result once the hook ran."""

    run: Run
    scene: str
    result: dict[str, Any]
    number: int | None
    stored: dict[str, Any] = field(default_factory=dict)
    follow_ups: list[tuple[str, float]] = field(default_factory=list)

    def __call__(self, session: Session, commit: CommitResult) -> None:
        out = {
            **self.result,
            "version": commit.number,
            "new_version": commit.created,
            "rebased": self.number != self.run.base,
            "changes": commit.changes.get("summary", []),
        }
        out.pop("conflict", None)
        # a portfolio's members commit to one domain, whose row the commit holds: the first
        # one's success is seen here by any other
        winner = portfolio_winner(session, self.run.request, self.run.job_id)
        if winner is not None:
            raise PortfolioLost(winner)
        if server_gone():  # nothing is written once `serve` has stopped
            raise ServerGone("the server stopped; the extension is not stored")
        if not commit.created:
            had = f"the head (version {commit.number}) already had it"
            out["message"] = f"{self.result['message']}; {had}"
        else:  # the new version's certification (and practice), queued with it
            self._create_follow_ups(session, commit, out)
        job_id = self.run.job_id
        if not lifecycle.finish(
            session, job_id, JobStatus.SUCCEEDED, result=out, result_version=commit.number
        ):
            # Declared lost or cancelled meanwhile: roll the version back with the job.
            raise JobError("the job was finished elsewhere; its extension is not stored")
        self.stored.update(out)

    def _create_follow_ups(
        self, session: Session, commit: CommitResult, out: dict[str, Any]
    ) -> None:
        """Create the new version's certify job and, for what a user's job learned, its
        practice job (what practice kept is not practised again); name them in `out`."""
        self.follow_ups.clear()
        run = self.run
        cert = certify_job(run.domain, self.scene, commit.number, run.ctx.settings)
        if cert is not None:
            lifecycle.create(session, cert)
            out["certify_job"] = cert.id
            self.follow_ups.append((cert.id, cert.timeout_s))
        if run.kind not in USER_KINDS:
            return
        actions = new_meta_actions(commit.changes)
        practice = practice_job(run.domain, self.scene, commit.number, actions, run.ctx.settings)
        if practice is not None:
            lifecycle.create(session, practice)
            out["practice_job"] = practice.id
            self.follow_ups.append((practice.id, practice.timeout_s))


def _enqueue_follow_ups(ctx: Context, jobs: list[tuple[str, float]]) -> None:
    """Enqueue the stored jobs `jobs` (id, timeout) on the background queue."""
    from domains_store.db.queue import make_background_queue

    for job_id, timeout in jobs:
        enqueue_stored(make_background_queue(ctx.settings, ctx.redis), job_id, timeout)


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
        dropped = lifecycle.cancel(s, others, by=f"portfolio ({winner[:8]})", result=why)
        s.commit()
    for job_id in dropped:
        publish(ctx, job_id, end_event(JobStatus.CANCELLED, why, None))
    log.info("portfolio of %s: %d members asked to stop", winner, len(others))


def new_meta_actions(changes: dict[str, Any]) -> list[str]:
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


def commit_refinement(run: Run, refined: tuple[KnowledgeBase, list[str]]) -> dict[str, Any]:
    """Commit the knowledge refined from the job's failed plan as a new version (named after
    the job, which its row links); what was done, for the job's result."""
    kb, guarded = refined
    try:
        commit = commit_version(
            run.ctx.sessions,
            run.domain,
            kb,
            base_number=run.base,
            job_id=run.job_id,
            message=f"refined {', '.join(guarded)} from the failed plan for {run.request['goal']}",
        )
    except Exception as exc:  # the job's own outcome stands; the refinement is lost
        log.warning("job %s: the refinement was not stored: %s", run.job_id, exc)
        return {"actions": guarded, "stored": False, "message": str(exc)}
    out = {"actions": guarded, "stored": commit.created, "version": commit.number}
    run.progress({"type": "refined", **out})
    if commit.created:
        out["certify_job"] = _certify_later(run.ctx, run.domain, commit.number)
    return out
