"""The grasp skill: a pre-defined grasp, an approach, a fixed constraint, a lift."""

from __future__ import annotations

from workers.sim.core import Held, SimCore
from workers.sim.geometry import add, compose, invert, quat_inv, quat_mul, rot_z
from workers.sim.motion import move_joints, open_gripper, set_gripper
from workers.sim.reach import grasp_spec, plan_grasp
from workers.sim.skills.common import SkillCall, check_grasp_id, collision_guard
from workers.world import ExecResult


def grasp_skill(call: SkillCall) -> ExecResult:
    """`grasp ?obj ?gid ?rob`: grasp the loose object `?obj` with its grasp `?gid`."""
    obj, gid = call.args[0], check_grasp_id(call.args[1])
    if call.core.entity(obj).is_part:
        # the model's grasp leaves the robot free to drive; a held part does not
        return ExecResult(False, f"{obj} is a part of furniture: grasp-part grasps it")
    return grasp(call.core, obj, gid)


def grasp_part_skill(call: SkillCall) -> ExecResult:
    """`grasp-part ?obj ?gid ?rob`: grasp the part `?obj` (a drawer's handle) with `?gid`."""
    obj, gid = call.args[0], check_grasp_id(call.args[1])
    if not call.core.entity(obj).is_part:
        return ExecResult(False, f"{obj} is not a part of furniture: grasp grasps it")
    return grasp(call.core, obj, gid)


def grasp(core: SimCore, obj: str, gid: str) -> ExecResult:
    """Grasp `obj` with its grasp `gid`.

    Before: an empty hand, the grasp pose in reach. After success: the object is fixed to the
    hand, the fingers are closed on it, and a free object is lifted straight up by the
    approach distance (a part such as a drawer handle stays where it is). On failure before
    any motion (full hand, no such grasp, out of reach) the world is unchanged; a collision
    on the way stops the arm, which returns to its start joints with an open, empty hand."""
    t0 = core.sim_time_s
    if core.held is not None:
        return ExecResult(False, f"hand is not empty: holding {core.held.entity}")
    e = core.entity(obj)
    g = grasp_spec(e, gid)
    if g is None:
        return ExecResult(False, f"{obj} has no grasp {gid}")
    plan = plan_grasp(core, e, g)
    if plan is None:
        return ExecResult(False, f"grasp {gid} of {obj} is out of reach")
    sk = core.scene.skills
    start = core.robot.arm_joints()
    core.robot.command_fingers(0.04, sk.finger_force)
    m = move_joints(core, plan.pre, sk.joint_speed, collision_guard(sk.contact_force))
    if m.done:
        slow = sk.approach_distance / sk.cartesian_speed
        m = move_joints(core, plan.at, sk.joint_speed, collision_guard(sk.contact_force), slow)
    if not m.done:
        open_gripper(core, 0.05)
        move_joints(core, start, sk.joint_speed)
        return ExecResult(
            False, f"approach to {obj} stopped: {m.stopped}", sim_time_s=core.sim_time_s - t0
        )
    hand_p, hand_q = core.hand_com()
    obj_p, obj_q = core.com_pose(e)
    ip, iq = invert(hand_p, hand_q)
    rel_p, rel_q = compose(ip, iq, obj_p, obj_q)
    yaw = core.robot.base_pose()[2]
    tcp_q = core.robot.tcp_pose()[1]
    core.attach(Held(obj, gid, g, rel_p, rel_q, quat_mul(quat_inv(rot_z(yaw)), tcp_q)))
    set_gripper(core, 0.0, sk.finger_force, 0.12)
    if not e.is_part:
        up = core.robot.solve(
            add(plan.pos, (0.0, 0.0, sk.approach_distance)), plan.orn, near=plan.at
        )
        if up is not None:
            move_joints(core, up, sk.joint_speed, None, sk.approach_distance / sk.cartesian_speed)
    return ExecResult(True, sim_time_s=core.sim_time_s - t0)
