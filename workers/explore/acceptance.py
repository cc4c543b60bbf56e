"""What an exploration variant keeps of what it found: the candidates an extension is tried
as (`keep_both`, the failed plan's actions guarded), their verification against the goal and
the protected records (`verify`), and the explorer's `accept` test built from them
(`accept_for`). Each writes what it decides to the run's `GoalRunLog`."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace

from domains_store.model import GoalRecord, KnowledgeBase, Literal, MetaAction, MetaStep
from workers.explore.goal_setup import GoalRunLog, GoalRunSetup
from workers.explore.guards import (
    Use,
    confine_new_actions,
    guard_actions,
    refute_counterexample,
    uses,
)
from workers.explore.phase import ExplorationResult
from workers.explore.verification import Check, Decision, PlanRun, Verifier, verify_extension


def learned_after_failure(kb: KnowledgeBase, first: PlanRun) -> set[str]:
    """The learned actions (meta-actions of `kb`) of `first`'s plan from its failing step on;
    empty if it did not fail in execution."""
    if first.failed_at is None:
        return set()
    return {s[0] for s in first.steps[first.failed_at :] if kb.domain.meta_action(s[0])}


def verified_uses(
    verifier: Verifier, kb: KnowledgeBase, records: Iterable[GoalRecord], names: Iterable[str]
) -> dict[str, list[Use]]:
    """Per action of `names`, its uses (`guards.uses`) in the plans with `kb` of `records`
    (the verifier's, which work); a record `kb` does not plan adds none."""
    verified: dict[str, list[Use]] = {}
    for record in records:
        got = verifier.plan(kb, record)
        if got is None:
            continue
        plan, init = got
        for n in names:
            verified.setdefault(n, []).extend(uses(kb, plan, init, n))
    return verified


def verify(
    setup: GoalRunSetup,
    runlog: GoalRunLog,
    base: KnowledgeBase,
    candidates: Sequence[KnowledgeBase],
    goal: tuple[Literal, ...],
) -> Decision:
    """Verify `candidates` against `goal` and the protected records (see `verify_extension`).
    After: records that turned out already lost are dropped from protection in `runlog`, and
    a decision that kept a candidate has its checks there."""
    record = GoalRecord(goal, setup.request.variant)
    verifier = setup.verifier

    def repair(candidate: KnowledgeBase, broken: GoalRecord) -> KnowledgeBase | None:
        """`candidate` with its new actions kept from the plan of `broken`, which they broke."""
        mine = verifier.plan(candidate, record)
        theirs = verifier.plan(candidate, broken)
        if mine is None or theirs is None:
            return None
        out = confine_new_actions(candidate, base, [mine], theirs, setup.volatile)
        if out is None:
            return None
        setup.emit("confined", actions=out[1], goal=str(broken))
        return out[0]

    def refute(candidate: KnowledgeBase, check: Check) -> KnowledgeBase | None:
        """`candidate` made to exclude `check`'s counterexample (another planner's plan that
        failed), the robot's own plans of every goal it must reach being the good uses."""
        verified = [
            got
            for r in (record, *runlog.protected(setup.protected))
            if (got := verifier.plan(candidate, r)) is not None
        ]
        failed_at = check.failed_at if check.failed_at is not None else len(check.plan)
        out = refute_counterexample(
            candidate, base, verified, (check.plan, check.init), failed_at, setup.volatile
        )
        setup.emit(
            "counterexample",
            goal=check.goal,
            planner=check.planner,
            message=check.message,
            repaired=out[1] if out is not None else [],
        )
        return out[0] if out is not None else None

    def on_check(check: Check, role: str) -> None:
        setup.emit("verification", **check.to_json(), role=role)

    decision = verify_extension(
        verifier,
        base,
        candidates,
        record,
        runlog.protected(setup.protected),
        on_check,
        repair=repair,
        refute=refute,
    )
    for r in decision.dropped:
        runlog.drop_record(r)
        setup.emit("record_dropped", goal=str(r), reason="fails with the old knowledge too")
    if decision.kb is not None:
        runlog.record_checks([c.to_json() for c in decision.checks])
    return decision


def guard_failed(
    setup: GoalRunSetup, runlog: GoalRunLog, base: KnowledgeBase, candidate: KnowledgeBase
) -> KnowledgeBase | None:
    """`candidate` with the learned actions of the failed plan guarded (see
    `guards.guard_actions`), their verified uses taken from the protected goals' plans; None
    if the first plan did not fail in execution, used no learned action from there, or
    nothing could be guarded."""
    first = setup.first
    names = learned_after_failure(base, first)
    if first.failed_at is None or not names:
        return None
    merged = setup.knowledge.with_learned(base)
    verified = verified_uses(setup.verifier, merged, runlog.protected(setup.protected), names)
    out = guard_actions(
        candidate, base, first.steps, first.init, first.failed_at, verified, setup.volatile
    )
    if out is None:
        return None
    setup.emit("guarded", actions=out[1])
    return out[0]


def _tries(
    setup: GoalRunSetup, runlog: GoalRunLog, base: KnowledgeBase, found: ExplorationResult
) -> list[KnowledgeBase]:
    """The forms `found` is verified in, in order: as found; with its changed actions kept
    beside the old ones (`keep_both`); each alternative, and that one with the failed plan's
    actions guarded (`guard_failed`)."""
    tries = [found.kb]
    if found.changed_actions:
        tries.append(keep_both(base, found.kb, found.changed_actions))
    for alt in found.alternatives:
        tries.append(alt)
        guarded = guard_failed(setup, runlog, base, alt)
        if guarded is not None:
            tries.append(guarded)
    return tries


def _as_kept(
    setup: GoalRunSetup,
    base: KnowledgeBase,
    found: ExplorationResult,
    tried: KnowledgeBase,
    verified: KnowledgeBase,
    decision: Decision,
) -> ExplorationResult:
    """`found` as `decision` keeps it: `tried` (the candidate kept) with the domain and goals
    of `verified` (`decision.kb`); if a repair changed it, with its new and changed actions
    counted anew against `base` (a `repaired` event says how)."""
    # the domain as verified: a repair may have guarded what was tried
    kept = replace(tried, domain=verified.domain, goals=verified.goals)
    if not decision.repaired:
        return replace(found, kb=kept)
    setup.emit(
        "repaired",
        candidate=decision.index,
        repairs=decision.repairs,
        refutations=decision.refutations,
        message=repair_message(decision.index, decision.repairs, decision.refutations),
    )
    actions = kept.domain.all_actions()
    new = [a.name for a in actions if not base.domain.has_action(a.name)]
    changed = [
        a.name
        for a in actions
        if base.domain.has_action(a.name) and base.domain.action(a.name) != a
    ]
    return replace(found, kb=kept, new_actions=tuple(new), changed_actions=tuple(changed))


def accept_for(
    setup: GoalRunSetup, runlog: GoalRunLog, goal: tuple[Literal, ...], base: KnowledgeBase
) -> Callable[[ExplorationResult], ExplorationResult | None]:
    """The explorer's test of a found extension of `base` for `goal`: the result as it is
    kept (verified, perhaps repaired), or None if no form of it verifies (counted in
    `runlog`, with why)."""

    def accept(found: ExplorationResult) -> ExplorationResult | None:
        tries = _tries(setup, runlog, base, found)
        # verified as it will be kept: for every object the knowledge knows
        knowledge = setup.knowledge
        decision = verify(
            setup,
            runlog,
            knowledge.with_learned(base),
            [knowledge.with_learned(t) for t in tries],
            goal,
        )
        if decision.kb is None:
            why = decision.first_failure
            runlog.record_rejection(None if why is None else f"{why.goal}: {why.message}")
            return None
        return _as_kept(setup, base, found, tries[decision.index], decision.kb, decision)

    return accept


def keep_both(
    base: KnowledgeBase, candidate: KnowledgeBase, changed: Sequence[str]
) -> KnowledgeBase:
    """`candidate` with every action of `changed` back as it is in `base`, and its changed form
    added beside it under a new name (`<name>-v2`, ...): what worked before keeps working, and
    the planner may use the new variant where the old one fails. A changed basic action's
    variant is a meta-action of one step (the skill is the same; only the model differs)."""
    domain = candidate.domain
    for name in changed:
        if not base.domain.has_action(name) or not domain.has_action(name):
            continue
        new_action = domain.action(name)
        k = 2
        while domain.has_action(f"{name}-v{k}"):
            k += 1
        variant_name = f"{name}-v{k}"
        meta = domain.meta_action(name)
        if meta is not None:
            old_meta = base.domain.meta_action(name)
            variant = replace(meta, action=replace(new_action, name=variant_name))
            domain = domain.with_meta_action(variant)
            if old_meta is not None:
                domain = domain.with_meta_action(old_meta)
        else:
            steps = (MetaStep(name, tuple((p.name, p.name) for p in new_action.parameters)),)
            variant = MetaAction(
                replace(new_action, name=variant_name),
                steps,
                description=f"variant of {name} with the preconditions it lacked",
            )
            old = base.domain.action(name)
            actions = tuple(old if a.name == name else a for a in domain.actions)
            domain = replace(domain, actions=actions).with_meta_action(variant)
    return replace(candidate, domain=domain)


def repair_message(index: int, repairs: int, refutations: int) -> str:
    """What a `repaired` event says: how the kept extension differs from what was found."""
    parts = []
    if index > 0:
        parts.append(f"candidate {index + 1} was kept (the first did not verify)")
    if repairs:
        parts.append(
            f"{repairs} repair{'s' if repairs > 1 else ''} (an effect that was not "
            "observed dropped, or a broken goal's plan fixed)"
        )
    if refutations:
        parts.append(
            f"{refutations} refutation{'s' if refutations > 1 else ''} (narrowed so "
            "another planner's failing plan is no longer one)"
        )
    return "verified after " + "; ".join(parts) if parts else "verified as found"
