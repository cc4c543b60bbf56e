"""Building a rearrangement scene in a pybullet client: furniture, objects, robot, drawers."""

from __future__ import annotations

import atexit
import functools
import hashlib
import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scenarios.rearrangement import (
    DrawerSpec,
    GraspSpec,
    ObjectSpec,
    Pose,
    RearrangementScene,
    urdf_path,
)
from workers.sim import furniture
from workers.sim.geometry import quat_rpy
from workers.sim.kinematics import PANDA_URDF, panda_chain
from workers.sim.robot import FINGER_JOINTS, Robot
from workers.sim.urdf import render


@dataclass(frozen=True)
class Entity:
    """A named thing of the scene: a whole body (`link` -1) or a part (a drawer link).

    `links` are the links whose AABBs make up the entity's combined AABB; a part's body
    excludes the part from its own links. `joint` is a part's prismatic joint."""

    name: str
    body: int
    link: int
    links: tuple[int, ...]
    grasps: tuple[GraspSpec, ...]
    fixed: bool
    nav_angle: float | None
    nav_min_dist: float
    joint: int | None = None
    travel: float = 0.0
    #: an open-top container's wall thickness (None for everything else): its inside is a
    #: receptacle (`predicates.container_bin`)
    wall: float | None = None

    @property
    def is_part(self) -> bool:
        return self.joint is not None


@dataclass
class BuiltScene:
    """What `build` made: the entities by name (spec order) and the robot."""

    entities: dict[str, Entity]
    robot: Robot
    plane: int


_TMP: Path | None = None


def _tmpdir() -> Path:
    global _TMP
    if _TMP is None:
        _TMP = Path(tempfile.mkdtemp(prefix="metaskill-urdf-"))
        atexit.register(shutil.rmtree, _TMP, True)
    return _TMP


@functools.lru_cache(maxsize=256)
def _urdf_file(text: str) -> str:
    """Write generated URDF text once per process; returns its path."""
    digest = hashlib.sha1(text.encode()).hexdigest()[:16]
    path = _tmpdir() / f"{digest}.urdf"
    path.write_text(text)
    return str(path)


def _pose(p: Pose) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    r, pi, y = (math.radians(a) for a in p.rpy)
    return p.xyz, quat_rpy(r, pi, y)


def _load_object(
    b: Any, client: int, scene: RearrangementScene, spec: ObjectSpec, pose: Pose, data: str
) -> int:
    xyz, orn = _pose(pose)
    if spec.model == "urdf":
        assert spec.urdf is not None
        body = int(
            b.loadURDF(
                str(urdf_path(scene, spec.urdf, data)),
                xyz,
                orn,
                useFixedBase=spec.fixed,
                globalScaling=spec.scale,
                physicsClientId=client,
            )
        )
        if spec.rgba is not None:
            b.changeVisualShape(body, -1, rgbaColor=list(spec.rgba), physicsClientId=client)
    else:
        text = render(furniture.BUILDERS[spec.model](spec))
        body = int(
            b.loadURDF(_urdf_file(text), xyz, orn, useFixedBase=spec.fixed, physicsClientId=client)
        )
    if spec.friction is not None:
        for link in range(-1, b.getNumJoints(body, physicsClientId=client)):
            b.changeDynamics(body, link, lateralFriction=spec.friction, physicsClientId=client)
    return body


def _drawer_entity(b: Any, client: int, body: int, d: DrawerSpec) -> Entity:
    for j in range(b.getNumJoints(body, physicsClientId=client)):
        info = b.getJointInfo(body, j, physicsClientId=client)
        if info[12].decode() == d.name:
            # friction of the slide: a velocity motor with bounded force holds it still
            b.setJointMotorControl2(
                body,
                j,
                b.VELOCITY_CONTROL,
                targetVelocity=0.0,
                force=d.friction,
                physicsClientId=client,
            )
            return Entity(
                d.name,
                body,
                j,
                (j,),
                d.grasps,
                False,
                d.nav_angle,
                d.nav_min_dist,
                joint=j,
                travel=d.travel,
            )
    raise ValueError(f"drawer {d.name}: no such link")


def build(
    b: Any,
    client: int,
    scene: RearrangementScene,
    variant: str | None,
    data: str,
    visuals: bool = True,
) -> BuiltScene:
    """Load floor, objects (with the variant's pose overrides) and the robot at its start.

    Before: an empty client. After: every body exists, the arm is at its start joints with the
    gripper open; nothing has been simulated yet."""
    b.setGravity(0, 0, scene.gravity, physicsClientId=client)
    b.setTimeStep(scene.time_step, physicsClientId=client)
    # no warm starting from cached contact impulses: a run after restoreState repeats a run
    # from the same state exactly (pybullet does not save the contact cache)
    b.setPhysicsEngineParameter(
        deterministicOverlappingPairs=1,
        warmStartingFactor=0.0,
        numSolverIterations=scene.solver_iterations,
        physicsClientId=client,
    )
    plane = int(b.loadURDF(str(Path(data) / "plane.urdf"), physicsClientId=client))
    overrides = scene.variants[variant].poses if variant else {}
    entities: dict[str, Entity] = {}
    for spec in scene.objects:
        body = _load_object(b, client, scene, spec, overrides.get(spec.name, spec.pose), data)
        n = b.getNumJoints(body, physicsClientId=client)
        parts = [_drawer_entity(b, client, body, d) for d in spec.drawers]
        part_links = {p.link for p in parts}
        own = tuple(link for link in range(-1, n) if link not in part_links)
        entities[spec.name] = Entity(
            spec.name,
            body,
            -1,
            own,
            spec.grasps,
            spec.fixed,
            spec.nav_angle,
            spec.nav_min_dist,
            wall=spec.wall if spec.model == "container" else None,
        )
        for p in parts:
            entities[p.name] = p
    robot = _load_robot(b, client, scene, data, visuals)
    return BuiltScene(entities, robot, plane)


def _load_robot(
    b: Any, client: int, scene: RearrangementScene, data: str, visuals: bool = True
) -> Robot:
    rs = scene.robot
    base_text = render(furniture.robot_base(rs.base_size, rs.arm_mount))
    base = int(
        b.loadURDF(
            _urdf_file(base_text), (0, 0, rs.base_z), useFixedBase=True, physicsClientId=client
        )
    )
    # the arm's visual meshes are about 100 MB; a world that is never pictured goes without
    # them (they change nothing in the physics)
    arm = int(
        b.loadURDF(
            str(Path(data) / PANDA_URDF),
            (0, 0, 1),
            useFixedBase=True,
            flags=0 if visuals else b.URDF_IGNORE_VISUAL_SHAPES,
            physicsClientId=client,
        )
    )
    com = b.getDynamicsInfo(arm, -1, physicsClientId=client)[3]
    home = tuple(math.radians(a) for a in rs.start_joints)
    offset = (float(com[0]), float(com[1]), float(com[2]))
    robot = Robot(b, client, rs, base, arm, panda_chain(data), home, offset)
    for j in FINGER_JOINTS:
        b.changeDynamics(arm, j, lateralFriction=rs.finger_friction, physicsClientId=client)
    robot.set_base(robot.x, robot.y, robot.yaw)
    robot.reset_arm(home)
    robot.command_arm(home)
    robot.command_fingers(0.04, 20.0)
    return robot
