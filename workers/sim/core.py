"""The live simulation a SimWorld wraps: client, entities, robot, what is held, the clock."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from scenarios.rearrangement import GraspSpec, RearrangementScene
from workers import work
from workers.sim.builder import BuiltScene, Entity
from workers.sim.geometry import Quat, Vec3, compose, invert
from workers.sim.robot import HAND_LINK, Robot

AABB = tuple[Vec3, Vec3]

#: boxes (half extents, centre in the TCP frame) covering the open hand: palm and fingers
HAND_BOXES: tuple[tuple[Vec3, Vec3], ...] = (
    ((0.03, 0.105, 0.03), (0.0, 0.0, -0.075)),
    ((0.011, 0.011, 0.025), (0.0, 0.052, -0.027)),
    ((0.011, 0.011, 0.025), (0.0, -0.052, -0.027)),
)


@dataclass(frozen=True)
class Held:
    """An entity attached to the hand by a fixed constraint.

    `rel_pos`/`rel_orn` give the entity's inertial frame in the hand's inertial frame;
    `hand_orn` is the TCP orientation relative to the base's heading when it was grasped."""

    entity: str
    gid: str
    grasp: GraspSpec
    rel_pos: Vec3
    rel_orn: Quat
    hand_orn: Quat


class SimCore:
    """The pybullet client and everything the skills and predicates share."""

    def __init__(
        self, bullet: Any, client: int, scene: RearrangementScene, built: BuiltScene
    ) -> None:
        self.b = bullet
        self.client = client
        self.scene = scene
        self.entities: dict[str, Entity] = built.entities
        self.robot: Robot = built.robot
        self.plane = built.plane
        self.dt = scene.time_step
        self.sim_time_s = 0.0
        self.steps = 0
        self.held: Held | None = None
        #: where the robot stands: the target of its last navigation (`origin` at the start);
        #: the `at` predicate is true of this name alone
        self.place = "origin"
        self._constraint: int | None = None
        self.robot_bodies = (self.robot.base_body, self.robot.arm_body)
        self.hand_probe = tuple(
            (
                int(
                    bullet.createCollisionShape(
                        bullet.GEOM_BOX, halfExtents=half, physicsClientId=client
                    )
                ),
                centre,
            )
            for half, centre in HAND_BOXES
        )

    # --- time -----------------------------------------------------------------------------

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.b.stepSimulation(physicsClientId=self.client)
        self.steps += n
        self.sim_time_s += n * self.dt
        work.charge("physics_step", n)

    # --- entities -------------------------------------------------------------------------

    def entity(self, name: str) -> Entity:
        try:
            return self.entities[name]
        except KeyError:
            raise KeyError(f"unknown scene entity {name!r}") from None

    def com_pose(self, e: Entity) -> tuple[Vec3, Quat]:
        """The inertial frame's world pose (what pybullet reports and resets)."""
        if e.link < 0:
            p, q = self.b.getBasePositionAndOrientation(e.body, physicsClientId=self.client)
        else:
            s = self.b.getLinkState(e.body, e.link, physicsClientId=self.client)
            p, q = s[0], s[1]
        return tuple(p), tuple(q)

    def pose(self, e: Entity) -> tuple[Vec3, Quat]:
        """The entity's own frame (its URDF link frame) in the world."""
        if e.link >= 0:
            s = self.b.getLinkState(e.body, e.link, physicsClientId=self.client)
            return tuple(s[4]), tuple(s[5])
        p, q = self.b.getBasePositionAndOrientation(e.body, physicsClientId=self.client)
        info = self.b.getDynamicsInfo(e.body, -1, physicsClientId=self.client)
        ip, iq = invert(tuple(info[3]), tuple(info[4]))
        return compose(tuple(p), tuple(q), ip, iq)

    def aabb(self, e: Entity) -> AABB:
        """The union of the AABBs of the entity's links."""
        boxes = [self.b.getAABB(e.body, link, physicsClientId=self.client) for link in e.links]
        lo = tuple(min(bx[0][k] for bx in boxes) for k in range(3))
        hi = tuple(max(bx[1][k] for bx in boxes) for k in range(3))
        return lo, hi

    def joint_position(self, e: Entity) -> float:
        assert e.joint is not None
        return float(self.b.getJointState(e.body, e.joint, physicsClientId=self.client)[0])

    def closest(self, e: Entity, body: int, distance: float, link_b: int | None = None) -> float:
        """The smallest distance between entity `e` and `body` (link) up to `distance`, or inf."""
        best = math.inf
        links: tuple[int, ...] = e.links if e.link >= 0 or len(e.links) > 1 else (-1,)
        kwargs: dict[str, int] = {} if link_b is None else {"linkIndexB": link_b}
        for link in links:
            work.charge("contact_query")
            pts = self.b.getClosestPoints(
                e.body, body, distance, linkIndexA=link, physicsClientId=self.client, **kwargs
            )
            for pt in pts:
                best = min(best, float(pt[8]))
        return best

    # --- the grasp constraint -------------------------------------------------------------

    def attach(self, held: Held) -> None:
        """Fix `held.entity` to the hand at its recorded relative pose."""
        self.detach()
        e = self.entity(held.entity)
        self._constraint = int(
            self.b.createConstraint(
                self.robot.arm_body,
                HAND_LINK,
                e.body,
                e.link,
                self.b.JOINT_FIXED,
                (0, 0, 0),
                held.rel_pos,
                (0, 0, 0),
                held.rel_orn,
                (0, 0, 0, 1),
                physicsClientId=self.client,
            )
        )
        self.b.changeConstraint(self._constraint, maxForce=2000, physicsClientId=self.client)
        self.held = held

    def detach(self) -> None:
        if self._constraint is not None:
            self.b.removeConstraint(self._constraint, physicsClientId=self.client)
        self._constraint = None
        self.held = None

    def constraint_vector(self) -> Vec3:
        """The force (N) the grasp constraint applied in the last step (zero without one)."""
        if self._constraint is None:
            return (0.0, 0.0, 0.0)
        f = self.b.getConstraintState(self._constraint, physicsClientId=self.client)
        return (float(f[0]), float(f[1]), float(f[2]))

    def hand_com(self) -> tuple[Vec3, Quat]:
        s = self.b.getLinkState(self.robot.arm_body, HAND_LINK, physicsClientId=self.client)
        return tuple(s[0]), tuple(s[1])

    def hand_clear(self, pos: Vec3, orn: Quat, ignore: tuple[int, ...]) -> bool:
        """True if the open hand with its TCP at (`pos`, `orn`) would touch no scene body
        except `ignore` (a query on collision shapes: nothing moves)."""
        bodies = sorted({e.body for e in self.entities.values()} - set(ignore))
        for shape, centre in self.hand_probe:
            p, q = compose(pos, orn, centre, (0.0, 0.0, 0.0, 1.0))
            for body in bodies:
                work.charge("contact_query")
                pts = self.b.getClosestPoints(
                    bodyA=-1,
                    bodyB=body,
                    distance=0.0,
                    collisionShapeA=shape,
                    collisionShapePositionA=p,
                    collisionShapeOrientationA=q,
                    physicsClientId=self.client,
                )
                if any(pt[8] < -0.001 for pt in pts):
                    return False
        return True

    # --- contacts -------------------------------------------------------------------------

    def contact_force(
        self, body: int, link: int | None = None, exclude: tuple[int, ...] = ()
    ) -> float:
        """Summed normal force of the last step's contacts of `body` (link) with other bodies."""
        kwargs: dict[str, int] = {} if link is None else {"linkIndexA": link}
        total = 0.0
        for c in self.b.getContactPoints(bodyA=body, physicsClientId=self.client, **kwargs):
            if c[2] not in exclude:
                total += float(c[9])
        return total
