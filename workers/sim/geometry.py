"""Small rigid-body helpers: quaternions (x, y, z, w), rotations and poses with numpy."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


def quat_mul(a: Quat, b: Quat) -> Quat:
    """The rotation `a` after `b` (Hamilton product)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_inv(q: Quat) -> Quat:
    return (-q[0], -q[1], -q[2], q[3])


def quat_axis(axis: Vec3, angle: float) -> Quat:
    s = math.sin(angle / 2)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2))


def rot_z(angle: float) -> Quat:
    return quat_axis((0.0, 0.0, 1.0), angle)


def quat_rpy(roll: float, pitch: float, yaw: float) -> Quat:
    """Fixed-axis roll, pitch, yaw (radians), as URDF and pybullet use them."""
    qx = quat_axis((1.0, 0.0, 0.0), roll)
    qy = quat_axis((0.0, 1.0, 0.0), pitch)
    qz = quat_axis((0.0, 0.0, 1.0), yaw)
    return quat_mul(qz, quat_mul(qy, qx))


def matrix(q: Quat) -> Array:
    """The 3x3 rotation matrix of `q`."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotate(q: Quat, v: Vec3) -> Vec3:
    r = matrix(q) @ np.asarray(v, dtype=float)
    return (float(r[0]), float(r[1]), float(r[2]))


def heading(q: Quat) -> float:
    """The yaw of the body's x axis projected on the floor."""
    m = matrix(q)
    return math.atan2(float(m[1, 0]), float(m[0, 0]))


def angle_between(a: Quat, b: Quat) -> float:
    """The rotation angle (rad) from `a` to `b`."""
    d = abs(sum(x * y for x, y in zip(a, b, strict=True)))
    return 2.0 * math.acos(min(1.0, d))


def wrap(angle: float) -> float:
    """`angle` in (-pi, pi]."""
    a = math.fmod(angle + math.pi, 2 * math.pi)
    if a <= 0:
        a += 2 * math.pi
    return a - math.pi


def compose(p1: Vec3, q1: Quat, p2: Vec3, q2: Quat) -> tuple[Vec3, Quat]:
    """Pose 1 times pose 2."""
    r = rotate(q1, p2)
    return (p1[0] + r[0], p1[1] + r[1], p1[2] + r[2]), quat_mul(q1, q2)


def invert(p: Vec3, q: Quat) -> tuple[Vec3, Quat]:
    qi = quat_inv(q)
    r = rotate(qi, p)
    return (-r[0], -r[1], -r[2]), qi


def add(a: Vec3, b: Vec3, scale: float = 1.0) -> Vec3:
    return (a[0] + scale * b[0], a[1] + scale * b[1], a[2] + scale * b[2])


def dist(a: Vec3, b: Vec3) -> float:
    return math.dist(a, b)
