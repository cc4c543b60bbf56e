"""Plan execution with verification, in any world: meta-actions expanded, effects checked.

After every basic action every declared effect (except the action's `unchecked_effects`) is
tested in the world; after a meta-action its own effects are tested too. The first mismatch is
a failure in execution (case C2), reported with the step and the effect.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from domains_store.model import Action, HiddenValue, KnowledgeBase, Literal
from workers import work
from workers.world import Arg, World


def goal_holds(world: World, goal: Sequence[Literal]) -> bool:
    """True if every literal of `goal` holds in `world` now (an empty goal holds)."""
    return all(world.holds(g.atom) == g.positive for g in goal)


@dataclass(frozen=True)
class BasicCall:
    """One call of a basic skill: PDDL arguments (positions resolved) and continuous values."""

    action: str
    args: tuple[Arg, ...]
    continuous: Mapping[str, HiddenValue] = field(default_factory=dict)
    names: tuple[str, ...] = ()  # the PDDL argument names, positions by name


@dataclass(frozen=True)
class StepReport:
    """What happened to one plan step."""

    index: int
    step: tuple[str, ...]
    success: bool
    reason: str = ""
    failed_effect: Literal | None = None
    #: the failed effect is a meta-action's own (net) effect, seen missing after all its steps
    #: succeeded (not an effect of one of its basic skills)
    net_effect: bool = False


@dataclass
class ExecutionReport:
    """What happened to a plan: the steps run, the first failure, whether the goal holds."""

    steps: list[StepReport] = field(default_factory=list)
    goal_reached: bool = False
    goal_reached_at: int | None = None
    #: a goal was given: the plan succeeds only if it holds at the end
    goal_given: bool = False

    @property
    def success(self) -> bool:
        """Every step ran, and the goal (if one was given) holds at the end."""
        return self.steps_ok and (self.goal_reached or not self.goal_given)

    @property
    def steps_ok(self) -> bool:
        """Every step ran with its effects observed (whatever the goal)."""
        return all(s.success for s in self.steps)

    @property
    def failed(self) -> StepReport | None:
        return next((s for s in self.steps if not s.success), None)

    def to_json(self) -> dict[str, object]:
        f = self.failed
        return {
            "success": self.success,
            "steps_ok": self.steps_ok,
            "goal_reached": self.goal_reached,
            "steps_executed": len(self.steps) if f is None else f.index,
            "failed_step": None
            if f is None
            else {
                "index": f.index,
                "step": list(f.step),
                "reason": f.reason,
                "failed_effect": str(f.failed_effect) if f.failed_effect else None,
            },
        }


def resolve(kb: KnowledgeBase, name: str) -> Arg:
    """An argument as a world takes it: a learned position becomes a `Position`."""
    return kb.position_index.get(name, name)


def expand(kb: KnowledgeBase, action: str, args: Sequence[str]) -> list[BasicCall]:
    """The basic calls that make up `action(args)`: itself if basic, else its steps
    (recursively), with bindings translated and hidden values filled in."""
    domain = kb.domain
    schema = domain.action(action)
    meta = domain.meta_action(action)
    if meta is None:
        return [BasicCall(action, tuple(resolve(kb, a) for a in args), {}, tuple(args))]
    binding = schema.binding(args)
    calls: list[BasicCall] = []
    for step in meta.steps:
        sub = domain.action(step.action)
        values = step.arguments(sub, binding)
        sub_args = tuple(str(values[p.name]) for p in sub.parameters)
        if domain.meta_action(step.action) is not None:
            calls.extend(expand(kb, step.action, sub_args))
            continue
        # Hidden values that are not PDDL parameters are the skill's continuous parameters.
        params = {p.name for p in sub.parameters}
        continuous = {k: v for k, v in step.hidden if k not in params}
        calls.append(
            BasicCall(step.action, tuple(resolve(kb, a) for a in sub_args), continuous, sub_args)
        )
    return calls


def _verify(
    world: World, effects: Sequence[Literal], unchecked: Sequence[Literal]
) -> Literal | None:
    skip = set(unchecked)
    # Deletes then adds: an atom both deleted and added ends up true, so its deletion is moot.
    added = {lit.atom for lit in effects if lit.positive}
    for lit in effects:
        if lit in skip or (not lit.positive and lit.atom in added):
            continue
        if world.holds(lit.atom) != lit.positive:
            return lit
    return None


def execute_step(
    world: World,
    kb: KnowledgeBase,
    step: tuple[str, ...],
    continuous: Mapping[str, HiddenValue] | None = None,
    verify: bool = True,
    index: int = 0,
) -> StepReport:
    """Execute one plan step `(action, arg, ...)` and verify its effects.

    Before: the world in any state. After: the skills ran until the first failure; a failed
    step leaves the world wherever that skill left it (callers restore a saved state)."""
    action, *args = step
    if not kb.domain.has_action(action):
        return StepReport(index, step, False, f"unknown action {action}")
    schema: Action = kb.domain.action(action)
    try:
        binding = schema.binding(args)
        calls = expand(kb, action, args)
    except (ValueError, KeyError) as exc:
        return StepReport(index, step, False, str(exc))
    for call in calls:
        extra = dict(call.continuous)
        if continuous and kb.domain.meta_action(action) is None:
            extra.update(continuous)
        work.charge("skill")
        res = world.execute(call.action, call.args, extra)
        if not res.success:
            return StepReport(index, step, False, f"{call.action}: {res.reason}", res.failed)
        if verify:
            sub = kb.domain.action(call.action).ground(call.names)
            bad = _verify(world, sub.effects, sub.unchecked_effects)
            if bad is not None:
                return StepReport(
                    index, step, False, f"{call.action}: effect {bad} not observed", bad
                )
    if verify and kb.domain.meta_action(action) is not None:
        ground = schema.ground(tuple(binding[p.name] for p in schema.parameters))
        bad = _verify(world, ground.effects, ground.unchecked_effects)
        if bad is not None:
            reason = f"effect {bad} not observed"
            return StepReport(index, step, False, reason, bad, net_effect=True)
    return StepReport(index, step, True)


def execute_plan(
    world: World,
    kb: KnowledgeBase,
    plan: Sequence[tuple[str, ...]],
    goal: Sequence[Literal] = (),
    verify: bool = True,
    stop_at_goal: bool = False,
    continuous: Sequence[Mapping[str, HiddenValue] | None] | None = None,
) -> ExecutionReport:
    """Execute `plan` step by step with verification, stopping at the first failure (or, with
    `stop_at_goal`, as soon as the goal holds). The goal is tested after every step.
    `continuous`, if given, holds per step the values of a basic skill's continuous
    parameters (e.g. move's direction and distance)."""
    report = ExecutionReport(goal_given=bool(goal))

    def reached() -> bool:
        return bool(goal) and goal_holds(world, goal)

    if reached():
        report.goal_reached, report.goal_reached_at = True, -1
        if stop_at_goal:
            return report
    for i, step in enumerate(plan):
        extra = continuous[i] if continuous is not None and i < len(continuous) else None
        rep = execute_step(world, kb, tuple(step), extra, verify=verify, index=i)
        report.steps.append(rep)
        if not rep.success:
            report.goal_reached = False
            return report
        if reached():
            if report.goal_reached_at is None or report.goal_reached_at < 0:
                report.goal_reached_at = i
            report.goal_reached = True
            if stop_at_goal:
                return report
        else:
            report.goal_reached = False
    return report
