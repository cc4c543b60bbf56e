"""Knowledge you can trust, on the physics-free pantry: verified extensions, records of solved
goals that every later extension must keep solving, repairs, and phases that yield."""

from __future__ import annotations

from dataclasses import replace

import pytest

from domains_store import parse_literals
from domains_store.model import GoalRecord, KnowledgeBase
from scenarios.vocabulary import DEFAULT_VOCABULARY
from workers.explore.api import GoalRequest, keep_both, run_goal
from workers.explore.config import ExplorerConfig
from workers.explore.verification import Verifier, WorldPool, verify_extension
from workers.planning import make_planner
from workers.worlds import open_scene


def _goal(text: str) -> tuple:  # type: ignore[type-arg]
    return tuple(parse_literals(text))


@pytest.fixture(scope="module")
def planner():  # type: ignore[no-untyped-def]
    p = make_planner()
    yield p
    p.close()


@pytest.fixture()
def pantry():  # type: ignore[no-untyped-def]
    world, kb = open_scene("pantry")
    yield world, kb
    world.close()


def test_a_learned_goal_is_verified_recorded_and_rechecked(pantry, planner) -> None:  # type: ignore[no-untyped-def]
    world, kb = pantry
    first = run_goal(kb, world, GoalRequest(_goal("(inside container1 cube1)"), budget_s=30))
    assert first.status == "learned", first.message
    assert first.checks and first.checks[0]["ok"] and first.checks[0]["how"] == "executed"
    assert [g.goal_text for g in first.kb.goals] == ["(inside container1 cube1)"]
    events: list[dict[str, object]] = []
    second = run_goal(
        first.kb,
        world,
        GoalRequest(_goal("(inside container2 duck)"), budget_s=30),
        on_event=events.append,
    )
    assert second.status == "learned", second.message
    checked = [e["goal"] for e in events if e["type"] == "verification"]
    assert "(inside container1 cube1)" in checked, "the earlier goal was re-checked"
    assert {g.goal_text for g in second.kb.goals} == {
        "(inside container1 cube1)",
        "(inside container2 duck)",
    }
    # nothing forgotten: both are reached by planning alone now
    for text in ("(inside container1 cube1)", "(inside container2 duck)"):
        again = run_goal(second.kb, world, GoalRequest(_goal(text), budget_s=5))
        assert again.status == "solved_by_planning", again.message


def test_solved_by_planning_is_recorded_as_planned(pantry) -> None:  # type: ignore[no-untyped-def]
    world, kb = pantry
    out = run_goal(kb, world, GoalRequest(_goal("(holding cube1)"), budget_s=5))
    assert out.status == "solved_by_planning"
    assert out.kb.goals == (GoalRecord(_goal("(holding cube1)"), "", "planned"),)


def test_an_extension_that_breaks_a_recorded_goal_is_not_kept(pantry, planner) -> None:  # type: ignore[no-untyped-def]
    world, kb = pantry
    learned = run_goal(kb, world, GoalRequest(_goal("(inside container1 cube1)"), budget_s=30))
    base = learned.kb
    record = base.goals[0]
    # A candidate in which the learned put-in no longer puts anything in: it reaches a goal
    # that needs no put-in, but forgets the recorded one.
    meta = base.domain.meta_actions[0]
    broken_action = replace(meta.action, effects=meta.action.effects[1:])
    broken = replace(base, domain=base.domain.with_meta_action(replace(meta, action=broken_action)))
    verifier = Verifier(WorldPool(), planner)
    verifier.pool.register("", world, world.save(), None)
    decision = verify_extension(
        verifier, base, [broken], GoalRecord(_goal("(holding duck)")), [record]
    )
    assert decision.kb is None, "the recorded goal fails with the candidate"
    assert [c.ok for c in decision.checks] == [True, False]
    assert decision.first_failure == decision.checks[1]
    # with two rejected candidates, why the first (what was found) failed is what is said
    handless = replace(
        base,
        domain=replace(
            base.domain, actions=tuple(a for a in base.domain.actions if a.name != "grasp")
        ),
    )
    decision = verify_extension(
        verifier, base, [broken, handless], GoalRecord(_goal("(holding duck)")), [record]
    )
    assert decision.kb is None
    assert [c.goal for c in decision.checks] == ["(holding duck)"], "the last: no grasp"
    assert decision.first_failure is not None
    assert decision.first_failure.goal == str(record), "the first: the recorded goal"
    # repaired by keeping the old definition beside the new one, it is kept
    repaired = keep_both(base, broken, [meta.name])
    assert repaired.domain.meta_action(meta.name) == meta
    assert repaired.domain.has_action(f"{meta.name}-v2")
    decision = verify_extension(
        verifier, base, [broken, repaired], GoalRecord(_goal("(holding duck)")), [record]
    )
    assert decision.kb is repaired and decision.repaired
    # a repair hook gets the broken candidate and the goal it broke; its repair is kept
    seen: list[tuple[KnowledgeBase, GoalRecord]] = []

    def repair(candidate: KnowledgeBase, goal: GoalRecord) -> KnowledgeBase | None:
        seen.append((candidate, goal))
        return repaired

    decision = verify_extension(
        verifier, base, [broken], GoalRecord(_goal("(holding duck)")), [record], repair=repair
    )
    assert seen == [(broken, record)]
    assert decision.kb is repaired and decision.repaired and decision.index == 0
    # a repair that does not help is tried at most max_repairs times
    seen.clear()
    decision = verify_extension(
        verifier,
        base,
        [broken],
        GoalRecord(_goal("(holding duck)")),
        [record],
        repair=lambda c, g: seen.append((c, g)) or broken,  # type: ignore[func-returns-value]
        max_repairs=2,
    )
    assert decision.kb is None and len(seen) == 2


