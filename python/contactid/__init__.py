"""contactid: where a robot is touched and how hard, from its joint torques alone (Popov 2023, ch. 4).

The estimator runs in Rust (crate ``contact-core``); this package is its thin Python front::

    import contactid

    robot = contactid.Robot.iiwa14_2k()
    est = contactid.Estimator(robot, friction=0.6)
    result = est.estimate(q, tau_ext)
    if result.point is not None:
        print(result.kind, result.link, result.point, result.force)

``contactid.sim`` simulates contacts and ``contactid.evaluate`` runs the thesis's accuracy protocol on them;
``contactid.planar`` is the planar estimator of ch. 3, ``contactid.logs`` the log pipeline of ``contactid estimate``
(MCAP logs in, estimates and their report out).
``Robot.inverse_dynamics``, ``gravity``, ``mass_matrix`` and ``coriolis`` give the rigid-body dynamics and
``contactid.MomentumObserver`` the external torques from raw joint measurements. ``contactid.Handler`` runs
the interaction handling of thesis ch. 5 and ``contactid.NatureClassifier`` tells soft contacts from hard
ones.
"""

from contactid import logs, planar, sim
from contactid._core import (
    IIWA_TORQUE_SIGMA,
    MAX_CANDIDATES,
    MAX_JOINTS,
    Candidate,
    Estimate,
    Estimator,
    Handler,
    Hypothesis,
    MomentumObserver,
    NatureClassifier,
    Robot,
    SetMember,
    __version__,
    evaluate,
    nature_input,
    simulate_nature_episodes,
)

__all__ = [
    "IIWA_TORQUE_SIGMA",
    "MAX_CANDIDATES",
    "MAX_JOINTS",
    "Candidate",
    "Estimate",
    "Estimator",
    "Handler",
    "Hypothesis",
    "MomentumObserver",
    "NatureClassifier",
    "Robot",
    "SetMember",
    "__version__",
    "evaluate",
    "logs",
    "nature_input",
    "planar",
    "sim",
    "simulate_nature_episodes",
]
