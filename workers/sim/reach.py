"""Where the TCP must go: grasp poses of entities, place orientations, and reachability.

One TCP frame (pybullet_data's `panda_grasptarget`) serves grasp, place and in-reach. All
functions here only read the simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scenarios.rearrangement import GraspSpec
from workers.sim.builder import Entity
from workers.sim.core import SimCore
from workers.sim.geometry import Quat, Vec3, add, heading, quat_mul, rot_z, rotate, wrap
from workers.sim.robot import TOP_DOWN

GRASP_IDS = ("grasp0", "grasp1")
#: an approach axis with a smaller vertical component than this counts as horizontal
HORIZONTAL = 0.5


def grasp_index(gid: str) -> int:
    """grasp0 -> 0, grasp1 -> 1; ValueError for anything else."""
    if gid not in GRASP_IDS:
        raise ValueError(f"unknown grasp id {gid!r}")
    return GRASP_IDS.index(gid)


def grasp_spec(e: Entity, gid: str) -> GraspSpec | None:
    i = grasp_index(gid)
    return e.grasps[i] if i < len(e.grasps) else None


def approach_axis(orn: Quat) -> Vec3:
    """The TCP's z axis: the direction the hand moves in to grasp."""
    return rotate(orn, (0.0, 0.0, 1.0))


def _headings(base: float, step: float, around: float) -> list[float]:
    """`base + k * step` for all k in one turn, nearest to `around` first."""
    n = max(1, round(360.0 / math.degrees(step)))
    cands = [base + k * step for k in range(n)]
    return sorted(cands, key=lambda h: (round(abs(wrap(h - around)), 9), wrap(h)))


def grasp_poses(
    core: SimCore, e: Entity, g: GraspSpec, shift: Vec3 = (0.0, 0.0, 0.0)
) -> list[tuple[Vec3, Quat]]:
    """The TCP poses of grasp `g` on `e` (displaced by `shift`) over its symmetric
    equivalents, the one whose heading is closest to the robot's first."""
    pos, orn = core.pose(e)
    pos = add(pos, shift)
    h = heading(orn)
    point = add(pos, rotate(rot_z(h), g.offset))
    yaw = core.robot.base_pose()[2]
    out = []
    for hd in _headings(h + math.radians(g.yaw), math.radians(g.symmetry), yaw):
        out.append((point, core.robot.hand_orientation(hd, g.approach, math.radians(g.roll))))
    return out


@dataclass(frozen=True)
class GraspPlan:
    """Joints for the pre-grasp and grasp poses, and the grasp pose itself."""

    pre: tuple[float, ...]
    at: tuple[float, ...]
    pos: Vec3
    orn: Quat


def plan_grasp(
    core: SimCore, e: Entity, g: GraspSpec, shift: Vec3 = (0.0, 0.0, 0.0)
) -> GraspPlan | None:
    """The first grasp equivalent where the open hand touches nothing but `e` (at the
    pre-grasp and the grasp pose) and whose pre-grasp and grasp poses have IK solutions."""
    d = core.scene.skills.approach_distance
    poses = grasp_poses(core, e, g, shift)
    if poses and not core.robot.within_reach(poses[0][0]):
        return None  # every equivalent shares the grasp point: no collision probes needed
    for pos, orn in poses:
        if not core.hand_clear(pos, orn, (e.body,)):
            continue
        pre_pos = add(pos, approach_axis(orn), -d)
        if not core.hand_clear(pre_pos, orn, (e.body,)):
            continue
        q_pre = core.robot.solve(pre_pos, orn)
        if q_pre is None:
            continue
        q_at = core.robot.solve(pos, orn, near=q_pre)
        if q_at is not None:
            return GraspPlan(q_pre, q_at, pos, orn)
    return None


def place_orientations(core: SimCore) -> list[Quat]:
    """TCP orientations for placing: the held object's grasp orientation relative to the
    base, turned about the vertical by its grasp's symmetry (current heading first); with an
    empty hand, the top-down hand and then the horizontal one, at the base's heading in quarter
    turns. An empty hand is in reach of a position where it could place some object: the
    horizontal hand reaches into a shelf compartment that the top-down hand cannot."""
    yaw = core.robot.base_pose()[2]
    held = core.held
    if held is None:
        quarter = _headings(yaw, math.pi / 2, yaw)
        top = [quat_mul(rot_z(h), TOP_DOWN) for h in quarter]
        return top + [core.robot.hand_orientation(h, "side", 0.0) for h in quarter]
    rel, step = held.hand_orn, math.radians(held.grasp.symmetry)
    return [quat_mul(rot_z(h), rel) for h in _headings(yaw, step, yaw)]


