"""A minimal SeedLink v3 server for the tests (TCP, multi-station mode).

Answers ``HELLO``, accepts ``STATION sta net`` (ERROR for a station it does not have),
``SELECT``, ``DATA``/``FETCH`` and ``END``, then sends ``SL`` + 6 hex digits of sequence + one
512-byte miniSEED record (written by ObsPy, INT32 or STEIM2) per channel as the records become
due in real time. Every channel carries a known sine in counts, sample k at T_ORIGIN + k / fs:
counts = round(amp_counts · sin(2π f k / fs)). ``drop(down_s)`` closes every connection and stops
listening for ``down_s`` (the samples of that time are not sent: a gap), then listens again on the
same port.
"""
from __future__ import annotations

import io
import math
import socket
import threading
import time

import numpy as np

SAMPLES_PER_RECORD = 100


def sine_counts(k: np.ndarray, amp_counts: float, f_hz: float, fs_hz: float) -> np.ndarray:
    return np.round(amp_counts * np.sin(2 * math.pi * f_hz * k / fs_hz)).astype(np.int32)


class SeedLinkServer:
    def __init__(self, channels, fs_hz=200.0, f_hz=10.0, amp_counts=1.0e6, encoding="STEIM2", port=0):
        """``channels``: SEED ids NET.STA.LOC.CHA the server has."""
        self.channels = list(channels)
        self.fs_hz, self.f_hz, self.amp, self.encoding = fs_hz, f_hz, amp_counts, encoding
        self.t_origin = float(math.floor(time.time()))
        self.stations = {tuple(c.split(".")[:2]) for c in self.channels}
        self.seq = 0
        self.sent = {c: [] for c in self.channels}   # channel → sample index of every record sent
        self._clients = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._down_until = 0.0
        self._listen(port)
        self._next_k = self._k_now() // SAMPLES_PER_RECORD * SAMPLES_PER_RECORD
        threading.Thread(target=self._accept_loop, daemon=True).start()
        threading.Thread(target=self._feed_loop, daemon=True).start()

    def _listen(self, port):
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
        s.listen(8)
        s.settimeout(0.1)
        self.sock, self.port = s, s.getsockname()[1]

    def _k_now(self) -> int:
        return int((time.time() - self.t_origin) * self.fs_hz)

    def record(self, channel: str, k0: int) -> bytes:
        from obspy import Stream, Trace, UTCDateTime
        net, sta, loc, cha = channel.split(".")
        tr = Trace(sine_counts(np.arange(k0, k0 + SAMPLES_PER_RECORD), self.amp, self.f_hz, self.fs_hz))
        tr.stats.update({"network": net, "station": sta, "location": loc, "channel": cha,
                         "sampling_rate": self.fs_hz, "starttime": UTCDateTime(self.t_origin + k0 / self.fs_hz)})
        buf = io.BytesIO()
        Stream([tr]).write(buf, format="MSEED", reclen=512, encoding=self.encoding)
        data = buf.getvalue()
        assert len(data) == 512, len(data)
        return data

    # -- accepting and talking --------------------------------------------------------------------
    def _accept_loop(self):
        while not self._stop.is_set():
            if time.time() < self._down_until:
                time.sleep(0.05)
                continue
            if self.sock is None:
                self._listen(self.port)
            try:
                conn, _ = self.sock.accept()
            except (socket.timeout, OSError):
                continue
            client = {"sock": conn, "select": {}, "streaming": False, "station": None}
            threading.Thread(target=self._talk, args=(client,), daemon=True).start()

    def _talk(self, client):
        conn, buf = client["sock"], b""
        conn.settimeout(0.2)
        while not self._stop.is_set():
            try:
                got = conn.recv(1024)
            except socket.timeout:
                continue
            except OSError:
                return
            if not got:
                return
            buf += got
            while b"\r" in buf:
                line, buf = buf.split(b"\r", 1)
                buf = buf.lstrip(b"\n")
                self._command(client, line.decode("ascii", "replace").strip())

    def _command(self, client, line):
        words = line.split()
        if not words:
            return
        cmd, conn = words[0].upper(), client["sock"]
        reply = b"OK\r\n"
        if cmd == "HELLO":
            reply = b"SeedLink v3.1 (railvib test server)\r\nrailvib test\r\n"
        elif cmd == "STATION":
            key = (words[2], words[1]) if len(words) > 2 else None
            if key not in self.stations:
                reply = b"ERROR\r\n"
            else:
                client["station"] = key
                client["select"].setdefault(key, [])
        elif cmd == "SELECT":
            if client["station"] is None or len(words) < 2:
                reply = b"ERROR\r\n"
            else:
                client["select"][client["station"]].append(words[1].split(".")[0])
        elif cmd in ("DATA", "FETCH"):
            pass
        elif cmd == "END":
            with self._lock:
                client["streaming"] = True
                self._clients.append(client)
            return
        elif cmd == "BYE":
            conn.close()
            return
        else:
            reply = b"ERROR\r\n"
        try:
            conn.sendall(reply)
        except OSError:
            pass

    @staticmethod
    def _selected(client, channel) -> bool:
        net, sta, loc, cha = channel.split(".")
        sels = client["select"].get((net, sta))
        if sels is None:
            return False
        return not sels or any(s == f"{loc}{cha}" or (len(s) == 3 and s == cha) for s in sels)

    # -- the data -------------------------------------------------------------------------------
    def _feed_loop(self):
        while not self._stop.is_set():
            k_end = self._next_k + SAMPLES_PER_RECORD
            due = self.t_origin + k_end / self.fs_hz
            if time.time() < due:
                time.sleep(min(0.02, due - time.time()))
                continue
            k0, self._next_k = self._next_k, k_end
            if time.time() < self._down_until:
                continue   # the server is down: these samples are never sent
            with self._lock:
                clients = [c for c in self._clients if c["streaming"]]
                for ch in self.channels:
                    rec = None
                    for c in clients:
                        if not self._selected(c, ch):
                            continue
                        rec = rec or self.record(ch, k0)
                        try:
                            c["sock"].sendall(b"SL%06X" % (self.seq % 0x1000000) + rec)
                        except OSError:
                            self._clients.remove(c)
                    if rec is not None:
                        self.sent[ch].append(k0)
                        self.seq += 1

    def drop(self, down_s: float):
        """Close every connection and refuse new ones for ``down_s`` seconds."""
        with self._lock:
            self._down_until = time.time() + down_s
            for c in self._clients:
                try:
                    c["sock"].shutdown(socket.SHUT_RDWR)
                    c["sock"].close()
                except OSError:
                    pass
            self._clients.clear()
            sock, self.sock = self.sock, None
        sock.close()

    def close(self):
        self._stop.set()
        self.drop(0.0)
