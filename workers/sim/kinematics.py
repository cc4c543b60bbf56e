"""Panda arm kinematics: forward kinematics from the URDF in numpy, IK by pybullet, checked.

Both are pure functions of joint values and the arm's base pose: nothing here moves the
simulated robot, so predicates may use them.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from workers import work
from workers.sim.geometry import Array, Quat, Vec3, angle_between

PANDA_URDF = "franka_panda/panda.urdf"
TCP_LINK = "panda_grasptarget"
ARM_DOF = 7
#: height of joint 2 above panda_link0, and a bound on the TCP's distance from it
SHOULDER_HEIGHT = 0.333
MAX_REACH = 0.95


def _tf(xyz: Sequence[float], rpy: Sequence[float]) -> Array:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    t = np.eye(4)
    t[:3, :3] = np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    t[:3, 3] = xyz
    return t


def _cross_rows(a: Array, b: Array) -> Array:
    """Row-wise cross products of two (n, 3) arrays (much cheaper than np.cross here)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _rot_axis(axis: Array, angle: float) -> Array:
    x, y, z = axis
    c, s, v = math.cos(angle), math.sin(angle), 1 - math.cos(angle)
    t = np.eye(4)
    t[:3, :3] = np.array(
        [
            [x * x * v + c, x * y * v - z * s, x * z * v + y * s],
            [x * y * v + z * s, y * y * v + c, y * z * v - x * s],
            [x * z * v - y * s, y * z * v + x * s, z * z * v + c],
        ]
    )
    return t


def _quat_of(m: Array) -> Quat:
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = (
            0.25 * s,
            (m[2, 1] - m[1, 2]) / s,
            (m[0, 2] - m[2, 0]) / s,
            (m[1, 0] - m[0, 1]) / s,
        )
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x, y, z = (
            (m[2, 1] - m[1, 2]) / s,
            0.25 * s,
            (m[0, 1] + m[1, 0]) / s,
            (m[0, 2] + m[2, 0]) / s,
        )
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x, y, z = (
            (m[0, 2] - m[2, 0]) / s,
            (m[0, 1] + m[1, 0]) / s,
            0.25 * s,
            (m[1, 2] + m[2, 1]) / s,
        )
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x, y, z = (
            (m[1, 0] - m[0, 1]) / s,
            (m[0, 2] + m[2, 0]) / s,
            (m[1, 2] + m[2, 1]) / s,
            0.25 * s,
        )
    return (float(x), float(y), float(z), float(w))


def _matrix_of(q: Quat) -> Array:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True)
class _ChainJoint:
    origin: Array
    axis: Array | None  # None for fixed joints
    z_axis: bool = False  # the axis is the local z (all of the Panda's are)


def _max_norm_about_z(a: Array, b: Array) -> float:
    """max over q of |a + Rz(q) b|: b's horizontal part turned to line up with a's."""
    horizontal = math.hypot(a[0], a[1]) + math.hypot(b[0], b[1])
    return math.hypot(horizontal, a[2] + b[2])


@dataclass(frozen=True)
class WristBound:
    """A necessary condition for a TCP pose, checked without IK: the last arm joint's origin
    (the wrist) lies `offset` metres behind the TCP along its approach axis, and no joint
    values put it farther than `reach` from the shoulder (joint 2's origin)."""

    offset: float
    reach: float


def wrist_bound(joints: Sequence[_ChainJoint]) -> WristBound | None:
    """The wrist bound of an arm chain whose joints turn about their local z axes, or None if
    the chain has not that shape (or the TCP is not straight ahead of the last joint).

    The reach is the triangle inequality over the links from the shoulder to the wrist, except
    for the first two, which are bounded exactly (`_max_norm_about_z`): for the Panda that is
    the exact maximum (0.807 m), where the plain sum of link lengths would say 0.879 m."""
    revolute = [i for i, j in enumerate(joints) if j.axis is not None]
    if len(revolute) < 4 or not all(joints[i].z_axis for i in revolute):
        return None
    shoulder, elbow, last = revolute[1], revolute[2], revolute[-1]
    if any(joints[i].axis is None for i in range(shoulder, last + 1)):
        return None
    first = joints[elbow]
    a = first.origin[:3, :3].T @ first.origin[:3, 3]
    reach = _max_norm_about_z(a, joints[elbow + 1].origin[:3, 3])
    reach += sum(float(np.linalg.norm(j.origin[:3, 3])) for j in joints[elbow + 2 : last + 1])
    tail = np.eye(4)
    for j in joints[last + 1 :]:
        tail = tail @ j.origin
    straight = np.allclose(tail[:2, 3], 0.0, atol=1e-9) and np.allclose(
        tail[:3, 2], (0.0, 0.0, 1.0), atol=1e-9
    )
    return WristBound(float(tail[2, 3]), reach) if straight else None


