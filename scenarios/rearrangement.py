"""The spec of a simulated rearrangement scene (its `scene.yaml`), validated by pydantic."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from scenarios.catalog import SceneInfo, inside_bundle

Vec3 = tuple[float, float, float]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Pose(_Spec):
    """A position (m) and roll/pitch/yaw (degrees)."""

    xyz: Vec3
    rpy: Vec3 = (0.0, 0.0, 0.0)


class GraspSpec(_Spec):
    """A pre-defined grasp of an entity.

    `approach` top: the hand points down; side: the hand points horizontally. `offset` is the
    grasp point relative to the entity's origin in its heading frame (its x axis projected on
    the floor). `yaw` turns the approach heading relative to the entity's heading; the grasp is
    equivalent under turns by `symmetry` degrees, and the one closest to the robot's heading is
    used. `roll` turns the hand about the approach axis (90: fingers close vertically).
    """

    approach: Literal["top", "side"] = "top"
    offset: Vec3 = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    roll: float = 0.0
    symmetry: float = Field(default=360.0, gt=0.0, le=360.0)


class HandleSpec(_Spec):
    """A bar handle on top of a lid, along its x axis; `height` of the bar's axis."""

    radius: float = Field(gt=0.0)
    length: float = Field(gt=0.0)
    height: float = Field(gt=0.0)


class DrawerSpec(_Spec):
    """A drawer of a cupboard: a prismatic link sliding out of the front (-y) face."""

    name: str = Field(pattern=r"^[a-z][a-z0-9_\-]*$")
    bottom: float = Field(ge=0.0)
    height: float = Field(gt=0.0)
    travel: float = Field(gt=0.0)
    handle_x: float = 0.0  # the handle's offset along the front (clear of the handle above)
    damping: float = Field(default=8.0, ge=0.0)
    friction: float = Field(default=0.0, ge=0.0)
    nav_angle: float | None = None
    nav_min_dist: float = 0.0
    grasps: tuple[GraspSpec, ...] = ()


class ObjectSpec(_Spec):
    """One scene object: a pybullet_data model or a generated piece of furniture."""

    name: str = Field(pattern=r"^[a-z][a-z0-9_\-]*$")
    model: Literal["urdf", "table", "box", "cylinder", "container", "lid", "shelf", "cupboard"]
    pose: Pose
    #: a URDF file of the bundle, else of pybullet_data (a relative path that stays inside)
    urdf: str | None = Field(default=None, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_./\-]*\.urdf$")
    scale: float = Field(default=1.0, gt=0.0)
    size: Vec3 | None = None
    radius: float | None = None
    height: float | None = None
    wall: float = 0.01
    mass: float = 0.1
    fixed: bool = False
    friction: float | None = None
    rgba: tuple[float, float, float, float] | None = None
    handle: HandleSpec | None = None
    boards: int = 0
    board_spacing: float = 0.0
    drawers: tuple[DrawerSpec, ...] = ()
    grasps: tuple[GraspSpec, ...] = ()
    nav_angle: float | None = None
    nav_min_dist: float = 0.0

    @field_validator("urdf")
    @classmethod
    def _stays_inside(cls, v: str | None) -> str | None:
        if v is not None and ".." in v.split("/"):
            raise ValueError(f"{v!r}: a path may not leave the bundle (`..`)")
        return v

    @model_validator(mode="after")
    def _check(self) -> ObjectSpec:
        needs_size = {"table", "box", "container", "lid", "shelf", "cupboard"}
        if self.model == "urdf" and not self.urdf:
            raise ValueError(f"{self.name}: model urdf needs `urdf`")
        if self.model in needs_size and self.size is None:
            raise ValueError(f"{self.name}: model {self.model} needs `size`")
        if self.model == "cylinder" and (self.radius is None or self.height is None):
            raise ValueError(f"{self.name}: a cylinder needs `radius` and `height`")
        if self.model == "lid" and self.handle is None:
            raise ValueError(f"{self.name}: a lid needs a `handle`")
        if self.model == "shelf" and (self.boards < 1 or self.board_spacing <= 0):
            raise ValueError(f"{self.name}: a shelf needs `boards` and `board_spacing`")
        if self.drawers and self.model != "cupboard":
            raise ValueError(f"{self.name}: only a cupboard has drawers")
        return self


