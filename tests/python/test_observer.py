"""contactid.MomentumObserver from Python: a contact appearing on a resting arm is found through each joint's
first-order lag, the first call starts at r = 0, reset forgets, and bad arguments raise."""

from __future__ import annotations

import numpy as np
import pytest

import contactid


def test_the_observer_finds_a_step_contact_on_a_resting_arm(iiwa):
    sim = contactid.sim.Simulator(iiwa, seed=2)
    q = sim.random_configuration(0.3)
    contact = sim.contact(q, 6, 40.0, "normal")
    tau_ext = sim.torques(q, contact)
    g = iiwa.gravity(q)
    gain, dt = 50.0, 1e-3
    observer = contactid.MomentumObserver(iiwa, gain, dt)
    rest = np.zeros(7)
    np.testing.assert_array_equal(observer.update(q, rest, g), np.zeros(7))
    # The motors hold the arm against gravity and the contact: τ_measured = g − τ_ext.
    residuals = np.array([observer.update(q, rest, g - tau_ext) for _ in range(400)])
    # Explicit Euler: after k samples r = (1 − (1 − K dt)^k) τ_ext.
    k = np.arange(1, 401)[:, None]
    np.testing.assert_allclose(residuals, (1 - (1 - gain * dt) ** k) * tau_ext, rtol=0, atol=1e-9)
    np.testing.assert_allclose(observer.residual, tau_ext, rtol=0, atol=1e-7)
    observer.reset(q, rest)
    np.testing.assert_array_equal(observer.residual, np.zeros(7))
    assert observer.dt == dt and observer.gain.tolist() == [gain] * 7
    assert "MomentumObserver(gain=" in repr(observer)


def test_friction_is_subtracted_from_the_measured_torque(iiwa):
    q, v = np.full(7, 0.2), np.full(7, 0.5)
    plain = contactid.MomentumObserver(iiwa, [40.0] * 7, 1e-3)
    with_friction = contactid.MomentumObserver(iiwa, 40.0, 1e-3, viscous_friction=2.0, coulomb_friction=1.0)
    for observer in (plain, with_friction):
        observer.update(q, v, np.zeros(7))
    # The same measured torque less the friction the model says the motors spent: ∫ falls by τ_f dt, so
    # r = K (p − p₀ − ∫) rises by K dt τ_f.
    tau = iiwa.inverse_dynamics(q, v, np.zeros(7))
    difference = with_friction.update(q, v, tau) - plain.update(q, v, tau)
    friction = 2.0 * 0.5 + 1.0 * np.tanh(0.5 / 0.01)
    np.testing.assert_allclose(difference, 40.0 * 1e-3 * friction * np.ones(7), rtol=1e-9)


def test_bad_observer_arguments_raise(iiwa):
    with pytest.raises(ValueError, match="gain has 3 entries"):
        contactid.MomentumObserver(iiwa, [1.0, 2.0, 3.0], 1e-3)
    with pytest.raises(ValueError, match="gain"):
        contactid.MomentumObserver(iiwa, 5000.0, 1e-3)
    with pytest.raises(ValueError, match="dt"):
        contactid.MomentumObserver(iiwa, 50.0, -1.0)
    observer = contactid.MomentumObserver(iiwa, 50.0, 1e-3)
    with pytest.raises(ValueError, match="not finite"):
        observer.update(np.zeros(7), np.zeros(7), [0, 0, np.nan, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="6 entries"):
        observer.update(np.zeros(7), np.zeros(6), np.zeros(7))


def test_identified_inertias_replace_the_urdf_ones(iiwa):
    mass, com, rotational = iiwa.body_inertia(7)
    assert mass == 0.3 and com.shape == (3,) and rotational.shape == (3, 3)
    heavier = iiwa.with_inertias(
        '<robot name="identified"><link name="iiwa_link_7"><inertial><origin xyz="0 0 0.05"/>'
        '<mass value="1.3"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/>'
        "</inertial></link></robot>"
    )
    assert heavier.body_inertia(7)[0] == 1.3 and iiwa.body_inertia(7)[0] == 0.3
    q = np.array([0.0, 0.8, 0.0, -0.6, 0.0, 0.5, 0.0])
    # One more kilogram on the flange: joint 2 holds it up over the horizontal reach of link 7's centre.
    extra = heavier.gravity(q) - iiwa.gravity(q)
    assert abs(extra[1]) > 1.0
    with pytest.raises(ValueError, match="not a moving link"):
        iiwa.with_inertias('<robot name="x"><link name="nowhere"/></robot>')
    # The bare fragment, as the docs give it, applies too; one that changes nothing is refused.
    bare = (
        '<link name="iiwa_link_7"><inertial><origin xyz="0 0 0.05"/>'
        '<mass value="1.3"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/>'
        "</inertial></link>"
    )
    assert iiwa.with_inertias(bare).body_inertia(7)[0] == 1.3
    with pytest.raises(ValueError, match="changes nothing"):
        heavier.with_inertias(bare)
