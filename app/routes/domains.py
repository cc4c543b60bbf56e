"""Domains and their version history: list, one version, its PDDL, diffs, restore."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Path, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import PlainTextResponse, Response
from sqlalchemy import select
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session

from app.auth import actor
from app.deps import AdminOnly, Authorized, ServicesDep, SessionDep
from app.errors import BODY, DATABASE, TOKEN, errors
from app.schemas import (
    AliasIn,
    AliasOut,
    AliasSettingOut,
    DiffOut,
    DomainIn,
    DomainOut,
    DomainPage,
    DomainPatch,
    EvidenceOut,
    ForkIn,
    JobAccepted,
    PracticeIn,
    RestoreIn,
    RestoreOut,
    SoundnessOut,
    VersionOut,
    VersionPage,
    VersionSummary,
)
from app.state import Services
from app.submissions import create_domain, domains_full, reserved_scene
from domains_store.db import lifecycle
from domains_store.db.background import enqueue_certify, enqueue_stored, practice_job
from domains_store.db.diff import changes, pddl_diff
from domains_store.db.evidence import evidence_of, soundness_of
from domains_store.db.models import Domain, DomainVersion, VersionSoundness
from domains_store.db.registry import (
    AliasNotFound,
    DomainBusy,
    alias_history,
    aliases,
    archive_domain,
    fork_domain,
    rename_domain,
    resolve_alias,
    set_alias,
)
from domains_store.db.store import (
    DomainNotFound,
    DomainsFull,
    VersionNotFound,
    count_domains,
    count_versions,
    domains_with_counts,
    get_domain,
    get_version,
    list_versions,
    load_kb,
    restore_version,
)
from domains_store.names import NAME_PATTERN
from scenarios.catalog import UnknownScene, get_scene

router = APIRouter(prefix="/domains", tags=["domains"])

_NAME_422 = "`name` is not a domain name (lower case, digits, - and _; up to 100)."
_NO_DOMAIN = "No domain of that name."
_NO_VERSION = "No domain of that name, or it has no version of that number."

DomainName = Annotated[str, Path(pattern=NAME_PATTERN, description="Domain.")]
Number = Annotated[int, Path(ge=1, le=10**9, description="Version number.")]


def _domain(session: Session, name: str) -> Domain:
    try:
        return get_domain(session, name)
    except DomainNotFound as exc:
        raise HTTPException(404, str(exc.args[0])) from None


def _version(session: Session, domain: Domain, number: int) -> DomainVersion:
    try:
        return get_version(session, domain, number)
    except VersionNotFound as exc:
        raise HTTPException(404, str(exc.args[0])) from None


def _domain_version(session: Session, name: str, number: int) -> tuple[Domain, DomainVersion]:
    """Domain `name` and its version `number`; a 404 naming the one that does not exist."""
    d = _domain(session, name)
    return d, _version(session, d, number)


@router.get(
    "",
    response_model=DomainPage,
    responses=errors({422: "`offset` or `limit` out of range.", **DATABASE}),
)
async def list_domains(
    services: ServicesDep,
    offset: Annotated[int, Query(ge=0, le=10**6)] = 0,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    archived: Annotated[
        bool, Query(description="Archived domains too (they are left out by default).")
    ] = False,
) -> Response:
    """The domains by name with their heads, paged. The page is built once per state of the
    domains: one small query, shared by concurrent readers, tells whether it changed
    (`domains_stamp`)."""
    stamp = await services.domain_stamps.submit(None)
    key = ("domains", stamp, offset, limit, archived)
    body: bytes | None = services.page_cache.get(key)
    if body is None:
        body = await run_in_threadpool(_domains_page, services, offset, limit, archived)
        services.page_cache.put(key, body)
    return Response(body, media_type="application/json")


def _domains_page(services: Services, offset: int, limit: int, archived: bool) -> bytes:
    with services.sessions() as session:
        total = count_domains(session, archived=archived)
        rows = domains_with_counts(session, offset, limit, archived)
        items = [_domain_out(session, d, n) for d, n in rows]
    page = DomainPage(items=items, total=total, offset=offset, limit=limit)
    return page.model_dump_json().encode()


@router.post(
    "",
    status_code=201,
    response_model=DomainOut,
    responses=errors(
        {
            **BODY,
            **TOKEN,
            403: "The service holds its maximum of domains (METASKILL_MAX_DOMAINS).",
            409: "A domain of that name exists already.",
            422: "A schema violation (field errors), or an unknown scene.",
            **DATABASE,
        }
    ),
    dependencies=[Authorized],
)
def create_domain_route(
    body: DomainIn, request: Request, services: ServicesDep, session: SessionDep
) -> DomainOut:
    """Create a domain for a scene, its version 1 the scene's initial knowledge. Goals and
    demonstrations name it in `domain`; without `domain` they go to the scene's default
    domain (named like the scene), which is made on first use."""
    try:
        scene = get_scene(body.scene)
    except UnknownScene as exc:
        raise HTTPException(422, f"scene: {exc.args[0]}") from None
    existing = session.scalar(select(Domain).where(Domain.name == body.name))
    if existing is not None:
        raise HTTPException(
            409,
            f"domain {body.name!r} already exists (scene {existing.scene!r}, "
            f"head version {existing.head_number})",
        )
    create_domain(services, body.name, scene, created_by=actor(request))
    with services.sessions() as fresh:
        return _domain_out(fresh, _domain(fresh, body.name))


@router.get(
    "/{name}",
    response_model=DomainOut,
    responses=errors({404: _NO_DOMAIN, 422: _NAME_422, **DATABASE}),
)
def get_domain_route(name: DomainName, session: SessionDep) -> DomainOut:
    d = _domain(session, name)
    return _domain_out(session, d)


def _domain_out(session: Session, d: Domain, versions: int | None = None) -> DomainOut:
    return DomainOut(
        name=d.name,
        scene=d.scene,
        head=d.head_number,
        versions=count_versions(session, d) if versions is None else versions,
        updated_at=d.updated_at,
        forked_from=d.forked_from,
        forked_version=d.forked_version,
        created_by=d.created_by,
        archived_at=d.archived_at,
        archived_by=d.archived_by,
    )


@router.delete(
    "/{name}",
    response_model=DomainOut,
    responses=errors(
        {
            **TOKEN,
            404: _NO_DOMAIN,
            409: "The domain has jobs queued or running (cancel them first).",
            422: _NAME_422,
            **DATABASE,
        }
    ),
    dependencies=[AdminOnly],
)
def archive_domain_route(name: DomainName, request: Request, session: SessionDep) -> DomainOut:
    """Archive the domain: it leaves the list (`GET /domains?archived=true` shows it), takes
    no new jobs, and every version stays readable. Nothing is deleted. Archiving an archived
    domain changes nothing."""
    d = _domain(session, name)
    try:
        archive_domain(session, d, actor(request))
    except DomainBusy as exc:
        raise HTTPException(409, f"{exc.args[0]}: cancel them first") from None
    session.commit()
    return _domain_out(session, d)


@router.patch(
    "/{name}",
    response_model=DomainOut,
    responses=errors(
        {
            **BODY,
            **TOKEN,
            404: _NO_DOMAIN,
            409: "The new name is taken or reserved for a scene, or the domain has jobs queued "
            "or running.",
            422: "A bad name.",
            **DATABASE,
        }
    ),
    dependencies=[AdminOnly],
)
def rename_domain_route(
    name: DomainName,
    body: DomainPatch,
    request: Request,
    services: ServicesDep,
    session: SessionDep,
) -> DomainOut:
    """Rename the domain; its jobs, demonstrations and evidence follow. A scene's name stays
    reserved for that scene's default domain. Stored versions keep their PDDL as it was."""
    d = _domain(session, name)
    if body.name == d.name:
        return _domain_out(session, d)
    reserved = reserved_scene(body.name)
    if reserved is not None and reserved != d.scene:
        raise HTTPException(409, f"{body.name!r} is reserved for scene {reserved!r}'s domain")
    try:
        with services.write_lock:
            rename_domain(session, d, body.name, actor(request))
            session.commit()
    except ValueError as exc:
        raise HTTPException(409, str(exc)) from None
    except DomainBusy as exc:
        raise HTTPException(409, f"{exc.args[0]}: wait for them or cancel them") from None
    return _domain_out(session, d)