class RobotSpec(_Spec):
    """The box base with a Panda arm mounted on it."""

    base_size: Vec3
    base_z: float
    arm_mount: Vec3
    start: Vec3  # x, y, yaw (deg)
    start_joints: tuple[float, float, float, float, float, float, float]  # degrees
    finger_friction: float = 2.0


class SkillSpec(_Spec):
    """Parameters of the four skills."""

    joint_speed: float = Field(gt=0.0)
    cartesian_speed: float = Field(gt=0.0)
    approach_distance: float = Field(gt=0.0)
    hover: float = Field(gt=0.0)
    entry_distance: float = Field(gt=0.0)
    max_descent: float = Field(gt=0.0)
    #: a place position where the open hand would collide is raised by up to this much (in
    #: `lift_step` steps) to the first clear height, and the object set down from there
    max_lift: float = Field(default=0.0, ge=0.0)
    lift_step: float = Field(default=0.02, gt=0.0)
    contact_force: float = Field(gt=0.0)
    move_force: float = Field(gt=0.0)
    retreat: float = Field(gt=0.0)
    settle: float = Field(ge=0.0)
    finger_force: float = Field(gt=0.0)
    nav_radii: Vec3
    nav_angles: int = Field(ge=1)
    nav_position_min_dist: float = 0.0


class PredicateSpec(_Spec):
    """Thresholds of the predicate groundings (digest §3)."""

    at_max_distance: float = 1.0
    on_tolerance: float = 0.03
    in_hand_distance: float = 0.01
    empty_hand_opening: float = 0.005
    open_threshold: float = 0.05


class CameraSpec(_Spec):
    """Where the pictures' camera stands and what it looks at (m)."""

    eye: Vec3
    target: Vec3


class VariantSpec(_Spec):
    """An initial-state variant: pose overrides of some objects."""

    description: str = ""
    poses: dict[str, Pose] = Field(default_factory=dict)


class RearrangementScene(BaseModel):
    """A whole simulated scene: world settings, robot, skills, thresholds, objects, variants."""

    model_config = ConfigDict(extra="ignore", frozen=True)

    name: str
    kind: Literal["pybullet"]
    domain: str
    #: the bundle's folder: its own URDF files are found there
    folder: Path | None = Field(default=None, exclude=True)
    time_step: float = Field(gt=0.0)
    #: constraint solver iterations per step (pybullet's default is 50)
    solver_iterations: int = Field(default=50, ge=1)
    gravity: float
    robot: RobotSpec
    skills: SkillSpec
    predicates: PredicateSpec
    objects: tuple[ObjectSpec, ...]
    variants: dict[str, VariantSpec] = Field(default_factory=dict)
    #: the pictures' camera; without one it is placed to see the whole scene
    camera: CameraSpec | None = None

    @model_validator(mode="after")
    def _check(self) -> RearrangementScene:
        names = [o.name for o in self.objects] + [d.name for o in self.objects for d in o.drawers]
        if len(set(names)) != len(names):
            raise ValueError("scene: an entity name is used twice")
        for vname, var in self.variants.items():
            for obj in var.poses:
                if obj not in names:
                    raise ValueError(f"variant {vname}: unknown object {obj}")
        return self

    def entity_names(self) -> tuple[str, ...]:
        """Objects then drawers, in spec order."""
        out: list[str] = []
        for o in self.objects:
            out.append(o.name)
            out.extend(d.name for d in o.drawers)
        return tuple(out)


def load_rearrangement(scene: SceneInfo) -> RearrangementScene:
    """The validated spec of a `kind: pybullet` scene."""
    return RearrangementScene.model_validate(
        {**scene.model_dump(exclude={"folder"}), "folder": scene.folder}
    )


def urdf_path(scene: RearrangementScene, urdf: str, data: str) -> Path:
    """Where object file `urdf` is: in the scene's bundle if it has it, else in pybullet's
    data folder `data`; FileNotFoundError naming both if neither has it."""
    if scene.folder is not None:
        own = inside_bundle(scene.folder, urdf)
        if own.is_file():
            return own
    shipped = Path(data) / urdf
    if shipped.is_file():
        return shipped
    where = f"the bundle {scene.folder} nor " if scene.folder is not None else ""
    raise FileNotFoundError(f"scene {scene.name}: urdf {urdf!r} is in neither {where}pybullet_data")
