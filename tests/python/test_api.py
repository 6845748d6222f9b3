"""The Python surface of contactid: shapes, types, error mapping and thread safety."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

import contactid
from support import ASSETS, URDFS, load_robot, random_configuration

Q0 = np.array([0.1, 0.5, 0.0, -1.2, 0.3, 0.8, 0.0])


def contact_torques(robot: contactid.Robot, q, k: int, u=(0.4, 0.5, 0.5), force=60.0):
    point, inward = robot.sample_surface_point(q, k, *u)
    return point, force * inward, robot.point_jacobian(q, k, point).T @ (force * inward)


# --- Robot ---------------------------------------------------------------------------------------------------


def test_robot_properties(iiwa):
    assert iiwa.n_joints == 7
    assert iiwa.link_names == [f"iiwa_link_{i}" for i in range(1, 8)]
    assert iiwa.joint_names == [f"iiwa_joint_{i}" for i in range(1, 8)]
    assert iiwa.base_link == "iiwa_link_0" and iiwa.name == "iiwa14"
    limits = iiwa.joint_limits
    assert limits.shape == (7, 2) and limits.dtype == np.float64
    assert np.all(limits[:, 0] < limits[:, 1])
    assert "iiwa14" in repr(iiwa)


def test_bundled_models():
    full, coarse = contactid.Robot.iiwa14(), contactid.Robot.iiwa14_2k()
    assert full.joint_names == coarse.joint_names
    np.testing.assert_array_equal(full.joint_frames(Q0)[0], coarse.joint_frames(Q0)[0])
    for k in range(1, 8):
        assert 0 < coarse.surface_face_count(k) <= full.surface_face_count(k) + full.excluded_face_count(k)
        assert coarse.excluded_face_count(k) >= 0


@pytest.mark.parametrize("name", sorted(URDFS))
def test_every_link_has_a_surface(name):
    robot = load_robot(name)
    assert all(robot.surface_face_count(k) > 0 for k in range(1, robot.n_joints + 1))


def test_inputs_accept_lists_tuples_and_other_dtypes(iiwa):
    as_array = iiwa.link_pose(Q0, 4)
    np.testing.assert_array_equal(iiwa.link_pose(list(Q0), 4), as_array)
    np.testing.assert_array_equal(iiwa.link_pose(tuple(Q0), 4), as_array)
    np.testing.assert_array_equal(iiwa.link_pose(np.zeros(7, dtype=np.int32), 4), iiwa.link_pose(np.zeros(7), 4))
    strided = np.repeat(Q0, 2)[::2]
    np.testing.assert_array_equal(iiwa.link_pose(strided, 4), as_array)


def test_from_urdf_with_package_paths(tmp_path):
    text = (ASSETS / "iiwa" / "iiwa14_2k.urdf").read_text()
    text = text.replace('filename="meshes', 'filename="package://iiwa_description/meshes')
    urdf = tmp_path / "iiwa_pkg.urdf"
    urdf.write_text(text)
    robot = contactid.Robot.from_urdf(str(urdf), package_paths={"iiwa_description": str(ASSETS / "iiwa")})
    assert robot.surface_face_count(7) == contactid.Robot.iiwa14_2k().surface_face_count(7)
    with pytest.raises(ValueError, match="iiwa_description"):
        contactid.Robot.from_urdf(urdf)


def test_from_urdf_sub_chain():
    robot = contactid.Robot.from_urdf(URDFS["iiwa14"], base_link="iiwa_link_2", tip_link="iiwa_link_5")
    assert robot.joint_names == ["iiwa_joint_3", "iiwa_joint_4", "iiwa_joint_5"]
    assert robot.base_link == "iiwa_link_2" and robot.tip_link == "iiwa_link_5"
    with pytest.raises(ValueError, match="torque_sigma"):
        contactid.Estimator(robot)
    contactid.Estimator(robot, torque_sigma=[0.5, 0.5, 0.1])


def test_seven_joints_other_than_the_iiwa_need_their_own_noise():
    """The Panda has seven joints too, but not the iiwa's sensors: Table 4.8 is not assumed for it."""
    panda = load_robot("panda")
    with pytest.raises(ValueError, match=r"torque_sigma is required for a robot with 7 joints other than the iiwa \("):
        contactid.Estimator(panda)
    with pytest.raises(ValueError, match="other than the iiwa"):
        contactid.evaluate(panda, cases=1)
    assert contactid.Estimator(panda, torque_sigma=[0.5] * 7).torque_sigma.tolist() == [0.5] * 7