@router.get(
    "/{name}/versions",
    response_model=VersionPage,
    responses=errors(
        {
            404: _NO_DOMAIN,
            422: "A bad name, or `offset`, `limit` or `order` out of range.",
            **DATABASE,
        }
    ),
)
async def get_versions(
    name: DomainName,
    services: ServicesDep,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    order: Annotated[str, Query(pattern=r"^(newest|oldest)$")] = "newest",
) -> Response:
    """The history, newest first by default, paged."""
    head = await services.heads.submit(name)  # concurrent readers share one query
    if head is None:
        raise HTTPException(404, f"unknown domain {name!r}")
    # Versions are immutable and numbered 1..head, so a page is fixed once the head is known.
    key = (head.id, name, head.created_at, head.head, offset, limit, order)
    body = services.page_cache.get(key)
    if body is None:
        body = await run_in_threadpool(
            _versions_page, services, name, head.id, head.head, offset, limit, order
        )
        services.page_cache.put(key, body)
    return Response(body, media_type="application/json")


def _versions_page(
    services: Services, name: str, domain_id: int, head: int, offset: int, limit: int, order: str
) -> bytes:
    """Page `offset`/`limit` of versions 1..`head` (versions above `head`, committed since the
    head was read, are left out so that the page matches its cache key)."""
    with services.sessions() as session:
        rows = list_versions(
            session,
            domain_id,
            offset=offset,
            limit=limit,
            newest_first=order == "newest",
            up_to=head,
        )
    page = VersionPage(
        domain=name,
        head=head,
        items=[
            VersionSummary(
                number=n, parent=p, content_hash=h, job_id=j, message=m, created_at=c, made_by=b
            )
            for n, p, h, j, m, c, b in rows
        ],
        total=head,
        offset=offset,
        limit=limit,
    )
    return page.model_dump_json().encode()


