"""Situation guards: a learned action that failed in a new situation is kept from it by a fact
that held wherever it was verified."""

from __future__ import annotations

from dataclasses import replace

from domains_store.model import (
    Action,
    Atom,
    Domain,
    KnowledgeBase,
    MetaAction,
    MetaStep,
    Param,
    Predicate,
    TypeDef,
    neg,
    pos,
)
from workers.explore.guards import (
    candidate_literals,
    confine_new_actions,
    guard_actions,
    guard_literal,
    uses,
)


def _kb() -> KnowledgeBase:
    """A shelf robot: `stow` (learned) puts the held item on a shelf; `pick` takes an item."""
    item, shelf = TypeDef("item"), TypeDef("shelf")
    preds = (
        Predicate("holding", (Param("?i", "item"),)),
        Predicate("on", (Param("?s", "shelf"), Param("?i", "item"))),
        Predicate("wet", (Param("?i", "item"),)),
        Predicate("level", (Param("?s", "shelf"),)),
    )
    pick = Action("pick", (Param("?i", "item"),), (), (pos("holding", "?i"),))
    put = Action(
        "put",
        (Param("?i", "item"), Param("?s", "shelf")),
        (pos("holding", "?i"),),
        (pos("on", "?s", "?i"), neg("holding", "?i")),
    )
    stow = MetaAction(
        replace(put, name="stow-1"),
        (MetaStep("put", (("?i", "?i"), ("?s", "?s"))),),
        description="extension 1: learned for (on s1 box)",
    )
    domain = Domain("shelves", (item, shelf), preds, (pick, put), (stow,))
    objects = (("box", ("item",)), ("jar", ("item",)), ("s1", ("shelf",)), ("s2", ("shelf",)))
    return KnowledgeBase(domain, objects)


def test_candidate_literals_fit_the_parameters_types() -> None:
    kb = _kb()
    lits = candidate_literals(kb, kb.domain.action("stow-1"), ["on", "wet", "level"])
    assert pos("on", "?s", "?i") in lits and pos("wet", "?i") in lits and pos("level", "?s") in lits
    assert all(lit.positive for lit in lits[: len(lits) // 2]), "positive ones first"
    assert neg("wet", "?i") in lits


def test_the_guard_holds_where_verified_and_not_where_it_failed() -> None:
    kb = _kb()
    stow = kb.domain.action("stow-1")
    good_state = frozenset({Atom("level", ("s1",)), Atom("holding", ("box",))})
    bad_state = frozenset({Atom("holding", ("box",)), Atom("wet", ("box",))})
    good = uses(kb, [("pick", "box"), ("stow-1", "box", "s1")], good_state, "stow-1")
    assert good and good[0][0] == {"?i": "box", "?s": "s1"}
    bad = uses(kb, [("stow-1", "box", "s1")], bad_state, "stow-1")
    lit = guard_literal(kb, stow, good, bad, ["on", "wet", "level"])
    assert lit == pos("level", "?s"), "the first literal that tells them apart, positive first"
    # nothing to tell apart: no guard
    assert guard_literal(kb, stow, good, good, ["on", "wet", "level"]) is None
    assert guard_literal(kb, stow, [], bad, ["on", "wet", "level"]) is None


def test_guard_actions_adds_the_precondition_to_the_learned_action_only() -> None:
    kb = _kb()
    failed_plan = [("pick", "box"), ("stow-1", "box", "s1")]
    bad_init = frozenset({Atom("wet", ("box",))})
    good_init = frozenset({Atom("level", ("s1",))})
    verified = {"stow-1": uses(kb, failed_plan, good_init, "stow-1")}
    got = guard_actions(kb, kb, failed_plan, bad_init, 0, verified)
    assert got is not None
    guarded, names = got
    assert names == ["stow-1"]
    assert pos("level", "?s") in guarded.domain.action("stow-1").preconditions
    assert guarded.domain.action("put") == kb.domain.action("put"), "basic actions untouched"
    # from the failing step on only: a plan that failed after stow-1 does not guard it
    assert guard_actions(kb, kb, failed_plan, bad_init, 2, verified) is None


def test_a_new_action_that_broke_a_recorded_goal_is_guarded_or_left_out() -> None:
    kb = _kb()
    base = replace(kb, domain=replace(kb.domain, meta_actions=()))  # before stow-1 was learned
    learned_for = ([("pick", "box"), ("stow-1", "box", "s1")], frozenset({Atom("level", ("s1",))}))
    # the recorded goal's plan now takes stow-1 too, where it does not work (a wet box)
    broke = ([("pick", "box"), ("stow-1", "box", "s1")], frozenset({Atom("wet", ("box",))}))
    got = confine_new_actions(kb, base, [learned_for], broke)
    assert got is not None
    guarded, done = got
    assert done == ["guarded stow-1 with (level ?s)"]
    assert pos("level", "?s") in guarded.domain.action("stow-1").preconditions
    # an action the old knowledge had, unchanged, is not the new knowledge's to confine
    assert confine_new_actions(kb, kb, [learned_for], broke) is None
    # nothing tells the two situations apart: no guard
    assert confine_new_actions(kb, base, [broke], broke) is None
    # the new goal's plan does not use it: it is left out
    other = ([("pick", "box")], frozenset({Atom("level", ("s1",))}))
    got = confine_new_actions(kb, base, [other], broke)
    assert got is not None and got[1] == ["dropped stow-1"]
    assert got[0].domain.meta_action("stow-1") is None and got[0].domain.has_action("put")
