"""`contactid.planar` against planar physics computed here in NumPy, independently of the crate: joint
positions from (1.8), torques τ_i = (p − O_i) × F for i ≤ k (1.5)–(1.7), inward normals from each outline's
orientation, and the friction cone (1.9)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import contactid
import contactid._core as core
from contactid.planar import PlanarArm, PlanarCandidate, PlanarEstimate, PlanarEstimator
from test_stubs import stub_members

MU = 0.5
FORCE = 100.0
HALF_WIDTH = 0.05


def bar(length: float) -> np.ndarray:
    """A rectangle around link axis [0, L], counter-clockwise."""
    w = HALF_WIDTH
    return np.array([[0.0, -w], [length, -w], [length, w], [0.0, w]])


LENGTHS = [0.4, 0.35, 0.3]
OFFSETS = [0.1, -0.2, 0.3]


@pytest.fixture(scope="module")
def bar_arm() -> PlanarArm:
    return PlanarArm(LENGTHS, [bar(length) for length in LENGTHS], joint_offsets=OFFSETS)


@pytest.fixture(scope="module")
def iiwa() -> PlanarArm:
    return PlanarArm.iiwa()


def cross(a, b) -> float:
    return a[0] * b[1] - a[1] * b[0]


def rotation(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def kinematics(arm: PlanarArm, q) -> tuple[list[np.ndarray], list[float]]:
    """O_1 … O_{n+1} and θ_1 … θ_n (1.8)."""
    joints, thetas, theta = [np.zeros(2)], [], 0.0
    for qi, offset, length in zip(q, arm.joint_offsets, arm.link_lengths):
        theta += qi + offset
        joints.append(joints[-1] + rotation(theta) @ np.array([length, 0.0]))
        thetas.append(theta)
    return joints, thetas


def torques(arm: PlanarArm, q, link: int, point, force) -> np.ndarray:
    """τ_i = (p − O_i) × F for joints i ≤ k, zero past k."""
    joints, _ = kinematics(arm, q)
    return np.array([cross(point - joints[i], force) if i < link else 0.0 for i in range(arm.joint_count)])


def world_outline(arm: PlanarArm, q, link: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Link `link`'s closed outline at q as (start, end, inward unit normal) per segment, base frame."""
    joints, thetas = kinematics(arm, q)
    nodes = [joints[link - 1] + rotation(thetas[link - 1]) @ s for s in arm.surfaces[link - 1]]
    m = len(nodes)
    area = sum(cross(nodes[i], nodes[(i + 1) % m]) for i in range(m))
    segments = []
    for i in range(m):
        a, b = nodes[i], nodes[(i + 1) % m]
        d = (b - a) / np.linalg.norm(b - a)
        segments.append((a, b, np.array([-d[1], d[0]]) * math.copysign(1.0, area)))
    return segments


def random_contact(rng, arm: PlanarArm, q, link: int, cone_fraction: float = 0.95):
    """A point uniform along link `link`'s outline (away from its corners) with |F| = 100 N at an angle to the
    inward normal uniform within `cone_fraction` of atan μ."""
    segments = world_outline(arm, q, link)
    lengths = np.array([np.linalg.norm(b - a) for a, b, _ in segments])
    i = rng.choice(len(segments), p=lengths / lengths.sum())
    a, b, inward = segments[i]
    point = a + rng.uniform(0.02, 0.98) * (b - a)
    angle = cone_fraction * math.atan(MU) * rng.uniform(-1.0, 1.0)
    return point, FORCE * rotation(angle) @ inward


def configuration(rng, arm: PlanarArm) -> np.ndarray:
    """q whose first three joints are never within 0.1 rad of collinear: links 3 and on have full rank."""
    while True:
        q = rng.uniform(-2.0, 2.0, arm.joint_count)
        if abs(math.sin(q[1] + arm.joint_offsets[1])) > 0.1:
            return q


