"""Our forward kinematics and point Jacobians against pinocchio's, on the three bundled URDFs.

Our base frame is the URDF root link, which is pinocchio's universe; fixed joints (e.g. the UR10e's
base_link → base_link_inertia with rpy 0 0 π) are folded into the next moving joint's placement by both.
"""

from __future__ import annotations

import numpy as np
import pytest

from support import URDFS, PinTwin, load_robot, random_configuration

N_CONFIGURATIONS = 1000
POINTS_PER_CONFIGURATION = 3
TOL = 1e-10

# Largest deviation seen per robot and quantity, printed at the end of the run (pytest -s, or -rA).
MAX_ERRORS: dict[str, dict[str, float]] = {}


@pytest.fixture(scope="module", autouse=True)
def report_max_errors():
    yield
    for robot, errors in MAX_ERRORS.items():
        print(f"\n[pinocchio kinematics] {robot}: " + ", ".join(f"{k} {v:.2e}" for k, v in errors.items()))


@pytest.mark.parametrize("name", sorted(URDFS))
def test_kinematics_match_pinocchio(pin, name):
    robot = load_robot(name)
    twin = PinTwin(pin, URDFS[name], robot)
    n = robot.n_joints
    rng = np.random.default_rng(20230 + n)
    err = dict.fromkeys(["origin", "axis", "axis_norm", "pose", "jacobian"], 0.0)

    for _ in range(N_CONFIGURATIONS):
        q = random_configuration(robot, rng)
        twin.update(q)
        origins, axes = robot.joint_frames(q)
        assert origins.shape == (n, 3) and axes.shape == (n, 3)

        for i in range(1, n + 1):
            oMi = twin.joint_pose(i)
            err["origin"] = max(err["origin"], np.abs(origins[i - 1] - oMi.translation).max())
            err["axis"] = max(err["axis"], np.abs(axes[i - 1] - twin.joint_axis(i)).max())
            err["axis_norm"] = max(err["axis_norm"], abs(np.linalg.norm(axes[i - 1]) - 1.0))
            pose = robot.link_pose(q, i)
            assert pose.shape == (4, 4)
            err["pose"] = max(err["pose"], np.abs(pose - oMi.homogeneous).max())

        for _ in range(POINTS_PER_CONFIGURATION):
            k = int(rng.integers(1, n + 1))
            # A point rigidly attached to link k, up to 0.3 m from its frame origin.
            p = twin.joint_pose(k).act(rng.uniform(-0.3, 0.3, 3))
            jac = robot.point_jacobian(q, k, p)
            assert jac.shape == (3, n)
            assert np.all(jac[:, k:] == 0.0), "joints after k must not move a point of link k"
            err["jacobian"] = max(err["jacobian"], np.abs(jac - twin.point_jacobian(k, p)).max())

    MAX_ERRORS[name] = err
    for quantity, value in err.items():
        assert value < TOL, f"{name}: {quantity} differs from pinocchio by {value:.3e}"


def test_ur10e_base_rotation_is_folded_in(pin):
    """The fixed base_link → base_link_inertia joint turns the UR10e by π about z: at q = 0 joint 2's axis is +y
    (−y without it)."""
    robot = load_robot("ur10e")
    origins, axes = robot.joint_frames(np.zeros(robot.n_joints))
    np.testing.assert_allclose(origins[0], [0.0, 0.0, 0.1807], atol=1e-12)
    np.testing.assert_allclose(axes[1], [0.0, 1.0, 0.0], atol=1e-9)
    twin = PinTwin(pin, URDFS["ur10e"], robot)
    twin.update(np.zeros(robot.n_joints))
    np.testing.assert_allclose(axes[1], twin.joint_axis(2), atol=TOL)


def test_jacobian_is_the_cross_product_formula(iiwa):
    """J_k(q, p) column i = e_i × (p − p_i) from the same call's joint frames (no pinocchio needed)."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = random_configuration(iiwa, rng)
        origins, axes = iiwa.joint_frames(q)
        k = int(rng.integers(1, 8))
        p = rng.uniform(-1, 1, 3)
        jac = iiwa.point_jacobian(q, k, p)
        expected = np.zeros((3, 7))
        for i in range(k):
            expected[:, i] = np.cross(axes[i], p - origins[i])
        np.testing.assert_allclose(jac, expected, rtol=0, atol=1e-14)


def test_link_pose_origin_is_joint_origin(iiwa):
    """Body k's frame is joint k's frame after rotation: same origin, and e_k is fixed in it."""
    q = np.linspace(-0.5, 0.5, 7)
    origins, _ = iiwa.joint_frames(q)
    for k in range(1, 8):
        pose = iiwa.link_pose(q, k)
        np.testing.assert_allclose(pose[:3, 3], origins[k - 1], atol=1e-14)
        np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-14)
        np.testing.assert_array_equal(pose[3], [0, 0, 0, 1])
