#!/usr/bin/env python3
"""Estimate one simulated contact on the iiwa and draw it: the touched link's mesh, the true point and force,
the selected estimate, and the reported candidate set (points, solution-set segments, surface faces).

Run: `python python/examples/plot_contact.py [OUT.png] [--link K] [--seed S]` (needs matplotlib).
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")  # files only: no display needed
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

import contactid


def simulate(robot: contactid.Robot, link: int, seed: int):
    """A configuration, a 100 N contact inside the μ = 0.6 cone on `link`, and its torques with Table 4.8 noise,
    from the core's simulator (`contactid.sim`)."""
    sim = contactid.sim.Simulator(robot, seed=seed)
    q = sim.random_configuration(margin=0.1)
    contact = sim.contact(q, link, force=100.0, direction="cone", friction=0.6)
    tau = sim.add_noise(sim.torques(q, contact), contactid.IIWA_TORQUE_SIGMA)
    return q, contact.point, contact.force, tau


def plot(robot, q, link, point, force, estimate, path):
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    triangles = robot.surface_triangles(q, link)
    ax.add_collection3d(Poly3DCollection(triangles, facecolor="0.85", edgecolor="0.6", linewidth=0.2, alpha=0.35))
    scale = 0.1 / 100.0  # 10 cm per 100 N
    ax.quiver(*(point - force * scale), *(force * scale), color="tab:red", label="true force")
    ax.scatter(*point, color="tab:red", s=40, label="true point")
    # The members on the drawn link (the set may also hold members on other links of the k-range).
    members = [c for c in estimate.candidates if c.link == link]
    points = np.array([c.point for c in members if c.shape == "point"])
    if len(points):
        ax.scatter(*points.T, color="tab:blue", s=12, label="candidate points")
    segments = [c.points for c in members if c.shape == "segment"]
    if segments:
        ax.add_collection3d(Line3DCollection(segments, color="tab:green", linewidth=3, label="solution-set segments"))
    faces = [c.points for c in members if c.shape == "face"]
    if faces:
        ax.add_collection3d(Poly3DCollection(faces, facecolor="tab:green", alpha=0.5, label="surface region"))
    if estimate.point is not None:
        ax.scatter(*estimate.point, color="tab:orange", marker="*", s=160, label="selected")
        ax.quiver(
            *(estimate.point - estimate.force * scale), *(estimate.force * scale), color="tab:orange", label="estimated force"
        )
    lo, hi = triangles.reshape(-1, 3).min(axis=0), triangles.reshape(-1, 3).max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2 + 0.05
    ax.set(xlim=(centre[0] - half, centre[0] + half), ylim=(centre[1] - half, centre[1] + half))
    ax.set(zlim=(centre[2] - half, centre[2] + half), xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    error = "" if estimate.point is None else f", selected |Δp| = {1e3 * np.linalg.norm(estimate.point - point):.1f} mm"
    ax.set_title(f"link {link}: {estimate.kind}, {len(members)} of {len(estimate)} candidates on it{error}")
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default="contact.png")
    parser.add_argument("--link", type=int, default=6)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    robot = contactid.Robot.iiwa14_2k()
    q, point, force, tau = simulate(robot, args.link, args.seed)
    estimate = contactid.Estimator(robot, history=0).estimate(q, tau)
    plot(robot, q, args.link, point, force, estimate, args.out)
    print(f"{args.out}: {estimate}")
    return args.out


if __name__ == "__main__":
    main()
