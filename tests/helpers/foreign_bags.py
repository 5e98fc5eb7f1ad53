"""rosbag2 bags the way other ROS tools write them, by independent writers (not railvib's).

- :func:`rosbags_bag`: the ``rosbags`` writer (rosbag2 versions 8 and 9, sqlite3 or MCAP, file or
  per-message zstd compression), optionally split into several files, optionally with a metadata
  ``starting_time`` later than its first messages, or rewritten as a Humble bag (version 5, QoS as a
  YAML string, no message definitions in the .db3);
- :func:`mcap_ros2_bag`: the ``mcap-ros2-support`` writer: a Jazzy-style MCAP carrying its schemas
  (custom types included), no metadata.yaml.

Every bag holds ``/chatter`` (std_msgs/String), ``/imu`` (sensor_msgs/Imu) and ``/widget``
(``my_pkg/msg/Widget``, a custom type that is not installed here, with a nested custom type). The
functions return the JSON form of what they wrote, per topic, in order: what a reader must find.
"""
from __future__ import annotations

import pathlib
import shutil
import sqlite3

import numpy as np
import yaml

WIDGET_MSG = """# a custom type that is not installed here
std_msgs/Header header
string name
float64 mass_kg  # mass [kg]
int32[] counts
my_pkg/Part[] parts
"""
PART_MSG = """string label
float32 length_m
"""
WIDGET = "my_pkg/msg/Widget"
N_CHATTER, N_IMU, N_WIDGET = 20, 10, 10
T0_NS = 1_700_000_000 * 10**9


def widget_definition() -> str:
    """ros2msg text of my_pkg/msg/Widget with its dependencies (the form rosbag2 stores)."""
    from railvib.io.msg_schema import message_definition_text
    sep = "=" * 80
    return (WIDGET_MSG.rstrip("\n") + f"\n{sep}\nMSG: std_msgs/Header\n"
            + message_definition_text("std_msgs/msg/Header") + f"{sep}\nMSG: my_pkg/Part\n" + PART_MSG)


def _docs():
    """(topic, log_time_ns, JSON form) of every message, in log-time order."""
    out = []
    for k in range(N_CHATTER):
        out.append(("/chatter", T0_NS + k * 50_000_000, {"data": f"hello world {k}"}))
    for k in range(N_IMU):
        t = T0_NS + k * 100_000_000 + 1
        out.append(("/imu", t, {
            "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "imu_link"},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            "orientation_covariance": [float(k)] * 9,
            "angular_velocity": {"x": 0.01 * k, "y": 0.0, "z": -0.5},
            "angular_velocity_covariance": [0.0] * 9,
            "linear_acceleration": {"x": 0.0, "y": 0.25 * k, "z": 9.81},
            "linear_acceleration_covariance": [0.0] * 9}))
    for k in range(N_WIDGET):
        t = T0_NS + k * 100_000_000 + 2
        out.append(("/widget", t, {
            "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "w"},
            "name": f"widget {k}", "mass_kg": 1.5 * k, "counts": list(range(k)),
            "parts": [{"label": f"p{j}", "length_m": 0.5 * j} for j in range(k % 3)]}))
    return sorted(out, key=lambda x: x[1])


def expected() -> dict:
    """JSON form of every message written, per topic, in order."""
    exp = {}
    for topic, _t, doc in _docs():
        exp.setdefault(topic, []).append(doc)
    return exp


def expected_cdr() -> dict:
    """CDR bytes of every message written by :func:`rosbags_bag`, per topic, in order."""
    ts = _typestore()
    out = {}
    for topic, _t, doc in _docs():
        msg, msgtype = _rosbags_msg(ts, topic, doc)
        out.setdefault(topic, []).append(bytes(ts.serialize_cdr(msg, msgtype)))
    return out


def _typestore():
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register({**get_types_from_msg(WIDGET_MSG, WIDGET), **get_types_from_msg(PART_MSG, "my_pkg/msg/Part")})
    return ts


def _rosbags_msg(ts, topic, doc):
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]

    def hdr(h):
        return Header(stamp=Time(**h["stamp"]), frame_id=h["frame_id"])
    if topic == "/chatter":
        return T["std_msgs/msg/String"](data=doc["data"]), "std_msgs/msg/String"
    if topic == "/imu":
        V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
        return T["sensor_msgs/msg/Imu"](
            header=hdr(doc["header"]), orientation=Q(**doc["orientation"]),
            orientation_covariance=np.array(doc["orientation_covariance"]),
            angular_velocity=V(**doc["angular_velocity"]),
            angular_velocity_covariance=np.array(doc["angular_velocity_covariance"]),
            linear_acceleration=V(**doc["linear_acceleration"]),
            linear_acceleration_covariance=np.array(doc["linear_acceleration_covariance"])), "sensor_msgs/msg/Imu"
    Part = T["my_pkg/msg/Part"]
    return T[WIDGET](header=hdr(doc["header"]), name=doc["name"], mass_kg=doc["mass_kg"],
                     counts=np.array(doc["counts"], dtype=np.int32),
                     parts=[Part(**p) for p in doc["parts"]]), WIDGET


