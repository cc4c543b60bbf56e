"""Scene bundles as bytes: unpacking an upload safely (zip or tar.gz: size-limited, no links,
nothing outside the bundle), checking its files, and packing a folder reproducibly."""

from __future__ import annotations

import gzip
import io
import shutil
import stat
import tarfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path, PurePosixPath
from typing import IO
from xml.etree import ElementTree

#: what an upload may hold at most
MAX_FILES = 500
MAX_UNPACKED_BYTES = 200 * 2**20
#: suffixes a bundle's files may have (its spec, domains, tables, assets)
ALLOWED_SUFFIXES = frozenset(
    {
        ".yaml",
        ".yml",
        ".pddl",
        ".urdf",
        ".obj",
        ".stl",
        ".dae",
        ".mtl",
        ".png",
        ".jpg",
        ".jpeg",
        ".json",
        ".txt",
        ".md",
    }
)


class BundleError(ValueError):
    """An upload that is not a bundle; the message says which file and why."""


@dataclass(frozen=True)
class Limits:
    files: int = MAX_FILES
    unpacked_bytes: int = MAX_UNPACKED_BYTES


def kind_of(data: bytes) -> str:
    """`zip` or `tar.gz`, from the bytes' own magic numbers; BundleError otherwise."""
    if data[:4] == b"PK\x03\x04":
        return "zip"
    if data[:2] == b"\x1f\x8b":
        return "tar.gz"
    raise BundleError("not a zip or a tar.gz archive")


def _member_path(name: str) -> PurePosixPath:
    """A member's path, checked: relative, no `..`, no backslashes or drive letters."""
    if not name or "\\" in name or name.startswith("/") or ":" in name.split("/")[0]:
        raise BundleError(f"{name!r}: a path inside the bundle is needed")
    path = PurePosixPath(name)
    if any(part in ("..", "") for part in path.parts if part != "."):
        raise BundleError(f"{name!r} leaves the bundle")
    return path


def _strip_top(paths: list[PurePosixPath]) -> int:
    """How many leading folders to drop: 1 when every file is under one top folder."""
    tops = {p.parts[0] for p in paths if p.parts}
    if len(tops) == 1 and all(len(p.parts) > 1 for p in paths):
        return 1
    return 0


def unpack(data: bytes, target: Path, limits: Limits = Limits()) -> None:
    """Write the bundle archived in `data` into the empty folder `target` (made): one top
    folder is dropped; links, devices, absolute or escaping paths, files of other kinds, more
    than `limits.files` files or more than `limits.unpacked_bytes` unpacked are a BundleError
    (counted as written, so a zip bomb stops at the limit). Nothing is left on error."""
    kind = kind_of(data)
    target.mkdir(parents=True)
    try:
        if kind == "zip":
            _unpack_zip(data, target, limits)
        else:
            _unpack_tar(data, target, limits)
        if not (target / "scene.yaml").is_file():
            raise BundleError("the bundle has no scene.yaml at its top")
    except BaseException:
        shutil.rmtree(target, ignore_errors=True)
        raise


def _check_entry(path: PurePosixPath, count: int, limits: Limits) -> None:
    if count > limits.files:
        raise BundleError(f"more than {limits.files} files")
    if path.suffix.lower() not in ALLOWED_SUFFIXES:
        raise BundleError(f"{path}: files of kind {path.suffix or '(none)'!r} are not taken")


def _copy_limited(src: IO[bytes], dst: Path, budget: list[int]) -> None:
    with dst.open("wb") as out:
        while True:
            chunk = src.read(65536)
            if not chunk:
                return
            budget[0] -= len(chunk)
            if budget[0] < 0:
                raise BundleError("the bundle unpacks to more than the limit (a zip bomb?)")
            out.write(chunk)


