"""PDDL reading and writing."""

from __future__ import annotations

from dataclasses import replace

import pytest

from domains_store import (
    PDDLError,
    parse_domain,
    parse_literals,
    parse_problem,
    render_domain,
    render_problem,
)
from domains_store.model import neg, pos
from tests.conftest import IPC_DOMAINS, OWN_DOMAINS, domain_dir


@pytest.mark.parametrize("name", [*OWN_DOMAINS, *IPC_DOMAINS])
def test_render_parse_render_is_stable(name: str) -> None:
    folder = domain_dir(name)
    domain = parse_domain((folder / "domain.pddl").read_text())
    text = render_domain(domain)
    again = parse_domain(text)
    assert render_domain(again) == text
    # Rendering declares the requirements the domain uses, so only those may differ.
    assert replace(again, requirements=domain.requirements) == domain
    for inst in sorted(folder.glob("instance-*.pddl")):
        problem = parse_problem(inst.read_text(), domain)
        ptext = render_problem(problem)
        assert render_problem(parse_problem(ptext, domain)) == ptext
        assert parse_problem(ptext, domain) == problem


def test_names_are_lower_cased_and_types_collected() -> None:
    domain = parse_domain((domain_dir("logistics-strips-typed") / "domain.pddl").read_text())
    assert {a.name for a in domain.actions} >= {"load-truck", "fly-airplane"}
    h = domain.hierarchy
    assert h.is_subtype("truck", "physobj")
    assert h.is_subtype("airport", "place")


def test_own_domains_cover_hierarchy_constants_multityping_and_untyped() -> None:
    courier = parse_domain((domain_dir("courier") / "domain.pddl").read_text())
    h = courier.hierarchy
    assert h.is_subtype("van", "vehicle") and h.is_subtype("airfield", "place")
    assert not h.is_subtype("van", "place")
    problem = parse_problem((domain_dir("courier") / "instance-1.pddl").read_text(), courier)
    assert problem.object_types["port2"] == ("depot", "airfield")
    survey = parse_domain((domain_dir("survey") / "domain.pddl").read_text())
    assert survey.constants == (("hub", "site"),)
    towers = parse_domain((domain_dir("towers") / "domain.pddl").read_text())
    lift = towers.action("lift")
    assert neg("crane-busy") in lift.preconditions
    assert any(p.atom.predicate == "=" for p in towers.action("stack").preconditions)
    porter = parse_domain((domain_dir("porter") / "domain.pddl").read_text())
    assert porter.requirements == (":strips",)
    assert {p.type for a in porter.actions for p in a.parameters} == {"object"}


DOMAIN_OK = """(define (domain d)
  (:requirements :strips :typing)
  (:types a)
  (:predicates (p ?x - a))
  (:action act :parameters (?x - a) :precondition (p ?x) :effect (not (p ?x))))
"""


@pytest.mark.parametrize(
    ("text", "line", "needle"),
    [
        ("(define (domain d)\n (:requirements :strips :durative-actions))", 2, ":durative"),
        (
            "(define (domain d)\n\n (:predicates (p))\n (:action a :parameters ()\n"
            "  :precondition (or (p) (p)) :effect (p)))",
            5,
            "disjunctive",
        ),
        (
            "(define (domain d)\n (:predicates (p))\n (:functions (f))\n (:action a\n"
            "  :precondition (> (f) 1) :effect (p)))",
            5,
            "numeric conditions",
        ),
        ("(define (domain d)\n (:predicates (p)\n", 2, "unclosed"),
        (
            "(define (domain d)\n (:predicates (p))\n (:action a :parameters ()\n"
            "  :precondition () :effect (when (p) (p))))",
            4,
            "conditional",
        ),
        ("(define (domain d)\n (:types x - (either y z)))", 2, "either"),
    ],
)
def test_unsupported_or_malformed_domain_names_the_line(text: str, line: int, needle: str) -> None:
    with pytest.raises(PDDLError) as info:
        parse_domain(text)
    assert info.value.line == line
    assert needle in str(info.value)


def test_problem_checked_against_domain() -> None:
    domain = parse_domain(DOMAIN_OK)
    with pytest.raises(PDDLError, match="unknown predicate q"):
        parse_problem(
            "(define (problem x) (:domain d) (:objects o - a) (:init (q o)) (:goal (p o)))", domain
        )
    with pytest.raises(PDDLError, match="unknown object z"):
        parse_problem(
            "(define (problem x) (:domain d) (:objects o - a) (:init) (:goal (p z)))", domain
        )
    with pytest.raises(PDDLError, match="takes 1 arguments"):
        parse_problem(
            "(define (problem x) (:domain d) (:objects o - a) (:init (p o o)) (:goal (p o)))",
            domain,
        )


def test_repeated_object_declarations_are_a_union_of_types() -> None:
    domain = parse_domain(DOMAIN_OK.replace("(:types a)", "(:types a b)"))
    problem = parse_problem(
        "(define (problem x) (:domain d) (:objects o - a o - b) (:init) (:goal (p o)))", domain
    )
    assert problem.object_types["o"] == ("a", "b")


def test_goal_literals() -> None:
    assert parse_literals("(inside container2 lego)") == [pos("inside", "container2", "lego")]
    assert parse_literals("(and (on a b) (not (on b a)))") == [
        pos("on", "a", "b"),
        neg("on", "b", "a"),
    ]
    assert parse_literals("(on a b) (on b c)") == [pos("on", "a", "b"), pos("on", "b", "c")]
    # comments, trailing too, as in a PDDL file
    assert parse_literals("(on a b) ; the first") == [pos("on", "a", "b")]
    assert parse_literals("; why\n(on a b) ; (") == [pos("on", "a", "b")]
    for bad in ("", "(on a", "(or (on a b))", "(on ?x b)x", "(on A; b)"):
        with pytest.raises(PDDLError):
            parse_literals(bad)


def test_rejects_names_that_are_not_pddl() -> None:
    with pytest.raises(PDDLError):
        parse_literals('(on a "b")')
    with pytest.raises(PDDLError):
        parse_literals("(on a b|c)")
