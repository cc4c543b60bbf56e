"""The web UI's pages under /ui/: server-rendered (Jinja2), with a little JavaScript of our own
for what is live (a job's events, forms, restore). Everything is served by the app itself."""

from __future__ import annotations

import hmac
import logging
import re
from pathlib import Path
from typing import Annotated, Any, get_args

from fastapi import APIRouter, Depends, FastAPI, HTTPException, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from fastapi.templating import Jinja2Templates
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.auth import (
    SESSION_COOKIE,
    Require,
    Role,
    current_session,
    safe_next,
)
from app.deps import ServicesDep, SessionDep
from app.routes.health import workers_alive
from app.routes.scenarios import request_render, scene_out
from app.routes.snapshots import physics_free
from app.schemas import JobKindName, JobOutcomeName, JobStatusName
from app.state import Services
from app.ui import bench, cards, catalog, diffview, views
from domains_store.db.evidence import evidence_of
from domains_store.db.models import (
    TERMINAL,
    Domain,
    DomainVersion,
    Job,
    Webhook,
    WebhookDelivery,
)
from domains_store.db.registry import aliases
from domains_store.db.store import DomainNotFound, count_domains, find_jobs, get_domain
from domains_store.model import KnowledgeBase
from domains_store.names import NAME_PATTERN
from domains_store.outcomes import USER_KINDS, JobKind, JobOutcome
from domains_store.snapshots import (
    WHICH,
    job_picture,
    job_picture_missing,
    read_labels,
    scene_picture,
)
from scenarios.catalog import SceneInfo, UnknownScene, get_scene, list_scenes

log = logging.getLogger(__name__)

HERE = Path(__file__).resolve().parent
templates = Jinja2Templates(directory=HERE / "templates")
templates.env.filters["when"] = lambda d: d.strftime("%Y-%m-%d %H:%M:%S UTC") if d else ""
templates.env.filters["short"] = lambda s: str(s)[:8]

router = APIRouter(prefix="/ui", include_in_schema=False)

_NAME = NAME_PATTERN
_JOB = r"^[0-9a-f\-]{1,36}$"
#: the kinds of job the submit page makes
_USER_KIND = f"^({'|'.join(USER_KINDS)})$"


#: sign-in and sign-out: open to everyone
access = APIRouter(prefix="/ui", include_in_schema=False)


def install(app: FastAPI, dependencies: list[Any] | None = None) -> None:
    """The pages (each with `dependencies`, e.g. the read check), sign-in and sign-out, their
    static files at /ui/static, and `/` sending a browser to /ui/."""
    app.include_router(router, dependencies=dependencies)
    app.include_router(access)
    app.mount("/ui/static", StaticFiles(directory=HERE / "static"), name="ui-static")

    @app.get("/", include_in_schema=False)
    def _root() -> RedirectResponse:
        return RedirectResponse("/ui/", status_code=307)


def page(request: Request, template: str, status_code: int = 200, **context: Any) -> HTMLResponse:
    """Template `template` rendered with `context` (and what every page needs)."""
    return templates.TemplateResponse(
        request, template, {"auth": _auth(request), **context}, status_code=status_code
    )


def _auth(request: Request) -> dict[str, Any]:
    """What the pages show of who is signed in: the user (None when nothing is enforced or
    nobody is signed in), whether by the session cookie, and its CSRF token."""
    services: Services = request.app.state.services
    if not services.directory.enforced:
        return {"enforced": False, "user": None, "via_cookie": False, "csrf": ""}
    user, session = current_session(request)
    here = request.url.path + (f"?{request.url.query}" if request.url.query else "")
    return {
        "here": here,
        "enforced": True,
        "user": user,
        "via_cookie": session is not None,
        "csrf": session.csrf if session is not None else "",
    }


@access.get("/login", response_class=HTMLResponse)
def login_page(
    request: Request, next_url: Annotated[str | None, Query(alias="next", max_length=2000)] = None
) -> HTMLResponse:
    return page(request, "login.html", title="sign in", next_url=safe_next(next_url))