# --- Estimator -----------------------------------------------------------------------------------------------


def test_estimator_defaults(iiwa):
    est = contactid.Estimator(iiwa)
    assert est.robot is iiwa
    assert est.friction == 0.6 and est.method == "enhanced"
    np.testing.assert_array_equal(est.torque_sigma, contactid.IIWA_TORQUE_SIGMA)
    est = contactid.Estimator(iiwa, friction=math.inf, torque_sigma=np.full(7, 0.2), method="conventional")
    assert est.friction == math.inf and est.method == "conventional"
    np.testing.assert_array_equal(est.torque_sigma, np.full(7, 0.2))
    with pytest.raises(TypeError):
        contactid.Estimator(iiwa, 0.6)  # keyword-only settings
    assert contactid.Estimator(iiwa).history == 8
    assert contactid.Estimator(iiwa, history=0).history == 0
    with pytest.raises(ValueError, match="history"):
        contactid.Estimator(iiwa, history=17)


def test_history_keeps_a_held_contact_and_reset_forgets_it(iiwa):
    point, _, tau = contact_torques(iiwa, Q0, 5)
    est = contactid.Estimator(iiwa)
    for _ in range(3):
        e = est.estimate(Q0, tau)
        np.testing.assert_allclose(e.point, point, atol=1e-6)
        assert all(not c.approximate for c in e.candidates)
    est.reset()
    np.testing.assert_allclose(est.estimate(Q0, tau).point, point, atol=1e-6)


@pytest.mark.parametrize("method", ["enhanced", "conventional"])
def test_estimate_result_types(iiwa, method):
    # Link 6: at Q0 the five torques of a link-5 contact fix its line too weakly for Table 4.8 noise, so
    # that one is a plane pencil (see test_ill_conditioned_link_5_is_a_plane_pencil).
    point, force, tau = contact_torques(iiwa, Q0, 6)
    result = contactid.Estimator(iiwa, method=method).estimate(Q0, tau)
    assert isinstance(result, contactid.Estimate)
    assert result.kind in ("unique", "multiple")
    k_min, k_max = result.k_range
    assert 1 <= k_min <= 6 <= k_max <= 7
    assert isinstance(result.rank_deficiency, int)
    # These noise-free torques are explained exactly by a link-5 contact on its line as well (34 mm away):
    # the published methods take the farther link (Hypothesis 5), the enhanced one its most probable cell.
    assert result.point.shape == (3,) and result.force.shape == (3,)
    assert result.link == 6 if method != "enhanced" else result.link in (5, 6)
    assert len(result) == len(result.candidates) >= 1
    # Something is dropped only when the candidates fill their capacity (the improbable cells beyond it).
    points = [c for c in result.candidates if c.shape == "point"]
    assert result.dropped == 0 or len(points) == contactid.MAX_CANDIDATES
    for c in result.candidates:
        assert isinstance(c, contactid.Candidate)
        # A face member holds its patch's faces, the representative first: one face on the 2k meshes.
        assert c.faces[0] == c.face and len(c.faces) == (len(set(c.faces)) if c.shape == "face" else 1)
        rows = {"point": 1, "segment": 2, "face": 3 * len(c.faces)}[c.shape]
        assert c.points.shape == (rows, 3)
        if c.shape == "face":
            # The point that admitted the face, where its force was fitted: on its representative triangle.
            a, b, d = c.points[:3]
            (u, v), *_ = np.linalg.lstsq(np.column_stack([b - a, d - a]), c.point - a, rcond=None)
            np.testing.assert_allclose(a + u * (b - a) + v * (d - a), c.point, atol=1e-12)
            assert min(u, v, 1.0 - u - v) >= -1e-9
        else:
            np.testing.assert_allclose(c.points.mean(axis=0), c.point, atol=1e-15)
        assert c.forces.shape == (2 if c.shape == "segment" else 1, 3)
        np.testing.assert_allclose(c.forces.mean(axis=0), c.force, atol=1e-12)
        assert c.force.shape == (3,) and isinstance(c.face, int)
        assert (c.residual is None) == (c.shape == "segment") and (c.residual is None or c.residual >= 0.0)
        assert (c.rank_deficiency is not None) == (c.shape == "segment")
        assert c.covariance is None or (c.shape == "point" and c.covariance.shape == (6, 6))
        # A fresh estimator has no history yet; a weakly fixed line adds its set's member; the enhanced
        # method's surface fits start from those and from the thick set's faces.
        assert c.origin in (method, "solution_set", "conventional", "surface_fit")
        assert 0.0 <= c.probability <= 1.0
    best = result.nearest_to(point)
    np.testing.assert_allclose(best.point, point, atol=1e-6)
    np.testing.assert_allclose(best.force, force, atol=1e-6)
    assert result.selected.link == result.link
    assert "Estimate(" in repr(result) and "Candidate(" in repr(best)


