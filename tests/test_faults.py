"""Fault matrix (issue 11 item 6): SIGKILL of a node under ``railvib up`` (restarted; what the bag
lost, counted with the independent ``mcap`` reader), and device faults at the driver: a clock jump,
silence, a sample-rate change. Every case runs real nodes over DDS in its own domain."""
import math
import os
import pathlib
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from tests.conftest import ROOT, start, stop, track
from tests.helpers.waits import echo_to_file, wait_for

FS = 1000.0        # Hz, the simulated Shake's sample rate
BLOCK = 50         # samples per datagram (= one chunk of 0.05 s)
CHANNELS = {"EHZ": "geo_a", "EHN": "geo_b"}   # one sensor per channel: "per sensor" figures
COUNTS_PER_M_S = 3.6e8


class ShakeSender(threading.Thread):
    """A Shake on loopback: one datagram per channel and block, stamped on the wall clock (the
    block's first sample), sent when the block is complete, like the real device."""

    def __init__(self, port):
        super().__init__(daemon=True)
        self.port, self.halt = port, threading.Event()
        self.t0 = math.floor(time.time()) + 1.0
        self.sent = []       # first sample index of every block sent

    def run(self):
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        k = 0
        while not self.halt.is_set():
            t_k = self.t0 + k * BLOCK / FS
            wait = t_k + BLOCK / FS - time.time()
            if wait > 0:
                time.sleep(wait)
            counts = (1000 * np.sin(np.arange(BLOCK * k, BLOCK * (k + 1)) * 0.05)).astype(int)
            for ch in CHANNELS:
                tx.sendto(("{'%s', %.3f, %s}" % (ch, t_k, ", ".join(map(str, counts)))).encode(),
                          ("127.0.0.1", self.port))
            self.sent.append(round(t_k * FS))
            k += 1
        tx.close()


def _free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _campaign(tmp_path, port):
    sens = tmp_path / "shake.yaml"
    axes = "\n".join(f"  - id: {sid}\n    kind: geophone\n    axes: [{{axis: z, channel: {ch}, calibration: "
                     f"{{input: geophone, volts_per_count: 1.0, sensitivity: {COUNTS_PER_M_S}}}}}]"
                     for ch, sid in CHANNELS.items())
    sens.write_text(f"device: shake\nchunk_s: {BLOCK / FS}\nbackend: {{type: udp, host: 127.0.0.1, port: {port}, "
                    f"sample_rate_hz: {FS}}}\nsensors:\n{axes}\n")
    camp = tmp_path / "campaign.yaml"
    camp.write_text(f"""campaign: faults
nodes:
  - {{name: recorder, node: recorder, params: {{campaign: faults, bags_dir: {tmp_path / 'bags'}}}}}
  - {{name: daq1, node: sensor_driver, params: {{sensors_file: {sens}}}}}
  - {{name: comparator, node: comparator, params: {{campaign: faults}}}}
  - {{name: simulator, node: simulator}}
""")
    return camp


class Up:
    """``railvib up`` in a subprocess, its output collected by a thread."""

    def __init__(self, campaign, env):
        self.proc = track(subprocess.Popen([sys.executable, "-m", "railvib.cli", "up", str(campaign)], env=env,
                                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True), env)
        self.lines = []
        threading.Thread(target=lambda: self.lines.extend(iter(self.proc.stdout.readline, "")), daemon=True).start()

    def wait_for(self, pattern, timeout):
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            for line in list(self.lines):
                m = re.search(pattern, line)
                if m:
                    return m
            time.sleep(0.05)
        raise AssertionError(f"no {pattern!r} from railvib up:\n" + "".join(self.lines))

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(40)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        time.sleep(0.2)
        return "".join(self.lines)


def _standby_ready(up_pid):
    """True once a warm standby (``nodes.standby``) child of ``railvib up`` has imported its node and
    waits for its ``go``: blocked in read(2) on its standard input (/proc/PID/syscall: 0 = read, fd 0)."""
    for child in pathlib.Path(f"/proc/{up_pid}/task/{up_pid}/children").read_text().split():
        try:
            cmd = pathlib.Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
            if b"nodes.standby" in cmd and pathlib.Path(f"/proc/{child}/syscall").read_text().startswith("0 0x0 "):
                return True
        except OSError:
            pass
    return False


