"""Geometric groundings of the domain's predicates (digest §3); none steps the simulation."""

from __future__ import annotations

import math
from collections.abc import Callable

from workers import work
from workers.sim.builder import Entity
from workers.sim.core import AABB, SimCore
from workers.sim.furniture import HANDLE_RADIUS, HANDLE_STANDOFF
from workers.sim.geometry import Vec3
from workers.sim.reach import GRASP_IDS, entity_reachable, grasp_index, position_reachable
from workers.sim.robot import FINGER_JOINTS

#: The thickness of a drawer's front plate allowed for (the cupboard's walls are thinner).
DRAWER_FRONT = 0.03

ROBOT = "robot1"

#: How far a drawer's bin stays inside its side walls (its front plate is wider than the bin)
DRAWER_SIDE = 0.03

#: How much of a drawer's bin must be out of the cupboard for it to take an object (m)
OPEN_BIN_DEPTH = 0.05


def drawer_bin(core: SimCore, e: Entity) -> AABB:
    """A part's AABB behind its front plate: the handle stands off in front of the plate, and
    what rests on the handle or the plate is not in the drawer."""
    (x0, y0, z0), hi = core.aabb(e)
    return (x0, y0 + HANDLE_STANDOFF + HANDLE_RADIUS + DRAWER_FRONT, z0), hi


#: How far a place's position stays inside a container's walls (m): about a small object's
#: half width, so that the object set down there is within the walls
CONTAINER_SIDE = 0.03


def container_bin(core: SimCore, e: Entity) -> AABB | None:
    """An open-top container's inside: its AABB inside its walls (by `CONTAINER_SIDE` more),
    above its floor. None for an entity that is not a container, or one too small for that."""
    if e.wall is None:
        return None
    (x0, y0, z0), (x1, y1, z1) = core.aabb(e)
    side = e.wall + CONTAINER_SIDE
    if x1 - x0 <= 2 * side or y1 - y0 <= 2 * side:
        return None
    return (x0 + side, y0 + side, z0 + e.wall), (x1 - side, y1 - side, z1)


def open_bin(core: SimCore, e: Entity) -> AABB | None:
    """The part of a drawer's bin pulled out in front of its body (the cupboard's corpus),
    inside its side walls: where a place puts things into the drawer. None while less than
    `OPEN_BIN_DEPTH` of it is out (a closed drawer has no place to put things)."""
    (x0, y0, z0), (x1, y1, z1) = drawer_bin(core, e)
    body = [o for o in core.entities.values() if o.body == e.body and not o.is_part]
    if body:
        y1 = min(y1, core.aabb(body[0])[0][1])
    if y1 - y0 < OPEN_BIN_DEPTH:
        return None
    return (x0 + DRAWER_SIDE, y0, z0), (x1 - DRAWER_SIDE, y1, z1)


