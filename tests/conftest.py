"""Shared fixtures and strategies for the armtol tests."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import strategies as st

import kin


@pytest.fixture
def puma():
    return kin.puma560()


@pytest.fixture
def puma_std():
    return kin.puma560("standard")


@pytest.fixture
def app():
    """A viewer server with one session per tab, on a free loopback port, stopped after the test."""
    from viz.server import ArmtolServer

    server = ArmtolServer(kin.puma560(), host="127.0.0.1", port=0)
    try:
        yield server
    finally:
        server.stop()


def random_transform(rng: np.random.Generator, scale: float = 0.2) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.uniform(-scale, scale, 3)
    return T


@st.composite
def random_robots(draw, max_links: int = 7, with_frames: bool = True):
    """Random DH robots: either convention, revolute and prismatic joints, offsets, base and tool."""
    n = draw(st.integers(1, max_links))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    convention = draw(st.sampled_from(kin.robot.CONVENTIONS))
    joint_types = "".join(draw(st.sampled_from("RRRP")) for _ in range(n))
    base = random_transform(rng) if with_frames and draw(st.booleans()) else None
    tool = random_transform(rng) if with_frames and draw(st.booleans()) else None
    return kin.DHRobot(
        name="random",
        convention=convention,
        alpha=rng.uniform(-np.pi, np.pi, n),
        a=rng.uniform(-0.5, 0.5, n),
        theta=rng.uniform(-np.pi, np.pi, n),
        d=rng.uniform(-0.5, 0.5, n),
        joint_types=joint_types,
        base=base,
        tool=tool,
    )


def random_q(robot: kin.DHRobot, rng: np.random.Generator, size=()) -> np.ndarray:
    shape = tuple(np.atleast_1d(size)) if size != () else ()
    q = rng.uniform(-np.pi, np.pi, shape + (robot.n,))
    prismatic = ~robot.is_revolute
    q[..., prismatic] = rng.uniform(-0.3, 0.3, shape + (int(prismatic.sum()),))
    return q
