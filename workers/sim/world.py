"""SimWorld: the PyBullet world behind the World protocol."""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from domains_store.model import Atom, Domain, HiddenValue, Position
from workers import work
from workers.sim.core import AABB, Held, SimCore
from workers.sim.png import write_png
from workers.sim.predicates import ROBOT, Groundings, container_bin, open_bin
from workers.sim.skills.common import SkillCall
from workers.sim.skills.registry import get_skill
from workers.world import Arg, ContinuousParam, ExecResult, GeometricWorld

log = logging.getLogger(__name__)

#: the direction the pictures' camera looks from, when a scene gives no camera: from the
#: front right, above (the paper's room's camera's)
CAMERA_FROM = (1.7, -3.05, 3.3)
CAMERA_FOV_DEG = 50.0


@dataclass(frozen=True)
class _Saved:
    bullet_id: int
    held: Held | None
    arm_target: tuple[float, ...]
    finger_target: tuple[float, float]
    place: str = "origin"


class SimWorld(GeometricWorld):
    """A rearrangement scene in its own pybullet client (DIRECT mode).

    `execute` runs one basic skill of the skills registry (its PDDL arguments in order;
    positions as `Position`);
    `holds`/`state` measure predicates without stepping physics; `save`/`restore` use
    pybullet's in-memory states plus the grasp constraint, which pybullet does not store.
    """

    name = "pybullet"

    def __init__(self, bullet: Any, core: SimCore, domain: Domain, pictures: bool = True) -> None:
        self._b = bullet
        #: whether it was built with the robot's visual meshes (it can render pictures)
        self.pictures = pictures
        self.core = core
        self.domain = domain
        self.positions: dict[str, tuple[float, float, float]] = {"origin": (0.0, 0.0, 0.0)}
        self._ground = Groundings(core, self.positions)
        self._saved: dict[int, _Saved] = {}
        self._closed = False
        self._moving_links = _moving_links(bullet, core)
        self._camera: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None

    # --- protocol: states -----------------------------------------------------------------

    def save(self) -> int:
        """Remember the current state (bodies, joints, what is held); returns its id."""
        work.charge("save_state")
        sid = int(self._b.saveState(physicsClientId=self.core.client))
        r = self.core.robot
        self._saved[sid] = _Saved(
            sid, self.core.held, r.arm_target, r.finger_target, self.core.place
        )
        return sid

    def restore(self, state_id: int) -> None:
        """Return to a saved state: bodies and joints, the grasp constraint, motor targets."""
        saved = self._saved[state_id]
        core = self.core
        core.detach()
        self._b.restoreState(stateId=saved.bullet_id, physicsClientId=core.client)
        core.place = saved.place
        self._renew_solver_state(saved.held, saved.arm_target, saved.finger_target)

    def _renew_solver_state(
        self,
        held: Held | None,
        arm_target: tuple[float, ...],
        finger_target: tuple[float, float],
    ) -> None:
        """Give the simulation the solver state a restore gives it: no contact caches, the
        grasp constraint created anew (at its recorded pose), the motor targets commanded.

        `restore` ends with this, and so does every skill (`execute`): pybullet's own state
        is restored bit for bit, but these are not part of it, so a run that went on live
        after a skill would differ, in the last bits, from one restored there, and a placing
        that depends on them (the cube set into a drawer opened 12 cm) could succeed on one
        path and fail on the other. With both alike, what follows a state depends on that
        state alone, whether it was restored or reached."""
        core = self.core
        core.detach()
        self._drop_contact_caches()
        if held is not None:
            core.attach(held)
        core.robot.command_arm(arm_target)
        core.robot.command_fingers(*finger_target)

    def _drop_contact_caches(self) -> None:
        """Forget cached contacts: restoreState keeps the contact manifolds (and their
        impulses) of the state before it, which would make a run after a restore depend on
        what ran before. Re-registering a collision object (by setting its filter) drops
        its manifolds; only moving links have any."""
        b, client = self._b, self.core.client
        for body, link in self._moving_links:
            b.setCollisionFilterGroupMask(body, link, 1, -1, physicsClientId=client)

    def free(self, state_id: int) -> None:
        saved = self._saved.pop(state_id, None)
        if saved is not None:
            self._b.removeState(saved.bullet_id, physicsClientId=self.core.client)

    # --- protocol: acting -----------------------------------------------------------------

    def add_position(self, position: Position) -> None:
        """Make a named position known (execute also learns positions from its arguments)."""
        self.positions[position.name] = tuple(float(v) for v in position.xyz)  # type: ignore[assignment]

    def remove_position(self, name: str) -> None:
        """Forget a named position (not `origin`); unknown names are ignored."""
        if name != "origin":
            self.positions.pop(name, None)

    def _name(self, arg: Arg) -> str:
        if isinstance(arg, Position):
            self.add_position(arg)
            return arg.name
        return str(arg)

    def execute(
        self, action: str, args: Sequence[Arg], continuous: Mapping[str, HiddenValue] | None = None
    ) -> ExecResult:
        """Run basic skill `action` with PDDL arguments `args` (see the initial domain).

        Returns success, or failure with the reason; a failed skill leaves the world in a
        consistent physical state (see each skill)."""
        names = [self._name(a) for a in args]
        try:
            return self._dispatch(action, names, dict(continuous or {}))
        except (KeyError, ValueError) as exc:
            msg = exc.args[0] if exc.args else str(exc)
            return ExecResult(False, f"{action}: {msg}")
        finally:
            r = self.core.robot
            self._renew_solver_state(self.core.held, r.arm_target, r.finger_target)

    def _dispatch(self, action: str, a: list[str], cont: dict[str, HiddenValue]) -> ExecResult:
        if not self.domain.has_action(action):
            return ExecResult(False, f"unknown action {action}")
        n = len(self.domain.action(action).parameters)
        if len(a) != n:
            return ExecResult(False, f"{action} takes {n} arguments, got {len(a)}")
        if a[-1] != ROBOT:
            return ExecResult(False, f"unknown robot {a[-1]}")
        skill = get_skill(action)
        if skill is None:
            return ExecResult(False, f"action {action} has no skill")
        return skill.run(SkillCall(self.core, self.positions, self._ground, tuple(a), cont))

    def continuous_parameters(self, action: str) -> tuple[ContinuousParam, ...]:
        """The skill's parameters the planner never sees (move's direction and distance)."""
        skill = get_skill(action)
        return skill.continuous if skill is not None else ()

    # --- protocol: measuring --------------------------------------------------------------

    def holds(self, atom: Atom) -> bool:
        """Truth of a ground atom now; KeyError for unknown names. No simulation step."""
        if atom.predicate == "=":
            return atom.args[0] == atom.args[1]
        return self._ground.holds(atom.predicate, atom.args)

    def state(self, atoms: Sequence[Atom] | None = None) -> frozenset[Atom]:
        """The true atoms among `atoms` (default: every typed grounding of the domain's
        predicates over the scene's entities, the constants and the known positions)."""
        cands = self.candidate_atoms() if atoms is None else atoms
        return frozenset(a for a in cands if self.holds(a))

    def candidate_atoms(self) -> tuple[Atom, ...]:
        """Every typed grounding of the domain's predicates over the world's names."""
        objects = self.object_types()
        h = self.domain.hierarchy
        out: list[Atom] = []
        for pred in self.domain.predicates:
            pools = [
                sorted(o for o, ts in objects.items() if any(h.is_subtype(t, p.type) for t in ts))
                for p in pred.params
            ]
            for combo in itertools.product(*pools):
                out.append(Atom(pred.name, tuple(combo)))
        return tuple(out)

    def object_types(self) -> dict[str, tuple[str, ...]]:
        """Names the world knows, with their types in the initial domain."""
        out: dict[str, tuple[str, ...]] = {c: (t,) for c, t in self.domain.constants}
        for name, e in self.core.entities.items():
            if not e.grasps:
                out[name] = ("item",)
            elif e.is_part:
                out[name] = ("item", "item-graspable", "item-part")
            else:
                out[name] = ("item", "item-graspable", "item-loose")
        for p in self.positions:
            out.setdefault(p, ("position",))
        return out

    def objects_near(self, entities: Sequence[str], radius: float) -> tuple[str, ...]:
        """The goal entities plus every scene entity within `radius` of one of them, sorted."""
        core = self.core
        found = {n for n in entities if n in core.entities}
        for name, e in core.entities.items():
            if name in found:
                continue
            for g in entities:
                if g in core.entities:
                    ge = core.entities[g]
                    if ge.body == e.body and (ge.is_part or e.is_part):
                        d = _aabb_distance(core.aabb(ge), core.aabb(e))
                    else:
                        d = min(core.closest(e, ge.body, radius, link) for link in _links(ge))
                elif g in self.positions:
                    d = _point_distance(self.positions[g], core.aabb(e))
                elif g == ROBOT:
                    continue  # a goal about the robot's hand: only its objects have a place
                else:
                    raise KeyError(f"unknown entity {g!r}")
                if d <= radius:
                    found.add(name)
                    break
        return tuple(sorted(found))

    # --- extras ---------------------------------------------------------------------------

    def bounding_box(self, entity: str) -> AABB:
        """The combined AABB of an entity: ((x0, y0, z0), (x1, y1, z1))."""
        return self.core.aabb(self.core.entity(entity))

    def receptacle(self, entity: str) -> AABB | None:
        """An open drawer's bin as far as it is pulled out of the cupboard (`open_bin`), or an
        open-top container's inside (`container_bin`); None for a closed drawer and any other
        entity."""
        e = self.core.entity(entity)
        return open_bin(self.core, e) if e.is_part else container_bin(self.core, e)

    @property
    def arm_base_z(self) -> float:
        """Height of the arm's base (panda_link0) above the floor."""
        return float(self.core.robot.link0_matrix()[2, 3])

    @property
    def sim_time_s(self) -> float:
        """Simulated seconds since the world was created (after its initial settling)."""
        return self.core.sim_time_s

    def camera(self, width: int, height: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The snapshot camera's view and projection matrices (4x4, column-major, OpenGL)."""
        b = self._b
        eye, target = self.camera_pose()
        view = b.computeViewMatrix(eye, target, (0, 0, 1))
        proj = b.computeProjectionMatrixFOV(CAMERA_FOV_DEG, width / height, 0.05, 30)
        return tuple(view), tuple(proj)

    def camera_pose(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(eye, target): the scene's camera, else one that sees every entity and the robot:
        aimed at the middle of their boxes, from `CAMERA_FROM`'s direction, as far as the box's
        bounding sphere needs to fit the field of view."""
        spec = self.core.scene.camera
        if spec is not None:
            return spec.eye, spec.target
        if self._camera is None:
            boxes = [self.core.aabb(e) for e in self.core.entities.values()]
            # the robot's start (the origin) is in the picture too
            lo = [min(min(b[0][i] for b in boxes), 0.0) for i in range(3)]
            hi = [max(max(b[1][i] for b in boxes), 0.0) for i in range(3)]
            mid = [(lo[i] + hi[i]) / 2 for i in range(3)]
            target = (mid[0], mid[1], min(mid[2], 0.4))
            radius = 0.5 * math.dist(lo, hi)
            # a sphere seen whole at this distance; the floor's corners may fall outside
            distance = radius / math.sin(math.radians(CAMERA_FOV_DEG) / 2) * 0.82
            norm = math.sqrt(sum(c * c for c in CAMERA_FROM))
            eye = (
                target[0] + CAMERA_FROM[0] / norm * distance,
                target[1] + CAMERA_FROM[1] / norm * distance,
                target[2] + CAMERA_FROM[2] / norm * distance,
            )
            self._camera = (eye, target)
        return self._camera

    def camera_image(self, width: int = 800, height: int = 600) -> np.ndarray:
        """The current state from the fixed camera (TinyRenderer): RGB, `height` rows."""
        if not self.pictures:
            raise RuntimeError("this world was opened without pictures (open it with them)")
        b = self._b
        view, proj = self.camera(width, height)
        img = b.getCameraImage(
            width, height, view, proj, renderer=b.ER_TINY_RENDERER, physicsClientId=self.core.client
        )
        rgba = np.reshape(np.asarray(img[2], dtype=np.uint8), (height, width, 4))
        return rgba[:, :, :3]

    def snapshot_png(self, path: str | Path, width: int = 800, height: int = 600) -> None:
        """Render the current state from the fixed camera to a PNG file."""
        write_png(path, width, height, self.camera_image(width, height).tobytes())

    def label_anchors(self) -> list[tuple[str, str, tuple[float, float, float]]]:
        """(name, kind, point) of what a picture names: the top centre of each object's box
        (kind `object`), the robot above its base, and the named positions (`position`)."""
        out: list[tuple[str, str, tuple[float, float, float]]] = []
        for name, e in self.core.entities.items():
            lo, hi = self.core.aabb(e)
            out.append((name, "object", ((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2])))
        lo, hi = self._b.getAABB(self.core.robot.base_body, -1, physicsClientId=self.core.client)
        out.append((ROBOT, "object", ((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2])))
        out += [(name, "position", xyz) for name, xyz in self.positions.items()]
        return out

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect the client (idempotent)."""
        if not self._closed:
            self._saved.clear()
            self._b.disconnect(physicsClientId=self.core.client)
            self._closed = True


def _moving_links(b: Any, core: SimCore) -> tuple[tuple[int, int], ...]:
    """(body, link) of every collision object that can move: links with mass (a fixed
    base has none)."""
    out: list[tuple[int, int]] = []
    bodies = sorted({e.body for e in core.entities.values()} | set(core.robot_bodies))
    for body in bodies:
        for link in range(-1, b.getNumJoints(body, physicsClientId=core.client)):
            if b.getDynamicsInfo(body, link, physicsClientId=core.client)[0] > 0.0:
                out.append((body, link))
    return tuple(out)


def _links(e: Any) -> tuple[int, ...]:
    return tuple(e.links)


def _aabb_distance(a: AABB, b: AABB) -> float:
    gaps = [max(0.0, a[0][k] - b[1][k], b[0][k] - a[1][k]) for k in range(3)]
    return math.sqrt(sum(g * g for g in gaps))


def _point_distance(p: tuple[float, float, float], box: AABB) -> float:
    gaps = [max(0.0, box[0][k] - p[k], p[k] - box[1][k]) for k in range(3)]
    return math.sqrt(sum(g * g for g in gaps))
