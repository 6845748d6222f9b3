"""The contact tracker through the Python API: a push held on link 6 while the arm moves is tracked closer than
single samples place it, with hypotheses whose probabilities sum to 1 and whose age counts the calls."""

from __future__ import annotations

import numpy as np

import contactid
from support import random_configuration

IIWA_SIGMA = np.array(contactid.IIWA_TORQUE_SIGMA)


def held_push(iiwa: contactid.Robot, samples: int, seed: int):
    """A 60 N push at a fixed point of link 6 along its inward normal while q drifts; Table 4.8 noise."""
    rng = np.random.default_rng(seed)
    q0 = random_configuration(iiwa, rng, margin=0.3)
    q = q0 + np.cumsum(rng.normal(0.0, 0.002, (samples, 7)), axis=0)
    u = (0.3, 0.6, 0.5)
    points, tau = [], []
    for row in q:
        point, inward = iiwa.sample_surface_point(row, 6, *u)
        points.append(point)
        tau.append(iiwa.point_jacobian(row, 6, point).T @ (60.0 * inward) + rng.normal(0.0, IIWA_SIGMA))
    return q, np.array(tau), np.array(points)


def test_a_held_push_is_tracked_closer_than_single_samples_place_it(iiwa):
    q, tau, truth = held_push(iiwa, 400, seed=4)
    est = contactid.Estimator(iiwa, search_every=32)
    assert est.tracking and est.search_every == 32
    tracked, single, ages = [], [], []
    for a, b, p in zip(q, tau, truth):
        e = est.estimate(a, b)
        assert e.tracked is not None
        assert abs(sum(h.probability for h in e.hypotheses) - 1.0) < 1e-9
        assert e.tracked.covariance.shape == (6, 6)
        tracked.append(np.linalg.norm(e.tracked.point - p))
        # The single sample where it was searched (a contact the tracker explains is followed by it alone
        # between searches, and e.point is then the tracked one).
        single.append(np.linalg.norm(e.point - p) if e.searched else np.nan)
        ages.append(e.tracked.age)
    late = slice(200, None)
    assert np.median(np.array(tracked)[late]) < 3e-3
    assert np.median(np.array(tracked)[late]) < 0.5 * np.nanmedian(np.array(single)[late])
    searched = np.count_nonzero(~np.isnan(np.array(single)[late]))
    assert 0 < searched < 50, f"{searched} of 200 late calls searched"
    # One contact all along: its hypothesis ages by one per call.
    assert ages[-1] >= 300 and np.all(np.diff(ages[-100:]) == 1)
    batch = contactid.Estimator(iiwa, search_every=32).estimate_batch(q, tau, independent=False)
    np.testing.assert_allclose(batch["tracked_point"][-1], e.tracked.point)


def test_tracking_off_or_a_published_method_reports_no_track(iiwa):
    q, tau, _ = held_push(iiwa, 5, seed=1)
    for est in (contactid.Estimator(iiwa, tracking=False), contactid.Estimator(iiwa, method="conventional")):
        for a, b in zip(q, tau):
            e = est.estimate(a, b)
            assert e.tracked is None and e.hypotheses == []


def test_a_push_held_still_leaves_a_tracked_set_around_the_truth(iiwa):
    """The arm still under a steady 60 N push on link 6: after 300 calls the tracked set is a few faces of the
    links the torques allow (6 and 7: τ₇ ≈ 0 leaves link 7 the points whose moment about axis 7 vanishes),
    its masses summing to 1 and its most probable face on link 6, one of them at the truth; tracking off
    leaves none."""
    rng = np.random.default_rng(7)
    q = random_configuration(iiwa, rng, margin=0.3)
    point, inward = iiwa.sample_surface_point(q, 6, 0.3, 0.6, 0.5)
    exact = iiwa.point_jacobian(q, 6, point).T @ (60.0 * inward)
    tau = exact + rng.normal(0.0, IIWA_SIGMA, (300, 7))
    est = contactid.Estimator(iiwa)
    for b in tau:
        e = est.estimate(q, b)
    members = e.tracked_set
    assert 0 < len(members) < 50
    assert {m.link for m in members} <= {6, 7} and members[0].link == 6
    assert abs(sum(m.probability for m in members) - 1.0) < 1e-9
    assert all(m.statistic >= 0.0 for m in members)
    assert [m.probability for m in members] == sorted((m.probability for m in members), reverse=True)
    assert min(np.linalg.norm(m.point - point) for m in members) < 5e-3
    off = contactid.Estimator(iiwa, tracking=False)
    assert off.estimate(q, tau[0]).tracked_set == []
