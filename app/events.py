"""The events of a job's Server-Sent Events stream (GET /jobs/{id}/events): every `type` with
its fields and what it means, for the API documentation (a test keeps this list complete).

Each event is one SSE message: `id:` its number in the job's stream (send it back as
`Last-Event-ID` to resume after it), `event:` its type, `data:` a JSON object with `type` and
the fields below. The exploration's own events also carry `t` (seconds since the goal's run
started). Every emitter, in the API, the worker and the explorer, names the kind `type`."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EventType:
    """One kind of event: who sends it, what it means, and its fields."""

    name: str
    source: str
    meaning: str
    fields: tuple[tuple[str, str], ...] = ()


EVENT_TYPES: tuple[EventType, ...] = (
    EventType(
        "status",
        "API, worker",
        "The job's state changed.",
        (
            ("status", "queued | running | cancel_requested | requeued"),
            ("pid", "the worker process (with running)"),
        ),
    ),
    EventType(
        "phase",
        "worker",
        "A step of the job began.",
        (
            ("phase", "opening | planning | rechecking"),
            ("scene", "with opening"),
            ("head", "with rechecking: the head version a learned extension is re-checked on"),
        ),
    ),
    EventType(
        "planning",
        "exploration",
        "Planning with the current knowledge, before exploring.",
        (("t", "seconds"),),
    ),
    EventType(
        "exploring",
        "exploration",
        "No plan reached the goal: exploration starts.",
        (("case", "C1 (no plan) or C2 (a plan failed when executed)"), ("reason", "why")),
    ),
    EventType(
        "exploration_started",
        "exploration",
        "The explorer starts on (part of) the goal.",
        (("goal", "the literals explored for"),),
    ),
    EventType(
        "phase_started",
        "exploration",
        "An exploration phase begins (prepend, generalize, demonstration, radius-R, ...).",
        (
            ("phase", "its name"),
            ("budget_s", "seconds it may take"),
            ("relevant", "the objects it samples over"),
        ),
    ),
    EventType(
        "generalization_candidate",
        "exploration",
        "A learned action the planner proposes to reuse for this goal.",
        (("action", "its name"), ("given", "parameters bound by the goal")),
    ),
    EventType(
        "generalization_failed",
        "exploration",
        "A plan with learned actions given to other objects failed; those roles are taken back.",
        (("phase", "the phase"), ("roles", "the roles taken back"), ("reason", "why")),
    ),
    EventType(
        "iteration",
        "exploration",
        "A sampled sequence was tried (sent every few iterations).",
        (
            ("phase", "the phase"),
            ("n", "iterations so far in the phase"),
            ("length", "key actions in the sample"),
            ("...", "the phase's counters (samples, planner calls, ...)"),
        ),
    ),
    EventType(
        "length_exhausted",
        "exploration",
        "Every sample of one sequence length was tried.",
        (("phase", "the phase"), ("length", "the length left")),
    ),
    EventType(
        "phase_stuck",
        "exploration",
        "Samples keep failing at one step already known to fail: the phase is left early.",
        (("phase", "the phase"), ("step", "the failing step")),
    ),
    EventType(
        "goal_reached",
        "exploration",
        "A sampled sequence reached the goal in the world.",
        (("phase", "the phase"), ("n", "iterations"), ("sequence", "the steps executed")),
    ),
    EventType(
        "phase_finished",
        "exploration",
        "An exploration phase ended.",
        (("phase", "the phase"), ("success", "true if it reached the goal"), ("iterations", "")),
    ),
    EventType(
        "preconditions_added",
        "exploration",
        "Case C2: the action that failed gets the preconditions it was missing.",
        (("action", "the action"), ("preconditions", "the literals added")),
    ),
    EventType(
        "exploration_finished",
        "exploration",
        "The explorer stopped.",
        (
            ("success", "true if it reached the goal"),
            ("phase", "the phase that did (on success)"),
            ("new_actions", "the learned actions (on success)"),
        ),
    ),
    EventType(
        "phase_yielded",
        "exploration",
        "A phase found nothing to execute for a while and gave its time to the next.",
        (("phase", "the phase"), ("samples", "samples drawn in it")),
    ),
    EventType(
        "extension_rejected",
        "exploration",
        "A sequence reached the goal but what it would teach was rejected.",
        (("phase", "the phase"), ("reason", "why")),
    ),
    EventType(
        "verification",
        "exploration, worker",
        "One check of a candidate extension: plan with it from the initial state, execute, "
        "see the goal hold (for the goal and for every goal recorded before).",
        (
            ("goal", "the goal checked"),
            ("variant", "the initial-state variant"),
            ("ok", "true if it held"),
            ("how", "how it was reached (e.g. by planning)"),
            ("message", "in words"),
            ("plan_length", "steps of the plan"),
            ("time_s", "seconds"),
            ("role", "what the check was for (the new goal, a recorded one, a rebase)"),
        ),
    ),
    EventType(
        "record_dropped",
        "exploration",
        "A recorded goal the old knowledge fails too is no longer required.",
        (("goal", "the goal"), ("reason", "why")),
    ),
    EventType(
        "repaired",
        "exploration",
        "What exploration found was kept in another form than the first candidate: the old "
        "actions beside their changed forms, new meta-actions for the whole sequence, or "
        "weakened or narrowed until every planner's plan executes.",
        (
            ("candidate", "which candidate was kept (1, 2, ...; 0 is the first)"),
            ("repairs", "effects dropped or goals' plans fixed to make it verify"),
            ("refutations", "times it was narrowed to exclude another planner's failing plan"),
            ("message", "the same, in words"),
        ),
    ),
    EventType(
        "picture",
        "worker",
        "A picture of the job's scene was rendered (GET /jobs/{id}/snapshots/{which}.png).",
        (("which", "before (when the job starts) or after (at its end)"),),
    ),
    EventType(
        "guarded",
        "exploration",
        "Learned actions of the plan that failed (case C2) got a precondition that held where "
        "they were verified and not in this situation.",
        (("actions", "the actions guarded"),),
    ),
    EventType(
        "confined",
        "exploration",
        "New actions of a candidate broke a recorded goal: each was guarded (a precondition "
        "that held where the new goal uses it, not where it broke the old one) or, if the new "
        "goal does not use it, left out; the candidate is checked again.",
        (("actions", "what was done to each action"), ("goal", "the recorded goal it broke")),
    ),
    EventType(
        "parts",
        "exploration",
        "A goal of several literals: each literal, and whether planning with the knowledge "
        "reaches it alone; those it does not are explored one at a time, then the whole goal "
        "is verified. The result's message names what became of each (planned, learned, not "
        "reached).",
        (("literals", "per literal: `literal`, `reached_by_planning`"),),
    ),
    EventType(
        "counterexample",
        "exploration",
        "Another planner's plan with a candidate failed in execution, though the robot's own "
        "plan works (the model is not sound there): the candidate is made to exclude that "
        "plan (a learned action gets the precondition its use there lacked) and checked "
        "again, or rejected.",
        (
            ("goal", "the goal the plan was for"),
            ("planner", "the planner that made it"),
            ("message", "where and why it failed"),
            ("repaired", "what was done to the candidate (empty: it is rejected)"),
        ),
    ),
    EventType(
        "refined",
        "result",
        "The goal was not learned, but the plan that failed in execution (case C2) left the "
        "knowledge refined: its failing learned actions got the precondition their use there "
        "lacked, stored as a new version (the next such goal is explored, not failed).",
        (
            ("actions", "the actions refined"),
            ("stored", "whether a new version was stored"),
            ("version", "the version with the refinement"),
        ),
    ),
    EventType(
        "extended",
        "exploration",
        "The knowledge was extended for (part of) the goal.",
        (
            ("phase", "the phase"),
            ("goal", "the literals"),
            ("new_actions", "learned actions"),
            ("changed_actions", "actions given new preconditions or parameterizations"),
        ),
    ),
    EventType(
        "mcts",
        "exploration",
        "The MCTS baseline is searching (sent every few iterations).",
        (("phase", "MCTS"), ("n", "iterations so far")),
    ),
    EventType(
        "mcts_finished",
        "exploration",
        "The MCTS baseline stopped.",
        (("success", "true if it reached the goal"), ("n", "iterations")),
    ),
    EventType(
        "finished",
        "exploration",
        "Reaching the goal ended, with its outcome (before the job stores it).",
        (
            ("status", "the outcome"),
            ("new_actions", "learned actions"),
            ("reached", "true if the goal was reached"),
        ),
    ),
    EventType(
        "result",
        "worker",
        "The job's outcome, as GET /jobs/{id} shows it in `result`.",
        (
            ("outcome", "solved_by_planning, learned, not_learned, reached_by_search, cancelled"),
            ("message", "in words"),
            ("version", "the version planned with, or the new version"),
            ("plan", "the plan, as lists of words"),
            ("new_actions", "learned actions"),
            ("metrics", "timings and counters"),
        ),
    ),
    EventType(
        "end",
        "API, worker",
        "The last event: the job is finished; the stream closes.",
        (
            ("status", "succeeded | failed | cancelled"),
            ("result", "as in `result` (or null)"),
            ("error", "why it failed (or null)"),
        ),
    ),
)


def event_names() -> frozenset[str]:
    return frozenset(e.name for e in EVENT_TYPES)


def markdown() -> str:
    """The event types as a Markdown table (for the OpenAPI description)."""
    rows = ["| type | from | meaning | fields |", "| --- | --- | --- | --- |"]
    for e in EVENT_TYPES:
        fields = "; ".join(f"`{k}`" + (f": {v}" if v else "") for k, v in e.fields)
        rows.append(f"| `{e.name}` | {e.source} | {e.meaning} | {fields} |")
    return "\n".join(rows)