@dataclass(frozen=True)
class PlacePlan:
    """Joints above the place position and at it, with the orientation used; for a
    horizontal hand also `entry`, the hover pose backed off horizontally towards the arm (so
    the hand enters a shelf compartment straight from the robot's side). `pos` is where the
    TCP goes: the requested position, or above it where that is clear."""

    hover: tuple[float, ...]
    at: tuple[float, ...]
    orn: Quat
    entry: tuple[float, ...] | None = None
    pos: Vec3 = (0.0, 0.0, 0.0)


def plan_place(core: SimCore, pos: Vec3) -> PlacePlan | None:
    """The plan at `pos`, or, where the open hand at `pos` would collide with something (a
    position slightly inside a table top or a container wall), at the first clear height
    above it within `max_lift`: the object is then lowered onto what is below, as the
    authors' arm stopped at the contact and released there."""
    sk = core.scene.skills
    if not core.robot.within_reach(pos):
        return None
    steps = round(sk.max_lift / sk.lift_step) if sk.max_lift > 0 else 0
    for k in range(steps + 1):
        at = add(pos, (0.0, 0.0, k * sk.lift_step))
        plan, clear = _plan_place_at(core, at)
        if clear:  # free space: reachable or not, raising it would change the request
            return plan
    return None


def _plan_place_at(core: SimCore, pos: Vec3) -> tuple[PlacePlan | None, bool]:
    """The first place orientation where the open hand at `pos` touches nothing but the held
    object, with IK solutions above `pos` (hover) and at `pos` (and at the entry pose, for a
    horizontal hand); and whether the hand was clear at `pos` in some orientation."""
    sk = core.scene.skills
    above = add(pos, (0.0, 0.0, sk.hover))
    held = core.held
    ignore = (core.entity(held.entity).body,) if held is not None else ()
    clear = False
    for orn in place_orientations(core):
        if not core.hand_clear(pos, orn, ignore):
            continue
        clear = True
        axis = approach_axis(orn)
        entry: tuple[float, ...] | None = None
        if abs(axis[2]) < HORIZONTAL:
            t = core.robot.link0_matrix()[:3, 3]
            flat = (float(t[0]) - pos[0], float(t[1]) - pos[1], 0.0)
            norm = max(1e-9, math.hypot(flat[0], flat[1]))
            back = add(above, (flat[0] / norm, flat[1] / norm, 0.0), sk.entry_distance)
            entry = core.robot.solve(back, orn)
            if entry is None:
                continue
        q_hover = core.robot.solve(above, orn, near=entry)
        if q_hover is None:
            continue
        q_at = core.robot.solve(pos, orn, near=q_hover)
        if q_at is not None:
            return PlacePlan(q_hover, q_at, orn, entry, pos), True
    return None, clear


def travel_shift(core: SimCore, e: Entity) -> Vec3:
    """How far a part's handle moves from here to the other end of its travel (to the
    closed end from beyond half-way, else to the open end)."""
    assert e.joint is not None
    q = core.joint_position(e)
    target = 0.0 if q > e.travel / 2 else e.travel
    info = core.b.getJointInfo(e.body, e.joint, physicsClientId=core.client)
    parent = core.b.getBasePositionAndOrientation(e.body, physicsClientId=core.client)[1]
    axis = rotate(tuple(parent), tuple(info[13]))  # the corpus is the parent (fixed base)
    return (axis[0] * (target - q), axis[1] * (target - q), axis[2] * (target - q))


def entity_reachable(core: SimCore, e: Entity, gid: str | None = None) -> bool:
    """True if grasp `gid` of `e` (any of its grasps when None) can be reached now; for a
    part, also at the other end of its travel on the same IK branch (so it can be operated
    from here)."""
    specs = e.grasps if gid is None else tuple(g for g in [grasp_spec(e, gid)] if g is not None)
    for g in specs:
        plan = plan_grasp(core, e, g)
        if plan is None:
            continue
        if not e.is_part:
            return True
        far = add(plan.pos, travel_shift(core, e))
        if core.robot.follow(far, plan.orn, plan.at) is not None:
            return True
    return False


def arm_can_place(core: SimCore, pos: Vec3) -> bool:
    """True if the arm alone (ignoring obstacles) could reach above and at `pos`, or at the
    highest lift of `pos` (`plan_place`), in one of the place orientations."""
    sk = core.scene.skills
    for at in (pos, add(pos, (0.0, 0.0, sk.max_lift))) if sk.max_lift > 0 else (pos,):
        if not core.robot.within_reach(at):
            continue
        above = add(at, (0.0, 0.0, sk.hover))
        for orn in place_orientations(core):
            q = core.robot.solve(above, orn)
            if q is not None and core.robot.solve(at, orn, near=q) is not None:
                return True
    return False


def position_reachable(core: SimCore, pos: Vec3) -> bool:
    """True if place could move the hand above and to `pos` now."""
    return plan_place(core, pos) is not None
