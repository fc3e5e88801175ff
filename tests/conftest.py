"""Shared fixtures: a session-wide cache of loaded robots, seeded random configurations and
random serial chains."""

from __future__ import annotations

import os
import zlib
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from isstrack_pin import RobotModel, load_robot, reparametrize
from isstrack_pin.kernels import cache as _kernel_cache
from isstrack_pin.models import PAPER_P, PaperArm
from isstrack_pin.models.pinocchio_model import LoadInfo, PinocchioModel

PAPER_G = 9.8  # m/s², Table 2

# The first compilation in a process announces itself with a CompilingKernelsWarning (once per
# process, when numba's disk cache is cold). Which test would see it depends on the state of
# the cache and the order of the tests; mark it as said, so that tests that check for no
# warnings or an empty stderr do not depend on that. tests/test_kernel_cache.py checks the
# announcement itself in fresh processes.
_kernel_cache._announced = True
# The URDF rewrite cache (models/rewrite_cache.py) is off for the suite and its subprocesses,
# so that a test that changes how yourdfpy behaves sees it; tests/test_rewrite_cache.py turns
# it on in a temporary directory.
os.environ["ISSTRACK_NO_CACHE"] = "1"

_ROBOTS: dict[str, RobotModel] = {}


def cached_model(name: str) -> RobotModel:
    """A model loaded once per session. ``"paper_arm"`` is :class:`PaperArm`, ``"urdf_arm"``
    the packaged 2-link URDF in the paper's absolute angles (gravity 9.8); anything else is
    ``load_robot(name)`` with its defaults. Tests must not mutate the returned models."""
    if name not in _ROBOTS:
        if name == "paper_arm":
            _ROBOTS[name] = PaperArm()
        elif name == "urdf_arm":
            _ROBOTS[name] = reparametrize(load_robot("two_link_vertical", gravity=PAPER_G), PAPER_P)
        else:
            _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


@pytest.fixture(scope="session")
def get_model() -> Callable[[str], RobotModel]:
    """``get_model(name)`` returns a cached model (see :func:`cached_model`)."""
    return cached_model


def rng_for(name: str, salt: int = 0) -> np.random.Generator:
    """A generator seeded deterministically from a name (independent of test order)."""
    return np.random.default_rng([20240611, zlib.crc32(name.encode()), salt])


def random_configurations(model: RobotModel, rng: np.random.Generator, k: int = 3) -> list:
    """``k`` configurations drawn inside the model's position limits where those are a
    usable interval, and in [-π, π] for unbounded (or degenerate) joints."""
    lo, hi = model.position_limits
    usable = np.isfinite(lo) & np.isfinite(hi) & (hi - lo > 0.1)
    lo = np.where(usable, lo, -np.pi)
    hi = np.where(usable, hi, np.pi)
    return [rng.uniform(lo, hi) for _ in range(k)]


@pytest.fixture(scope="session")
def sample_q() -> Callable[..., list]:
    """``sample_q(model, name, k=3, salt=0)``: seeded random configurations of ``model``."""

    def sample(model: RobotModel, name: str, k: int = 3, salt: int = 0) -> list:
        return random_configurations(model, rng_for(name, salt), k)

    return sample


def count_calls(monkeypatch: pytest.MonkeyPatch, owner: object, name: str) -> list:
    """Replace ``owner.name`` by a wrapper that calls it and appends 1 to the returned list
    (the test's count of its calls), undone with ``monkeypatch``."""
    calls: list = []
    real = getattr(owner, name)

    def counted(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(owner, name, counted)
    return calls


def random_tree(seed: int, n: int) -> PinocchioModel:
    """A fixed-base tree of n one-DOF joints (revolute and prismatic, unaligned and
    axis-aligned) with random branching, in Pinocchio's depth-first joint order."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    path = [0]  # the joints from the base to the last one added
    for i in range(n):
        parent = path[int(rng.integers(max(0, len(path) - 3), len(path)))]
        path = path[: path.index(parent) + 1]
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        joint = [
            pin.JointModelRevoluteUnaligned(*axis),
            pin.JointModelPrismaticUnaligned(*axis),
            pin.JointModelRY(),
            pin.JointModelPZ(),
        ][int(rng.integers(0, 4))]
        placement = pin.SE3(pin.exp3(rng.standard_normal(3)), 0.3 * rng.standard_normal(3))
        jid = model.addJoint(parent, joint, placement, f"j{i}")
        path.append(jid)
        mass = 10 ** rng.uniform(-1, 1)
        A = rng.standard_normal((3, 3))
        inertia = pin.Inertia(
            mass, 0.3 * rng.standard_normal(3), mass * (0.01 * np.eye(3) + 0.02 * A @ A.T)
        )
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
    return PinocchioModel(model, np.zeros((n, n)), np.eye(n), LoadInfo(f"tree-{seed}", None))


def random_chain(seed: int, n: int) -> PinocchioModel:
    """A fixed-base serial chain of n one-DOF joints with random everything."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    parent = 0
    for i in range(n):
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        joint = (
            pin.JointModelRevoluteUnaligned(*axis)
            if rng.random() < 0.6
            else pin.JointModelPrismaticUnaligned(*axis)
        )
        placement = pin.SE3(
            pin.exp3(rng.standard_normal(3)), rng.uniform(0.05, 0.6) * rng.standard_normal(3)
        )
        jid = model.addJoint(parent, joint, placement, f"j{i}")
        mass = 10 ** rng.uniform(-1, 1)
        A = rng.standard_normal((3, 3))
        inertia = mass * (0.01 * np.eye(3) + 0.02 * A @ A.T)
        model.appendBodyToJoint(
            jid, pin.Inertia(mass, 0.3 * rng.standard_normal(3), inertia), pin.SE3.Identity()
        )
        parent = jid
    model.lowerPositionLimit[:] = -np.inf
    model.upperPositionLimit[:] = np.inf
    D0 = np.diag(rng.uniform(0.0, 1.0, n))
    return PinocchioModel(model, D0, np.eye(n), LoadInfo(source=f"chain-{seed}", urdf_path=None))


#: A 1-DOF prismatic slider of mass 0.01 kg without gravity along its axis: M = m,
#: T = m^{-1/2} = 10 (the closed forms of the sampled-loop tests).
SLIDER_MASS = 0.01
SLIDER = f"""<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <link name="cart">
    <inertial><origin xyz="0 0 0"/><mass value="{SLIDER_MASS}"/>
      <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="x" type="prismatic">
    <parent link="base"/><child link="cart"/><axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" effort="1000" velocity="100"/>
  </joint>
</robot>
"""
