"""The navigation rules of key-action drawing (`draw_key_actions`)."""

from __future__ import annotations

import itertools
import random

from workers.explore.sampling import draw_key_actions

NAV = frozenset({"nav-at", "nav-in-reach"})
ALLOWED = ("grasp", "nav-at", "nav-in-reach", "place")


def test_no_navigation_follows_a_navigation() -> None:
    rng = random.Random(0)
    for _ in range(500):
        keys = draw_key_actions(rng, ALLOWED, 4, NAV, before="nav-at")
        assert keys[0] not in NAV
        assert not any(a in NAV and b in NAV for a, b in itertools.pairwise(keys))


def test_nothing_of_not_last_is_drawn_last() -> None:
    rng = random.Random(1)
    last = [draw_key_actions(rng, ALLOWED, 3, NAV, not_last=NAV)[-1] for _ in range(300)]
    assert not set(last) & NAV
    last = [draw_key_actions(rng, ALLOWED, 3, NAV, not_last=frozenset())[-1] for _ in range(300)]
    assert set(last) & NAV  # still drawn when the goal is about where the robot is


def test_no_navigation_right_before_a_given_navigation() -> None:
    rng = random.Random(2)
    for _ in range(300):
        keys = draw_key_actions(rng, ALLOWED, 2, NAV, after="nav-in-reach", not_last=NAV)
        assert keys[-1] not in NAV


def test_all_skills_still_drawn_and_navigation_only_pools_kept() -> None:
    rng = random.Random(3)
    seen = {a for _ in range(300) for a in draw_key_actions(rng, ALLOWED, 4, NAV)}
    assert seen == set(ALLOWED)
    # where only navigation is allowed, the rules give way rather than leave nothing to draw
    keys = draw_key_actions(rng, ("nav-at",), 3, NAV, before="nav-at", not_last=NAV)
    assert keys == ["nav-at"] * 3


def test_grasp_may_be_kept_from_the_end_too() -> None:
    rng = random.Random(4)
    not_last = NAV | {"grasp"}
    last = [draw_key_actions(rng, ALLOWED, 2, NAV, not_last=not_last)[-1] for _ in range(200)]
    assert set(last) == {"place"}
    # a given key action follows: the last drawn one is not last in the sample
    last = [
        draw_key_actions(rng, ALLOWED, 2, NAV, after="place", not_last=not_last)[-1]
        for _ in range(200)
    ]
    assert {"grasp", "nav-at"} <= set(last)