@router.get(
    "/{name}/versions/{number}",
    response_model=VersionOut,
    responses=errors({404: _NO_VERSION, 422: "A bad name, or a number below 1.", **DATABASE}),
)
def get_version_route(name: DomainName, number: Number, session: SessionDep) -> VersionOut:
    """One version: its knowledge, what changed from its parent, and its newest soundness
    certification (null until the certify job after its commit has run)."""
    d, v = _domain_version(session, name, number)
    cert = soundness_of(session, d.id, [v.number]).get(v.number)
    return VersionOut(
        soundness=soundness_out(cert),
        domain=d.name,
        number=v.number,
        parent=v.parent_number,
        content_hash=v.content_hash,
        job_id=v.job_id,
        message=v.message,
        created_at=v.created_at,
        made_by=v.made_by,
        is_head=v.number == d.head_number,
        changes=v.changes,
        kb=v.kb,
    )


def soundness_out(row: VersionSoundness | None) -> SoundnessOut | None:
    """A stored certification as the API shows it."""
    if row is None:
        return None
    r = row.report
    return SoundnessOut(
        job_id=row.job_id,
        created_at=row.created_at,
        sampled=int(r.get("sampled", 0)),
        planned=int(r.get("planned", 0)),
        plans=int(r.get("plans", 0)),
        executed_ok=int(r.get("executed_ok", 0)),
        sound=bool(r.get("sound", False)),
        by_planner=dict(r.get("by_planner", {})),
        failures=list(r.get("failures", [])),
        goals=list(r.get("goals", [])),
    )


