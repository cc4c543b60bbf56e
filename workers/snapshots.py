"""Pictures of a world for the web UI, rendered where the world is open (in the worker): the
snapshot camera's PNG with a label file saying where each object appears
(`domains_store.snapshots`).

Worlds without geometry (the physics-free one) have no camera, so no pictures: nothing is
written for them.
A picture must never fail a job: a render that fails leaves a label file with the reason.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Collection, Sequence
from pathlib import Path
from typing import Any, TypeGuard

from domains_store.model import KnowledgeBase
from domains_store.snapshots import job_picture, labels_path, project, write_labels
from workers.world import GeometricWorld, World

log = logging.getLogger(__name__)

WIDTH, HEIGHT = 800, 600


def has_camera(world: object) -> TypeGuard[GeometricWorld]:
    """True if `world` can take pictures (a world with geometry has the camera)."""
    return isinstance(world, GeometricWorld)


def labels(
    world: GeometricWorld,
    width: int = WIDTH,
    height: int = HEIGHT,
    positions: Collection[str] | None = None,
) -> dict[str, Any]:
    """The label file of a picture of `world` as it is now: size, camera, each name's pixel.
    With `positions`, only those named positions are labelled (exploration leaves the places
    it sampled in the world)."""
    view, proj = world.camera(width, height)
    objects = []
    for name, kind, xyz in world.label_anchors():
        if kind == "position" and positions is not None and name not in positions:
            continue
        px = project(view, proj, xyz, width, height)
        objects.append(
            {
                "name": name,
                "kind": kind,
                "xyz": [round(float(v), 4) for v in xyz],
                "px": None if px is None else [round(px[0], 1), round(px[1], 1)],
            }
        )
    return {
        "width": width,
        "height": height,
        "view": list(view),
        "projection": list(proj),
        "objects": objects,
    }


def render(world: GeometricWorld, png: Path, positions: Collection[str] | None = None) -> None:
    """Write `png` and its label file for `world` as it is now (label file first, then the
    PNG, each atomically: a PNG that exists has its labels)."""
    write_labels(labels_path(png), labels(world, positions=positions))
    tmp = png.with_suffix(f".{os.getpid()}.tmp")
    world.snapshot_png(tmp, WIDTH, HEIGHT)
    tmp.replace(png)


def _note(png: Path, reason: str) -> None:
    """Say why there is no picture (the API shows the reason)."""
    try:
        write_labels(labels_path(png), {"reason": reason})
    except OSError as exc:
        log.warning("picture note %s: %s", png, exc)


def job_before(data_dir: Path, job_id: str, world: World) -> bool:
    """The picture of the job's scene before anything ran (nothing for a world without a
    camera); whether one was rendered."""
    if not isinstance(world, GeometricWorld):
        return False
    png = job_picture(data_dir, job_id, "before")
    try:
        render(world, png)
    except Exception as exc:  # a picture is never worth a job
        log.warning("job %s: picture before: %s", job_id, exc)
        _note(png, f"rendering failed: {type(exc).__name__}: {exc}")
        return False
    return True


def job_after(
    data_dir: Path,
    job_id: str,
    world: World,
    kb: KnowledgeBase,
    plan: Sequence[Sequence[str]],
    reached: bool,
    initial_state: int,
) -> None:
    """The picture after the job: its plan executed from the initial state (reaching a goal
    leaves the world in its initial state), then the world is put back. `reached`: the job
    reached its goal; without that, or without a plan, the label file says why there is no
    picture."""
    if not isinstance(world, GeometricWorld):
        return
    from workers.execution import execute_plan

    png = job_picture(data_dir, job_id, "after")
    if not reached:
        _note(png, "the goal was not reached: there is no scene after it to show")
        return
    if not plan:
        _note(png, "the job has no plan to run again (the search baseline keeps none)")
        return
    try:
        world.restore(initial_state)
        report = execute_plan(world, kb, [tuple(s) for s in plan], verify=False)
        if not report.success:
            failed = report.failed
            _note(png, f"the plan did not run again: {failed.reason if failed else '?'}")
            return
        render(world, png, positions=set(kb.position_index))
    except Exception as exc:  # a picture is never worth a job
        log.warning("job %s: picture after: %s", job_id, exc)
        _note(png, f"rendering failed: {type(exc).__name__}: {exc}")
    finally:
        try:
            world.restore(initial_state)
        except Exception as exc:
            log.warning("job %s: restore after the picture: %s", job_id, exc)
