"""`contactid.logs`: the log pipeline of `contactid estimate` from Python. On logs `contactid simulate` writes,
`estimate_mcap` writes the file the command writes with the same options, reports what the command reports
(its printed counts and accuracy, its `--summary` rows), reads bytes as it reads a path, names keywords in
its errors, refuses to replace an output without `force`, keeps what a damaged log held before its damage,
and lets other Python threads run while it works."""

from __future__ import annotations

import csv
import os
import re
import subprocess
import threading
import time
from pathlib import Path

import pytest

from contactid import logs
from support import ASSETS, contactid_binary

# The typed columns of the --summary CSV: everything else is text; an empty field is None.
INTEGER_COLUMNS = {"episode", "samples", "link", "true_link"}
FLOAT_COLUMNS = {"start_s", "end_s", "peak_force_n", "median_error_mm"}

# One set of options in both spellings: a switch, a comma-separated list, a repeatable NAME=DIR, numbers.
OPTIONS = {
    "no_tracking": True,
    "torque_sigma": [0.5] * 7,
    "package_path": {"iiwa_description": ASSETS / "iiwa"},
    "search_every": 2,
    "scene_rate": 20,
}
FLAGS = [
    "--no-tracking",
    "--torque-sigma",
    ",".join(["0.5"] * 7),
    "--package-path",
    f"iiwa_description={ASSETS / 'iiwa'}",
    "--search-every",
    "2",
    "--scene-rate",
    "20",
]