@router.get(
    "/{name}/versions/{number}/evidence",
    response_model=EvidenceOut,
    responses=errors({404: _NO_VERSION, 422: "A bad name, or a number below 1.", **DATABASE}),
)
def get_version_evidence(name: DomainName, number: Number, session: SessionDep) -> EvidenceOut:
    """The evidence of the version's learned actions: per meta-action, the executions of its
    definition in jobs (any version's with the same definition) that reached its effects and
    that failed, the newest with their jobs."""
    d, v = _domain_version(session, name, number)
    return EvidenceOut(
        domain=d.name, number=v.number, actions=evidence_of(session, d.name, load_kb(v).domain)
    )


@router.post(
    "/{name}/versions/{number}/certify",
    status_code=202,
    response_model=JobAccepted,
    responses=errors(
        {
            **TOKEN,
            404: _NO_VERSION,
            409: "Certification is off (METASKILL_CERTIFY_SAMPLES=0).",
            422: "A bad name, or a number below 1.",
            503: "The job could not be stored.",
            **DATABASE,
        }
    ),
    dependencies=[Authorized],
)
def certify_version(
    name: DomainName, number: Number, request: Request, services: ServicesDep, session: SessionDep
) -> JobAccepted:
    """Certify the version again: a `certify` job samples goals from its own language, plans
    each with the robot's planner and the soundness planners and executes every plan; the
    report is stored with the version (after each commit this runs by itself)."""
    d, _ = _domain_version(session, name, number)
    if services.settings.certify_samples <= 0:
        raise HTTPException(409, "certification is off (METASKILL_CERTIFY_SAMPLES=0)")
    job_id = enqueue_certify(
        services.sessions,
        services.background_queue,
        services.settings,
        d.name,
        d.scene,
        number,
        submitted_by=actor(request),
    )
    if job_id is None:
        raise HTTPException(503, "the certify job could not be stored")
    return JobAccepted(
        job_id=job_id,
        status="queued",
        status_url=f"/jobs/{job_id}",
        events_url=f"/jobs/{job_id}/events",
    )


@router.post(
    "/{name}/versions/{number}/practice",
    status_code=202,
    response_model=JobAccepted,
    responses=errors(
        {
            **BODY,
            **TOKEN,
            404: _NO_VERSION,
            409: "Practice is off (METASKILL_PRACTICE_BUDGET_S=0 and no budget given).",
            422: "A bad name or number, or an action the version does not have.",
            503: "The job could not be stored.",
            **DATABASE,
        }
    ),
    dependencies=[Authorized],
)
def practice_version(
    name: DomainName,
    number: Number,
    request: Request,
    services: ServicesDep,
    session: SessionDep,
    body: PracticeIn | None = None,
) -> JobAccepted:
    """Practise learned actions of the version: a `practice` job explores each one's sibling
    goals (its effects with other objects of the kinds it was learned with) with the head
    knowledge and commits what verifies as one new version (after a user's job learns, this
    runs by itself for what it added or changed)."""
    d, v = _domain_version(session, name, number)
    kb = load_kb(v)
    have = [m.name for m in kb.domain.meta_actions]
    actions = list(body.actions) if body is not None and body.actions else have
    unknown = [a for a in actions if a not in have]
    if unknown:
        raise HTTPException(422, f"version {number} has no meta-action {unknown[0]!r}")
    budget = body.budget_s if body is not None else None
    job = practice_job(
        d.name, d.scene, number, actions, services.settings, budget, submitted_by=actor(request)
    )
    if job is None:
        raise HTTPException(409, "practice is off (METASKILL_PRACTICE_BUDGET_S=0)")
    try:
        with services.sessions() as s:
            lifecycle.create(s, job)
            s.commit()
    except DBAPIError:
        raise HTTPException(503, "the practice job could not be stored") from None
    enqueue_stored(services.background_queue, job.id, job.timeout_s)
    return JobAccepted(
        job_id=job.id,
        status="queued",
        status_url=f"/jobs/{job.id}",
        events_url=f"/jobs/{job.id}/events",
    )


