"""The robot: a box base (teleported by navigation) with a Panda arm mounted on it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from scenarios.rearrangement import RobotSpec
from workers.sim.geometry import Array, Quat, Vec3, compose, quat_mul, quat_rpy, rot_z
from workers.sim.kinematics import (
    ARM_DOF,
    MAX_REACH,
    SHOULDER_HEIGHT,
    IKSolver,
    PandaChain,
    spread_seeds,
)

FINGER_JOINTS = (9, 10)
FINGER_OPEN = 0.04
HAND_LINK = 8
TCP_LINK = 11
#: IK restarts from a fixed spread of arm configurations when the first guesses fail
IK_RESTARTS = 6
#: a joint moving more than this (rad) between consecutive waypoints means another IK branch
BRANCH_JUMP = 1.0
ARM_FORCES = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
#: the top-down hand orientation at heading 0 (the TCP's z axis points down)
TOP_DOWN: Quat = quat_rpy(math.pi, 0.0, 0.0)


@dataclass
class Robot:
    """Handles of the robot's two bodies in one pybullet client, and its kinematics.

    The base and the arm are fixed-base bodies; the base pose is (x, y, yaw) on the floor.
    """

    bullet: Any
    client: int
    spec: RobotSpec
    base_body: int
    arm_body: int
    chain: PandaChain
    home: tuple[float, ...]
    arm_com_offset: Vec3  # the arm base's inertial origin in its link frame

    def __post_init__(self) -> None:
        self.ik = IKSolver(
            self.bullet, self.client, self.arm_body, TCP_LINK, self.chain, self.home, 9
        )
        self.seeds = (self.home, *spread_seeds(self.chain, IK_RESTARTS))
        #: the last motor targets: arm joints, and finger opening and force
        self.arm_target: tuple[float, ...] = self.home
        self.finger_target: tuple[float, float] = (FINGER_OPEN, 20.0)
        self.x, self.y, self.yaw = (
            self.spec.start[0],
            self.spec.start[1],
            math.radians(self.spec.start[2]),
        )

    # --- base -----------------------------------------------------------------------------

    def base_pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the base as pybullet has it now."""
        pos, orn = self.bullet.getBasePositionAndOrientation(
            self.base_body, physicsClientId=self.client
        )
        m = self.bullet.getMatrixFromQuaternion(orn)
        return float(pos[0]), float(pos[1]), math.atan2(m[3], m[0])

    def link0_pose(self, x: float, y: float, yaw: float) -> tuple[Vec3, Quat]:
        """World pose of panda_link0 with the base at (x, y, yaw)."""
        q = rot_z(yaw)
        return compose((x, y, self.spec.base_z), q, self.spec.arm_mount, (0.0, 0.0, 0.0, 1.0))

    def link0_matrix(
        self, x: float | None = None, y: float | None = None, yaw: float | None = None
    ) -> Array:
        """panda_link0's 4x4 pose (the current one by default)."""
        if x is None or y is None or yaw is None:
            x, y, yaw = self.base_pose()
        p, q = self.link0_pose(x, y, yaw)
        t = np.eye(4)
        t[:3, :3] = np.array(self.bullet.getMatrixFromQuaternion(q)).reshape(3, 3)
        t[:3, 3] = p
        return t

    def set_base(self, x: float, y: float, yaw: float) -> None:
        """Teleport base and arm to (x, y, yaw) with zero velocity (arm joints unchanged)."""
        b = self.bullet
        q = rot_z(yaw)
        b.resetBasePositionAndOrientation(
            self.base_body, (x, y, self.spec.base_z), q, physicsClientId=self.client
        )
        p0, q0 = self.link0_pose(x, y, yaw)
        com, _ = compose(p0, q0, self.arm_com_offset, (0.0, 0.0, 0.0, 1.0))
        b.resetBasePositionAndOrientation(self.arm_body, com, q0, physicsClientId=self.client)

    # --- arm ------------------------------------------------------------------------------

    def arm_joints(self) -> tuple[float, ...]:
        states = self.bullet.getJointStates(
            self.arm_body, list(range(ARM_DOF)), physicsClientId=self.client
        )
        return tuple(float(s[0]) for s in states)

    def fingers(self) -> tuple[float, float]:
        states = self.bullet.getJointStates(
            self.arm_body, list(FINGER_JOINTS), physicsClientId=self.client
        )
        return float(states[0][0]), float(states[1][0])

    def reset_arm(self, q: tuple[float, ...], fingers: float = FINGER_OPEN) -> None:
        """Set the arm joints kinematically (only for building and restoring)."""
        for i, v in enumerate(q):
            self.bullet.resetJointState(self.arm_body, i, v, physicsClientId=self.client)
        for j in FINGER_JOINTS:
            self.bullet.resetJointState(self.arm_body, j, fingers, physicsClientId=self.client)

    def command_arm(self, q: tuple[float, ...]) -> None:
        """Position-control targets for the arm joints (applied at the next steps)."""
        self.arm_target = tuple(q)
        self.bullet.setJointMotorControlArray(
            self.arm_body,
            list(range(ARM_DOF)),
            self.bullet.POSITION_CONTROL,
            targetPositions=list(q),
            forces=list(ARM_FORCES),
            positionGains=[0.3] * ARM_DOF,
            physicsClientId=self.client,
        )

    def command_fingers(self, opening: float, force: float) -> None:
        self.finger_target = (opening, force)
        self.bullet.setJointMotorControlArray(
            self.arm_body,
            list(FINGER_JOINTS),
            self.bullet.POSITION_CONTROL,
            targetPositions=[opening, opening],
            forces=[force, force],
            physicsClientId=self.client,
        )

    def tcp_pose(self, q: tuple[float, ...] | None = None) -> tuple[Vec3, Quat]:
        """The TCP pose for joints `q` (the current ones by default), by forward kinematics."""
        return self.chain.fk(self.arm_joints() if q is None else q, self.link0_matrix())

    def solve(
        self, pos: Vec3, orn: Quat, near: tuple[float, ...] | None = None
    ) -> tuple[float, ...] | None:
        """Arm joints reaching the TCP pose from the current base, or None (reads only)."""
        return self.ik.solve(self.link0_matrix(), pos, orn, self.seeds, near)

    def within_reach(self, pos: Vec3, margin: float = 0.0) -> bool:
        """False if `pos` is beyond any TCP position from the current base (plus `margin`):
        a necessary condition for `solve`, checked without IK."""
        base = self.link0_matrix()
        shoulder = base[:3, 3] + base[:3, 2] * SHOULDER_HEIGHT
        return float(np.linalg.norm(np.asarray(pos) - shoulder)) <= MAX_REACH + margin

    def follow(self, pos: Vec3, orn: Quat, near: tuple[float, ...]) -> tuple[float, ...] | None:
        """Joints reaching the TCP pose by continuing from `near` only (one IK branch), or
        None; a solution far from `near` in some joint does not count."""
        q = self.chain.refine(near, self.link0_matrix(), pos, orn, iterations=80)
        if not self.ik.accept(q, self.link0_matrix(), pos, orn):
            return None
        if max(abs(a - b) for a, b in zip(q, near, strict=True)) > BRANCH_JUMP:
            return None
        return q

    def hand_orientation(self, heading: float, approach: str, roll: float) -> Quat:
        """The TCP orientation of a grasp: top-down or horizontal, turned to `heading` and
        rolled about the approach axis."""
        if approach == "top":
            base = TOP_DOWN
        else:  # horizontal: the top-down hand pitched up by 90 deg (TCP z along heading)
            base = quat_mul(quat_rpy(0.0, -math.pi / 2, 0.0), TOP_DOWN)
        return quat_mul(rot_z(heading), quat_mul(base, rot_z(roll)))
