"""URDF models of the generated scene objects: table, boxes, cylinders, containers, lids,
shelves and cupboards with drawers, from their specs."""

from __future__ import annotations

import itertools
import math

from scenarios.rearrangement import ObjectSpec
from workers.sim.urdf import RGBA, Joint, Link, Robot, Shape

GREY: RGBA = (0.7, 0.7, 0.7, 1.0)
HANDLE: RGBA = (0.2, 0.2, 0.2, 1.0)

#: drawer handle geometry: bar radius, length, stand-off from the front panel, and depth of the
#: bar's axis below the panel's top edge (a top-down grasp needs room behind the bar)
HANDLE_RADIUS = 0.01
HANDLE_LENGTH = 0.14
HANDLE_STANDOFF = 0.12
HANDLE_DROP = 0.03


def _size(spec: ObjectSpec) -> tuple[float, float, float]:
    assert spec.size is not None
    return spec.size


def _color(spec: ObjectSpec) -> RGBA:
    return spec.rgba if spec.rgba is not None else GREY


def table(spec: ObjectSpec) -> Robot:
    """One box from the floor to the top (as the authors' collision model); frame at the floor."""
    sx, sy, sz = _size(spec)
    top = Shape(xyz=(0, 0, sz / 2), size=(sx, sy, sz))
    return Robot(spec.name, [Link("base", (top,), 0.0 if spec.fixed else 20.0, _color(spec))])


def box(spec: ObjectSpec) -> Robot:
    """A solid box; frame at its centre."""
    return Robot(spec.name, [Link("base", (Shape(size=_size(spec)),), spec.mass, _color(spec))])


def cylinder(spec: ObjectSpec) -> Robot:
    """A solid upright cylinder; frame at its centre."""
    assert spec.radius is not None and spec.height is not None
    shape = Shape(radius=spec.radius, length=spec.height)
    return Robot(spec.name, [Link("base", (shape,), spec.mass, _color(spec))])


def container(spec: ObjectSpec) -> Robot:
    """An open box: floor and four walls of thickness `wall`; frame at the bottom centre."""
    sx, sy, sz = _size(spec)
    w = spec.wall
    shapes = (
        Shape(xyz=(0, 0, w / 2), size=(sx, sy, w)),
        Shape(xyz=(sx / 2 - w / 2, 0, sz / 2), size=(w, sy, sz)),
        Shape(xyz=(-sx / 2 + w / 2, 0, sz / 2), size=(w, sy, sz)),
        Shape(xyz=(0, sy / 2 - w / 2, sz / 2), size=(sx - 2 * w, w, sz)),
        Shape(xyz=(0, -sy / 2 + w / 2, sz / 2), size=(sx - 2 * w, w, sz)),
    )
    mass = 0.0 if spec.fixed else 5 * 0.2
    return Robot(spec.name, [Link("base", shapes, mass, _color(spec))])


def lid(spec: ObjectSpec) -> Robot:
    """An upside-down tray (top plate and a rim below it) with a bar handle along x on top.

    The frame is at the top plate's centre; the handle's axis is `handle.height` above it."""
    sx, sy, sz = _size(spec)
    w = spec.wall
    h = spec.handle
    assert h is not None
    rim = sz - w
    post = h.height - w / 2
    shapes = (
        Shape(size=(sx, sy, w)),
        Shape(xyz=(sx / 2 - w / 2, 0, -w / 2 - rim / 2), size=(w, sy, rim)),
        Shape(xyz=(-sx / 2 + w / 2, 0, -w / 2 - rim / 2), size=(w, sy, rim)),
        Shape(xyz=(0, sy / 2 - w / 2, -w / 2 - rim / 2), size=(sx - 2 * w, w, rim)),
        Shape(xyz=(0, -sy / 2 + w / 2, -w / 2 - rim / 2), size=(sx - 2 * w, w, rim)),
        Shape(xyz=(0, 0, h.height), rpy=(0, math.pi / 2, 0), radius=h.radius, length=h.length),
        Shape(xyz=(h.length / 2 - 0.01, 0, w / 2 + post / 2), size=(0.02, 0.02, post)),
        Shape(xyz=(-h.length / 2 + 0.01, 0, w / 2 + post / 2), size=(0.02, 0.02, post)),
    )
    return Robot(spec.name, [Link("base", shapes, spec.mass, _color(spec))])


def shelf(spec: ObjectSpec) -> Robot:
    """Two side walls and `boards` boards spaced `board_spacing` apart; no back wall.

    Boards run along x, the open faces look along ±y; frame at the bottom centre. Board k's top
    is at `wall + k * board_spacing`."""
    sx, sy, sz = _size(spec)
    w = spec.wall
    shapes = [
        Shape(xyz=(sx / 2 - w / 2, 0, sz / 2), size=(w, sy, sz)),
        Shape(xyz=(-sx / 2 + w / 2, 0, sz / 2), size=(w, sy, sz)),
    ]
    for k in range(spec.boards):
        top = w + k * spec.board_spacing
        shapes.append(Shape(xyz=(0, 0, top - w / 2), size=(sx - 2 * w, sy, w)))
    return Robot(spec.name, [Link("base", tuple(shapes), 0.0, _color(spec))])


