"""Universal deletes, `(forall (?x - t) (not (p ?x ...)))`: read, written, applied, grounded,
validated, compiled to STRIPS; and what the fragment refuses of them."""

from __future__ import annotations

import pytest

from domains_store import parse_domain, parse_problem, render_domain
from domains_store.model import Atom, KnowledgeBase, Literal
from domains_store.pddl_parse import PDDLError
from domains_store.serialize import domain_hash, kb_from_dict, kb_to_dict
from workers.planning.base import PlanningTask
from workers.planning.compile import compile_strips, planner_pddl
from workers.planning.grounding import ground, split_static
from workers.planning.registry import make_planner
from workers.planning.validate import validate_plan

# A walker who sees only the room it is in: walking forgets every other room.
ROOMS = """
(define (domain rooms)
  (:requirements :strips :typing :conditional-effects)
  (:types room - place place walker - object)
  (:constants w - walker)
  (:predicates (in ?p - place ?w - walker) (seen ?p - place ?w - walker) (lit ?r - room))
  (:action walk
    :parameters (?from - room ?to - room)
    :precondition (in ?from w)
    :effect (and (forall (?any - place) (and (not (in ?any w)) (not (seen ?any w))))
                 (in ?to w) (seen ?to w)))
  (:action light
    :parameters (?r - room)
    :precondition (seen ?r w)
    :effect (lit ?r)))
"""

PROBLEM = """
(define (problem two) (:domain rooms)
  (:objects a b c - room)
  (:init (in a w) (seen a w) (seen b w))
  (:goal (and (lit b) (lit c))))
"""


def _task() -> PlanningTask:
    domain = parse_domain(ROOMS)
    return PlanningTask.from_problem(domain, parse_problem(PROBLEM, domain))


def test_a_universal_delete_is_read_written_and_stored() -> None:
    domain = parse_domain(ROOMS)
    walk = domain.action("walk")
    assert [str(u) for u in walk.universal_deletes] == [
        "(forall (?any - place) (not (in ?any w)))",
        "(forall (?any - place) (not (seen ?any w)))",
    ]
    text = render_domain(domain)
    assert ":conditional-effects" in text
    again = parse_domain(text)
    assert again.action("walk") == walk
    kb = KnowledgeBase(domain=domain)
    assert kb_from_dict(kb_to_dict(kb)).domain == domain
    assert "universal_deletes" in kb_to_dict(kb)["domain"]["actions"][0]


def test_a_domain_without_them_keeps_its_stored_form() -> None:
    plain = parse_domain(ROOMS.replace(
        "(and (forall (?any - place) (and (not (in ?any w)) (not (seen ?any w))))", "(and"
    ))  # fmt: skip
    assert all(not a.universal_deletes for a in plain.actions)
    assert "universal_deletes" not in str(kb_to_dict(KnowledgeBase(domain=plain)))
    assert domain_hash(plain) != domain_hash(parse_domain(ROOMS))


def test_applying_one_deletes_every_match_then_adds() -> None:
    domain = parse_domain(ROOMS)
    state = frozenset({Atom("in", ("a", "w")), Atom("seen", ("a", "w")), Atom("seen", ("b", "w"))})
    after = domain.action("walk").ground(("a", "c")).apply(state)
    assert after == {Atom("in", ("c", "w")), Atom("seen", ("c", "w"))}
    # walking to where it stands: deletes first, then adds
    stay = domain.action("walk").ground(("a", "a")).apply(state)
    assert stay == {Atom("in", ("a", "w")), Atom("seen", ("a", "w"))}


def test_the_grounder_deletes_every_reached_match() -> None:
    task = _task()
    static, fluent = split_static(task.domain, task.init)
    gt = ground(task.domain, task.objects, static, fluent)
    walk = next(op for op in gt.operators if op.name == "walk" and op.args == ("a", "c"))
    deleted = {gt.atoms[i] for i in walk.delete}
    assert Atom("seen", ("b", "w")) in deleted and Atom("in", ("a", "w")) in deleted
    assert Atom("seen", ("c", "w")) not in deleted, "it adds that one"


def test_planners_and_the_validator_agree_on_them() -> None:
    task = _task()
    planner = make_planner(cache=False)
    try:
        result = planner.solve(task)
    finally:
        planner.close()
    assert result.solved
    # (lit b) needs (seen b): true at the start, forgotten by any walk, so light b comes first
    assert result.plan[0] == ("light", "b")
    domain = task.domain
    problem = parse_problem(PROBLEM, domain)
    assert validate_plan(domain, problem, result.plan).valid
    bad = (("walk", "a", "c"), ("light", "c"), ("light", "b"))
    verdict = validate_plan(domain, problem, bad)
    assert not verdict.valid and "(seen b w)" in verdict.message


@pytest.mark.parametrize("name", ["fd-driver", "fd-lama-first", "fd-astar-lmcut", "fd-shuffled"])
def test_every_planner_reads_them(name: str) -> None:
    task = _task()
    problem = parse_problem(PROBLEM, task.domain)
    planner = make_planner(name, cache=False)
    try:
        result = planner.solve(task, 60)
    finally:
        planner.close()
    assert result.solved, result.message
    assert validate_plan(task.domain, problem, result.plan).valid


def test_the_strips_form_has_one_delete_per_object_and_plans_alike() -> None:
    task = _task()
    domain, problem = compile_strips(task)
    walk = domain.action("walk")
    assert walk.universal_deletes == ()
    deletes = {str(lit) for lit in walk.effects if not lit.positive}
    assert {"(not (in a w))", "(not (seen c w))"} <= deletes
    assert {c for c, _ in domain.constants} >= {"a", "b", "c", "w"}
    assert not problem.objects, "the objects the deletes name are the domain's constants now"
    text, _ = planner_pddl(task, strips=True)
    assert "forall" not in text and ":conditional-effects" not in text
    # the compiled pair plans the same task
    again = parse_domain(text)
    p2 = parse_problem(planner_pddl(task, strips=True)[1], again)
    planner = make_planner("fd-driver", cache=False)
    try:
        result = planner.solve(PlanningTask.from_problem(again, p2), 60)
    finally:
        planner.close()
    assert result.solved
    assert validate_plan(task.domain, parse_problem(PROBLEM, task.domain), result.plan).valid


@pytest.mark.parametrize(
    ("effect", "needle"),
    [
        ("(forall (?x - place) (in ?x w))", "only deletes"),
        ("(forall (?x - place) (when (lit ?x) (not (in ?x w))))", "conditional"),
        ("(forall (?x - place) (forall (?y - place) (not (in ?x w))))", "nested"),
        ("(forall (?x - room) (not (in ?x w)))", "narrower"),
        ("(forall (?x - place) (not (in ?from w)))", "none of its variables"),
        ("(forall (?x - place) (not (gone ?x)))", "unknown predicate"),
        ("(forall (?x - place) (not (in ?x nobody)))", "neither a parameter nor a constant"),
    ],
)
def test_what_the_fragment_refuses_of_them(effect: str, needle: str) -> None:
    text = ROOMS.replace(
        "(forall (?any - place) (and (not (in ?any w)) (not (seen ?any w))))", effect
    )
    with pytest.raises(PDDLError, match=needle):
        parse_domain(text)


def test_a_literal_of_them_is_a_plain_literal() -> None:
    u = parse_domain(ROOMS).action("walk").universal_deletes[0]
    assert u.matches(Atom("in", ("b", "w")))
    assert not u.matches(Atom("in", ("b", "v")))
    assert not u.matches(Atom("seen", ("b", "w")))
    assert Literal(u.atom, False).atom.args == ("?any", "w")
