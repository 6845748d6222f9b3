#!/usr/bin/env python3
"""What the Python binding adds to the Rust estimator, and what `estimate_batch` gains on all cores.

Non-singular cases: contacts of 100 N inside the μ = 0.6 cone on iiwa links 6–7 (2k mesh), Table 4.8 noise,
kept where the estimate is a unique point. Per call, in one process and one run:

- Rust: `Estimator.time_estimates`, the core's `estimate` timed inside Rust;
- Python: `Estimator.estimate` timed around the call from Python (argument conversion, GIL release, the
  result snapshot), and the same plus reading `.point` and `.force`;
- batch: `estimate_batch(Q, TAU)` (independent rows, rayon on every core) against the serial Rust time.

Run: `python scripts/python_overhead.py [CASES]` (after `pip install .`). Prints a Markdown table.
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


def measure(count: int) -> dict[str, float]:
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
    return {
        "cases": float(len(q)),
        "rust_us": 1e6 * rust,
        "python_us": 1e-3 * float(np.median(call)),
        "python_read_us": 1e-3 * float(np.median(read)),
        "serial_rows_per_s": len(q) / serial,
        "batch_rows_per_s": len(q) / batch,
    }


def main() -> None:
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    m = measure(count)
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


if __name__ == "__main__":
    main()
