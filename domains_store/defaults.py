"""The defaults that more than one package uses, each written once: a goal's exploration
budget and number of key actions, the planner, and the scene."""

from __future__ import annotations

#: Seconds of exploration a goal gets unless it says otherwise (the paper's budget).
DEFAULT_BUDGET_S = 900.0
#: The longest budget a request may ask for (the API schema's bound; METASKILL_MAX_BUDGET_S,
#: which may lower it, defaults to it).
MAX_BUDGET_S = 3600.0
#: Key actions in a sample at most, unless a goal says otherwise (the paper's l_max), and the
#: most a goal may ask for.
DEFAULT_L_MAX = 4
MAX_L_MAX = 12
#: The planner that plans unless one is named (`workers.planning.registry`'s names).
DEFAULT_PLANNER = "fast-downward"
#: The scene a command works in unless one is named (the scenario table's scene).
DEFAULT_SCENE = "rearrangement"
#: What a budget's seconds count unless a run says otherwise: the time that passes.
DEFAULT_CLOCK = "wall"
#: What a budget's seconds can count (`workers.explore.context.CLOCKS`): the time that passes,
#: the CPU time of the run and its planner processes, or the work it did, counted in reference
#: CPU seconds (`workers.work`: a seed then ends the same way on any machine).
BUDGET_CLOCKS = (DEFAULT_CLOCK, "cpu", "work")
#: The planners whose plans, besides the robot's own, a new version is checked with before it
#: is committed (a sound model: any planner's plan executes): LAMA's first iteration, optimal
#: A* with LM-cut, and lazy A* on FF with shuffled successors (`workers.planning.registry`).
SOUNDNESS_PLANNERS = ("fd-lama-first", "fd-astar-lmcut", "fd-shuffled")