@access.post("/login", response_class=HTMLResponse)
async def login(request: Request) -> Response:
    """A form's token in, the session cookie out (and off to `next`); a wrong token gets the
    form again with a 401."""
    services: Services = request.app.state.services
    form = await request.form()
    token = str(form.get("token", "")).strip()
    next_url = safe_next(str(form.get("next", "")))
    user = services.directory.by_token(token) if token else None
    if user is None:
        return page(
            request,
            "login.html",
            401,
            title="sign in",
            next_url=next_url,
            error="That is not a token of this service." if token else "Enter your token.",
        )
    value, _csrf = services.ui_sessions.make(user)
    response = RedirectResponse(next_url, status_code=303)
    response.set_cookie(
        SESSION_COOKIE,
        value,
        max_age=services.ui_sessions.max_age_s,
        path="/",
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
    )
    return response


@access.post("/logout")
async def logout(request: Request) -> Response:
    """End the session (the form repeats its CSRF token: no page elsewhere can sign you out)."""
    services: Services = request.app.state.services
    cookie = request.cookies.get(SESSION_COOKIE)
    session = services.ui_sessions.read(cookie, services.directory) if cookie else None
    form = await request.form()
    if session is not None and not hmac.compare_digest(str(form.get("csrf", "")), session.csrf):
        raise HTTPException(403, "missing or wrong CSRF token")
    response = RedirectResponse("/ui/login", status_code=303)
    response.delete_cookie(SESSION_COOKIE, path="/", httponly=True, samesite="strict")
    return response


def not_found(request: Request, what: str) -> HTMLResponse:
    return page(request, "error.html", 404, title="Not found", message=what)


def _domain(session: Session, name: str) -> Domain | None:
    try:
        return get_domain(session, name)
    except DomainNotFound:
        return None


def kb_of(services: Services, session: Session, domain: Domain, number: int) -> KnowledgeBase:
    """Version `number`'s knowledge (cached with the API's: versions never change)."""
    key = (domain.id, number, None)
    kb: KnowledgeBase | None = services.kb_cache.get(key)
    if kb is None:
        kb = services.kb_at(session, domain.id, domain.name, number)
        services.kb_cache.put(key, kb)
    return kb


@router.get("/", response_class=HTMLResponse)
def index(request: Request, session: SessionDep) -> HTMLResponse:
    return page(
        request,
        "index.html",
        title="metaskill",
        domains=views.domain_rows(session),
        domain_total=count_domains(session),
        jobs=views.recent_jobs(session),
        scenes=list_scenes(),
    )


JOBS_PER_PAGE = 50
#: the values each filter of the jobs page may take: the API's own
_FILTERS: dict[str, tuple[str, ...]] = {
    "status": get_args(JobStatusName),
    "outcome": get_args(JobOutcomeName),
    "kind": get_args(JobKindName),
}