def bag_blocks(bag_root):
    """{sensor id: {first sample index of every chunk}} of the bag, read with the mcap library."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = {sid: [] for sid in CHANNELS.values()}
    for f in sorted(bag_root.rglob("*.mcap")):
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _s, ch, _m, msg in reader.iter_decoded_messages(topics=[f"/railvib/sensors/{s}" for s in out]):
                assert msg.samples_per_axis == BLOCK and msg.sample_rate == FS
                out[msg.sensor_id].append(round((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9) * FS))
    return out


@pytest.mark.parametrize("victim", ["daq1", "comparator", "simulator"])
def test_sigkill_of_a_node_under_up_is_restarted_and_loses_at_most_one_second(ros_env, tmp_path, victim):
    port = _free_udp_port()
    diag, seen = echo_to_file(ros_env, tmp_path / "diag.jsonl", "/diagnostics")
    up = Up(_campaign(tmp_path, port), ros_env)
    sender = ShakeSender(port)
    topics = [f"/railvib/sensors/{sid}" for sid in CHANNELS.values()]
    try:
        pids = {m[0]: int(m[1]) for m in re.findall(r"(\w+) \(pid (\d+)\)",
                                                     up.wait_for(r"railvib up: started .*", 60).group(0))}
        t_started = time.monotonic()
        up.wait_for(r"\[daq1\].*device shake", 60)
        for t in topics:   # the recorder and the comparator have subscribed to the sensor topics
            up.wait_for(rf"\[recorder\].*recording {t} ", 60)
            up.wait_for(rf"\[comparator\].*subscribed to {t}", 60)
        sender.start()
        for t in topics:   # the chunks reach the recorder
            seen.wait_status(f"railvib recorder: {t}", lambda _l, _m, v: int(v["held"]) >= 20)
        if victim == "daq1":   # the driver's warm standby has imported its node (rclpy loaded)
            wait_for(lambda: _standby_ready(up.proc.pid), what="the driver's warm standby")
        # a node that ran 5 s is restarted at once (railvib up: RAN_FINE_S)
        time.sleep(max(0.0, t_started + 6.0 - time.monotonic()))
        t_kill = time.time()
        os.kill(pids[victim], signal.SIGKILL)
        up.wait_for(rf"{victim} restarted \(1\)", 30)
        if victim == "daq1":
            wait_for(lambda: len([x for x in up.lines if re.search(r"\[daq1\].*device shake", x)]) >= 2,
                     what="the restarted driver's device")
        elif victim == "comparator":
            wait_for(lambda: all(len([x for x in up.lines if re.search(rf"\[comparator\].*subscribed to {t}", x)]) >= 2
                                 for t in topics), what="the restarted comparator's subscriptions")
        for t in topics:   # 2 s of chunks after the restart reach the recorder
            mark = seen.mark()
            n0 = int(seen.last_status(f"railvib recorder: {t}")[2]["held"])
            seen.wait_status(f"railvib recorder: {t}", lambda _l, _m, v: int(v["held"]) >= n0 + 40, after=mark)
        sender.halt.set()
        sender.join()
        for t in topics:   # the last chunks reach the recorder: its count stays the same for 1 s
            mark = seen.mark()
            wait_for(lambda: (lambda st: len(st) >= 2 and st[-1][2]["held"] == st[-2][2]["held"])(
                seen.statuses(f"railvib recorder: {t}", mark)), what=f"the recorder's last chunk of {t}")
    finally:
        sender.halt.set()
        out = up.stop()
        stop(diag)
    assert up.proc.returncode == 0, out
    assert f"{victim} exited with -9; restarting in 0 s" in out, out
    sent = set(sender.sent)
    blocks = bag_blocks(tmp_path / "bags")
    for sid, got in blocks.items():
        have = set(got)
        assert have <= sent, f"{sid}: chunks in the bag that were never sent"
        first = min(sent)   # every block from the first sent one to the last must be in the bag
        missing = sorted(s for s in sent if s not in have and s >= first)
        lost_s = len(missing) * BLOCK / FS
        # what the bag lost: only while the driver was down, and at most 1 s per sensor
        assert lost_s <= 1.0, (sid, lost_s, missing[:3])
        if victim != "daq1":
            assert lost_s == 0.0, (sid, missing)
        else:
            assert all(abs(m / FS - t_kill) < 3.0 for m in missing), (sid, t_kill, missing[:3])
        print(f"FAULT sigkill {victim}: {sid}: {len(have)} chunks in the bag, {len(missing)} lost "
              f"({lost_s:.2f} s), {len(got) - len(have)} duplicates")


# --- device faults at the driver (serial line protocol through a pseudo-terminal) ---------------

SERIAL_FS = 1000.0


def _serial_campaign(tmp_path, tty, silence_s=1.0):
    sens = tmp_path / "adc.yaml"
    sens.write_text(f"""device: adc
