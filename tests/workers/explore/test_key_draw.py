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


def test_navigation_last_only_when_the_goal_is_about_it() -> None:
    rng = random.Random(1)
    last = [draw_key_actions(rng, ALLOWED, 3, NAV, navigation_last=False)[-1] for _ in range(300)]
    assert not set(last) & NAV
    last = [draw_key_actions(rng, ALLOWED, 3, NAV, navigation_last=True)[-1] for _ in range(300)]
    assert set(last) & NAV  # still drawn when the goal is about where the robot is


def test_no_navigation_right_before_a_given_navigation() -> None:
    rng = random.Random(2)
    for _ in range(300):
        keys = draw_key_actions(rng, ALLOWED, 2, NAV, after="nav-in-reach", navigation_last=False)
        assert keys[-1] not in NAV


def test_all_skills_still_drawn_and_navigation_only_pools_kept() -> None:
    rng = random.Random(3)
    seen = {a for _ in range(300) for a in draw_key_actions(rng, ALLOWED, 4, NAV)}
    assert seen == set(ALLOWED)
    # where only navigation is allowed, the rules give way rather than leave nothing to draw
    keys = draw_key_actions(rng, ("nav-at",), 3, NAV, before="nav-at", navigation_last=False)
    assert keys == ["nav-at"] * 3