def contactid(*args: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run([contactid_binary(), *map(str, args)], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def sim(tmp_path_factory) -> Path:
    """4 s of the random scenario at 500 Hz: contact episodes on links 3–7 and their truth."""
    path = tmp_path_factory.mktemp("logs") / "sim.mcap"
    run = contactid("simulate", "--duration", 4, "--rate", 500, "--seed", 5, "-o", path, "--quiet")
    assert run.returncode == 0, run.stderr
    return path


@pytest.fixture(scope="module")
def cli(sim: Path, tmp_path_factory) -> dict:
    """`contactid estimate` on the simulated log with OPTIONS: its output, printed report and summary rows."""
    out = tmp_path_factory.mktemp("cli")
    run = contactid("estimate", str(sim), "-o", out / "cli.mcap", "--summary", out / "cli.csv", *FLAGS)
    assert run.returncode == 0, run.stderr
    with open(out / "cli.csv", newline="") as f:
        rows = [typed(row) for row in csv.DictReader(f)]
    return {"output": out / "cli.mcap", "stdout": run.stdout, "rows": rows}


def typed(row: dict[str, str]) -> dict:
    """A --summary row with the types `estimate_mcap` gives its episodes."""

    def value(column: str, field: str):
        if field == "":
            return None
        if column in INTEGER_COLUMNS:
            return int(field)
        if column in FLOAT_COLUMNS:
            return float(field)
        return field

    return {column: value(column, field) for column, field in row.items()}


def printed_report(stdout: str) -> dict:
    """The counts and accuracy `contactid estimate` prints (estimate::describe)."""
    number = r"(\d+(?:\.\d+)?)"
    read = re.search(rf"read {number} joint states and {number} torque samples; paired {number}; estimated {number}", stdout)
    episodes = re.search(rf"{number} contact episodes, {number} samples in contact; {number} brief detections", stdout)
    truth = re.search(
        rf"against the truth: {number} samples in contact, selected point error median {number} mm, "
        rf"p90 {number} mm, mean {number} mm; nothing selected in {number}",
        stdout,
    )
    assert read and episodes and truth, stdout
    return {
        "counts": [int(v) for v in read.groups()],
        "episodes": int(episodes.group(1)),
        "in_contact": int(episodes.group(2)),
        "brief_detections": int(episodes.group(3)),
        "truth": truth.groups(),
        "skipped": {why: int(count) for count, why in re.findall(r"^skipped (\d+): (.*)$", stdout, re.M)},
    }


def test_estimate_mcap_writes_and_reports_what_the_cli_does(sim: Path, cli: dict, tmp_path: Path):
    output = tmp_path / "py.mcap"
    report = logs.estimate_mcap(str(sim), output, **OPTIONS)
    assert output.read_bytes() == cli["output"].read_bytes()

    printed = printed_report(cli["stdout"])
    assert [report[k] for k in ("joint_states", "torques", "paired", "estimated")] == printed["counts"]
    assert report["joint_states"] == 2000 and report["estimated"] > 1900
    assert report["skipped"] == printed["skipped"]
    assert report["brief_detections"] == printed["brief_detections"]
    assert len(report["episodes"]) == printed["episodes"] > 0
    assert sum(e["samples"] for e in report["episodes"]) == printed["in_contact"]
    accuracy = report["accuracy"]
    assert (
        str(accuracy["samples"]),
        f"{1e3 * accuracy['median_m']:.1f}",
        f"{1e3 * accuracy['p90_m']:.1f}",
        f"{1e3 * accuracy['mean_m']:.1f}",
        str(report["missed"]),
    ) == printed["truth"]
    assert accuracy["samples"] == accuracy["selected"] + report["missed"]
    assert set(accuracy["by_link"]) <= {3, 4, 5, 6, 7} and accuracy["by_link"]
    assert report["damage"] is None and report["pieces"] >= 1 and report["emergency_stops"] == 0

    assert report["episodes"] == cli["rows"]
    assert list(report["episodes"][0]) == list(cli["rows"][0])


def test_the_episode_table_reads_back_from_the_output_of_either(cli: dict, tmp_path: Path, sim: Path):
    from_cli = logs.episodes(cli["output"])
    assert from_cli == [{**row, "file": str(cli["output"])} for row in cli["rows"]]
    output = tmp_path / "py.mcap"
    report = logs.estimate_mcap(sim, output, **OPTIONS)
    assert logs.episodes(output) == [{**e, "file": str(output)} for e in report["episodes"]]
    with pytest.raises(ValueError, match="no episode table"):
        logs.episodes(sim)
    with pytest.raises(FileNotFoundError):
        logs.episodes(tmp_path / "none.mcap")


def test_bytes_are_estimated_as_the_file_they_hold(sim: Path, tmp_path: Path):
    from_path = logs.estimate_mcap(sim, tmp_path / "path.mcap", robot=None, no_tracking=False)  # the defaults
    from_bytes = logs.estimate_mcap(sim.read_bytes(), tmp_path / "bytes.mcap")
    assert (tmp_path / "bytes.mcap").read_bytes() == (tmp_path / "path.mcap").read_bytes()
    assert [e["file"] for e in from_path["episodes"]] == [str(sim)] * len(from_path["episodes"])
    assert [e["file"] for e in from_bytes["episodes"]] == [None] * len(from_path["episodes"])
    for report in (from_path, from_bytes):
        for e in report["episodes"]:
            e.pop("file")
    assert from_bytes == from_path
    with pytest.raises(TypeError, match="path or bytes"):
        logs.estimate_mcap(42, tmp_path / "int.mcap")


@pytest.mark.parametrize("keyword", ["foo", "no-tracking", "summary", "quiet", "inputs"])
def test_an_unknown_keyword_is_a_type_error(sim: Path, tmp_path: Path, keyword: str):
    with pytest.raises(TypeError) as error:
        logs.estimate_mcap(sim, tmp_path / "out.mcap", **{keyword: True})
    assert str(error.value) == f"estimate_mcap() got an unexpected keyword argument '{keyword}'"
    assert not (tmp_path / "out.mcap").exists()


@pytest.mark.parametrize(
    ("options", "keyword"),
    [
        ({"torque_source": "sideways"}, "torque_source"),
        ({"torque_sigma": [0.5, "loud"]}, "torque_sigma"),
        ({"torque_sigma": [0.5, 0.5, 0.5]}, "torque_sigma"),
        ({"observer_gain": "fast"}, "observer_gain"),
        ({"package_path": ["no-equals-sign"]}, "package_path"),
        ({"no_tracking": "yes"}, "no_tracking"),
    ],
)
def test_a_bad_value_is_a_value_error_that_names_its_keyword(sim: Path, tmp_path: Path, options: dict, keyword: str):
    with pytest.raises(ValueError) as error:
        logs.estimate_mcap(sim, tmp_path / "out.mcap", **options)
    message = str(error.value)
    assert keyword in message and "--" not in message, message
    assert not (tmp_path / "out.mcap").exists()


def test_an_existing_output_is_replaced_only_with_force(sim: Path, tmp_path: Path):
    output = tmp_path / "taken.mcap"
    output.write_bytes(b"somebody's file")
    before = output.stat()
    with pytest.raises(ValueError, match=r"exists: pass force=True to replace it"):
        logs.estimate_mcap(sim, output)
    assert output.read_bytes() == b"somebody's file"
    assert output.stat().st_mtime_ns == before.st_mtime_ns
    assert not (tmp_path / "taken.mcap.partial").exists()
    report = logs.estimate_mcap(sim, output, force=True)
    assert report["estimated"] > 0 and output.read_bytes()[:8] == b"\x89MCAP0\r\n"
    with pytest.raises(ValueError, match="is the input"):
        logs.estimate_mcap(sim, sim, force=True)


def test_a_damaged_log_reports_its_damage_with_what_came_before(sim: Path, tmp_path: Path):
    cut = tmp_path / "cut.mcap"
    data = sim.read_bytes()
    cut.write_bytes(data[: len(data) * 3 // 5])
    report = logs.estimate_mcap(cut, tmp_path / "py.mcap")
    assert report["damage"] and str(cut) in report["damage"]
    assert 0 < report["estimated"] < 2000
    run = contactid("estimate", cut, "-o", tmp_path / "cli.mcap", "--quiet")
    assert run.returncode != 0
    assert run.stderr.strip() == f"contactid: {report['damage'].replace('py.mcap', 'cli.mcap')}"
    assert (tmp_path / "py.mcap").read_bytes() == (tmp_path / "cli.mcap").read_bytes()


def test_a_log_that_cannot_be_estimated_raises_the_cli_message(sim: Path, cli: dict, tmp_path: Path):
    missing = tmp_path / "missing.mcap"
    with pytest.raises(FileNotFoundError) as error:
        logs.estimate_mcap(missing, tmp_path / "a.mcap")
    run = contactid("estimate", missing, "-o", tmp_path / "b.mcap")
    assert run.returncode != 0 and run.stderr.strip() == f"contactid: {error.value}"
    # An output holds no joint states: no usable channels.
    with pytest.raises(ValueError) as error:
        logs.estimate_mcap(cli["output"], tmp_path / "c.mcap")
    run = contactid("estimate", cli["output"], "-o", tmp_path / "c.mcap")
    assert "no usable channels" in str(error.value)
    assert run.returncode != 0 and run.stderr.strip() == f"contactid: {error.value}"
    assert not (tmp_path / "c.mcap").exists()


def test_other_threads_run_while_a_log_is_estimated(tmp_path: Path):
    log = tmp_path / "long.mcap"
    run = contactid("simulate", "--duration", 12, "--rate", 1000, "--seed", 2, "-o", log, "--quiet")
    assert run.returncode == 0, run.stderr
    ticks, done = [0], threading.Event()

    def count():
        while not done.is_set():
            ticks[0] += 1
            time.sleep(0.001)

    counter = threading.Thread(target=count)
    counter.start()
    start = time.perf_counter()
    try:
        report = logs.estimate_mcap(log, tmp_path / "out.mcap")
    finally:
        elapsed = time.perf_counter() - start
        done.set()
        counter.join()
    assert report["estimated"] > 11000
    assert elapsed > 0.5, f"{elapsed:.2f} s: too short a run to tell"
    # Holding the GIL for the run, the counter would stand still; released, it ticks every ~1 ms.
    assert ticks[0] > 0.2 * elapsed / 0.001, f"{ticks[0]} ticks in {elapsed:.2f} s"
    print(f"{ticks[0]} ticks of the counter thread in {elapsed:.2f} s of estimate_mcap ({os.cpu_count()} CPUs)")