@router.get(
    "/{name}/versions/{number}/pddl",
    response_class=PlainTextResponse,
    responses={
        200: {"content": {"text/plain": {"schema": {"type": "string"}}}, "description": "PDDL"},
        **errors({404: _NO_VERSION, 422: "A bad name, or a number below 1.", **DATABASE}),
    },
)
def get_version_pddl(name: DomainName, number: Number, session: SessionDep) -> PlainTextResponse:
    """The version's domain as PDDL, its objects and positions as comments."""
    d, v = _domain_version(session, name, number)
    return PlainTextResponse(
        v.pddl,
        headers={"Content-Disposition": f'inline; filename="{d.name}-v{v.number}.pddl"'},
    )


@router.get(
    "/{name}/diff",
    response_model=DiffOut,
    responses=errors(
        {
            404: "No domain of that name, or no version `from` or `to`.",
            422: "A bad name, or `from`/`to` missing or below 1.",
            **DATABASE,
        }
    ),
)
def get_diff(
    name: DomainName,
    session: SessionDep,
    from_: Annotated[int, Query(alias="from", ge=1, le=10**9)],
    to: Annotated[int, Query(ge=1, le=10**9)],
) -> DiffOut:
    """What changed from version `from` to version `to`: actions, meta-actions, types,
    predicates, objects and positions added, removed or changed; and a unified PDDL diff."""
    d = _domain(session, name)
    a, b = load_kb(_version(session, d, from_)), load_kb(_version(session, d, to))
    return DiffOut(
        domain=d.name,
        from_version=from_,
        to_version=to,
        changes=changes(a, b),
        unified=pddl_diff(a, b, f"{d.name}-v{from_}.pddl", f"{d.name}-v{to}.pddl"),
    )


@router.post(
    "/{name}/restore",
    status_code=201,
    response_model=RestoreOut,
    responses=errors(
        {
            **BODY,
            **TOKEN,
            404: _NO_VERSION,
            409: "A concurrent change of the domain's head.",
            422: "A bad name, or `version` missing or below 1.",
            **DATABASE,
        }
    ),
    dependencies=[Authorized],
)
def restore(
    name: DomainName, body: RestoreIn, request: Request, services: ServicesDep, session: SessionDep
) -> RestoreOut:
    """Make a new head version equal to version `version` (nothing new if it already is)."""
    d, _ = _domain_version(session, name, body.version)
    result = restore_version(services.sessions, d.name, body.version, made_by=actor(request))
    return RestoreOut(
        domain=d.name, head=result.number, created=result.created, restored_from=body.version
    )


AliasName = Annotated[str, Path(pattern=NAME_PATTERN, description="Alias (`head` is the head).")]


def _alias_out(session: Session, d: Domain, alias: str, moved: bool = False) -> AliasOut:
    history = alias_history(session, d, alias)
    if not history:
        raise HTTPException(404, f"domain {d.name!r} has no alias {alias!r}")
    return AliasOut(
        domain=d.name,
        alias=alias,
        version=history[0].number,
        moved=moved,
        history=[
            AliasSettingOut(version=h.number, note=h.note, set_at=h.at, set_by=h.by)
            for h in history
        ],
    )


@router.get(
    "/{name}/aliases",
    response_model=list[AliasOut],
    responses=errors({404: _NO_DOMAIN, 422: _NAME_422, **DATABASE}),
)
def list_aliases(name: DomainName, session: SessionDep) -> list[AliasOut]:
    """Every alias of the domain where it points now (each with its last setting)."""
    d = _domain(session, name)
    return [
        AliasOut(
            domain=d.name,
            alias=a.name,
            version=a.number,
            history=[AliasSettingOut(version=a.number, note=a.note, set_at=a.at, set_by=a.by)],
        )
        for a in aliases(session, d)
    ]


