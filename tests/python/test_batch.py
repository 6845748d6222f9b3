"""`Estimator.estimate_batch` against a loop of `estimate`, concurrent use from threads, and memory over many calls."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import contactid
from support import random_configuration

IIWA_SIGMA = np.array(contactid.IIWA_TORQUE_SIGMA)


def noisy_cases(robot: contactid.Robot, count: int, seed: int, links=(3, 4, 5, 6, 7)):
    """(Q, TAU): contacts of 100 N along the inward normal on the given links, with Table 4.8 noise."""
    rng = np.random.default_rng(seed)
    q_rows, tau_rows = [], []
    for i in range(count):
        q = random_configuration(robot, rng, margin=0.05)
        k = links[i % len(links)]
        point, inward = robot.sample_surface_point(q, k, *rng.uniform(0, 1, 3))
        tau = robot.point_jacobian(q, k, point).T @ (100.0 * inward)
        q_rows.append(q)
        tau_rows.append(tau + rng.normal(0.0, IIWA_SIGMA))
    return np.array(q_rows), np.array(tau_rows)


def assert_rows_equal(batch: dict, estimates: list) -> None:
    assert set(batch) == {
        "point",
        "force",
        "link",
        "kind",
        "n_candidates",
        "probability",
        "tracked_point",
        "tracked_force",
        "tracked_link",
        "tracked_probability",
    }
    n = len(estimates)
    assert batch["point"].shape == (n, 3) and batch["force"].shape == (n, 3)
    assert batch["link"].shape == (n,) and batch["link"].dtype == np.int64
    assert batch["kind"].shape == (n,) and batch["n_candidates"].dtype == np.int64
    for i, e in enumerate(estimates):
        assert batch["kind"][i] == e.kind, i
        assert batch["n_candidates"][i] == len(e), i
        want = np.nan if e.selected is None else e.selected.probability
        np.testing.assert_equal(batch["probability"][i], want)
        if e.tracked is None:
            assert batch["tracked_link"][i] == 0 and np.isnan(batch["tracked_point"][i]).all(), i
        else:
            assert batch["tracked_link"][i] == e.tracked.link, i
            np.testing.assert_array_equal(batch["tracked_point"][i], e.tracked.point)
            np.testing.assert_array_equal(batch["tracked_force"][i], e.tracked.force)
            np.testing.assert_equal(batch["tracked_probability"][i], e.tracked.probability)
        if e.point is None:
            assert batch["link"][i] == 0 and np.isnan(batch["point"][i]).all() and np.isnan(batch["force"][i]).all()
        else:
            assert batch["link"][i] == e.link, i
            np.testing.assert_array_equal(batch["point"][i], e.point)
            np.testing.assert_array_equal(batch["force"][i], e.force)


def test_independent_batch_equals_a_loop_without_history(iiwa):
    q, tau = noisy_cases(iiwa, 300, seed=5)
    est = contactid.Estimator(iiwa)  # history on: the independent batch must ignore it
    batch = est.estimate_batch(q, tau)
    loop = contactid.Estimator(iiwa, history=0)
    estimates = []
    for a, b in zip(q, tau):
        loop.reset()  # each row its own contact, its own track
        estimates.append(loop.estimate(a, b))
    assert_rows_equal(batch, estimates)
    assert len({str(k) for k in batch["kind"]}) > 1, "the cases should reach several kinds of answer"


def test_sequential_batch_equals_a_loop_with_history(iiwa):
    # A held contact on link 6 while the arm moves a little: history links the samples.
    rng = np.random.default_rng(2)
    q0 = random_configuration(iiwa, rng, margin=0.3)
    q = q0 + np.cumsum(rng.normal(0.0, 0.002, (200, 7)), axis=0)
    u = (0.3, 0.6, 0.5)
    tau = []
    for row in q:
        point, inward = iiwa.sample_surface_point(row, 6, *u)
        tau.append(iiwa.point_jacobian(row, 6, point).T @ (80.0 * inward) + rng.normal(0.0, IIWA_SIGMA))
    tau = np.array(tau)
    batch = contactid.Estimator(iiwa).estimate_batch(q, tau, independent=False)
    loop = contactid.Estimator(iiwa)
    assert_rows_equal(batch, [loop.estimate(a, b) for a, b in zip(q, tau)])


def overhead_script():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scripts" / "python_overhead.py"
    spec = importlib.util.spec_from_file_location("python_overhead", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_long_series_on_all_cores_equals_one_pass(iiwa):
    # Five held contacts with quiet gaps, 5150 rows: the core cuts the series where no contact is felt into
    # pieces of at least 2048 rows and estimates them in parallel; every row, and the estimator after the
    # series (carried in from a call before it, left as one pass leaves it), must be what one pass gives.
    q, tau = overhead_script().contact_series(iiwa, 5, rows=1000, gap=30)
    end = len(q) - 30 - 500  # the series ends in the middle of the last contact
    parallel, one_pass = contactid.Estimator(iiwa), contactid.Estimator(iiwa)
    for est in (parallel, one_pass):
        est.estimate(q[0], tau[0])
    batch = parallel.estimate_batch(q[1:end], tau[1:end], independent=False)
    assert_rows_equal(batch, [one_pass.estimate(a, b) for a, b in zip(q[1:end], tau[1:end])])
    assert (batch["tracked_link"] > 0).mean() > 0.6  # mostly tracked contacts, not quiet rows
    after, want = parallel.estimate(q[end], tau[end]), one_pass.estimate(q[end], tau[end])
    assert want.tracked is not None and want.tracked.age > 100
    np.testing.assert_array_equal(after.tracked.point, want.tracked.point)
    assert after.tracked.age == want.tracked.age


def test_batch_rejects_bad_shapes_and_names_the_bad_row(iiwa):
    est = contactid.Estimator(iiwa)
    q, tau = noisy_cases(iiwa, 10, seed=1)
    with pytest.raises(ValueError, match=r"\(N, 7\)"):
        est.estimate_batch(q[:, :6], tau)
    with pytest.raises(ValueError, match="rows"):
        est.estimate_batch(q, tau[:9])
    tau[4, 2] = np.nan
    for independent in (True, False):
        with pytest.raises(ValueError, match="row 4"):
            est.estimate_batch(q, tau, independent=independent)
    q[4, 2], tau[4, 2] = 10.0, 0.0  # outside the joint limits
    with pytest.raises(ValueError, match="row 4.*limit"):
        est.estimate_batch(q, tau)
    with pytest.raises(ValueError, match="row 4.*limit"):
        est.time_estimates(q, tau)


def test_threads_sharing_one_estimator_and_with_their_own_get_the_serial_answers(iiwa):
    q, tau = noisy_cases(iiwa, 60, seed=9)
    # Unrelated rows: neither history nor a track may link them.
    shared = contactid.Estimator(iiwa, history=0, tracking=False)
    expected = [shared.estimate(a, b) for a, b in zip(q, tau)]
    errors: list[BaseException] = []

    def worker(own: bool):
        try:
            est = contactid.Estimator(iiwa, history=0, tracking=False) if own else shared
            for _ in range(3):
                for row, (a, b) in enumerate(zip(q, tau)):
                    got, want = est.estimate(a, b), expected[row]
                    assert got.kind == want.kind and len(got) == len(want)
                    if want.point is not None:
                        np.testing.assert_array_equal(got.point, want.point)
                assert_rows_equal(est.estimate_batch(q, tau), expected)
        except BaseException as e:  # noqa: BLE001 — re-raised in the main thread
            errors.append(e)

    threads = [threading.Thread(target=worker, args=(i % 2 == 0,)) for i in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors[0]


def resident_kib() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    pytest.skip("no /proc/self/status")


def test_no_memory_growth_over_many_calls(iiwa):
    # Link-7 contacts: their calls are the cheapest of the enhanced method's, yet return every kind of
    # result object (candidates, set members with their probabilities), which is what a leak would keep.
    q, tau = noisy_cases(iiwa, 100, seed=4, links=(7,))
    est = contactid.Estimator(iiwa)
    for a, b in zip(q, tau):  # warm-up: allocator pools, lazily created objects
        est.estimate(a, b).candidates
    before = resident_kib()
    calls = 25_000
    for i in range(calls):
        e = est.estimate(q[i % 100], tau[i % 100])
        e.candidates, e.point, e.kind
    grown = resident_kib() - before
    # 2.5·10⁴ results of ~1 KB each would be ~25 MB if any were kept; 4 MiB catches any leak of 170 bytes a
    # call or more.
    assert grown < 4 * 1024, f"resident memory grew by {grown} KiB over {calls} calls"


def test_time_estimates_measures_each_call(iiwa):
    q, tau = noisy_cases(iiwa, 20, seed=8, links=(6, 7))
    seconds = contactid.Estimator(iiwa, history=0).time_estimates(q, tau)
    assert seconds.shape == (20,) and seconds.dtype == np.float64
    assert np.all(seconds > 0.0) and np.all(seconds < 0.1)


def test_overhead_script_measures_both_sides():
    # 200 cases: with 40 a busy second core once flipped the comparison below.
    m = overhead_script().measure(200, series_contacts=2)
    assert m["cases"] == 200
    # The Python call contains the Rust one.
    assert m["python_us"] > 0.8 * m["rust_us"] > 0.0
    assert m["serial_rows_per_s"] > 0.0 and m["batch_rows_per_s"] > 0.0
