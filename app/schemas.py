"""Request and response bodies of the API."""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, model_validator

from domains_store.defaults import DEFAULT_BUDGET_S, MAX_BUDGET_S
from domains_store.methods import DEFAULT_METHOD, METHOD_NAMES
from domains_store.names import NAME_PATTERN
from domains_store.outcomes import JobKind, JobOutcome

#: A PDDL-safe name, as `domains_store.names.check_name` accepts it.
Name = Annotated[str, StringConstraints(pattern=NAME_PATTERN, max_length=100)]
if TYPE_CHECKING:
    Method = str
else:
    #: the method table's names (`domains_store.methods`), an enum in the schema
    Method = Literal[METHOD_NAMES]
JobStatusName = Literal["queued", "running", "succeeded", "failed", "cancelled"]
#: What a finished job achieved: solved by planning with the head, learned (a verified
#: extension, stored as a new version), not learned, reached by the MCTS baseline, cancelled;
#: a certify job: certified (its version's soundness report is stored); a practice job:
#: practised (what it kept, if anything, is a new version). Goal and demonstration jobs come
#: from users; certify and practice jobs from the service after a commit. Both are the enums'
#: values (`domains_store.outcomes`), as literals in the schema.
if TYPE_CHECKING:
    JobOutcomeName = JobOutcome
    JobKindName = JobKind
else:
    JobOutcomeName = Literal[tuple(o.value for o in JobOutcome)]
    JobKindName = Literal[tuple(k.value for k in JobKind)]


class ErrorOut(BaseModel):
    detail: str | list[Any] = Field(description="What was wrong, naming the culprit.")


ScenarioId = Annotated[str, StringConstraints(pattern=r"^[a-z][a-z0-9]{0,19}$")]
Goal = Annotated[str, StringConstraints(min_length=1, max_length=2000)]


def _one_of_given(*alternatives: str) -> dict[str, Any]:
    """JSON Schema: at least one of these properties is present and not null."""
    return {
        "anyOf": [
            {"required": [name], "properties": {name: {"not": {"type": "null"}}}}
            for name in alternatives
        ]
    }


class _TaskIn(BaseModel):
    # the validator's rule, stated in the schema too: `scene` or `scenario`, `goal` or `scenario`
    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "allOf": [_one_of_given("scene", "scenario"), _one_of_given("goal", "scenario")]
        },
    )

    domain: Name | None = Field(None, description="Domain name (default: the scene's name).")
    scene: Name | None = Field(None, description="Scene to act in (see GET /scenarios).")
    scenario: ScenarioId | None = Field(
        None,
        description="A row of the scenario table (GET /scenarios): sets the scene and the "
        "variant, and the goal (and demonstration) when they are not given.",
    )
    variant: Name | None = Field(None, description="Initial-state variant of the scene.")
    goal: Goal | None = Field(
        None,
        description="PDDL literals, e.g. `(inside container1 cube1)`.",
        examples=["(inside container1 cube1)"],
    )
    method: Method = DEFAULT_METHOD
    budget_s: float = Field(
        DEFAULT_BUDGET_S, gt=0, le=MAX_BUDGET_S, description="Exploration budget, seconds."
    )
    seed: int = Field(0, ge=0, le=2**31 - 1)
    portfolio: int = Field(
        1,
        ge=1,
        le=8,
        description="Explore with this many jobs at once, seeds `seed`, `seed`+1, ... (on as "
        "many workers as are free): the first verified extension is committed, the others "
        "stop and commit nothing.",
    )

    @model_validator(mode="after")
    def _target(self) -> _TaskIn:
        if self.scene is None and self.scenario is None:
            raise ValueError("give `scene` or `scenario`")
        if self.goal is None and self.scenario is None:
            raise ValueError("give `goal` (or a `scenario` that has one)")
        if self.seed + self.portfolio - 1 > 2**31 - 1:
            raise ValueError("`seed` + `portfolio` - 1 must stay below 2**31")
        return self


class GoalIn(_TaskIn):
    """A goal for the robot."""


