"""Outputs pinned by digest (issue 18: "no behaviour change ... keep a digest test").

A seeded `contactid simulate` log, its `contactid estimate` (with the interaction handler and the episode
summary) and a small `contactid eval` are reduced to SHA-256 digests of what they mean — every MCAP message
(topic, schema, encoding, times, bytes), metadata record and attachment; the summary CSV; the report and the
eval table without their timings — and compared with `digests.json` beside this file. A refactoring must
leave every digest as it was; a change that means to alter an output updates the file in the same commit,
on purpose:

    CONTACTID_WRITE_DIGESTS=1 pytest tests/python/test_digests.py

(the only way this test writes it). The digests hold on the machine that wrote them and on CI's, which run
the same toolchain on the same architecture.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

from support import contactid_binary

DIGESTS = Path(__file__).with_name("digests.json")
WRITE = os.environ.get("CONTACTID_WRITE_DIGESTS") == "1"

# Wall-clock figures of a report: "12.3 s", "45 µs", "(1.2 CPU-s)" and the like, and eval's latency column.
TIMING = re.compile(r"\d+(\.\d+)?\s*(s|ms|µs|CPU-s|samples/s|rows/s)\b")


def mcap_digest(path: Path) -> str:
    """Every message, metadata record and attachment of an MCAP file, in file order."""
    sha = hashlib.sha256()
    with path.open("rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            head = f"{channel.topic}|{schema.name if schema else ''}|{channel.message_encoding}|"
            sha.update(f"{head}{message.log_time}|{message.publish_time}|".encode())
            sha.update(message.data)
        for record in reader.iter_metadata():
            sha.update(json.dumps([record.name, record.metadata], sort_keys=True).encode())
        for attachment in reader.iter_attachments():
            sha.update(f"{attachment.name}|{attachment.media_type}|".encode())
            sha.update(attachment.data)
    return sha.hexdigest()


def summary_digest(path: Path) -> str:
    """The episode summary with its file column (the input's path, which differs from run to run) cut."""
    rows = [line.split(",", 1)[1] for line in path.read_text().splitlines()]
    return hashlib.sha256("\n".join(rows).encode()).hexdigest()


def text_digest(text: str) -> str:
    return hashlib.sha256(TIMING.sub("<t>", text).encode()).hexdigest()


def eval_digest(text: str) -> str:
    """The eval table without its last column (T_c, the latency, which no refactoring can hold fixed), and
    the reliability lines."""
    lines = text.splitlines()
    rows = [line.rsplit("|", 2)[0] for line in lines if line.startswith("|")]
    rows += [line for line in lines if line.startswith("- ")]
    assert any("calibration error" in row for row in rows), text
    return hashlib.sha256("\n".join(rows).encode()).hexdigest()


def run(*args: str) -> str:
    done = subprocess.run([str(contactid_binary()), *args], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.fixture(scope="module")
def digests(tmp_path_factory) -> dict[str, str]:
    out = tmp_path_factory.mktemp("digests")
    sim, est, summary = out / "sim.mcap", out / "est.mcap", out / "episodes.csv"
    # Seed 1: contacts on links 4, 5, 6 and 7.
    run("simulate", "--scenario", "random", "--duration", "12", "--rate", "1000", "--seed", "1", "-o", str(sim))
    report = run("estimate", str(sim), "-o", str(est), "--summary", str(summary), "--handle")
    table = run("eval", "--cases", "60", "--seed", "3")
    return {
        "simulate": mcap_digest(sim),
        "estimate": mcap_digest(est),
        "estimate summary": summary_digest(summary),
        "estimate report": text_digest(report),
        "eval": eval_digest(table),
    }


def test_outputs_match_their_digests(digests):
    if WRITE:
        DIGESTS.write_text(json.dumps(digests, indent=2) + "\n")
    expected = json.loads(DIGESTS.read_text())
    changed = [name for name in expected if digests.get(name) != expected[name]]
    assert expected.keys() == digests.keys() and not changed, f"outputs changed: {changed or 'the digest set'}"


def test_a_changed_message_changes_the_digest(tmp_path):
    """The digest reads the messages' bytes: one flipped byte of a message's payload changes it."""
    from mcap.writer import Writer

    def log(payload: bytes) -> Path:
        path = tmp_path / f"{payload.hex()}.mcap"
        with path.open("wb") as f:
            writer = Writer(f)
            writer.start()
            schema = writer.register_schema("s", "jsonschema", b"{}")
            channel = writer.register_channel("/t", "json", schema)
            writer.add_message(channel, log_time=1, publish_time=1, data=payload)
            writer.finish()
        return path

    assert mcap_digest(log(b'{"a":1}')) != mcap_digest(log(b'{"a":2}'))
    assert mcap_digest(log(b'{"a":1}')) == mcap_digest(log(b'{"a":1}'))
