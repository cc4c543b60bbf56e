"""Names given on the command line (scenarios, scenes, methods, lists) resolved to what they
name, or a clear error and exit 2 (`cli_common.fail`).

Each helper imports what it looks in when it is called, so `metaskill --help` stays fast.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from metaskill.cli_common import fail

if TYPE_CHECKING:
    from scenarios.catalog import SceneInfo
    from scenarios.table import Scenario


def comma_list(text: str) -> list[str]:
    """The non-empty, stripped items of a comma-separated option value, in order."""
    return [item.strip() for item in text.split(",") if item.strip()]


def scenario(scenario_id: str) -> Scenario:
    """The scenario table's row `scenario_id`; exits if there is none."""
    from scenarios.table import UnknownScenario, get_scenario

    try:
        return get_scenario(scenario_id)
    except UnknownScenario as exc:
        fail(str(exc.args[0]))


def scenarios(ids: list[str]) -> list[Scenario]:
    """The rows `ids` of the scenario table, in order; exits at the first unknown id."""
    return [scenario(sc) for sc in ids]


def scene(name: str) -> SceneInfo:
    """The scene called `name` (the package's, or a bundle's); exits if there is none."""
    from scenarios.catalog import UnknownScene, get_scene

    try:
        return get_scene(name)
    except UnknownScene as exc:
        fail(str(exc.args[0]))


def table_ids(name: str, missing: str) -> list[str]:
    """The ids of scene `name`'s scenario table, in table order; exits with `missing` (where
    `{scene}` stands for the name) if the scene is unknown or has no table."""
    from scenarios.table import list_scenarios

    ids = [sc.id for sc in list_scenarios(scene(name).name)]
    if not ids:
        fail(missing.format(scene=name))
    return ids


def method(name: str, known: tuple[str, ...] | list[str]) -> str:
    """`name` in upper case, if it is one of the methods `known`; exits otherwise."""
    if name.upper() not in known:
        fail(f"unknown method {name!r}; known: {', '.join(known)}")
    return name.upper()


def simulated_scene(name: str, variant: str | None, physics_free: str) -> tuple[Any, Any]:
    """(world, knowledge) of the simulated scene `name` in `variant` (None: its initial
    state), seed 0; exits if the scene is unknown, physics-free (with `physics_free`, where
    `{scene}` stands for the name) or has no such variant."""
    from workers.sim.scene import open_pybullet_scene

    info = scene(name)
    if not info.simulated:
        fail(physics_free.format(scene=name))
    try:
        return open_pybullet_scene(info, variant, 0)
    except KeyError as exc:
        fail(str(exc.args[0]))
