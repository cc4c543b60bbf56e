"""The methods a goal can be reached with, by name: the paper's exploration variants and the
MCTS baseline. The API's schema, the CLI's choices, the benchmarks and the workers all read
this table; it is plain data, so listing the methods imports nothing of the workers.

Every method names its `runner` ("module:attr", resolved by `workers.explore.methods`): the
function that reaches a goal planning did not reach. The exploration variants share one runner,
each with its preset of the explorer (`workers.explore.config.preset`, built from the fields
below); a search baseline has its own and never extends the knowledge.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MethodSpec:
    """One method: its name, what it is, its runner and, for an exploration variant, its
    explorer preset."""

    name: str
    description: str
    #: how the explorer picks the number of key actions (`LengthStrategy`'s value)
    strategy: str = "full"
    l_min: int = 1
    #: key actions never include the scene's deny-listed skills (completion adds them)
    deny_scene_skills: bool = True
    use_demonstration: bool = False
    #: the function that reaches the goal once planning failed ("module:attr")
    runner: str = "workers.explore.goal_run:explore_goal"
    #: an exploration variant (it may extend the knowledge); False for a search baseline
    explores: bool = True


_SPECS = (
    MethodSpec("OA", "alternating lengths 1, 2, ..., l_max", strategy="alternating"),
    MethodSpec("ONA", "increasing lengths, each for budget / l_max", strategy="increasing"),
    MethodSpec("OFL", "full length l_max", l_min=4),
    MethodSpec(
        "OFLA", "full length l_max, every skill a key action", l_min=4, deny_scene_skills=False
    ),
    MethodSpec("OD", "full length l_max, from a demonstration", l_min=4, use_demonstration=True),
    MethodSpec(
        "MCTS",
        "the MCTS baseline over the basic skills (never learns)",
        runner="workers.explore.mcts:search_mcts",
        explores=False,
    ),
)

#: every method by name, in the paper's order
METHODS: dict[str, MethodSpec] = {s.name: s for s in _SPECS}
METHOD_NAMES: tuple[str, ...] = tuple(METHODS)
#: the method of a goal that names none
DEFAULT_METHOD = "OFL"


def get_method(name: str) -> MethodSpec:
    """The method called `name` (any case); KeyError naming the known ones otherwise."""
    try:
        return METHODS[name.upper()]
    except KeyError:
        raise KeyError(f"unknown method {name!r}; known: {', '.join(METHOD_NAMES)}") from None


def method_choices(names: tuple[str, ...] = METHOD_NAMES) -> str:
    """`names` as a sentence, e.g. "OA, ONA, OFL, OFLA, OD or MCTS" (for help texts)."""
    return ", ".join(names[:-1]) + f" or {names[-1]}" if len(names) > 1 else "".join(names)
