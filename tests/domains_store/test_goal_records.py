"""Goal records and immutable positions in the knowledge model, its JSON and its history."""

from __future__ import annotations

import pytest

from domains_store.db.diff import changes, rebase
from domains_store.model import Action as Act
from domains_store.model import (
    Domain,
    GoalRecord,
    KnowledgeBase,
    MetaAction,
    MetaStep,
    Position,
    PositionConflict,
    TypeDef,
    pos,
)
from domains_store.model import Param as P
from domains_store.serialize import content_hash, kb_from_dict, kb_to_dict


def _kb() -> KnowledgeBase:
    domain = Domain(
        "d",
        types=(TypeDef("position"), TypeDef("item")),
        actions=(Act("put", (P("?o", "item"), P("?p", "position")), (), (pos("at", "?o", "?p"),)),),
    )
    return KnowledgeBase(domain, (("cube", ("item",)),), scene="s")


def test_a_learned_position_never_moves() -> None:
    kb = _kb().with_position(Position("pos-1-1", (1.0, 2.0, 3.0)))
    assert kb.with_position(Position("pos-1-1", (1.0, 2.0, 3.0))) is kb
    with pytest.raises(PositionConflict, match="cannot move"):
        kb.with_position(Position("pos-1-1", (0.0, 2.0, 3.0)))
    assert kb.fresh_position_name("pos-1-1") == "pos-1-1-2"
    assert kb.fresh_position_name("pos-2-1") == "pos-2-1"


def test_goal_records_round_trip_and_leave_old_hashes_alone() -> None:
    kb = _kb()
    before = content_hash(kb)
    assert "goals" not in kb_to_dict(kb), "knowledge without records hashes as it always did"
    learned = kb.with_goal(GoalRecord((pos("at", "cube", "p"),), "", "learned"))
    planned = learned.with_goal(GoalRecord((pos("at", "cube", "q"),), "v1", "planned"))
    assert len(planned.goals) == 2 and content_hash(planned) != before
    back = kb_from_dict(kb_to_dict(planned))
    assert back == planned and back.goals[1].variant == "v1"
    # a planned record never replaces a learned one; a learned one replaces a planned one
    same = planned.with_goal(GoalRecord((pos("at", "cube", "p"),), "", "planned"))
    assert same.goal_index[("(at cube p)", "")].how == "learned"
    up = planned.with_goal(GoalRecord((pos("at", "cube", "q"),), "v1", "learned"))
    assert up.goal_index[("(at cube q)", "v1")].how == "learned"
    with pytest.raises(ValueError):
        GoalRecord(())


def test_changes_list_goal_records() -> None:
    kb = _kb()
    new = kb.with_goal(GoalRecord((pos("at", "cube", "p"),)))
    ch = changes(kb, new)
    assert ch["goals"]["added"] == ["(at cube p)"]


def _with_meta(kb: KnowledgeBase, position: Position, goal: str) -> KnowledgeBase:
    meta = MetaAction(
        Act("put-at-1", (P("?o", "item"), P("?p", "position")), (), (pos("at", "?o", "?p"),)),
        (MetaStep("put", (("?o", "?o"), ("?p", "?p"))),),
        parameterizations=((("?o", "cube"), ("?p", position.name)),),
    )
    kb = kb.with_position(position).with_object_types(position.name, ["position"])
    kb = KnowledgeBase(
        kb.domain.with_meta_action(meta), kb.objects, kb.positions, kb.scene, kb.goals
    )
    return kb.with_goal(GoalRecord((pos("at", "cube", goal),)))


def test_a_rebase_keeps_both_sides_positions_and_goals() -> None:
    base = _kb()
    theirs = _with_meta(base, Position("pos-1-1", (1.0, 0.0, 0.0)), "a")
    ours = _with_meta(base, Position("pos-1-1", (5.0, 0.0, 0.0)), "b")
    merged = rebase(base, theirs, ours)
    # theirs' position stays where it was; ours' is renamed, with every reference
    assert merged.position_index["pos-1-1"].xyz == (1.0, 0.0, 0.0)
    renamed = [p for p in merged.positions if p.name != "pos-1-1"]
    assert len(renamed) == 1 and renamed[0].xyz == (5.0, 0.0, 0.0)
    metas = {m.name: m for m in merged.domain.meta_actions}
    assert any(
        dict(p).get("?p") == renamed[0].name for m in metas.values() for p in m.parameterizations
    )
    assert renamed[0].name in merged.object_types
    assert {g.goal_text for g in merged.goals} == {"(at cube a)", "(at cube b)"}
