"""PDDL for other planners keeps the domain's constants where actions name them, also when
multi-typing is compiled away (learned meta-actions name constants such as `robot1`)."""

from __future__ import annotations

from domains_store import parse_domain, parse_problem
from domains_store.model import Atom, pos
from workers.planning import PlanningTask, PlanStatus, make_planner
from workers.planning.compile import planner_pddl

DOMAIN = """(define (domain hands)
  (:requirements :strips :typing)
  (:types robot item)
  (:constants robby - robot)
  (:predicates (free ?r - robot) (held ?x - item ?r - robot) (done ?x - item))
  (:action pick :parameters (?x - item) :precondition (free robby)
    :effect (and (held ?x robby) (not (free robby))))
  (:action finish :parameters (?x - item) :precondition (held ?x robby) :effect (done ?x)))
"""


def test_constants_named_by_actions_survive_multityping() -> None:
    domain = parse_domain(DOMAIN)
    # `cube` has two types, so types become predicates; `robby` must stay a constant
    objects = (("cube", ("item", "item-cube-1")), ("robby", ("robot",)))
    task = PlanningTask(
        domain, objects, frozenset({Atom("free", ("robby",))}), (pos("done", "cube"),)
    )
    domain_text, problem_text = planner_pddl(task)
    again = parse_domain(domain_text)
    assert ("robby", "object") in again.constants
    problem = parse_problem(problem_text, again)
    assert "robby" not in dict(problem.objects)  # declared once, by the domain
    planner = make_planner("fd-driver", cache=False)
    try:
        res = planner.solve(task, 60)
    finally:
        planner.close()
    assert res.status is PlanStatus.SOLVED, res.message
    assert res.plan == (("pick", "cube"), ("finish", "cube"))
