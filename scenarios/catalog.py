"""The catalog of scenes: every bundle (a folder with a `scene.yaml`) in the package's
`scenarios/scenes/`, in the folders METASKILL_SCENES names, and in `--scenes DIR`.

A scene is a world the robot can be put in. `kind: pddl` scenes are physics-free: a ground-truth
domain and problem the world executes, and the (damaged) initial domain the robot starts with.
`kind: pybullet` scenes are simulated; their spec is read by `scenarios.rearrangement`.
This module reads data only: it imports neither PyBullet nor the workers.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from scenarios.vocabulary import DEFAULT_VOCABULARY, SceneVocabulary
from scenarios.yaml_load import read_yaml_file

log = logging.getLogger(__name__)

#: the keys of a scene.yaml's `vocabulary:` block
_VOCABULARY_KEYS = tuple(f.name for f in dataclasses.fields(SceneVocabulary))

SCENES_DIR = Path(__file__).resolve().parent / "scenes"
#: the scene of knowledge made from PDDL files given by hand (`metaskill explore --world pddl`),
#: which names no scene of the catalog: it cannot be opened, and fits any scene's objects it has
FILES_SCENE = "pddl"


def inside_bundle(folder: Path, relative: str) -> Path:
    """`folder / relative`, which must stay inside `folder` (links resolved); ValueError if
    not."""
    if not relative or Path(relative).is_absolute() or "\\" in relative:
        raise ValueError(f"{relative!r}: a path relative to the bundle is needed")
    base = folder.resolve()
    path = (base / relative).resolve()
    if not path.is_relative_to(base):
        raise ValueError(f"{relative!r} leaves the bundle")
    return path


class SceneInfo(BaseModel):
    """What every scene declares in its `scene.yaml`."""

    model_config = ConfigDict(extra="allow", frozen=True)

    name: str = Field(pattern=r"^[a-z][a-z0-9_\-]*$")
    kind: Literal["pybullet", "pddl"]
    description: str = ""
    #: physics-free scenes: the ground truth, its problem, and the robot's initial domain
    truth: str | None = None
    problem: str | None = None
    initial_domain: str | None = None
    #: the names of its domain that exploration treats specially (positions, navigation,
    #: reach, deny-listed skills, volatile and discovery predicates); the keys a scene leaves
    #: out are `SceneVocabulary.conventions`'
    vocabulary: SceneVocabulary = DEFAULT_VOCABULARY
    folder: Path = Field(default=Path("."), exclude=True)

    @model_validator(mode="before")
    @classmethod
    def _no_stale_vocabulary(cls, data: Any) -> Any:
        """A vocabulary key at the top level (where `discovery_predicates` once was) is an
        error naming its place, not an extra field nobody reads."""
        if isinstance(data, Mapping):
            stale = [k for k in _VOCABULARY_KEYS if k in data]
            if stale:
                raise ValueError(
                    f"scene {data.get('name')!r}: move {', '.join(stale)} under `vocabulary:`"
                    " in scene.yaml (a scene's vocabulary is read only from there)"
                )
        return data

    @field_validator("vocabulary", mode="before")
    @classmethod
    def _vocabulary_block(cls, value: Any) -> Any:
        """A `vocabulary:` block: the keys it gives, the conventions for the others (a
        misspelt key stays in and is refused)."""
        if isinstance(value, Mapping):
            return {**dataclasses.asdict(DEFAULT_VOCABULARY), **value}
        return value

    @property
    def simulated(self) -> bool:
        """A simulated scene (PyBullet: a camera, geometry, skills with continuous
        parameters), not a physics-free one."""
        return self.kind == "pybullet"

    def path(self, relative: str) -> Path:
        """A file of this scene's bundle; ValueError if `relative` would leave the bundle
        (absolute, `..`, or a link out of it)."""
        return inside_bundle(self.folder, relative)

    @property
    def table_file(self) -> Path | None:
        """The bundle's own scenario table, if it has one."""
        path = self.folder / "scenarios.yaml"
        return path if path.is_file() else None

    def read(self, relative: str | None) -> str:
        if relative is None:
            raise ValueError(f"scene {self.name} declares no such file")
        return self.path(relative).read_text()


class UnknownScene(KeyError):
    """No scene of that name."""


class SceneBundleError(ValueError):
    """A scene bundle that cannot be loaded; the message names the file and the field."""


#: environment variable: folders of scene bundles (or bundles), separated by os.pathsep
SCENES_ENV = "METASKILL_SCENES"
_extra_dirs: list[Path] = []
#: where uploaded scenes come from (the database's bundles, copied locally): a callable that
#: returns their folders, asked when a scene is not known and at most every few seconds
_source: dict[str, Any] = {"fn": None, "at": 0.0, "dirs": []}
SOURCE_MAX_AGE_S = 5.0


def register_scene_source(fn: Callable[[], list[Path]] | None) -> None:
    """Load scenes also from the folders `fn()` returns (uploaded bundles); None: stop."""
    _source.update(fn=fn, at=0.0, dirs=[])
    _scenes.cache_clear()


