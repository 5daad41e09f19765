"""The zenoh bridge from Python: an eclipse-zenoh session on loopback reads the plant's state as ROS 2 CDR
(decoded with rosbags' ROS 2 Humble typestore, and byte-identical when re-encoded by it), and a command
published from Python is applied by the plant.

Needs the release binary `tspvc-bridge` (`cargo build --release -p tspvc-bridge`); its absence is a failure.
Every process started here is stopped (SIGINT, then kill) when its test ends; every wait is bounded.
"""

from __future__ import annotations

import json
import math
import os
import queue
import signal
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import zenoh
from rosbags.typesys import Stores, get_typestore

BRIDGE_HINT = "cargo build --release -p tspvc-bridge"
TS = get_typestore(Stores.ROS2_HUMBLE)
JOINT_STATE = "sensor_msgs/msg/JointState"
POSE = "geometry_msgs/msg/PoseStamped"
TWIST = "geometry_msgs/msg/TwistStamped"
NAMES = [f"panda_joint{i}" for i in range(1, 8)]
QR = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, math.pi / 4]  # the plant's default start (the Panda's ready pose)
TAU_MAX = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]


@pytest.fixture(scope="module")
def bridge_bin(repo_root: Path) -> Path:
    """The release `tspvc-bridge` binary (or $TSPVC_BRIDGE_BIN)."""
    env = os.environ.get("TSPVC_BRIDGE_BIN")
    if env:
        exe = Path(env)
    else:
        t = os.environ.get("CARGO_TARGET_DIR")
        target = (Path(t) if Path(t).is_absolute() else repo_root / t) if t else repo_root / "target"
        exe = target / "release" / "tspvc-bridge"
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        pytest.fail(f"tspvc-bridge not found at {exe}; build it with `{BRIDGE_HINT}`", pytrace=False)
    return exe


@contextmanager
def node(exe: Path, tmp: Path, name: str, *args: str):
    """A bridge process with stdout/stderr in files; yields (Popen, stdout path, stderr path)."""
    out, err = tmp / f"{name}.out", tmp / f"{name}.err"
    with open(out, "w") as fo, open(err, "w") as fe:
        p = subprocess.Popen([str(exe), *args], stdout=fo, stderr=fe, stdin=subprocess.DEVNULL)
    try:
        yield p, out, err
    finally:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=15)


def stop(p: subprocess.Popen, out: Path) -> dict:
    """SIGINT, the exit code 0, and the summary JSON the node prints last."""
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=20) == 0
    lines = [l for l in out.read_text().splitlines() if l.startswith("{")]
    assert lines, f"no summary in {out}"
    return json.loads(lines[-1])


def open_session(*ports: int) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{p}" for p in ports]))
    return zenoh.open(conf)


def subscribe(s: zenoh.Session, key: str) -> tuple[object, queue.Queue]:
    q: queue.Queue = queue.Queue()
    sub = s.declare_subscriber(
        key,
        lambda sample: q.put(
            (
                bytes(sample.payload.to_bytes()),
                None if sample.attachment is None else bytes(sample.attachment.to_bytes()),
                str(sample.encoding),
            )
        ),
    )
    return sub, q


