"""The simulated scene's initial knowledge read from its data (what the API checks goals
against) is the knowledge the live scene gives the robot."""

from __future__ import annotations

import pytest

from domains_store.serialize import content_hash
from scenarios.knowledge import scene_kb
from workers.worlds import open_scene

pytestmark = pytest.mark.sim


@pytest.mark.parametrize("variant", [None, "d-duck"])
def test_the_scene_data_knows_what_the_live_scene_knows(variant: str | None) -> None:
    world, live = open_scene("rearrangement", variant)
    try:
        assert scene_kb("rearrangement", variant) == live
        assert content_hash(scene_kb("rearrangement", variant)) == content_hash(live)
    finally:
        world.close()


def test_every_basic_action_of_the_scene_has_a_skill() -> None:
    from workers.sim.skills.registry import skill_names

    actions = {a.name for a in scene_kb("rearrangement").domain.actions}
    assert actions == set(skill_names())