class DemonstrationIn(_TaskIn):
    """A goal with a demonstration of key skills (parameters may be partial)."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "allOf": [
                _one_of_given("scene", "scenario"),
                _one_of_given("goal", "scenario"),
                _one_of_given("sequence", "scenario"),
            ]
        },
    )

    sequence: list[Name] | None = Field(
        None,
        min_length=1,
        max_length=16,
        examples=[["place", "place"]],
        description="Key skills (default: the scenario's demonstration).",
    )
    parameters: list[dict[Name, Name]] = Field(
        default_factory=list, max_length=16, examples=[[{"obj": "lid1"}, {"obj": "cube1"}]]
    )

    @model_validator(mode="after")
    def _param_sizes(self) -> DemonstrationIn:
        if self.sequence is None and self.scenario is None:
            raise ValueError("give `sequence` (or a `scenario` that has a demonstration)")
        for i, p in enumerate(self.parameters):
            if len(p) > 16:
                raise ValueError(f"parameters[{i}]: at most 16 parameters")
        return self


class JobAccepted(BaseModel):
    job_id: str
    status: JobStatusName
    status_url: str
    events_url: str
    portfolio: list[str] | None = Field(
        default=None,
        description="With `portfolio` > 1: every member's job id (the first is `job_id`).",
    )


class JobOut(BaseModel):
    id: str
    kind: JobKindName
    domain: str
    scene: str
    status: JobStatusName
    outcome: JobOutcomeName | None = Field(
        default=None,
        description="What the job achieved once finished; a job succeeds only if its goal was "
        "reached (solved_by_planning, learned, reached_by_search).",
    )
    request: dict[str, Any]
    progress: dict[str, Any]
    result: dict[str, Any] | None
    error: str | None
    base_version: int | None
    result_version: int | None
    attempts: int
    cancel_requested: bool
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    submitted_by: str | None = Field(
        default=None, description="The user who submitted it (null: the service, or nobody)."
    )
    cancelled_by: str | None = Field(default=None, description="The user who cancelled it.")


class JobPage(BaseModel):
    items: list[JobOut]
    total: int
    offset: int
    limit: int


class DomainOut(BaseModel):
    name: str
    scene: str
    head: int = Field(description="Number of the head version (0: none yet).")
    versions: int
    updated_at: datetime
    forked_from: str | None = Field(
        default=None, description="The domain this one was forked from (its version 1 is it)."
    )
    forked_version: int | None = Field(default=None, description="The version it was forked at.")
    created_by: str | None = Field(default=None, description="The user who made it.")
    archived_at: datetime | None = Field(
        default=None, description="When it was archived (no new jobs; versions stay readable)."
    )
    archived_by: str | None = None


class DomainIn(BaseModel):
    """A new domain: a version history of the robot's knowledge of one scene."""

    model_config = ConfigDict(extra="forbid")

    name: Name = Field(description="The domain's name (goals name it in `domain`).")
    scene: Name = Field(description="The scene it is about (see GET /scenarios).")


class DomainPatch(BaseModel):
    """A domain's new name (every record of it follows)."""

    model_config = ConfigDict(extra="forbid")
    name: Name = Field(description="The new name.")


class DomainPage(BaseModel):
    items: list[DomainOut]
    total: int
    offset: int
    limit: int


class VersionSummary(BaseModel):
    number: int
    parent: int | None
    content_hash: str
    job_id: str | None
    message: str
    created_at: datetime
    made_by: str | None = Field(
        default=None, description="The user behind it: its job's submitter, or who restored it."
    )


class VersionPage(BaseModel):
    domain: str
    head: int
    items: list[VersionSummary]
    total: int
    offset: int
    limit: int


class SoundnessOut(BaseModel):
    """A version's newest certification (the `certify` job after its commit)."""

    job_id: str | None
    created_at: datetime
    sampled: int = Field(description="Goals sampled from the version's own language.")
    planned: int = Field(description="Of them, goals some planner found a plan for.")
    plans: int = Field(description="Plans tried: one per goal and planner that planned it.")
    executed_ok: int = Field(description="Of them, plans that executed and reached the goal.")
    sound: bool = Field(description="Every plan tried reached its goal.")
    by_planner: dict[str, dict[str, int]] = Field(
        description="Per planner: goals it planned (`planned`) and plans that worked."
    )
    failures: list[dict[str, Any]] = Field(description="Goal, planner and why, per failure.")
    goals: list[dict[str, Any]] = Field(description="The sampled goals, where each came from.")


class VersionOut(VersionSummary):
    domain: str
    is_head: bool
    changes: dict[str, Any]
    kb: dict[str, Any]
    soundness: SoundnessOut | None = Field(
        default=None, description="Its newest certification; null until its certify job ran."
    )


