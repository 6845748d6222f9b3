"""Round trip through pinocchio: τ = J(q, p)ᵀ F from pinocchio's Jacobian, inverted by our estimator to (F, p).

Noise-free contacts on iiwa links 6 and 7, F = 100 N along the inward surface normal at a point sampled on
the touched link's surface. Cases the torques cannot pin down are skipped, as the thesis's singular cases:
|τ_k| < 1 N·m (joint k barely feels the contact; the detection threshold is 4σ_k = 0.4 N·m, and a normal force
on the round links 6–7 mostly points at their own axis, so τ_k is small there), or D_k = [J_kᵀ  H_k]
numerically rank deficient beyond the unavoidable direction along the action line: σ_5 < 1e-2 σ_1.

D_k is the Jacobian of τ_i = (F × e_i)·(p − p_i), i ≤ k, with respect to (F, p): row i is [J_k,iᵀ, (F × e_i)ᵀ].
To compare its singular values the force is measured relative to |F| (dτ/|F| = J_kᵀ dF/|F| + H_k/|F| dp),
so the H columns are F̂ × e_i with the unit force direction F̂; both blocks are then in metres. (Unscaled,
σ_1 ~ |F| = 100 N against σ_5 ~ 0.1 m and every case would count as singular.)
"""

from __future__ import annotations

import numpy as np
import pytest

import contactid
from support import URDFS, PinTwin, random_configuration

FORCE = 100.0  # N
TOL = 1e-6
MIN_TAU_K = 1.0  # N·m
MIN_SIGMA_RATIO = 1e-2
CASES = 50  # well-posed cases per link and method
MAX_ATTEMPTS = 4000

MAX_ERRORS: dict[str, float] = {}
COUNTS: dict[str, tuple[int, int, int]] = {}


@pytest.fixture(scope="module", autouse=True)
def report_max_errors():
    yield
    if MAX_ERRORS:
        print("\n[pinocchio round trip] max error " + ", ".join(f"{k} {v:.2e}" for k, v in MAX_ERRORS.items()))
        print("[pinocchio round trip] (tested, skipped, selected is nearest) " + ", ".join(f"{k} {v}" for k, v in COUNTS.items()))


def well_posed(robot: contactid.Robot, q: np.ndarray, k: int, force: np.ndarray, jac: np.ndarray) -> bool:
    _, axes = robot.joint_frames(q)
    h = np.cross(force / np.linalg.norm(force), axes[:k])  # rows F̂ × e_i: ∂τ_i/∂p / |F|
    d = np.hstack([jac[:, :k].T, h])  # k × 6
    s = np.linalg.svd(d, compute_uv=False)
    return s[4] >= MIN_SIGMA_RATIO * s[0]


@pytest.mark.parametrize("method", ["enhanced", "conventional"])
@pytest.mark.parametrize("k", [6, 7])
def test_estimator_inverts_pinocchio_torques(pin, iiwa, method, k):
    twin = PinTwin(pin, URDFS["iiwa14"], iiwa)
    est = contactid.Estimator(iiwa, method=method)
    rng = np.random.default_rng(1000 * k + len(method))
    tested = skipped = selected_nearest = 0
    err_p = err_f = 0.0
    for _ in range(MAX_ATTEMPTS):
        if tested == CASES:
            break
        q = random_configuration(iiwa, rng, margin=0.05)
        point, inward = iiwa.sample_surface_point(q, k, *rng.uniform(0.0, 1.0, 3))
        assert abs(np.linalg.norm(inward) - 1.0) < 1e-12
        force = FORCE * inward
        twin.update(q)
        jac = twin.point_jacobian(k, point)
        tau = jac.T @ force
        if abs(tau[k - 1]) < MIN_TAU_K or not well_posed(iiwa, q, k, force, jac):
            skipped += 1
            continue
        tested += 1
        result = est.estimate(q, tau)
        assert result.kind in ("unique", "multiple"), (result, q, point, force)
        best = result.nearest_to(point)
        assert best is not None
        assert best.link == k
        e_p = np.linalg.norm(best.point - point)
        e_f = np.linalg.norm(best.force - force)
        assert e_p < TOL and e_f < TOL, (e_p, e_f, q, point, force, result.candidates)
        err_p, err_f = max(err_p, e_p), max(err_f, e_f)
        selected_nearest += int(result.link == k and np.array_equal(result.point, best.point))
    assert tested == CASES, f"only {tested} of {MAX_ATTEMPTS} cases were well posed"
    MAX_ERRORS[f"{method} k={k} point [m]"] = err_p
    MAX_ERRORS[f"{method} k={k} force [N]"] = err_f
    COUNTS[f"{method} k={k}"] = (tested, skipped, selected_nearest)


def test_our_torques_match_pinocchio(pin, iiwa):
    """J(q, p)ᵀ F from our point Jacobian equals pinocchio's at the sampled contacts of every link."""
    twin = PinTwin(pin, URDFS["iiwa14"], iiwa)
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = random_configuration(iiwa, rng)
        k = int(rng.integers(1, 8))
        point, inward = iiwa.sample_surface_point(q, k, *rng.uniform(0.0, 1.0, 3))
        twin.update(q)
        ours = iiwa.point_jacobian(q, k, point).T @ (FORCE * inward)
        theirs = twin.point_jacobian(k, point).T @ (FORCE * inward)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-10)


def test_sampled_point_lies_on_link_surface(iiwa):
    """The sample is on the link: its body-frame coordinates do not move with q."""
    u = (0.3, 0.6, 0.2)
    q0 = np.zeros(7)
    q1 = np.linspace(-0.7, 0.7, 7)
    for k in range(1, 8):
        p0, n0 = iiwa.sample_surface_point(q0, k, *u)
        p1, n1 = iiwa.sample_surface_point(q1, k, *u)
        t0, t1 = iiwa.link_pose(q0, k), iiwa.link_pose(q1, k)
        local0 = t0[:3, :3].T @ (p0 - t0[:3, 3])
        local1 = t1[:3, :3].T @ (p1 - t1[:3, 3])
        np.testing.assert_allclose(local0, local1, atol=1e-12)
        np.testing.assert_allclose(t0[:3, :3].T @ n0, t1[:3, :3].T @ n1, atol=1e-12)


def test_no_torque_means_no_contact(iiwa):
    result = contactid.Estimator(iiwa).estimate(np.zeros(7), np.zeros(7))
    assert result.kind == "no_contact"
    assert result.point is None and result.force is None and result.link is None
    assert result.candidates == [] and result.k_range is None and result.rank_deficiency is None
