"""Pictures in the data dir: where a scene's and a job's snapshots are kept, what their label
files hold, and the camera projection that places names on them (plain arithmetic: the API
never imports the simulator).

A picture `x.png` comes with `x.json`, written by the worker that rendered it just before the
PNG: the image size, the camera's view and projection matrices (OpenGL, column-major, as
PyBullet gives them) and each object's name with its 3-D anchor and pixel. A picture that
could not be rendered has only `x.json`, with `reason`.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

log = logging.getLogger(__name__)

Which = Literal["before", "after"]
WHICH: tuple[Which, ...] = ("before", "after")

Matrix = tuple[float, ...]


def scene_picture(data_dir: Path, scene: str) -> Path:
    """The rendered picture of `scene` in its initial state (a checked scene name)."""
    return (data_dir / "snapshots" / f"{scene}.png").resolve()


def job_picture(data_dir: Path, job_id: str, which: Which) -> Path:
    """The picture of job `job_id`'s scene before it ran or after (a checked job id)."""
    return (data_dir / "jobs" / job_id / f"{which}.png").resolve()


def labels_path(png: Path) -> Path:
    return png.with_suffix(".json")


def project(
    view: Matrix, projection: Matrix, xyz: tuple[float, float, float], width: int, height: int
) -> tuple[float, float] | None:
    """The pixel (column, row from the top) where world point `xyz` appears, or None if it is
    behind the camera. `view` and `projection` are 4x4 column-major (OpenGL)."""
    p = (float(xyz[0]), float(xyz[1]), float(xyz[2]), 1.0)
    eye = [sum(view[c * 4 + r] * p[c] for c in range(4)) for r in range(4)]
    clip = [sum(projection[c * 4 + r] * eye[c] for c in range(4)) for r in range(4)]
    if clip[3] <= 1e-9:
        return None
    x, y = clip[0] / clip[3], clip[1] / clip[3]
    return ((x + 1.0) / 2.0 * width, (1.0 - y) / 2.0 * height)


@dataclass(frozen=True)
class Label:
    """A name drawn on a picture: at pixel (`u`, `v`); `kind` is object, position or learned."""

    name: str
    u: float
    v: float
    kind: str = "object"
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def on(self, width: int, height: int, margin: float = 0.05) -> Label | None:
        """This label on a `width` x `height` picture: moved to the edge if its place is just
        outside (within `margin` of the size, e.g. the top of a shelf cut by the frame), None
        if it is further out."""
        mu, mv = margin * width, margin * height
        if not (-mu <= self.u <= width + mu and -mv <= self.v <= height + mv):
            return None
        u, v = min(max(self.u, 0.0), float(width)), min(max(self.v, 0.0), float(height))
        return Label(self.name, u, v, self.kind, self.xyz)


@dataclass(frozen=True)
class Picture:
    """A rendered picture's label file: size, camera and the labels the worker placed."""

    width: int
    height: int
    view: Matrix
    projection: Matrix
    labels: tuple[Label, ...]

    def place(self, name: str, xyz: tuple[float, float, float], kind: str) -> Label | None:
        """A label for world point `xyz` on this picture (None if behind the camera)."""
        px = project(self.view, self.projection, xyz, self.width, self.height)
        if px is None:
            return None
        return Label(name, round(px[0], 1), round(px[1], 1), kind, xyz)


def write_labels(path: Path, data: dict[str, Any]) -> None:
    """Write a label file atomically (the API never reads half a file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data))
    tmp.replace(path)


def _label(o: dict[str, Any]) -> Label:
    x, y, z = (float(v) for v in o["xyz"])
    return Label(str(o["name"]), float(o["px"][0]), float(o["px"][1]), str(o["kind"]), (x, y, z))


def read_labels(png: Path) -> tuple[Picture | None, str]:
    """The picture's labels, or None and why there are none (no file, a reason the worker
    gave, or a file that does not parse, which is logged)."""
    path = labels_path(png)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return None, ""
    except (OSError, ValueError) as exc:
        log.warning("labels %s: %s", path, exc)
        return None, "its label file does not read"
    if "reason" in data:
        return None, str(data["reason"])
    try:
        labels = tuple(_label(o) for o in data["objects"] if o.get("px") is not None)
        return (
            Picture(
                int(data["width"]),
                int(data["height"]),
                tuple(float(v) for v in data["view"]),
                tuple(float(v) for v in data["projection"]),
                labels,
            ),
            "",
        )
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        log.warning("labels %s: %s", path, exc)
        return None, "its label file does not read"


def job_picture_missing(
    data_dir: Path, job_id: str, which: Which, physics_free: bool, status: str
) -> str:
    """Why job `job_id` has no picture `which` (when `job_picture` is no file)."""
    if physics_free:
        return "the job's scene is physics-free: it has no camera, so no pictures"
    _, reason = read_labels(job_picture(data_dir, job_id, which))
    if reason:
        return reason
    if status == "queued":
        return "the job has not started yet"
    if status == "running":
        later = " (it is drawn at the end)" if which == "after" else ""
        return f"not rendered yet: the job is running{later}"
    return "none was rendered (the job ended before it got that far)"