def assert_consistent(arm: PlanarArm, q, tau, estimate: PlanarEstimate) -> None:
    """The chosen contact is a member of the set: it reproduces the torques, lies on its link's outline and
    pushes inside the friction cone there."""
    assert estimate.point is not None and estimate.force is not None and estimate.link is not None
    scale = 1.0 + np.abs(tau).max()
    predicted = torques(arm, q, estimate.link, estimate.point, estimate.force)
    np.testing.assert_allclose(predicted, tau, rtol=0, atol=1e-9 * scale)
    on_outline_inside_cone = False
    for a, b, inward in world_outline(arm, q, estimate.link):
        d = b - a
        t = np.clip(np.dot(estimate.point - a, d) / np.dot(d, d), 0.0, 1.0)
        angle = abs(math.atan2(cross(inward, estimate.force), np.dot(inward, estimate.force)))
        if np.linalg.norm(a + t * d - estimate.point) < 1e-9 and angle <= math.atan(MU) + 1e-9:
            on_outline_inside_cone = True
    assert on_outline_inside_cone, estimate


def assert_truth_in_set(estimate: PlanarEstimate, link: int, point) -> None:
    """A candidate of the truth's link holds its point: a point, or an interval it lies on."""

    def distance(c: PlanarCandidate) -> float:
        d = c.end - c.start
        length2 = np.dot(d, d)
        t = 0.0 if length2 == 0.0 else np.clip(np.dot(point - c.start, d) / length2, 0.0, 1.0)
        return float(np.linalg.norm(c.start + t * d - point))

    assert any(c.link == link and distance(c) < 1e-9 for c in estimate.candidates), (point, estimate.candidates)


def test_the_submodule_exports_the_extension_classes():
    assert contactid.planar.PlanarArm is core.PlanarArm
    assert contactid.planar.PlanarEstimator is core.PlanarEstimator
    assert set(contactid.planar.__all__) == {"PlanarArm", "PlanarCandidate", "PlanarEstimate", "PlanarEstimator"}


def test_arm_properties_read_back_what_was_given(bar_arm):
    assert bar_arm.joint_count == 3
    np.testing.assert_array_equal(bar_arm.link_lengths, LENGTHS)
    np.testing.assert_array_equal(bar_arm.joint_offsets, OFFSETS)
    for surface, length in zip(bar_arm.surfaces, LENGTHS):
        assert surface.shape == (4, 2) and surface.dtype == np.float64
        np.testing.assert_array_equal(surface, bar(length))
    assert bar_arm.closed == [True, True, True]
    np.testing.assert_array_equal(PlanarArm([1.0], [bar(1.0)]).joint_offsets, [0.0])


def test_planar_iiwa_is_fig_3_7(iiwa):
    assert iiwa.joint_count == 4
    np.testing.assert_allclose(iiwa.link_lengths, [0.36, 0.42, 0.40, 0.126], atol=1e-3)
    assert iiwa.closed == [True] * 4
    assert all(3 <= len(s) <= 20 and s.shape[1] == 2 for s in iiwa.surfaces)


@pytest.mark.parametrize("arm_name, links", [("bar_arm", (3,)), ("iiwa", (3, 4))])
def test_noise_free_non_singular_contacts_are_exact(request, arm_name, links):
    arm = request.getfixturevalue(arm_name)
    estimator = PlanarEstimator(arm, friction=MU, history=0)
    rng = np.random.default_rng(1)
    for case in range(400):
        q = configuration(rng, arm)
        link = links[case % len(links)]
        point, force = random_contact(rng, arm, q, link)
        tau = torques(arm, q, link, point, force)
        estimate = estimator.estimate(q, tau)
        assert estimate.kind == "unique", (case, estimate)
        assert estimate.link == link
        assert estimate.links == (link, link)
        assert estimate.point.shape == (2,) and estimate.force.shape == (2,)
        np.testing.assert_allclose(estimate.point, point, rtol=0, atol=1e-9)
        np.testing.assert_allclose(estimate.force, force, rtol=0, atol=1e-9)
        (candidate,) = estimate.candidates
        assert candidate.link == link and candidate.rank == 3
        np.testing.assert_array_equal(candidate.start, candidate.end)


def test_collinear_joints_give_a_pencil_holding_the_truth(bar_arm):
    estimator = PlanarEstimator(bar_arm, friction=MU, history=0)
    rng = np.random.default_rng(2)
    for _ in range(100):
        # q₂ + q⁰₂ = 0: joints 1–3 in line, J^w_3 of rank 2 (Statement 4).
        q = np.array([rng.uniform(-2, 2), -OFFSETS[1], rng.uniform(-2, 2)])
        point, force = random_contact(rng, bar_arm, q, 3)
        tau = torques(bar_arm, q, 3, point, force)
        estimate = estimator.estimate(q, tau)
        assert estimate.kind == "pencil"
        assert estimate.links == (3, 3)
        assert all(c.rank == 2 for c in estimate.candidates)
        assert_truth_in_set(estimate, 3, point)
        assert_consistent(bar_arm, q, tau, estimate)