@dataclass(frozen=True)
class PandaChain:
    """The joints from panda_link0 to the TCP, and the arm joints' limits."""

    joints: tuple[_ChainJoint, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    @functools.cached_property
    def wrist(self) -> WristBound | None:
        """The chain's wrist bound (`wrist_bound`)."""
        return wrist_bound(self.joints)

    def wrist_too_far(
        self, base: Array, pos: Vec3, orn: Quat, pos_tol: float = 0.0, orn_tol: float = 0.0
    ) -> bool:
        """True if no joint values put the TCP within `pos_tol` metres and `orn_tol` radians of
        (`pos`, `orn`), with `base` the pose of panda_link0: the wrist would be out of reach of
        the shoulder. False when the chain has no wrist bound.

        Within those tolerances the wrist moves at most `pos_tol` plus the turn of the approach
        axis times the wrist offset: that is the slack."""
        bound = self.wrist
        if bound is None:
            return False
        slack = pos_tol + abs(bound.offset) * orn_tol + 1e-4
        shoulder = base[:3, 3] + base[:3, 2] * SHOULDER_HEIGHT
        wrist = np.asarray(pos, dtype=float) - bound.offset * _matrix_of(orn)[:, 2]
        return float(np.linalg.norm(wrist - shoulder)) > bound.reach + slack

    def frames(
        self,
        q: Sequence[float],
        base: Array,
        axes: Array | None = None,
        origins: Array | None = None,
    ) -> Array:
        """The TCP's 4x4 pose for arm joints `q`, with `base` the pose of panda_link0; fills
        `axes` and `origins` (7 x 3) with the joint axes and positions in the world."""
        work.charge("fk")
        t = base.copy()
        i = 0
        for j in self.joints:
            t = t @ j.origin
            if j.axis is None:
                continue
            if axes is not None and origins is not None:
                origins[i] = t[:3, 3]
            c, s = math.cos(q[i]), math.sin(q[i])
            if j.z_axis:
                # a turn about the local z axis mixes the first two columns only
                c0 = t[:3, 0].copy()
                t[:3, 0] = c * c0 + s * t[:3, 1]
                t[:3, 1] = c * t[:3, 1] - s * c0
                if axes is not None:
                    axes[i] = t[:3, 2]
            else:
                if axes is not None:
                    axes[i] = t[:3, :3] @ j.axis
                t = t @ _rot_axis(j.axis, q[i])
            i += 1
        return t

    def fk(self, q: Sequence[float], base: Array) -> tuple[Vec3, Quat]:
        """The TCP pose for arm joints `q`, with `base` the 4x4 pose of panda_link0."""
        t = self.frames(q, base)
        p = t[:3, 3]
        return (float(p[0]), float(p[1]), float(p[2])), _quat_of(t[:3, :3])

    def refine(
        self, q0: Sequence[float], base: Array, pos: Vec3, orn: Quat, iterations: int = 40
    ) -> tuple[float, ...]:
        """Damped least squares from `q0` towards the TCP pose, within the joint limits."""
        q = np.clip(np.asarray(q0, dtype=float), self.lower, self.upper)
        target_p = np.asarray(pos, dtype=float)
        target_r = _matrix_of(orn)
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        damping = 0.02
        best = math.inf
        stalls = 0
        eye6 = damping**2 * np.eye(6)
        axes = np.empty((ARM_DOF, 3))
        origins = np.empty((ARM_DOF, 3))
        for _ in range(iterations):
            t = self.frames(q, base, axes, origins)
            p, r = t[:3, 3], t[:3, :3]
            e_p = target_p - p
            e_o = 0.5 * _cross_rows(r.T, target_r.T).sum(axis=0)
            size = float(np.linalg.norm(e_p) + 0.1 * np.linalg.norm(e_o))
            if size < 2e-4 or size > 0.98 * best:
                stalls += 1
                if size < 2e-4 or stalls >= 4:
                    break
            else:
                stalls = 0
            best = min(best, size)
            jac = np.empty((6, ARM_DOF))
            jac[:3] = _cross_rows(axes, p - origins).T
            jac[3:] = axes.T
            err = np.concatenate([e_p, e_o])
            q = np.clip(q + jac.T @ np.linalg.solve(jac @ jac.T + eye6, err), lo, hi)
        return tuple(float(v) for v in q)


def spread_seeds(
    chain: PandaChain, count: int = 12, seed: int = 0
) -> tuple[tuple[float, ...], ...]:
    """A fixed, seeded spread of arm configurations over the joint ranges (IK restarts)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(chain.lower), np.asarray(chain.upper)
    return tuple(
        tuple(float(v) for v in lo + (hi - lo) * rng.random(ARM_DOF)) for _ in range(count)
    )


@functools.lru_cache(maxsize=1)
def panda_chain(data_path: str) -> PandaChain:
    """Parse the chain to the TCP from pybullet_data's panda.urdf."""
    root = ET.parse(Path(data_path) / PANDA_URDF).getroot()
    by_child: dict[str, ET.Element] = {}
    for j in root.iter("joint"):
        child = j.find("child")
        if child is not None:
            by_child[child.attrib["link"]] = j
    chain: list[ET.Element] = []
    link = TCP_LINK
    while link in by_child:
        j = by_child[link]
        chain.append(j)
        parent = j.find("parent")
        assert parent is not None
        link = parent.attrib["link"]
    chain.reverse()
    joints: list[_ChainJoint] = []
    lower: list[float] = []
    upper: list[float] = []
    for j in chain:
        o = j.find("origin")
        xyz = [
            float(v) for v in (o.attrib.get("xyz", "0 0 0") if o is not None else "0 0 0").split()
        ]
        rpy = [
            float(v) for v in (o.attrib.get("rpy", "0 0 0") if o is not None else "0 0 0").split()
        ]
        axis: Array | None = None
        if j.attrib["type"] in ("revolute", "continuous"):
            a = j.find("axis")
            axis = np.array(
                [float(v) for v in (a.attrib["xyz"] if a is not None else "1 0 0").split()]
            )
            lim = j.find("limit")
            assert lim is not None
            lower.append(float(lim.attrib["lower"]))
            upper.append(float(lim.attrib["upper"]))
        z_axis = axis is not None and bool(np.allclose(axis, (0.0, 0.0, 1.0)))
        joints.append(_ChainJoint(_tf(xyz, rpy), axis, z_axis))
    if len(lower) != ARM_DOF:
        raise ValueError(f"expected {ARM_DOF} arm joints to {TCP_LINK}, found {len(lower)}")
    return PandaChain(tuple(joints), tuple(lower), tuple(upper))


@dataclass(frozen=True)
class IKSolver:
    """Inverse kinematics for the TCP with pybullet's solver, accepted only when the forward
    kinematics confirm the pose within tolerance and the joints are within their limits."""

    bullet: Any  # the pybullet module
    client: int
    body: int
    tcp_link: int
    chain: PandaChain
    rest: tuple[float, ...]
    n_dof: int  # movable joints of the body (arm + fingers)
    pos_tol: float = 0.005
    orn_tol: float = 0.05

    def solve(
        self,
        base: Array,
        pos: Vec3,
        orn: Quat,
        seeds: Sequence[Sequence[float]] = (),
        near: Sequence[float] | None = None,
    ) -> tuple[float, ...] | None:
        """Arm joints placing the TCP at (`pos`, `orn`), or None.

        The first guess is pybullet's solver seeded with the body's current joints (it reads
        the state, never writes it), refined by damped least squares within the joint limits;
        then each of `seeds` is refined the same way. The first solution that forward
        kinematics confirms is returned. With `near`, a solution refined from it comes first
        (so consecutive poses of one motion stay on one branch)."""
        shoulder = base[:3, 3] + base[:3, 2] * SHOULDER_HEIGHT
        if float(np.linalg.norm(np.asarray(pos) - shoulder)) > MAX_REACH:
            return None
        # IK could only fail there, slowly (every seed refined): most failing poses end here
        if self.chain.wrist_too_far(base, pos, orn, self.pos_tol, self.orn_tol):
            return None
        if near is not None:
            q = self.chain.refine(near, base, pos, orn)
            if self.accept(q, base, pos, orn):
                return q
        sol = self.bullet.calculateInverseKinematics(
            self.body,
            self.tcp_link,
            pos,
            orn,
            maxNumIterations=30,
            residualThreshold=1e-5,
            physicsClientId=self.client,
        )
        first = tuple(float(v) for v in sol[:ARM_DOF])
        for guess in (first, *(tuple(s) for s in seeds)):
            q = self.chain.refine(guess, base, pos, orn)
            if self.accept(q, base, pos, orn):
                return q
        return None

    def accept(self, q: tuple[float, ...], base: Array, pos: Vec3, orn: Quat) -> bool:
        """True if `q` is within the limits and puts the TCP at the pose (tolerances)."""
        lo, hi = self.chain.lower, self.chain.upper
        if any(v < a - 1e-6 or v > b + 1e-6 for v, a, b in zip(q, lo, hi, strict=True)):
            return False
        p, o = self.chain.fk(q, base)
        return math.dist(p, pos) <= self.pos_tol and angle_between(o, orn) <= self.orn_tol
