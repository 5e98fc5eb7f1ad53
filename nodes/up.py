"""``railvib up CAMPAIGN.yaml``: start the campaign's node graph, one process per node.

- each node runs as ``python -m <module> --ros-args -r __node:=<name> --params-file <file>``;
- its output is forwarded line by line, prefixed ``[name]``;
- a node that dies (signal or exit code other than 0 and 2) is restarted unless ``restart: false``:
  at once if it had run for 5 s or more, else after a back-off (1, 2, 4 … 10 s) growing with each
  death in a row soon after its start; each restart is reported on /diagnostics
  (status "railvib up: <name>", level WARN, with the exit code and the restart count);
- exit code 0 means the node finished its work (e.g. a file replay): it is not restarted;
- exit code 2 means a configuration error: nothing is restarted, ``up`` stops and exits 2;
- Ctrl-C (SIGINT) or SIGTERM stops every node (SIGINT, then SIGTERM, then SIGKILL) and exits 0.
- a node that runs but whose own /diagnostics say ERROR (e.g. the recorder "not recording: ...") is
  reported as ERROR too (status "railvib up: <name>" and one line on stdout when its level changes);
  the statuses are matched to the node by ``DiagnosticArray.header.frame_id`` (its node name).
- the campaign's ``ros_domain_id``, ``discovery_range`` and ``static_peers`` are set as
  ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_STATIC_PEERS for this process and every node,
  and printed at start.
Children run in their own sessions (process groups), so a terminal's Ctrl-C reaches only this
supervisor; each gets SIGTERM from the kernel when this supervisor dies, even by SIGKILL
(Linux ``PR_SET_PDEATHSIG``), so no node outlives it.
"""
from __future__ import annotations

import ctypes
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
from railvib.cli import Parser
from nodes import qos
from nodes.ros_util import ERROR, OK, WARN, diagnostic_array, status

BACKOFF_S = (1.0, 2.0, 4.0, 8.0, 10.0)
#: node types kept warm by a standby process, so that a restart loses the least device data
WARM_STANDBY = ("sensor_driver",)
RAN_FINE_S = 5.0  # a node that dies after running this long [s] is restarted at once (no back-off)
CONFIG_ERROR = 2
PR_SET_PDEATHSIG = 1
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None
_PRCTL = _LIBC.prctl if _LIBC is not None else None


def _die_with_parent(parent_pid: int):
    """preexec_fn of a child: SIGTERM when the thread that started it dies; exit at once if the
    supervisor is already gone (it died between fork and here)."""
    def preexec():
        if _PRCTL is not None:
            _PRCTL(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        if os.getppid() != parent_pid:
            os._exit(1)
    return preexec


class Child:
    def __init__(self, spec, params_file, out):
        self.spec, self.params_file, self.out = spec, params_file, out
        self.proc = None
        self.restarts = 0
        self.quick_failures = 0  # deaths within RAN_FINE_S of their start, in a row
        self.spare = None        # warm standby process (nodes.standby) for the next restart
        self.last_exit = None
        self.started_at = 0.0
        self.next_start = 0.0
        self.finished = False
        self.diag = {}
        self.reported = OK

    def own_status(self):
        """(worst level, 'name: message' of the worst) of this node's latest own statuses."""
        if not self.diag:
            return OK, ""
        name, (level, msg) = max(self.diag.items(), key=lambda kv: kv[1][0] if kv[1][0] <= ERROR else -1)
        return (level, f"{name}: {msg}") if level <= ERROR else (OK, "")

    def _spawn(self, standby: bool):
        args = ["--ros-args", "-r", f"__node:={self.spec.name}", "--params-file", self.params_file]
        cmd = [sys.executable, "-m", *(("nodes.standby",) if standby else ()), self.spec.module, *args]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        # started from the main thread only: PR_SET_PDEATHSIG fires when the starting *thread* ends
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                                stdin=subprocess.PIPE if standby else subprocess.DEVNULL,
                                start_new_session=True, preexec_fn=_die_with_parent(os.getpid()))
        threading.Thread(target=self._pump, args=(proc,), daemon=True).start()
        return proc

    def start(self):
        """Start the node: a warm standby's (sensor drivers) if one is ready, else a fresh process."""
        spare, self.spare = self.spare, None
        if spare is not None and spare.poll() is None:
            try:
                spare.stdin.write("go\n")
                spare.stdin.flush()
                self.proc = spare
            except OSError:
                spare = None
        if spare is None or self.proc is not spare:
            self.proc = self._spawn(standby=False)
        self.started_at = time.monotonic()
        self.diag = {}  # status name -> (level, message) of this run's own /diagnostics
        if self.spec.node in WARM_STANDBY and self.spec.restart:
            self.spare = self._spawn(standby=True)

    def _pump(self, proc):
        for line in proc.stdout:
            self.out.write(f"[{self.spec.name}] {line}")
            self.out.flush()

    def signal(self, sig):
        for p in (self.proc, self.spare):
            if p and p.poll() is None:
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass


