"""The bridge's MCAP recording read back with the Python `mcap` package: a lockstep run (plant, controller,
recorder as three processes on loopback; the recorder finds the controller by zenoh gossip through the
plant), the recorder stopped with SIGINT, then every channel, its schema and its message count checked, the
CDR messages decoded with a typestore built from the file's own ros2msg schemas, the JSON ones parsed.

Needs the release binary `tspvc-bridge` (`cargo build --release -p tspvc-bridge`).
"""

from __future__ import annotations

import json
import time

import pytest
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from test_bridge_python import bridge_bin, node, stop  # noqa: F401  (fixture and helpers)

P = "/tspvc/panda/"
CDR = {
    P + "joint_states": "sensor_msgs/msg/JointState",
    P + "effort_command": "sensor_msgs/msg/JointState",
    P + "tcp_pose": "geometry_msgs/msg/PoseStamped",
    P + "tcp_twist": "geometry_msgs/msg/TwistStamped",
}
JSON_SCHEMA = {
    P + "diagnostics": "tspvc.Diagnostics",
    P + "tcp_measured": "foxglove.PoseInFrame",
    P + "tcp_desired": "foxglove.PoseInFrame",
    "/tf": "foxglove.FrameTransform",
}
SEPARATOR = "=" * 80


def typestore_from_schema(name: str, text: str):
    """A typestore holding `name` and its dependencies, parsed from an MCAP ros2msg schema."""
    ts = get_typestore(Stores.EMPTY)
    types = {}
    parts = text.split(SEPARATOR + "\n")
    types.update(get_types_from_msg(parts[0], name))
    for part in parts[1:]:
        first, _, body = part.partition("\n")
        assert first.startswith("MSG: "), first
        dep = first[5:].strip()
        pkg, _, msg = dep.partition("/")
        types.update(get_types_from_msg(body, f"{pkg}/msg/{msg}"))
    ts.register(types)
    return ts


def test_recorded_mcap_has_every_channel_schema_and_count(bridge_bin, tmp_path):
    port = 18111
    ep = f"tcp/127.0.0.1:{port}"
    mcap_path = tmp_path / "run.mcap"
    with node(bridge_bin, tmp_path, "plant", "plant", "--listen", ep, "--command-timeout-ms", "20000") as (
        p, p_out, _), node(bridge_bin, tmp_path, "record", "record", "--connect", ep, "--out",
                           str(mcap_path)) as (r, r_out, r_err):
        time.sleep(1.0)  # the recorder is linked to the plant before the run starts
        with node(bridge_bin, tmp_path, "controller", "controller", "--connect", ep, "--json",
                  "--state-timeout-ms", "20000", "--record", str(tmp_path / "ticks.mcap")) as (c, c_out, c_err):
            assert c.wait(timeout=90) == 0, c_err.read_text()
        report = json.loads(c_out.read_text())
        time.sleep(0.5)
        rec = stop(r, r_out)
        stop(p, p_out)

    commands = report["counters"]["commands"]
    assert report["metrics"]["completed"] and commands > 1000
    with open(mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "the file has no summary section (not finalised)"
        channels = {ch.topic: ch for ch in summary.channels.values()}
        schemas = summary.schemas
        counts = {channels_by_id.topic: n for channels_by_id, n in
                  ((summary.channels[i], n) for i, n in summary.statistics.channel_message_counts.items())}
        for topic, ty in CDR.items():
            ch = channels[topic]
            assert ch.message_encoding == "cdr"
            assert schemas[ch.schema_id].name == ty and schemas[ch.schema_id].encoding == "ros2msg"
        for topic, name in JSON_SCHEMA.items():
            ch = channels[topic]
            assert ch.message_encoding == "json"
            assert schemas[ch.schema_id].name == name and schemas[ch.schema_id].encoding == "jsonschema"
            assert json.loads(schemas[ch.schema_id].data)["type"] == "object"
        assert channels[P + "status/plant"].message_encoding == "json"

        # Counts: every command and diagnostics message of the run; one derived message per source message.
        assert counts[P + "effort_command"] == commands
        assert counts[P + "diagnostics"] == commands
        assert counts[P + "tcp_desired"] == counts[P + "diagnostics"]
        assert counts[P + "joint_states"] >= commands + 1
        assert counts[P + "tcp_pose"] == counts[P + "joint_states"] == counts[P + "tcp_twist"]
        assert counts[P + "tcp_measured"] == counts[P + "tcp_pose"]
        assert counts["/tf"] == counts[P + "tcp_measured"] + counts[P + "tcp_desired"]
        assert counts == rec["messages"], "the recorder's own tally"

        # Every message decodes with the schema the file carries.
        stores = {t: typestore_from_schema(ty, schemas[channels[t].schema_id].data.decode()) for t, ty in CDR.items()}
        seen: dict[str, int] = {}
        frames = set()
        for schema, channel, message in reader.iter_messages():
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            if channel.topic in CDR:
                m = stores[channel.topic].deserialize_cdr(message.data, CDR[channel.topic])
                if channel.topic == P + "effort_command":
                    assert len(m.effort) == 7 and len(m.name) == 7 and len(m.position) == 0
            else:
                v = json.loads(message.data)
                if channel.topic == "/tf":
                    frames.add(v["child_frame_id"])
                    assert v["parent_frame_id"] == "base"
                elif channel.topic == P + "diagnostics":
                    assert {"s", "s_dot", "s_ddot", "gamma", "s_ddot_min", "s_ddot_max", "feasible",
                            "phase", "p_d", "q_d", "stage", "timestamp"} <= v.keys()
            assert message.log_time > 0
        assert seen == counts
        assert frames == {"tcp_measured", "tcp_desired"}

    # The controller's own recording (--record): tspvc-record's tick channels, one tick per command, and the
    # arm: its URDF once on /robot_description and its 7 links and flange on /tf every tick.
    with open(tmp_path / "ticks.mcap", "rb") as f:
        s2 = make_reader(f).get_summary()
        n2 = {s2.channels[i].topic: n for i, n in s2.statistics.channel_message_counts.items()}
    assert n2["/tspvc/joint_states"] == commands == n2["/tspvc/effort_command"] == n2["/tspvc/diagnostics"]
    assert n2["/tf"] == (2 + 8) * commands
    assert n2["/robot_description"] == 1
    assert {s2.schemas[c.schema_id].name for c in s2.channels.values()} == {
        "tspvc.JointState", "tspvc.EffortCommand", "foxglove.PoseInFrame", "tspvc.Diagnostics",
        "foxglove.FrameTransform", "std_msgs/msg/String"}