@router.get("/jobs", response_class=HTMLResponse)
def jobs_page(
    request: Request,
    session: SessionDep,
    status: Annotated[str | None, Query(max_length=40)] = None,
    outcome: Annotated[str | None, Query(max_length=40)] = None,
    kind: Annotated[str | None, Query(max_length=40)] = None,
    domain: Annotated[str | None, Query(max_length=100)] = None,
    page_no: Annotated[int, Query(alias="page", ge=1, le=10**7)] = 1,
) -> HTMLResponse:
    """Every job, newest first, filtered and in pages (a filter left empty is no filter)."""
    chosen = {"status": status, "outcome": outcome, "kind": kind, "domain": domain}
    chosen = {k: (v or None) for k, v in chosen.items()}
    wrong = [
        f"{k} {v!r}"
        for k, v in chosen.items()
        if v is not None and (v not in _FILTERS[k] if k in _FILTERS else not _valid(v, _NAME))
    ]
    if wrong:
        return page(request, "error.html", 422, title="Bad filter", message=f"No {wrong[0]}.")
    rows, total = find_jobs(
        session, offset=(page_no - 1) * JOBS_PER_PAGE, limit=JOBS_PER_PAGE, **chosen
    )
    pages = max(1, -(-total // JOBS_PER_PAGE))
    query = {k: v for k, v in chosen.items() if v is not None}
    return page(
        request,
        "jobs.html",
        title="jobs",
        nav="jobs",
        jobs=[views.job_row(j) for j in rows],
        total=total,
        page_no=min(page_no, pages),
        pages=pages,
        filters=_FILTERS,
        chosen=chosen,
        query=query,
        domains=[r.name for r in views.domain_rows(session)],
    )


@router.get("/domains/{name}", response_class=HTMLResponse)
def domain_page(
    request: Request,
    name: str,
    services: ServicesDep,
    session: SessionDep,
    page_no: Annotated[int, Query(alias="page", ge=1, le=10**7)] = 1,
) -> HTMLResponse:
    d = _domain(session, name) if _valid(name, _NAME) else None
    if d is None:
        return not_found(request, f"No domain {name!r}.")
    kb = kb_of(services, session, d, d.head_number) if d.head_number else None
    evidence = evidence_of(session, d.name, kb.domain) if kb else {}
    return page(
        request,
        "domain.html",
        title=f"domain {d.name}",
        domain=d,
        timeline=views.timeline(session, d, page_no),
        soundness=views.soundness_for(session, d, d.head_number) if d.head_number else None,
        aliases=aliases(session, d),
        cards=cards.cards(kb, evidence) if kb else [],
        goals=cards.goals(kb) if kb else [],
        positions=kb.positions if kb else (),
        max_positions=views.MAX_POSITIONS,
        jobs=views.recent_jobs(session, d.name, 10),
    )


@router.get("/domains/{name}/diff", response_class=HTMLResponse)
def diff_page(
    request: Request,
    name: str,
    services: ServicesDep,
    session: SessionDep,
    from_: Annotated[int | None, Query(alias="from", ge=1, le=10**9)] = None,
    to: Annotated[int | None, Query(ge=1, le=10**9)] = None,
) -> HTMLResponse:
    d = _domain(session, name) if _valid(name, _NAME) else None
    if d is None:
        return not_found(request, f"No domain {name!r}.")
    if d.head_number == 0:
        return not_found(request, f"Domain {name!r} has no version yet.")
    to = to or d.head_number
    from_ = from_ or max(1, to - 1)
    for n in (from_, to):
        if n > d.head_number:
            head = d.head_number
            return not_found(request, f"Domain {name!r} has no version {n} (head: v{head}).")
    old, new = kb_of(services, session, d, from_), kb_of(services, session, d, to)
    made = session.scalar(
        select(DomainVersion).where(DomainVersion.domain_id == d.id, DomainVersion.number == to)
    )
    return page(
        request,
        "diff.html",
        title=f"{d.name}: v{from_} → v{to}",
        domain=d,
        a=from_,
        b=to,
        diff=diffview.diff_view(old, new),
        made_by=made.job_id if made is not None else None,
        message=made.message if made is not None else "",
        soundness_a=views.soundness_for(session, d, from_),
        soundness_b=views.soundness_for(session, d, to),
    )


def _pictures(services: Services, job: Job) -> list[dict[str, Any]]:
    """Before and after: URL and labels, or why there is no picture."""
    out = []
    free = physics_free(job.scene)
    for which in WHICH:
        png = job_picture(services.settings.data_dir, job.id, which)
        if png.is_file():
            pic, _ = read_labels(png)
            out.append({"which": which, "src": f"/jobs/{job.id}/snapshots/{which}.png", "pic": pic})
        else:
            why = job_picture_missing(services.settings.data_dir, job.id, which, free, job.status)
            out.append({"which": which, "src": None, "reason": why})
    return out


def _job_context(services: Services, session: Session, job: Job) -> dict[str, Any]:
    result = job.result or {}
    return {
        "job": job,
        "row": views.job_row(job),
        "finished": job.status in TERMINAL,
        "result": result,
        "demo": views.demonstration(session, job.id) if job.kind == JobKind.DEMONSTRATION else [],
        "pictures": _pictures(services, job),
        "physics_free": physics_free(job.scene),
        # a queued job with nobody to run it says so (and how to start a worker)
        "no_worker": job.status == "queued" and _workers_alive(services) == 0,
        "portfolio": _portfolio(session, job),
    }


def _portfolio(session: Session, job: Job) -> list[dict[str, Any]]:
    """The members of the job's portfolio (itself included) with their status and outcome;
    empty for a job alone."""
    spec = (job.request or {}).get("portfolio")
    if not isinstance(spec, dict) or not spec.get("members"):
        return []
    members = [str(m) for m in spec["members"]][:16]
    rows = {
        r.id: r
        for r in session.execute(
            select(Job.id, Job.status, Job.outcome, Job.request).where(Job.id.in_(members))
        )
    }
    out = []
    for job_id in members:
        r = rows.get(job_id)
        out.append(
            {
                "id": job_id,
                "status": r.status if r else "unknown",
                "outcome": r.outcome if r else None,
                "seed": (r.request or {}).get("seed") if r else None,
                "won": bool(r and r.outcome == JobOutcome.LEARNED),
                "this": job_id == job.id,
            }
        )
    return out


def _workers_alive(services: Services) -> int | None:
    try:
        return workers_alive(services)
    except Exception:  # Redis down: the page still shows, without the hint
        log.warning("could not count the workers", exc_info=True)
        return None


@router.get("/jobs/{job_id}", response_class=HTMLResponse)
def job_page(
    request: Request, job_id: str, services: ServicesDep, session: SessionDep
) -> HTMLResponse:
    job = session.get(Job, job_id) if _valid(job_id, _JOB) else None
    if job is None:
        return not_found(request, f"No job {job_id!r}.")
    return page(
        request, "job.html", title=f"job {job.id[:8]}", **_job_context(services, session, job)
    )


@router.get("/jobs/{job_id}/outcome", response_class=HTMLResponse)
def job_outcome(
    request: Request, job_id: str, services: ServicesDep, session: SessionDep
) -> HTMLResponse:
    """The job page's outcome section alone (the page swaps it in when the job ends)."""
    job = session.get(Job, job_id) if _valid(job_id, _JOB) else None
    if job is None:
        return not_found(request, f"No job {job_id!r}.")
    return page(request, "_outcome.html", **_job_context(services, session, job))


@router.get(
    "/webhooks",
    response_class=HTMLResponse,
    dependencies=[Depends(Require(Role.ADMIN, page=True))],
)
def webhooks_page(request: Request, session: SessionDep) -> HTMLResponse:
    """The webhooks and their newest deliveries: how each went."""
    hooks = []
    for hook in session.scalars(select(Webhook).order_by(Webhook.id)).all():
        deliveries = session.scalars(
            select(WebhookDelivery)
            .where(WebhookDelivery.webhook_id == hook.id)
            .order_by(WebhookDelivery.id.desc())
            .limit(50)
        ).all()
        fields = ("id", "url", "events", "active", "created_at")
        hooks.append({**{c: getattr(hook, c) for c in fields}, "deliveries": deliveries})
    return page(request, "webhooks.html", title="webhooks", hooks=hooks)


@router.get("/submit", response_class=HTMLResponse)
def submit_page(
    request: Request,
    services: ServicesDep,
    session: SessionDep,
    scene: Annotated[str | None, Query(pattern=_NAME)] = None,
    scenario: Annotated[str | None, Query(pattern=r"^[a-z][a-z0-9]{0,19}$")] = None,
    kind: Annotated[str, Query(pattern=_USER_KIND)] = JobKind.GOAL.value,
    domain: Annotated[str | None, Query(pattern=_NAME)] = None,
) -> HTMLResponse:
    return page(
        request,
        "submit.html",
        title="submit",
        catalog=catalog.submit_catalog(services, session),
        chosen={"scene": scene, "scenario": scenario, "kind": kind, "domain": domain},
        max_budget=services.settings.max_budget_s,
    )


@router.get("/scenes", response_class=HTMLResponse)
def scenes_page(request: Request) -> Response:
    first = list_scenes()[0].name if list_scenes() else None
    if first is None:
        return not_found(request, "No scenes.")
    return RedirectResponse(f"/ui/scenes/{first}", status_code=307)


def _scene_picture(services: Services, session: Session, name: str) -> dict[str, Any]:
    """The scene's labelled picture (`state` ready), or `rendering` (a worker was asked), or
    `none` (a physics-free scene). Learned positions of the default domain's head are added
    as markers."""
    scene = get_scene(name)
    if not scene.simulated:
        return {"state": "none"}
    png = scene_picture(services.settings.data_dir, scene.name)
    if not png.is_file():
        request_render(services, scene)
        return {"state": "rendering"}
    pic, _ = read_labels(png)
    if pic is None:  # rendered before pictures had labels: have it drawn again
        request_render(services, scene)
    labels = list(pic.labels) if pic else []
    d = _domain(session, scene.name)
    learned: list[Any] = []
    if pic is not None and d is not None and d.head_number:
        kb = kb_of(services, session, d, d.head_number)
        known = {lab.name for lab in labels}
        for p in kb.positions:
            if p.name not in known:
                placed = pic.place(p.name, p.xyz, "learned")
                if placed is not None:
                    learned.append(placed)
    return {
        "state": "ready",
        "src": f"/scenes/{scene.name}/snapshot.png",
        "pic": pic,
        "labels": labels + learned,
    }


@router.get("/scene-upload", response_class=HTMLResponse)
def scene_upload_page(request: Request, services: ServicesDep) -> HTMLResponse:
    """The form that uploads a scene bundle (POST /scenes), with the shipped scenes'
    bundles to start from."""
    return page(
        request,
        "scene_upload.html",
        title="upload a scene",
        scenes=list_scenes(),
        max_mb=services.settings.max_bundle_mb,
    )


@router.get("/scenes/{name}", response_class=HTMLResponse)
def scene_page(
    request: Request, name: str, services: ServicesDep, session: SessionDep
) -> HTMLResponse:
    scene = _scene(name)
    if scene is None:
        return not_found(request, f"No scene {name!r}.")
    d = _domain(session, scene.name)
    kb = kb_of(services, session, d, d.head_number) if d is not None and d.head_number else None
    return page(
        request,
        "scene.html",
        title=f"scene {scene.name}",
        scene=scene,
        info=scene_out(services, scene),
        scenes=list_scenes(),
        picture=_scene_picture(services, session, scene.name),
        domain=d,
        learned=kb.positions if kb else (),
    )


@router.get("/scenes/{name}/picture", response_class=HTMLResponse)
def scene_picture_fragment(
    request: Request, name: str, services: ServicesDep, session: SessionDep
) -> HTMLResponse:
    """The picture part of the scene page: 200 when rendered, 202 while a worker renders it."""
    if _scene(name) is None:
        return not_found(request, f"No scene {name!r}.")
    picture = _scene_picture(services, session, name)
    status = 202 if picture["state"] == "rendering" else 200
    return page(request, "_scene_picture.html", status, picture=picture, name=name)


@router.get("/bench", response_class=HTMLResponse)
async def bench_page(
    request: Request,
    services: ServicesDep,
    run: Annotated[str | None, Query(max_length=300)] = None,
) -> HTMLResponse:
    runs = await run_in_threadpool(bench.bench_runs, services.settings.data_dir)
    chosen = next((r for r in runs if r.name == run), runs[0] if runs else None)
    if run is not None and (chosen is None or chosen.name != run):
        return not_found(request, f"No bench run {run!r} in the data dir.")
    tables = await run_in_threadpool(chosen.tables) if chosen else []
    return page(
        request,
        "bench.html",
        title="bench",
        runs=runs,
        run=chosen,
        tables=tables,
        bench_dir=(services.settings.data_dir / bench.BENCH_DIR).resolve(),
    )


@router.get("/bench/figure.png")
def bench_figure(services: ServicesDep, run: Annotated[str, Query(max_length=300)]) -> FileResponse:
    """A run's figure; `run` must name a run found in the data dir (never a path to join)."""
    found = next((r for r in bench.bench_runs(services.settings.data_dir) if r.name == run), None)
    if found is None or found.figure is None:
        raise HTTPException(404, f"no figure for bench run {run!r}")
    return FileResponse(found.figure, media_type="image/png")


def _valid(text: str, pattern: str) -> bool:
    """True if a path part is of the form the API accepts (else the page is a 404)."""
    return re.fullmatch(pattern, text) is not None


def _scene(name: str) -> SceneInfo | None:
    if not _valid(name, _NAME):
        return None
    try:
        return get_scene(name)
    except UnknownScene:
        return None