def _qos(durability: str):
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
    return [Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability[durability.upper()],
                QosTime(0, 0), QosTime(0, 0), QosLiveliness.AUTOMATIC, QosTime(0, 0), False)]


def _write_one(path, storage, version, compression, docs, durability):
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    ts = _typestore()
    w = Writer(path, version=version, storage_plugin={"mcap": StoragePlugin.MCAP,
                                                      "sqlite3": StoragePlugin.SQLITE3}[storage])
    if compression:
        w.set_compression({"file": CompressionMode.FILE, "message": CompressionMode.MESSAGE}[compression],
                          CompressionFormat.ZSTD)
    conns = {}
    with w:
        for topic, t_ns, doc in docs:
            msg, msgtype = _rosbags_msg(ts, topic, doc)
            if topic not in conns:
                qos = _qos(durability if topic == "/chatter" else "volatile")
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts, offered_qos_profiles=qos)
            w.write(conns[topic], t_ns, ts.serialize_cdr(msg, msgtype))


def rosbags_bag(path, storage="mcap", version=9, compression=None, split=1, start_late_ns=0,
                durability="transient_local", humble=False) -> dict:
    """Write the bag (see module docstring) with the rosbags writer; returns :func:`expected`.

    split: number of files (each written as a bag of its own, then joined as rosbag2 does);
    start_late_ns: metadata's starting_time that much later than the first message;
    humble: rewrite a sqlite3 version-8 bag as Humble writes it (version 5, no message definitions).
    """
    path = pathlib.Path(path)
    docs = _docs()
    size = -(-len(docs) // split)  # consecutive slices: each file covers its own span of time
    parts = [docs[i * size:(i + 1) * size] for i in range(split)]
    tmp = path.parent / (path.name + ".parts")
    infos = []
    for i, part in enumerate(parts):
        p = tmp / str(i) if split > 1 else path
        _write_one(p, storage, version, compression, part, durability)
        infos.append(yaml.safe_load((p / "metadata.yaml").read_text())["rosbag2_bagfile_information"])
    if split > 1:
        path.mkdir(parents=True)
        meta = infos[0]
        files, rel = [], []
        for i, info in enumerate(infos):
            src = tmp / str(i) / info["relative_file_paths"][0]
            dst = f"{path.name}_{i}{''.join(src.suffixes)}"
            shutil.move(src, path / dst)
            rel.append(dst)
            files.append({**info["files"][0], "path": dst})
        counts = {}
        for info in infos:
            for t in info["topics_with_message_count"]:
                name = t["topic_metadata"]["name"]
                counts.setdefault(name, {**t, "message_count": 0})["message_count"] += t["message_count"]
        meta.update(relative_file_paths=rel, files=files, message_count=len(docs),
                    topics_with_message_count=list(counts.values()))
        meta["duration"] = {"nanoseconds": docs[-1][1] - docs[0][1]}
        (path / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": meta}))
        shutil.rmtree(tmp)
    md_path = path / "metadata.yaml"
    md = yaml.safe_load(md_path.read_text())
    info = md["rosbag2_bagfile_information"]
    if start_late_ns:
        info["starting_time"]["nanoseconds_since_epoch"] += start_late_ns
        info["duration"]["nanoseconds"] -= start_late_ns
    if humble:
        assert storage == "sqlite3" and version == 8 and not compression
        info["version"] = 5
        info["ros_distro"] = "humble"
        for t in info["topics_with_message_count"]:
            t["topic_metadata"].pop("type_description_hash", None)
        for f in info["relative_file_paths"]:
            con = sqlite3.connect(path / f)
            con.executescript("DROP TABLE message_definitions; DROP TABLE metadata; "
                              "UPDATE schema SET schema_version = 3, ros_distro = 'humble';")
            con.commit()
            con.close()
    md_path.write_text(yaml.safe_dump(md))
    return expected()


def mcap_ros2_bag(path) -> dict:
    """A Jazzy-style MCAP (schemas in the file, ros2msg) by the mcap-ros2-support writer; no metadata.yaml."""
    from mcap_ros2.writer import Writer
    from railvib.io.msg_schema import message_definition_text
    path = pathlib.Path(path)
    path.mkdir(parents=True)
    with open(path / f"{path.name}_0.mcap", "wb") as fh:
        w = Writer(fh)
        schemas = {"/chatter": w.register_msgdef("std_msgs/msg/String",
                                                 message_definition_text("std_msgs/msg/String")),
                   "/imu": w.register_msgdef("sensor_msgs/msg/Imu", message_definition_text("sensor_msgs/msg/Imu")),
                   "/widget": w.register_msgdef(WIDGET, widget_definition())}
        for topic, t_ns, doc in _docs():
            msg = {k: v for k, v in doc.items()}
            w.write_message(topic, schemas[topic], msg, log_time=t_ns, publish_time=t_ns)
        w.finish()
    return expected()
