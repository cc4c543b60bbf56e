"""Case C2: a plan was found but failed on execution.

The `prepend` phase keeps the plan's steps that achieve a goal literal as the last key actions
of every sample and draws key actions before them (what the plan did not know had to happen
first). What reaches the goal adapts the knowledge (`extension`): the last key action's action
is generalized with the side effects found before it, and the action that failed in the plan
gets the preconditions it was missing (`adapt_failing_action`); new meta-actions ending in the
goal are the alternative, where adapting is not enough.
"""

from __future__ import annotations

from collections.abc import Sequence

from domains_store.model import Atom, KnowledgeBase, Literal
from workers.explore.completion import Completion
from workers.explore.context import ExplorationContext
from workers.explore.discovery import Candidate
from workers.explore.extension import (
    Extension,
    alternative_extension,
    extend_knowledge,
    generalize_action,
)
from workers.explore.observation import observe_state
from workers.explore.phase import KeyAction, Phase, PhaseHost
from workers.explore.step import Step

#: A plan as the planner gives it: (action, argument, ...) per step.
Plan = Sequence[tuple[str, ...]]


def prepend_phase(host: PhaseHost, failed_plan: Plan, budget: float) -> Phase | None:
    """The `prepend` phase for `failed_plan` within `budget` seconds: the plan's steps with a
    goal literal among their effects, their arguments given, are the last key actions; samples
    have from that many to `l_max` (at least one more) key actions. None if no step of the plan
    has a goal literal among its effects."""
    kb = host.ctx.kb
    goal = set(host.ctx.goal)
    sub: list[KeyAction] = []
    for step in failed_plan:
        action = kb.domain.action(step[0])
        effects = action.ground(tuple(step[1:])).effects
        if any(e in goal for e in effects):
            sub.append(
                KeyAction(
                    step[0],
                    tuple(zip((p.name for p in action.parameters), step[1:], strict=True)),
                )
            )
    if not sub:
        return None
    relevant = host.relevant(kb, max(host.config.radii))
    lo = len(sub)
    hi = max(host.config.l_max, lo + 1)
    return Phase("prepend", budget, kb, relevant, "c2", tuple(sub), (lo, hi), host.config.strategy)


def extension(
    ctx: ExplorationContext,
    kb: KnowledgeBase,
    completion: Completion,
    candidates: Sequence[Candidate],
    observed_objects: Sequence[str],
    failed_plan: Plan,
) -> tuple[Extension, tuple[KnowledgeBase, ...]]:
    """Case C2's extension of `ctx.kb` from the successful `completion` (run with `kb`, which
    has its positions): the last key action's action generalized with the chained side
    effects, the failing action adapted; and the alternative, new meta-actions ending in the
    goal (none if that extension is rejected). Raises what `extend_knowledge` raises."""
    ext = extend_knowledge(ctx, ctx.kb, completion, candidates, observed_objects, False)
    ext = adapt_failing_action(ctx, kb, ext, completion, failed_plan, observed_objects)
    new = alternative_extension(ctx, completion, candidates, observed_objects, False)
    return ext, ((new,) if new is not None else ())


def adapt_failing_action(
    ctx: ExplorationContext,
    kb: KnowledgeBase,
    ext: Extension,
    completion: Completion,
    failed_plan: Plan,
    observed_objects: Sequence[str],
) -> Extension:
    """`ext` with the action that failed in `failed_plan` given the preconditions it was
    missing (`ext` itself if the plan does not fail now, or nothing tells the runs apart).

    Compares what held before it when it failed with what held before the same action in
    the successful sequence (the `observed_objects`' atoms); literals over its own arguments
    that held only in the successful run (or only failed to hold there) become
    preconditions. After: the world is where the last run left it."""
    plan = [Step(s[0], tuple(s[1:])) for s in failed_plan]
    failed_run = ctx.run_sequence(kb, plan, stop_at_goal=False)
    if failed_run.failed_at is None:
        return ext
    bad = plan[failed_run.failed_at]
    ctx.run_sequence(kb, plan[: failed_run.failed_at], stop_at_goal=False)
    before_fail = observe_state(ctx.world, kb, observed_objects)
    steps = completion.steps
    match = next((i for i, s in enumerate(steps) if s == bad), None)
    if match is None:
        match = next((i for i, s in enumerate(steps) if s.action == bad.action), None)
    if match is None:
        return ext
    ctx.run_sequence(kb, steps[:match], stop_at_goal=False)
    before_ok = observe_state(ctx.world, kb, observed_objects)
    action = kb.domain.action(bad.action)

    def lifted(step: Step, state: frozenset[Atom]) -> set[Atom]:
        inverse = {v: k for k, v in action.binding(step.args).items()}
        return {
            a.substitute(inverse) for a in state if a.args and all(x in inverse for x in a.args)
        }

    ok, failed = lifted(steps[match], before_ok), lifted(bad, before_fail)
    missing = [Literal(a, True) for a in sorted(ok - failed)]
    missing += [Literal(a, False) for a in sorted(failed - ok)]
    have = set(action.preconditions)
    missing = [m for m in missing if m not in have]
    if not missing:
        return ext
    binding = action.binding(bad.args)
    ground = [m.substitute(binding) for m in missing]
    ctx.progress.emit(
        "preconditions_added", action=bad.action, preconditions=[str(m) for m in missing]
    )
    new_kb = generalize_action(ext.kb, bad, ctx.config.vocabulary, ground)
    changed = ext.changed_actions + ((bad.action,) if bad.action not in ext.changed_actions else ())
    return Extension(new_kb, ext.new_actions, changed)