chunk_s: 0.05
silence_timeout_s: {silence_s}
backend: {{type: serial, port: {tty}, baud: 921600}}
sensors:
  - id: adc1
    kind: geophone
    axes: [{{axis: z, channel: ch0, calibration: {{input: geophone, volts_per_count: 1.0e-6, sensitivity: 28.8}}}}]
""")
    camp = tmp_path / "campaign.yaml"
    camp.write_text(f"campaign: devfaults\nnodes:\n  - {{name: daq1, node: sensor_driver, params: {{sensors_file: {sens}}}}}\n"
                    "  - {name: comparator, node: comparator, params: {campaign: devfaults}}\n")
    return camp


def _records(text):
    import json
    return [json.loads(x) for x in text.splitlines() if x.strip()]


@pytest.mark.parametrize("fault", ["clock_jump", "silence", "rate_change"])
def test_device_fault_is_flagged_and_nothing_crashes(ros_env, tmp_path, fault):
    from railvib.acquisition.backends.serial_line import data_line, header_line
    from railvib.acquisition.chunker import FLAG_GAP, FLAG_RATE_CHANGE
    master, slave = os.openpty()
    up = Up(_serial_campaign(tmp_path, os.ttyname(slave)), ros_env)
    chunks_file = tmp_path / "chunks.jsonl"
    with open(chunks_file, "w") as fh:
        sub = start(["-m", "nodes.echo", "/railvib/sensors/adc1", "--timeout", "40"], ros_env, stdout=fh)
    diag = start(["-m", "nodes.echo", "/diagnostics", "--timeout", "40"], ros_env)
    fs, t0 = SERIAL_FS, math.floor(time.time())
    jump_s, new_fs = 5.0, 500.0
    index, t_silent = 0, None
    try:
        up.wait_for(r"\[daq1\].*device adc", 30)
        time.sleep(1.5)
        for k in range(120):   # 6 s of 50-sample blocks, paced like the device
            rate = fs
            if fault == "rate_change" and k >= 60:
                rate = new_fs
                if k == 60:    # the device announces its new clock, sample index from 0 at the new t0
                    t0, index = t0 + index / fs, 0
            if k % 20 == 0 or (fault == "rate_change" and k == 60):
                os.write(master, header_line(rate, t0, ["ch0"]).encode())
            if fault == "clock_jump" and k == 60:
                index += int(jump_s * rate)   # the device's clock jumps 5 s forward
            n = int(0.05 * rate)
            os.write(master, data_line(index, (np.arange(n)[None, :] % 50) * 10).encode())
            index += n
            if fault == "silence" and k == 60:
                t_silent = time.time()
                time.sleep(4.0)   # the device says nothing for 4 s (silence timeout 1 s)
                break
            time.sleep(0.05)
        time.sleep(1.5)
    finally:
        out = up.stop()
        stop(sub)
        d_out, _ = stop(diag)
        os.close(master)
        os.close(slave)
    assert up.proc.returncode == 0 and "exited with" not in out, out   # no node crashed
    chunks = [r["msg"] for r in _records(chunks_file.read_text())]
    statuses = [(r["t_rx"], s) for r in _records(d_out) for s in r["msg"]["status"]]
    sensor = [(t, s) for t, s in statuses if s["name"] == "railvib sensor adc1"]
    assert chunks and sensor
    if fault == "clock_jump":
        gaps = [c for c in chunks if c["flags"] & FLAG_GAP]
        assert len(gaps) == 1 and gaps[0]["gap_samples"] == int(jump_s * fs), gaps
        st = gaps[0]["header"]["stamp"]
        assert st["sec"] + st["nanosec"] * 1e-9 == pytest.approx(t0 + 60 * 0.05 + jump_s, abs=1e-6)
        assert any("1 gaps (5000 samples)" in s["message"] for _t, s in sensor)
        print(f"FAULT clock_jump: 1 chunk flagged FLAG_GAP with {gaps[0]['gap_samples']} samples; "
              f"{len(chunks)} chunks, none lost")
    elif fault == "silence":
        err = [t for t, s in sensor if s["level"] == 2 and "silent for" in s["message"] and t > t_silent]
        assert err, sensor[-3:]
        # ERROR within the silence timeout (1 s) plus one diagnostics period (0.5 s) and some slack
        assert err[0] - t_silent <= 1.0 + 0.5 + 1.0, err[0] - t_silent
        comp = [s for _t, s in statuses if s["name"] == "railvib comparator: sensor adc1" and s["level"] >= 1]
        print(f"FAULT silence: ERROR 'silent for ...' after {err[0] - t_silent:.2f} s; comparator WARN/ERROR: {bool(comp)}")
    else:
        rc = [c for c in chunks if c["flags"] & FLAG_RATE_CHANGE]
        assert len(rc) == 1 and rc[0]["sample_rate"] == new_fs, [(c["sequence"], c["flags"]) for c in chunks]
        assert {c["sample_rate"] for c in chunks} == {fs, new_fs}
        assert any("1 rate changes" in s["message"] for _t, s in sensor)
        print(f"FAULT rate_change: 1 chunk flagged FLAG_RATE_CHANGE ({fs:g} -> {new_fs:g} Hz)")


def test_full_disk_under_up_reports_the_recorder_as_error(ros_env, tmp_path):
    """The recorder keeps running on a full disk but writes nothing: ``up`` must say so (the
    recorder's own ERROR on /diagnostics), not report it OK."""
    from tests.helpers.records import sensors_yaml, write_csv
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("full disk: mounting a 256 KiB tmpfs is not permitted here")
    try:
        fs, cols = 4096.0, [f"c{i}" for i in range(8)]
        t = np.arange(int(20 * fs)) / fs
        rng = np.random.default_rng(3)
        rec = write_csv(tmp_path / "rec.csv", t, {c: 1e-4 * rng.standard_normal(t.size) for c in cols})
        sens = sensors_yaml(tmp_path / "s.yaml", rec, pace="realtime", columns=cols)
        camp = tmp_path / "c.yaml"
        camp.write_text(f"campaign: full\nnodes:\n"
                        f"  - {{name: recorder, node: recorder, params: {{campaign: full, bags_dir: {disk}}}}}\n"
                        f"  - {{name: daq1, node: sensor_driver, params: {{sensors_file: {sens}}}}}\n")
        up = Up(camp, ros_env)
        diag = start(["-m", "nodes.echo", "/diagnostics", "--timeout", "40"], ros_env)
        try:
            line = up.wait_for(r"recorder reports ERROR: .*", 35).group(0)
            time.sleep(2.0)
        finally:
            out = up.stop()
            d_out, _ = stop(diag)
        mine = [s for r in _records(d_out) for s in r["msg"]["status"] if s["name"] == "railvib up: recorder"]
        assert any(s["level"] == 2 and "but reports ERROR" in s["message"] for s in mine), mine[-3:]
        print(f"FAULT full disk: up says '{line.strip()}'")
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)
