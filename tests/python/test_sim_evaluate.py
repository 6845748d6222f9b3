"""`contactid.sim` (the core's simulator) and `contactid.evaluate` (the thesis's accuracy protocol)."""

from __future__ import annotations

import numpy as np
import pytest

import contactid
from contactid.sim import SimulatedContact, Simulator


def test_simulator_is_deterministic_and_physical(iiwa):
    a, b = Simulator(iiwa, seed=4), Simulator(iiwa, seed=4)
    limits = iiwa.joint_limits
    for _ in range(20):
        q = a.random_configuration(0.1)
        np.testing.assert_array_equal(q, b.random_configuration(0.1))
        assert np.all(q >= limits[:, 0] + 0.1) and np.all(q <= limits[:, 1] - 0.1)
        c = a.contact(q, 6, force=80.0, direction="cone", friction=0.6)
        assert isinstance(c, SimulatedContact) and c.link == 6
        twin = b.contact(q, 6, force=80.0)
        np.testing.assert_array_equal(twin.point, c.point)
        np.testing.assert_array_equal(twin.force, c.force)
        assert abs(np.linalg.norm(c.force) - 80.0) < 1e-9
        # Inside the cone of half-angle atan 0.6 around the inward normal.
        cos = c.force @ c.inward_normal / 80.0
        assert cos >= np.cos(np.arctan(0.6)) - 1e-12
        # The torques are J_kᵀF, computed independently from the robot's point Jacobian.
        np.testing.assert_allclose(a.torques(q, c), iiwa.point_jacobian(q, 6, c.point).T @ c.force, atol=1e-12)
        normal = a.contact(q, 7, force=50.0, direction="normal")
        b.contact(q, 7, force=50.0, direction="normal")
        np.testing.assert_allclose(normal.force, 50.0 * normal.inward_normal, atol=1e-12)


def test_simulated_noise_has_the_requested_spread(iiwa):
    sim = Simulator(iiwa, seed=2)
    sigma = np.array(contactid.IIWA_TORQUE_SIGMA)
    noise = np.array([sim.add_noise(np.zeros(7), sigma) for _ in range(4000)])
    np.testing.assert_allclose(noise.std(axis=0), sigma, rtol=0.06)
    assert np.all(np.abs(noise.mean(axis=0)) < 4 * sigma / np.sqrt(4000))


def test_simulator_rejects_bad_input(iiwa):
    sim = Simulator(iiwa)
    q = np.zeros(7)
    for kwargs, message in [
        (dict(direction="sideways"), "direction"),
        (dict(friction=-1.0), "friction"),
        (dict(force=float("nan")), "finite"),
    ]:
        with pytest.raises(ValueError, match=message):
            sim.contact(q, 5, **kwargs)
    with pytest.raises(ValueError):
        sim.contact(q, 9)
    with pytest.raises(ValueError):
        sim.contact(np.zeros(6), 5)
    with pytest.raises(ValueError, match="sigma"):
        sim.add_noise(np.zeros(7), -np.ones(7))


def test_evaluate_recovers_noise_free_contacts_and_degrades_with_noise(iiwa):
    run = dict(cases=30, links=[5, 6, 7], families=["random"], methods=["enhanced"], seed=3)
    exact = contactid.evaluate(iiwa, noise=False, **run)
    noisy = contactid.evaluate(iiwa, **run)
    assert [r["link"] for r in exact] == [5, 6, 7, 0]
    assert [r["cases"] for r in exact] == [10, 10, 10, 30]
    for e, n in zip(exact[:3], noisy[:3]):
        assert e["method"] == "enhanced" and e["failed"] == 0.0
        assert e["point_nearest_max"] < 1e-6 and e["force_nearest_max"] < 1e-6
        assert e["covered"] == 1.0 and 0.0 <= n["covered"] <= 1.0
        assert 5e-5 < n["point_nearest_mean"] < 0.05 and n["mean_time"] > 0.0


def test_evaluate_rejects_bad_arguments(iiwa):
    with pytest.raises(ValueError, match="unknown method"):
        contactid.evaluate(iiwa, cases=1, methods=["magic"])
    with pytest.raises(ValueError, match="links"):
        contactid.evaluate(iiwa, cases=1, links=[])
    with pytest.raises(ValueError, match="unknown family"):
        contactid.evaluate(iiwa, cases=1, families=["sideways"])
    with pytest.raises(ValueError, match="noise has 3 entries"):
        contactid.evaluate(iiwa, cases=1, torque_sigma=[0.1, 0.1, 0.1])
