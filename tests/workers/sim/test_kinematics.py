"""Forward kinematics agree with pybullet; IK solutions are checked and reproducible."""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pybullet_data
import pytest

from workers.sim.geometry import angle_between, quat_rpy
from workers.sim.kinematics import PANDA_URDF, IKSolver, PandaChain, panda_chain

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


HOME = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4)


def _ik_at_home(panda: tuple[int, int]) -> tuple[PandaChain, tuple[float, ...], IKSolver]:
    """The chain, the start joints, and an IK solver on the arm set to them."""
    client, body = panda
    chain = panda_chain(pybullet_data.getDataPath())
    for i, v in enumerate(HOME):
        pybullet.resetJointState(body, i, v, physicsClientId=client)
    return chain, HOME, IKSolver(pybullet, client, body, 11, chain, HOME, 9)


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
    chain, home, ik = _ik_at_home(panda)
    down = quat_rpy(math.pi, 0.0, 0.0)
    target = (1.05, -0.1, 0.55)
    q = ik.solve(_base(), target, down, (home,))
    assert q is not None
    p, o = chain.fk(q, _base())
    assert math.dist(p, target) < 0.005 and angle_between(o, down) < 0.05
    assert ik.solve(_base(), target, down, (home,)) == q
    assert ik.solve(_base(), (2.5, 0.0, 0.5), down, (home,)) is None


def test_wrist_bound_is_the_panda_s_and_holds_for_every_pose() -> None:
    chain = panda_chain(pybullet_data.getDataPath())
    wrist = chain.wrist
    assert wrist is not None
    assert wrist.offset == pytest.approx(0.212)  # flange 0.107 + hand to TCP 0.105
    # the upper arm with the elbow offset, forearm, wrist offset: 0.3266 + 0.3928 + 0.088
    assert wrist.reach == pytest.approx(0.8074, abs=1e-4)
    rng = np.random.default_rng(5)
    lo, hi = np.asarray(chain.lower), np.asarray(chain.upper)
    farthest = 0.0
    for _ in range(3000):
        q = lo + (hi - lo) * rng.random(7)
        p, o = chain.fk(q, _base())
        assert not chain.wrist_too_far(_base(), p, o)
        axes, origins = np.empty((7, 3)), np.empty((7, 3))
        chain.frames(q, _base(), axes, origins)
        shoulder = _base()[:3, 3] + np.array([0.0, 0.0, 0.333])
        farthest = max(farthest, float(np.linalg.norm(origins[6] - shoulder)))
    # the bound is tight: sampled arms come within a millimetre of it
    assert wrist.reach - 1e-3 < farthest <= wrist.reach


def test_wrist_bound_only_rules_out_poses_ik_cannot_reach(panda: tuple[int, int]) -> None:
    """Poses the wrist bound rejects are exactly ones the full IK (every seed) fails on."""
    chain, home, ik = _ik_at_home(panda)
    seeds = (
        home,
        *[
            tuple(float(v) for v in s)
            for s in np.random.default_rng(0).uniform(chain.lower, chain.upper, (6, 7))
        ],
    )
    down = quat_rpy(math.pi, 0.0, 0.0)
    rng = np.random.default_rng(2)
    ruled_out = 0
    for _ in range(60):
        # around and above the shoulder, where the hand pointing down often cannot get
        target = (
            0.5 + float(rng.uniform(-0.8, 0.8)),
            -0.2 + float(rng.uniform(-0.8, 0.8)),
            float(rng.uniform(0.3, 1.5)),
        )
        if not chain.wrist_too_far(_base(), target, down):
            continue
        ruled_out += 1
        for guess in seeds:
            q = chain.refine(guess, _base(), target, down)
            assert not ik.accept(q, _base(), target, down)
        assert ik.solve(_base(), target, down, seeds) is None
    assert ruled_out > 10
