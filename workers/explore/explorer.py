"""Exploration (Algorithm 1): the phases in order, and the sampling loop each of them runs.

Phases run in order while nothing has succeeded and time is left: prepend (case C2 only,
`case_c2`), generalization (skipped when a demonstration is given, as in the paper;
`generalization`), demonstration, then the warm start over relevant entities within 0.1 m and
then 1.0 m of the goal entities. Each phase may use a share of the remaining budget (0.8 for
the first three; the radius phases split what is left). Within a phase (`Explorer.run_phase`),
every iteration picks a sequence length, samples key actions and parameters, completes them
with the planner, executes the result and tests the goal after every action. On success the
sequence is refined, its side effects discovered and the domain extended as the phase's mode
says (`Explorer.succeed`).
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from domains_store.model import Atom, Domain, KnowledgeBase, PositionConflict
from workers import work
from workers.explore import case_c2, generalization
from workers.explore.completion import Completion, Reached, Scope, complete_and_run
from workers.explore.config import ExplorerConfig, LengthStrategy
from workers.explore.context import CACHED_FAILURE, ExplorationContext, SequenceRun
from workers.explore.discovery import Candidate, discover_preconditions
from workers.explore.extension import Extension, ExtensionRejected, extend_c1
from workers.explore.observation import observe_state
from workers.explore.phase import ExplorationResult, GoalReached, KeyAction, Phase, PhaseEnd
from workers.explore.refinement import cut_at_goal, refine_sequence
from workers.explore.sampling import (
    dedup_key,
    draw_key_actions,
    has_bindings,
    relevant_objects,
    sample_action,
)
from workers.explore.step import Step
from workers.explore.verification import goal_entities

log = logging.getLogger(__name__)

#: key actions that reached a state, by what of that state tells it from others
Prefixes = dict[frozenset[Atom], tuple[Step, ...]]


@dataclass
class _Loop:
    """What one phase's sampling loop keeps between its iterations (`Explorer.run_phase` owns
    it; nothing else sees it)."""

    phase: Phase
    #: what completion works from: the observed start, the relevant and the observed objects
    scope: Scope
    #: the phase's budget, cut to what the run had left when the phase started
    budget_s: float
    t_start: float
    #: the sequence lengths the phase may draw
    lengths: list[int]
    #: the signature of the start state (a prefix that leads back to it is not kept)
    start: frozenset[Atom]
    counters: Counter[str] = field(default_factory=Counter)
    n: int = 0
    #: lengths whose samples were only duplicates `exhausted_after` iterations in a row
    exhausted: set[int] = field(default_factory=set)
    duplicate_runs: Counter[int] = field(default_factory=Counter)
    #: executed samples in a row that ended at a prefix that failed before
    repeated_failures: int = 0
    #: states reached that differ from the start, and the key actions that reached each
    #: first. Without given key actions a sample may continue from any of them (what one key
    #: action uncovered, the next builds on), from prefixes of fewer than l_max key actions;
    #: with them (kept at the end), a prefix may hold some, so prefixes stay with the length
    #: they were reached at and stand in for the first key actions.
    prefixes: dict[int, Prefixes] = field(default_factory=dict)
    #: the key boundaries completion reached since the loop last took them
    reached: list[Reached] = field(default_factory=list)
    #: the step every sample came to fail at, if the phase ended stuck
    stuck_at: Step | None = None

    def store(self, length: int) -> Prefixes:
        """The prefixes of samples of `length` key actions."""
        return self.prefixes.setdefault(length if self.phase.given else 0, {})


@dataclass(frozen=True)
class _Executed:
    """A sample that was completed and executed, and the knowledge it ran with (the phase's
    plus the positions its key actions were drawn with)."""

    completion: Completion
    run: SequenceRun
    kb: KnowledgeBase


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
        self.demonstration = tuple(demonstration)
        self.failed_plan = tuple(failed_plan)
        #: samples without sampled values already drawn (in any phase)
        self.tried: set[tuple[object, ...]] = set()
        self.iterations = 0
        self.phase_log: list[dict[str, object]] = []
        self.entities = goal_entities(ctx.goal)
        #: the prefix (by signature) the last sample started from, and per prefix how many
        #: samples started from it reached neither the goal nor a new state
        self.prefix_used: frozenset[Atom] | None = None
        self.prefix_dead: Counter[frozenset[Atom]] = Counter()
        self._allowed: dict[tuple[KnowledgeBase, tuple[str, ...], bool], tuple[str, ...]] = {}
        self._navigation_goal: dict[Domain, bool] = {}

    @property
    def config(self) -> ExplorerConfig:
        return self.ctx.config

    # --- the outer loop ----------------------------------------------------------------
    def run(self) -> ExplorationResult:
        """The phases in order until one finds what is kept or the budget is spent. Before:
        the world has `ctx.initial_state` saved. After: the world is in it."""
        ctx, cfg = self.ctx, self.config
        ctx.world.restore(ctx.initial_state)
        measure_objects = self.relevant(ctx.kb, cfg.measure_radius)
        self.init = observe_state(ctx.world, ctx.kb, measure_objects)
        ctx.progress.emit("exploration_started", goal=[str(g) for g in ctx.goal])
        result: ExplorationResult | None = None
        if self.failed_plan and ctx.time_left() > 0:
            prepend = case_c2.prepend_phase(
                self, self.failed_plan, cfg.time_proportion_prepend * ctx.time_left()
            )
            result = self.run_phase(prepend).result if prepend is not None else None
        if result is None and not self.demonstration and ctx.time_left() > 0:
            budget = cfg.time_proportion_generalize * ctx.time_left()
            result = generalization.explore(self, budget)
        if result is None and self.demonstration and ctx.time_left() > 0:
            demo = self._demo_phase(cfg.time_proportion_demo * ctx.time_left())
            result = self.run_phase(demo).result
        radii = list(cfg.radii)
        for i, radius in enumerate(radii):
            if result is not None or ctx.time_left() <= 0:
                break
            share = ctx.time_left() / (len(radii) - i)
            last = i == len(radii) - 1
            result = self.run_phase(self._radius_phase(radius, share, last)).result
        ctx.world.restore(ctx.initial_state)
        if result is None:
            ctx.progress.emit("exploration_finished", success=False)
            return ExplorationResult(
                False,
                ctx.kb,
                iterations=self.iterations,
                time_s=ctx.clock.elapsed(),
                phases=self.phase_log,
            )
        ctx.progress.emit(
            "exploration_finished",
            success=True,
            phase=result.phase,
            new_actions=list(result.new_actions),
        )
        return result

    # --- what phases ask of the explorer (see phase.PhaseHost) --------------------------
    def relevant(self, kb: KnowledgeBase, radius: float) -> tuple[str, ...]:
        """The goal entities and the objects of `kb` within `radius` of them initially."""
        ctx = self.ctx
        return relevant_objects(ctx.world, ctx.initial_state, kb, self.entities, radius)

    def count_iteration(self) -> None:
        self.iterations += 1

    def log_phase(self, summary: dict[str, object]) -> None:
        self.phase_log.append(summary)

    def scope(self, phase: Phase) -> Scope:
        """What `phase`'s completions work from: the observed initial state, its relevant
        objects, and those and the goal's as the objects observed."""
        observed = tuple(sorted(set(phase.relevant) | set(self.entities)))
        return Scope(self.init, phase.relevant, observed)

    # --- the phases of case C1 ---------------------------------------------------------
    def _radius_phase(self, radius: float, budget: float, last: bool) -> Phase:
        """The warm start over the objects within `radius` of the goal's; the last such phase
        spends its budget (it does not yield)."""
        cfg = self.config
        return Phase(
            f"radius-{radius:g}",
            budget,
            self.ctx.kb,
            self.relevant(self.ctx.kb, radius),
            "c1",
            lengths=(cfg.l_min, cfg.l_max),
            strategy=cfg.strategy,
            may_yield=not last,
        )

    def _demo_phase(self, budget: float) -> Phase:
        """The demonstration's key actions, in order, as every sample."""
        n = len(self.demonstration)
        kb = self.ctx.kb
        relevant = self.relevant(kb, max(self.config.radii))
        return Phase("demonstration", budget, kb, relevant, "c1", self.demonstration, (n, n))

    # --- key actions -------------------------------------------------------------------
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
                and has_bindings(kb, a.name, relevant, self.init, self.config.vocabulary)
            )
        return self._allowed[key]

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
        self, phase: Phase, length: int, prefixes: Mapping[frozenset[Atom], tuple[Step, ...]]
    ) -> list[Step] | None:
        """Key actions for one sample of `phase`: `length - len(phase.given)` drawn ones, then
        the given ones. With `config.prefix_reuse` the sample may start from one of `prefixes`
        (key actions that reached a new state): without given key actions, all `length` drawn
        ones follow it (the length counts what is drawn from that state on); with them, it
        stands in for the first ones. None if some key action has no binding or position.
        After: `prefix_used` is the prefix's signature (None if none was taken)."""
        ctx, cfg = self.ctx, self.config
        kb, given = phase.kb, phase.given
        allowed = self._allowed_actions(kb, phase.relevant, phase.learned_keys)
        extra = max(0, length - len(given))
        if extra and not allowed:
            return None
        steps: list[Step] = []
        start = 0
        self.prefix_used = None
        if prefixes and ctx.rng.random() < cfg.prefix_reuse:
            sigs = list(prefixes)
            weights = [1.0 / (1 + self.prefix_dead.get(sig, 0)) for sig in sigs]
            sig = ctx.rng.choices(sigs, weights)[0]
            self.prefix_used = sig
            prefix = prefixes[sig]
            steps.extend(prefix)
            start = len(prefix) if given else 0
        navigation = cfg.vocabulary.navigation_actions(kb.domain)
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
                phase.relevant,
                self.init,
                cfg.bbox_inflation,
                phase.reuse_positions,
                cfg.reuse_learned_position,
                self.entities,
                cfg.goal_position_bias,
                phase.obstacle_bias,
                cfg.goal_object_bias,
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
            nav = self.config.vocabulary.navigation_actions(kb.domain)
            changed = {p for a in kb.domain.actions if a.name in nav for p in a.changed_predicates}
            self._navigation_goal[kb.domain] = any(
                g.atom.predicate in changed for g in self.ctx.goal
            )
        return self._navigation_goal[kb.domain]

    def _signature(self, state: frozenset[Atom], observed: Sequence[str]) -> frozenset[Atom]:
        """What of `state` tells two states apart for prefix reuse: atoms of the discovery
        predicates (all but the volatile ones if none are set) over the `observed` objects."""
        preds = set(self.config.vocabulary.discovery_predicates) or {
            p.name for p in self.ctx.kb.domain.predicates
        } - set(self.config.vocabulary.volatile_predicates)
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

    # --- the sampling loop -------------------------------------------------------------
    def run_phase(self, phase: Phase) -> PhaseEnd:
        """Algorithm 1's loop for one phase. It ends on an accepted extension, when its budget
        is spent, when every length is exhausted or the phase is stuck, and (if it may yield)
        when `unproductive_samples` samples or `unproductive_share` of the budget gave nothing
        to execute, or (generalization, C2) `futile_runs` executed samples none of which
        reached the goal.

        Before: `init` is the observed initial state. After: the phase's summary is the last
        entry of `phase_log`; the world is where the last run left it."""
        loop = self._start(phase)
        result: ExplorationResult | None = None
        while self._elapsed(loop) < loop.budget_s:
            self.ctx.progress.check_stop()
            if self._yields(loop):
                break
            length = self._choose_length(
                phase.strategy,
                loop.lengths,
                loop.exhausted,
                loop.n,
                self._elapsed(loop),
                loop.budget_s,
            )
            if length is None:
                break
            loop.n += 1
            self.iterations += 1
            executed = self._sample_until_executed(loop, length)
            if executed is None:
                continue
            if self._stuck(loop, executed):
                break
            result = self._judge(loop, length, executed)
            if result is not None:
                break
        self._finish(loop, result)
        return PhaseEnd(result, loop.stuck_at)

    def _start(self, phase: Phase) -> _Loop:
        """The loop state of `phase` as it starts (its budget cut to the time left), announced
        by a `phase_started` event."""
        ctx = self.ctx
        budget = min(phase.budget_s, ctx.time_left())
        ctx.progress.phase = phase.name
        t_start = ctx.clock.elapsed()
        n_given = len(phase.given)
        l_min, l_max = phase.lengths
        lengths = list(range(max(l_min, n_given, 1), max(l_max, n_given, 1) + 1))
        ctx.progress.emit(
            "phase_started",
            phase=phase.name,
            budget_s=round(budget, 2),
            relevant=list(phase.relevant),
        )
        scope = self.scope(phase)
        start = self._signature(self.init, scope.observed)
        log.info(
            "phase %s: %.1f s, lengths %s, relevant %s", phase.name, budget, lengths, phase.relevant
        )
        return _Loop(phase, scope, budget, t_start, lengths, start)

    def _elapsed(self, loop: _Loop) -> float:
        """Seconds since `loop`'s phase started."""
        return self.ctx.clock.elapsed() - loop.t_start

    def _yields(self, loop: _Loop) -> bool:
        """True if the phase gives way to the next (see `run_phase`); then the yield is counted
        and announced."""
        if not loop.phase.may_yield:
            return False
        ctx, cfg, counters, name = self.ctx, self.config, loop.counters, loop.phase.name
        spent = self._elapsed(loop)
        if not counters["executed"] and (
            counters["samples"] >= cfg.unproductive_samples
            or spent >= cfg.unproductive_share * loop.budget_s
        ):
            counters["yielded"] += 1
            ctx.progress.emit("phase_yielded", phase=name, samples=counters["samples"])
            log.info(
                "phase %s: nothing to execute after %d samples; leaving it",
                name,
                counters["samples"],
            )
            return True
        if (
            loop.phase.mode in ("generalize", "c2")
            and not counters["goal_reached"]
            and counters["executed"] >= cfg.futile_runs
        ):
            counters["yielded"] += 1
            ctx.progress.emit("phase_yielded", phase=name, executed=counters["executed"])
            log.info(
                "phase %s: %d runs, none reached the goal; leaving it", name, counters["executed"]
            )
            return True
        return False

    def _sample_until_executed(self, loop: _Loop, length: int) -> _Executed | None:
        """Up to `max_failed_samples` samples of `length` key actions until one is completed
        and executed (while the phase has budget, and, if it may yield, something to execute).

        After: the phase's counters count every sample, duplicate and failed completion; an
        executed sample resets the length's run of duplicates; an iteration whose samples were
        all duplicates lengthens it, `exhausted_after` of them exhaust the length."""
        ctx, cfg, phase, counters = self.ctx, self.config, loop.phase, loop.counters
        only_duplicates = True
        for _ in range(cfg.max_failed_samples):
            if self._elapsed(loop) >= loop.budget_s:
                break
            unproductive = counters["samples"] >= cfg.unproductive_samples
            if phase.may_yield and not counters["executed"] and unproductive:
                break
            ctx.progress.tick(n=loop.n, length=length, **dict(counters))
            counters["samples"] += 1
            work.charge("sample")
            limit = length if phase.given else max(2, cfg.l_max)
            usable = {s: k for s, k in loop.store(length).items() if len(k) < limit}
            with ctx.clock.timed("sampling"):
                keys = self._sample_keys(phase, length, usable)
            if keys is None:
                only_duplicates = False
                counters["no_parameters"] += 1
                continue
            key = dedup_key(phase.kb, keys)
            if key is not None:
                if key in self.tried:
                    counters["duplicates"] += 1
                    continue
                self.tried.add(key)
            only_duplicates = False
            executed = self._complete(loop, length, keys)
            if executed is not None:
                counters["executed"] += 1
                loop.duplicate_runs[length] = 0
                counters["valid_sequences"] += 1
                return executed
            counters["completion_failed"] += 1
        if only_duplicates:
            loop.duplicate_runs[length] += 1
            if loop.duplicate_runs[length] >= cfg.exhausted_after:
                loop.exhausted.add(length)
                ctx.progress.emit("length_exhausted", phase=phase.name, length=length)
        return None

    def _complete(self, loop: _Loop, length: int, keys: list[Step]) -> _Executed | None:
        """`keys` completed and executed (None if some fill could not be planned). After: the
        prefixes the completion reached are in the length's store; the prefix the sample
        started from counts as dead if it led to no new state and not to the goal."""
        ctx = self.ctx
        work_kb = ctx.positions.add_to(loop.phase.kb, [a for s in keys for a in s.args])
        with ctx.clock.timed("completion"):
            got = complete_and_run(
                ctx, work_kb, keys, loop.scope, redraw=True, reached=loop.reached
            )
        store = loop.store(length)
        before = len(store)
        self._note_prefixes(store, loop.start, loop.reached, loop.scope.observed)
        if (
            self.prefix_used is not None
            and len(store) == before
            and (got is None or not got[1].reached)
        ):
            self.prefix_dead[self.prefix_used] += 1
        return None if got is None else _Executed(got[0], got[1], work_kb)

    def _stuck(self, loop: _Loop, executed: _Executed) -> bool:
        """True if `stuck_after` executed samples in a row ended at a prefix that failed
        before: the phase is stuck at that step (kept in `loop.stuck_at`, counted, announced)."""
        run = executed.run
        if run.failed_at is None or run.reason != CACHED_FAILURE:
            loop.repeated_failures = 0
            return False
        loop.repeated_failures += 1
        if loop.repeated_failures < self.config.stuck_after:
            return False
        name = loop.phase.name
        loop.counters["stuck"] += 1
        loop.stuck_at = executed.completion.steps[run.failed_at]
        self.ctx.progress.emit("phase_stuck", phase=name, step=str(loop.stuck_at))
        log.info("phase %s: every sample fails at one known step; leaving it", name)
        return True

    def _judge(self, loop: _Loop, length: int, executed: _Executed) -> ExplorationResult | None:
        """What an executed sample gives: if it reached the goal, the extension made from it
        and accepted (see `succeed`), else None. After: the counters count whether the plan ran
        through, the goal was reached and the extension failed; every tenth iteration sends an
        `iteration` event."""
        ctx, counters, name = self.ctx, loop.counters, loop.phase.name
        completion, run = executed.completion, executed.run
        kb = ctx.positions.add_to(
            executed.kb, completion.positions(executed.kb, self.config.vocabulary)
        )
        if run.failed_at is None:
            counters["plan_success"] += 1
        if loop.n % 10 == 0:
            ctx.progress.emit("iteration", phase=name, n=loop.n, length=length, **dict(counters))
        if not run.reached:
            return None
        counters["goal_reached"] += 1
        ctx.progress.emit(
            "goal_reached", phase=name, n=loop.n, sequence=[str(s) for s in completion.steps]
        )
        result = self.succeed(GoalReached(loop.phase, kb, completion, run), loop.reached)
        if result is None:
            counters["extension_failed"] += 1
        return result

    def _finish(self, loop: _Loop, result: ExplorationResult | None) -> None:
        """Log the phase's summary and announce its end."""
        name = loop.phase.name
        self.phase_log.append(
            {
                "phase": name,
                "time_s": round(self._elapsed(loop), 3),
                "iterations": loop.n,
                "success": result is not None,
                **dict(loop.counters),
            }
        )
        self.ctx.progress.emit(
            "phase_finished", phase=name, success=result is not None, iterations=loop.n
        )

    # --- after success -----------------------------------------------------------------
    def succeed(self, hit: GoalReached, reached: list[Reached]) -> ExplorationResult | None:
        """From `hit`, a sequence that reached the goal in `hit.phase` (run with `hit.kb`):
        refine it (refinement's trials report the key boundaries they reach to `reached`),
        discover its side effects over the phase's relevant objects and extend `ctx.kb` as the
        phase's mode says. The result if `accept` keeps it (or there is no `accept`); None if
        discovery failed, the extension was rejected or `accept` rejected it."""
        ctx, cfg = self.ctx, self.config
        phase, kb, completion, run = hit.phase, hit.kb, hit.completion, hit.run
        scope = self.scope(phase)
        if cfg.refine:
            with ctx.clock.timed("refinement"):
                completion, run = refine_sequence(ctx, kb, completion, run, scope, reached)
        else:
            completion, run = cut_at_goal(completion, run)
        kb = ctx.positions.add_to(kb, completion.positions(kb, cfg.vocabulary))
        try:
            with ctx.clock.timed("discovery"):
                candidates = (
                    discover_preconditions(
                        ctx, kb, completion, phase.relevant, cfg.vocabulary.discovery_predicates
                    )
                    if len(completion.main) > 1 or completion.pre
                    else []
                )
        except RuntimeError as exc:
            log.warning("precondition discovery failed: %s", exc)
            return None
        with ctx.clock.timed("extension"):
            try:
                ext, alternatives = self._extend(phase, kb, completion, candidates, scope.observed)
            except (ExtensionRejected, PositionConflict) as exc:
                ctx.counters["extensions_rejected"] += 1
                ctx.progress.emit("extension_rejected", phase=phase.name, reason=str(exc))
                log.info("phase %s: extension rejected: %s", phase.name, exc)
                return None
        found = ExplorationResult(
            True,
            ext.kb,
            phase.name,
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

    def _extend(
        self,
        phase: Phase,
        kb: KnowledgeBase,
        completion: Completion,
        candidates: Sequence[Candidate],
        observed: Sequence[str],
    ) -> tuple[Extension, tuple[KnowledgeBase, ...]]:
        """The extension of `ctx.kb` (the real knowledge: not a relaxed one, no temporary
        positions) that `phase`'s mode makes from the sequence, and its alternatives."""
        ctx = self.ctx
        if phase.mode == "generalize":
            return generalization.extension(ctx, completion), ()
        if phase.mode == "c2":
            return case_c2.extension(ctx, kb, completion, candidates, observed, self.failed_plan)
        return extend_c1(ctx, completion, candidates, observed)