def refresh_scene_source(force: bool = False, now: bool = False) -> bool:
    """Ask the registered source again if its answer is old (`force`: older than a second,
    `now`: at once, after an upload); whether the catalog changed."""
    fn = _source["fn"]
    age = time.monotonic() - _source["at"]
    # forced (an unknown name) at most once a second: unknown names cannot flood the database
    limit = 0.0 if now else 1.0 if force else SOURCE_MAX_AGE_S
    if fn is None or age < limit:
        return False
    try:
        dirs = list(fn())
    except Exception as exc:  # the database is away: the scenes known so far stay
        log.warning("uploaded scenes: %s", exc)
        return False
    _source["at"] = time.monotonic()
    if dirs == _source["dirs"]:
        return False
    _source["dirs"] = dirs
    _scenes.cache_clear()
    return True


def use_scene_dirs(folders: list[Path]) -> None:
    """Load scenes from `folders` too, after the package's and the ones in METASKILL_SCENES;
    the catalog is read again (also after METASKILL_SCENES changed)."""
    _extra_dirs[:] = [Path(f) for f in folders]
    _scenes.cache_clear()


def scene_dirs() -> tuple[Path, ...]:
    """Where scenes are looked for, in order: the package's scenes, METASKILL_SCENES, then
    `use_scene_dirs`. Each is a bundle (it holds a scene.yaml) or a folder of bundles."""
    env = [Path(p) for p in os.environ.get(SCENES_ENV, "").split(os.pathsep) if p.strip()]
    return (SCENES_DIR, *env, *_extra_dirs, *_source["dirs"])


def bundles_in(folder: Path) -> list[Path]:
    """The bundle folders of a scene folder: itself if it holds a scene.yaml, else each of its
    sub-folders that does. SceneBundleError if it does not exist."""
    if not folder.is_dir():
        raise SceneBundleError(f"{folder}: no such folder of scenes ({SCENES_ENV}, --scenes)")
    if (folder / "scene.yaml").is_file():
        return [folder]
    return sorted(spec.parent for spec in folder.glob("*/scene.yaml"))


def load_bundle(folder: Path) -> SceneInfo:
    """The scene of the bundle in `folder`, checked: its scene.yaml parses and validates, its
    name is its folder's, and every file it names exists inside the bundle."""
    spec = folder / "scene.yaml"
    data = read_yaml_file(spec, SceneBundleError)
    if not isinstance(data, dict):
        raise SceneBundleError(f"{spec}: a mapping of fields is needed")
    try:
        info = SceneInfo.model_validate({**data, "folder": folder})
    except ValidationError as exc:
        raise SceneBundleError(f"{spec}: {validation_text(exc, data)}") from None
    if info.name != folder.name:
        raise SceneBundleError(
            f"{spec}: name {info.name!r} differs from its folder {folder.name!r}"
        )
    for field_name in ("truth", "problem", "initial_domain", "domain"):
        relative = getattr(info, field_name, None)
        if relative is None:
            continue
        if not isinstance(relative, str):
            raise SceneBundleError(f"{spec}: {field_name}: a file name is needed")
        try:
            path = info.path(relative)
        except ValueError as exc:
            raise SceneBundleError(f"{spec}: {field_name}: {exc}") from None
        if not path.is_file():
            raise SceneBundleError(f"{spec}: {field_name}: no file {relative!r} in the bundle")
    return info


def validation_text(exc: ValidationError, data: Any = None) -> str:
    """A pydantic error as `field.path: message; ...`; with the validated `data`, an entry of
    a list that has a name is named by it (`objects[lego].urdf`, not `objects.2.urdf`)."""
    parts = []
    for err in exc.errors():
        where, node = "", data
        for p in err["loc"]:
            if isinstance(p, int) and isinstance(node, list) and 0 <= p < len(node):
                node = node[p]
                named = node.get("name") if isinstance(node, dict) else None
                where += f"[{named}]" if isinstance(named, str) else f"[{p}]"
            else:
                node = node.get(p) if isinstance(node, dict) else None
                where += f".{p}" if where else str(p)
        parts.append(f"{where or '(top)'}: {err['msg']}")
    return "; ".join(parts)


@functools.lru_cache(maxsize=1)
def _scenes() -> dict[str, SceneInfo]:
    out: dict[str, SceneInfo] = {}
    for root in scene_dirs():
        if root == SCENES_DIR and not root.exists():
            continue
        for folder in bundles_in(root):
            info = load_bundle(folder)
            if info.name in out:
                raise SceneBundleError(
                    f"{folder}: scene {info.name!r} is also in {out[info.name].folder}; "
                    "scene names must be unique"
                )
            out[info.name] = info
    return out


def list_scenes() -> tuple[SceneInfo, ...]:
    """All scenes, sorted by name."""
    refresh_scene_source()
    return tuple(sorted(_scenes().values(), key=lambda s: s.name))


def get_scene(name: str) -> SceneInfo:
    """The scene called `name`; UnknownScene if there is none (uploaded scenes are asked
    for once more first)."""
    found = _scenes().get(name)
    if found is None and refresh_scene_source(force=True):
        found = _scenes().get(name)
    if found is None:
        known = ", ".join(sorted(_scenes())) or "none"
        raise UnknownScene(f"unknown scene {name!r}; known: {known}")
    return found
