"""Request and response bodies of the API."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, model_validator

#: A PDDL-safe name, as `domains_store.names.check_name` accepts it.
Name = Annotated[str, StringConstraints(pattern=r"^[a-z][a-z0-9_\-]{0,99}$", max_length=100)]
Method = Literal["OA", "ONA", "OFL", "OFLA", "OD", "MCTS"]
JobStatusName = Literal["queued", "running", "succeeded", "failed", "cancelled"]
#: What a finished job achieved: solved by planning with the head, learned (a verified
#: extension, stored as a new version), not learned, reached by the MCTS baseline, cancelled.
JobOutcomeName = Literal[
    "solved_by_planning", "learned", "not_learned", "reached_by_search", "cancelled"
]


class ErrorOut(BaseModel):
    detail: str | list[Any] = Field(description="What was wrong, naming the culprit.")


ScenarioId = Annotated[str, StringConstraints(pattern=r"^[a-z][a-z0-9]{0,19}$")]
Goal = Annotated[str, StringConstraints(min_length=1, max_length=2000)]


class _TaskIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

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
    method: Method = "OFL"
    budget_s: float = Field(900.0, gt=0, le=3600, description="Exploration budget, seconds.")
    seed: int = Field(0, ge=0, le=2**31 - 1)

    @model_validator(mode="after")
    def _target(self) -> _TaskIn:
        if self.scene is None and self.scenario is None:
            raise ValueError("give `scene` or `scenario`")
        if self.goal is None and self.scenario is None:
            raise ValueError("give `goal` (or a `scenario` that has one)")
        return self


class GoalIn(_TaskIn):
    """A goal for the robot."""


class DemonstrationIn(_TaskIn):
    """A goal with a demonstration of key skills (parameters may be partial)."""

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


class JobOut(BaseModel):
    id: str
    kind: Literal["goal", "demonstration"]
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


class VersionPage(BaseModel):
    domain: str
    head: int
    items: list[VersionSummary]
    total: int
    offset: int
    limit: int


class VersionOut(VersionSummary):
    domain: str
    is_head: bool
    changes: dict[str, Any]
    kb: dict[str, Any]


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


class SceneOut(BaseModel):
    name: str
    kind: str
    description: str
    predicates: list[str]
    skills: list[str]
    objects: dict[str, list[str]]
    snapshot_url: str | None


class CatalogOut(BaseModel):
    scenes: list[SceneOut]
    scenarios: list[ScenarioOut]


class HealthOut(BaseModel):
    status: Literal["ok", "degraded"]
    database: str
    redis: str
    queue: str
    workers: int