def cupboard(spec: ObjectSpec) -> Robot:
    """A corpus open at the front (-y) with a separator board above each drawer but the top
    one, and drawers on prismatic joints sliding out along -y.

    A drawer's link frame is at its handle's axis, so its grasp offset is zero."""
    sx, sy, sz = _size(spec)
    w = spec.wall
    corpus = [
        Shape(xyz=(0, 0, w / 2), size=(sx, sy, w)),
        Shape(xyz=(0, 0, sz - w / 2), size=(sx, sy, w)),
        Shape(xyz=(sx / 2 - w / 2, 0, sz / 2), size=(w, sy, sz)),
        Shape(xyz=(-sx / 2 + w / 2, 0, sz / 2), size=(w, sy, sz)),
        Shape(xyz=(0, sy / 2 - w / 2, sz / 2), size=(sx - 2 * w, w, sz)),
    ]
    drawers = sorted(spec.drawers, key=lambda d: d.bottom)
    for lower, upper in itertools.pairwise(drawers):
        z = (lower.bottom + lower.height + upper.bottom) / 2
        corpus.append(Shape(xyz=(0, 0, z), size=(sx - 2 * w, sy - w, w)))
    links = [Link("corpus", tuple(corpus), 0.0, _color(spec))]
    joints: list[Joint] = []
    inner_x = sx - 2 * w - 0.01
    depth = sy - 2 * w - 0.01
    front_y = -sy / 2
    for d in spec.drawers:
        bar_z = d.bottom + d.height - HANDLE_DROP
        bar_y = front_y - HANDLE_STANDOFF

        # shapes relative to the handle axis (the link frame)
        bar_x = d.handle_x

        def rel(x: float, y: float, z: float) -> tuple[float, float, float]:
            return (x - bar_x, y - bar_y, z - bar_z)  # noqa: B023

        wall_h = min(0.12, d.height - 0.02)
        box_y0 = front_y + w
        box_cy = box_y0 + depth / 2
        shapes = (
            Shape(
                xyz=rel(0, front_y + w / 2, d.bottom + d.height / 2), size=(sx - 0.01, w, d.height)
            ),
            Shape(xyz=rel(0, box_cy, d.bottom + 0.005), size=(inner_x, depth, 0.01)),
            Shape(
                xyz=rel(inner_x / 2 - 0.005, box_cy, d.bottom + wall_h / 2),
                size=(0.01, depth, wall_h),
            ),
            Shape(
                xyz=rel(-inner_x / 2 + 0.005, box_cy, d.bottom + wall_h / 2),
                size=(0.01, depth, wall_h),
            ),
            Shape(
                xyz=rel(0, box_y0 + depth - 0.005, d.bottom + wall_h / 2),
                size=(inner_x, 0.01, wall_h),
            ),
            Shape(
                xyz=(0, 0, 0), rpy=(0, math.pi / 2, 0), radius=HANDLE_RADIUS, length=HANDLE_LENGTH
            ),
            Shape(
                xyz=rel(bar_x + HANDLE_LENGTH / 2 - 0.01, (front_y + bar_y) / 2, bar_z),
                size=(0.015, HANDLE_STANDOFF, 0.015),
            ),
            Shape(
                xyz=rel(bar_x - HANDLE_LENGTH / 2 + 0.01, (front_y + bar_y) / 2, bar_z),
                size=(0.015, HANDLE_STANDOFF, 0.015),
            ),
        )
        links.append(Link(d.name, shapes, 2.0, _color(spec), friction=1.0))
        joints.append(
            Joint(
                f"{d.name}_slide",
                "prismatic",
                "corpus",
                d.name,
                xyz=(bar_x, bar_y, bar_z),
                axis=(0.0, -1.0, 0.0),
                lower=0.0,
                upper=d.travel,
                damping=d.damping,
            )
        )
    return Robot(spec.name, links, joints)


def robot_base(size: tuple[float, float, float], mount: tuple[float, float, float]) -> Robot:
    """The robot's box base with a column up to the arm mount; frame at the box's bottom."""
    sz = size[2]
    column = mount[2] - sz - 0.005
    return Robot(
        "robot_base",
        [
            Link(
                "base",
                (
                    Shape(xyz=(0, 0, sz / 2), size=size),
                    Shape(xyz=(mount[0], mount[1], sz + column / 2), radius=0.07, length=column),
                ),
                0.0,
                (0.3, 0.3, 0.35, 1.0),
            )
        ],
    )


BUILDERS = {
    "table": table,
    "box": box,
    "cylinder": cylinder,
    "container": container,
    "lid": lid,
    "shelf": shelf,
    "cupboard": cupboard,
}
