"""Pictures for the web UI: the label file places each name where the object appears in the
rendered image (the API's projection, plain arithmetic, agrees with PyBullet's camera)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from domains_store.snapshots import read_labels
from tests.workers.sim.conftest import Sim
from workers import snapshots

pytestmark = pytest.mark.sim

W, H = 400, 300


def _colour(img: np.ndarray, u: float, v: float, radius: int = 2) -> np.ndarray:
    """The mean colour around pixel (u, v)."""
    r, c = round(v), round(u)
    patch = img[max(0, r - radius) : r + radius + 1, max(0, c - radius) : c + radius + 1]
    return patch.reshape(-1, 3).mean(axis=0)


def test_labels_sit_on_their_objects(fresh: Sim) -> None:
    world = fresh.world
    img = world.camera_image(W, H)
    data = snapshots.labels(world, W, H)
    by_name = {o["name"]: o for o in data["objects"]}
    # the anchor is the top of each object's box: the pixel just below it is the object
    red = _colour(img, by_name["cube1"]["px"][0], by_name["cube1"]["px"][1] + 2, 1)
    assert red[0] > 120 and red[0] > 2 * red[1] and red[0] > 2 * red[2], red
    top = by_name["table"]["px"]
    brown = _colour(img, top[0], top[1] + 3)
    assert brown[0] > brown[2] + 30 and brown[1] > brown[2], brown  # wood, not the blue floor
    green = _colour(img, *by_name["lid1"]["px"], radius=1)  # lid1 covers container1
    assert green[1] > green[0] and green[1] > green[2], green
    assert {"robot1", "origin", "cube1", "container1", "drawer1"} <= set(by_name)
    assert by_name["origin"]["kind"] == "position" and by_name["cube1"]["kind"] == "object"


def test_render_writes_the_picture_and_its_labels(fresh: Sim, tmp_path: Path) -> None:
    png = tmp_path / "scene.png"
    snapshots.render(fresh.world, png, positions={"origin"})
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pic, why = read_labels(png)
    assert pic is not None and not why
    assert (pic.width, pic.height) == (snapshots.WIDTH, snapshots.HEIGHT)
    cube = next(lab for lab in pic.labels if lab.name == "cube1")
    # a point placed by the API from the stored camera lands where the worker put it
    again = pic.place("cube1", cube.xyz, "learned")
    assert again is not None and abs(again.u - cube.u) < 0.2 and abs(again.v - cube.v) < 0.2
    assert [lab.name for lab in pic.labels if lab.kind == "position"] == ["origin"]