def test_forces_on_link_1_are_link_ambiguous_and_held_by_the_set(bar_arm):
    estimator = PlanarEstimator(bar_arm, friction=MU, history=0)
    rng = np.random.default_rng(3)
    for _ in range(100):
        q = configuration(rng, bar_arm)
        point, force = random_contact(rng, bar_arm, q, 1)
        tau = torques(bar_arm, q, 1, point, force)
        estimate = estimator.estimate(q, tau)
        # τ₂ = τ₃ = 0 fit a line through joints 2 and 3 as well (Table 3.2).
        assert estimate.links == (1, 3)
        assert_truth_in_set(estimate, 1, point)
        assert any(c.link == 1 and c.rank == 1 for c in estimate.candidates)
        assert_consistent(bar_arm, q, tau, estimate)


def test_an_open_polyline_has_its_inside_on_the_left():
    # Link 2's top face alone, listed right to left (counter-clockwise around the link): inward is −y.
    top = np.array([[0.35, HALF_WIDTH], [0.0, HALF_WIDTH]])
    arm = PlanarArm([0.4, 0.35], [bar(0.4), top], closed=[True, False])
    assert arm.closed == [True, False]
    q = np.array([0.3, 0.8])
    _, thetas = kinematics(arm, q)
    joints, _ = kinematics(arm, q)
    point = joints[1] + rotation(thetas[1]) @ np.array([0.2, HALF_WIDTH])
    force = rotation(thetas[1]) @ np.array([0.0, -FORCE])
    estimate = PlanarEstimator(arm).estimate(q, torques(arm, q, 2, point, force))
    assert estimate.kind == "pencil"  # two joints: J^w_2 has rank 2
    assert_truth_in_set(estimate, 2, point)
    assert all(c.segment == 1 for c in estimate.candidates if c.link == 2)
    # Pulling (+y) leaves the cone of an open face whose inside is below it: nothing on link 2.
    pulled = PlanarEstimator(arm).estimate(q, torques(arm, q, 2, point, -force))
    assert not any(c.link == 2 for c in pulled.candidates)


def test_zero_torques_are_undetected(bar_arm):
    estimate = PlanarEstimator(bar_arm).estimate([0.1, 0.2, 0.3], [0.0, 0.0, 0.0])
    assert estimate.kind == "undetected"
    assert (estimate.point, estimate.force, estimate.link, estimate.links) == (None, None, None, None)
    assert estimate.candidates == [] and len(estimate) == 0


def grasp_through_singularity(arm: PlanarArm, rng, rows: int):
    """A contact held on link 3 (point and force fixed in its frame) while q₂ + q⁰₂ goes from 0.45 rad to 0,
    where joints 1–3 fall in line (Fig. 3.8's kinematic singularity): (Q, TAU) and the last row's truth."""
    q = configuration(rng, arm)
    q[1] = 0.45 - arm.joint_offsets[1]
    point, force = random_contact(rng, arm, q, 3)
    joints, thetas = kinematics(arm, q)
    local_point = rotation(thetas[2]).T @ (point - joints[2])
    local_force = rotation(thetas[2]).T @ force
    q_rows, tau_rows = [], []
    for q2 in np.linspace(0.45, 0.0, rows):
        q = q.copy()
        q[1] = q2 - arm.joint_offsets[1]
        joints, thetas = kinematics(arm, q)
        point = joints[2] + rotation(thetas[2]) @ local_point
        force = rotation(thetas[2]) @ local_force
        q_rows.append(q)
        tau_rows.append(torques(arm, q, 3, point, force))
    return np.array(q_rows), np.array(tau_rows), (point, force)


