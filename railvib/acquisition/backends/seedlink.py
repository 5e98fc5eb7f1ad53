"""``seedlink`` backend: real-time miniSEED records from a SeedLink v3 server (ObsPy's client).

SeedLink is what seismic digitizers and their servers speak (Güralp, Nanometrics, REF TEK,
ringserver, SeisComP, Raspberry Shake servers). Every axis of the sensors file names its stream as
a SEED id ``NET.STA.LOC.CHA`` in ``channel``; the backend asks the server for those stations and
channels (multi-station mode: ``STATION``, ``SELECT``, ``DATA``, ``END``) and turns every 512-byte
record into a RawBlock with the record's own start time and sample rate (counts, or m/s / m/s²
when ``response_file`` gives the StationXML response: :mod:`railvib.acquisition.response`).

ObsPy's ``SeedLinkConnection`` runs in a thread and resumes every station after its last sequence
number. When the server is down or drops the connection, the thread reconnects with back-off
1, 2, 4 … ``max_backoff_s`` (30 s) s; samples the server no longer has leave a gap in the stamps,
which the chunker flags (FLAG_GAP). A connection that brings nothing for ``network_timeout_s`` is
dropped and reopened. Status in ``counters.notes`` (on /diagnostics): ``connected``,
``reconnects``, ``connect_failures``, ``server``, ``silent_streams``; ``counters.last_error`` the
last thing that went wrong (a stream the server does not have, a refused connection).

Bounded: a record is 512 bytes (the protocol's); at most ``max_queue_records`` records wait
between the thread and the driver (more are counted as ``dropped['queue_full']``); every block
passes the time guard (:class:`base.TimeGuard`).
"""
from __future__ import annotations

import collections
import logging
import threading
import time

import numpy as np

from railvib.acquisition.backends.base import GUARD_FIELDS, Backend, DeviceError, RawBlock, TimeGuard


def split_seed_id(seed_id: str) -> tuple[str, str, str, str]:
    """(net, sta, loc, cha) of ``NET.STA.LOC.CHA``; ValueError saying what is expected."""
    parts = str(seed_id).split(".")
    if len(parts) != 4 or not parts[0] or not parts[1] or not parts[3] or len(parts[2]) > 2 or len(parts[3]) != 3 \
            or not all(p.isascii() and p.replace("?", "").isalnum() or p == "" for p in parts):
        raise ValueError(f"a SEED stream id NET.STA.LOC.CHA (e.g. XX.STA01.00.HHZ), got {seed_id!r}")
    return parts[0], parts[1], parts[2], parts[3]


class _LogTap(logging.Handler):
    """ObsPy's SeedLink client logs what the server refused; keep it for /diagnostics."""

    def __init__(self, backend):
        super().__init__(logging.WARNING)
        self.backend = backend

    def emit(self, record):
        if self.backend._stop.is_set():
            return
        try:
            msg = record.getMessage()
        except Exception:
            return
        c = self.backend.counters
        if "bad packet" in msg:
            c.malformed += 1
        c.last_error = f"seedlink: {msg[:200]}"