def test_ill_conditioned_link_5_is_a_plane_pencil(iiwa):
    point, force, tau = contact_torques(iiwa, Q0, 5)
    result = contactid.Estimator(iiwa, history=0).estimate(Q0, tau)
    assert result.kind == "plane_pencil"
    # The action line's exact hit is still a member, and the set's own representative is listed too.
    best = result.nearest_to(point)
    np.testing.assert_allclose(best.point, point, atol=1e-6)
    np.testing.assert_allclose(best.force, force, atol=1e-6)
    assert "solution_set" in {c.origin for c in result.candidates}


def test_estimate_is_a_snapshot(iiwa):
    """Results are copies: a later call does not change an earlier result."""
    est = contactid.Estimator(iiwa)
    _, _, tau = contact_torques(iiwa, Q0, 6)
    first = est.estimate(Q0, tau)
    kind, point = first.kind, first.point
    second = est.estimate(Q0, np.zeros(7))
    assert second.kind == "no_contact"
    assert first.kind == kind
    np.testing.assert_array_equal(first.point, point)


def test_estimator_is_thread_safe(iiwa):
    # Independent cases: without history every call depends on its own input only.
    est = contactid.Estimator(iiwa, history=0)
    rng = np.random.default_rng(11)
    cases = []
    for _ in range(40):
        q = random_configuration(iiwa, rng, margin=0.05)
        k = int(rng.integers(3, 8))
        cases.append((q, contact_torques(iiwa, q, k, tuple(rng.uniform(0, 1, 3)))[2]))
    expected = [est.estimate(q, tau) for q, tau in cases]
    errors: list[BaseException] = []

    def worker():
        try:
            for _ in range(5):
                for (q, tau), want in zip(cases, expected):
                    got = est.estimate(q, tau)
                    assert got.kind == want.kind and len(got) == len(want)
                    if want.point is not None:
                        np.testing.assert_array_equal(got.point, want.point)
        except BaseException as e:  # noqa: BLE001 — re-raised in the main thread
            errors.append(e)

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors[0]


# --- Bad input -----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def est(iiwa):
    return contactid.Estimator(iiwa)


