"""Live view lag and update rate through the real node: a publisher (this script) sends the
decimated preview of 4 three-axis sensors at 20 Hz each and their metrics at 1 Hz over DDS to
``railvib view``; a WebSocket client (railvib.view.websocket.Client, as a page would connect)
counts the updates and, for every preview entry in them, the lag = time the update arrived − the
wall-clock time the preview was published (its header stamp). Both ends run on this machine.

    ./run python bench/view_latency.py [--seconds 30]
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
SENSORS = [f"s{i}" for i in range(4)]
AXES = ["x", "y", "z"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="how long to publish [s] (default 30)")
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="railvib-view-bench-")
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 50), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_LOG_DIR=os.path.join(tmp, "log"), PYTHONUNBUFFERED="1")
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOG_DIR")})
    log = open(os.path.join(tmp, "view.log"), "w")
    view = subprocess.Popen([sys.executable, "-m", "nodes.view", "--port", "0"], cwd=ROOT, env=env, stdout=log,
                            stderr=subprocess.STDOUT, text=True)
    import rclpy
    from railvib_msgs.msg import AxisMetrics, VibrationMetrics, VibrationPreview
    from nodes import qos
    from nodes.ros_util import to_stamp
    from railvib.view.websocket import Client, OP_TEXT
    try:
        port = None
        t_end = time.monotonic() + 30
        while port is None and time.monotonic() < t_end:
            m = re.search(r"http://127\.0\.0\.1:(\d+)/", open(os.path.join(tmp, "view.log")).read())
            port = int(m.group(1)) if m else None
            time.sleep(0.1)
        rclpy.init()
        node = rclpy.create_node("view_bench")
        pubs = {s: node.create_publisher(VibrationPreview, f"/railvib/preview/{s}", 50) for s in SENSORS}
        pub_m = node.create_publisher(VibrationMetrics, "/railvib/metrics", qos.METRICS)
        t_wait = time.monotonic() + 20   # the view discovers preview topics once a second
        while time.monotonic() < t_wait and not all(p.get_subscription_count() for p in pubs.values()):
            rclpy.spin_once(node, timeout_sec=0.1)
        client = Client("127.0.0.1", port)
        client.sock.settimeout(0.01)
        lags, arrivals, k = [], [], 0
        t0 = time.monotonic()
        next_pub = t0
        while time.monotonic() - t0 < args.seconds:
            now = time.monotonic()
            if now >= next_pub:
                for s, p in pubs.items():
                    msg = VibrationPreview(sensor_id=s, axes=AXES, interval_s=0.05, peak_m_s=[1e-3] * 3,
                                           v_m_s=[1e-4] * 3, kb_f=[0.01] * 3)
                    msg.header.stamp = to_stamp(time.time())
                    p.publish(msg)
                if k % 20 == 0:
                    for s in SENSORS:
                        mm = VibrationMetrics(sensor_id=s, axes=[AxisMetrics(axis=a, ppv=1e-3, kb_f=0.01) for a in AXES])
                        mm.header.stamp = to_stamp(time.time())
                        pub_m.publish(mm)
                k += 1
                next_pub += 0.05
            rclpy.spin_once(node, timeout_sec=0.0)
            try:
                f = client.recv()
            except (TimeoutError, OSError):
                continue
            if f.opcode != OP_TEXT:
                continue
            t_rx = time.time()
            upd = json.loads(f.payload)
            if upd["type"] != "update":
                continue
            arrivals.append(time.monotonic())
            lags += [t_rx - e["t"] for e in upd["preview"]]
        client.close()
        node.destroy_node()
        rclpy.shutdown()
    finally:
        view.terminate()
        view.wait(10)
    lags = np.array(lags)
    span = arrivals[-1] - arrivals[0] if len(arrivals) > 1 else float("nan")
    out = {"seconds": args.seconds, "sensors": len(SENSORS), "preview_hz_per_sensor": 20,
           "previews_published": k * len(SENSORS), "previews_received": int(lags.size),
           "updates": len(arrivals), "update_rate_hz": round((len(arrivals) - 1) / span, 3),
           "lag_p50_s": round(float(np.percentile(lags, 50)), 4), "lag_p99_s": round(float(np.percentile(lags, 99)), 4),
           "lag_max_s": round(float(lags.max()), 4)}
    print(f"{out['updates']} updates at {out['update_rate_hz']} Hz; {out['previews_received']} of "
          f"{out['previews_published']} previews; lag p50 {out['lag_p50_s']} s, p99 {out['lag_p99_s']} s, "
          f"max {out['lag_max_s']} s")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
