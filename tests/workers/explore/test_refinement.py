"""Refinement's cut at the goal: the executed prefix that reached it, its last step a key."""

from __future__ import annotations

from workers.explore.completion import Completion
from workers.explore.context import SequenceRun
from workers.explore.refinement import cut_at_goal
from workers.explore.step import Step


def _step(action: str, *args: str) -> Step:
    return Step(action, (*args, "grasp0", "robot1"))


PRE = (_step("nav-in-reach", "origin", "cube1"), _step("grasp", "cube1"))
MAIN = (
    _step("place", "cube1", "sample-1"),  # key 0: onto the lid
    _step("nav-in-reach", "sample-1", "lid1"),
    _step("grasp", "lid1"),  # key 2
    _step("nav-in-reach", "lid1", "sample-2"),
    _step("place", "lid1", "sample-2"),  # the goal holds here: the cube fell in
    _step("grasp", "cube1"),  # planned for the last key, never ran
    _step("place", "cube1", "sample-2"),  # key 6
)


def test_the_sequence_is_cut_where_the_goal_first_held() -> None:
    comp = Completion(PRE, MAIN, (0, 2, 6))
    run = SequenceRun(executed=7, failed_at=None, goal_at=6)
    cut, cut_run = cut_at_goal(comp, run)
    assert cut.pre == PRE
    assert cut.main == MAIN[:5]
    assert cut.keys == (0, 2, 4), "the goal's step is the last key action"
    assert cut.steps[-1] == _step("place", "lid1", "sample-2")
    assert cut_run.reached and cut_run.goal_at == 6 and cut_run.executed == 7
    assert cut_run.failed_at is None


def test_a_sequence_that_reached_the_goal_at_its_end_is_kept() -> None:
    comp = Completion(PRE, MAIN, (0, 2, 6))
    run = SequenceRun(executed=9, failed_at=None, goal_at=8)
    assert cut_at_goal(comp, run) == (comp, run)
    unreached = SequenceRun(executed=4, failed_at=3, goal_at=None)
    assert cut_at_goal(comp, unreached) == (comp, unreached)


def test_the_goal_held_within_the_fill() -> None:
    comp = Completion(PRE, MAIN, (0, 2, 6))
    run = SequenceRun(executed=2, failed_at=None, goal_at=1)
    cut, _ = cut_at_goal(comp, run)
    assert cut.pre == () and cut.main == PRE and cut.keys == (1,)
