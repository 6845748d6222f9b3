"""Our rigid-body dynamics against pinocchio's on the three bundled URDFs, 1000 random states each: RNEA
(`rnea`), gravity (`computeGeneralizedGravity`), the mass matrix (`crba`) and the Coriolis matrix
(`computeCoriolisMatrix`), both built from the URDF inertials (fixed-joint links merged into their body by
both)."""

from __future__ import annotations

import numpy as np
import pytest

from support import URDFS, PinTwin, load_robot, random_configuration

N_STATES = 1000
# Absolute [N·m, kg·m², N·m·s] plus relative to the largest entry: torques reach ~10³ N·m on the UR10e.
TOL = 1e-9

MAX_ERRORS: dict[str, dict[str, float]] = {}


@pytest.fixture(scope="module", autouse=True)
def report_max_errors():
    yield
    for robot, errors in MAX_ERRORS.items():
        print(f"\n[pinocchio dynamics] {robot}: " + ", ".join(f"{k} {v:.2e}" for k, v in errors.items()))


@pytest.mark.parametrize("name", sorted(URDFS))
def test_dynamics_match_pinocchio(pin, name):
    robot = load_robot(name)
    twin = PinTwin(pin, URDFS[name], robot)
    rng = np.random.default_rng(7 + robot.n_joints)
    n, iv = robot.n_joints, twin.idx_v
    err = dict.fromkeys(["rnea", "gravity", "crba", "coriolis"], 0.0)

    def compare(key: str, ours: np.ndarray, theirs: np.ndarray) -> None:
        scale = max(1.0, float(np.abs(theirs).max()))
        deviation = float(np.abs(ours - theirs).max()) / scale
        err[key] = max(err[key], deviation)
        assert deviation < TOL, f"{name} {key}: {deviation:.2e} (scaled)"

    for _ in range(N_STATES):
        q = random_configuration(robot, rng)
        v = rng.normal(0.0, 2.0, n)
        a = rng.normal(0.0, 5.0, n)
        qp, vp, ap = pin.neutral(twin.model), np.zeros(twin.model.nv), np.zeros(twin.model.nv)
        qp[twin.idx_q], vp[iv], ap[iv] = q, v, a

        compare("rnea", robot.inverse_dynamics(q, v, a), pin.rnea(twin.model, twin.data, qp, vp, ap)[iv])
        compare("gravity", robot.gravity(q), pin.computeGeneralizedGravity(twin.model, twin.data, qp)[iv])
        m = pin.crba(twin.model, twin.data, qp)
        m = np.triu(m) + np.triu(m, 1).T  # pinocchio fills the upper triangle
        compare("crba", robot.mass_matrix(q), m[np.ix_(iv, iv)])
        c = pin.computeCoriolisMatrix(twin.model, twin.data, qp, vp)
        compare("coriolis", robot.coriolis(q, v), c[np.ix_(iv, iv)])
    MAX_ERRORS[name] = err


def test_forward_dynamics_inverts_inverse_dynamics(iiwa):
    rng = np.random.default_rng(5)
    for _ in range(100):
        q = random_configuration(iiwa, rng)
        v, a = rng.normal(0.0, 1.0, 7), rng.normal(0.0, 3.0, 7)
        tau = iiwa.inverse_dynamics(q, v, a)
        np.testing.assert_allclose(iiwa.forward_dynamics(q, v, tau), a, rtol=0, atol=1e-8)


def test_bad_dynamics_input_raises(iiwa):
    with pytest.raises(ValueError, match="q has 6 entries"):
        iiwa.gravity(np.zeros(6))
    with pytest.raises(ValueError, match="not finite"):
        iiwa.mass_matrix([0, 0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="v has 3 entries"):
        iiwa.coriolis(np.zeros(7), np.zeros(3))
