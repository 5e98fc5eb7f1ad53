"""Sustained recording at 10× the nominal campaign rate, through the real recorder node.

Nominal: 12 channels (4 three-axis sensors) at 2048 Hz in 50 ms chunks = 80 chunks/s. A publisher
process sends ``--rate-factor`` × that (sample clock advancing 10× faster) for ``--seconds``; the
recorder writes the bag. Lost = published − recorded per topic (bag index), cross-checked with the
recorder's own sequence-gap count stored in the bag.

    ./run python bench/recorder.py [--rate-factor 10] [--seconds 30]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

PUBLISHER = r'''
import sys, time
import numpy as np
import rclpy
from railvib_msgs.msg import VibrationChunk
from nodes import qos
from nodes.ros_util import to_stamp
factor, seconds = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node("bench_publisher")
fs, n = 2048.0, 102
pubs = {s: node.create_publisher(VibrationChunk, f"/railvib/sensors/{s}", qos.SENSOR) for s in ("s0", "s1", "s2", "s3")}
t_end = time.monotonic() + 20
while any(p.get_subscription_count() == 0 for p in pubs.values()) and time.monotonic() < t_end:
    rclpy.spin_once(node, timeout_sec=0.05)
rng = np.random.default_rng(0)
period = n / fs / factor
t0 = time.monotonic()
k = 0
while time.monotonic() - t0 < seconds:
    for s, p in pubs.items():
        m = VibrationChunk(sensor_id=s, axes=["z", "x", "y"], sample_rate=fs, sequence=k, samples_per_axis=n,
                           quantity="velocity", unit="m/s")
        m.header.stamp = to_stamp(1.8e9 + k * n / fs)
        m.samples = (2e-5 * rng.standard_normal(3 * n)).astype(np.float32)
        p.publish(m)
    k += 1
    due = t0 + k * period
    while time.monotonic() < due:
        rclpy.spin_once(node, timeout_sec=max(0.0, due - time.monotonic()))
for p in pubs.values():
    p.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
print(k, time.monotonic() - t0)
'''


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate-factor", type=float, default=10.0)
    ap.add_argument("--seconds", type=float, default=30.0)
    args = ap.parse_args()
    from railvib.io.bags import bag_info
    tmp = tempfile.mkdtemp(prefix="railvib-rec-")
    env = dict(os.environ, ROS_DOMAIN_ID=str(100 + os.getpid() % 40), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    log = open(os.path.join(tmp, "recorder.log"), "w")
    rec = subprocess.Popen([sys.executable, "-m", "nodes.recorder", "--ros-args", "-p", "campaign:=bench",
                            "-p", f"bags_dir:={tmp}", "-p", "topics:=[/railvib/sensors/s0,/railvib/sensors/s1,"
                            "/railvib/sensors/s2,/railvib/sensors/s3]"], cwd=ROOT, env=env, stderr=log)
    time.sleep(3.0)
    print(f"publishing 4 sensors x 3 axes at {args.rate_factor:g}x the nominal rate for {args.seconds:g} s ...",
          flush=True)
    out = subprocess.run([sys.executable, "-c", PUBLISHER, str(args.rate_factor), str(args.seconds)], cwd=ROOT,
                         env=env, capture_output=True, text=True)
    if out.returncode:
        print(out.stderr, file=sys.stderr)
        sys.exit(1)
    k, wall = out.stdout.split()
    k, wall = int(k), float(wall)
    time.sleep(2.0)
    rec.terminate()
    rec.wait(30)
    bag = next(os.scandir(os.path.join(tmp, "bench"))).path
    info = bag_info(bag)
    published = 4 * k
    recorded = sum(t.count for t in info.topics.values())
    gaps = sum(c.get("lost_in_transport", 0) for name, c in info.completeness.items() if name.startswith("/railvib"))
    achieved = k * 102 / 2048.0 / wall
    print(f"published {published} chunks ({achieved:.1f}x real time), recorded {recorded}, lost {published - recorded} "
          f"(sequence gaps seen by the recorder: {gaps}); bag {info.size_bytes / 1e6:.1f} MB")
    print(json.dumps({"rate_factor": round(achieved, 2), "messages_lost": published - recorded,
                      "messages_published": published, "sequence_gaps": gaps,
                      "mb_per_s": round(info.size_bytes / 1e6 / wall, 2)}))


if __name__ == "__main__":
    main()
