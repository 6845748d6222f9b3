"""Many logs estimated on Ray, from a laptop to a cluster, with the estimates of ``contactid estimate``::

    from contactid.fleet import estimate_logs

    table = estimate_logs(["shift-1/*.mcap", "s3://cell-3/2026-12/*.mcap"], "estimates/",
                          torque_source="observer")
    table.to_pandas()  # one row per contact episode of every log, with the log's name

Each log is one Ray task running ``contactid.logs.estimate_mcap`` — the Rust code of ``contactid estimate``,
with the same keyword options — so every output is byte-equal to what the command line writes for that log.
A task is a whole log, never a piece of one. The pipeline cuts a log into pieces where no contact is felt
while it streams the log through, and writes one MCAP file in time order, its episodes found across the
pieces; ``estimate_mcap`` takes a log and gives its output, so pieces estimated by other workers could not
be joined into the same bytes without the pipeline handing its pieces to Python. It need not: within its
task a log's pieces are estimated in parallel on the task's CPUs (``cpus_per_log``, for long logs), as the
command line does on one machine.

What each log gives:

- ``OUTPUT_DIR/STEM.contact.mcap``, written under a hidden temporary name in ``output_dir`` and renamed when
  complete, so that a task retried after its worker died (Ray's ``max_retries``) never leaves a partial or a
  second file; temporary files of killed attempts are removed when the run ends. Existing outputs (and
  ``episodes.parquet``) are refused before any task starts unless ``force=True``, as the command line does.
- its rows in ``OUTPUT_DIR/episodes.parquet``, the returned table: one row per contact episode, the columns
  of ``contactid estimate --summary`` with the log's name in ``log`` (the path or URL as given, a glob
  expanded) and ``error`` null. A log that failed (not an MCAP file, unreadable, no joint states...) has one
  row: its name, the error in ``error``, every episode column null; the other logs go on. A damaged log keeps
  what was read before the damage, as the command line does: its output and episodes, and one error row that
  names the damage.

``address`` is passed to ``ray.init`` when this process is not connected to Ray yet: ``None`` joins the
cluster ``RAY_ADDRESS`` names (or the one last started on this machine) and else starts a local one;
``"head:6379"`` joins a cluster this machine is a node of; ``"ray://head:10001"`` connects a Ray Client to a
remote one (``pip install 'ray[client]'``). A connection made here is closed when the run ends; connect
first (``ray.init(...)``) to keep one across runs.

Logs in object storage (fsspec URLs such as ``s3://bucket/day/*.mcap``, ``gs://``, ``https://``): the globs
are expanded where ``estimate_logs`` runs, and each task reads its log into memory and estimates it from the
bytes, so workers need the fsspec backend (``s3fs``, ``gcsfs``...) and the credentials, as fsspec finds them
there. What does not change: the estimates, the outputs, the table; ``output_dir`` is still a path, one the
workers and the caller see alike (this machine, or a file system every node mounts: from a laptop on Ray
Client, run the call on the cluster instead, ``ray job submit -- python -m contactid.fleet ...``), and the
robot and the other files the options name are read from the same paths on every worker. Every node needs
``contactid[fleet]`` installed.
"""

from __future__ import annotations

import argparse
import glob
import os
import signal
import sys
import threading
import uuid
from collections.abc import Iterable
from pathlib import Path

try:
    import fsspec
    import pyarrow as pa
    import pyarrow.parquet as pq
    import ray
except ImportError as missing:
    raise ImportError(
        f"contactid.fleet needs Ray, pyarrow and fsspec ({missing}): pip install 'contactid[fleet]'"
    ) from missing

from contactid import logs

__all__ = ["EPISODES_FILE", "SCHEMA", "estimate_logs"]

EPISODES_FILE = "episodes.parquet"

#: The table of `estimate_logs`: `contactid estimate --summary`'s columns (but ``file``, here ``log``), then
#: ``error``.
SCHEMA = pa.schema(
    [
        ("log", pa.string()),
        ("episode", pa.int64()),
        ("start_s", pa.float64()),
        ("end_s", pa.float64()),
        ("samples", pa.int64()),
        ("link", pa.int64()),
        ("peak_force_n", pa.float64()),
        ("kind", pa.string()),
        ("true_link", pa.int64()),
        ("median_error_mm", pa.float64()),
        ("nature", pa.string()),
        ("true_nature", pa.string()),
        ("error", pa.string()),
    ]
)
EPISODE_COLUMNS = [name for name in SCHEMA.names if name not in ("log", "error")]

