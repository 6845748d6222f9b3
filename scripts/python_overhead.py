#!/usr/bin/env python3
"""What the Python binding adds to the Rust estimator, and what `estimate_batch` gains on all cores.

Non-singular cases: contacts of 100 N inside the μ = 0.6 cone on iiwa links 6–7 (2k mesh), Table 4.8 noise,
kept where the estimate is a unique point. Per call, in one process and one run:

- Rust: `Estimator.time_estimates`, the core's `estimate` timed inside Rust;
- Python: `Estimator.estimate` timed around the call from Python (argument conversion, GIL release, the
  result snapshot), and the same plus reading `.point` and `.force`;
- batch: `estimate_batch(Q, TAU)` (independent rows, rayon on every core) against the serial Rust time;
- series: `estimate_batch(Q, TAU, independent=False)` on a time series of held contacts with quiet gaps
  between them (`contact_series`), against one pass of the same estimator in order (`time_estimates`,
  which is what the series batch ran before it was cut into pieces on all cores).

Run: `python scripts/python_overhead.py [CASES [SERIES_CONTACTS]]` (after `pip install .`). Prints a
Markdown table.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

import contactid


def non_singular_cases(robot: contactid.Robot, count: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    est = contactid.Estimator(robot, history=0)
    limits = robot.joint_limits
    sigma = np.array(contactid.IIWA_TORQUE_SIGMA)
    q_rows, tau_rows = [], []
    while len(q_rows) < count:
        q = rng.uniform(limits[:, 0] + 0.05, limits[:, 1] - 0.05)
        k = 6 + len(q_rows) % 2
        point, inward = robot.sample_surface_point(q, k, *rng.uniform(0, 1, 3))
        tangent = np.cross(inward, rng.normal(size=3))
        tangent /= np.linalg.norm(tangent)
        direction = inward + rng.uniform(0.0, 0.6) * tangent
        force = 100.0 * direction / np.linalg.norm(direction)
        tau = robot.point_jacobian(q, k, point).T @ force + rng.normal(0.0, sigma)
        if est.estimate(q, tau).kind == "unique":
            q_rows.append(q)
            tau_rows.append(tau)
    return np.array(q_rows), np.array(tau_rows)


def contact_series(robot: contactid.Robot, contacts: int, rows: int = 1000, gap: int = 30, seed: int = 4):
    """(Q, TAU) of a 1 kHz time series: `contacts` touches of `rows` samples each, 80 N along the inward normal at
    a point held fixed on one of links 3–7 while the arm drifts, Table 4.8 noise, with `gap` samples without
    any torque after each (where the series may be cut)."""
    rng = np.random.default_rng(seed)
    sigma = np.array(contactid.IIWA_TORQUE_SIGMA)
    q_rows, tau_rows = [], []
    for c in range(contacts):
        q0 = rng.uniform(robot.joint_limits[:, 0] + 0.3, robot.joint_limits[:, 1] - 0.3)
        q = q0 + np.cumsum(rng.normal(0.0, 0.002, (rows, 7)), axis=0)
        k, u = 3 + c % 5, rng.uniform(0, 1, 3)
        for row in q:
            point, inward = robot.sample_surface_point(row, k, *u)
            q_rows.append(row)
            tau_rows.append(robot.point_jacobian(row, k, point).T @ (80.0 * inward) + rng.normal(0.0, sigma))
        q_rows.extend([q[-1]] * gap)
        tau_rows.extend([np.zeros(7)] * gap)
    return np.array(q_rows), np.array(tau_rows)


def measure(count: int, series_contacts: int = 12) -> dict[str, float]:
    robot = contactid.Robot.iiwa14_2k()
    q, tau = non_singular_cases(robot, count)
    # Unrelated rows: neither history nor a track links them, as in estimate_batch.
    est = contactid.Estimator(robot, history=0, tracking=False)
    est.time_estimates(q, tau)  # warm-up: caches, branch predictors
    rust = np.median(est.time_estimates(q, tau))
    call, read = [], []
    for a, b in zip(q, tau):
        start = time.perf_counter_ns()
        est.estimate(a, b)
        call.append(time.perf_counter_ns() - start)
    for a, b in zip(q, tau):
        start = time.perf_counter_ns()
        e = est.estimate(a, b)
        e.point, e.force
        read.append(time.perf_counter_ns() - start)
    serial = est.time_estimates(q, tau).sum()
    start = time.perf_counter()
    est.estimate_batch(q, tau)
    batch = time.perf_counter() - start
    series_q, series_tau = contact_series(robot, series_contacts)
    one_pass = contactid.Estimator(robot).time_estimates(series_q, series_tau).sum()
    start = time.perf_counter()
    contactid.Estimator(robot).estimate_batch(series_q, series_tau, independent=False)
    series = time.perf_counter() - start
    return {
        "cases": float(len(q)),
        "rust_us": 1e6 * rust,
        "python_us": 1e-3 * float(np.median(call)),
        "python_read_us": 1e-3 * float(np.median(read)),
        "serial_rows_per_s": len(q) / serial,
        "batch_rows_per_s": len(q) / batch,
        "series_rows": float(len(series_q)),
        "one_pass_rows_per_s": len(series_q) / one_pass,
        "series_rows_per_s": len(series_q) / series,
    }


def main() -> None:
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    contacts = int(sys.argv[2]) if len(sys.argv) > 2 else 12
    m = measure(count, contacts)
    print(f"{int(m['cases'])} non-singular cases (iiwa links 6–7, 2k mesh, Table 4.8 noise), {os.cpu_count()} cores\n")
    print("| figure | value |")
    print("|---|---|")
    print(f"| Rust `estimate`, median per call | {m['rust_us']:.2f} µs |")
    print(f"| Python `estimate`, median per call | {m['python_us']:.2f} µs (+{m['python_us'] - m['rust_us']:.2f} µs) |")
    print(
        f"| Python `estimate` + `.point`, `.force` | {m['python_read_us']:.2f} µs "
        f"(+{m['python_read_us'] - m['rust_us']:.2f} µs) |"
    )
    print(f"| serial Rust throughput | {m['serial_rows_per_s']:.0f} rows/s |")
    print(
        f"| `estimate_batch` throughput | {m['batch_rows_per_s']:.0f} rows/s "
        f"({m['batch_rows_per_s'] / m['serial_rows_per_s']:.2f}×) |"
    )
    print(f"| time series ({int(m['series_rows'])} rows), one pass in Rust | {m['one_pass_rows_per_s']:.0f} rows/s |")
    print(
        f"| `estimate_batch(independent=False)` on it | {m['series_rows_per_s']:.0f} rows/s "
        f"({m['series_rows_per_s'] / m['one_pass_rows_per_s']:.2f}×) |"
    )


if __name__ == "__main__":
    main()
