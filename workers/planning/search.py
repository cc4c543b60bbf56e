"""Short-plan search in-process: optimal breadth-first (or uniform-cost) search on a budget.

Most of what sequence completion asks has a plan of one to three steps, and starting Fast
Downward's search binary alone costs about 5 ms. A search over the ground operators with
states as bit masks finds such plans in well under a millisecond, optimally (shortest, or
cheapest when costs count), so the portfolio tries it first and hands bigger tasks to Fast
Downward when the budget runs out.
"""

from __future__ import annotations

import heapq
from collections import deque
from dataclasses import dataclass
from enum import Enum

from workers.planning.grounding import GroundTask

#: Operator checks (one bit-mask test each) a call may spend, about 2 ms of CPython.
DEFAULT_BUDGET = 20_000


class Outcome(Enum):
    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"  # the whole reachable state space was searched
    BUDGET = "budget"  # gave up: the budget ran out


@dataclass(frozen=True)
class SearchResult:
    outcome: Outcome
    plan: tuple[int, ...] = ()  # operator indices
    expanded: int = 0


@dataclass(frozen=True)
class _Masks:
    pre: int
    neg: int
    add: int
    keep: int  # all bits except those deleted
    cost: int


def _masks(task: GroundTask) -> list[_Masks]:
    out = []
    for op in task.operators:
        pre = sum(1 << i for i in op.pre_pos)
        neg = sum(1 << i for i in op.pre_neg)
        add = sum(1 << i for i in op.add)
        dele = sum(1 << i for i in op.delete)
        out.append(_Masks(pre, neg, add, ~dele, op.cost))
    return out


_MASKS: dict[int, tuple[GroundTask, list[_Masks]]] = {}


def _cached_masks(task: GroundTask) -> list[_Masks]:
    hit = _MASKS.get(id(task))
    if hit is not None and hit[0] is task:
        return hit[1]
    masks = _masks(task)
    if len(_MASKS) > 64:
        _MASKS.clear()
    _MASKS[id(task)] = (task, masks)  # keeps `task` alive, so its id stays unique
    return masks


def short_plan(
    task: GroundTask,
    init: int,
    goal_pos: int,
    goal_neg: int,
    use_costs: bool = False,
    budget: int = DEFAULT_BUDGET,
) -> SearchResult:
    """Search from state `init` (bit i: atom i true) for a state with every `goal_pos` bit set
    and no `goal_neg` bit set.

    After: SOLVED with a shortest plan (cheapest when `use_costs`), UNSOLVABLE if no reachable
    state is a goal, or BUDGET once `budget` operator checks are spent."""
    masks = _cached_masks(task)
    if not masks:
        return SearchResult(Outcome.UNSOLVABLE)
    per_expansion = len(masks)
    max_expansions = max(1, budget // per_expansion)
    if use_costs:
        return _uniform_cost(masks, init, goal_pos, goal_neg, max_expansions)
    return _breadth_first(masks, init, goal_pos, goal_neg, max_expansions)


def _is_goal(state: int, goal_pos: int, goal_neg: int) -> bool:
    return state & goal_pos == goal_pos and not state & goal_neg


def _trace(parent: dict[int, tuple[int, int]], state: int) -> tuple[int, ...]:
    steps = []
    while True:
        prev, op = parent[state]
        if op < 0:
            break
        steps.append(op)
        state = prev
    return tuple(reversed(steps))


def _breadth_first(
    masks: list[_Masks], init: int, goal_pos: int, goal_neg: int, max_expansions: int
) -> SearchResult:
    # Goal test when a state is generated: the first goal found is at the least depth.
    if _is_goal(init, goal_pos, goal_neg):
        return SearchResult(Outcome.SOLVED)
    parent: dict[int, tuple[int, int]] = {init: (init, -1)}
    frontier = deque([init])
    expanded = 0
    while frontier:
        if expanded >= max_expansions:
            return SearchResult(Outcome.BUDGET, expanded=expanded)
        state = frontier.popleft()
        expanded += 1
        for i, m in enumerate(masks):
            if state & m.pre != m.pre or state & m.neg:
                continue
            nxt = (state & m.keep) | m.add
            if nxt in parent:
                continue
            parent[nxt] = (state, i)
            if nxt & goal_pos == goal_pos and not nxt & goal_neg:
                return SearchResult(Outcome.SOLVED, _trace(parent, nxt), expanded)
            frontier.append(nxt)
    return SearchResult(Outcome.UNSOLVABLE, expanded=expanded)


def _uniform_cost(
    masks: list[_Masks], init: int, goal_pos: int, goal_neg: int, max_expansions: int
) -> SearchResult:
    # Goal test when a state is expanded: then its cost is the least possible.
    parent: dict[int, tuple[int, int]] = {init: (init, -1)}
    best = {init: 0}
    frontier: list[tuple[int, int, int]] = [(0, 0, init)]
    counter = 0
    expanded = 0
    closed: set[int] = set()
    while frontier:
        g, _, state = heapq.heappop(frontier)
        if state in closed:
            continue
        if _is_goal(state, goal_pos, goal_neg):
            return SearchResult(Outcome.SOLVED, _trace(parent, state), expanded)
        if expanded >= max_expansions:
            return SearchResult(Outcome.BUDGET, expanded=expanded)
        closed.add(state)
        expanded += 1
        for i, m in enumerate(masks):
            if state & m.pre != m.pre or state & m.neg:
                continue
            nxt = (state & m.keep) | m.add
            ng = g + m.cost
            if nxt in closed or best.get(nxt, ng + 1) <= ng:
                continue
            best[nxt] = ng
            parent[nxt] = (state, i)
            counter += 1
            heapq.heappush(frontier, (ng, counter, nxt))
    return SearchResult(Outcome.UNSOLVABLE, expanded=expanded)