#: Attempts after the first when a worker dies (killed, out of memory, its node lost); an error the
#: estimate raises is a result, not retried.
MAX_RETRIES = 3


def estimate_logs(
    inputs: str | os.PathLike | Iterable[str | os.PathLike],
    output_dir: str | os.PathLike,
    *,
    address: str | None = None,
    progress: bool = True,
    force: bool = False,
    cpus_per_log: int = 1,
    **options,
) -> pa.Table:
    """Estimates every log of ``inputs`` (paths, globs, fsspec URLs) into ``output_dir``, one Ray task per log
    on ``cpus_per_log`` CPUs, and returns the episode table also written as ``output_dir/episodes.parquet``.

    ``options`` are ``contactid estimate``'s long options with ``_`` for ``-`` (``torque_source="observer"``,
    ``copy_inputs=True``), as for ``contactid.logs.estimate_mcap``. ``progress`` shows a bar of the logs
    done. Raises before any task starts — no file changed — for an unknown option or a bad value (as
    ``estimate_mcap`` would), when an output exists (without ``force``), two logs would write one output, a
    glob matches nothing, or ``address`` is given to a process connected to Ray already.
    """
    logs.check_estimate_options("estimate_logs", **options)
    if options.get("rosbag2"):
        raise ValueError(
            "rosbag2 bags are folders, and estimate_logs writes STEM.contact.mcap files: "
            "estimate into bags with `contactid estimate --rosbag2`"
        )
    if cpus_per_log < 1:
        raise ValueError(f"cpus_per_log is {cpus_per_log}: a log needs at least one CPU")
    connected_here = not ray.is_initialized()
    if not connected_here and address is not None:
        raise RuntimeError(
            f"this process is connected to Ray already, so address={address!r} cannot be used: "
            "call estimate_logs without address, or ray.shutdown() first"
        )
    names = expand(inputs)
    output_dir = Path(output_dir).resolve()
    outputs = output_paths(names, output_dir)
    episodes_file = output_dir / EPISODES_FILE
    if not force:
        existing = [str(path) for path in [*outputs, episodes_file] if os.path.lexists(path)]
        if existing:
            raise FileExistsError(
                f"{', '.join(existing)} exist{'s' if len(existing) == 1 else ''}: "
                "pass force=True to replace, or choose another output_dir"
            )

    if connected_here:
        try:
            ray.init(address=address)
        except BaseException:
            # A `ray://` connection that fails leaves Ray's client mode on in this process, and every later
            # ray.init would go to that dead client: shutting down turns it off.
            ray.shutdown()
            raise
    run = uuid.uuid4().hex[:12]
    pending: dict = {}
    try:
        output_dir.mkdir(parents=True, exist_ok=True)
        task = estimate_log.options(num_cpus=cpus_per_log, max_retries=MAX_RETRIES, retry_exceptions=False)
        pending = {
            task.remote(name, task_input(name), str(output), run, cpus_per_log, options): index
            for index, (name, output) in enumerate(zip(names, outputs))
        }
        results: list[dict | None] = [None] * len(names)
        with Progress(len(names), progress) as bar:
            while pending:
                [done], _ = ray.wait(list(pending), num_returns=1)
                index = pending.pop(done)
                try:
                    results[index] = ray.get(done)
                except ray.exceptions.RayError as e:
                    given_up = f"given up after {MAX_RETRIES + 1} attempts: {e}"
                    results[index] = {"episodes": [], "errors": [given_up]}
                bar.advance()
    except KeyboardInterrupt:
        # The logs not estimated yet get no output: their tasks end (a worker of a remote cluster would
        # otherwise go on and write them after the caller has given up).
        for unfinished in pending:
            ray.cancel(unfinished, force=True)
        raise
    finally:
        for leftover in output_dir.glob(f".*.{run}-*"):
            leftover.unlink(missing_ok=True)
        if connected_here:
            ray.shutdown()

    table = episode_table(names, results)
    written = output_dir / f".{EPISODES_FILE}.{run}"
    pq.write_table(table, written)
    os.replace(written, episodes_file)
    return table