def series(arm: PlanarArm, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A grasp through the singularity (rows the history decides), a release (which clears it), then unrelated
    contacts on links 1 and 3."""
    rng = np.random.default_rng(seed)
    q, tau, _ = grasp_through_singularity(arm, rng, 4)
    q_rows, tau_rows = list(q), list(tau) + [np.zeros(arm.joint_count)]
    q_rows.append(configuration(rng, arm))
    for link in (1, 3, 1, 3):
        qi = configuration(rng, arm)
        q_rows.append(qi)
        tau_rows.append(torques(arm, qi, link, *random_contact(rng, arm, qi, link)))
    return np.array(q_rows), np.array(tau_rows)


@pytest.mark.parametrize("history", [0, 1, 2])
def test_estimate_batch_is_estimate_row_by_row(bar_arm, history):
    q, tau = series(bar_arm, seed=4)
    looped = PlanarEstimator(bar_arm, history=history)
    estimates = [looped.estimate(qi, ti) for qi, ti in zip(q, tau)]
    batch = PlanarEstimator(bar_arm, history=history).estimate_batch(q, tau)
    assert set(batch) == {"kind", "point", "force", "link"}
    assert list(batch["kind"]) == [e.kind for e in estimates]
    assert "undetected" in batch["kind"] and "pencil" in batch["kind"]
    nan2 = np.full(2, np.nan)
    np.testing.assert_array_equal(batch["point"], [nan2 if e.point is None else e.point for e in estimates])
    np.testing.assert_array_equal(batch["force"], [nan2 if e.force is None else e.force for e in estimates])
    assert batch["link"].dtype == np.int64
    np.testing.assert_array_equal(batch["link"], [e.link or 0 for e in estimates])
    assert batch["point"].shape == (len(q), 2) and batch["force"].shape == (len(q), 2)


@pytest.mark.parametrize("history", [0, 1])
def test_history_below_2_makes_every_call_stand_alone(bar_arm, history):
    q, tau = series(bar_arm, seed=5)
    estimator = PlanarEstimator(bar_arm, history=history)
    for qi, ti in zip(q, tau):
        alone = PlanarEstimator(bar_arm).estimate(qi, ti)
        estimate = estimator.estimate(qi, ti)
        assert (estimate.kind, estimate.link) == (alone.kind, alone.link)
        np.testing.assert_array_equal(estimate.point, alone.point)


def test_history_2_resolves_the_singularity_until_cleared(bar_arm):
    """Fig. 3.8: unique estimates while the joints are apart, then at the singularity the history picks the
    truth out of the pencil; cleared, Hypotheses 2–3 pick another member."""
    q, tau, (point, force) = grasp_through_singularity(bar_arm, np.random.default_rng(6), 4)
    estimator = PlanarEstimator(bar_arm, history=2)
    earlier = estimator.estimate_batch(q[:-1], tau[:-1])
    assert list(earlier["kind"]) == ["unique"] * (len(q) - 1)
    with_history = estimator.estimate(q[-1], tau[-1])
    assert with_history.kind == "pencil"
    np.testing.assert_allclose(with_history.point, point, rtol=0, atol=1e-9)
    np.testing.assert_allclose(with_history.force, force, rtol=0, atol=1e-6 * FORCE)
    estimator.clear_history()
    cleared = estimator.estimate(q[-1], tau[-1])
    assert cleared.kind == "pencil"
    assert_truth_in_set(cleared, 3, point)
    assert np.linalg.norm(cleared.point - point) > 1e-3


def test_estimator_properties(bar_arm):
    estimator = PlanarEstimator(bar_arm, friction=0.3, torque_sigma=0.5, history=1)
    assert estimator.arm is bar_arm
    assert (estimator.friction, estimator.torque_sigma, estimator.history) == (0.3, 0.5, 1)
    default = PlanarEstimator(bar_arm)
    assert (default.friction, default.torque_sigma, default.history) == (0.5, None, 2)
    assert PlanarEstimator(bar_arm, friction=math.inf).friction == math.inf


def test_torque_sigma_tolerates_noise_that_exact_tolerances_do_not(bar_arm):
    # Torques of 1e-3 N·m on joints 2 and 3 only: exact tolerances see a contact, 3σ = 0.03 N·m does not.
    q, tau = [0.1, 0.5, 0.3], [0.0, 1e-3, -1e-3]
    assert PlanarEstimator(bar_arm).estimate(q, tau).kind != "undetected"
    assert PlanarEstimator(bar_arm, torque_sigma=0.01).estimate(q, tau).kind == "undetected"


@pytest.mark.parametrize(
    "build, argument",
    [
        (lambda: PlanarArm([1.0, -1.0], [bar(1.0), bar(1.0)]), "link_lengths"),
        (lambda: PlanarArm([], []), "link_lengths"),
        (lambda: PlanarArm([1.0], [bar(1.0)], joint_offsets=[0.0, 0.0]), "joint_offsets"),
        (lambda: PlanarArm([1.0], [bar(1.0)], joint_offsets=[math.nan]), "joint_offsets"),
        (lambda: PlanarArm([1.0, 1.0], [bar(1.0)]), "surfaces"),
        (lambda: PlanarArm([1.0], [np.zeros((4, 3))]), r"surfaces\[0\] \(link 1\) must be an \(m, 2\) array"),
        (lambda: PlanarArm([1.0], [np.zeros(4)]), r"got an array of shape \(4,\)"),
        (lambda: PlanarArm([1.0], [None]), r"surfaces\[0\].*got None"),
        (lambda: PlanarArm([1.0], [np.ones((3, 2), bool)]), "got a bool array"),
        (lambda: PlanarArm([1.0], 1.0), "surfaces must be a sequence"),
        (lambda: PlanarArm([1.0], [bar(1.0)[:2]]), "surfaces: link 1: a closed polyline needs at least 3"),
        (lambda: PlanarArm([1.0], [[[0, 0], [math.nan, 0], [0, 1]]]), "surfaces: link 1: node 2 is not finite"),
        (lambda: PlanarArm([1.0], [[[0, 0], [1, 0], [2, 0]]]), "surfaces: link 1: .*no area"),
        (lambda: PlanarArm([1.0], [bar(1.0)], closed=[True, False]), "closed must be"),
        (lambda: PlanarEstimator(PlanarArm([1.0], [bar(1.0)]), friction=-0.1), "friction"),
        (lambda: PlanarEstimator(PlanarArm([1.0], [bar(1.0)]), friction=math.nan), "friction"),
        (lambda: PlanarEstimator(PlanarArm([1.0], [bar(1.0)]), torque_sigma=0.0), "torque_sigma"),
        (lambda: PlanarEstimator(PlanarArm([1.0], [bar(1.0)]), history=3), "history must be 0, 1 or 2"),
        (lambda: PlanarEstimator(PlanarArm([1.0], [bar(1.0)]), history=-1), "history must be 0, 1 or 2"),
    ],
)
def test_bad_construction_raises_value_error_naming_the_argument(build, argument):
    with pytest.raises(ValueError, match=argument):
        build()


@pytest.mark.parametrize(
    "q, tau, message",
    [
        ([0.1, 0.2], [1.0, 1.0, 1.0], r"q has 2 entries: expected a 1-D array of shape \(3,\)"),
        ([0.1, 0.2, 0.3], [1.0, 1.0], r"tau_ext has 2 entries"),
        ([0.1, math.nan, 0.3], [1.0, 1.0, 1.0], r"q\[1\].* is not finite"),
        ([0.1, 0.2, 0.3], [1.0, 1.0, math.inf], r"tau_ext\[2\].* is not finite"),
        ([[0.1, 0.2, 0.3]], [1.0, 1.0, 1.0], r"q must be a 1-D array"),
    ],
)
def test_bad_estimate_arguments_raise_value_error(bar_arm, q, tau, message):
    with pytest.raises(ValueError, match=message):
        PlanarEstimator(bar_arm).estimate(q, tau)


def test_bad_batch_arguments_raise_value_error(bar_arm):
    estimator = PlanarEstimator(bar_arm)
    with pytest.raises(ValueError, match=r"q must be a 2-D array of shape \(N, 3\)"):
        estimator.estimate_batch(np.zeros((2, 2)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="q has 2 rows and tau_ext 3"):
        estimator.estimate_batch(np.zeros((2, 3)), np.zeros((3, 3)))
    tau = np.ones((3, 3))
    tau[1, 0] = math.nan
    with pytest.raises(ValueError, match=r"row 1: tau_ext\[0\]"):
        estimator.estimate_batch(np.zeros((3, 3)), tau)


PLANAR_CLASSES = (core.PlanarArm, core.PlanarEstimator, core.PlanarEstimate, core.PlanarCandidate)


def test_planar_stubs_match_the_extension_and_have_docstrings():
    stubs = stub_members()
    for cls in PLANAR_CLASSES:
        public = {name for name in dir(cls) if not name.startswith("_")}
        assert stubs[cls.__name__] == public, cls.__name__
        assert cls.__doc__, cls.__name__
        missing = [name for name in public if not (getattr(cls, name).__doc__ or "").strip()]
        assert not missing, f"{cls.__name__}: {missing}"
