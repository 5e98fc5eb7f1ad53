"""Two hosts over DDS (issue 11 item 7): a sensor host and a monitoring host in two network
namespaces joined by a veth pair. ``railvib up`` runs the sensor_driver on one and comparator +
recorder on the other, each campaign setting the ROS domain, the discovery range and the peers;
every chunk reaches the bag, and the alarms reach the sensor host."""
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT
from tests.helpers.records import burst, sensors_yaml, write_csv


def _ip(*args, check=True):
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


@pytest.fixture
def two_hosts():
    """(ns_a, addr_a, ns_b, addr_b): two namespaces, a veth between them, lo and the link up."""
    if shutil.which("ip") is None:
        pytest.skip("two hosts: the 'ip' command (iproute2) is not installed")
    tag = f"{os.getpid() % 10000}"
    ns_a, ns_b = f"rvA{tag}", f"rvB{tag}"
    x, y = 1 + os.getpid() % 250, 1 + (os.getpid() // 250) % 250
    addr_a, addr_b = f"10.{x}.{y}.1", f"10.{x}.{y}.2"
    made = []
    try:
        for ns in (ns_a, ns_b):
            r = _ip("netns", "add", ns, check=False)
            if r.returncode != 0:
                pytest.skip(f"two hosts: 'ip netns add' is not permitted here ({r.stderr.strip()})")
            made.append(ns)
        _ip("link", "add", f"{ns_a}v", "type", "veth", "peer", "name", f"{ns_b}v")
        for ns, dev, addr in ((ns_a, f"{ns_a}v", addr_a), (ns_b, f"{ns_b}v", addr_b)):
            _ip("link", "set", dev, "netns", ns)
            _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up", "multicast", "on")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield ns_a, addr_a, ns_b, addr_b
    finally:
        for ns in made:   # deleting a namespace deletes its end of the veth, and so the pair
            _ip("netns", "del", ns, check=False)


def _in_ns(ns, args, env, **kw):
    return subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, *args], env=env, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


@pytest.mark.parametrize("discovery", ["subnet", "static_peers"])
def test_sensor_host_and_monitoring_host_over_a_veth_pair(ros_env, tmp_path, two_hosts, discovery):
    ns_a, addr_a, ns_b, addr_b = two_hosts
    fs, duration = 1024.0, 8.0
    t, v = burst(fs, duration, 8e-3, f_hz=8.0, at_s=4.0)   # 8 mm/s: above the DIN 4150-3 line 2 limit
    sens = sensors_yaml(tmp_path / "s.yaml", write_csv(tmp_path / "rec.csv", t, {"z": v}), sensor_id="geo1")
    domain = ros_env["ROS_DOMAIN_ID"]

    def ros(peer):
        if discovery == "subnet":
            return "discovery_range: subnet\n"
        return f"discovery_range: localhost\nstatic_peers: [{peer}]\n"
    camp_a = tmp_path / "sensor_host.yaml"
    camp_a.write_text(f"campaign: two_hosts\nros_domain_id: {domain}\n{ros(addr_b)}nodes:\n"
                      f"  - {{name: daq1, node: sensor_driver, params: {{sensors_file: {sens}}}}}\n")
    camp_b = tmp_path / "monitoring_host.yaml"
    camp_b.write_text(f"campaign: two_hosts\nros_domain_id: {domain}\n{ros(addr_a)}nodes:\n"
                      f"  - {{name: recorder, node: recorder, params: {{campaign: two_hosts, bags_dir: {tmp_path / 'bags'}}}}}\n"
                      "  - {name: comparator, node: comparator, params: {line: 2, location: foundation}}\n")
    env = {k: v for k, v in ros_env.items() if k not in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS")}
    alarm_env = dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET" if discovery == "subnet" else "LOCALHOST",
                     ROS_STATIC_PEERS="" if discovery == "subnet" else addr_b)
    mon = _in_ns(ns_b, ["-m", "railvib.cli", "up", str(camp_b)], env)
    alarms = _in_ns(ns_a, ["-m", "nodes.echo", "/railvib/alarms", "--timeout", "45"], alarm_env)
    try:
        time.sleep(4.0)   # the monitoring host's nodes are up
        sensor = subprocess.run(["ip", "netns", "exec", ns_a, sys.executable, "-m", "railvib.cli", "up", str(camp_a),
                                 "--duration", "40"], env=env, cwd=ROOT, capture_output=True, text=True, timeout=60)
        time.sleep(3.0)   # the last chunks and alarms cross
    finally:
        mon.send_signal(signal.SIGINT)
        mon_out, mon_err = mon.communicate(timeout=40)
        alarms.terminate()
        al_out, _ = alarms.communicate(timeout=20)
    assert sensor.returncode == 0 and "daq1 finished" in sensor.stdout, sensor.stdout + sensor.stderr
    want = "'SUBNET'" if discovery == "subnet" else f"'LOCALHOST', ROS_STATIC_PEERS='{addr_b}'"
    assert f"ROS_DOMAIN_ID='{domain}', ROS_AUTOMATIC_DISCOVERY_RANGE={want}" in sensor.stdout
    assert mon.returncode == 0, mon_out + mon_err
    # nothing lost: every chunk of the replay is in the monitoring host's bag (mcap library)
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    seqs, n_alarms = [], 0
    for f in sorted((tmp_path / "bags").rglob("*.mcap")):
        with open(f, "rb") as fh:
            for _s, ch, _m, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    topics=["/railvib/sensors/geo1", "/railvib/alarms"]):
                if ch.topic == "/railvib/alarms":
                    n_alarms += 1
                else:
                    seqs.append(msg.sequence)
    chunk_n = round(0.05 * fs)
    assert sorted(seqs) == list(range(math.ceil(duration * fs / chunk_n))), (len(seqs), sorted(seqs)[:5])
    # the alarms crossed back to the sensor host
    got = [json.loads(x)["msg"] for x in al_out.splitlines() if x.strip()]
    assert n_alarms >= 1 and any(a["severity"] == 2 and a["sensor_id"] == "geo1" for a in got), (n_alarms, got)
    print(f"TWO HOSTS {discovery}: {len(seqs)} of {math.ceil(duration * fs / chunk_n)} chunks in the bag, "
          f"{n_alarms} alarms recorded, {len(got)} alarms received on the sensor host")
