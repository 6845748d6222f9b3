"""The planar estimator of thesis chapter 3: force and application point on a planar serial arm from its
joint torques, in closed form, with the singular cases reported as sets and resolved by the two-sample
history of §3.4.

    arm = contactid.planar.PlanarArm.iiwa()
    est = contactid.planar.PlanarEstimator(arm, friction=0.5)
    result = est.estimate(q, tau_ext)
    if result.point is not None:
        print(result.kind, result.link, result.point, result.force)
"""

from contactid._core import PlanarArm, PlanarCandidate, PlanarEstimate, PlanarEstimator

__all__ = ["PlanarArm", "PlanarCandidate", "PlanarEstimate", "PlanarEstimator"]