def _unpack_zip(data: bytes, target: Path, limits: Limits) -> None:
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except zipfile.BadZipFile as exc:
        raise BundleError(f"not a readable zip: {exc}") from None
    with archive:
        infos = [i for i in archive.infolist() if not i.is_dir()]
        for info in infos:
            mode = info.external_attr >> 16
            if stat.S_ISLNK(mode):
                raise BundleError(f"{info.filename}: links are not taken")
        _write_members(
            target,
            [(_member_path(i.filename), partial(archive.open, i)) for i in infos],
            limits,
        )


def _unpack_tar(data: bytes, target: Path, limits: Limits) -> None:
    try:
        archive = tarfile.open(fileobj=io.BytesIO(data), mode="r:gz")  # noqa: SIM115
    except (tarfile.TarError, OSError, EOFError) as exc:
        raise BundleError(f"not a readable tar.gz: {exc}") from None
    with archive:
        try:
            members = archive.getmembers()
        except (tarfile.TarError, OSError, EOFError) as exc:
            raise BundleError(f"not a readable tar.gz: {exc}") from None
        files = []
        for m in members:
            if m.isdir():
                continue
            if not m.isfile():
                raise BundleError(f"{m.name}: links and special files are not taken")
            files.append(m)
        _write_members(
            target,
            [(_member_path(m.name), partial(_tar_file, archive, m)) for m in files],
            limits,
        )


def _tar_file(archive: tarfile.TarFile, member: tarfile.TarInfo) -> IO[bytes]:
    src = archive.extractfile(member)
    if src is None:
        raise BundleError(f"{member.name}: cannot be read")
    return src


def _write_members(
    target: Path, members: list[tuple[PurePosixPath, Callable[[], IO[bytes]]]], limits: Limits
) -> None:
    """Write each archive member (its path in the archive, how to open it) under `target`,
    without the top folder they share, each checked (`_check_entry`) and all within the
    unpacked-size budget."""
    strip = _strip_top([path for path, _ in members])
    budget = [limits.unpacked_bytes]
    for n, (path, open_member) in enumerate(members, 1):
        _check_entry(path, n, limits)
        dst = target.joinpath(*path.parts[strip:])
        dst.parent.mkdir(parents=True, exist_ok=True)
        with open_member() as src:
            _copy_limited(src, dst, budget)


def check_urdfs(folder: Path) -> None:
    """Every URDF of the bundle is XML with a `robot` root, and every mesh it names is a file
    of the bundle (a relative path, or `package://` is refused); BundleError naming it."""
    for urdf in sorted(folder.rglob("*.urdf")):
        where = urdf.relative_to(folder)
        try:
            root = ElementTree.parse(urdf).getroot()
        except ElementTree.ParseError as exc:
            raise BundleError(f"{where}: not a URDF (XML: {exc})") from None
        if root.tag != "robot":
            raise BundleError(f"{where}: not a URDF (its root is <{root.tag}>, not <robot>)")
        for mesh in root.iter("mesh"):
            name = mesh.get("filename", "")
            if not name or "://" in name or name.startswith("/") or ".." in name.split("/"):
                raise BundleError(f"{where}: mesh {name!r} must be a file of the bundle")
            if not (urdf.parent / name).is_file():
                raise BundleError(f"{where}: mesh {name!r} is not in the bundle")


def pack(folder: Path) -> bytes:
    """The bundle in `folder` as a reproducible tar.gz (sorted, no times or owners), its files
    under a top folder named like it."""
    buf = io.BytesIO()
    # the gzip header's time too is fixed: the same files give the same bytes (and hash)
    with (
        gzip.GzipFile(fileobj=buf, mode="wb", mtime=0, compresslevel=9) as gz,
        tarfile.open(fileobj=gz, mode="w") as tar,
    ):
        for path in sorted(p for p in folder.rglob("*") if p.is_file() and not p.is_symlink()):
            relative = path.relative_to(folder)
            if relative.suffix.lower() not in ALLOWED_SUFFIXES:
                continue
            info = tarfile.TarInfo(f"{folder.name}/{relative.as_posix()}")
            content = path.read_bytes()
            info.size, info.mode, info.mtime = len(content), 0o644, 0
            tar.addfile(info, io.BytesIO(content))
    return buf.getvalue()