def write_params(spec, folder) -> str:
    path = os.path.join(folder, f"{spec.name}.yaml")
    with open(path, "w") as fh:
        yaml.safe_dump({"/**": {"ros__parameters": spec.params}}, fh)
    return path


def main(argv=None) -> int:
    ap = Parser(prog="railvib up", description="Start a campaign's node graph.")
    ap.add_argument("campaign", help="config/campaigns/*.yaml")
    ap.add_argument("--duration", type=float, default=0.0, help="stop after this long [s] (default 0: run until Ctrl-C)")
    args = ap.parse_args(argv)
    try:
        camp = load_campaign(args.campaign)
    except ConfigError as exc:
        print(f"railvib up: {exc}", file=sys.stderr)
        return CONFIG_ERROR
    out = sys.stdout
    ros = camp.ros_environment(os.environ)
    os.environ.update(ros)  # before rclpy.init: this process and every child use them
    print("railvib up: " + ", ".join(f"{k}={v!r}" for k, v in ros.items()), file=out, flush=True)
    stop = {"sig": None}

    def on_signal(signum, frame):
        stop["sig"] = signum
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=["--ros-args", "-r", "__node:=railvib_up"], signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("railvib_up")
    except Exception as exc:  # rclpy's RCLError: e.g. the middleware refuses the ROS settings
        print(f"railvib up: cannot start ROS 2 with {ros}: {str(exc).splitlines()[0]}", file=sys.stderr)
        rclpy.shutdown()
        return CONFIG_ERROR
    diag = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
    tmp = tempfile.TemporaryDirectory(prefix="railvib-up-")
    children = [Child(s, write_params(s, tmp.name), out) for s in camp.nodes]
    by_name = {c.spec.name: c for c in children}

    def on_diagnostics(arr):
        c = by_name.get(arr.header.frame_id.lstrip("/"))
        if c is None:
            return
        for st in arr.status:
            c.diag[st.name] = (st.level[0] if isinstance(st.level, bytes) else int(st.level), st.message)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, qos.DIAGNOSTICS)
    print(f"railvib up: campaign {camp.name}: {', '.join(f'{c.spec.name} ({c.spec.node})' for c in children)}",
          file=out, flush=True)
    for c in children:
        c.start()
    print("railvib up: started " + ", ".join(f"{c.spec.name} (pid {c.proc.pid})" for c in children),
          file=out, flush=True)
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
            own, own_msg = c.own_status() if alive and not shutting_down["flag"] else (OK, "")
            if own > level:
                level, msg = own, f"{msg}, but reports {('OK', 'WARN', 'ERROR')[own]}: {own_msg}"
            if alive and own != c.reported and not shutting_down["flag"]:
                print(f"railvib up: {c.spec.name} reports {('OK', 'WARN', 'ERROR')[own]}"
                      + (f": {own_msg}" if own_msg else ""), file=out, flush=True)
                c.reported = own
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
                    if now - c.started_at >= RAN_FINE_S:
                        c.quick_failures, wait = 0, 0.0  # it ran fine for a while: start again at once
                    else:  # dies soon after each start: back off
                        wait = BACKOFF_S[min(c.quick_failures, len(BACKOFF_S) - 1)]
                        c.quick_failures += 1
                    c.next_start = now + wait
                    print(f"railvib up: {c.spec.name} exited with {rc}; restarting in {wait:.0f} s",
                          file=out, flush=True)
                elif now >= c.next_start:
                    c.restarts += 1
                    c.next_start = 0.0
                    c.start()
                    print(f"railvib up: {c.spec.name} restarted ({c.restarts}), pid {c.proc.pid}",
                          file=out, flush=True)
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
            for p in (c.proc, c.spare):
                if p:
                    p.wait()
        publish()
        node.destroy_node()
        rclpy.shutdown()
        tmp.cleanup()
    sig = stop["sig"]
    why = (signal.Signals(sig).name if isinstance(sig, int) else "a configuration error" if sig == "config"
           else "every node finished" if all(c.finished for c in children) else "the --duration is over")
    print(f"railvib up: stopped ({why})", file=out, flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
