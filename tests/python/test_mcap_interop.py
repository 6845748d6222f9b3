"""`contactid estimate` on a log written the way a ROS 2 user writes one — the `mcap` and
`mcap-ros2-support` packages, sensor_msgs/msg/JointState in CDR — and its output read back by the Python
`mcap` reader: the estimates as JSON, the wrenches decoded as geometry_msgs/msg/WrenchStamped."""

from __future__ import annotations

import json
import subprocess
from collections import defaultdict
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer

import contactid
from support import ROOT, URDFS, PinTwin, contactid_binary, load_robot

JOINT_STATE = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
"""


def write_ros2_log(
    path: Path, robot: contactid.Robot, samples: int = 300, chunk_size: int = 1 << 20, extras: bool = False
) -> list:
    """Joint states and noise-free external torques at 1 kHz of a contact held on one link per 100-sample
    block, the joints listed in reverse order (pairing must go by name); returns the truth per sample.
    `extras` adds an attachment and a metadata record."""
    sim = contactid.sim.Simulator(robot, seed=3)
    names = robot.joint_names[::-1]
    truth = []
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=chunk_size)
        schema = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        for i in range(samples):
            if i % 100 == 0:
                q = sim.random_configuration(0.3)
                contact = sim.contact(q, 5 + (i // 100) % 3, 60.0, "normal")
                tau = sim.torques(q, contact)
            t = 1_000_000_000 + i * 1_000_000
            header = {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": ""}
            for topic, field, values in (("/joint_states", "position", q), ("/external_torque", "effort", tau)):
                message = {"header": header, "name": names, "position": [], "velocity": [], "effort": []}
                message[field] = [float(v) for v in values[::-1]]
                writer.write_message(topic, schema, message, log_time=t, publish_time=t)
            truth.append((contact.link, np.asarray(contact.point), np.asarray(contact.force)))
        if extras:
            writer.add_attachment(7, 5, "calibration.yaml", "application/yaml", b"k_o: 50\n")
            writer.add_metadata("robot", {"serial": "R-17", "site": "cell 3"})
        writer.finish()
    return truth


def test_a_ros2_log_is_estimated_and_the_output_reads_back(tmp_path: Path):
    robot = load_robot("iiwa14")
    log, out, summary = tmp_path / "ros2.mcap", tmp_path / "estimates.mcap", tmp_path / "episodes.csv"
    truth = write_ros2_log(log, robot)
    run = subprocess.run(
        [contactid_binary(), "estimate", log, "-o", out, "--robot", URDFS["iiwa14"], "--summary", summary, "--quiet"],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert not (tmp_path / "estimates.mcap.partial").exists()

    estimates, wrenches = [], []
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        topics = {c.topic: c for c in reader.get_summary().channels.values()}
        assert topics["/contact/wrench"].message_encoding == "cdr"
        assert reader.get_summary().schemas[topics["/contact/wrench"].schema_id].name == "geometry_msgs/msg/WrenchStamped"
        for _, _, message in reader.iter_messages(topics=["/contact/estimate"]):
            estimates.append((message.log_time, json.loads(message.data)))
        for _, _, message, decoded in reader.iter_decoded_messages(topics=["/contact/wrench"]):
            wrenches.append((message.log_time, decoded))
    assert len(estimates) == len(truth)

    # The noise-free torques of a contact on links 5–7 are explained exactly by the truth, which is among the
    # listed candidates. Normal forces aimed at a joint axis are explained exactly on the link below too,
    # so the selection is not always the truth; it is always a listed, probable candidate.
    errors, selected = [], 0
    for (_, e), (link, point, force) in zip(estimates, truth):
        assert e["kind"] != "no_contact"
        if e["single_sample"] is not None:
            selected += 1
            assert e["single_sample"] in e["candidates"]
            assert e["single_sample"]["probability"] == max(c["probability"] for c in e["candidates"])
            errors.append(min(np.linalg.norm(np.asarray(c["point"]) - point) for c in e["candidates"]))
    # The log's first 50 samples are searched, then one in 32 and those whose torques the tracked contact
    # does not explain — where the next contact begins (`--search-every 32`, the default); the tracker
    # answers the others alone.
    assert 51 <= selected < 100, selected
    assert np.median(errors) < 1e-6, np.median(errors)
    # The tracked contact heads the tracker's listed hypotheses, whose probabilities sum to at most 1.
    tracked = [e for _, e in estimates if e["tracked"] is not None]
    assert len(tracked) > 250
    for e in tracked:
        assert e["hypotheses"][0] == e["tracked"] == e["selected"]
        assert sum(h["probability"] for h in e["hypotheses"]) <= 1 + 1e-9

    # Each wrench is the selected force and its moment about the base origin, at the estimate's time.
    by_time = {t: e for t, e in estimates}
    assert len(wrenches) == len(tracked)
    for t, w in wrenches:
        selected = by_time[t]["selected"]
        p, force = np.asarray(selected["point"]), np.asarray(selected["force"])
        assert w.header.frame_id == robot.base_link
        assert w.header.stamp.sec * 10**9 + w.header.stamp.nanosec == t
        got_force = np.array([w.wrench.force.x, w.wrench.force.y, w.wrench.force.z])
        got_torque = np.array([w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z])
        np.testing.assert_allclose(got_force, force, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got_torque, np.cross(p, force), rtol=0, atol=1e-9)

    # Contact throughout: the three held contacts follow each other without a gap, one episode.
    rows = summary.read_text().splitlines()
    assert rows[0].startswith("file,episode,start_s,end_s,samples,link,peak_force_n,kind")
    assert len(rows) == 2, rows
    assert rows[1].split(",")[4] == "300"


def test_copy_inputs_keeps_attachments_and_metadata(tmp_path: Path):
    log, out = tmp_path / "ros2.mcap", tmp_path / "estimates.mcap"
    write_ros2_log(log, load_robot("iiwa14"), samples=100, extras=True)
    run = subprocess.run(
        [contactid_binary(), "estimate", log, "-o", out, "--robot", URDFS["iiwa14"], "--copy-inputs", "--quiet"],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    with open(out, "rb") as f:
        reader = make_reader(f)
        attachments = list(reader.iter_attachments())
        metadata = list(reader.iter_metadata())
        topics = {c.topic for c in reader.get_summary().channels.values()}
    assert [(a.name, a.media_type, a.create_time, a.log_time, a.data) for a in attachments] == [
        ("calibration.yaml", "application/yaml", 7, 5, b"k_o: 50\n")
    ]
    # The input's metadata copied, then the output's own episode table, which the official reader reads too.
    assert [(m.name, m.metadata) for m in metadata[:1]] == [("robot", {"serial": "R-17", "site": "cell 3"})]
    assert [m.name for m in metadata[1:]] == ["contactid.episodes"]
    table = metadata[1].metadata["csv"].splitlines()
    assert table[0] == "episode,start_s,end_s,samples,link,peak_force_n,kind,true_link,median_error_mm,nature,true_nature"
    stored = contactid.logs.episodes(out)
    assert len(stored) == len(table) - 1 >= 1
    assert [(e["episode"], e["samples"], e["kind"]) for e in stored] == [
        (int(fields[0]), int(fields[3]), fields[6]) for fields in (row.split(",") for row in table[1:])
    ]
    assert {"/joint_states", "/external_torque", "/contact/estimate"} <= topics


FOXGLOVE_SCENE_SCHEMA = ROOT / "crates" / "contact-logs" / "schemas" / "foxglove" / "SceneUpdate.json"


@pytest.mark.parametrize(
    "scenario, flags",
    [("random", []), ("multi", ["--multiple-contacts", "--full-sets"]), ("singular-crossing", ["--no-tracking"])],
)
def test_every_scene_message_validates_against_foxglove_schema(tmp_path: Path, scenario: str, flags: list):
    log, out = tmp_path / "sim.mcap", tmp_path / "estimates.mcap"
    simulate = [contactid_binary(), "simulate", "--scenario", scenario, "--duration", "4", "--quiet", "-o", log]
    subprocess.run(simulate, check=True)
    run = subprocess.run([contactid_binary(), "estimate", log, "-o", out, "--quiet"] + flags, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    official = json.loads(FOXGLOVE_SCENE_SCHEMA.read_text())
    validator = jsonschema.validators.validator_for(official)(official)
    kinds = set()
    with open(out, "rb") as f:
        scenes = list(make_reader(f).iter_messages(topics=["/contact/scene"]))
    assert len(scenes) >= 150
    for schema, channel, message in scenes:
        assert (schema.name, schema.encoding, channel.message_encoding) == ("foxglove.SceneUpdate", "jsonschema", "json")
        assert json.loads(schema.data) == official, "the embedded schema is Foxglove's own"
        update = json.loads(message.data)
        errors = [e.message for e in validator.iter_errors(update)]
        assert not errors, errors[:3]
        for entity in update["entities"]:
            kinds |= {k for k in ("arrows", "spheres", "lines", "triangles") if entity[k]}
    assert {"arrows", "spheres"} <= kinds, kinds


def test_tf_carries_every_link_frame_as_pinocchio_places_it(tmp_path: Path, pin):
    robot = load_robot("iiwa14")
    twin = PinTwin(pin, URDFS["iiwa14"], robot)
    log, out = tmp_path / "sim.mcap", tmp_path / "estimates.mcap"
    subprocess.run([contactid_binary(), "simulate", "--duration", "2", "--quiet", "-o", log], check=True)
    run = subprocess.run([contactid_binary(), "estimate", log, "-o", out, "--quiet"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    states, transforms = {}, []
    with open(log, "rb") as f:
        for _, _, message, ros in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=["/joint_states"]
        ):
            by_name = dict(zip(ros.name, ros.position))
            states[message.log_time] = np.array([by_name[n] for n in robot.joint_names])
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        (channel,) = [c for c in reader.get_summary().channels.values() if c.topic == "/tf"]
        schema = reader.get_summary().schemas[channel.schema_id]
        assert (schema.name, schema.encoding, channel.message_encoding) == ("tf2_msgs/msg/TFMessage", "ros2msg", "cdr")
        for _, _, message, ros in reader.iter_decoded_messages(topics=["/tf"]):
            transforms.append((message.log_time, ros))
    assert len(transforms) >= 100  # 50 per second of log time, with the scenes
    base = twin.model.frames[1].name  # the URDF's root link, after pinocchio's universe
    for log_time, ros in transforms:
        twin.update(states[log_time])
        assert [t.child_frame_id for t in ros.transforms] == robot.link_names
        for t in ros.transforms:
            assert t.header.frame_id == base
            assert t.header.stamp.sec * 10**9 + t.header.stamp.nanosec == log_time
            placement = twin.data.oMf[twin.model.getFrameId(t.child_frame_id)]
            translation = t.transform.translation
            assert np.allclose([translation.x, translation.y, translation.z], placement.translation, atol=1e-9)
            r = t.transform.rotation
            expected = pin.Quaternion(placement.rotation)
            dot = abs(r.x * expected.x + r.y * expected.y + r.z * expected.z + r.w * expected.w)
            assert dot > 1 - 1e-12, (t.child_frame_id, dot)


def test_a_rosbag2_bag_opens_in_rosbags_and_holds_the_same_estimates(tmp_path: Path):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    log, plain, bag = tmp_path / "sim.mcap", tmp_path / "estimates.mcap", tmp_path / "estimates"
    subprocess.run([contactid_binary(), "simulate", "--duration", "2", "--quiet", "-o", log], check=True)
    for args in (["-o", plain], ["-o", bag, "--rosbag2", "--copy-inputs"]):
        run = subprocess.run([contactid_binary(), "estimate", log, "--quiet"] + args, capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in bag.iterdir()) == ["estimates_0.mcap", "metadata.yaml"]
    with open(bag / "estimates_0.mcap", "rb") as f:
        assert make_reader(f).get_header().profile == "ros2"
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    decoded = defaultdict(list)
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        for connection, log_time, raw in reader.messages():
            decoded[connection.topic].append((log_time, typestore.deserialize_cdr(raw, connection.msgtype)))
    assert types == {
        "/joint_states": "sensor_msgs/msg/JointState",
        "/external_torque": "sensor_msgs/msg/JointState",
        "/contact/estimate": "std_msgs/msg/String",
        "/contact/wrench": "geometry_msgs/msg/WrenchStamped",
        "/tf": "tf2_msgs/msg/TFMessage",
    }
    assert counts == {topic: len(messages) for topic, messages in decoded.items()}
    with open(plain, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        estimates = [(m.log_time, json.loads(m.data)) for _, _, m in reader.iter_messages(topics=["/contact/estimate"])]
    with open(plain, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        wrenches = [ros for _, _, _, ros in reader.iter_decoded_messages(topics=["/contact/wrench"])]
    assert [(t, json.loads(m.data)) for t, m in decoded["/contact/estimate"]] == estimates
    assert len(decoded["/contact/wrench"]) == len(wrenches) > 0
    for (_, ours), theirs in zip(decoded["/contact/wrench"], wrenches):
        assert (ours.wrench.force.x, ours.wrench.torque.z) == (theirs.wrench.force.x, theirs.wrench.torque.z)
    assert len(decoded["/joint_states"]) == 2000


def test_a_damaged_ros2_log_keeps_what_came_before(tmp_path: Path):
    robot = load_robot("iiwa14")
    log, out = tmp_path / "ros2.mcap", tmp_path / "estimates.mcap"
    write_ros2_log(log, robot, chunk_size=16 << 10)
    data = log.read_bytes()
    log.write_bytes(data[: len(data) * 2 // 3])
    run = subprocess.run(
        [contactid_binary(), "estimate", log, "-o", out, "--robot", URDFS["iiwa14"]],
        capture_output=True,
        text=True,
    )
    assert run.returncode != 0
    assert "at byte" in run.stderr, run.stderr
    assert "estimated" in run.stdout
    with open(out, "rb") as f:
        reader = make_reader(f)
        count = sum(1 for _ in reader.iter_messages(topics=["/contact/estimate"]))
    assert 0 < count < 300
