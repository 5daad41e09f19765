"""The study's files (issue 4): study.json, report.md, one readable MCAP file per run, non-empty plots."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import pytest
from mcap.reader import make_reader

TICK_TOPICS = {
    "/tspvc/joint_states": "tspvc.JointState",
    "/tspvc/effort_command": "tspvc.EffortCommand",
    "/tspvc/tcp_desired": "foxglove.PoseInFrame",
    "/tspvc/tcp_measured": "foxglove.PoseInFrame",
    "/tspvc/diagnostics": "tspvc.Diagnostics",
    "/tf": "foxglove.FrameTransform",
}


@pytest.fixture(scope="module")
def study_dir(run_tspvc, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("study")
    r = run_tspvc("study", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    return out


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_study_json_lists_every_run_and_its_files(study_dir: Path):
    j = json.loads((study_dir / "study.json").read_text())
    assert len(j["scenarios"]) == 2
    for sc in j["scenarios"]:
        assert len(sc["runs"]) == 6
        assert {(r["controller"], r["pvc"]) for r in sc["runs"]} == {(c, p) for c in (1, 2, 3) for p in (False, True)}
        for r in sc["runs"]:
            kinds = {Path(f).suffix for f in r["files"]}
            assert kinds == {".mcap", ".png", ".svg"}, r["files"]
            for f in r["files"]:
                assert (study_dir / f).stat().st_size > 1000, f
        assert any(f.endswith("_path.png") for f in sc["files"])
    report = (study_dir / "report.md").read_text()
    assert "Table I" in report and "Table II" in report and "reproduced" in report
    for line in report.splitlines():
        if line.startswith("![") and "](" in line:
            target = line.split("](", 1)[1].rstrip(")")
            assert (study_dir / target).is_file(), f"report.md links a missing file {target}"


def test_every_mcap_file_reads_back_with_every_channel(study_dir: Path):
    j = json.loads((study_dir / "study.json").read_text())
    files = [f for sc in j["scenarios"] for r in sc["runs"] for f in r["files"] if f.endswith(".mcap")]
    assert len(files) == 12
    for name in files:
        with open(study_dir / name, "rb") as fh:
            reader = make_reader(fh)
            summary = reader.get_summary()
            channels = {c.topic: c for c in summary.channels.values()}
            assert set(channels) == set(TICK_TOPICS) | {"/robot_description"}, name
            rd = channels["/robot_description"]
            rd_schema = summary.schemas[rd.schema_id]
            assert (rd_schema.name, rd_schema.encoding, rd.message_encoding) == (
                "std_msgs/msg/String",
                "ros2msg",
                "cdr",
            )
            for topic, schema_name in TICK_TOPICS.items():
                ch = channels[topic]
                schema = summary.schemas[ch.schema_id]
                assert schema.name == schema_name and schema.encoding == "jsonschema" and ch.message_encoding == "json"
                json.loads(schema.data)  # the schema is JSON
            counts = {t: 0 for t in [*TICK_TOPICS, "/robot_description"]}
            last = {}
            links = set()
            for schema, channel, message in reader.iter_messages():
                counts[channel.topic] += 1
                last[channel.topic] = message
                if channel.topic == "/tf":
                    links.add(json.loads(message.data)["child_frame_id"])
            ticks = counts["/tspvc/joint_states"]
            assert ticks > 500, name
            # /tf: the two TCP frames and the arm's 7 links and flange every tick.
            for topic in TICK_TOPICS:
                assert counts[topic] == (10 * ticks if topic == "/tf" else ticks), (name, topic, counts)
            assert counts["/robot_description"] == 1
            # The URDF (a CDR string: 4-byte header, uint32 length with the NUL, the bytes) names every link.
            data = last["/robot_description"].data
            n = int.from_bytes(data[4:8], "little")
            urdf = data[8 : 8 + n - 1].decode()
            assert urdf.startswith("<?xml") and "<robot" in urdf
            for link in links - {"tcp_measured", "tcp_desired"}:
                assert f'<link name="{link}"' in urdf, link
            assert len(links) == 10, links
            js = json.loads(last["/tspvc/joint_states"].data)
            assert len(js["position"]) == 7 and len(js["velocity"]) == 7 and len(js["effort_applied"]) == 7
            pose = json.loads(last["/tspvc/tcp_desired"].data)
            o = pose["pose"]["orientation"]
            assert abs(o["x"] ** 2 + o["y"] ** 2 + o["z"] ** 2 + o["w"] ** 2 - 1) < 1e-9
            # The diagnostics end on the path's end, s = 1.
            d = json.loads(last["/tspvc/diagnostics"].data)
            assert d["phase"] == "done" and d["s"] == 1.0, d


def test_plots_are_non_empty_images(study_dir: Path):
    pngs = sorted(study_dir.glob("*.png"))
    assert len(pngs) == 14  # 12 signal plots and 2 path plots
    for p in pngs:
        assert png_size(p) == (1200, 900), p
        assert p.stat().st_size > 20_000, f"{p} looks empty"
        svg = p.with_suffix(".svg").read_text()
        assert svg.startswith("<svg") or "<svg" in svg[:200]


def test_a_run_records_its_events_the_identification_and_the_safety_stop(run_tspvc, tmp_path: Path):
    """`tspvc run --safety-stop` without PVC: the robot's reflex stops the path (the nominal profile asks joint
    1 for more than its velocity limit); the MCAP file carries the load identification and the stop on
    /tspvc/events as foxglove.Log messages, and --json the stop."""
    out = tmp_path / "run"
    r = run_tspvc("run", "--safety-stop", "--pvc", "false", "--identify-load", "false", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "stopped: joint" in r.stdout, r.stdout
    r2 = run_tspvc("run", "--safety-stop", "--out", str(tmp_path / "robust"))
    assert r2.returncode == 0, r2.stderr
    assert "load identified at rest" in r2.stdout, r2.stdout
    for d, want in ((out, ["stopped: joint"]), (tmp_path / "robust", ["load identified at rest"])):
        (mcap,) = list(d.glob("*.mcap"))
        with open(mcap, "rb") as fh:
            reader = make_reader(fh)
            summary = reader.get_summary()
            ch = [c for c in summary.channels.values() if c.topic == "/tspvc/events"]
            assert len(ch) == 1, [c.topic for c in summary.channels.values()]
            assert summary.schemas[ch[0].schema_id].name == "foxglove.Log"
            msgs = [json.loads(m.data) for _, c, m in reader.iter_messages(topics=["/tspvc/events"])]
        for w in want:
            assert any(m["message"].startswith(w) for m in msgs), msgs
        for m in msgs:
            assert m["level"] in (2, 3, 4) and m["name"] == "tspvc run"
    j = json.loads(run_tspvc("run", "--safety-stop", "--pvc", "false", "--no-files", "--json").stdout)
    assert j["completed"] is False
    st = j["stopped"]
    assert st["kind"] == "velocity" and 0 < st["s"] < 1 and abs(st["value"]) > st["limit"], st
