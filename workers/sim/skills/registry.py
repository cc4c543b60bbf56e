"""The basic skills by name, each with its argument parsing: the one table the simulated world
dispatches on and reads the skills' continuous parameters from."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from workers.sim.skills.common import SkillCall
from workers.sim.skills.grasp import grasp_part_skill, grasp_skill
from workers.sim.skills.move import MOVE_PARAMS, move_skill
from workers.sim.skills.navigate import nav_at_skill, nav_in_reach_skill
from workers.sim.skills.place import place_skill
from workers.world import ContinuousParam, ExecResult


@dataclass(frozen=True)
class Skill:
    """A basic skill: the name of its action in the scene's domain, how it runs from that
    action's arguments (`run` parses them, then acts), and the parameters the planner never
    sees (sampled by exploration)."""

    name: str
    run: Callable[[SkillCall], ExecResult]
    continuous: tuple[ContinuousParam, ...] = ()


_SKILLS: dict[str, Skill] = {}


def register_skill(skill: Skill) -> None:
    """Make `skill` dispatchable by its name (replacing any skill of that name)."""
    _SKILLS[skill.name] = skill


def get_skill(name: str) -> Skill | None:
    """The skill of action `name`, or None if no skill has that name."""
    return _SKILLS.get(name)


def skill_names() -> tuple[str, ...]:
    """The names of every registered skill, sorted."""
    return tuple(sorted(_SKILLS))


for _skill in (
    Skill("grasp", grasp_skill),
    Skill("grasp-part", grasp_part_skill),
    Skill("nav-in-reach", nav_in_reach_skill),
    Skill("nav-at", nav_at_skill),
    Skill("place", place_skill),
    Skill("move", move_skill, MOVE_PARAMS),
):
    register_skill(_skill)
