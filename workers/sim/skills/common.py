"""What the skills share: the call they get, the check of a grasp id, guards and helpers."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from domains_store.model import HiddenValue
from workers.sim.core import SimCore
from workers.sim.geometry import Vec3, add
from workers.sim.motion import Guard, move_joints, open_gripper
from workers.sim.predicates import Groundings
from workers.sim.reach import GRASP_IDS, approach_axis


@dataclass(frozen=True)
class SkillCall:
    """One call of a basic skill: the simulation, the named positions and the predicates'
    groundings it may consult, the PDDL arguments of its action (names; their number and the
    robot already checked), and values of its continuous parameters by name."""

    core: SimCore
    positions: Mapping[str, Vec3]
    ground: Groundings
    args: tuple[str, ...]
    continuous: Mapping[str, HiddenValue]


def check_grasp_id(gid: str) -> str:
    """`gid` if it names a grasp; KeyError otherwise."""
    if gid not in GRASP_IDS:
        raise KeyError(f"unknown grasp id {gid!r}")
    return gid


def held_bodies(core: SimCore) -> tuple[int, ...]:
    """The body of a held free object (a held part stays part of its furniture)."""
    if core.held is None:
        return ()
    e = core.entity(core.held.entity)
    return () if e.is_part else (e.body,)


def scene_force(core: SimCore) -> float:
    """Normal force (N) of the last step between robot or held object and the rest."""
    held = held_bodies(core)
    own = (*core.robot_bodies, *held)
    total = core.contact_force(core.robot.arm_body, exclude=own)
    for body in held:
        total += core.contact_force(body, exclude=own)
    return total


def collision_guard(limit: float) -> Guard:
    """Stop when the arm or the held object presses on the scene with more than `limit` N."""

    def guard(core: SimCore) -> str | None:
        f = scene_force(core)
        return f"contact force {f:.0f} N above {limit:.0f} N" if f > limit else None

    return guard


def release_and_back_off(core: SimCore) -> None:
    """Let go of the held object where the hand is and back off along the approach.

    Before: the arm holds an object by a constraint. After: the arm is stopped where it
    was, the gripper opened (while the constraint still held the object, so no finger drags
    it), the object detached, and the hand moved back by the scene's `retreat` along its
    approach axis (up for a top-down hand) if the arm can reach there."""
    sk = core.scene.skills
    core.robot.command_arm(core.robot.arm_joints())
    open_gripper(core)  # while the constraint still holds the object: no finger drags it
    core.detach()
    here, orn = core.robot.tcp_pose()
    back = core.robot.solve(
        add(here, approach_axis(orn), -sk.retreat), orn, near=core.robot.arm_joints()
    )
    if back is not None:  # back off along the approach (up for a top-down hand)
        move_joints(core, back, sk.joint_speed, None, sk.retreat / sk.cartesian_speed)