def get(q: queue.Queue, timeout: float = 20.0):
    try:
        return q.get(timeout=timeout)
    except queue.Empty:
        pytest.fail(f"no sample within {timeout} s", pytrace=False)


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def quat_to_matrix(x, y, z, w) -> np.ndarray:
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_python_subscriber_decodes_the_state_as_ros2_cdr(bridge_bin, tmp_path):
    port = 18101
    with node(bridge_bin, tmp_path, "plant", "plant", "--listen", f"tcp/127.0.0.1:{port}") as (p, out, err):
        s = open_session(port)
        try:
            subs = {k: subscribe(s, f"tspvc/panda/{k}") for k in ("joint_states", "tcp_pose", "tcp_twist")}
            js_raw, _, js_enc = get(subs["joint_states"][1])
            pose_raw, pose_att, pose_enc = get(subs["tcp_pose"][1])
            tw_raw, _, _ = get(subs["tcp_twist"][1])
        finally:
            s.close()
        summary = stop(p, out)

    assert js_raw[:4] == b"\x00\x01\x00\x00"  # CDR_LE encapsulation
    assert js_enc.startswith("application/cdr") and JOINT_STATE in js_enc
    js = TS.deserialize_cdr(js_raw, JOINT_STATE)
    assert list(js.name) == NAMES
    np.testing.assert_array_equal(js.position, QR)
    np.testing.assert_array_equal(js.velocity, np.zeros(7))
    np.testing.assert_array_equal(js.effort, np.zeros(7))
    assert stamp_ns(js) == 0  # simulated time, lockstep plant before the first command
    assert bytes(TS.serialize_cdr(js, JOINT_STATE)) == js_raw, "not byte-identical to rosbags' encoding"

    pose = TS.deserialize_cdr(pose_raw, POSE)
    assert pose.header.frame_id == "base" and POSE in pose_enc
    o = pose.pose.orientation
    assert abs(math.sqrt(o.x**2 + o.y**2 + o.z**2 + o.w**2) - 1.0) < 1e-12 and o.w >= 0.0
    assert bytes(TS.serialize_cdr(pose, POSE)) == pose_raw
    # The optional attachment: the exact rotation matrix, row-major float64 LE, equal to the quaternion's.
    assert pose_att is not None and len(pose_att) == 72
    r_exact = np.frombuffer(pose_att, dtype="<f8").reshape(3, 3)
    np.testing.assert_allclose(quat_to_matrix(o.x, o.y, o.z, o.w), r_exact, atol=1e-12)
    p_tcp = np.array([pose.pose.position.x, pose.pose.position.y, pose.pose.position.z])
    assert 0.2 < np.linalg.norm(p_tcp) < 1.0  # the Panda's TCP in the ready pose

    tw = TS.deserialize_cdr(tw_raw, TWIST)
    assert stamp_ns(tw) == stamp_ns(pose) == stamp_ns(js)
    assert bytes(TS.serialize_cdr(tw, TWIST)) == tw_raw
    assert [tw.twist.linear.x, tw.twist.angular.z] == [0.0, 0.0]  # at rest
    assert summary["counters"]["malformed"] == 0


def command(stamp: int, effort: list[float]) -> bytes:
    h = TS.types["std_msgs/msg/Header"]
    t = TS.types["builtin_interfaces/msg/Time"]
    msg = TS.types[JOINT_STATE](
        header=h(stamp=t(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000), frame_id=""),
        name=NAMES,
        position=np.array([], dtype=np.float64),
        velocity=np.array([], dtype=np.float64),
        effort=np.array(effort, dtype=np.float64),
    )
    return bytes(TS.serialize_cdr(msg, JOINT_STATE))


def next_state_after(q: queue.Queue, after: int, timeout: float = 20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            raw, _, _ = q.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            break
        js = TS.deserialize_cdr(raw, JOINT_STATE)
        if stamp_ns(js) > after:
            return js
    pytest.fail(f"no state after stamp {after} ns within {timeout} s", pytrace=False)


def test_python_command_is_applied_by_the_plant(bridge_bin, tmp_path):
    port = 18102
    with node(bridge_bin, tmp_path, "plant", "plant", "--listen", f"tcp/127.0.0.1:{port}",
              "--command-timeout-ms", "20000") as (p, out, err):
        s = open_session(port)
        try:
            sub, states = subscribe(s, "tspvc/panda/joint_states")
            first = TS.deserialize_cdr(get(states)[0], JOINT_STATE)
            s0 = stamp_ns(first)
            # A command answering that state (lockstep: the plant steps once on it).
            tau = [5.0, -3.0, 2.0, 1.0, 0.5, -0.5, 0.25]
            s.put("tspvc/panda/effort_command", command(s0, tau))
            second = next_state_after(states, s0)
            # A command beyond the limits is clamped; garbage is dropped and counted.
            s.put("tspvc/panda/effort_command", b"\x00\x01\x00\x00 this is not a JointState")
            s.put("tspvc/panda/effort_command", command(stamp_ns(second), [500.0, 0, 0, 0, 0, 0, -50.0]))
            third = next_state_after(states, stamp_ns(second))
        finally:
            s.close()
        summary = stop(p, out)

    assert stamp_ns(second) == s0 + 1_000_000  # one 1 ms step of simulated time
    np.testing.assert_array_equal(second.effort, tau)  # the applied torque is reported back
    assert np.any(second.velocity != 0.0) and np.any(second.position != first.position)
    np.testing.assert_array_equal(third.effort, [TAU_MAX[0], 0, 0, 0, 0, 0, -TAU_MAX[6]])
    c = summary["counters"]
    assert c["commands"] == 2 and c["steps"] == 2
    assert c["clamped"] == 1
    assert c["malformed"] == 1
    assert summary["error"] is None
