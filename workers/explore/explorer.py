"""Exploration (Algorithm 1): phases, sequence lengths, sampling, completion, testing, extension.

Phases run in order while nothing has succeeded and time is left: prepend (case C2 only),
generalization (skipped when a demonstration is given, as in the paper), demonstration, then
the warm start over relevant entities within 0.1 m and then 1.0 m of the goal entities. Each
phase may use a share of the remaining budget (0.8 for the first three; the radius phases
split what is left). Within a phase, every iteration picks a sequence length, samples key
actions and parameters, completes them with the planner, executes the result and tests the
goal after every action. On success the sequence is refined, its side effects discovered and
the domain extended.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

from domains_store.model import (
    ROOT_TYPE,
    Atom,
    Domain,
    KnowledgeBase,
    Literal,
    PositionConflict,
)
from scenarios.vocabulary import DEFAULT_VOCABULARY, SceneVocabulary
from workers.explore.completion import Completion, Reached, Scope, complete_and_run
from workers.explore.config import LengthStrategy
from workers.explore.context import CACHED_FAILURE, ExplorationContext, SequenceRun
from workers.explore.discovery import Candidate, discover_preconditions
from workers.explore.extension import (
    Extension,
    ExtensionRejected,
    extend_knowledge,
    generalize_action,
    generalize_sequence,
)
from workers.explore.observation import observe_state
from workers.explore.refinement import refine_sequence
from workers.explore.roles import Role, roles_used, without_roles
from workers.explore.sampling import (
    dedup_key,
    draw_key_actions,
    has_bindings,
    relevant_objects,
    sample_action,
    transfer_position,
)
from workers.explore.step import Step
from workers.explore.verification import goal_entities

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class KeyAction:
    """A key action with some parameters fixed (by a demonstration, a candidate, a plan)."""

    action: str
    given: tuple[tuple[str, str], ...] = ()
    continuous: tuple[tuple[str, object], ...] = ()


@dataclass
class ExplorationResult:
    """What an exploration found."""

    success: bool
    kb: KnowledgeBase
    phase: str = ""
    sequence: tuple[Step, ...] = ()
    new_actions: tuple[str, ...] = ()
    changed_actions: tuple[str, ...] = ()
    iterations: int = 0
    time_s: float = 0.0
    phases: list[dict[str, object]] = field(default_factory=list)
    #: other ways to keep what was found (case C2: new meta-actions for the whole sequence,
    #: where adapting the failed plan's actions is not enough)
    alternatives: tuple[KnowledgeBase, ...] = ()

    @property
    def reached(self) -> bool:
        """True if some sample reached the goal in simulation (kept or not)."""
        return self.success or any(p.get("goal_reached") for p in self.phases)


def relax_types(
    kb: KnowledgeBase,
    entities: Sequence[str],
    others: Sequence[str],
    vocabulary: SceneVocabulary = DEFAULT_VOCABULARY,
) -> KnowledgeBase:
    """The KB for generalization: goal entities may fill any learned parameter of their kind
    (they get every learned sub-type of the types they have, e.g. `item-cube1-1`), other relevant
    objects that have no learned role yet every learned parameter type below their first type,
    and learned actions keep their learned positions but may use them with any objects."""
    domain = kb.domain
    h = domain.hierarchy
    param_types = sorted(
        {p.type for m in domain.meta_actions for p in m.action.parameters} - {ROOT_TYPE}
    )
    # Learned roles only: the duck may play the cube's part, not become a drawer.
    learned = set(param_types)
    for e in entities:
        types = kb.object_types.get(e)
        if not types:
            continue
        kb = kb.with_object_types(
            e,
            [
                t.name
                for t in domain.types
                if t.name in learned
                and not vocabulary.is_position_type(domain, t.name)
                and any(h.known(b) and h.is_subtype(t.name, b) for b in types)
            ],
        )
    for o in others:
        types = kb.object_types.get(o)
        if not types or o in entities:
            continue
        if learned.intersection(types[1:]):
            # it has a role in what was learned already: it keeps that one (otherwise every
            # known object could play every part, and grounding a learned action with nine
            # parameters explodes)
            continue
        kb = kb.with_object_types(
            o, [t for t in param_types if t != types[0] and h.is_subtype(t, types[0])]
        )
    # Learned positions stay tied to their actions, but no longer to the objects.
    metas = tuple(
        replace(
            m,
            parameterizations=tuple(
                sorted(
                    {
                        tuple((k, v) for k, v in p if v in kb.position_index)
                        for p in m.parameterizations
                    }
                    - {()}
                )
            ),
        )
        for m in domain.meta_actions
    )
    return replace(kb, domain=replace(kb.domain, meta_actions=metas))


def repair_key(
    kb: KnowledgeBase, step: Step | None, vocabulary: SceneVocabulary = DEFAULT_VOCABULARY
) -> KeyAction | None:
    """`step` as a key action with its objects kept and its positions left to sample, if it
    is a learned action with position parameters; otherwise None."""
    if step is None:
        return None
    meta = kb.domain.meta_action(step.action)
    if meta is None:
        return None
    params = meta.action.parameters
    if not any(vocabulary.is_position_type(kb.domain, p.type) for p in params):
        return None
    given = tuple(
        (p.name, a)
        for p, a in zip(params, step.args, strict=True)
        if not vocabulary.is_position_type(kb.domain, p.type)
    )
    return KeyAction(step.action, given)


class Explorer:
    """Runs Algorithm 1 for one goal on one world."""

    def __init__(
        self,
        ctx: ExplorationContext,
        demonstration: Sequence[KeyAction] = (),
        failed_plan: Sequence[tuple[str, ...]] = (),
        accept: Callable[[ExplorationResult], ExplorationResult | None] | None = None,
    ) -> None:
        """`accept` decides whether an extension is kept (it verifies it and may repair it);
        returning None rejects it and exploration goes on. The configuration is
        `ctx.config`."""
        self.ctx = ctx
        self.accept = accept
        self.config = config = ctx.config
        self.demonstration = tuple(demonstration)
        self.failed_plan = tuple(failed_plan)
        self.tried: set[tuple[object, ...]] = set()
        self.iterations = 0
        self.phase_log: list[dict[str, object]] = []
        self.entities = goal_entities(ctx.goal)
        self.vocabulary = config.vocabulary
        self.discovery_predicates = config.vocabulary.discovery_predicates
        #: the objects the running phase observes, and the key boundaries its completions
        #: reached since the loop last took them
        self.observed: tuple[str, ...] = ()
        self.reached: list[Reached] = []
        self.stuck_step: Step | None = None
        #: the prefix (by signature) the last sample started from, and per prefix how many
        #: samples started from it reached neither the goal nor a new state
        self.prefix_used: frozenset[Atom] | None = None
        self.prefix_dead: Counter[frozenset[Atom]] = Counter()
        self._allowed: dict[tuple[KnowledgeBase, tuple[str, ...], bool], tuple[str, ...]] = {}
        self._navigation_goal: dict[Domain, bool] = {}

    # --- the outer loop ----------------------------------------------------------------
    def run(self) -> ExplorationResult:
        ctx, cfg = self.ctx, self.config
        ctx.world.restore(ctx.initial_state)
        measure_objects = self._relevant(ctx.kb, cfg.measure_radius)
        self.observed = measure_objects
        self.init = observe_state(ctx.world, ctx.kb, measure_objects)
        ctx.emit("exploration_started", goal=[str(g) for g in ctx.goal])
        result: ExplorationResult | None = None
        if self.failed_plan and ctx.time_left() > 0:
            result = self._phase_prepend(cfg.time_proportion_prepend * ctx.time_left())
        if result is None and not self.demonstration and ctx.time_left() > 0:
            result = self._phase_generalize(cfg.time_proportion_generalize * ctx.time_left())
        if result is None and self.demonstration and ctx.time_left() > 0:
            result = self._phase_demo(cfg.time_proportion_demo * ctx.time_left())
        radii = list(cfg.radii)
        for i, radius in enumerate(radii):
            if result is not None or ctx.time_left() <= 0:
                break
            share = ctx.time_left() / (len(radii) - i)
            result = self._phase_radius(radius, share, last=i == len(radii) - 1)
        ctx.world.restore(ctx.initial_state)
        if result is None:
            ctx.emit("exploration_finished", success=False)
            return ExplorationResult(
                False,
                ctx.kb,
                iterations=self.iterations,
                time_s=ctx.clock.elapsed(),
                phases=self.phase_log,
            )
        ctx.emit(
            "exploration_finished",
            success=True,
            phase=result.phase,
            new_actions=list(result.new_actions),
        )
        return result

    # --- phases ------------------------------------------------------------------------
    def _allowed_actions(
        self, kb: KnowledgeBase, relevant: tuple[str, ...], learned: bool = False
    ) -> tuple[str, ...]:
        """Basic actions (and with `learned` the learned ones) not deny-listed that have a
        binding over `relevant` (once per phase)."""
        key = (kb, relevant, learned)
        if key not in self._allowed:
            deny = self.config.key_action_denylist()
            pool = [*kb.domain.actions, *(m.action for m in kb.domain.meta_actions if learned)]
            self._allowed[key] = tuple(
                a.name
                for a in pool
                if a.name not in deny
                and has_bindings(kb, a.name, relevant, self.init, self.vocabulary)
            )
        return self._allowed[key]

    def _relevant(self, kb: KnowledgeBase, radius: float) -> tuple[str, ...]:
        """The goal entities and the objects of `kb` within `radius` of them initially."""
        ctx = self.ctx
        return relevant_objects(ctx.world, ctx.initial_state, kb, self.entities, radius)

    def _phase_radius(
        self, radius: float, budget: float, last: bool = False
    ) -> ExplorationResult | None:
        relevant = self._relevant(self.ctx.kb, radius)
        return self._sampling_loop(
            f"radius-{radius:g}",
            budget,
            (),
            self.config.l_min,
            self.config.l_max,
            self.config.strategy,
            self.ctx.kb,
            relevant,
            mode="c1",
            may_yield=not last,
        )

    def _phase_demo(self, budget: float) -> ExplorationResult | None:
        relevant = self._relevant(self.ctx.kb, max(self.config.radii))
        n = len(self.demonstration)
        return self._sampling_loop(
            "demonstration",
            budget,
            self.demonstration,
            n,
            n,
            LengthStrategy.FULL,
            self.ctx.kb,
            relevant,
            mode="c1",
        )

    def _phase_prepend(self, budget: float) -> ExplorationResult | None:
        kb = self.ctx.kb
        goal = set(self.ctx.goal)
        sub: list[KeyAction] = []
        for step in self.failed_plan:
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
        relevant = self._relevant(kb, max(self.config.radii))
        lo = len(sub)
        hi = max(self.config.l_max, lo + 1)
        return self._sampling_loop(
            "prepend", budget, tuple(sub), lo, hi, self.config.strategy, kb, relevant, mode="c2"
        )

    def _phase_generalize(self, budget: float) -> ExplorationResult | None:
        ctx = self.ctx
        kb = ctx.kb
        if not kb.domain.meta_actions:
            return None
        t0 = time.perf_counter()
        # The closest objects are the likeliest to play the parts the learned action needs.
        relevant = self._relevant(kb, min(self.config.radii))
        relaxed = relax_types(kb, self.entities, relevant, self.vocabulary)
        candidate = self._generalization_candidate(relaxed)
        if candidate is None:
            self.phase_log.append(
                {
                    "phase": "generalize",
                    "candidate": None,
                    "time_s": round(time.perf_counter() - t0, 3),
                }
            )
            return None
        ctx.emit("generalization_candidate", action=candidate.action, given=dict(candidate.given))
        reuse = self._reused_positions(candidate)
        t_phase = ctx.clock.elapsed()

        def left() -> float:
            return budget - (ctx.clock.elapsed() - t_phase)

        def stuck() -> bool:
            return bool(self.phase_log and self.phase_log[-1].get("stuck"))

        def explore(
            phase: str,
            phase_budget: float,
            given: tuple[KeyAction, ...],
            lengths: tuple[int, int],
            strategy: LengthStrategy,
            reuse_positions: Mapping[str, Sequence[str]],
            learned_keys: bool = False,
        ) -> ExplorationResult | None:
            return self._sampling_loop(
                phase,
                phase_budget,
                given,
                *lengths,
                strategy,
                relaxed,
                relevant,
                mode="generalize",
                reuse_positions=reuse_positions,
                obstacle_bias=0.5,
                learned_keys=learned_keys,
            )

        found = explore("generalize", budget, (candidate,), (1, 1), LengthStrategy.FULL, reuse)
        if found is not None or not stuck():
            return found
        # Every completion of the candidate fails at one step: the relaxed knowledge may have
        # given an object a part it cannot play (container2 as the table). Other plans of it
        # are executed as they are, each failure taking back the roles it relied on; if that
        # leaves another candidate, it is explored as the first one was.
        narrowed, found = self._generalize_by_plans(relaxed, relevant, left() / 3)
        if found is not None:
            return found
        other = self._generalization_candidate(narrowed) if narrowed is not relaxed else None
        if other is not None and other != candidate and left() > 0:
            relaxed, candidate = narrowed, other
            ctx.emit(
                "generalization_candidate", action=candidate.action, given=dict(candidate.given)
            )
            reuse = self._reused_positions(candidate)
            found = explore(
                "generalize-other", left() / 2, (candidate,), (1, 1), LengthStrategy.FULL, reuse
            )
            if found is not None or not stuck():
                return found
        repair = repair_key(relaxed, self.stuck_step, self.vocabulary)
        if repair is not None and left() > 0:
            # The step every completion fails at is a learned action at its learned position
            # (lid2 set down where lid1 was): the same step, at a position drawn anew, goes
            # first as a key action; closed-loop completion plans the rest from what it does.
            found = explore(
                "generalize-repair",
                left() / 2,
                (repair, candidate),
                (2, 2),
                LengthStrategy.FULL,
                reuse,
            )
            if found is not None:
                return found
        # Every completion of the candidate alone fails at one step (e.g. grasping what the
        # prior did not know to uncover first): sample key actions before it, as C2's prepend
        # phase does, for what is left of this phase's budget. The key actions drawn may be
        # learned ones too (lid1 off container1, as the prior learned it, before the duck under
        # it is grasped), at their learned positions half of the time.
        rest = left()
        if rest <= 0:
            return None
        reuse_all = {k: list(v) for k, v in reuse.items()}
        for m in relaxed.domain.meta_actions:
            for record in m.parameterizations:
                for k, v in record:
                    if v in kb.position_index and m.name != candidate.action:
                        reuse_all.setdefault(k, []).append(v)
        return explore(
            "generalize-prepend",
            rest,
            (candidate,),
            (2, max(2, self.config.l_max)),
            LengthStrategy.ALTERNATING,
            reuse_all,
            learned_keys=True,
        )

    def _generalization_candidate(self, relaxed: KnowledgeBase) -> KeyAction | None:
        """The key action to generalize: in a plan with `relaxed` from the initial state, the
        last step with a goal literal among its effects, with the parameters of those effects
        bound as in the plan. None if `relaxed` has no plan or no such step."""
        result = self.ctx.plan(relaxed, self.init, self.ctx.goal)
        if not result.solved or not result.plan:
            return None
        goal = set(self.ctx.goal)
        for step in reversed(result.plan):
            action = relaxed.domain.action(step[0])
            binding = action.binding(step[1:])
            ground = action.ground(tuple(step[1:]))
            lifted = [g for e, g in zip(ground.effects, action.effects, strict=True) if e in goal]
            if not lifted:
                continue
            fixed = sorted({a for g in lifted for a in g.atom.args if a.startswith("?")})
            return KeyAction(step[0], tuple((p, binding[p]) for p in fixed))
        return None

    def _reused_positions(self, candidate: KeyAction) -> dict[str, list[str]]:
        """Per position parameter of the candidate's learned action, the positions to try
        first: each learned one, moved with the object it belonged to when the candidate puts
        another object in that part."""
        ctx, kb = self.ctx, self.ctx.kb
        reuse: dict[str, list[str]] = {}
        meta = kb.domain.meta_action(candidate.action)
        if meta is None:
            return reuse
        given = dict(candidate.given)
        for record in meta.parameterizations:
            objects = {k: v for k, v in record if v not in kb.position_index}
            for k, v in record:
                if v not in kb.position_index:
                    continue
                moved = transfer_position(ctx.sampler, kb.position_index[v].xyz, objects, given)
                reuse.setdefault(k, []).append(moved.name if moved else v)
        return reuse

    def _generalize_by_plans(
        self, relaxed: KnowledgeBase, relevant: tuple[str, ...], budget: float
    ) -> tuple[KnowledgeBase, ExplorationResult | None]:
        """Plans with the relaxed knowledge, executed as they are (at most
        `config.generalize_plans` of them, within `budget`). A plan whose execution reaches
        the goal and whose generalization verifies is the result. When one fails, the roles
        its failing step gave objects are taken back (every role it used, if it ran through
        without the goal or what it taught did not verify) and the next plan is made without
        them: the duck is not set down where the cube was, but the lid may still come off it
        as off the cube.

        Returns the relaxed knowledge without the roles taken back, and the result (None if no
        plan was learned). After: the world is in some state (callers restore)."""
        ctx = self.ctx
        phase = "generalize-plan"
        t0 = ctx.clock.elapsed()
        taken: list[Role] = []
        tried = 0
        result: ExplorationResult | None = None
        ctx.phase = phase
        ctx.emit("phase_started", phase=phase, budget_s=round(budget, 2), relevant=list(relevant))
        while tried < self.config.generalize_plans and ctx.clock.elapsed() - t0 < budget:
            ctx.check_stop()
            ctx.tick(n=tried, length=0)
            work = without_roles(ctx.kb, relaxed, taken)
            planned = ctx.plan(work, self.init, ctx.goal)
            if not planned.solved or not planned.plan:
                break
            steps = [Step(s[0], tuple(s[1:])) for s in planned.plan]
            roles = roles_used(ctx.kb, work, steps, self.vocabulary)
            if not roles:
                break  # nothing to generalize: the sampling phases explore
            tried += 1
            self.iterations += 1
            ctx.emit(
                "generalization_candidate",
                action=roles[-1].action,
                given={str(r.param): r.obj for r in roles if r.action == roles[-1].action},
            )
            positions = [
                a
                for s in steps
                for p, a in zip(work.domain.action(s.action).parameters, s.args, strict=True)
                if self.vocabulary.is_position_type(work.domain, p.type)
            ]
            work = ctx.positions.add_to(work, positions)
            run = ctx.run_sequence(work, steps)
            if run.reached and run.goal_at is not None and run.goal_at >= 0:
                main = tuple(steps[: run.goal_at + 1])
                ctx.emit("goal_reached", phase=phase, n=tried, sequence=[str(s) for s in main])
                completion = Completion((), main, (len(main) - 1,))
                result = self._succeed(phase, work, completion, run, relevant, mode="generalize")
                if result is not None:
                    break
                back, why = roles, "what it taught did not verify"
            else:
                at = run.failed_at if run.failed_at is not None else len(steps) - 1
                back = roles_used(ctx.kb, work, steps[at : at + 1], self.vocabulary) or roles
                why = f"step {at} {steps[at]} " + (
                    f"failed: {run.reason}" if run.failed_at is not None else "left the goal false"
                )
            ctx.emit(
                "generalization_failed",
                phase=phase,
                roles=[str(r) for r in back],
                reason=why,
            )
            log.info("phase %s: plan %d failed (%s); taking back %s", phase, tried, why, back)
            taken.extend(r for r in back if r not in taken)
        self.phase_log.append(
            {
                "phase": phase,
                "time_s": round(ctx.clock.elapsed() - t0, 3),
                "iterations": tried,
                "success": result is not None,
                "roles_taken_back": [str(r) for r in taken],
            }
        )
        ctx.emit("phase_finished", phase=phase, success=result is not None, iterations=tried)
        return without_roles(ctx.kb, relaxed, taken), result

    # --- the sampling loop -------------------------------------------------------------
    def _choose_length(
        self,
        strategy: LengthStrategy,
        lengths: list[int],
        exhausted: set[int],
        n: int,
        elapsed: float,
        budget: float,
    ) -> int | None:
        live = [length for length in lengths if length not in exhausted]
        if not live:
            return None
        if strategy is LengthStrategy.ALTERNATING:
            return live[n % len(live)]
        if strategy is LengthStrategy.INCREASING:
            slot = int(elapsed / (budget / len(lengths))) if budget > 0 else 0
            wanted = lengths[min(slot, len(lengths) - 1)]
            later = [length for length in live if length >= wanted]
            return later[0] if later else live[-1]
        return live[-1]

    def _sample_keys(
        self,
        kb: KnowledgeBase,
        length: int,
        given: Sequence[KeyAction],
        relevant: Sequence[str],
        reuse_positions: Mapping[str, Sequence[str]] | None,
        obstacle_bias: float = 0.0,
        prefixes: Mapping[frozenset[Atom], tuple[Step, ...]] | None = None,
        learned_keys: bool = False,
    ) -> list[Step] | None:
        """Key actions for one sample: `length - len(given)` drawn ones, then `given`. With
        `config.prefix_reuse` the sample may start from one of `prefixes` (key actions that
        reached a new state): without given key actions, all `length` drawn ones follow it (the
        length counts what is drawn from that state on); with them, it stands in for the first
        ones."""
        ctx = self.ctx
        allowed = self._allowed_actions(kb, tuple(relevant), learned_keys)
        extra = max(0, length - len(given))
        if extra and not allowed:
            return None
        steps: list[Step] = []
        start = 0
        self.prefix_used = None
        if prefixes and ctx.rng.random() < self.config.prefix_reuse:
            sigs = list(prefixes)
            weights = [1.0 / (1 + self.prefix_dead.get(sig, 0)) for sig in sigs]
            sig = ctx.rng.choices(sigs, weights)[0]
            self.prefix_used = sig
            prefix = prefixes[sig]
            steps.extend(prefix)
            start = len(prefix) if given else 0
        navigation = self.vocabulary.navigation_actions(kb.domain)
        drawn = draw_key_actions(
            ctx.rng,
            allowed,
            extra,
            navigation,
            before=steps[-1].action if steps and not given else None,
            after=given[0].action if given else None,
            navigation_last=self._goal_about_navigation(kb),
        )
        keys: list[KeyAction] = [KeyAction(a) for a in drawn]
        keys.extend(given)
        for k in keys[start:]:
            step = sample_action(
                ctx.sampler,
                kb,
                k.action,
                dict(k.given),
                relevant,
                self.init,
                self.config.bbox_inflation,
                reuse_positions,
                self.config.reuse_learned_position,
                self.entities,
                self.config.goal_position_bias,
                obstacle_bias,
            )
            if step is None:
                return None
            if k.continuous:
                step = Step(step.action, step.args, tuple(k.continuous))  # type: ignore[arg-type]
            steps.append(step)
        return steps

    def _goal_about_navigation(self, kb: KnowledgeBase) -> bool:
        """True if a goal literal's predicate is one a navigation action changes (once per
        domain: it is asked for every sample)."""
        if kb.domain not in self._navigation_goal:
            nav = self.vocabulary.navigation_actions(kb.domain)
            changed = {
                e.atom.predicate for a in kb.domain.actions if a.name in nav for e in a.effects
            }
            self._navigation_goal[kb.domain] = any(
                g.atom.predicate in changed for g in self.ctx.goal
            )
        return self._navigation_goal[kb.domain]

    def _signature(self, state: frozenset[Atom], observed: Sequence[str]) -> frozenset[Atom]:
        """What of `state` tells two states apart for prefix reuse: atoms of the discovery
        predicates (all but the volatile ones if none are set) over the `observed` objects."""
        preds = set(self.discovery_predicates) or {
            p.name for p in self.ctx.kb.domain.predicates
        } - set(self.vocabulary.volatile_predicates)
        seen = set(observed)
        return frozenset(a for a in state if a.predicate in preds and seen.issuperset(a.args))

    def _note_prefixes(
        self,
        store: dict[frozenset[Atom], tuple[Step, ...]],
        start: frozenset[Atom],
        reached: list[Reached],
        observed: Sequence[str],
    ) -> None:
        """Keep in `store` the key actions of each state in `reached` whose signature (over the
        `observed` objects) differs from `start` and is new to it. After: `reached` is empty."""
        for keys, state in reached:
            sig = self._signature(state, observed)
            if sig != start and sig not in store:
                store[sig] = keys
        reached.clear()

    def _sampling_loop(
        self,
        phase: str,
        budget: float,
        given: Sequence[KeyAction],
        l_min: int,
        l_max: int,
        strategy: LengthStrategy,
        kb: KnowledgeBase,
        relevant: Sequence[str],
        mode: str,
        reuse_positions: Mapping[str, Sequence[str]] | None = None,
        obstacle_bias: float = 0.0,
        learned_keys: bool = False,
        may_yield: bool = True,
    ) -> ExplorationResult | None:
        """Algorithm 1's loop for one phase. It ends on an accepted extension, when its budget
        is spent, when every length is exhausted or the phase is stuck, and (with `may_yield`)
        when `unproductive_samples` samples or `unproductive_share` of the budget gave nothing
        to execute."""
        ctx, cfg = self.ctx, self.config
        budget = min(budget, ctx.time_left())
        ctx.phase = phase
        t_start = ctx.clock.elapsed()
        lengths = list(range(max(l_min, len(given), 1), max(l_max, len(given), 1) + 1))
        exhausted: set[int] = set()
        duplicate_runs: Counter[int] = Counter()
        repeated_failures = 0
        counters: Counter[str] = Counter()
        n = 0
        ctx.emit("phase_started", phase=phase, budget_s=round(budget, 2), relevant=list(relevant))
        # Closed-loop completion observes the phase's relevant objects (and the goal's).
        self.observed = tuple(sorted(set(relevant) | set(self.entities)))
        scope = Scope(self.init, tuple(relevant), self.observed)
        # States reached that differ from the start, and the key actions that reached each
        # first. Without given key actions a sample may continue from any of them (what one key
        # action uncovered, the next builds on), from prefixes of fewer than l_max key actions;
        # with them (kept at the end), a prefix may hold some, so prefixes stay with the length
        # they were reached at and stand in for the first key actions.
        prefixes: dict[int, dict[frozenset[Atom], tuple[Step, ...]]] = {}

        def store_for(length: int) -> dict[frozenset[Atom], tuple[Step, ...]]:
            return prefixes.setdefault(length if given else 0, {})

        start_signature = self._signature(self.init, self.observed)
        self.reached.clear()
        log.info("phase %s: %.1f s, lengths %s, relevant %s", phase, budget, lengths, relevant)
        result: ExplorationResult | None = None
        while ctx.clock.elapsed() - t_start < budget:
            ctx.check_stop()
            if may_yield and not counters["executed"]:
                spent = ctx.clock.elapsed() - t_start
                if (
                    counters["samples"] >= cfg.unproductive_samples
                    or spent >= cfg.unproductive_share * budget
                ):
                    counters["yielded"] += 1
                    ctx.emit("phase_yielded", phase=phase, samples=counters["samples"])
                    log.info(
                        "phase %s: nothing to execute after %d samples; leaving it",
                        phase,
                        counters["samples"],
                    )
                    break
            if (
                may_yield
                and mode in ("generalize", "c2")
                and not counters["goal_reached"]
                and counters["executed"] >= cfg.futile_runs
            ):
                counters["yielded"] += 1
                ctx.emit("phase_yielded", phase=phase, executed=counters["executed"])
                log.info(
                    "phase %s: %d runs, none reached the goal; leaving it",
                    phase,
                    counters["executed"],
                )
                break
            length = self._choose_length(
                strategy, lengths, exhausted, n, ctx.clock.elapsed() - t_start, budget
            )
            if length is None:
                break
            n += 1
            self.iterations += 1
            completion: Completion | None = None
            run: SequenceRun | None = None
            work_kb = kb
            only_duplicates = True
            for _ in range(cfg.max_failed_samples):
                if ctx.clock.elapsed() - t_start >= budget:
                    break
                if (
                    may_yield
                    and not counters["executed"]
                    and counters["samples"] >= cfg.unproductive_samples
                ):
                    break
                ctx.tick(n=n, length=length, **dict(counters))
                counters["samples"] += 1
                with ctx.clock.timed("sampling"):
                    keys = self._sample_keys(
                        kb,
                        length,
                        given,
                        relevant,
                        reuse_positions,
                        obstacle_bias,
                        {
                            s: k
                            for s, k in store_for(length).items()
                            if len(k) < (length if given else max(2, cfg.l_max))
                        },
                        learned_keys,
                    )
                if keys is None:
                    only_duplicates = False
                    counters["no_parameters"] += 1
                    continue
                key = dedup_key(kb, keys)
                if key is not None:
                    if key in self.tried:
                        counters["duplicates"] += 1
                        continue
                    self.tried.add(key)
                only_duplicates = False
                work_kb = ctx.positions.add_to(kb, [a for s in keys for a in s.args])
                with ctx.clock.timed("completion"):
                    got = complete_and_run(
                        ctx, work_kb, keys, scope, redraw=True, reached=self.reached
                    )
                store = store_for(length)
                before = len(store)
                self._note_prefixes(store, start_signature, self.reached, self.observed)
                if (
                    self.prefix_used is not None
                    and len(store) == before
                    and (got is None or not got[1].reached)
                ):
                    self.prefix_dead[self.prefix_used] += 1
                if got is not None:
                    completion, run = got
                    counters["executed"] += 1
                    break
                counters["completion_failed"] += 1
            if completion is None or run is None:
                if only_duplicates:
                    duplicate_runs[length] += 1
                    if duplicate_runs[length] >= cfg.exhausted_after:
                        exhausted.add(length)
                        ctx.emit("length_exhausted", phase=phase, length=length)
                continue
            duplicate_runs[length] = 0
            counters["valid_sequences"] += 1
            if run.failed_at is not None and run.reason == CACHED_FAILURE:
                repeated_failures += 1
                if repeated_failures >= cfg.stuck_after:
                    counters["stuck"] += 1
                    self.stuck_step = completion.steps[run.failed_at]
                    ctx.emit("phase_stuck", phase=phase, step=str(completion.steps[run.failed_at]))
                    log.info("phase %s: every sample fails at one known step; leaving it", phase)
                    break
            else:
                repeated_failures = 0
            work_kb = ctx.positions.add_to(work_kb, completion.positions(work_kb, self.vocabulary))
            if run.failed_at is None:
                counters["plan_success"] += 1
            if n % 10 == 0:
                ctx.emit("iteration", phase=phase, n=n, length=length, **dict(counters))
            if not run.reached:
                continue
            counters["goal_reached"] += 1
            ctx.emit("goal_reached", phase=phase, n=n, sequence=[str(s) for s in completion.steps])
            result = self._succeed(phase, work_kb, completion, run, relevant, mode)
            if result is not None:
                break
            counters["extension_failed"] += 1
        self.phase_log.append(
            {
                "phase": phase,
                "time_s": round(ctx.clock.elapsed() - t_start, 3),
                "iterations": n,
                "success": result is not None,
                **dict(counters),
            }
        )
        ctx.emit("phase_finished", phase=phase, success=result is not None, iterations=n)
        return result

    # --- after success -----------------------------------------------------------------
    def _succeed(
        self,
        phase: str,
        kb: KnowledgeBase,
        completion: Completion,
        run: SequenceRun,
        relevant: Sequence[str],
        mode: str,
    ) -> ExplorationResult | None:
        ctx, cfg = self.ctx, self.config
        if cfg.refine:
            with ctx.clock.timed("refinement"):
                scope = Scope(self.init, tuple(relevant), self.observed)
                completion, run = refine_sequence(ctx, kb, completion, run, scope, self.reached)
        kb = ctx.positions.add_to(kb, completion.positions(kb, self.vocabulary))
        try:
            with ctx.clock.timed("discovery"):
                candidates = (
                    discover_preconditions(ctx, kb, completion, relevant, self.discovery_predicates)
                    if len(completion.main) > 1 or completion.pre
                    else []
                )
        except RuntimeError as exc:
            log.warning("precondition discovery failed: %s", exc)
            return None
        with ctx.clock.timed("extension"):
            # The extension starts from the real KB (not a relaxed one, no temporary positions).
            try:
                if mode == "generalize":
                    ext = _generalize(ctx, ctx.kb, completion)
                else:
                    final = mode == "c1"
                    ext = extend_knowledge(
                        ctx, ctx.kb, completion, candidates, self.observed, create_final=final
                    )
                alternatives: tuple[KnowledgeBase, ...] = ()
                if mode == "c1" and len(completion.keys) > 1:
                    # If the chained meta-actions do not verify (the planner combines a part
                    # with other knowledge where the part's model is too weak), the whole
                    # sequence as one meta-action is tried.
                    whole = _final_extension(ctx, completion, candidates, self.observed, True)
                    if whole is not None and whole != ext.kb:
                        alternatives = (whole,)
                if mode == "c2":
                    ext = self._adapt_failing_action(kb, ext, completion)
                    new = _final_extension(ctx, completion, candidates, self.observed, False)
                    alternatives = (new,) if new is not None else ()
            except (ExtensionRejected, PositionConflict) as exc:
                ctx.counters["extensions_rejected"] += 1
                ctx.emit("extension_rejected", phase=phase, reason=str(exc))
                log.info("phase %s: extension rejected: %s", phase, exc)
                return None
        found = ExplorationResult(
            True,
            ext.kb,
            phase,
            completion.steps,
            ext.new_actions,
            ext.changed_actions,
            self.iterations,
            ctx.clock.elapsed(),
            self.phase_log,
            alternatives,
        )
        if self.accept is None:
            return found
        with ctx.clock.timed("verification"):
            return self.accept(found)

    def _adapt_failing_action(
        self, kb: KnowledgeBase, ext: Extension, completion: Completion
    ) -> Extension:
        """Case C2: give the action that failed in the plan the preconditions it was missing.

        Compares what held before it when it failed with what held before the same action in
        the successful sequence; literals over its own arguments that held only in the
        successful run (or only failed to hold there) become preconditions."""
        ctx = self.ctx
        plan = [Step(s[0], tuple(s[1:])) for s in self.failed_plan]
        failed_run = ctx.run_sequence(kb, plan, stop_at_goal=False)
        if failed_run.failed_at is None:
            return ext
        bad = plan[failed_run.failed_at]
        ctx.run_sequence(kb, plan[: failed_run.failed_at], stop_at_goal=False)
        before_fail = observe_state(ctx.world, kb, self.observed)
        steps = completion.steps
        match = next((i for i, s in enumerate(steps) if s == bad), None)
        if match is None:
            match = next((i for i, s in enumerate(steps) if s.action == bad.action), None)
        if match is None:
            return ext
        ctx.run_sequence(kb, steps[:match], stop_at_goal=False)
        before_ok = observe_state(ctx.world, kb, self.observed)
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
        ctx.emit("preconditions_added", action=bad.action, preconditions=[str(m) for m in missing])
        new_kb = generalize_action(ext.kb, bad, self.vocabulary, ground)
        changed = ext.changed_actions + (
            (bad.action,) if bad.action not in ext.changed_actions else ()
        )
        return Extension(new_kb, ext.new_actions, changed)


def _final_extension(
    ctx: ExplorationContext,
    completion: Completion,
    candidates: Sequence[Candidate],
    observed: Sequence[str],
    whole: bool,
) -> KnowledgeBase | None:
    """The knowledge extended with new meta-actions ending in the goal (`whole`: one for the
    whole sequence), as an alternative candidate; None if the extension is rejected."""
    try:
        return extend_knowledge(
            ctx, ctx.kb, completion, candidates, observed, create_final=True, whole=whole
        ).kb
    except (ExtensionRejected, PositionConflict) as exc:
        log.info("no alternative extension (whole=%s): %s", whole, exc)
        return None


def _generalize(ctx: ExplorationContext, kb: KnowledgeBase, completion: Completion) -> Extension:
    from workers.explore.extension import make_positions_permanent, next_extension_number

    number = next_extension_number(kb)
    kb, steps = make_positions_permanent(ctx.positions, kb, completion.steps, number)
    kb, changed = generalize_sequence(kb, steps, ctx.config.vocabulary)
    return Extension(kb, (), tuple(changed))
