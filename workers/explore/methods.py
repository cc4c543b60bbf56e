"""The methods' runners: the function that reaches a goal planning did not reach, imported
from its "module:attr" in the method table (`domains_store.methods`) only when a goal needs it.
Every method has one: the exploration variants share `goal_run.explore_goal` (each with its
explorer preset, `workers.explore.config.preset`), the MCTS baseline has `mcts.search_mcts`."""

from __future__ import annotations

import functools
import importlib
from typing import TYPE_CHECKING, Protocol, cast

from domains_store.methods import get_method

if TYPE_CHECKING:
    from workers.explore.goal import GoalOutcome
    from workers.explore.goal_setup import GoalRunLog, GoalRunSetup


class Runner(Protocol):
    """Reaches `setup.request.goal`, which planning did not reach (`setup.case` C1 or C2),
    from the world's saved initial state `setup.initial`; writes its counters (and phases,
    checks) to `runlog`, which nothing else writes. Only an exploration variant may extend
    the knowledge, and only with a verified extension."""

    def __call__(self, setup: GoalRunSetup, runlog: GoalRunLog) -> GoalOutcome: ...


@functools.cache
def _resolve(target: str) -> Runner:
    """The object `target` ("module:attr") names, its module imported now."""
    module, _, attr = target.partition(":")
    return cast(Runner, getattr(importlib.import_module(module), attr))


def method_runner(method: str) -> Runner:
    """The function that reaches a goal with `method` once planning failed. KeyError naming
    the known methods for an unknown one."""
    return _resolve(get_method(method).runner)
