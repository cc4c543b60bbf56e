"""Navigation: teleport the base to the first collision-free pose on circles around the
target (digest §2.5), carrying the held object; nav-in-reach also demands reachability."""

from __future__ import annotations

import math

from workers import work
from workers.sim.core import SimCore
from workers.sim.geometry import Quat, Vec3, compose, invert, rot_z
from workers.sim.motion import move_joints
from workers.sim.reach import arm_can_place, entity_reachable, position_reachable
from workers.sim.skills.common import SkillCall, check_grasp_id, collision_guard, held_bodies
from workers.world import ExecResult

PENETRATION = -0.002  # m: closer than this counts as a collision


def _candidates(
    core: SimCore, target: Vec3, angle: float | None, min_dist: float
) -> list[tuple[int, float, float, float]]:
    """(ring, x, y, yaw) of the base poses on circles around `target`, inner rings first;
    the robot faces the target."""
    sk = core.scene.skills
    r0, r1, dr = sk.nav_radii
    radii = [r0 + i * dr for i in range(round((r1 - r0) / dr) + 1)]
    if angle is None:
        angles = [2 * math.pi * k / sk.nav_angles for k in range(sk.nav_angles)]
    else:
        angles = [math.radians(angle)]
    out = []
    for ring, r in enumerate(radii):
        for a in angles:
            rr = r + min_dist
            out.append(
                (ring, target[0] + rr * math.cos(a), target[1] + rr * math.sin(a), a + math.pi)
            )
    return out


def _collides(core: SimCore, moving: tuple[int, ...]) -> bool:
    others = {e.body for e in core.entities.values()} - set(moving)
    for body in moving:
        for other in sorted(others):
            work.charge("contact_query")
            pts = core.b.getClosestPoints(body, other, 0.0, physicsClientId=core.client)
            if any(pt[8] < PENETRATION for pt in pts):
                return True
    return False


def nav_in_reach_skill(call: SkillCall) -> ExecResult:
    """`nav-in-reach ?current_pos ?goal_pos ?gid ?rob`: go where grasp `?gid` of the entity
    `?goal_pos`, or placing at the position `?goal_pos`, is in reach."""
    goal, gid = call.args[1], check_grasp_id(call.args[2])
    if not call.ground.holds("has-grasp", (goal, gid)):
        return ExecResult(False, f"{goal} has no grasp {gid}")
    return _arrive(call, goal, navigate(call.core, _target(call, goal), gid, True))


def nav_at_skill(call: SkillCall) -> ExecResult:
    """`nav-at ?current_pos ?goal_pos ?rob`: go to `?goal_pos` (an entity or a position)."""
    goal = call.args[1]
    return _arrive(call, goal, navigate(call.core, _target(call, goal), None, False))


def _arrive(call: SkillCall, goal: str, result: ExecResult) -> ExecResult:
    """After a navigation: on success the robot stands at `goal` (what `at` is true of);
    on failure it is where it was."""
    if result.success:
        call.core.place = goal
    return result


def _target(call: SkillCall, goal: str) -> str | tuple[str, Vec3]:
    """A named position with its coordinates, or else the entity's name."""
    return (goal, call.positions[goal]) if goal in call.positions else goal


def navigate(
    core: SimCore, target: str | tuple[str, Vec3], gid: str | None, reach: bool
) -> ExecResult:
    """Go to `target` (an entity name, or a named position with coordinates).

    Before: anything but a held part. After success: the arm is at its start joints and the
    base stands at the first pose on the circles around the target where robot and held
    object collide with nothing (and, with `reach`, the target is in reach: grasp `gid` of an
    entity, or place at a position). On failure the base is back where it was."""
    t0 = core.sim_time_s
    if core.held is not None and core.entity(core.held.entity).is_part:
        return ExecResult(False, f"cannot drive while holding the part {core.held.entity}")
    if isinstance(target, tuple):
        point = target[1]
        angle, min_dist = None, core.scene.skills.nav_position_min_dist
        entity = None
    else:
        entity = core.entity(target)
        point = core.pose(entity)[0]
        angle, min_dist = entity.nav_angle, entity.nav_min_dist
    sk = core.scene.skills
    m = move_joints(core, core.robot.home, sk.joint_speed, collision_guard(sk.contact_force * 2))
    if not m.done:
        return ExecResult(
            False,
            f"arm could not return to its start joints: {m.stopped}",
            sim_time_s=core.sim_time_s - t0,
        )
    start = core.robot.base_pose()
    held = held_bodies(core)
    carried = [_relative(core, b, start) for b in held]
    moving = (*core.robot_bodies, *held)
    ring_ok: dict[int, bool] = {}
    for ring, x, y, yaw in _candidates(core, point, angle, min_dist):
        _teleport(core, (x, y, yaw), held, carried)
        if reach and entity is None:
            # a position's reachability depends only on its place relative to the robot,
            # which is the same all around a ring: one arm check per ring rules rings out
            if ring not in ring_ok:
                ring_ok[ring] = arm_can_place(core, point)
            if not ring_ok[ring]:
                continue
        if _collides(core, moving):
            continue
        if reach:
            ok = (
                entity_reachable(core, entity, gid)
                if entity is not None
                else position_reachable(core, point)
            )
            if not ok:
                continue
        return ExecResult(True, sim_time_s=core.sim_time_s - t0)
    _teleport(core, start, held, carried)
    what = "within reach " if reach else ""
    return ExecResult(False, f"no collision-free pose {what}found", sim_time_s=core.sim_time_s - t0)


def _relative(core: SimCore, body: int, base: tuple[float, float, float]) -> tuple[Vec3, Quat]:
    p, q = core.b.getBasePositionAndOrientation(body, physicsClientId=core.client)
    bp, bq = invert((base[0], base[1], 0.0), rot_z(base[2]))
    return compose(bp, bq, tuple(p), tuple(q))


def _teleport(
    core: SimCore,
    pose: tuple[float, float, float],
    held: tuple[int, ...],
    rel: list[tuple[Vec3, Quat]],
) -> None:
    x, y, yaw = pose
    core.robot.set_base(x, y, yaw)
    for body, (rp, rq) in zip(held, rel, strict=True):
        p, q = compose((x, y, 0.0), rot_z(yaw), rp, rq)
        core.b.resetBasePositionAndOrientation(body, p, q, physicsClientId=core.client)
        core.b.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=core.client)