@pytest.mark.parametrize(
    "q, tau, message",
    [
        (np.zeros(6), np.zeros(7), "q has 6 entries"),
        (np.zeros(8), np.zeros(7), "q has 8 entries"),
        (np.zeros(7), np.zeros(6), "tau_ext has 6 entries"),
        (np.zeros(7), [], "tau_ext has 0 entries"),
        ([0, 0, math.nan, 0, 0, 0, 0], np.zeros(7), r"q\[2\] \(joint 3, iiwa_joint_3\) = NaN is not finite"),
        ([0, 0, 0, 0, 0, 0, math.inf], np.zeros(7), r"q\[6\] \(joint 7, iiwa_joint_7\) = inf is not finite"),
        (np.zeros(7), [0, 0, 0, 0, 0, -math.inf, 0], r"tau_ext\[5\] \(joint 6, iiwa_joint_6\) = -inf is not finite"),
        (np.zeros(7), [math.nan] * 7, r"tau_ext\[0\] \(joint 1, iiwa_joint_1\) = NaN is not finite"),
        ([0, 2.2, 0, 0, 0, 0, 0], np.zeros(7), r"q\[1\] \(joint 2, iiwa_joint_2\) = 2.2 is outside its limits"),
        ([0, 0, 0, 0, 0, 0, -3.1], np.zeros(7), r"q\[6\] \(joint 7, iiwa_joint_7\) = -3.1 is outside its limits"),
    ],
)
def test_bad_estimate_input_raises_value_error(est, q, tau, message):
    with pytest.raises(ValueError, match=message):
        est.estimate(q, tau)


def test_estimator_still_works_after_bad_input(iiwa):
    # A rejected call leaves no trace: the calls around it give what they give without it (the history
    # included, which the second good call reads).
    _, _, tau = contact_torques(iiwa, Q0, 6)
    est, reference = contactid.Estimator(iiwa), contactid.Estimator(iiwa)
    est.estimate(Q0, tau)
    with pytest.raises(ValueError):
        est.estimate(Q0, tau[:3])
    again = est.estimate(Q0, tau)
    reference.estimate(Q0, tau)
    want = reference.estimate(Q0, tau)
    assert again.kind == want.kind
    np.testing.assert_array_equal(again.point, want.point)


def test_non_numeric_input_raises(est):
    with pytest.raises(ValueError):
        est.estimate(["a"] * 7, np.zeros(7))


# What a user passes by mistake — a column vector, None, a mask — is refused with a ValueError naming the
# argument and the shape expected, never a TypeError from the conversion nor a bool silently read as 1.0.
MISTAKES = [
    (np.zeros((7, 1)), "an array of shape \\(7, 1\\)"),
    (None, "None"),
    (np.zeros(7, dtype=bool), "a bool array"),
    ([True] * 7, "a bool array"),
]


@pytest.mark.parametrize("value, got", MISTAKES)
@pytest.mark.parametrize("argument", ["q", "tau_ext"])
def test_a_mistaken_joint_array_is_a_value_error_naming_it(est, value, got, argument):
    args = {"q": np.zeros(7), "tau_ext": np.zeros(7), argument: value}
    expected = rf"^{argument} must be a 1-D array of shape \(7,\), one value per joint; got {got}$"
    with pytest.raises(ValueError, match=expected):
        est.estimate(args["q"], args["tau_ext"])


@pytest.mark.parametrize(
    "value, got",
    [
        (np.zeros(7), "an array of shape \\(7,\\)"),
        (None, "None"),
        (np.zeros((2, 7), dtype=bool), "a bool array"),
    ],
)
@pytest.mark.parametrize("argument", ["q", "tau_ext"])
def test_a_mistaken_batch_is_a_value_error_naming_it(est, value, got, argument):
    args = {"q": np.zeros((2, 7)), "tau_ext": np.zeros((2, 7)), argument: value}
    expected = rf"^{argument} must be a 2-D array of shape \(N, 7\), one row of 7 joint values per sample; got {got}$"
    for call in (est.estimate_batch, est.time_estimates):
        with pytest.raises(ValueError, match=expected):
            call(args["q"], args["tau_ext"])


