"""config/foxglove/railvib_layout.json: a Foxglove layout whose panels, topics and message paths
exist — in the layout tree, in our .msg definitions and in a bag the project records over DDS."""
import json
import re
import subprocess
import sys
import time

import pytest
import yaml

from railvib import topics
from railvib.io.msg_schema import load_spec
from tests.conftest import ROOT, stop

LAYOUT = ROOT / "config/foxglove/railvib_layout.json"
SENSORS = ROOT / "config/sensors/world_tram_line.yaml"
#: Foxglove's built-in panel types this layout may use (the part of a panel id before "!")
PANEL_TYPES = {"Plot", "Table", "RawMessages", "DiagnosticSummary", "DiagnosticStatusPanel"}
NUMERIC = {"float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
           "byte", "char", "bool"}


def load_layout():
    def no_duplicates(pairs):
        keys = [k for k, _ in pairs]
        assert len(keys) == len(set(keys)), f"duplicate keys {keys}"
        return dict(pairs)
    return json.loads(LAYOUT.read_text(), object_pairs_hook=no_duplicates)


def leaves(node):
    """Panel ids of a layout tree (a panel id, or {first, second, direction, splitPercentage})."""
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"first", "second", "direction"} and node["direction"] in ("row", "column"), node
    assert 0 < node.get("splitPercentage", 50) < 100
    return leaves(node["first"]) + leaves(node["second"])


def topic_type(topic):
    if topic.startswith(topics.PREVIEW_PREFIX):
        return topics.PREVIEW_TYPE
    if topic.startswith(topics.SENSOR_PREFIX):
        return topics.SENSOR_TYPE
    return topics.TOPIC_TYPES[topic]


_STEP = re.compile(r'\.(?P<name>[A-Za-z_]\w*)(?:\[(?P<index>\d+|:)\])?(?:\{(?P<filter>[^}]*)\})?')


def parse_path(path):
    """A Foxglove message path: (topic, topic filter, [(field, index, filter), ...]); a filter is
    (field, value) from ``{field=="text"}`` or ``{field==number}``; index an int, ":" or None."""
    m = re.match(r"(?P<topic>/[A-Za-z0-9_/]+?)(?:\{(?P<filter>[^}]*)\})?(?=\.)", path)
    assert m, f"{path}: no topic"
    steps, pos = [], m.end()
    while pos < len(path):
        s = _STEP.match(path, pos)
        assert s, f"{path}: cannot parse at {path[pos:]!r}"
        steps.append((s["name"], None if s["index"] is None else s["index"] if s["index"] == ":" else int(s["index"]),
                      _filter(s["filter"], path)))
        pos = s.end()
    return m["topic"], _filter(m["filter"], path), steps


def _filter(text, path):
    if text is None:
        return None
    f = re.fullmatch(r'\s*(\w+)\s*==\s*(?:"([^"]*)"|(-?\d+(?:\.\d+)?))\s*', text)
    assert f, f"{path}: filter {{{text}}} is not field==value"
    return f[1], f[2] if f[2] is not None else float(f[3])


def resolve_type(path):
    """Walk the path through the .msg fields; the leaf's primitive type, with checks on the way."""
    topic, tfilter, steps = parse_path(path)
    type_name = topic_type(topic)
    spec = load_spec(type_name)
    if tfilter:
        assert tfilter[0] in {f.name for f in spec.fields}, f"{path}: {type_name} has no field {tfilter[0]}"
    leaf = None
    for i, (name, index, flt) in enumerate(steps):
        fields = {f.name: f for f in spec.fields}
        assert name in fields, f"{path}: {spec.base_type} has no field {name!r} (fields: {sorted(fields)})"
        t = fields[name].type
        assert (index is not None) == bool(t.is_array), f"{path}: {name} is {'an array' if t.is_array else 'not an array'}"
        last = i == len(steps) - 1
        if t.is_primitive_type():
            assert last and flt is None, f"{path}: {name} is a {t.type}, nothing below it"
            leaf = t.type
        else:
            spec = load_spec(f"{t.pkg_name}/msg/{t.type}")
            if flt:
                assert flt[0] in {f.name for f in spec.fields}, f"{path}: {t.type} has no field {flt[0]}"
            assert not last, f"{path}: ends on a message ({t.type}), not a value"
    return leaf


