"""Physics-free scenes: a ground-truth domain and problem, and the robot's initial domain."""

from __future__ import annotations

from domains_store.model import KnowledgeBase
from domains_store.pddl_parse import parse_domain, parse_problem
from scenarios.catalog import SceneInfo
from workers.symbolic.world import SymbolicWorld


def open_pddl_scene(
    scene: SceneInfo, variant: str | None = None, seed: int = 0
) -> tuple[SymbolicWorld, KnowledgeBase]:
    """The world executing the scene's ground truth, and a KB of the robot's initial domain
    over the problem's objects. `variant` names another problem file of the scene."""
    truth = parse_domain(scene.read(scene.truth))
    problem_file = scene.problem if variant is None else f"{variant}.pddl"
    problem = parse_problem(scene.read(problem_file), truth)
    initial = parse_domain(scene.read(scene.initial_domain))
    world = SymbolicWorld(truth, problem)
    kb = KnowledgeBase(domain=initial, objects=problem.objects, scene=scene.name)
    return world, kb