@ray.remote
def estimate_log(name: str, source: str | None, output: str, run: str, threads: int, options: dict) -> dict:
    """One log estimated on ``threads`` threads into ``output`` through a temporary file of this attempt,
    renamed when complete. ``source`` is the local path, or ``None`` for a URL read into memory. Returns the
    log's episodes and its errors (what made it fail, or the damage found), never raises for the log's own
    faults."""
    # Rayon sizes its pool once per process, from RAYON_NUM_THREADS, when the worker first estimates (a
    # worker serves one job; its first task sets the size). Set here rather than in a runtime environment,
    # which would start fresh workers for every run instead of the ones Ray keeps ready.
    os.environ["RAYON_NUM_THREADS"] = str(threads)
    output = Path(output)
    temporary = output.with_name(f".{output.stem}.{run}-{uuid.uuid4().hex[:8]}.mcap")
    try:
        if source is None:
            with fsspec.open(name, "rb") as log:
                source = log.read()
        report = logs.estimate_mcap(source, temporary, **options)
        os.replace(temporary, output)
    except Exception as e:
        return {"episodes": [], "errors": [in_users_words(str(e) or type(e).__name__, name, source)]}
    damage = report["damage"]
    if damage is None:
        return {"episodes": report["episodes"], "errors": []}
    # The damage names the file that keeps the estimates made before it: the output, once renamed.
    damage = in_users_words(damage.replace(str(temporary), str(output)), name, source)
    return {"episodes": report["episodes"], "errors": [damage]}


def in_users_words(message: str, name: str, source: str | bytes | None) -> str:
    """``message`` naming the log as the user did, where ``estimate_mcap`` starts it with the absolute path
    it was given, or with ``<bytes>`` for a URL's bytes."""
    given = "<bytes>" if isinstance(source, bytes) else source
    if given is not None and message.startswith(f"{given}: "):
        return name + message[len(given) :]
    return message


def expand(inputs: str | os.PathLike | Iterable[str | os.PathLike]) -> list[str]:
    """The logs named by ``inputs``, in order: globs expanded (sorted), paths and URLs as given."""
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    names: list[str] = []
    for given in map(os.fspath, inputs):
        if not glob.has_magic(given):
            names.append(given)
            continue
        if is_url(given):
            fs, pattern = fsspec.core.url_to_fs(given)
            found = [fs.unstrip_protocol(path) for path in fs.glob(pattern)]
        else:
            found = glob.glob(given)
        if not found:
            raise FileNotFoundError(f"{given} matches no log")
        names.extend(sorted(found))
    return names


def is_url(name: str) -> bool:
    """Whether ``name`` is an fsspec URL (``s3://...``), not a local path."""
    return "://" in name


def task_input(name: str) -> str | None:
    """What a task reads: the absolute path of a local log (workers do not share the caller's working
    directory), ``None`` for a URL, which the task reads itself."""
    return None if is_url(name) else os.path.abspath(name)


def output_paths(names: list[str], output_dir: Path) -> list[Path]:
    """``output_dir/STEM.contact.mcap`` for each log, refusing two logs with one stem."""
    outputs: list[Path] = []
    for name in names:
        output = output_dir / f"{Path(name.rstrip('/')).stem}.contact.mcap"
        if output in outputs:
            raise ValueError(f"two inputs would write {output}: give them distinct names")
        outputs.append(output)
    return outputs


def episode_table(names: list[str], results: list[dict]) -> pa.Table:
    """The rows of every log in input order: its episodes, then one row per error."""
    rows = []
    for name, result in zip(names, results):
        for episode in result["episodes"]:
            rows.append({"log": name, **{column: episode[column] for column in EPISODE_COLUMNS}, "error": None})
        for error in result["errors"]:
            rows.append({"log": name, **dict.fromkeys(EPISODE_COLUMNS), "error": error})
    return pa.Table.from_pylist(rows, schema=SCHEMA)


