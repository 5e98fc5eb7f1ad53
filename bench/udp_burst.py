"""A burst of Shake datagrams at the UDP backend: how many the driver received, how many the
kernel dropped (SO_RXQ_OVFL) and whether every datagram sent is accounted for.

    ./run python bench/udp_burst.py [--datagrams 100000] [--samples 25]

A sender process writes the datagrams to loopback as fast as it can while the driver's core
(``Acquisition``: parser, time guard, calibration, chunker) reads them. Prints the figures and
ends with one JSON line: {"sent", "received", "os_dropped", "accounted", "send_s", "chunks"}.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import pathlib
import socket
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from railvib.acquisition.config import load_device_config  # noqa: E402
from railvib.acquisition.driver import Acquisition  # noqa: E402


def _send(port: int, n: int, samples: int, t0: float, q) -> None:
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    counts = ", ".join(str(100 + k % 7) for k in range(samples))
    msgs = [("{'EHZ', %.3f, %s}" % (t0 + k * samples / 100.0, counts)).encode() for k in range(n)]
    start = time.perf_counter()
    for m in msgs:
        tx.sendto(m, ("127.0.0.1", port))
    q.put(time.perf_counter() - start)
    tx.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--datagrams", type=int, default=100_000)
    ap.add_argument("--samples", type=int, default=25)
    a = ap.parse_args(argv)
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    with tempfile.TemporaryDirectory() as d:
        p = pathlib.Path(d) / "udp.yaml"
        p.write_text(f"device: burst\nchunk_s: 0.25\nbackend: {{type: udp, host: 127.0.0.1, port: {port}, "
                     "sample_rate_hz: 100}\nsensors:\n  - id: s\n    kind: geophone\n"
                     "    axes: [{axis: z, channel: EHZ, calibration: {input: geophone, sensitivity: 3.6e8}}]\n")
        acq = Acquisition(load_device_config(p))
        acq.start()
        t0 = time.time() - a.datagrams * a.samples / 100.0 - 10.0   # all in the past: none is "future"
        q = mp.Queue()
        proc = mp.Process(target=_send, args=(port, a.datagrams, a.samples, t0, q))
        proc.start()
        chunks = 0
        while proc.is_alive() or q.empty():
            chunks += len(acq.step(0.01))
            if not proc.is_alive() and q.empty():
                break
        send_s = q.get()
        proc.join()
        for _ in range(20):
            chunks += len(acq.step(0.01))
        # one more datagram after the burst: it carries the kernel's final drop count
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        tx.sendto(b"{'EHZ', 1.0, 1}", ("127.0.0.1", port))
        tx.close()
        for _ in range(20):
            chunks += len(acq.step(0.01))
        acq.stop()
    c = acq.backend.counters
    sent = a.datagrams + 1
    out = {"sent": sent, "received": c.packets, "os_dropped": c.os_dropped,
           "accounted": c.packets + c.os_dropped == sent, "send_s": round(send_s, 3), "chunks": chunks}
    print(f"sent {sent} datagrams in {send_s:.3f} s; received {c.packets}, dropped by the OS {c.os_dropped} "
          f"({100.0 * c.os_dropped / sent:.1f} %); every datagram accounted for: {out['accounted']}; "
          f"{chunks} chunks, dropped by time: {c.dropped}")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
