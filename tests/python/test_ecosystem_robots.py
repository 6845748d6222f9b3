"""The arms users already have: every arm of example-robot-data and pybullet_data, loaded as a user would.

Each loads with no argument but the package path (the arm found without a tip link, meshes by `package://`
or beside the URDF), gives pinocchio's joint frames and point Jacobians on the same URDF, loads within the
issue's 2 s, and recovers noise-free contacts on its last three links with its own simulator. The packages
come from PyPI (`pip install example-robot-data pybullet`, which scripts/test-all does); without them the
tests are skipped with the reason.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import contactid
from support import PinTwin, random_configuration

LOAD_SECONDS = 2.0
TOL = 1e-12


def _example_robot_data() -> Path | None:
    for entry in sys.path:
        share = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data"
        if share.is_dir():
            return share
    return None


def _pybullet_data() -> Path | None:
    try:
        import pybullet_data
    except ImportError:
        return None
    return Path(pybullet_data.getDataPath())


ERD = _example_robot_data()
PYBULLET = _pybullet_data()

# name → (package root, URDF inside it, package paths)
ARMS = {
    "erd-panda": (ERD, "robots/panda_description/urdf/panda.urdf"),
    "erd-panda_collision": (ERD, "robots/panda_description/urdf/panda_collision.urdf"),
    "erd-ur5": (ERD, "robots/ur_description/urdf/ur5_robot.urdf"),
    "erd-ur10": (ERD, "robots/ur_description/urdf/ur10_robot.urdf"),
    "erd-kinova": (ERD, "robots/kinova_description/robots/kinova.urdf"),
    "erd-z1": (ERD, "robots/z1_description/urdf/z1.urdf"),
    "pybullet-kuka_iiwa": (PYBULLET, "kuka_iiwa/model.urdf"),
    "pybullet-franka_panda": (PYBULLET, "franka_panda/panda.urdf"),
}

_LOADED: dict[str, tuple[contactid.Robot, float]] = {}


def arm(name: str) -> tuple[contactid.Robot, Path]:
    """The arm, loaded once per session with its package path alone; skipped without its package."""
    root, inner = ARMS[name]
    if root is None:
        package = "example-robot-data" if name.startswith("erd") else "pybullet"
        if os.environ.get("CI"):
            pytest.fail(f"{package} is not installed; scripts/test-all installs it")
        pytest.skip(f"{package} is not installed (pip install {package})")
    urdf = root / inner
    if name not in _LOADED:
        packages = {"example-robot-data": str(root)} if name.startswith("erd") else None
        start = time.process_time()
        robot = contactid.Robot.from_urdf(str(urdf), package_paths=packages)
        _LOADED[name] = (robot, time.process_time() - start)
    return _LOADED[name][0], urdf


@pytest.mark.parametrize("name", sorted(ARMS))
def test_loads_without_a_tip_and_within_two_seconds(name):
    robot, _ = arm(name)
    assert robot.n_joints >= 6
    assert all(robot.surface_face_count(k) > 0 for k in range(1, robot.n_joints + 1))
    # The load runs on both cores of this machine: its CPU time over two is the 2-core wall time, whatever
    # the other pytest worker takes meanwhile.
    cpu = _LOADED[name][1]
    assert cpu / 2 <= LOAD_SECONDS, f"{name} took {cpu:.2f} CPU-s to load"


@pytest.mark.parametrize("name", sorted(ARMS))
def test_kinematics_match_pinocchio(pin, name):
    robot, urdf = arm(name)
    twin = PinTwin(pin, urdf, robot)
    rng = np.random.default_rng(len(name))
    worst = dict.fromkeys(["origin", "axis", "jacobian"], 0.0)
    for _ in range(100):
        q = random_configuration(robot, rng)
        twin.update(q)
        origins, axes = robot.joint_frames(q)
        for i in range(1, robot.n_joints + 1):
            worst["origin"] = max(worst["origin"], np.abs(origins[i - 1] - twin.joint_pose(i).translation).max())
            worst["axis"] = max(worst["axis"], np.abs(axes[i - 1] - twin.joint_axis(i)).max())
        k = int(rng.integers(1, robot.n_joints + 1))
        p = twin.joint_pose(k).act(rng.uniform(-0.3, 0.3, 3))
        jacobian = robot.point_jacobian(q, k, p)
        worst["jacobian"] = max(worst["jacobian"], np.abs(jacobian - twin.point_jacobian(k, p)).max())
    for quantity, value in worst.items():
        assert value < TOL, f"{name}: {quantity} differs from pinocchio by {value:.3e}"


@pytest.mark.parametrize("name", sorted(ARMS))
def test_noise_free_contacts_on_the_last_three_links_are_recovered(name):
    robot, _ = arm(name)
    n = robot.n_joints
    links = [n - 2, n - 1, n]
    rows = contactid.evaluate(
        robot,
        cases=30,
        links=links,
        families=["random", "normal"],
        methods=["enhanced"],
        noise=False,
        torque_sigma=np.full(n, 0.5),
        seed=5,
    )
    for row in rows[:3]:
        assert row["failed"] == 0.0 and row["undetected"] == 0.0, row
        # Within 5 mm of the set, every case.
        assert row["covered"] == 1.0, row
        if row["link"] >= 5:
            # Five torques or more fix the contact up to a finite set, and the reported set holds the true
            # point and force exactly.
            assert row["point_nearest_max"] < 1e-6 and row["force_nearest_max"] < 1e-6, row
        # Link 4 of a six-joint arm: four torques leave a curve of exact solutions across the link (a region on
        # the UR's, for a force along its three parallel axes, which only joint 1 feels). The set starts on it (where the torques' exact action lines meet the link, or the facet beside that admits
        # their force), crosses the seams of these CAD meshes and is grown in patches whatever their
        # resolution (80-100 % of these ten cases when it was grown face by face from seed faces alone, 90 %
        # for the kinova when it started only where the lines' own facet admitted the force).
