"""Uploaded scene bundles in the database, and their local copies: every process that needs
a scene (the API, any worker on any machine) writes the bundle it lacks under
`<data dir>/scenes/<hash>/<name>/` and adds those folders to the scene catalog."""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from domains_store.db.models import SceneBundle
from domains_store.scene_bundles import Limits, unpack

log = logging.getLogger(__name__)


def bundles_root(data_dir: Path) -> Path:
    return data_dir / "scenes"


def save_bundle(session: Session, name: str, data: bytes, by: str | None) -> SceneBundle:
    """Store bundle `data` (a packed tar.gz) as scene `name` (the caller commits)."""
    row = SceneBundle(
        name=name,
        content_hash=hashlib.sha256(data).hexdigest(),
        data=data,
        size=len(data),
        created_by=by,
    )
    session.add(row)
    return row


def local_copy(data_dir: Path, name: str, digest: str) -> Path:
    """Where bundle `name` of hash `digest` is kept locally (a folder holding the bundle)."""
    return bundles_root(data_dir) / digest[:32]


def sync_bundles(sessions: sessionmaker[Session], data_dir: Path) -> list[Path]:
    """Make sure every stored bundle has its local copy; the folders to load scenes from.
    A copy is written once (to a temporary folder, then renamed: a half-written bundle is
    never seen)."""
    with sessions() as session:
        stored = session.execute(select(SceneBundle.name, SceneBundle.content_hash)).all()
    folders = []
    for name, digest in stored:
        folder = local_copy(data_dir, name, digest)
        if not (folder / name / "scene.yaml").is_file():
            with sessions() as session:
                data = session.scalar(select(SceneBundle.data).where(SceneBundle.name == name))
            if data is None:
                continue
            _write(folder, name, data)
        folders.append(folder)
    return folders


def _write(folder: Path, name: str, data: bytes) -> None:
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".partial-", dir=folder.parent))
    try:
        unpack(data, tmp / name, Limits())
        try:
            tmp.rename(folder)
        except OSError:  # another process wrote it meanwhile: theirs is the same bytes
            if not (folder / name / "scene.yaml").is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    log.info("scene bundle %s copied to %s", name, folder)


def scene_source(database_url: str, data_dir: Path) -> Callable[[], list[Path]]:
    """A source of uploaded scenes for `scenarios.catalog.register_scene_source`: the local
    copies of the bundles stored in `database_url` (an engine per process: work horses are
    forks)."""
    from domains_store.db.engine import make_engine, make_sessionmaker

    made: dict[int, sessionmaker[Session]] = {}

    def folders() -> list[Path]:
        pid = os.getpid()
        if pid not in made:
            made.clear()
            made[pid] = make_sessionmaker(make_engine(database_url))
        return sync_bundles(made[pid], data_dir)

    return folders