def test_a_record_the_old_knowledge_fails_too_is_dropped_not_blocking(pantry) -> None:  # type: ignore[no-untyped-def]
    world, kb = pantry
    impossible = GoalRecord(_goal("(and (holding cube2) (holding duck))"))
    events: list[dict[str, object]] = []
    out = run_goal(
        kb,
        world,
        GoalRequest(_goal("(inside container1 cube1)"), budget_s=30),
        protect=[impossible],
        on_event=events.append,
    )
    assert out.status == "learned", out.message
    assert impossible.key not in out.kb.goal_index
    assert any(e["type"] == "record_dropped" for e in events)


def test_no_verified_extension_means_not_learned_and_the_knowledge_unchanged(pantry) -> None:  # type: ignore[no-untyped-def]
    world, kb = pantry
    request = GoalRequest(_goal("(inside container1 cube1)"), budget_s=3)
    # a verifier whose worlds cannot be opened verifies nothing: every candidate is rejected
    verifier = Verifier(WorldPool(), make_planner())
    out = run_goal(
        kb,
        world,
        request,
        verifier=verifier,
        protect=[GoalRecord(_goal("(holding lid2)"), "elsewhere")],
    )
    assert out.status == "not_learned" and not out.success
    assert out.reached, "the goal was reached in exploration, but nothing could be kept"
    assert out.kb == kb
    assert out.metrics.get("candidates_rejected", 0) >= 1
    verifier.planner.close()


def test_a_phase_that_finds_nothing_to_execute_yields_and_is_never_silent(pantry, planner) -> None:  # type: ignore[no-untyped-def]
    import random

    from workers.explore.context import ExplorationContext
    from workers.explore.explorer import Explorer
    from workers.explore.observation import observe_state
    from workers.explore.phase import Phase

    world, kb = pantry
    goal = _goal("(inside container1 cube1)")
    # every skill deny-listed: no sample ever has anything to execute
    cfg = ExplorerConfig(
        denylist=tuple(a.name for a in kb.domain.actions),
        unproductive_samples=30,
        unproductive_share=1.0,
        event_interval_s=0.0,
        vocabulary=DEFAULT_VOCABULARY,
    )
    events: list[dict[str, object]] = []

    def explorer() -> Explorer:
        ctx = ExplorationContext(
            kb, world, planner, goal, random.Random(0), world.save(), replace(cfg, budget_s=30.0),
            on_event=events.append,
        )  # fmt: skip
        e = Explorer(ctx)
        e.init = observe_state(world, kb, ())
        return e

    e = explorer()
    found = e.run_phase(Phase("test", 30.0, kb, (), "c1")).result
    assert found is None
    log = e.phase_log[-1]
    assert log["yielded"] == 1 and log["samples"] == 30 and not log.get("executed")
    assert log["time_s"] < 30.0
    ticks = [ev for ev in events if ev["type"] == "iteration" and ev["phase"] == "test"]
    assert len(ticks) >= 29, "every sample reported (event_interval_s=0)"
    assert any(ev["type"] == "phase_yielded" for ev in events)
    # the last phase never yields: it spends its budget
    events.clear()
    e = explorer()
    e.run_phase(Phase("last", 0.3, kb, (), "c1", may_yield=False))
    assert "yielded" not in e.phase_log[-1] and e.phase_log[-1]["samples"] > 30


def test_knowledge_base_on_other_scene_objects_keeps_learned_positions() -> None:
    from domains_store.model import Domain, Position, TypeDef

    domain = Domain("d", types=(TypeDef("position"), TypeDef("item")))
    kb = KnowledgeBase(domain, (("cube", ("item", "item-cube-1")),)).with_position(
        Position("pos-1-1", (0.0, 0.0, 0.0))
    )
    kb = kb.with_object_types("pos-1-1", ["position"])
    scene = KnowledgeBase(domain, (("cube", ("item",)), ("duck", ("item",))))
    moved = kb.on_scene_objects(scene)
    assert moved.object_types["cube"] == ("item", "item-cube-1")
    assert "duck" in moved.object_types and "pos-1-1" in moved.object_types


