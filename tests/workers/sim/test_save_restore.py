"""Saved states restore bodies, joints and the grasp; restoring is cheap."""

from __future__ import annotations

import time

import pytest

from domains_store.model import Position
from tests.workers.sim.conftest import Sim

pytestmark = pytest.mark.sim

R = "robot1"


def test_restore_with_an_object_in_hand_restores_the_grasp(fresh: Sim) -> None:
    w = fresh.world
    fresh.run("nav-in-reach", "origin", "cube1", "grasp0", R)
    fresh.run("grasp", "cube1", "grasp0", R)
    holding = w.save()
    p = Position("t-drop", (2.7, 0.05, 0.70))
    fresh.run("nav-in-reach", "cube1", p, "grasp0", R)
    fresh.run("place", "cube1", p, "grasp0", R)
    assert fresh.holds("empty-hand", R)
    w.restore(holding)
    assert fresh.holds("in-hand", "cube1", R)
    assert fresh.holds("grasped-with", "cube1", "grasp0", R)
    assert not fresh.holds("empty-hand", R)
    # the constraint is back: the cube travels with the hand and can be placed elsewhere
    q = Position("t-cupboard", (0.05, 1.45, 0.70))
    fresh.run("nav-in-reach", "cube1", q, "grasp0", R)
    assert fresh.holds("in-hand", "cube1", R)
    fresh.run("place", "cube1", q, "grasp0", R)
    assert fresh.holds("on", "cupboard", "cube1")
    w.free(holding)
    with pytest.raises(KeyError):
        w.restore(holding)


def test_restore_to_an_empty_hand_drops_the_grasp(fresh: Sim) -> None:
    w = fresh.world
    fresh.run("nav-in-reach", "origin", "cube1", "grasp0", R)
    fresh.run("grasp", "cube1", "grasp0", R)
    w.restore(fresh.initial)
    assert w.core.held is None
    assert fresh.holds("empty-hand", R)
    assert fresh.holds("on", "table", "cube1")
    t = w.sim_time_s
    w.core.step(120)  # nothing flies off: the cube stays where it was
    assert w.sim_time_s > t
    assert fresh.holds("on", "table", "cube1")


def test_restore_is_fast(fresh: Sim) -> None:
    w = fresh.world
    n = 200
    t0 = time.perf_counter()
    for _ in range(n):
        w.restore(fresh.initial)
    assert (time.perf_counter() - t0) / n < 1e-3
