"""The classical fragment: action costs, either types, constants, empty lists; rejections."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from domains_store import parse_domain, parse_problem, render_domain, render_problem
from domains_store.model import Atom, Cost, KnowledgeBase
from domains_store.pddl_parse import PDDLError
from domains_store.serialize import domain_hash, kb_from_dict, kb_to_dict

DATA = Path(__file__).resolve().parents[1] / "data" / "pddl"


def _courier():
    domain = parse_domain((DATA / "courier" / "domain.pddl").read_text())
    return domain, parse_problem((DATA / "courier" / "detour.pddl").read_text(), domain)


def test_costs_functions_and_metric_are_read() -> None:
    domain, problem = _courier()
    assert domain.action("drive").cost == Cost(function="road-length", args=("?from", "?to"))
    assert domain.action("load").cost == Cost(constant=1)
    assert domain.action("ride").cost is None  # no cost effect: 0 under the metric
    assert [f.name for f in domain.functions] == ["total-cost", "road-length"]
    assert problem.minimize_cost
    values = dict(problem.function_values)
    assert values[Atom("road-length", ("west", "east"))] == 10
    assert Atom("total-cost") not in values  # the metric's own start value is not a cost


def test_either_types_constants_and_nameless_object_groups() -> None:
    domain, problem = _courier()
    at = domain.predicate("at")
    union = at.params[0].type
    assert dict(domain.unions)[union] == ("parcel", "vehicle")
    h = domain.hierarchy
    assert h.is_subtype("van", union) and h.is_subtype("parcel", union)
    assert not h.is_subtype("site", union)
    assert domain.constants == (("hub", "site"),)
    # "- bike" with no names before it declares nothing, as in Fast Downward.
    assert sorted(problem.object_types) == ["east", "mid", "parcel1", "van1", "west"]
    open_gate = domain.action("open-gate")
    assert open_gate.parameters == ()


def test_untyped_constants_and_equality() -> None:
    domain = parse_domain((DATA / "lamps" / "domain.pddl").read_text())
    assert domain.constants == (("mains", "object"),)
    feed = domain.action("feed")
    assert any(lit.atom.predicate == "=" and not lit.positive for lit in feed.preconditions)


def test_render_and_serialise_round_trip_keep_costs_and_unions() -> None:
    domain, problem = _courier()
    again = parse_domain(render_domain(domain))
    assert replace(again, requirements=domain.requirements) == domain
    assert parse_problem(render_problem(problem), domain) == replace(problem, name="courier-detour")
    kb = KnowledgeBase(domain, problem.objects)
    assert kb_from_dict(kb_to_dict(kb)) == kb


def test_cost_free_domains_keep_their_serialised_form_and_hash() -> None:
    domain = parse_domain((DATA / "lamps" / "domain.pddl").read_text())
    data = kb_to_dict(KnowledgeBase(domain))["domain"]
    assert "functions" not in data and "unions" not in data
    assert all("cost" not in a for a in data["actions"])
    assert domain_hash(domain) == domain_hash(
        kb_from_dict(kb_to_dict(KnowledgeBase(domain))).domain
    )


def test_requirements_declared_but_unused_are_accepted() -> None:
    text = (DATA / "lamps" / "domain.pddl").read_text()
    domain = parse_domain(text.replace(":strips :equality", ":adl :fluents :conditional-effects"))
    assert domain.has_action("feed")


_ACTION = "(define (domain d)\n (:predicates (p) (q ?x))\n (:functions (f) (g ?x))\n"


@pytest.mark.parametrize(
    ("text", "line", "needle"),
    [
        (_ACTION + " (:action a :parameters ()\n  :effect (when (p) (q p))))", 5, "conditional"),
        (_ACTION + " (:derived (p)\n (q a)))", 4, "derived predicates"),
        (_ACTION + " (:action a\n  :effect (increase (f) 1)))", 5, "numeric fluents"),
        (_ACTION + " (:action a\n  :effect (decrease (total-cost) 1)))", 5, "numeric fluents"),
        (_ACTION + " (:action a\n  :effect (assign (f) 1)))", 5, "numeric fluents"),
        (_ACTION + " (:action a\n  :precondition (>= (f) 1) :effect (p)))", 5, "numeric"),
        (_ACTION + " (:action a\n  :precondition (= (f) 1) :effect (p)))", 5, "numeric"),
        (_ACTION + " (:action a\n :effect (increase (total-cost) (+ (f) 1))))", 5, "numeric"),
        (_ACTION + " (:action a\n  :effect (increase (total-cost) -2)))", 5, "non-negative"),
        (_ACTION + " (:action a\n  :effect (increase (total-cost) 1.5)))", 5, "integers"),
        (
            _ACTION + " (:action a :parameters (?x)\n  :effect (forall (?y) (q ?y))))",
            5,
            "universal",
        ),
        (_ACTION + " (:action a\n  :precondition (exists (?y) (q ?y)) :effect (p)))", 5, "exist"),
        (_ACTION + " (:action a\n  :precondition (or (p) (q a)) :effect (p)))", 5, "disjunct"),
        (_ACTION + " (:durative-action a))", 4, "durative"),
        ("(define (domain d)\n (:types a - (either b c)))", 2, "either"),
        ("(define (domain d)\n (:constants k - (either b c)))", 2, "either"),
        ("(define (domain d)\n (:functions (where ?x) - place))", 2, "object fluents"),
    ],
)
def test_constructs_outside_the_fragment_are_rejected_with_their_line(
    text: str, line: int, needle: str
) -> None:
    with pytest.raises(PDDLError) as info:
        parse_domain(text)
    assert info.value.line == line, str(info.value)
    assert needle in str(info.value)


def test_problem_constructs_outside_the_fragment_are_rejected() -> None:
    domain, _ = _courier()
    with pytest.raises(PDDLError, match=r"only \(:metric minimize \(total-cost\)\)") as info:
        parse_problem(
            "(define (problem x) (:domain courier) (:objects)\n (:init) (:goal (gate-open))\n"
            " (:metric maximize (total-cost)))",
            domain,
        )
    assert info.value.line == 3
    with pytest.raises(PDDLError, match="either"):
        parse_problem(
            "(define (problem x) (:domain courier) (:objects o - (either van site))"
            " (:init) (:goal (gate-open)))",
            domain,
        )
    with pytest.raises(PDDLError, match="unknown function"):
        parse_problem(
            "(define (problem x) (:domain courier) (:objects a - site)"
            " (:init (= (speed a) 3)) (:goal (gate-open)))",
            domain,
        )


def test_cost_terms_must_be_parameters_or_constants() -> None:
    text = (DATA / "courier" / "domain.pddl").read_text()
    with pytest.raises(PDDLError, match="neither a parameter nor a constant"):
        parse_domain(text.replace("(road-length ?from ?to)", "(road-length ?from nowhere)"))
    with pytest.raises(PDDLError, match="undeclared function"):
        parse_domain(text.replace("(road-length ?from ?to))", "(toll ?from ?to))"))
