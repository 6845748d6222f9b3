"""Wall time of many logs: `contactid estimate` over the files against `contactid.fleet.estimate_logs` on a
local Ray, on the same CPUs, in one run (README "Many logs").

    python benches/fleet_wall_time.py            # 20 simulated logs of 60 s, on 1 and on 2 CPUs

Each configuration runs pinned to its CPUs (the process affinity, which the CLI, Ray's processes and its
workers inherit; the CLI's rayon pool sizes itself from it), so that "1 CPU" holds for Ray's own processes
too. Ray's start-up is timed apart from the run: it is paid once per cluster, not per log. Every Ray output
is checked byte-equal to the CLI's, so the contactid binary and the contactid package must be one build.
Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import ray

from contactid.fleet import estimate_logs

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--logs", type=int, default=20)
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of each simulated log")
    parser.add_argument("--cpus", type=int, nargs="+", default=[1, 2])
    parser.add_argument(
        "--contactid",
        type=Path,
        default=Path(os.environ.get("CONTACTID_BIN", ROOT / "target" / "release" / "contactid")),
        help="the contactid binary (default: $CONTACTID_BIN, else target/release/contactid)",
    )
    args = parser.parse_args()
    available = sorted(os.sched_getaffinity(0))
    if max(args.cpus) > len(available):
        sys.exit(f"--cpus {max(args.cpus)}: this machine gives {len(available)}")

    with tempfile.TemporaryDirectory(prefix="fleet-bench-") as work:
        work = Path(work)
        # Ray's token authentication, with the token in this run's folder rather than ~/.ray.
        token = work / "auth_token"
        token.write_text(secrets.token_hex(32))
        os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)
        logs = simulate(args.contactid, work / "logs", args.logs, args.duration)
        rows = []
        for cpus in args.cpus:
            os.sched_setaffinity(0, available[:cpus])
            cli = time_cli(args.contactid, logs, work / "cli", cpus)
            startup, fleet = time_fleet(logs, work / "ray", cpus, work / "ray-session")
            check_equal(work / "cli", work / "ray", logs, cpus)
            shutil.rmtree(work / "cli")
            shutil.rmtree(work / "ray")
            rows.append((cpus, cli, fleet, startup))
        os.sched_setaffinity(0, available)

    print(f"\n{args.logs} simulated logs of {args.duration:g} s (`contactid simulate --duration {args.duration:g}`)\n")
    print("| CPUs | `contactid estimate` [s] | `estimate_logs` on Ray [s] | Ray start-up [s] | Ray's overhead per log |")
    print("|---:|---:|---:|---:|---:|")
    for cpus, cli, fleet, startup in rows:
        per_log = (fleet - cli) / args.logs
        print(
            f"| {cpus} | {cli:.1f} | {fleet:.1f} | {startup:.1f} "
            f"| {per_log:+.2f} s ({100 * (fleet - cli) / cli:+.1f} % of the CLI's) |"
        )


def simulate(contactid: Path, folder: Path, count: int, duration: float) -> list[Path]:
    folder.mkdir()
    logs = [folder / f"log-{seed:02}.mcap" for seed in range(1, count + 1)]
    for seed, log in enumerate(logs, 1):
        command = [contactid, "simulate", "--duration", str(duration), "--seed", str(seed), "-o", log, "--quiet"]
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return logs


def time_cli(contactid: Path, logs: list[Path], output: Path, cpus: int) -> float:
    """`contactid estimate` over every log, its rayon pool of `cpus` threads."""
    env = dict(os.environ, RAYON_NUM_THREADS=str(cpus))
    start = time.perf_counter()
    subprocess.run([contactid, "estimate", *logs, "-o", output, "--quiet"], check=True, env=env)
    return time.perf_counter() - start


def time_fleet(logs: list[Path], output: Path, cpus: int, session: Path) -> tuple[float, float]:
    """A local Ray of `cpus` CPUs started, then `estimate_logs` over every log on it: both wall times."""
    start = time.perf_counter()
    ray.init(num_cpus=cpus, include_dashboard=False, _temp_dir=str(session), logging_level="error")
    started = time.perf_counter()
    try:
        estimate_logs(logs, output, progress=False)
    finally:
        finished = time.perf_counter()
        ray.shutdown()
    return started - start, finished - started


def check_equal(cli: Path, fleet: Path, logs: list[Path], cpus: int) -> None:
    for log in logs:
        name = f"{log.stem}.contact.mcap"
        if (cli / name).read_bytes() != (fleet / name).read_bytes():
            sys.exit(
                f"{name}: the Ray output on {cpus} CPU(s) differs from the CLI's "
                "(are the contactid binary and the contactid package one build?)"
            )


if __name__ == "__main__":
    main()
