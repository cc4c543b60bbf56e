"""Scenes uploaded through the API: a bundle in, checked, stored in the database, known to
goals at once, downloadable; bad bundles get a 4xx with the reason and leave nothing behind."""

from __future__ import annotations

import io
import tarfile
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select
from typer.testing import CliRunner

from app.main import create_app
from domains_store.db.models import SceneBundle
from domains_store.scene_bundles import pack
from domains_store.settings import Settings
from metaskill.cli import app as cli
from tests.app.conftest import unique

ZIP = {"content-type": "application/zip"}
GZ = {"content-type": "application/gzip"}


@pytest.fixture(scope="module")
def upload_client(settings: Settings) -> Iterator[TestClient]:
    small = settings.model_copy(update={"max_bundle_mb": 2})
    with TestClient(create_app(small, reconciler=False)) as c:
        yield c


def _bundle(tmp_path: Path, name: str) -> Path:
    """A bundle made by `metaskill scene new NAME --table` (a copy of the paper's room)."""
    out = CliRunner().invoke(cli, ["scene", "new", name, str(tmp_path / "src"), "--table"])
    assert out.exit_code == 0, out.output
    return tmp_path / "src" / name


def _tar(files: dict[str, bytes], links: dict[str, str] | None = None) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        for name, content in files.items():
            info = tarfile.TarInfo(name)
            info.size = len(content)
            tar.addfile(info, io.BytesIO(content))
        for name, target in (links or {}).items():
            info = tarfile.TarInfo(name)
            info.type, info.linkname = tarfile.SYMTYPE, target
            tar.addfile(info)
    return buf.getvalue()


