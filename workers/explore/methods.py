"""The methods' runners: a search baseline's function, imported from its "module:attr" in the
method table (`domains_store.methods`) only when a goal needs it (the exploration variants are
presets of the explorer: `workers.explore.config.preset`)."""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol, cast

from domains_store.methods import get_method
from domains_store.model import KnowledgeBase
from workers.world import World

if TYPE_CHECKING:
    from workers.explore.api import GoalOutcome, GoalRequest


class SearchRunner(Protocol):
    """Searches for `request.goal`, which planning did not reach (`case` C1 or C2), from the
    world's saved state `initial`; adds its counters to `metrics`. Never extends `kb`."""

    def __call__(
        self,
        kb: KnowledgeBase,
        world: World,
        request: GoalRequest,
        initial: int,
        case: str,
        metrics: dict[str, float | int],
        on_event: Callable[[dict[str, object]], None] | None,
        should_stop: Callable[[], bool] | None,
    ) -> GoalOutcome: ...


@functools.cache
def _resolve(target: str) -> SearchRunner:
    """The object `target` ("module:attr") names, its module imported now."""
    module, _, attr = target.partition(":")
    return cast(SearchRunner, getattr(importlib.import_module(module), attr))


def search_runner(method: str) -> SearchRunner | None:
    """The function that searches for a goal with `method` once planning failed, or None for
    an exploration variant. KeyError naming the known methods for an unknown one."""
    spec = get_method(method)
    return None if spec.runner is None else _resolve(spec.runner)
