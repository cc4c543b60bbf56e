"""Job kinds and job outcomes, each defined once: StrEnums whose values are stored and shown."""

from __future__ import annotations

import enum


class JobKind(enum.StrEnum):
    """What a job is: goal and demonstration jobs come from users; certify and practice jobs
    from the service after a commit (`domains_store.db.background`)."""

    GOAL = "goal"
    DEMONSTRATION = "demonstration"
    #: the soundness report of a new version
    CERTIFY = "certify"
    #: the sibling goals of the meta-actions a new version added or changed
    PRACTICE = "practice"


#: the kinds of job users submit (the others the service gives itself)
USER_KINDS = (JobKind.GOAL, JobKind.DEMONSTRATION)


class JobOutcome(enum.StrEnum):
    """What a finished job achieved (its status says only whether it reached the goal)."""

    SOLVED_BY_PLANNING = "solved_by_planning"
    LEARNED = "learned"
    NOT_LEARNED = "not_learned"
    REACHED_BY_SEARCH = "reached_by_search"
    CANCELLED = "cancelled"
    #: a certify job stored the soundness report of its version
    CERTIFIED = "certified"
    #: a practice job tried its actions' sibling goals (whatever it kept)
    PRACTISED = "practised"