def evaluate(path, msg):
    """The values the path selects in a decoded message (an mcap_ros2 object)."""
    topic, tfilter, steps = parse_path(path)
    if tfilter and getattr(msg, tfilter[0]) != tfilter[1]:
        return []
    values = [msg]
    for name, index, flt in steps:
        nxt = []
        for v in values:
            x = getattr(v, name)
            items = list(x) if index == ":" else [x[index]] if index is not None and index < len(x) else \
                [] if index is not None else [x]
            nxt += [it for it in items if flt is None or getattr(it, flt[0]) == flt[1]]
        values = nxt
    return values


def panels(layout, kind):
    return {pid: c for pid, c in layout["configById"].items() if pid.split("!")[0] == kind}


def plot_paths(layout):
    return [p["value"] for c in panels(layout, "Plot").values() for p in c["paths"]]


def test_layout_parses_and_every_panel_in_the_tree_has_a_config():
    layout = load_layout()
    assert set(layout) >= {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
    ids = leaves(layout["layout"])
    assert len(ids) == len(set(ids)), "a panel appears twice in the tree"
    assert set(ids) == set(layout["configById"]), "panels in the tree and configs differ"
    for pid in ids:
        kind, sep, suffix = pid.partition("!")
        assert sep and suffix.isalnum() and kind in PANEL_TYPES, f"panel id {pid!r}: expected <type>!<id>"
    for c in panels(layout, "Plot").values():
        assert c["paths"] and all(p["enabled"] and p["timestampMethod"] in ("headerStamp", "receiveTime")
                                  for p in c["paths"])


def test_layout_has_kb_ppv_preview_plots_alarm_table_and_diagnostics():
    layout = load_layout()
    paths = plot_paths(layout)
    ends = {(parse_path(p)[0], parse_path(p)[2][-1][0]) for p in paths}
    sensors = yaml.safe_load(SENSORS.read_text())["sensors"]
    building = [s["id"] for s in sensors if s["id"] in ("foundation", "top_floor")]
    assert {(topics.METRICS, "kb_f"), (topics.METRICS, "ppv"), (topics.METRICS, "ppv_limit"), (topics.METRICS, "a_u")} <= ends
    for sid in building:
        assert (topics.preview_topic(sid), "v_m_s") in ends and (topics.preview_topic(sid), "kb_f") in ends
        for ax in next(s for s in sensors if s["id"] == sid)["axes"]:  # every axis, KB_F and PPV
            for q in ("kb_f", "ppv"):
                assert f'{topics.METRICS}{{sensor_id=="{sid}"}}.axes[:]{{axis=="{ax["axis"]}"}}.{q}' in paths
    assert any(c["topicPath"] == topics.ALARMS for c in panels(layout, "Table").values())
    assert any(c["topicPath"] == topics.ALARMS for c in panels(layout, "RawMessages").values())
    assert [c["topicToRender"] for c in panels(layout, "DiagnosticSummary").values()] == [topics.DIAGNOSTICS]


def test_every_plotted_path_exists_in_the_message_definitions():
    layout = load_layout()
    sensors = {s["id"]: [a["axis"] for a in s["axes"]] for s in yaml.safe_load(SENSORS.read_text())["sensors"]}
    for path in plot_paths(layout):
        assert resolve_type(path) in NUMERIC, f"{path}: not a number"
        topic, tfilter, steps = parse_path(path)
        sid = tfilter[1] if tfilter else topic[len(topics.PREVIEW_PREFIX):]
        assert sid in sensors, f"{path}: sensor {sid!r} is not in {SENSORS.name}"
        for name, index, flt in steps:
            if flt and flt[0] == "axis":
                assert flt[1] in sensors[sid], f"{path}: {sid} has no axis {flt[1]}"
            if isinstance(index, int):
                assert index < len(sensors[sid]), f"{path}: {sid} has {len(sensors[sid])} axes"
    for c in list(panels(layout, "Table").values()) + list(panels(layout, "RawMessages").values()):
        topic_type(c["topicPath"])   # a topic of ours


def test_the_checks_catch_bad_paths():
    with pytest.raises(AssertionError, match="has no field 'kb_fx'"):
        resolve_type('/railvib/metrics.axes[0].kb_fx')
    with pytest.raises(AssertionError, match="is an array"):
        resolve_type('/railvib/metrics.axes.kb_f')
    with pytest.raises(AssertionError, match="ends on a message"):
        resolve_type('/railvib/metrics.axes[:]{axis=="z"}')
    with pytest.raises(AssertionError, match="has no field sensor"):
        resolve_type('/railvib/metrics{sensor=="x"}.axes[0].kb_f')
    assert resolve_type("/railvib/preview/foundation.kb_f[2]") == "float32"
    assert resolve_type("/railvib/metrics.axes[0].kb_fmax") == "float64"


#: publishes the decimated preview of the layout's sensors if nobody does within 5 s (until the
#: comparator publishes them), the picture of the chunks it would send
PREVIEW_STANDIN = r"""
import sys, time
import rclpy
from railvib_msgs.msg import VibrationPreview
from nodes.ros_util import to_stamp
sensors = {s.split(":")[0]: s.split(":")[1].split(",") for s in sys.argv[1:]}
rclpy.init()
node = rclpy.create_node("preview_standin")
t_end = time.monotonic() + 5
while time.monotonic() < t_end:
    rclpy.spin_once(node, timeout_sec=0.1)
pubs = {sid: node.create_publisher(VibrationPreview, f"/railvib/preview/{sid}", 50) for sid in sensors
        if not node.count_publishers(f"/railvib/preview/{sid}")}
print("standing in for", sorted(pubs), flush=True)
try:
  while pubs:
    for sid, pub in pubs.items():
        n = len(sensors[sid])
        m = VibrationPreview(sensor_id=sid, axes=sensors[sid], interval_s=0.05, peak_m_s=[1e-4] * n, v_m_s=[0.0] * n,
                             kb_f=[0.01] * n)
        m.header.stamp = to_stamp(time.time())
        pub.publish(m)
    rclpy.spin_once(node, timeout_sec=0.05)
except Exception:   # stopped by the test (SIGTERM)
    pass
"""


def test_a_recorded_bag_holds_every_topic_of_the_layout(ros_env, tmp_path):
    from mcap_ros2.reader import read_ros2_messages
    layout = load_layout()
    sensors = {s["id"]: [a["axis"] for a in s["axes"]] for s in yaml.safe_load(SENSORS.read_text())["sensors"]}
    bags = tmp_path / "bags"

    def spawn(args, name):
        return subprocess.Popen([sys.executable, *args], env=ros_env, cwd=ROOT, stdout=open(tmp_path / f"{name}.log", "w"),
                                stderr=subprocess.STDOUT, text=True)
    procs = [spawn(["-m", "nodes.recorder", "--ros-args", "-p", f"bags_dir:={bags}", "-p", "campaign:=foxglove"], "recorder"),
             spawn(["-m", "nodes.sensor_driver", "--ros-args", "-p", f"sensors_file:={SENSORS}"], "daq"),
             spawn(["-m", "nodes.comparator", "--ros-args", "-p", "estimate_speed:=false"], "comparator"),
             spawn(["-c", PREVIEW_STANDIN, *(f"{k}:{','.join(v)}" for k, v in sensors.items())], "preview")]
    try:
        # the world's first tram passes 8 s in: its alarm ends the recording 3 s later
        echo = subprocess.run([sys.executable, "-m", "nodes.echo", topics.ALARMS, "--count", "1", "--timeout", "45"],
                              env=ros_env, cwd=ROOT, capture_output=True, text=True, timeout=90)
        assert echo.returncode == 0, echo.stderr + (tmp_path / "comparator.log").read_text()[-2000:]
        time.sleep(3.0)
    finally:
        for p in reversed(procs):
            stop(p)
    files = sorted(bags.glob("foxglove/*/*.mcap"))
    assert files, (tmp_path / "recorder.log").read_text()[-2000:]
    by_topic = {}
    for f in files:   # the mcap library reads the bag, not our reader
        for m in read_ros2_messages(str(f)):
            by_topic.setdefault(m.channel.topic, []).append(m.ros_msg)
    used = {parse_path(p)[0] for p in plot_paths(layout)} | \
        {c["topicPath"] for kind in ("Table", "RawMessages") for c in panels(layout, kind).values()} | \
        {c["topicToRender"] for c in panels(layout, "DiagnosticSummary").values()}
    missing = sorted(t for t in used if t not in by_topic and t != topics.PASSAGES)
    assert not missing, f"topics of the layout not in the bag: {missing} (bag: {sorted(by_topic)})"
    # every plotted path selects a number in the recorded messages
    for path in plot_paths(layout):
        values = [v for msg in by_topic[parse_path(path)[0]] for v in evaluate(path, msg)]
        assert values and all(isinstance(v, (int, float)) for v in values), f"{path}: nothing in the bag"
