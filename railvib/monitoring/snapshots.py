"""Event snapshots with pre-trigger: X s before and Y s after an alarm or a passage, every sensor.

:class:`Snapshotter` holds the last ``pre_s`` + ``slack_s`` (and whatever an open snapshot still needs) of every
sensor topic as opaque chunk items (topic, first-sample time [s], rate [Hz], samples, the message);
:meth:`Snapshotter.trigger` opens the window [t − pre_s, t + post_s) (a trigger inside an open
window extends it); once every topic has passed the end of the window (or one topic is
``stall_s`` past it) :meth:`Snapshotter.add` returns the snapshot: for each chunk that overlaps the
window, the sample range [i0, i1) inside it — a sample at t0 + i/fs belongs to the window when
start <= t < end. The node trims the chunks to those ranges and writes them as a bag of their own
(:func:`write_snapshot`, rosbag2 + MCAP through :class:`railvib.io.bag_writer.BagWriter`).
"""
from __future__ import annotations

import math
import pathlib
from collections import deque
from dataclasses import dataclass, field

MAX_WINDOW_S = 600.0   #: pre_s and post_s each at most 10 min


@dataclass
class Snapshot:
    start_s: float
    end_s: float
    reasons: list = field(default_factory=list)
    items: list = field(default_factory=list)   # (topic, msg, i0, i1, t_first_s) in arrival order
    complete: bool = True                        # False: flushed before every sensor reached the end


def window_slice(t0_s: float, fs_hz: float, n: int, start_s: float, end_s: float) -> tuple[int, int]:
    """Samples [i0, i1) of a chunk (first sample at t0_s, rate fs_hz, n samples) with
    start_s <= t0_s + i/fs_hz < end_s (half a microsecond of rounding tolerated)."""
    eps = 5e-7
    i0 = max(0, math.ceil((start_s - t0_s - eps) * fs_hz))
    i1 = min(n, max(0, math.ceil((end_s - t0_s - eps) * fs_hz)))
    return i0, max(i0, i1)


def check_window(pre_s: float, post_s: float) -> None:
    for name, x in (("snapshot_pre_s", pre_s), ("snapshot_post_s", post_s)):
        if not (math.isfinite(x) and 0 <= x <= MAX_WINDOW_S):
            raise ValueError(f"{name} {x!r}: expected 0 to {MAX_WINDOW_S:g} s")
    if pre_s + post_s <= 0:
        raise ValueError("snapshot_pre_s + snapshot_post_s: expected a window longer than 0 s")


class Snapshotter:
    def __init__(self, pre_s: float, post_s: float, stall_s: float = 10.0, slack_s: float = 2.0):
        """``slack_s``: held beyond ``pre_s`` [s], for a trigger stamped before the last chunk's end."""
        check_window(pre_s, post_s)
        self.pre_s, self.post_s, self.stall_s, self.slack_s = pre_s, post_s, stall_s, slack_s
        self.held: dict[str, deque] = {}       # topic → (t0, fs, n, msg)
        self.reached: dict[str, float] = {}    # topic → end of its last chunk [s]
        self.pending: list[Snapshot] = []

    def trigger(self, t_s: float, reason: str) -> None:
        """Open (or extend) the snapshot around sample time ``t_s`` [s]."""
        start, end = t_s - self.pre_s, t_s + self.post_s
        for s in self.pending:
            if s.start_s <= t_s <= s.end_s:
                s.end_s = max(s.end_s, end)
                s.reasons.append(reason)
                return
        self.pending.append(Snapshot(start, end, [reason]))

    def add(self, topic: str, t0_s: float, fs_hz: float, n: int, msg) -> list[Snapshot]:
        """One chunk of a sensor topic; returns the snapshots it completed."""
        q = self.held.setdefault(topic, deque())
        q.append((t0_s, fs_hz, n, msg))
        self.reached[topic] = max(self.reached.get(topic, -math.inf), t0_s + n / fs_hz)
        done = [s for s in self.pending
                if all(r >= s.end_s for r in self.reached.values())
                or max(self.reached.values()) >= s.end_s + self.stall_s]
        for s in done:
            self.pending.remove(s)
            self._fill(s)
            s.complete = all(r >= s.end_s for r in self.reached.values())
        keep_from = min([s.start_s for s in self.pending], default=math.inf)
        for tp, dq in self.held.items():
            horizon = min(keep_from, self.reached[tp] - self.pre_s - self.slack_s)
            while dq and dq[0][0] + dq[0][2] / dq[0][1] <= horizon:
                dq.popleft()
        return done

    def flush(self) -> list[Snapshot]:
        """The open snapshots as far as they go (at shutdown), marked incomplete."""
        out = []
        for s in self.pending:
            self._fill(s)
            s.complete = False
            out.append(s)
        self.pending = []
        return out

    def _fill(self, s: Snapshot) -> None:
        for tp, dq in self.held.items():
            for t0, fs, n, msg in dq:
                i0, i1 = window_slice(t0, fs, n, s.start_s, s.end_s)
                if i1 > i0:
                    s.items.append((tp, msg, i0, i1, t0 + i0 / fs))


def snapshot_dir(root, campaign: str, s: Snapshot) -> pathlib.Path:
    """``<root>/<campaign>_snapshot_<UTC start>`` (record-time stamps: seconds)."""
    import datetime as dt
    when = (dt.datetime.fromtimestamp(s.start_s, dt.timezone.utc).strftime("%Y%m%dT%H%M%S.%f")[:-3] + "Z"
            if s.start_s > 1e9 else f"t{s.start_s:.3f}")
    return pathlib.Path(root) / f"{campaign}_snapshot_{when}"


def write_snapshot(bag_dir, items, topic_types: dict, qos: dict, custom: dict | None = None) -> pathlib.Path:
    """Write serialized messages [(topic, data, t_ns)] as a rosbag2/MCAP bag (one file)."""
    from railvib.io.bag_writer import BagWriter
    w = BagWriter(bag_dir, custom_data=custom or {})
    for topic in dict.fromkeys(t for t, _d, _n in items):
        w.add_topic(topic, topic_types[topic], qos.get(topic, []))
    for topic, data, t_ns in items:
        w.write(topic, data, t_ns)
    w.close()
    return pathlib.Path(bag_dir)