class AliasIn(BaseModel):
    """Where an alias is to point: a version of the domain, with a note on why."""

    model_config = ConfigDict(extra="forbid")
    version: int = Field(ge=1, le=10**9)
    note: str = Field(default="", max_length=500)


class AliasSettingOut(BaseModel):
    version: int
    note: str
    set_at: datetime
    set_by: str | None = None


class AliasOut(BaseModel):
    """A movable name of a version (`production`, `lab-robot-2`) and where it pointed before."""

    domain: str
    alias: str
    version: int = Field(description="The version it points at now.")
    moved: bool = Field(default=False, description="A PUT moved it (False: it pointed there).")
    history: list[AliasSettingOut] = Field(description="Its settings, newest first.")


class ForkIn(BaseModel):
    """A new domain from a version of this one."""

    model_config = ConfigDict(extra="forbid")
    name: Name = Field(description="The new domain's name.")
    version: int | None = Field(default=None, ge=1, le=10**9, description="Default: the head.")


class PracticeIn(BaseModel):
    """What to practise: meta-actions of the version (default: all of them) and the seconds
    for each one's sibling goals (default: METASKILL_PRACTICE_BUDGET_S)."""

    model_config = ConfigDict(extra="forbid")
    actions: list[Name] | None = Field(default=None, max_length=200)
    budget_s: float | None = Field(default=None, gt=0, le=MAX_BUDGET_S)


class EvidenceOut(BaseModel):
    """Executions of a version's learned actions, per action (of its definition there)."""

    domain: str
    number: int
    actions: dict[str, dict[str, Any]] = Field(
        description="Per meta-action: `ok` (executions that reached its effects), `failed`, "
        "and the newest `executions` (ok, job_id, version, goal, step, reason, at)."
    )


class DiffOut(BaseModel):
    domain: str
    from_version: int
    to_version: int
    changes: dict[str, Any] = Field(
        description="Per kind (actions, meta_actions, types, predicates, objects, positions): "
        "added, removed and changed items; plus a summary."
    )
    unified: str = Field(description="Unified diff of the rendered PDDL.")


class RestoreIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    version: int = Field(ge=1, le=10**9)


class RestoreOut(BaseModel):
    domain: str
    head: int
    created: bool
    restored_from: int


class ScenarioOut(BaseModel):
    id: str
    title: str
    scene: str
    goal: str
    initial: str
    variant: str | None
    demonstration: dict[str, Any]


class ParamOut(BaseModel):
    name: str = Field(description="Parameter name without '?' (as demonstrations name it).")
    type: str


class PredicateOut(BaseModel):
    name: str
    parameters: list[ParamOut]


class SkillOut(BaseModel):
    name: str
    parameters: list[ParamOut]


class TypeOut(BaseModel):
    name: str
    parent: str = Field(description="The supertype (`object` at the root).")


class VariantOut(BaseModel):
    name: str
    description: str


class SceneOut(BaseModel):
    """A scene and what goals and demonstrations in it may name, read from its data."""

    name: str
    kind: str = Field(description="`pybullet` (simulated) or `pddl` (physics-free).")
    description: str
    predicates: list[str] = Field(description="Predicate names (details: predicate_details).")
    skills: list[str] = Field(description="The basic skills' names (details: skill_details).")
    objects: dict[str, list[str]] = Field(description="Each object with its types.")
    snapshot_url: str | None
    default_domain: str = Field(
        description="The domain a goal without `domain` goes to (created on first use)."
    )
    predicate_details: list[PredicateOut] = Field(
        default_factory=list, description="Each predicate with its typed parameters."
    )
    skill_details: list[SkillOut] = Field(
        default_factory=list, description="Each basic skill with its typed parameters."
    )
    constants: dict[str, str] = Field(
        default_factory=dict,
        description="Names every domain of the scene has (robot, grasps, ...), with their type.",
    )
    types: list[TypeOut] = Field(default_factory=list, description="The type hierarchy.")
    positions: list[str] = Field(default_factory=list, description="Named positions known.")
    variants: list[VariantOut] = Field(
        default_factory=list, description="Initial-state variants (`variant` in a goal)."
    )


class CatalogOut(BaseModel):
    scenes: list[SceneOut]
    scenarios: list[ScenarioOut]


class HealthOut(BaseModel):
    status: Literal["ok", "degraded"]
    database: str
    redis: str
    queue: str
    #: workers whose last heartbeat is at most 15 s old
    workers: int
    #: why the status is "degraded" (empty when "ok")
    reasons: list[str] = []
