"""Every real MCAP file of `tests/data/mcap-real` and every real TenMessages reference file, read by the
official Python `mcap` reader and by `contactid inspect --json`: the same channels (topics, message and
schema encodings), the same message count and log-time range per channel, the same attachments and metadata
records; and every sensor_msgs/msg/JointState message decoded by contactid equals `mcap_ros2`'s decoding."""

from __future__ import annotations

import json
import math
import subprocess
from collections import defaultdict
from pathlib import Path

import pytest
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap_ros2.decoder import DecoderFactory

from support import ROOT
from test_mcap_interop import contactid_binary

DATA = ROOT / "tests" / "data"
REAL = sorted((DATA / "mcap-real").rglob("*.mcap"))
TEN_MESSAGES = sorted((DATA / "mcap-conformance" / "TenMessages").glob("*.mcap"))
INVALID = [p for p in REAL if p.parent.name == "invalid"]
JOINT_STATE = "sensor_msgs/msg/JointState"


def inspect(path: Path, joint_states: bool = False) -> tuple[int, dict | None, str]:
    args = [contactid_binary(), "inspect", "--json", path] + (["--joint-states"] if joint_states else [])
    run = subprocess.run(args, capture_output=True, text=True)
    line = run.stdout.strip()
    return run.returncode, json.loads(line) if line else None, run.stderr


def official(path: Path) -> dict:
    """What the official reader finds: per channel id its topic, encodings, count and log-time range."""
    channels: dict[int, dict] = {}
    with open(path, "rb") as f:
        reader = NonSeekingReader(f)
        for schema, channel, message in reader.iter_messages():
            c = channels.setdefault(
                channel.id,
                {
                    "topic": channel.topic,
                    "message_encoding": channel.message_encoding,
                    "schema": schema.name if schema else None,
                    "schema_encoding": schema.encoding if schema else None,
                    "messages": 0,
                    "log_time_range": [message.log_time, message.log_time],
                },
            )
            c["messages"] += 1
            r = c["log_time_range"]
            c["log_time_range"] = [min(r[0], message.log_time), max(r[1], message.log_time)]
    with open(path, "rb") as f:
        attachments = len(list(NonSeekingReader(f).iter_attachments()))
    with open(path, "rb") as f:
        metadata = len(list(NonSeekingReader(f).iter_metadata()))
    return {"channels": channels, "attachments": attachments, "metadata": metadata}


@pytest.mark.parametrize("path", [p for p in REAL if p not in INVALID] + TEN_MESSAGES, ids=lambda p: p.name)
def test_contactid_reads_what_the_official_reader_reads(path: Path):
    code, ours, stderr = inspect(path)
    assert code == 0, stderr
    assert ours["damage"] is None
    theirs = official(path)
    with_messages = {c["id"]: c for c in ours["channels"] if c["messages"] > 0}
    assert set(with_messages) == set(theirs["channels"])
    for channel_id, expected in theirs["channels"].items():
        got = with_messages[channel_id]
        assert {k: got[k] for k in expected} == expected, f"channel {channel_id}"
    assert ours["messages"] == sum(c["messages"] for c in theirs["channels"].values())
    assert (ours["attachments"], ours["metadata"]) == (theirs["attachments"], theirs["metadata"])


@pytest.mark.parametrize("path", INVALID, ids=lambda p: p.name)
def test_an_invalid_file_is_refused_by_both(path: Path):
    with open(path, "rb") as f, pytest.raises(McapError):
        list(NonSeekingReader(f).iter_messages())
    code, ours, stderr = inspect(path)
    assert code != 0 and ours["messages"] == 0
    assert ours["damage"]["offset"] == 0 and "not an MCAP file" in ours["damage"]["error"]
    assert "not an MCAP file" in stderr


def same_values(a: list[float], b: list[float]) -> bool:
    """Equal arrays, NaN equal to NaN (JSON carries NaN as null)."""
    return len(a) == len(b) and all(
        (x is None and math.isnan(y)) or (x is not None and (x == y or (math.isnan(x) and math.isnan(y))))
        for x, y in zip(a, b)
    )


JOINT_STATE_FILES = [p for p in REAL if p not in INVALID and JOINT_STATE.encode() in p.read_bytes()]


def test_some_real_files_hold_joint_states():
    assert len(JOINT_STATE_FILES) >= 2, JOINT_STATE_FILES


@pytest.mark.parametrize("path", JOINT_STATE_FILES, ids=lambda p: p.name)
def test_joint_states_decode_as_mcap_ros2_decodes_them(path: Path):
    code, ours, stderr = inspect(path, joint_states=True)
    assert code == 0, stderr
    decoded = defaultdict(list)
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, ros in reader.iter_decoded_messages():
            if schema is not None and schema.name == JOINT_STATE:
                decoded[channel.id].append((message.log_time, ros))
    ours_by_channel = defaultdict(list)
    for m in ours["joint_states"]:
        ours_by_channel[m["channel"]].append(m)
    assert set(ours_by_channel) == set(decoded)
    total = 0
    for channel_id, expected in decoded.items():
        got = ours_by_channel[channel_id]
        assert len(got) == len(expected)
        for mine, (log_time, ros) in zip(got, expected):
            assert mine["log_time"] == log_time
            message = mine["message"]
            assert message is not None, f"channel {channel_id} at {log_time}: contactid did not decode it"
            assert message["name"] == list(ros.name)
            for field in ("position", "velocity", "effort"):
                assert same_values(message[field], list(getattr(ros, field))), field
            stamp = message["header"]["stamp"]
            assert (stamp["sec"], stamp["nanosec"]) == (ros.header.stamp.sec, ros.header.stamp.nanosec)
            assert message["header"]["frame_id"] == ros.header.frame_id
            total += 1
    assert total > 0