class SeedLinkBackend(Backend):
    FIELDS = ("type", "host", "port", "response_file", "response_frequency_hz", "network_timeout_s",
              "max_backoff_s", "max_queue_records") + GUARD_FIELDS

    def __init__(self, host: str = "127.0.0.1", port: int = 18000, channels=None, response_file: str | None = None,
                 response_frequency_hz: float | None = None, network_timeout_s: float = 10.0,
                 max_backoff_s: float = 30.0, max_queue_records: int = 10000, max_future_s: float = 60.0,
                 max_past_s: float = 0.0, calibrations=None, calibration_fields=None, host_clock=None):
        super().__init__()
        self.host, self.port = host, int(port)
        self.channels_wanted = list(channels or [])
        self.response_file, self.response_frequency_hz = response_file, response_frequency_hz
        self.network_timeout_s, self.max_backoff_s = float(network_timeout_s), float(max_backoff_s)
        self.max_queue = int(max_queue_records)
        self._cal_cfg, self._cal_fields = calibrations or {}, calibration_fields or {}
        kw = {"host_clock": host_clock} if host_clock else {}
        self.guard = TimeGuard(self.counters, max_future_s, max_past_s, sender_clock=True, **kw)
        self._queue = collections.deque()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None
        self._conn = None
        self._scale = {}
        self._seen = {}            # stream → host time of its last record [s]
        self._connected_at = None  # host time the current connection brought its first record
        self._tap = None

    # -- start / stop ---------------------------------------------------------------------------
    def start(self):
        streams = {}
        for ch in self.channels_wanted:
            try:
                net, sta, loc, cha = split_seed_id(ch)
            except ValueError as exc:
                raise DeviceError("sensors.axes.channel", str(exc)) from None
            streams.setdefault((net, sta), []).append(f"{loc}{cha}.D")
        if not streams:
            raise DeviceError("sensors", "at least one stream NET.STA.LOC.CHA")
        if self.response_file:
            from railvib.acquisition.response import channel_response, check_calibrations, load_inventory
            inv = load_inventory(self.response_file)
            resp = {ch: channel_response(inv, ch, time.time(), self.response_frequency_hz, source=self.response_file)
                    for ch in self.channels_wanted}
            check_calibrations(resp, self._cal_cfg, self._cal_fields)
            self._scale = {ch: 1.0 / r.counts_per_unit for ch, r in resp.items()}
            self.counters.notes["response"] = "; ".join(r.note() for r in resp.values())
        from obspy.clients.seedlink.client.seedlinkconnection import SeedLinkConnection

        class _Connection(SeedLinkConnection):
            def is_connected(self, timeout=1.0):
                # ObsPy passes its collect timeout, None here (a collect() without end)
                return super().is_connected(5.0 if timeout is None else timeout)

            def receive_data(self, maxbytes, code):
                data = self.socket.recv(maxbytes)
                if not data:   # a blocking socket that reads nothing: the server closed the connection
                    raise ConnectionResetError("the server closed the connection")
                return data

        conn = _Connection()
        conn.set_sl_address(f"{self.host}:{self.port}")
        conn.netto = max(1, int(round(self.network_timeout_s)))
        conn.netdly = 1
        for (net, sta), sel in streams.items():
            conn.add_stream(net, sta, " ".join(sel), -1, None)
        self._conn = conn
        self._tap = _LogTap(self)
        logging.getLogger("obspy.clients.seedlink").addHandler(self._tap)
        self.counters.notes.update({"server": f"{self.host}:{self.port}", "connected": False, "reconnects": 0,
                                    "connect_failures": 0, "silent_streams": ""})
        self._thread = threading.Thread(target=self._run, name="seedlink", daemon=True)
        self._thread.start()

    def stop(self):
        self._stop.set()
        conn = self._conn
        if conn is not None:
            conn.terminate()
            sock = conn.socket
            if sock is not None:
                try:
                    sock.shutdown(2)
                except OSError:
                    pass
        if self._thread is not None:
            self._thread.join(5.0)
        if self._tap is not None:
            logging.getLogger("obspy.clients.seedlink").removeHandler(self._tap)
            self._tap = None

    # -- the thread -----------------------------------------------------------------------------
    def _down(self, why: str, backoff: float) -> float:
        n = self.counters.notes
        n["connected"] = False
        n["connect_failures"] += 1
        self._connected_at = None
        self.counters.last_error = f"seedlink {self.host}:{self.port}: {why}; retry in {backoff:g} s"
        self._stop.wait(backoff)
        return min(2.0 * backoff, self.max_backoff_s)

    def _run(self):
        from obspy.clients.seedlink.slpacket import SLPacket
        conn, backoff, state_seen = self._conn, 1.0, None
        while not self._stop.is_set():
            try:
                pkt = conn.collect()
            except Exception as exc:  # SeedLinkException (refused, no HELLO), OSError
                if self._stop.is_set():
                    break
                backoff = self._down(str(exc)[:160] or type(exc).__name__, backoff)
                continue
            if self._stop.is_set():
                break
            if pkt is None or pkt in (SLPacket.SLTERMINATE, SLPacket.SLERROR):
                conn.disconnect()
                backoff = self._down("the server ended the stream" if pkt is not SLPacket.SLERROR
                                     else "the server refused a command", backoff)
                continue
            if pkt.get_type() in (SLPacket.TYPE_SLINF, SLPacket.TYPE_SLINFT):
                continue
            try:
                tr = pkt.get_trace()
                blk = RawBlock(tr.id, float(tr.stats.starttime.timestamp), float(tr.stats.sampling_rate),
                               np.asarray(tr.data, dtype=np.float64) * self._scale.get(tr.id, 1.0))
            except Exception as exc:
                self.counters.malformed += 1
                self.counters.last_error = f"seedlink: unreadable record ({type(exc).__name__}: {str(exc)[:100]})"
                continue
            now = time.time()
            if conn.state is not state_seen:   # ObsPy makes a new state for every connection
                if state_seen is not None:
                    self.counters.notes["reconnects"] += 1
                state_seen = conn.state
                self._connected_at = now
            self.counters.notes["connected"] = True
            backoff = 1.0
            with self._lock:
                if len(self._queue) >= self.max_queue:
                    self.counters.drop("queue_full", f"{blk.channel}: {self.max_queue} records waiting; dropped")
                    continue
                self._queue.append(blk)

    # -- the driver's side ----------------------------------------------------------------------
    def poll(self, timeout_s: float) -> list[RawBlock]:
        t_end = time.monotonic() + max(0.0, timeout_s)
        while True:
            with self._lock:
                blocks = list(self._queue)
                self._queue.clear()
            if blocks or time.monotonic() >= t_end:
                break
            self._stop.wait(min(0.01, max(0.0, t_end - time.monotonic())))
        out = []
        now = time.time()
        for blk in blocks:
            self.counters.packets += 1
            if not (np.isfinite(blk.fs_hz) and blk.fs_hz > 0 and np.isfinite(blk.t0_s)):
                self.counters.malformed += 1
                self.counters.last_error = f"{blk.channel}: record with rate {blk.fs_hz!r} Hz at {blk.t0_s!r} s"
                continue
            if self.channels_wanted and blk.channel not in self.channels_wanted:
                self.counters.unknown_channel += 1
                self.counters.last_error = f"unknown stream {blk.channel!r}"
                continue
            self._seen[blk.channel] = now
            out += self.guard.check(blk)
        self._note_silent(now)
        return out

    def _note_silent(self, now: float) -> None:
        """Streams that brought nothing for ``network_timeout_s`` while the connection delivers others
        (not on the server, or the digitizer stopped them)."""
        if self._connected_at is None or now - self._connected_at < self.network_timeout_s:
            return
        silent = [ch for ch in self.channels_wanted
                  if now - self._seen.get(ch, self._connected_at) > self.network_timeout_s]
        text = ", ".join(silent)
        if text and text != self.counters.notes["silent_streams"]:
            self.counters.last_error = (f"no data from {text} for {self.network_timeout_s:g} s while connected "
                                        f"to {self.host}:{self.port} (not on the server?)")
        self.counters.notes["silent_streams"] = text
