"""Planning: planner adapters chosen by name, grounding, the plan cache."""

from workers.planning.base import Planner, PlanningTask, PlanResult, PlanStatus
from workers.planning.cache import CachingPlanner
from workers.planning.registry import available_planners, make_checkers, make_planner

__all__ = [
    "CachingPlanner",
    "PlanResult",
    "PlanStatus",
    "Planner",
    "PlanningTask",
    "available_planners",
    "make_checkers",
    "make_planner",
]
