"""The place skill: carry the held object above a 3-D position, lower until contact,
release, retreat."""

from __future__ import annotations

import math

from workers.sim.core import SimCore
from workers.sim.geometry import Vec3, add
from workers.sim.motion import Guard, move_joints, wait
from workers.sim.reach import plan_place
from workers.sim.skills.common import (
    SkillCall,
    check_grasp_id,
    collision_guard,
    held_bodies,
    release_and_back_off,
)
from workers.world import ExecResult

#: a transfer stopped by contact this close (m) to the hover pose counts as placed there
NEAR_HOVER = 0.10


def _contact_guard(limit: float, bodies: tuple[int, ...]) -> Guard:
    """Stop lowering when the held object (or the hand) presses with more than `limit` N."""

    def guard(core: SimCore) -> str | None:
        own = (*core.robot_bodies, *bodies)
        force = sum(core.contact_force(b, exclude=own) for b in bodies)
        force += core.contact_force(core.robot.arm_body, exclude=own)
        if force > limit:
            return f"contact {force:.0f} N"
        return None

    return guard


def place_skill(call: SkillCall) -> ExecResult:
    """`place ?obj ?pos ?gid ?rob`: place the held `?obj`, grasped with `?gid`, at the named
    position `?pos`."""
    obj, where, gid = call.args[0], call.args[1], check_grasp_id(call.args[2])
    if where not in call.positions:
        return ExecResult(False, f"unknown position {where}")
    held = call.core.held
    if held is not None and held.gid != gid:
        return ExecResult(False, f"{held.entity} is held with {held.gid}, not {gid}")
    return place(call.core, obj, call.positions[where])


def place(core: SimCore, obj: str, pos: Vec3) -> ExecResult:
    """Place the held `obj` at `pos` (where the TCP, i.e. the grasp point, should end up).

    Before: `obj` in the hand. After success: the hand moved above `pos` (raised until the
    open hand is clear, if `pos` is inside something: `plan_place`), lowered until the
    object pressed on a surface with the contact force (or to `max_descent` below `pos`),
    released it, opened the fingers and backed off along the approach axis (and out of a
    shelf compartment); the object was left to settle. Contact within NEAR_HOVER of the hover
    pose counts as the object meeting its support: it is released there. On failure before
    any motion (not holding `obj`, `pos` out of reach) the world is unchanged; a collision
    farther on the way to the hover pose stops the arm, which keeps the object."""
    t0 = core.sim_time_s
    if core.held is None or core.held.entity != obj:
        what = "nothing" if core.held is None else core.held.entity
        return ExecResult(False, f"not holding {obj} (holding {what})")
    if core.entity(obj).is_part:
        return ExecResult(False, f"{obj} is a part of {core.entity(obj).name}; use move")
    plan = plan_place(core, pos)
    if plan is None:
        return ExecResult(False, f"place position {_fmt(pos)} is out of reach")
    sk = core.scene.skills
    guard = collision_guard(sk.contact_force)
    m = move_joints(core, plan.entry, sk.joint_speed, guard) if plan.entry else None
    if m is None or m.done:
        slow = sk.entry_distance / sk.cartesian_speed if plan.entry else 0.0
        m = move_joints(core, plan.hover, sk.joint_speed, guard, slow)
    if not m.done:
        hover_tcp = core.robot.tcp_pose(plan.hover)[0]
        if math.dist(core.robot.tcp_pose()[0], hover_tcp) > NEAR_HOVER:
            core.robot.command_arm(core.robot.arm_joints())
            reason = f"transfer stopped: {m.stopped}"
            return ExecResult(False, reason, sim_time_s=core.sim_time_s - t0)
        # contact just above the position (e.g. a wide object meeting a rim): the object
        # rests on something already, so release it here as lowering would have
    else:
        low = core.robot.solve(add(plan.pos, (0.0, 0.0, -sk.max_descent)), plan.orn, near=plan.at)
        target = low if low is not None else plan.at
        depth = sk.hover + (sk.max_descent if low is not None else 0.0)
        lower = _contact_guard(sk.contact_force, held_bodies(core))
        move_joints(core, target, sk.joint_speed, lower, depth / (sk.cartesian_speed * 0.5))
    release_and_back_off(core)
    if plan.entry is not None:
        move_joints(core, plan.entry, sk.joint_speed, None, sk.entry_distance / sk.cartesian_speed)
    wait(core, sk.settle)
    return ExecResult(True, sim_time_s=core.sim_time_s - t0)


def _fmt(p: Vec3) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in p) + ")"
