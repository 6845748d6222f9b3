"""`contactid.fleet` on a real Ray cluster of two nodes on this machine — a head and a second node, each its
own `ray start` with one CPU, so that logs are estimated by workers of two raylets — against `contactid
estimate` on the same logs: the outputs byte for byte, the episode table row for row, the same through a
Ray Client (`ray://`) address, a damaged log among good ones, and a worker killed in the middle of a run."""

from __future__ import annotations

import csv
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

from support import ROOT, contactid_binary


def import_fleet_dependencies():
    """Ray and pyarrow (and fsspec), or a skip where one is not installed. CI (CI set) must have them: there a
    missing one fails (fsspec when contactid.fleet imports it)."""
    if os.environ.get("CI"):
        import pyarrow
        import ray

        return ray, pyarrow
    reason = "contactid.fleet needs Ray, pyarrow and fsspec: pip install 'contactid[fleet]'"
    pytest.importorskip("fsspec", reason=reason)
    return pytest.importorskip("ray", reason=reason), pytest.importorskip("pyarrow", reason=reason)


ray, pa = import_fleet_dependencies()
import pyarrow.parquet as pq  # noqa: E402

from contactid import fleet  # noqa: E402

# One cluster for the module: under pytest-xdist (--dist loadgroup) its tests share a worker.
pytestmark = pytest.mark.xdist_group("ray-cluster")

