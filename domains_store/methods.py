"""The methods a goal can be reached with, by name: the paper's exploration variants and the
MCTS baseline. The API's schema, the CLI's choices, the benchmarks and the workers all read
this table; it is plain data, so listing the methods imports nothing of the workers.

An exploration variant is a preset of the explorer (`workers.explore.config.preset`). A search
baseline names its `runner` ("module:attr", resolved by `workers.explore.methods`): the
function that searches for a goal planning did not reach; it never extends the knowledge.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MethodSpec:
    """One method: its name, what it is, and either its explorer preset or its runner."""

    name: str
    description: str
    #: how the explorer picks the number of key actions (`LengthStrategy`'s value)
    strategy: str = "full"
    l_min: int = 1
    #: key actions never include the scene's deny-listed skills (completion adds them)
    deny_scene_skills: bool = True
    use_demonstration: bool = False
    #: a search baseline's function ("module:attr"); None for an exploration variant
    runner: str | None = None

    @property
    def explores(self) -> bool:
        """True for an exploration variant (it may extend the knowledge)."""
        return self.runner is None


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
        runner="workers.explore.api:search_mcts",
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
