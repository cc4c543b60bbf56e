"""Scenes of a lab's own over the API: upload a bundle (POST /scenes), download any scene's
bundle (GET /scenes/{name}/bundle)."""

from __future__ import annotations

import re
import shutil
import tempfile
from pathlib import Path as FsPath
from typing import Annotated, Any

import yaml
from fastapi import APIRouter, HTTPException, Path, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response
from pydantic import BaseModel, Field, ValidationError
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError

from app.auth import actor
from app.deps import Authorized, ReadAuthorized, ServicesDep
from app.errors import DATABASE, READ_TOKEN, TOKEN, errors
from app.routes.scenarios import request_render, scene_out
from app.schemas import SceneOut
from app.state import Services
from domains_store.db.models import SceneBundle
from domains_store.db.scene_store import save_bundle
from domains_store.names import NAME_PATTERN
from domains_store.scene_bundles import BundleError, check_urdfs, pack, unpack
from scenarios.catalog import (
    SceneBundleError,
    UnknownScene,
    get_scene,
    load_bundle,
    refresh_scene_source,
    validation_text,
)
from scenarios.knowledge import SceneDataError, scene_initial_kb
from scenarios.table import list_scenarios, read_table

router = APIRouter(tags=["scenarios"])

#: what an upload may say it is (the bytes' own magic numbers decide)
BUNDLE_TYPES = (
    "application/zip",
    "application/gzip",
    "application/x-gzip",
    "application/x-tar",
    "application/octet-stream",
)
SCENE_NAME = re.compile(r"^[a-z][a-z0-9_\-]{0,62}$")
SceneName = Annotated[str, Path(pattern=NAME_PATTERN, max_length=100, description="Scene.")]


class SceneUploadOut(BaseModel):
    scene: SceneOut
    content_hash: str = Field(description="SHA-256 of the stored bundle (a reproducible tar.gz).")
    size: int = Field(description="Bytes of the stored bundle.")
    picture: str | None = Field(
        description="The scene's picture, rendered by a worker (202 with Retry-After until it "
        "is); None for a physics-free scene."
    )


@router.post(
    "/scenes",
    status_code=201,
    response_model=SceneUploadOut,
    responses=errors(
        {
            400: "Not a zip or a tar.gz.",
            **TOKEN,
            409: "A scene of that name exists, or a scenario id its table uses.",
            413: "The body is larger than METASKILL_MAX_BUNDLE_MB (20 MB by default).",
            415: "The body is not sent as application/zip or application/gzip.",
            422: "The bundle is not valid: the message names the file and the field.",
            **DATABASE,
        }
    ),
    dependencies=[Authorized],
)
async def upload_scene(request: Request, services: ServicesDep) -> SceneUploadOut:
    """Add a scene: its bundle (a folder with `scene.yaml`, its domain, an optional
    `scenarios.yaml` and its assets, docs/scenes.md) as a zip or tar.gz body. It is checked
    as `metaskill scene validate` checks its files (the physics checks run in a worker: the
    picture job), stored in the database so every worker loads the same bytes, and known to
    goals and the UI at once."""
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if ctype not in BUNDLE_TYPES:
        raise HTTPException(415, "send the bundle as application/zip or application/gzip")
    data = await request.body()
    if not data:
        raise HTTPException(400, "an empty body: send the bundle's zip or tar.gz")
    return await run_in_threadpool(_accept, services, data, actor(request))


