"""railvib up: campaign validation, and a crashed node restarted and reported on /diagnostics."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from railvib.campaign import load_campaign
from railvib.config import ConfigError
from tests.conftest import ROOT, start, stop
from tests.helpers.records import burst, sensors_yaml, write_csv


def campaign_yaml(path, sensors_file, extra=""):
    path.write_text(f"""campaign: test_up
nodes:
  - name: daq1
    node: sensor_driver
    params: {{sensors_file: {sensors_file}}}
  - name: comparator
    node: comparator
    params: {{line: 2, location: foundation}}
{extra}""")
    return path


@pytest.fixture
def two_node_campaign(tmp_path):
    t, v = burst(1024.0, 10.0, 1e-3)
    rec = write_csv(tmp_path / "rec.csv", t, {"z": v})
    sens = sensors_yaml(tmp_path / "sensors.yaml", rec, pace="realtime", loop=True)
    return campaign_yaml(tmp_path / "campaign.yaml", sens)


def test_crashed_node_is_restarted_and_reported(ros_env, two_node_campaign):
    up = subprocess.Popen([sys.executable, "-m", "railvib.cli", "up", str(two_node_campaign), "--duration", "40"],
                          env=ros_env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    diag = start(["-m", "nodes.echo", "/diagnostics", "--timeout", "40"], ros_env)
    lines = []
    try:
        pid = None
        t_end = time.monotonic() + 30
        while time.monotonic() < t_end and pid is None:  # wait until the comparator runs
            out = subprocess.run(["pgrep", "-f", "nodes.comparator --ros-args -r __node:=comparator"],
                                 capture_output=True, text=True).stdout.split()
            mine = [int(p) for p in out if _env_domain(int(p)) == ros_env["ROS_DOMAIN_ID"]]
            pid = mine[0] if mine else None
            time.sleep(0.2)
        assert pid, "comparator never started"
        time.sleep(2.0)
        os.kill(pid, signal.SIGKILL)
        t_end = time.monotonic() + 20
        while time.monotonic() < t_end:
            line = up.stdout.readline()
            lines.append(line)
            if "comparator restarted (1)" in line:
                break
        assert any("comparator restarted (1)" in x for x in lines), "".join(lines)
        time.sleep(3.0)
    finally:
        up.send_signal(signal.SIGINT)
        rest, _ = up.communicate(timeout=30)
        d_out, _ = stop(diag)
    assert up.returncode == 0, "".join(lines) + rest
    statuses = [s for line in d_out.splitlines() for s in json.loads(line)["msg"]["status"]]
    restarted = [s for s in statuses if s["name"].startswith("railvib up: comparator") and
                 any(kv["key"] == "restarts" and kv["value"] == "1" for kv in s["values"])]
    warn = [s for s in restarted if s["level"] == 1]  # WARN while it runs again
    assert any("restarted after exit code -9" in s["message"] for s in warn)
    assert any(s["name"] == "railvib up: comparator" and "restarted 1 times" in s["message"] for s in warn)
    assert "stopped" in rest
    # no node survives the supervisor
    left = subprocess.run(["pgrep", "-f", "__node:=comparator"], capture_output=True, text=True).stdout.split()
    assert not [p for p in left if _env_domain(int(p)) == ros_env["ROS_DOMAIN_ID"]]


def _env_domain(pid):
    try:
        with open(f"/proc/{pid}/environ", "rb") as fh:
            for kv in fh.read().split(b"\0"):
                if kv.startswith(b"ROS_DOMAIN_ID="):
                    return kv.split(b"=", 1)[1].decode()
    except OSError:
        return None
    return None


@pytest.mark.parametrize("body, field, expected", [
    ("campaign: x\nnodes:\n  - node: teleporter\n", "nodes[0].node", "one of comparator, recorder, sensor_driver, simulator"),
    ("campaign: x\nnodes:\n  - node: comparator\n    params: {line: two}\n", "nodes[0].params.line", "an integer"),
    ("campaign: x\nnodes:\n  - node: comparator\n    params: {lines: 2}\n", "nodes[0].params.lines", "unknown field"),
    ("campaign: x\nnodes:\n  - node: sensor_driver\n", "nodes[0].params.sensors_file", "missing"),
    ("nodes: []\n", "campaign", "missing"),
    ("campaign: x\nnodes: [\n", None, "valid YAML"),
])
def test_bad_campaign_is_one_line_naming_file_and_field(tmp_path, body, field, expected):
    path = tmp_path / "c.yaml"
    path.write_text(body)
    with pytest.raises(ConfigError) as exc:
        load_campaign(path)
    msg = str(exc.value)
    assert str(path) in msg and expected in msg and (field is None or f"'{field}'" in msg), msg
    out = subprocess.run([sys.executable, "-m", "railvib.cli", "up", str(path)], capture_output=True, text=True,
                         cwd=ROOT)
    assert out.returncode == 2 and out.stderr.strip() == f"railvib up: {msg}"


def test_missing_campaign_file(tmp_path):
    out = subprocess.run([sys.executable, "-m", "railvib.cli", "up", str(tmp_path / "nope.yaml")],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "nope.yaml" in out.stderr and "not found" in out.stderr


def test_campaign_checks_the_files_and_values_its_nodes_would_refuse(tmp_path):
    sens = tmp_path / "s.yaml"
    sens.write_text("device: d\nbackend: {type: udp, port: 9}\nsensors:\n  - id: g\n    kind: geophone\n"
                    "    axes: [{axis: z, channel: EHZ, calibration: {input: velocty}}]\n")
    c = tmp_path / "c.yaml"
    c.write_text(f"campaign: x\nnodes:\n  - {{node: sensor_driver, params: {{sensors_file: {sens}}}}}\n")
    with pytest.raises(ConfigError, match=r"s.yaml: field 'sensors\[0\].axes\[0\].calibration.input'"):
        load_campaign(c)
    c.write_text("campaign: x\nnodes:\n  - {node: simulator, params: {speed_kmh: -5}}\n")
    with pytest.raises(ConfigError, match=r"'nodes\[0\].params.speed_kmh': expected a speed"):
        load_campaign(c)
    c.write_text("campaign: x\nnodes:\n  - {node: simulator, params: {vehicle: no_such_tram}}\n")
    with pytest.raises(ConfigError, match="no_such_tram"):
        load_campaign(c)
    c.write_text("campaign: x\nnodes:\n  - {node: comparator, params: {location: roof}}\n")
    with pytest.raises(ConfigError, match=r"'nodes\[0\].params'.*roof"):
        load_campaign(c)