def _extension_context(pantry, goal: str):  # type: ignore[no-untyped-def]
    """An exploration context for `goal` in the pantry, and every object as observed."""
    import random

    from workers.explore.context import ExplorationContext

    world, kb = pantry
    cfg = ExplorerConfig(budget_s=10.0, vocabulary=DEFAULT_VOCABULARY)
    ctx = ExplorationContext(
        kb, world, make_planner(), _goal(goal), random.Random(0), world.save(), cfg
    )
    return ctx, tuple(o for o, _ in kb.objects)


def test_the_whole_sequence_as_one_meta_action_is_the_c1_alternative(pantry) -> None:  # type: ignore[no-untyped-def]
    from domains_store.model import Atom, Literal
    from workers.explore.completion import Completion
    from workers.explore.discovery import Candidate
    from workers.explore.extension import extend_knowledge
    from workers.explore.step import Step

    kb = pantry[1]
    ctx, observed = _extension_context(pantry, "(inside container1 cube1)")
    main = (
        Step("open-lid", ("lid1", "container1")),
        Step("place", ("lid1",)),
        Step("grasp", ("cube1",)),
        Step("put-in", ("cube1", "container1")),
    )
    completion = Completion((), main, (0, 3))
    # a side effect of the first key action splits the chained extension in two
    side = [Candidate(0, Literal(Atom("closed", ("container1",)), False))]
    chained = extend_knowledge(ctx, kb, completion, side, observed, create_final=True)
    assert len(chained.new_actions) == 2
    whole = extend_knowledge(ctx, kb, completion, side, observed, create_final=True, whole=True)
    assert len(whole.new_actions) == 1
    meta = whole.kb.domain.meta_action(whole.new_actions[0])
    assert meta is not None
    assert [s.action for s in meta.steps] == ["open-lid", "place", "grasp", "put-in"]
    pre = {str(p) for p in meta.action.preconditions}
    assert pre == {"(hand-empty)", "(covering ?lid1 ?container1)", "(on-shelf ?cube1)"}
    assert "(inside ?container1 ?cube1)" in {str(e) for e in meta.action.effects}


def test_a_recorded_plan_seen_to_succeed_is_not_executed_again(pantry) -> None:  # type: ignore[no-untyped-def]
    from domains_store.serialize import dumps, loads

    world, kb = pantry
    first = run_goal(kb, world, GoalRequest(_goal("(inside container1 cube1)"), budget_s=30))
    assert first.status == "learned", first.message
    record = first.kb.goals[0]
    assert record.verified, "the record carries the digest of the plan that verified it"
    assert loads(dumps(first.kb)).goals[0] == record
    # another verifier (another job, another process) plans the same: no execution
    planner = make_planner()
    try:
        verifier = Verifier(WorldPool(), planner)
        verifier.pool.register("", world, world.save(), None)
        check = verifier.check(first.kb, record)
        assert (check.ok, check.how, verifier.executions) == (True, "cached", 0)
        # a digest of something else (the plan or what it depends on changed): executed
        check = verifier.check(first.kb, replace(record, verified="0" * 32))
        assert (check.ok, check.how, verifier.executions) == (True, "executed", 1)
        assert verifier.check(first.kb, record, fresh=True).how == "executed"
    finally:
        planner.close()
    with pytest.raises(ValueError, match="hex digest"):
        replace(record, verified="not hex")


def test_a_net_effect_execution_does_not_show_is_dropped_and_the_rest_kept(pantry, planner) -> None:  # type: ignore[no-untyped-def]
    from domains_store.model import Atom, Literal

    world, kb = pantry
    goal = GoalRecord(_goal("(inside container1 cube1)"))
    learned = run_goal(kb, world, GoalRequest(goal.goal, budget_s=30))
    assert learned.status == "learned", learned.message
    meta = learned.kb.domain.meta_actions[0]
    item = next(e.atom.args[1] for e in meta.action.effects if e.atom.predicate == "inside")
    # a claimed effect the world never shows: the item is on the shelf after it was put in
    claim = Literal(Atom("on-shelf", (item,)), True)
    overclaiming = replace(meta, action=replace(meta.action, effects=(*meta.action.effects, claim)))
    candidate = replace(
        learned.kb, domain=learned.kb.domain.with_meta_action(overclaiming), goals=()
    )
    verifier = Verifier(WorldPool(), planner)
    verifier.pool.register("", world, world.save(), None)
    decision = verify_extension(verifier, kb, [candidate], goal, [])
    assert decision.kb is not None and decision.repaired
    assert decision.checks[0].ok
    kept = decision.kb.domain.meta_action(meta.name)
    assert kept is not None and kept.action.effects == meta.action.effects
    # an action the base already has is not weakened: the check fails as it is
    decision = verify_extension(verifier, candidate, [candidate], goal, [])
    assert decision.kb is None
    assert "effect (on-shelf cube1) not observed" in decision.checks[0].message
    assert decision.checks[0].unobserved == Literal(Atom("on-shelf", ("cube1",)), True)
    # nor is an effect the goal asks for dropped
    wanted = GoalRecord((*goal.goal, Literal(Atom("on-shelf", ("cube1",)), True)))
    assert verify_extension(verifier, kb, [candidate], wanted, []).kb is None