class Groundings:
    """Truth of ground atoms in the live simulation.

    Positions are known by name (`positions`); every other argument must be a scene entity,
    the robot `robot1`, or a grasp id."""

    def __init__(self, core: SimCore, positions: dict[str, Vec3]) -> None:
        self.core = core
        self.positions = positions
        self.p = core.scene.predicates
        self._table: dict[str, Callable[..., bool]] = {
            "empty-hand": self._empty_hand,
            "in-hand": self._in_hand,
            "grasped-with": self._grasped_with,
            "holding-part": self._holding_part,
            "in-reach": self._in_reach,
            "at": self._at,
            "inside": self._inside,
            "on": self._on,
            "open": self._open,
            "clear": self._clear,
            "has-grasp": self._has_grasp,
        }

    def holds(self, predicate: str, args: tuple[str, ...]) -> bool:
        fn = self._table.get(predicate)
        if fn is None:
            raise KeyError(f"predicate {predicate} has no grounding")
        arity = fn.__code__.co_argcount - 1  # bound methods: minus self
        if len(args) != arity:
            raise KeyError(f"predicate {predicate} takes {arity} arguments, got {len(args)}")
        return bool(fn(*args))

    def _robot(self, rob: str) -> None:
        if rob != ROBOT:
            raise KeyError(f"unknown robot {rob!r}")

    # --- hand -----------------------------------------------------------------------------

    def _empty_hand(self, rob: str) -> bool:
        """No item lies between the fingers."""
        self._robot(rob)
        return not any(self._between_fingers(n) for n in self.core.entities)

    def _in_hand(self, obj: str, rob: str) -> bool:
        """Fingers opened at least `empty_hand_opening` and both within `in_hand_distance`."""
        self._robot(rob)
        return self._between_fingers(obj)

    def _grasped_with(self, obj: str, gid: str, rob: str) -> bool:
        """In hand, and the grasp used was `gid`."""
        held = self.core.held
        return (
            self._has_grasp(obj, gid)
            and self._in_hand(obj, rob)
            and held is not None
            and held.gid == gid
        )

    def _holding_part(self, rob: str) -> bool:
        """The hand holds a part of furniture (a drawer): the robot cannot drive."""
        self._robot(rob)
        held = self.core.held
        return held is not None and self.core.entity(held.entity).is_part

    def _between_fingers(self, obj: str) -> bool:
        core = self.core
        e = core.entity(obj)
        f1, f2 = core.robot.fingers()
        if f1 + f2 < self.p.empty_hand_opening:
            return False
        d = self.p.in_hand_distance
        arm = core.robot.arm_body
        return all(self._finger_distance(e, arm, finger, d) < d for finger in FINGER_JOINTS)

    def _finger_distance(self, e: Entity, arm: int, finger: int, d: float) -> float:
        best = math.inf
        links = e.links if (e.link >= 0 or len(e.links) > 1) else (-1,)
        for link in links:
            work.charge("contact_query")
            for pt in self.core.b.getClosestPoints(
                arm, e.body, d, linkIndexA=finger, linkIndexB=link, physicsClientId=self.core.client
            ):
                best = min(best, float(pt[8]))
        return best

    # --- robot placement -----------------------------------------------------------------

    def _in_reach(self, target: str, rob: str) -> bool:
        """Position: place could reach it now; entity: one of its grasps can be reached."""
        self._robot(rob)
        if target in self.positions:
            return position_reachable(self.core, self.positions[target])
        e = self.core.entity(target)
        return bool(e.grasps) and entity_reachable(self.core, e)

    def _at(self, target: str, rob: str) -> bool:
        """The robot stands at `target`: it is what the robot last navigated to (`origin`
        at the start). One place at a time, whatever else is near."""
        self._robot(rob)
        if target not in self.positions:
            self.core.entity(target)  # unknown names raise
        return target == self.core.place

    # --- objects --------------------------------------------------------------------------

    def _inside(self, container: str, contained: str) -> bool:
        """The contained AABB lies within the container's AABB; for a drawer, within its bin,
        i.e. behind its front plate (the handle stands off in front, and an object resting on
        the handle is not in the drawer)."""
        if container == contained:
            return False
        c = self.core.entity(container)
        a0, a1 = drawer_bin(self.core, c) if c.is_part else self.core.aabb(c)
        b0, b1 = self.core.aabb(self.core.entity(contained))
        return all(a0[k] <= b0[k] and b1[k] <= a1[k] for k in range(3))

    def _on(self, supporting: str, supported: str) -> bool:
        """The supported bottom within `on_tolerance` of the supporting top, and the supported
        origin over the supporting footprint."""
        if supporting == supported:
            return False
        core = self.core
        (a0, a1) = core.aabb(core.entity(supporting))
        (b0, _) = core.aabb(core.entity(supported))
        tol = self.p.on_tolerance
        if not (a1[2] - tol < b0[2] < a1[2] + tol):
            return False
        x, y, _ = core.pose(core.entity(supported))[0]
        return a0[0] <= x <= a1[0] and a0[1] <= y <= a1[1]

    def _clear(self, obj: str) -> bool:
        """Nothing rests on the item (no entity is `on` it); a position is always clear."""
        if obj in self.positions:
            return True
        self.core.entity(obj)  # unknown names raise
        return not any(self._on(obj, other) for other in self.core.entities if other != obj)

    def _open(self, obj: str) -> bool:
        """A part whose joint is pulled out beyond `open_threshold`; never for other items."""
        e = self.core.entity(obj)
        return e.is_part and self.core.joint_position(e) > self.p.open_threshold

    # --- static ---------------------------------------------------------------------------

    def _has_grasp(self, obj: str, gid: str) -> bool:
        """The entity has that pre-defined grasp; a position has grasp0 (the authors' typing
        device that lets nav-in-reach target positions)."""
        i = grasp_index(gid) if gid in GRASP_IDS else -1
        if i < 0:
            raise KeyError(f"unknown grasp id {gid!r}")
        if obj in self.positions:
            return i == 0
        return i < len(self.core.entity(obj).grasps)