# Long enough that a log's task outlasts several of the killing test's 0.1 s polls of the running workers: a
# 4 s log estimated in 0.12 s, and a node whose only task ended between two polls was once not seen at all.
LOG_SECONDS = 12
LOGS = 4
CLIENT_SERVER_ATTEMPTS = 3
# What Ray's proxy answers when the client server of a connection did not start (see the test that retries).
RAY_CLIENT_SERVER_FAILURES = ("Starting Ray client server failed", "in start_specific_server")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """Two `ray start --block` processes, each in its own session so that ending it ends exactly the Ray
    processes it started (GCS, raylet, agents, workers)."""

    def __init__(self):
        # Ray's sockets live under its temporary folder, and a socket's path has at most 107 bytes: pytest's
        # folders (deeper under pytest-xdist) are too long for it.
        self.root = Path(tempfile.mkdtemp(prefix="contactid-ray-", dir="/tmp"))
        root = self.root
        self.address = f"127.0.0.1:{free_port()}"
        # The head also serves Ray Client (`ray://`), the way a laptop reaches a remote cluster.
        self.client_address = f"ray://127.0.0.1:{free_port()}"
        token = root / "auth_token"
        token.write_text(secrets.token_hex(32))
        # Token authentication is Ray's default; the token stays in this test's folder, not ~/.ray. No
        # drain on shutdown: nothing outlives the test.
        self.env = dict(os.environ, RAY_AUTH_TOKEN_PATH=str(token), RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S="0")
        ray_cli = Path(sys.executable).with_name("ray")
        common = ["--block", "--num-cpus", "1", "--disable-usage-stats", "--dashboard-agent-listen-port"]
        self.nodes = [
            self.start(
                [ray_cli, "start", "--head", "--port", self.address.split(":")[1], "--temp-dir", root / "ray"]
                + ["--include-dashboard", "false", "--dashboard-port", str(free_port())]
                + ["--ray-client-server-port", self.client_address.rsplit(":", 1)[1]]
                + common
                + [str(free_port())],
                "head",
            )
        ]
        self.nodes.append(self.start([ray_cli, "start", "--address", self.address, *common, str(free_port())], "node"))

    def start(self, command: list, name: str) -> subprocess.Popen:
        log = open(self.root / f"{name}.log", "w")
        return subprocess.Popen(
            [str(c) for c in command], env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )

    def wait_for_both_nodes(self, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while True:
            for node in self.nodes:
                assert node.poll() is None, f"ray start exited with {node.returncode}: {self.logs()}"
            try:
                probe = subprocess.run(
                    [sys.executable, "-c", WAIT_FOR_NODES, self.address],
                    env=self.env,
                    capture_output=True,
                    text=True,
                    timeout=15,
                )
                if probe.returncode == 0:
                    return
                failure = probe.stderr
            except subprocess.TimeoutExpired:
                failure = "the probe hung"
            assert time.monotonic() < deadline, f"two Ray nodes not up in {timeout} s: {failure}\n{self.logs()}"
            time.sleep(0.5)

    def logs(self) -> str:
        return "".join((self.root / f"{name}.log").read_text()[-2000:] for name in ("head", "node"))

    def client_server_errors(self) -> str:
        """The end of each Ray Client server's stderr on the head: why a `ray://` connection failed."""
        logs = sorted((self.root / "ray").glob("session_*/logs/ray_client_server*.err"))
        return "".join(f"{log.name}:\n{log.read_text()[-1500:]}\n" for log in logs)

    def processes(self) -> dict[int, tuple[int, bytes]]:
        """The live processes of the two sessions, by pid: the session (the `ray start` of its node) and the
        command line (a worker's is its title, `ray::TASK` while it runs one)."""
        sessions = {node.pid for node in self.nodes}
        found = {}
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                cmdline = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            state, session = fields[0], int(fields[3])
            if session in sessions and state != "Z":
                found[int(entry.name)] = (session, cmdline)
        return found

    def workers_running(self, task: str) -> dict[int, int]:
        """The workers running the task `task` now, by pid, with the session of their node."""
        title = f"ray::{task}".encode()
        return {pid: session for pid, (session, cmdline) in self.processes().items() if cmdline.startswith(title)}

    def stop(self) -> None:
        """Ends the second node, then the head, each `ray start` ending the processes it started; kills what
        of their sessions is left, and checks that nothing is."""
        for node in reversed(self.nodes):
            node.terminate()
            try:
                node.wait(30)
            except subprocess.TimeoutExpired:
                node.kill()
                node.wait()
        deadline = time.monotonic() + 10
        while left := self.processes():
            for pid in left:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            assert time.monotonic() < deadline, f"Ray processes outlive the cluster: {left}"
            time.sleep(0.2)
        shutil.rmtree(self.root)


WAIT_FOR_NODES = """
import sys, ray
ray.init(address=sys.argv[1], logging_level="error")
alive = [n for n in ray.nodes() if n["Alive"]]
sys.exit(0 if len(alive) == 2 else 1)
"""


@pytest.fixture(scope="module")
def cluster():
    if not sys.platform.startswith("linux"):
        pytest.skip("the cluster's workers are found through /proc")
    cluster = Cluster()
    try:
        cluster.wait_for_both_nodes()
        with pytest.MonkeyPatch.context() as patch:
            patch.setenv("RAY_AUTH_TOKEN_PATH", cluster.env["RAY_AUTH_TOKEN_PATH"])
            yield cluster
    finally:
        cluster.stop()


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> list[Path]:
    """Short simulated logs, each with its own contacts."""
    folder = tmp_path_factory.mktemp("logs")
    logs = [folder / f"shift-{seed}.mcap" for seed in range(1, LOGS + 1)]
    for seed, log in enumerate(logs, 1):
        contactid(["simulate", "--duration", str(LOG_SECONDS), "--seed", str(seed), "-o", log, "--quiet"])
    return logs


def contactid(arguments: list, check: bool = True) -> subprocess.CompletedProcess:
    run = subprocess.run([contactid_binary(), *map(str, arguments)], capture_output=True, text=True)
    if check:
        assert run.returncode == 0, run.stderr
    return run


@pytest.fixture(scope="module")
def cli_estimates(simulated, tmp_path_factory) -> tuple[Path, list[dict]]:
    """The simulated logs estimated by `contactid estimate`: its output folder and its --summary rows."""
    folder = tmp_path_factory.mktemp("cli")
    return folder, estimate_with_the_cli(simulated, folder)


def estimate_with_the_cli(logs: list, folder: Path) -> list[dict]:
    """`contactid estimate` over `logs` into `folder`: the rows of its --summary (the run fails when a log
    is damaged, and still writes every output and the summary)."""
    summary = folder / "episodes.csv"
    contactid(["estimate", *logs, "-o", folder, "--summary", summary, "--quiet"], check=False)
    with open(summary, newline="") as f:
        return list(csv.DictReader(f))


def as_summary_rows(table: pa.Table) -> list[dict]:
    """The episode rows of `table` written as `contactid estimate --summary` writes them."""

    def fixed(digits):
        return lambda v: "" if v is None else f"{v:.{digits}f}"

    def plain(v):
        return "" if v is None else str(v)

    formats = {"start_s": fixed(3), "end_s": fixed(3), "peak_force_n": fixed(1), "median_error_mm": fixed(1)}
    return [
        {"file": row["log"], **{c: formats.get(c, plain)(row[c]) for c in fleet.EPISODE_COLUMNS}}
        for row in table.to_pylist()
        if row["error"] is None
    ]


def assert_same_outputs(fleet_dir: Path, cli_dir: Path, stems: list[str]) -> None:
    """`fleet_dir` holds exactly one output per stem and the table, each output byte-equal to the CLI's."""
    expected = sorted([f"{stem}.contact.mcap" for stem in stems] + [fleet.EPISODES_FILE])
    assert sorted(p.name for p in fleet_dir.iterdir()) == expected
    for stem in stems:
        name = f"{stem}.contact.mcap"
        assert (fleet_dir / name).read_bytes() == (cli_dir / name).read_bytes(), name


def test_outputs_and_table_equal_the_cli_on_two_nodes(cluster, simulated, cli_estimates, tmp_path):
    cli_dir, cli = cli_estimates
    assert len(cli) >= LOGS, "every simulated log should hold an episode"
    # One log as a URL: read into memory by its task and estimated from the bytes.
    inputs = [str(simulated[0].parent / "shift-[2-9].mcap"), simulated[0].as_uri()]
    table = fleet.estimate_logs(inputs, tmp_path / "fleet", address=cluster.address, progress=False)

    assert_same_outputs(tmp_path / "fleet", cli_dir, [log.stem for log in simulated])
    assert table.schema == fleet.SCHEMA
    assert pq.read_table(tmp_path / "fleet" / fleet.EPISODES_FILE).equals(table)
    url_as_path = {simulated[0].as_uri(): str(simulated[0])}
    rows = [{**row, "file": url_as_path.get(row["file"], row["file"])} for row in as_summary_rows(table)]
    assert sorted(rows, key=lambda r: r["file"]) == sorted(cli, key=lambda r: r["file"])


def test_a_ray_client_address_gives_the_same_outputs(cluster, simulated, cli_estimates, tmp_path):
    """`address="ray://…"`: the call connects as a Ray Client (the README's way to a remote cluster), and its
    tasks, run by the cluster's workers, write the same outputs."""
    cli_dir, cli = cli_estimates
    logs = simulated[:2]
    for attempt in range(1, CLIENT_SERVER_ATTEMPTS + 1):
        try:
            table = fleet.estimate_logs(logs, tmp_path / "fleet", address=cluster.client_address, progress=False)
            break
        except ConnectionAbortedError as e:
            # The head's proxy starts a Ray Client server process per connection; where that process fails to
            # start (Ray's own failure, before any of contactid runs: the server's start failed, or the proxy
            # met a zombie process while it looked for the server's, psutil.ZombieProcess inside Ray's
            # `start_specific_server`), the connection is tried again, and in the end the test is skipped with
            # that process's stderr, shown by pytest -rs.
            if not any(ray_failure in str(e) for ray_failure in RAY_CLIENT_SERVER_FAILURES):
                raise
            if attempt == CLIENT_SERVER_ATTEMPTS:
                pytest.skip(f"Ray's client server did not start in {attempt} tries:\n{cluster.client_server_errors()}")

    assert_same_outputs(tmp_path / "fleet", cli_dir, [log.stem for log in logs])
    stems = {str(log) for log in logs}
    assert as_summary_rows(table) == [row for row in cli if row["file"] in stems]


def test_a_failed_ray_client_connection_leaves_nothing_behind(cluster, simulated, cli_estimates, tmp_path):
    """A `ray://` address where no Ray Client server listens raises, writes nothing, and leaves the process
    as it was: Ray is not left in client mode, so the next call in that process reaches the cluster. Run in
    a process of its own, whose Ray Client gives up a connection after 3 × 1 s instead of 5 + 10 + 15 s."""
    cli_dir, cli = cli_estimates
    unreachable = f"ray://127.0.0.1:{free_port()}"
    env = dict(os.environ, RAY_CLIENT_INITIAL_CONNECTION_TIMEOUT_S="1", RAY_CLIENT_MAX_CONNECTION_TIMEOUT_S="1")
    run = subprocess.run(
        [sys.executable, "-c", CONNECT_AFTER_A_FAILED_CONNECTION, simulated[0], tmp_path, unreachable, cluster.address],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert "ConnectionError: ray client connection timeout" in run.stdout
    assert not (tmp_path / "refused").exists()
    assert_same_outputs(tmp_path / "fleet", cli_dir, [simulated[0].stem])


CONNECT_AFTER_A_FAILED_CONNECTION = """
import sys
from pathlib import Path
from contactid import fleet
log, out, unreachable, address = sys.argv[1:]
try:
    fleet.estimate_logs([log], Path(out) / "refused", address=unreachable, progress=False)
    sys.exit("no error from an address where nothing listens")
except ConnectionError as e:
    print(f"ConnectionError: {e}")
fleet.estimate_logs([log], Path(out) / "fleet", address=address, progress=False)
"""


def test_a_damaged_log_gives_an_error_row_and_every_other_output(cluster, simulated, tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    good = simulated[:2]
    truncated = logs / "truncated.mcap"
    truncated.write_bytes(good[0].read_bytes()[: good[0].stat().st_size // 2])
    garbage = logs / "garbage.mcap"
    garbage.write_bytes(os.urandom(4096))
    cli = estimate_with_the_cli([*good, truncated], tmp_path / "cli")

    # Through the module's command line, as `contactid fleet` runs it.
    out = tmp_path / "fleet"
    run = subprocess.run(
        [sys.executable, "-m", "contactid.fleet", *good, truncated, garbage, "-o", out]
        + ["--ray-address", cluster.address, "--quiet"],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 1, run.stderr
    table = pq.read_table(out / fleet.EPISODES_FILE)

    assert_same_outputs(out, tmp_path / "cli", [log.stem for log in [*good, truncated]])
    assert as_summary_rows(table) == cli
    errors = {row["log"]: row for row in table.to_pylist() if row["error"] is not None}
    assert sorted(errors) == sorted([str(truncated), str(garbage)])
    for row in errors.values():
        assert all(row[c] is None for c in fleet.EPISODE_COLUMNS), row
        assert row["error"] in run.stderr
    assert "not an MCAP file" in errors[str(garbage)]["error"]
    # The damage names the output that keeps the estimates made before it, not a temporary file.
    assert "truncated at byte" in errors[str(truncated)]["error"]
    assert str(out / "truncated.contact.mcap") in errors[str(truncated)]["error"]


def test_a_worker_killed_mid_run_loses_and_duplicates_nothing(cluster, simulated, cli_estimates, tmp_path):
    cli_dir, cli = cli_estimates
    outcome: dict = {}

    def run():
        try:
            outcome["table"] = fleet.estimate_logs(
                simulated, tmp_path / "fleet", address=cluster.address, progress=False
            )
        except BaseException as e:  # handed to the test's thread
            outcome["error"] = e

    runner = threading.Thread(target=run)
    runner.start()
    killed = None
    nodes_that_estimated = set()
    while runner.is_alive():
        workers = cluster.workers_running("estimate_log")
        nodes_that_estimated.update(workers.values())
        if workers and killed is None:
            killed = min(workers)
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.1)
    runner.join()

    assert "error" not in outcome, outcome.get("error")
    assert killed is not None, "no worker was seen estimating a log"
    assert len(nodes_that_estimated) == 2, "the logs were not estimated on both nodes"
    table = outcome["table"]
    assert table.column("error").null_count == len(table), "a log was lost"
    assert_same_outputs(tmp_path / "fleet", cli_dir, [log.stem for log in simulated])
    assert as_summary_rows(table) == cli


def test_existing_outputs_are_refused_before_any_task(simulated, tmp_path):
    out = tmp_path / "fleet"
    out.mkdir()
    earlier = out / f"{simulated[1].stem}.contact.mcap"
    earlier.write_bytes(b"an earlier run's estimates")
    with pytest.raises(FileExistsError, match="force=True"):
        fleet.estimate_logs(simulated, out, progress=False)
    assert not ray.is_initialized()
    assert earlier.read_bytes() == b"an earlier run's estimates"
    assert sorted(out.iterdir()) == [earlier]


def test_two_logs_with_one_name_are_refused(simulated, tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(simulated[0], other)
    with pytest.raises(ValueError, match="two inputs would write"):
        fleet.estimate_logs([simulated[0], other / simulated[0].name], tmp_path / "fleet", progress=False)
    assert not (tmp_path / "fleet").exists()


def test_a_wrong_option_is_refused_once_before_any_task(simulated, tmp_path):
    with pytest.raises(TypeError, match="estimate_logs\\(\\) got an unexpected keyword argument 'torque_sourse'"):
        fleet.estimate_logs(simulated, tmp_path / "fleet", progress=False, torque_sourse="observer")
    with pytest.raises(ValueError, match="torque_source"):
        fleet.estimate_logs(simulated, tmp_path / "fleet", progress=False, torque_source="guess")
    assert not ray.is_initialized()
    assert not (tmp_path / "fleet").exists()


def test_without_tqdm_the_progress_is_a_line_per_log(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "tqdm", None)
    with fleet.Progress(2, shown=True) as progress:
        progress.advance()
        progress.advance()
    assert capsys.readouterr().err == "1/2 logs estimated\n2/2 logs estimated\n"
