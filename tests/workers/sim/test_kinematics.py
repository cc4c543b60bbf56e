"""Forward kinematics agree with pybullet; IK solutions are checked and reproducible."""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pybullet_data
import pytest

from workers.sim.geometry import angle_between, quat_rpy
from workers.sim.kinematics import PANDA_URDF, IKSolver, panda_chain

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def panda() -> tuple[int, int]:
    client = pybullet.connect(pybullet.DIRECT)
    body = pybullet.loadURDF(
        f"{pybullet_data.getDataPath()}/{PANDA_URDF}",
        (0.5, -0.2, 0.39),
        useFixedBase=True,
        physicsClientId=client,
    )
    yield client, body
    pybullet.disconnect(physicsClientId=client)


def _base() -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (0.5, -0.2, 0.39)
    return t


def test_fk_matches_pybullet(panda: tuple[int, int]) -> None:
    client, body = panda
    chain = panda_chain(pybullet_data.getDataPath())
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = [
            float(lo + (hi - lo) * rng.random())
            for lo, hi in zip(chain.lower, chain.upper, strict=True)
        ]
        for i, v in enumerate(q):
            pybullet.resetJointState(body, i, v, physicsClientId=client)
        state = pybullet.getLinkState(
            body, 11, computeForwardKinematics=True, physicsClientId=client
        )
        p, o = chain.fk(q, _base())
        assert math.dist(p, state[4]) < 1e-6
        assert angle_between(o, tuple(state[5])) < 1e-3  # pybullet reports float32


def test_ik_reaches_and_rejects(panda: tuple[int, int]) -> None:
    client, body = panda
    chain = panda_chain(pybullet_data.getDataPath())
    home = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4)
    for i, v in enumerate(home):
        pybullet.resetJointState(body, i, v, physicsClientId=client)
    ik = IKSolver(pybullet, client, body, 11, chain, home, 9)
    down = quat_rpy(math.pi, 0.0, 0.0)
    target = (1.05, -0.1, 0.55)
    q = ik.solve(_base(), target, down, (home,))
    assert q is not None
    p, o = chain.fk(q, _base())
    assert math.dist(p, target) < 0.005 and angle_between(o, down) < 0.05
    assert ik.solve(_base(), target, down, (home,)) == q
    assert ik.solve(_base(), (2.5, 0.0, 0.5), down, (home,)) is None
