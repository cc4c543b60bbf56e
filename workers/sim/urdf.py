"""Generated URDF text for furniture and simple objects, built from boxes and cylinders."""

from __future__ import annotations

from dataclasses import dataclass, field

Vec3 = tuple[float, float, float]
RGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class Shape:
    """A box (`size`) or a cylinder (`radius`, `length`) at `xyz`/`rpy` in its link frame."""

    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    size: Vec3 | None = None
    radius: float = 0.0
    length: float = 0.0

    def geometry(self) -> str:
        if self.size is not None:
            sx, sy, sz = self.size
            return f'<box size="{sx:.6f} {sy:.6f} {sz:.6f}"/>'
        return f'<cylinder radius="{self.radius:.6f}" length="{self.length:.6f}"/>'


@dataclass(frozen=True)
class Link:
    """A rigid link made of shapes; `mass` 0 makes a static link (for fixed bases)."""

    name: str
    shapes: tuple[Shape, ...]
    mass: float = 0.0
    rgba: RGBA = (0.7, 0.7, 0.7, 1.0)
    friction: float | None = None


@dataclass(frozen=True)
class Joint:
    """A joint from `parent` to `child` at `xyz` in the parent frame."""

    name: str
    kind: str  # "fixed" or "prismatic"
    parent: str
    child: str
    xyz: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (1.0, 0.0, 0.0)
    lower: float = 0.0
    upper: float = 0.0
    damping: float = 0.0
    friction: float = 0.0


@dataclass
class Robot:
    """A URDF robot: links (the first is the base) and joints."""

    name: str
    links: list[Link] = field(default_factory=list)
    joints: list[Joint] = field(default_factory=list)


def _vec(v: Vec3) -> str:
    return f"{v[0]:.6f} {v[1]:.6f} {v[2]:.6f}"


def _inertia(link: Link) -> str:
    """A box inertia over the link's shapes' bounding box (good enough for small parts)."""
    xs: list[float] = []
    ys: list[float] = []
    zs: list[float] = []
    for s in link.shapes:
        if s.size is not None:
            hx, hy, hz = (c / 2 for c in s.size)
        else:
            hx = hy = s.radius
            hz = s.length / 2
            if abs(s.rpy[1]) > 0.1 or abs(s.rpy[0]) > 0.1:  # lying cylinder: extent along x/y
                hx = hz = max(hx, s.length / 2)
        xs += [s.xyz[0] - hx, s.xyz[0] + hx]
        ys += [s.xyz[1] - hy, s.xyz[1] + hy]
        zs += [s.xyz[2] - hz, s.xyz[2] + hz]
    dx, dy, dz = max(xs) - min(xs), max(ys) - min(ys), max(zs) - min(zs)
    m = link.mass
    ixx, iyy, izz = m * (dy**2 + dz**2) / 12, m * (dx**2 + dz**2) / 12, m * (dx**2 + dy**2) / 12
    com = ((max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2, (max(zs) + min(zs)) / 2)
    return (
        f'<inertial><origin xyz="{_vec(com)}" rpy="0 0 0"/><mass value="{m:.6f}"/>'
        f'<inertia ixx="{ixx:.8f}" ixy="0" ixz="0" iyy="{iyy:.8f}" iyz="0" izz="{izz:.8f}"/>'
        "</inertial>"
    )


def render(robot: Robot) -> str:
    """The URDF document of `robot`."""
    out = [f'<?xml version="1.0"?>\n<robot name="{robot.name}">']
    for link in robot.links:
        r, g, b, a = link.rgba
        out.append(f'<link name="{link.name}">')
        if link.friction is not None:
            out.append(f'<contact><lateral_friction value="{link.friction:.4f}"/></contact>')
        if link.mass > 0:
            out.append(_inertia(link))
        else:
            out.append(
                '<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0"/>'
                '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>'
            )
        for s in link.shapes:
            origin = f'<origin xyz="{_vec(s.xyz)}" rpy="{_vec(s.rpy)}"/>'
            material = f'<material name="m_{link.name}"><color rgba="{r} {g} {b} {a}"/></material>'
            out.append(f"<visual>{origin}<geometry>{s.geometry()}</geometry>{material}</visual>")
            out.append(f"<collision>{origin}<geometry>{s.geometry()}</geometry></collision>")
        out.append("</link>")
    for j in robot.joints:
        out.append(f'<joint name="{j.name}" type="{j.kind}">')
        out.append(f'<parent link="{j.parent}"/><child link="{j.child}"/>')
        out.append(f'<origin xyz="{_vec(j.xyz)}" rpy="0 0 0"/>')
        if j.kind == "prismatic":
            out.append(f'<axis xyz="{_vec(j.axis)}"/>')
            out.append(f'<limit lower="{j.lower}" upper="{j.upper}" effort="1000" velocity="2"/>')
            out.append(f'<dynamics damping="{j.damping}" friction="{j.friction}"/>')
        out.append("</joint>")
    out.append("</robot>\n")
    return "\n".join(out)
