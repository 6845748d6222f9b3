"""Helpers of the Python test suite: the contactid binary, bundled robots, their pinocchio twins and random
configurations."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import contactid

ROOT = Path(__file__).resolve().parents[2]
ASSETS = ROOT / "assets"

URDFS = {
    "iiwa14": ASSETS / "iiwa" / "iiwa14.urdf",
    "panda": ASSETS / "panda" / "panda.urdf",
    "ur10e": ASSETS / "ur10e" / "ur10e.urdf",
}


def contactid_binary() -> Path:
    """The release binary `scripts/test-all` builds (or $CONTACTID_BIN)."""
    path = Path(os.environ.get("CONTACTID_BIN", ROOT / "target" / "release" / "contactid"))
    assert path.exists(), f"{path} missing: build it with `cargo build --release -p contact-cli`"
    return path


def import_pinocchio():
    """pinocchio, or a skip where it is not installed. CI (CI set) must have it: there a missing one fails."""
    if os.environ.get("CI"):
        import pinocchio

        return pinocchio
    return pytest.importorskip("pinocchio")


_ROBOTS: dict[str, contactid.Robot] = {}


def load_robot(name: str) -> contactid.Robot:
    """One `Robot` per bundled URDF for the whole session (loading builds the surface BVHs)."""
    if name not in _ROBOTS:
        _ROBOTS[name] = contactid.Robot.from_urdf(URDFS[name])
    return _ROBOTS[name]


class PinTwin:
    """The pinocchio model of the same URDF, with the joint order mapped to ours (by joint name)."""

    def __init__(self, pin, urdf: Path, robot: contactid.Robot):
        self.pin = pin
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        names = list(self.model.names)
        self.ids = [names.index(n) for n in robot.joint_names]
        # Joints pinocchio moves and we do not may only be prismatic ones (a gripper's fingers), which we fold
        # into the last body at zero displacement: pinocchio's neutral configuration.
        for jid in set(range(1, self.model.njoints)) - set(self.ids):
            kind = self.model.joints[jid].shortname()
            assert kind.startswith("JointModelP"), f"pinocchio moves {names[jid]} ({kind}), which we do not"
        for jid in self.ids:
            joint = self.model.joints[jid]
            assert joint.shortname().startswith("JointModelR"), f"joint {names[jid]}: {joint.shortname()} is not revolute"
        self.idx_q = [self.model.joints[j].idx_q for j in self.ids]
        # Continuous joints are pinocchio's unbounded revolute ones, configured by (cos q, sin q).
        self.unbounded = [self.model.joints[j].nq == 2 for j in self.ids]
        self.idx_v = [self.model.joints[j].idx_v for j in self.ids]

    def update(self, q: np.ndarray) -> None:
        """Forward kinematics and joint Jacobians at our q."""
        qp = self.pin.neutral(self.model)
        for index, unbounded, value in zip(self.idx_q, self.unbounded, q):
            if unbounded:
                qp[index : index + 2] = np.cos(value), np.sin(value)
            else:
                qp[index] = value
        self.pin.forwardKinematics(self.model, self.data, qp)
        self.pin.computeJointJacobians(self.model, self.data, qp)
        self.pin.updateFramePlacements(self.model, self.data)

    def joint_pose(self, i: int):
        """oMi of our joint i (1-based): the pose of the link it moves."""
        return self.data.oMi[self.ids[i - 1]]

    def joint_axis(self, i: int) -> np.ndarray:
        """World axis of our joint i from the angular part of pinocchio's Jacobian."""
        jac = self.pin.getJointJacobian(self.model, self.data, self.ids[i - 1], self.pin.ReferenceFrame.WORLD)
        return jac[3:, self.idx_v[i - 1]]

    def point_jacobian(self, k: int, p: np.ndarray) -> np.ndarray:
        """(3, n) linear Jacobian of world point p rigidly attached to link k, columns in our joint order.

        LOCAL_WORLD_ALIGNED gives the velocity of the joint frame's origin o in world axes; a point p of the same
        body moves with v_p = v_o + ω × (p − o).
        """
        jid = self.ids[k - 1]
        jac = self.pin.getJointJacobian(self.model, self.data, jid, self.pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        r = p - self.data.oMi[jid].translation
        linear = jac[:3, :] - np.cross(r, jac[3:, :], axisa=0, axisb=0, axisc=0)
        return linear[:, self.idx_v]


def random_configuration(robot: contactid.Robot, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
    """Uniform q inside the joint limits (continuous joints: [−π, π]), `margin` [rad] from each limit."""
    limits = robot.joint_limits
    lo = np.where(np.isfinite(limits[:, 0]), limits[:, 0], -np.pi) + margin
    hi = np.where(np.isfinite(limits[:, 1]), limits[:, 1], np.pi) - margin
    return rng.uniform(lo, hi)