def test_an_unobserved_effect_leaves_the_later_links_of_its_chain_too(pantry) -> None:  # type: ignore[no-untyped-def]
    from domains_store.model import Atom, Literal
    from workers.explore.verification import Check, without_unobserved_effect

    world, kb = pantry
    learned = run_goal(kb, world, GoalRequest(_goal("(inside container1 cube1)"), budget_s=30))
    meta = learned.kb.domain.meta_actions[0]
    item = next(e.atom.args[1] for e in meta.action.effects if e.atom.predicate == "inside")
    claim = Literal(Atom("on-shelf", (item,)), True)
    first = replace(meta, action=replace(meta.action, effects=(*meta.action.effects, claim)))
    # the next link of a chain learned with it takes the claim as a precondition
    nxt = replace(
        meta,
        action=replace(
            meta.action, name=f"{meta.name}-next", preconditions=(*meta.action.preconditions, claim)
        ),
    )
    domain = learned.kb.domain.with_meta_action(first).with_meta_action(nxt)
    candidate = replace(learned.kb, domain=domain)
    args = tuple(
        {"?cube1": "cube1", "?container1": "container1"}.get(p.name, p.name)
        for p in meta.action.parameters
    )
    lost = Literal(Atom("on-shelf", ("cube1",)), True)
    check = Check(
        "(inside container1 cube1)",
        "",
        False,
        "executed",
        failed_step=(meta.name, *args),
        unobserved=lost,
        later_steps=((nxt.name, *args),),
    )
    weaker = without_unobserved_effect(candidate, kb, check)
    assert weaker is not None
    assert weaker.domain.meta_action(meta.name).action.effects == meta.action.effects  # type: ignore[union-attr]
    later = weaker.domain.meta_action(nxt.name)
    assert later is not None and later.action.preconditions == meta.action.preconditions
    assert [m.name for m in weaker.domain.meta_actions] == [m.name for m in domain.meta_actions]
    # an action the base has is left as it is
    assert without_unobserved_effect(candidate, candidate, check) is None


def test_a_meta_action_claims_the_side_effects_of_the_fill_before_it(pantry) -> None:  # type: ignore[no-untyped-def]
    """As in (d1): the fill before the first key action makes true what a later step of the
    meta-action needs, and no action of the model achieves (grasping lid1 frees the cube under
    it). The meta-action that begins with that key action claims it: the whole sequence as one
    meta-action does not need it, as it could not be planned from a state without it."""
    from domains_store.model import Atom, Literal
    from workers.explore.completion import Completion
    from workers.explore.discovery import Candidate
    from workers.explore.extension import extend_knowledge
    from workers.explore.step import Step

    kb = pantry[1]
    ctx, observed = _extension_context(pantry, "(inside container2 cube1)")
    main = (
        Step("grasp", ("duck",)),  # the fill: picking the duck up knocks lid2 onto container2
        Step("place", ("duck",)),
        Step("open-lid", ("lid2", "container2")),
        Step("place", ("lid2",)),
        Step("grasp", ("cube1",)),
        Step("put-in", ("cube1", "container2")),
    )
    completion = Completion((), main, (1, 5))
    covered = Literal(Atom("covering", ("lid2", "container2")), True)
    side = [Candidate(0, covered)]
    ext = extend_knowledge(ctx, kb, completion, side, observed, create_final=True, whole=True)
    meta = ext.kb.domain.meta_action(ext.new_actions[0])
    assert meta is not None
    assert [s.action for s in meta.steps] == ["place", "open-lid", "place", "grasp", "put-in"]
    pre = {str(p) for p in meta.action.preconditions}
    assert pre == {"(holding ?duck)", "(on-shelf ?cube1)"}, "open-lid's need: met by the fill"
    assert "(covering ?lid2 ?container2)" not in {str(e) for e in meta.action.effects}
    assert "(inside ?container2 ?cube1)" in {str(e) for e in meta.action.effects}
