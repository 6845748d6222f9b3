"""Simulated contacts from the same seeded simulator the Rust core tests and evaluates with.

    sim = contactid.sim.Simulator(robot, seed=1)
    q = sim.random_configuration(margin=0.05)
    contact = sim.contact(q, 6, force=100.0, direction="cone", friction=0.6)
    tau = sim.add_noise(sim.torques(q, contact), contactid.IIWA_TORQUE_SIGMA)
"""

from contactid._core import SimulatedContact, Simulator

__all__ = ["SimulatedContact", "Simulator"]