def _accept(services: Services, data: bytes, by: str | None) -> SceneUploadOut:
    work = FsPath(tempfile.mkdtemp(prefix="metaskill-upload-"))
    try:
        folder = _checked_bundle(data, work)
        name = folder.name
        packed = pack(folder)
        with services.sessions() as session:
            if session.get(SceneBundle, name) is not None:
                raise HTTPException(409, f"a scene {name!r} exists already")
            save_bundle(session, name, packed, by)
            try:
                session.commit()
            except IntegrityError:
                raise HTTPException(409, f"a scene {name!r} exists already") from None
            row = session.get(SceneBundle, name)
            assert row is not None
            digest, size = row.content_hash, row.size
    finally:
        shutil.rmtree(work, ignore_errors=True)
    refresh_scene_source(now=True)  # copies it under the data folder, as every process does
    info = get_scene(name)
    picture = None
    if info.simulated:
        request_render(services, info)
        picture = f"/scenes/{name}/snapshot.png"
    return SceneUploadOut(
        scene=scene_out(services, info), content_hash=digest, size=size, picture=picture
    )


def _checked_bundle(data: bytes, work: FsPath) -> FsPath:
    """The upload unpacked under `work` in a folder named like its scene, with every check
    of its files done (a 4xx naming what is wrong otherwise)."""
    try:
        unpack(data, work / "upload")
    except BundleError as exc:
        status = 400 if "not a zip" in str(exc) or "not a readable" in str(exc) else 422
        if "limit" in str(exc):
            status = 413
        raise HTTPException(status, f"bundle: {exc}") from None
    try:
        spec = yaml.safe_load((work / "upload" / "scene.yaml").read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise HTTPException(422, f"scene.yaml: not YAML: {exc}") from None
    name = spec.get("name") if isinstance(spec, dict) else None
    if not isinstance(name, str) or not SCENE_NAME.match(name):
        raise HTTPException(422, "scene.yaml: name: lower-case letters, digits, - and _")
    try:
        get_scene(name)
    except UnknownScene:
        pass
    else:
        raise HTTPException(409, f"a scene {name!r} exists already")
    folder = work / name
    (work / "upload").rename(folder)
    try:
        info = load_bundle(folder)
        check_urdfs(folder)
    except (SceneBundleError, BundleError) as exc:
        raise HTTPException(422, _relative(str(exc), work)) from None
    try:
        scene_initial_kb(info)
    except SceneDataError as exc:
        cause = exc.__cause__
        text = validation_text(cause, spec) if isinstance(cause, ValidationError) else str(exc)
        raise HTTPException(422, _relative(f"scene.yaml: {text}", work)) from None
    except (ValidationError, ValueError, KeyError) as exc:
        text = validation_text(exc, spec) if isinstance(exc, ValidationError) else str(exc)
        raise HTTPException(422, _relative(f"scene.yaml: {text}", work)) from None
    if info.table_file is not None:
        try:
            table = read_table(info.table_file, name)
        except SceneBundleError as exc:
            raise HTTPException(422, _relative(str(exc), work)) from None
        taken = {sc.id for sc in list_scenarios()} & {sc.id for sc in table.scenarios}
        if taken:
            raise HTTPException(409, f"scenarios.yaml: ids {sorted(taken)} are taken by others")
    return folder


def _relative(message: str, work: FsPath) -> str:
    """A message without the server's temporary folder in it."""
    return message.replace(str(work) + "/", "").replace(str(work), "")


@router.get(
    "/scenes/{name}/bundle",
    responses=errors({404: "No such scene.", 422: "A bad name.", **READ_TOKEN, **DATABASE})
    | {200: {"content": {"application/gzip": {}}, "description": "The bundle as a tar.gz."}},
    dependencies=[ReadAuthorized],
)
def download_bundle(name: SceneName, services: ServicesDep) -> Response:
    """Any scene's bundle as a tar.gz: an uploaded one as stored, a shipped one packed from
    its folder (`metaskill scene new` and an upload take it as it is)."""
    with services.sessions() as session:
        data = session.scalar(select(SceneBundle.data).where(SceneBundle.name == name))
    if data is None:
        try:
            info = get_scene(name)
        except UnknownScene as exc:
            raise HTTPException(404, str(exc.args[0])) from None
        data = pack(info.folder)
    headers: dict[str, Any] = {"Content-Disposition": f'attachment; filename="{name}.tar.gz"'}
    return Response(data, media_type="application/gzip", headers=headers)
