"""Sequence refinement: the fewest key actions from which completion still reaches the goal.

Two moves, each verified by executing the re-completed sequence (prefixes come from the
execution cache, so only what changed is simulated): cut everything after the step where the
goal first held, and, from the second-to-last key action backwards, push each key action
later in the sequence (replace it by a later action) or drop it, keeping the largest change
that still reaches the goal (tried largest first, so the first success is kept).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

from domains_store.model import KnowledgeBase
from workers.explore.completion import Completion, Reached, Scope, complete_and_run
from workers.explore.context import ExplorationContext, SequenceRun
from workers.explore.step import Step

log = logging.getLogger(__name__)


def _trim(completion: Completion, run: SequenceRun) -> list[Step] | None:
    """Key actions of the sequence cut after the goal step, or None if nothing to cut."""
    g = run.goal_at
    if g is None:
        return None
    n_pre = len(completion.pre)
    if g < 0:
        return None
    if g < n_pre:
        return list(completion.pre[: g + 1])
    m = g - n_pre
    if m >= len(completion.main) - 1:
        return None
    keys = [completion.main[i] for i in completion.keys if i <= m]
    if m not in completion.keys:
        keys.append(completion.main[m])
    return keys


def cut_at_goal(completion: Completion, run: SequenceRun) -> tuple[Completion, SequenceRun]:
    """The sequence as executed up to the step where the goal first held, that step its last
    key action (no re-completion: the prefix ran, so it still reaches the goal); the input
    pair if the goal held only at the end (or before the first step, or never).

    A completion's run stops at the goal, so the steps after it never ran: discovery, which
    executes the whole sequence, would fail on them (a grasp planned for a later key action
    whose object the goal's step moved)."""
    g = run.goal_at
    if g is None or g < 0 or g >= len(completion.steps) - 1:
        return completion, run
    n_pre = len(completion.pre)
    if g < n_pre:
        # the goal held within the fill: that fill's prefix is the whole sequence
        cut = Completion((), tuple(completion.pre[: g + 1]), (g,))
    else:
        m = g - n_pre
        keys = (*(k for k in completion.keys if k < m), m)
        cut = Completion(completion.pre, tuple(completion.main[: m + 1]), keys)
    return cut, SequenceRun(g + 1, None, g, run.reason)


def _try(
    ctx: ExplorationContext,
    kb: KnowledgeBase,
    keys: Sequence[Step],
    scope: Scope,
    reached: list[Reached] | None,
) -> tuple[Completion, SequenceRun] | None:
    """`keys` completed and run, if that reaches the goal (counted as a trial)."""
    ctx.counters["refinement_trials"] += 1
    got = complete_and_run(ctx, kb, keys, scope, reached=reached)
    if got is None or not got[1].reached:
        return None
    return got


def refine_sequence(
    ctx: ExplorationContext,
    kb: KnowledgeBase,
    completion: Completion,
    run: SequenceRun,
    scope: Scope,
    reached: list[Reached] | None = None,
) -> tuple[Completion, SequenceRun]:
    """The refined completion and its run; the input pair if nothing could be removed. Each
    trial is completed and run within `scope` (see `complete_and_run`, which appends the key
    boundaries trials reach to `reached`)."""
    # Re-completing the keys cut at the goal may plan a shorter fill; if it does not reach the
    # goal, the executed prefix itself is kept.
    best = cut_at_goal(completion, run)
    trimmed = _trim(completion, run)
    if trimmed is not None:
        got = _try(ctx, kb, trimmed, scope, reached)
        if got is not None:
            best = got
    j = len(best[0].keys) - 2
    while j >= 0 and ctx.time_left() > 0:
        comp = best[0]
        keys = list(comp.key_steps)
        start, nxt = comp.keys[j], comp.keys[j + 1]
        accepted: tuple[Completion, SequenceRun] | None = None
        # Largest change first: drop the key action, then push it back less and less.
        for push in range(nxt - start, 0, -1):
            if ctx.time_left() <= 0:
                break
            if start + push >= nxt:
                trial = keys[:j] + keys[j + 1 :]
            else:
                trial = [*keys[:j], comp.main[start + push], *keys[j + 1 :]]
            got = _try(ctx, kb, trial, scope, reached)
            if got is not None:
                accepted = got
                break
        if accepted is not None:
            ctx.counters["refinement_pushbacks"] += 1
            best = accepted
            trimmed = _trim(*best)
            if trimmed is not None:
                again = _try(ctx, kb, trimmed, scope, reached)
                if again is not None:
                    best = again
        j = min(j - 1, len(best[0].keys) - 2)
    log.debug("refined to %d steps, %d key actions", len(best[0].steps), len(best[0].keys))
    return best