@router.get(
    "/{name}/aliases/{alias}",
    response_model=AliasOut,
    responses=errors({404: "No such domain or alias.", 422: "A bad name.", **DATABASE}),
)
def get_alias(name: DomainName, alias: AliasName, session: SessionDep) -> AliasOut:
    """Where the alias points and where it pointed before, newest first."""
    return _alias_out(session, _domain(session, name), alias)


@router.put(
    "/{name}/aliases/{alias}",
    response_model=AliasOut,
    responses=errors(
        {
            **BODY,
            **TOKEN,
            404: _NO_VERSION,
            422: "A bad name, `head` (the head is not an alias to set), or a bad version.",
            **DATABASE,
        }
    ),
    dependencies=[Authorized],
)
def put_alias(
    name: DomainName, alias: AliasName, body: AliasIn, request: Request, session: SessionDep
) -> AliasOut:
    """Point the alias at a version (made if new, moved if not); its history keeps every
    setting. A robot then pulls `GET .../aliases/{alias}/pddl`: what is in production."""
    if alias == "head":
        raise HTTPException(422, "`head` always names the head; it cannot be set")
    d = _domain(session, name)
    try:
        moved = set_alias(session, d, alias, body.version, body.note, actor(request))
    except VersionNotFound as exc:
        raise HTTPException(404, str(exc.args[0])) from None
    session.commit()
    return _alias_out(session, d, alias, moved)


@router.get(
    "/{name}/aliases/{alias}/pddl",
    response_class=PlainTextResponse,
    responses={
        200: {"content": {"text/plain": {"schema": {"type": "string"}}}, "description": "PDDL"},
        **errors({404: "No such domain or alias.", 422: "A bad name.", **DATABASE}),
    },
)
def get_alias_pddl(name: DomainName, alias: AliasName, session: SessionDep) -> PlainTextResponse:
    """The PDDL of the version the alias points at now (`head`: the head's); its number is
    in the `X-Version` header."""
    d = _domain(session, name)
    if alias == "head":
        number = d.head_number
    else:
        try:
            number = resolve_alias(session, d, alias)
        except AliasNotFound as exc:
            raise HTTPException(404, str(exc.args[0])) from None
    v = _version(session, d, number)
    return PlainTextResponse(
        v.pddl,
        headers={
            "Content-Disposition": f'inline; filename="{d.name}-{alias}-v{v.number}.pddl"',
            "X-Version": str(v.number),
        },
    )


@router.post(
    "/{name}/fork",
    status_code=201,
    response_model=DomainOut,
    responses=errors(
        {
            **BODY,
            **TOKEN,
            403: "The service holds its maximum of domains (METASKILL_MAX_DOMAINS).",
            404: _NO_VERSION,
            409: "A domain of the new name exists already, or it is a scene's name.",
            422: "A bad name or version.",
            **DATABASE,
        }
    ),
    dependencies=[Authorized],
)
def fork(
    name: DomainName, body: ForkIn, request: Request, services: ServicesDep, session: SessionDep
) -> DomainOut:
    """A new domain of the same scene whose version 1 is a version of this one (default: the
    head); it records where it came from (`forked_from`, `forked_version`)."""
    d = _domain(session, name)
    number = body.version or d.head_number
    _version(session, d, number)
    reserved = reserved_scene(body.name)
    if reserved is not None:
        raise HTTPException(409, f"{body.name!r} is reserved for scene {reserved!r}'s domain")
    try:
        with services.write_lock:
            new = fork_domain(
                services.sessions,
                d.name,
                number,
                body.name,
                services.settings.max_domains,
                by=actor(request),
            )
    except ValueError as exc:
        raise HTTPException(409, str(exc)) from None
    except DomainsFull:
        raise domains_full(services.settings.max_domains) from None
    with services.sessions() as fresh:
        return _domain_out(fresh, get_domain(fresh, new.name))
