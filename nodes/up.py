"""``railvib up CAMPAIGN.yaml``: start the campaign's node graph, one process per node.

- each node runs as ``python -m <module> --ros-args -r __node:=<name> --params-file <file>``;
- its output is forwarded line by line, prefixed ``[name]``;
- a node that dies (signal or exit code other than 0 and 2) is restarted after a back-off
  (1, 2, 4 … 10 s) unless ``restart: false``; each restart is reported on /diagnostics
  (status "railvib up: <name>", level WARN, with the exit code and the restart count);
- exit code 0 means the node finished its work (e.g. a file replay): it is not restarted;
- exit code 2 means a configuration error: nothing is restarted, ``up`` stops and exits 2;
- Ctrl-C (SIGINT) or SIGTERM stops every node (SIGINT, then SIGTERM, then SIGKILL) and exits 0.
Children run in their own sessions, so a terminal's Ctrl-C reaches only this supervisor.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray

from railvib import topics
from railvib.campaign import load_campaign
from railvib.config import ConfigError
from nodes import qos
from nodes.ros_util import ERROR, OK, WARN, diagnostic_array, status

BACKOFF_S = (1.0, 2.0, 4.0, 8.0, 10.0)
CONFIG_ERROR = 2


class Child:
    def __init__(self, spec, params_file, out):
        self.spec, self.params_file, self.out = spec, params_file, out
        self.proc = None
        self.restarts = 0
        self.last_exit = None
        self.started_at = 0.0
        self.next_start = 0.0
        self.finished = False

    def start(self):
        cmd = [sys.executable, "-m", self.spec.module, "--ros-args", "-r", f"__node:={self.spec.name}",
               "--params-file", self.params_file]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     env=env, start_new_session=True)
        self.started_at = time.monotonic()
        threading.Thread(target=self._pump, args=(self.proc,), daemon=True).start()

    def _pump(self, proc):
        for line in proc.stdout:
            self.out.write(f"[{self.spec.name}] {line}")
            self.out.flush()

    def signal(self, sig):
        if self.proc and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass


def write_params(spec, folder) -> str:
    path = os.path.join(folder, f"{spec.name}.yaml")
    with open(path, "w") as fh:
        yaml.safe_dump({"/**": {"ros__parameters": spec.params}}, fh)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="railvib up", description="Start a campaign's node graph.")
    ap.add_argument("campaign", help="config/campaigns/*.yaml")
    ap.add_argument("--duration", type=float, default=0.0, help="stop after S seconds (0: run until Ctrl-C)")
    args = ap.parse_args(argv)
    try:
        camp = load_campaign(args.campaign)
    except ConfigError as exc:
        print(f"railvib up: {exc}", file=sys.stderr)
        return CONFIG_ERROR
    out = sys.stdout
    stop = {"sig": None}

    def on_signal(signum, frame):
        stop["sig"] = signum
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=["--ros-args", "-r", "__node:=railvib_up"], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("railvib_up")
    diag = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
    tmp = tempfile.TemporaryDirectory(prefix="railvib-up-")
    children = [Child(s, write_params(s, tmp.name), out) for s in camp.nodes]
    print(f"railvib up: campaign {camp.name}: {', '.join(f'{c.spec.name} ({c.spec.node})' for c in children)}",
          file=out, flush=True)
    for c in children:
        c.start()
    code = 0
    t_end = time.monotonic() + args.duration if args.duration > 0 else None
    last_diag = 0.0

    shutting_down = {"flag": False}

    def publish(extra=()):
        sts = []
        for c in children:
            alive = c.proc is not None and c.proc.poll() is None
            if shutting_down["flag"]:
                level, msg = OK, f"stopped by railvib up; restarts {c.restarts}"
            elif c.finished:
                level, msg = OK, f"finished (exit code {c.last_exit})"
            elif not alive:
                level, msg = ERROR, f"not running (exit code {c.last_exit}); restarts {c.restarts}"
            elif c.restarts:
                level, msg = WARN, f"restarted {c.restarts} times; last exit code {c.last_exit}"
            else:
                level, msg = OK, "running"
            sts.append(status(f"railvib up: {c.spec.name}", level, msg, hardware_id=c.spec.node,
                              pid=c.proc.pid if c.proc else 0, restarts=c.restarts,
                              last_exit_code=c.last_exit if c.last_exit is not None else "",
                              uptime_s=time.monotonic() - c.started_at if alive else 0.0))
        diag.publish(diagnostic_array(node, [*sts, *extra]))

    try:
        while stop["sig"] is None and (t_end is None or time.monotonic() < t_end):
            rclpy.spin_once(node, timeout_sec=0.1)
            now = time.monotonic()
            for c in children:
                if c.finished or c.proc is None:
                    continue
                rc = c.proc.poll()
                if rc is None:
                    continue
                if c.next_start == 0.0:  # just died
                    c.last_exit = rc
                    if rc == 0:
                        c.finished = True
                        print(f"railvib up: {c.spec.name} finished", file=out, flush=True)
                        continue
                    if rc == CONFIG_ERROR:
                        print(f"railvib up: {c.spec.name} stopped with a configuration error; stopping",
                              file=out, flush=True)
                        code = CONFIG_ERROR
                        stop["sig"] = "config"
                        break
                    if not c.spec.restart:
                        c.finished = True
                        print(f"railvib up: {c.spec.name} exited with {rc}; restart is off", file=out, flush=True)
                        continue
                    wait = BACKOFF_S[min(c.restarts, len(BACKOFF_S) - 1)]
                    if now - c.started_at > 60.0:
                        wait = BACKOFF_S[0]  # it ran fine for a while: start again quickly
                    c.next_start = now + wait
                    print(f"railvib up: {c.spec.name} exited with {rc}; restarting in {wait:.0f} s",
                          file=out, flush=True)
                elif now >= c.next_start:
                    c.restarts += 1
                    c.next_start = 0.0
                    c.start()
                    print(f"railvib up: {c.spec.name} restarted ({c.restarts})", file=out, flush=True)
                    publish([status(f"railvib up: {c.spec.name} restart", WARN,
                                    f"restarted after exit code {c.last_exit}", hardware_id=c.spec.node,
                                    restarts=c.restarts, last_exit_code=c.last_exit)])
            if now - last_diag >= 1.0:
                publish()
                last_diag = now
            if all(c.finished for c in children):
                break
    finally:
        shutting_down["flag"] = True
        for c in children:
            c.signal(signal.SIGINT)
        deadline = time.monotonic() + 8.0
        for sig, wait in ((signal.SIGTERM, 8.0), (signal.SIGKILL, 2.0)):
            while time.monotonic() < deadline and any(c.proc and c.proc.poll() is None for c in children):
                time.sleep(0.05)
            for c in children:
                c.signal(sig)
            deadline = time.monotonic() + wait
        for c in children:
            if c.proc:
                c.proc.wait()
        publish()
        node.destroy_node()
        rclpy.shutdown()
        tmp.cleanup()
    print(f"railvib up: stopped ({stop['sig'] or 'done'})", file=out, flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