def _files(folder: Path) -> dict[str, bytes]:
    return {
        f"{folder.name}/{p.relative_to(folder).as_posix()}": p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _stored(client: TestClient) -> set[str]:
    services = client.app.state.services  # type: ignore[attr-defined]
    with services.sessions() as s:
        return set(s.scalars(select(SceneBundle.name)).all())


def test_an_uploaded_scene_is_stored_known_and_downloadable(
    upload_client: TestClient, tmp_path: Path
) -> None:
    name = unique("up").replace("-", "")
    folder = _bundle(tmp_path, name)
    data = pack(folder)
    r = upload_client.post("/scenes", content=data, headers=GZ)
    assert r.status_code == 201, r.text
    out = r.json()
    assert out["scene"]["name"] == name and out["scene"]["kind"] == "pybullet"
    assert "cube1" in out["scene"]["objects"] and out["picture"] == f"/scenes/{name}/snapshot.png"
    assert name in _stored(upload_client)
    # known at once: the catalog, its scenario table, goals
    catalog = upload_client.get("/scenarios").json()
    assert name in {s["name"] for s in catalog["scenes"]}
    assert any(r["scene"] == name for r in catalog["scenarios"])
    goal = upload_client.post("/goals", json={"scene": name, "goal": "(on cupboard cube1)"})
    assert goal.status_code == 202, goal.text
    upload_client.post(f"/jobs/{goal.json()['job_id']}/cancel")
    # the same bytes back; a shipped scene's bundle too
    back = upload_client.get(f"/scenes/{name}/bundle")
    assert back.status_code == 200 and back.content == data
    assert back.headers["content-type"] == "application/gzip"
    shipped = upload_client.get("/scenes/workshop/bundle")
    assert shipped.status_code == 200
    with tarfile.open(fileobj=io.BytesIO(shipped.content)) as tar:
        assert "workshop/scene.yaml" in tar.getnames()
    assert upload_client.get("/scenes/nope/bundle").status_code == 404
    # a second upload of the name, or a shipped scene's name, is refused
    again = upload_client.post("/scenes", content=data, headers=GZ)
    assert again.status_code == 409
    # as a zip with the files at the top (no folder) it is the same scene
    other = unique("zp").replace("-", "")
    zfolder = _bundle(tmp_path, other)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for p in sorted(zfolder.rglob("*")):
            z.write(p, p.relative_to(zfolder).as_posix())
    assert upload_client.post("/scenes", content=buf.getvalue(), headers=ZIP).status_code == 201


def test_bad_bundles_get_the_reason_and_leave_nothing(
    upload_client: TestClient, tmp_path: Path, settings: Settings
) -> None:
    name = "bad" + unique("b").replace("-", "")
    folder = _bundle(tmp_path, name)
    files = _files(folder)
    spec = files[f"{name}/scene.yaml"].decode()
    before = _stored(upload_client)

    def post(data: bytes, headers: dict[str, str] = GZ) -> tuple[int, str]:
        r = upload_client.post("/scenes", content=data, headers=headers)
        return r.status_code, r.text

    assert post(b"plain text")[0] == 400
    assert post(pack(folder), {"content-type": "text/plain"})[0] == 415
    assert post(pack(folder), {"content-type": "application/json"})[0] == 415
    # more than METASKILL_MAX_BUNDLE_MB (2 here)
    assert post(b"\x1f\x8b" + b"0" * (3 * 2**20))[0] == 413
    # a zip bomb: a small zip that unpacks to 300 MB
    bomb = io.BytesIO()
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(f"{name}/scene.yaml", spec)
        z.writestr(f"{name}/big.txt", b"\0" * (300 * 2**20))
    assert len(bomb.getvalue()) < 2**20
    code, text = post(bomb.getvalue(), ZIP)
    assert code == 413 and "zip bomb" in text
    # a path out of the bundle, a link, a file of another kind
    code, text = post(_tar({**files, "../evil.yaml": b"x"}))
    assert code == 422 and "leaves the bundle" in text
    code, text = post(_tar(files, links={f"{name}/link.urdf": "/etc/passwd"}))
    assert code == 422 and "links" in text
    code, text = post(_tar({**files, f"{name}/run.sh": b"rm -rf /"}))
    assert code == 422 and "'.sh'" in text
    # a missing field, named; a URDF that is not one; a mesh from outside
    missing = {**files, f"{name}/scene.yaml": spec.replace("gravity: -9.81", "").encode()}
    code, text = post(_tar(missing))
    assert code == 422 and "gravity: Field required" in text and "/tmp" not in text
    broken = {**files, f"{name}/thing.urdf": b"<robot><link"}
    code, text = post(_tar(broken))
    assert code == 422 and "thing.urdf: not a URDF" in text
    outside = b'<robot name="x"><link name="a"><visual><geometry><mesh filename="../../x.obj"/></geometry></visual></link></robot>'
    code, text = post(_tar({**files, f"{name}/thing.urdf": outside}))
    assert code == 422 and "must be a file of the bundle" in text
    # a name taken by a shipped scene
    taken = {
        k.replace(f"{name}/", "rearrangement/"): v.replace(
            f"name: {name}".encode(), b"name: rearrangement"
        )
        for k, v in files.items()
    }
    assert post(_tar(taken))[0] == 409
    # nothing was stored, nothing copied, no upload folder left
    assert _stored(upload_client) == before
    copies = settings.data_dir / "scenes"
    assert (
        not any((p / name).exists() for p in copies.iterdir() if p.is_dir())
        if copies.exists()
        else True
    )
    assert not list(Path(tempfile_dir()).glob("metaskill-upload-*"))


def tempfile_dir() -> str:
    import tempfile

    return tempfile.gettempdir()


def test_a_worker_on_another_data_folder_runs_an_uploaded_scene(
    settings: Settings, tmp_path: Path
) -> None:
    """The API on one data folder, a worker on another (as on another machine), one database
    and Redis: the worker copies the bundle from the database and learns in the scene."""
    import subprocess
    import sys

    from tests.app.conftest import REPO, settings_env, wait_job

    own = settings.model_copy(
        update={"redis_prefix": unique("mst-up"), "data_dir": tmp_path / "api-data"}
    )
    name = "shelfup" + unique("p").replace("-", "")
    folder = tmp_path / "src"
    made = CliRunner().invoke(cli, ["scene", "new", name, str(folder), "--from", "pantry"])
    assert made.exit_code == 0, made.output
    with TestClient(create_app(own, reconciler=False)) as c:
        up = c.post("/scenes", content=pack(folder / name), headers=GZ)
        assert up.status_code == 201, up.text
        assert up.json()["scene"]["kind"] == "pddl" and up.json()["picture"] is None
        job = c.post(
            "/goals", json={"scene": name, "goal": "(inside container1 cube1)", "budget_s": 60}
        ).json()
        worker_data = tmp_path / "worker-data"
        env = settings_env(own) | {"METASKILL_DATA_DIR": str(worker_data)}
        proc = subprocess.run(
            [sys.executable, "-m", "metaskill", "worker", "--burst"],
            env=env,
            cwd=REPO,
            timeout=240,
            capture_output=True,
        )
        assert proc.returncode == 0, proc.stderr.decode()[-2000:]
        done = wait_job(c, job["job_id"], timeout=30)
        assert done["status"] == "succeeded" and done["outcome"] == "learned", done
        copies = list((worker_data / "scenes").glob(f"*/{name}/scene.yaml"))
        assert len(copies) == 1  # the worker's own copy, from the database
        assert c.get(f"/domains/{name}").json()["head"] >= 2  # learned (practice may add)