class Progress:
    """Logs done out of all: a tqdm bar where tqdm is installed, else a line per log on standard error."""

    def __init__(self, total: int, shown: bool):
        self.total, self.done, self.shown = total, 0, shown
        self.bar = None
        if shown:
            try:
                from tqdm import tqdm
            except ImportError:
                return
            self.bar = tqdm(total=total, unit="log", desc="logs estimated")

    def __enter__(self) -> Progress:
        return self

    def advance(self) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update()
        elif self.shown:
            print(f"{self.done}/{self.total} logs estimated", file=sys.stderr)

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.close()


def main(argv: list[str] | None = None, prog: str = "python -m contactid.fleet") -> int:
    """``python -m contactid.fleet IN... -o DIR [--ray-address ADDR] [estimate options...]`` (``contactid
    fleet`` runs it as ``prog``): exit status 0 when every log was estimated whole, 1 when one failed or was
    damaged (its error on standard error)."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Contact estimates over many MCAP logs on Ray: one task per log, the outputs as "
        "`contactid estimate` writes them, the episodes of every log in DIR/episodes.parquet.",
        epilog="Any other option is one of `contactid estimate`'s (contactid estimate --help), after the "
        "inputs: e.g. --torque-source observer --copy-inputs.",
    )
    parser.add_argument("inputs", nargs="+", metavar="IN", help="MCAP logs: paths, globs or fsspec URLs")
    parser.add_argument("-o", "--output", required=True, metavar="DIR", help="folder of the outputs")
    parser.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="the Ray cluster to run on (host:port, or ray://host:10001 for Ray Client); default: "
        "RAY_ADDRESS, else a local Ray started for the run",
    )
    parser.add_argument("--cpus-per-log", type=int, default=1, metavar="N", help="CPUs of each log's task")
    parser.add_argument("--force", action="store_true", help="replace the outputs of an earlier run")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    arguments, rest = parser.parse_known_args(argv)
    try:
        options = estimate_options(rest)
    except ValueError as e:
        parser.error(str(e))
    # SIGTERM ends the run as Ctrl-C does (Python's default would end it at once, skipping the clean-up of
    # this run's temporary files and of a Ray it started).
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        table = estimate_logs(
            arguments.inputs,
            arguments.output,
            address=arguments.ray_address,
            progress=not arguments.quiet,
            force=arguments.force,
            cpus_per_log=arguments.cpus_per_log,
            **options,
        )
    except (OSError, ValueError, TypeError, RuntimeError) as e:
        print(f"contactid fleet: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(
            "contactid fleet: interrupted; every output written is complete, the logs left unfinished have none",
            file=sys.stderr,
        )
        return 130
    failed = [row for row in table.to_pylist() if row["error"] is not None]
    for row in failed:
        named = row["error"].startswith(row["log"])
        print(f"contactid fleet: {row['error'] if named else row['log'] + ': ' + row['error']}", file=sys.stderr)
    episodes = len(table) - len(failed)
    if not arguments.quiet:
        print(f"{episodes} contact episodes in {Path(arguments.output) / EPISODES_FILE}")
    return 1 if failed else 0


def estimate_options(tokens: list[str]) -> dict:
    """``contactid estimate``'s options as keywords of ``estimate_mcap``: ``--name value`` and ``--name=value``
    give ``name="value"`` (a repeated option a list), ``--name`` alone ``name=True``."""
    options: dict = {}
    i = 0
    while i < len(tokens):
        token = tokens[i]
        if not token.startswith("--"):
            if token.startswith("-"):
                raise ValueError(f"unrecognized option {token}")
            raise ValueError(f"{token}: the inputs come before the options")
        name, given, value = token[2:].partition("=")
        if not given:
            following = tokens[i + 1] if i + 1 < len(tokens) else None
            if following is not None and not following.startswith("-"):
                value, i = following, i + 1
            else:
                value = True
        key = name.replace("-", "_")
        if key in options:
            earlier = options[key]
            value = [*earlier, value] if isinstance(earlier, list) else [earlier, value]
        options[key] = value
        i += 1
    return options


if __name__ == "__main__":
    # Run as the module contactid.fleet, not as __main__, so that Ray ships its task by name, as workers
    # import it, rather than as a copy of this script's functions.
    from contactid.fleet import main as fleet_main

    sys.exit(fleet_main())