@pytest.mark.parametrize("value, got", MISTAKES)
def test_mistaken_arrays_are_refused_by_every_reader(iiwa, value, got):
    observer = contactid.MomentumObserver(iiwa, 50.0, 1e-3)
    simulator = contactid.sim.Simulator(iiwa, seed=1)
    calls = {
        "q": [
            lambda: iiwa.gravity(value),
            lambda: iiwa.link_pose(value, 3),
            lambda: observer.update(value, np.zeros(7), np.zeros(7)),
            lambda: simulator.contact(value, 5),
        ],
        "v": [lambda: iiwa.coriolis(np.zeros(7), value)],
        "tau_measured": [lambda: observer.update(np.zeros(7), np.zeros(7), value)],
        "gain": [lambda: contactid.MomentumObserver(iiwa, value, 1e-3)],
    }
    for argument, readers in calls.items():
        for call in readers:
            with pytest.raises(ValueError, match=rf"^{argument} must be .*; got {got}$"):
                call()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"method": "magic"}, "method"),
        ({"method": "Enhanced"}, "method"),
        ({"friction": -0.1}, "friction"),
        ({"friction": math.nan}, "friction"),
        ({"torque_sigma": np.ones(6)}, "torque_sigma has 6 entries"),
        ({"torque_sigma": [0.1, 0.1, 0.1, 0.0, 0.1, 0.1, 0.1]}, r"torque_sigma\[3\]"),
        ({"torque_sigma": [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, math.nan]}, r"torque_sigma\[6\]"),
    ],
)
def test_bad_estimator_settings_raise_value_error(iiwa, kwargs, message):
    with pytest.raises(ValueError, match=message):
        contactid.Estimator(iiwa, **kwargs)


def test_torque_sigma_required_without_iiwa_default():
    ur10e = load_robot("ur10e")
    assert ur10e.n_joints == 6
    with pytest.raises(ValueError, match="torque_sigma is required"):
        contactid.Estimator(ur10e)
    est = contactid.Estimator(ur10e, torque_sigma=[0.5] * 6)
    assert est.estimate(np.zeros(6), np.zeros(6)).kind == "no_contact"


def test_missing_urdf_raises_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="no_such.urdf"):
        contactid.Robot.from_urdf(tmp_path / "no_such.urdf")


def test_an_unreadable_file_raises_os_error(tmp_path):
    # A folder where a file is expected: the read fails other than by absence, an OSError naming it.
    for load in (contactid.Robot.from_urdf, contactid.NatureClassifier):
        with pytest.raises(OSError, match=str(tmp_path)) as raised:
            load(tmp_path)
        assert type(raised.value) is OSError  # not FileNotFoundError: the folder exists


def test_missing_mesh_raises_file_not_found(tmp_path):
    text = (ASSETS / "iiwa" / "iiwa14_2k.urdf").read_text()
    urdf = tmp_path / "iiwa.urdf"  # relative mesh paths now point into tmp_path, where there are none
    urdf.write_text(text)
    with pytest.raises(FileNotFoundError):
        contactid.Robot.from_urdf(urdf)


def test_malformed_urdf_raises_value_error(tmp_path):
    urdf = tmp_path / "bad.urdf"
    urdf.write_text("<robot name='x'><link name='a'/><joint")
    with pytest.raises(ValueError, match="URDF"):
        contactid.Robot.from_urdf(urdf)


def test_bad_mesh_source_and_link_names(tmp_path):
    with pytest.raises(ValueError, match="mesh_source"):
        contactid.Robot.from_urdf(URDFS["iiwa14"], mesh_source="both")
    with pytest.raises(ValueError):
        contactid.Robot.from_urdf(URDFS["iiwa14"], tip_link="no_such_link")


