"""Planners by name: the one place that knows which adapters exist."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from domains_store.defaults import DEFAULT_PLANNER, SOUNDNESS_PLANNERS
from workers.planning.base import Planner
from workers.planning.cache import CachingPlanner


def _fast_downward() -> Planner:
    from workers.planning.fast_downward import FastDownwardPlanner

    return FastDownwardPlanner()


def _fd_driver() -> Planner:
    from workers.planning.fast_downward import FastDownwardDriverPlanner

    return FastDownwardDriverPlanner()


def _fd_driver_opt() -> Planner:
    """The plain driver with `--alias seq-opt-lmcut` (optimal: A* with LM-cut)."""
    from workers.planning.fast_downward import FastDownwardDriverPlanner

    planner = FastDownwardDriverPlanner(alias="seq-opt-lmcut")
    planner.name = "fd-driver-opt"
    return planner


def _single(config: str) -> Callable[[], Planner]:
    """One Fast Downward configuration alone (no in-process search, no fallback)."""

    def make() -> Planner:
        from workers.planning.fast_downward import FastDownwardPlanner

        planner = FastDownwardPlanner(configs=(config,))
        planner.name = f"fd-{config}"
        return planner

    return make


_PLANNERS: dict[str, Callable[[], Planner]] = {
    "fast-downward": _fast_downward,
    "fd-driver": _fd_driver,
    "fd-driver-opt": _fd_driver_opt,
    "fd-eager-ff": _single("eager-ff"),
    "fd-lama-first": _single("lama-first"),
    "fd-lama-costs": _single("lama-costs"),
    "fd-astar-lmcut": _single("astar-lmcut"),
    "fd-shuffled": _single("shuffled"),
}


def register_planner(name: str, factory: Callable[[], Planner]) -> None:
    """Make `factory` available as planner `name` (replacing any of that name)."""
    _PLANNERS[name] = factory


def available_planners() -> tuple[str, ...]:
    return tuple(sorted(_PLANNERS))


def make_planner(name: str = DEFAULT_PLANNER, cache: bool = True) -> Planner:
    """A new planner instance by name, wrapped in the result cache unless `cache` is False.

    Raises KeyError naming the known planners for an unknown name."""
    try:
        factory = _PLANNERS[name]
    except KeyError:
        raise KeyError(
            f"unknown planner {name!r}; known: {', '.join(available_planners())}"
        ) from None
    planner = factory()
    return CachingPlanner(planner) if cache else planner


def make_checkers(names: Sequence[str] = SOUNDNESS_PLANNERS) -> tuple[Planner, ...]:
    """The planners a candidate model is checked with besides the robot's own (see
    `workers.explore.verification.Verifier`), each wrapped in the result cache. KeyError for
    an unknown name."""
    return tuple(make_planner(n) for n in names)