def test_bad_kinematics_input_raises_value_error(iiwa):
    with pytest.raises(ValueError, match="q has 3 entries"):
        iiwa.joint_frames([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="not finite"):
        iiwa.link_pose([0, 0, 0, math.nan, 0, 0, 0], 2)
    for k in (0, 8):
        with pytest.raises(ValueError, match="link index"):
            iiwa.link_pose(Q0, k)
        with pytest.raises(ValueError, match="link index"):
            iiwa.surface_face_count(k)
        with pytest.raises(ValueError, match="link index"):
            iiwa.sample_surface_point(Q0, k, 0.1, 0.1, 0.1)
    with pytest.raises(ValueError, match="p has 2 entries"):
        iiwa.point_jacobian(Q0, 3, [0.0, 0.0])
    with pytest.raises(ValueError, match="p must be finite"):
        iiwa.point_jacobian(Q0, 3, [0.0, math.inf, 0.0])
    with pytest.raises(ValueError, match=r"\[0, 1\)"):
        iiwa.sample_surface_point(Q0, 3, 0.1, 1.0, 0.1)
    with pytest.raises(ValueError, match=r"\[0, 1\)"):
        iiwa.sample_surface_point(Q0, 3, math.nan, 0.1, 0.1)
    with pytest.raises((TypeError, OverflowError)):
        iiwa.link_pose(Q0, -1)


def test_multiple_contacts_hold_the_first_and_find_the_second(iiwa):
    """Algorithm 16: a held link-7 contact, then a second one; without noise both come back exactly."""
    split = 0
    for u in [(0.2, 0.3, 0.6), (0.5, 0.5, 0.5), (0.7, 0.2, 0.4), (0.9, 0.6, 0.1), (0.1, 0.8, 0.3)]:
        point1, force1, tau1 = contact_torques(iiwa, Q0, 7, u=u, force=40.0)
        point2, force2, tau2 = contact_torques(iiwa, Q0, 6, u=u[::-1], force=60.0)
        # As published: the previous call's contact is held (with tracking, once its track has settled).
        est = contactid.Estimator(iiwa, multiple_contacts=True, tracking=False)
        assert est.multiple_contacts
        for _ in range(3):
            first = est.estimate(Q0, tau1)
        if first.held is not None or np.linalg.norm(first.point - point1) > 1e-6:
            continue
        both = est.estimate(Q0, tau1 + tau2)
        if both.held is None:
            continue  # one contact explains the sum within the Table 4.8 noise
        split += 1
        np.testing.assert_allclose(both.held.point, point1, atol=1e-9)
        np.testing.assert_allclose(both.held.force, force1, atol=1e-9)
        np.testing.assert_allclose(both.nearest_to(point2).point, point2, atol=1e-6)
        assert est.estimate(Q0, tau1).held is None
    assert split >= 1


def test_tracked_multiple_contacts_hold_the_settled_first_and_track_the_second():
    """With tracking (the default), the first is held once its track has settled and the tracker follows the
    second: ``held`` near the first, ``tracked`` near the second. (A normal force on link 7 points at axis 7,
    so some of these firsts are tracked on link 6, on their action line, and skipped.)"""
    iiwa = contactid.Robot.iiwa14_2k()
    found = 0
    for u in [(0.2, 0.3, 0.6), (0.5, 0.5, 0.5), (0.7, 0.2, 0.4), (0.9, 0.6, 0.1), (0.1, 0.8, 0.3)]:
        point1, force1, tau1 = contact_torques(iiwa, Q0, 7, u=u, force=40.0)
        point2, _, tau2 = contact_torques(iiwa, Q0, 6, u=u[::-1], force=60.0)
        est = contactid.Estimator(iiwa, multiple_contacts=True)
        for _ in range(200):
            first = est.estimate(Q0, tau1)
        if first.tracked is None or np.linalg.norm(first.tracked.point - point1) > 1e-3:
            continue
        for _ in range(200):
            both = est.estimate(Q0, tau1 + tau2)
        if both.held is None:
            continue
        np.testing.assert_allclose(both.held.point, point1, atol=1e-3)
        np.testing.assert_allclose(both.held.force, force1, atol=0.5)
        found += both.tracked is not None and np.linalg.norm(both.tracked.point - point2) < 1e-3
    assert found >= 2


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty"])
def test_broken_mesh_raises_value_error_naming_it(tmp_path, damage):
    source = ASSETS / "iiwa"
    (tmp_path / "meshes_2k").mkdir()
    for mesh in (source / "meshes_2k").iterdir():
        (tmp_path / "meshes_2k" / mesh.name).write_bytes(mesh.read_bytes())
    broken = tmp_path / "meshes_2k" / "link_5.stl"
    data = broken.read_bytes()
    broken.write_bytes({"truncated": data[: len(data) // 3], "garbage": b"\x00\xff solid?" * 40, "empty": b""}[damage])
    urdf = tmp_path / "iiwa.urdf"
    urdf.write_text((source / "iiwa14_2k.urdf").read_text())
    with pytest.raises(ValueError, match="link_5"):
        contactid.Robot.from_urdf(urdf)
