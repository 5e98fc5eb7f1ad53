"""Continuity of one sensor's chunk stream: what was received, expected, lost, and why.

Fed the (run_id, sequence, stamp, samples_per_axis, sample_rate, flags, gap_samples) of each chunk
(:meth:`StreamContinuity.add`), in any order. Within one driver run (``run_id``) a jump of
``sequence`` is a chunk lost in transport; a new run is a driver restart, and the chunks lost while
the driver was down follow from the sample clock: the gap between the end of the last chunk of the
old run and the first chunk of the new run, in chunks of the new run's size. A chunk whose
(run_id, sequence) was seen before is a duplicate. ``run_id`` 0 (unknown, bags from before run_id)
is one run.

Three sets of sequences per run: ``held`` (the chunks stored: written by this recorder, or found in
a bag's files), ``dropped`` (received by a recorder that could not write them) and ``claimed``
(what a recorder's record says it wrote; a chunk claimed but not held is missing from the files).
completeness = held / expected. Used by the recorder, the comparator core and ``railvib bag info``.
"""
from __future__ import annotations

import bisect
import math

FLAG_GAP = 1


def _merge(ranges) -> list:
    """Sorted, disjoint, non-adjacent inclusive ranges [a, b] from any list of them."""
    out = []
    for a, b in sorted(ranges):
        if out and a <= out[-1][1] + 1:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out


def _size(ranges) -> int:
    return sum(b - a + 1 for a, b in ranges)


def _minus(r, s) -> list:
    """Ranges of r that are not in s (both merged)."""
    out, j = [], 0
    for a, b in r:
        while j < len(s) and s[j][1] < a:
            j += 1
        k, cur = j, a
        while k < len(s) and s[k][0] <= b:
            if s[k][0] > cur:
                out.append([cur, s[k][0] - 1])
            cur = max(cur, s[k][1] + 1)
            k += 1
        if cur <= b:
            out.append([cur, b])
    return out


class _Set:
    """Sequence numbers as merged inclusive ranges; appending the next number is O(1)."""

    def __init__(self, ranges=()):
        self.r = _merge(ranges)

    def add(self, x: int) -> bool:
        """Add x; False if it was there already."""
        r = self.r
        if r and x == r[-1][1] + 1:
            r[-1][1] = x
            return True
        if r and x > r[-1][1] + 1:
            r.append([x, x])
            return True
        i = bisect.bisect_right(r, [x, math.inf]) - 1
        if i >= 0 and r[i][0] <= x <= r[i][1]:
            return False
        self.r = _merge(r + [[x, x]])
        return True

    def __contains__(self, x: int) -> bool:
        i = bisect.bisect_right(self.r, [x, math.inf]) - 1
        return i >= 0 and self.r[i][0] <= x <= self.r[i][1]

    def update(self, ranges):
        self.r = _merge(self.r + [list(x) for x in ranges])

    def remove(self, ranges):
        self.r = _minus(self.r, _merge(ranges))

    def __len__(self):
        return _size(self.r)


class _Run:
    def __init__(self, run_id):
        self.run_id = run_id
        self.held, self.dropped, self.claimed = _Set(), _Set(), _Set()
        self.first_seq = self.last_seq = None
        self.first_t0_s = self.end_s = math.nan
        self.chunk_samples, self.fs_hz = 0, 0.0

    def extend(self, first_seq, t0_s, chunk_samples, fs_hz, last_seq, end_s):
        """Widen the run's span to [first_seq (its stamp t0_s [s]), last_seq (its end end_s [s])]."""
        if self.first_seq is None or first_seq < self.first_seq:
            self.first_seq, self.first_t0_s = first_seq, t0_s
            self.chunk_samples, self.fs_hz = chunk_samples, fs_hz
        if self.last_seq is None or last_seq > self.last_seq:
            self.last_seq, self.end_s = last_seq, end_s


class StreamContinuity:
    """One sensor's stream over any number of driver runs."""

    def __init__(self):
        self.runs: dict[int, _Run] = {}
        self.received = 0             # every chunk fed, duplicates included
        self.duplicates = 0
        self.device_gaps = 0          # distinct chunks flagged FLAG_GAP by the driver
        self.device_gap_samples = 0
        self._latest = None           # the run of the latest chunk (for the fast path)

    def _run(self, run_id) -> _Run:
        run = self.runs.get(run_id)
        if run is None:
            run = self.runs[run_id] = _Run(run_id)
        return run

    def add(self, run_id: int, sequence: int, stamp_s: float, samples_per_axis: int, sample_rate_hz: float,
            flags: int = 0, gap_samples: int = 0, stored: bool = True) -> str:
        """Feed one chunk (``stored``: kept, else dropped by the recorder). Returns ``"next"`` (the
        next chunk of the latest run: no loss figure changes), ``"new"`` or ``"duplicate"`` (its
        run and sequence were held, or dropped and dropped again)."""
        self.received += 1
        run = self._run(int(run_id))
        seq = int(sequence)
        fast = run is self._latest and run.last_seq is not None and seq == run.last_seq + 1
        if seq in run.held or (not stored and seq in run.dropped):
            self.duplicates += 1
            return "duplicate"
        known = seq in run.dropped or seq in run.claimed
        (run.held if stored else run.dropped).add(seq)
        end = stamp_s + samples_per_axis / sample_rate_hz if sample_rate_hz > 0 else stamp_s
        run.extend(seq, stamp_s, int(samples_per_axis), float(sample_rate_hz), seq, end)
        self._latest = run
        if not known and flags & FLAG_GAP:
            self.device_gaps += 1
            self.device_gap_samples += int(gap_samples)
        return "next" if fast else "new"

    def add_many(self, run_ids, sequences, stamps_s, samples_per_axis, sample_rates_hz, flags, gap_samples) -> None:
        """:meth:`add` of every chunk of these lists (all stored), in order; the same state as one
        by one. One run continuing its sequence with no device gap (a bag's usual stream) is taken
        at once."""
        n = len(sequences)
        if not n:
            return
        rid, s0, s1 = int(run_ids[0]), int(sequences[0]), int(sequences[-1])
        run = self.runs.get(rid)
        simple = (s1 - s0 == n - 1 and (run is None or (not run.dropped.r and not run.claimed.r
                                                        and (not run.held.r or s0 > run.held.r[-1][1]))))
        if simple and n > 1:
            import numpy as np
            seq = np.asarray(sequences, dtype=object if s1 >= 2 ** 63 else np.int64)
            simple = len(set(run_ids)) == 1 and bool(np.all(np.diff(seq) == 1)) and \
                not any(int(f) & FLAG_GAP for f in flags)
        elif simple:
            simple = not int(flags[0]) & FLAG_GAP
        if not simple:
            for k in range(n):
                self.add(run_ids[k], sequences[k], stamps_s[k], samples_per_axis[k], sample_rates_hz[k], flags[k],
                         gap_samples[k])
            return
        run = self._run(rid)
        self.received += n
        r = run.held.r
        if r and s0 == r[-1][1] + 1:
            r[-1][1] = s1
        else:
            r.append([s0, s1])
        for k in (0, n - 1):
            fs, t, spa = float(sample_rates_hz[k]), stamps_s[k], int(samples_per_axis[k])
            end = t + spa / fs if fs > 0 else t
            run.extend(int(sequences[k]), t, spa, fs, int(sequences[k]), end)
        self._latest = run

    def holds(self, run_id: int, sequence: int) -> bool:
        run = self.runs.get(int(run_id))
        return run is not None and int(sequence) in run.held

    def unstore(self, keys) -> None:
        """Chunks (run_id, sequence) counted as stored that never reached the disk: dropped instead."""
        by_run = {}
        for rid, seq in keys:
            by_run.setdefault(int(rid), []).append([int(seq), int(seq)])
        for rid, rs in by_run.items():
            run = self._run(rid)
            run.held.remove(rs)
            run.dropped.update(rs)

    # ------------------------------------------------------------------------------------------
    def state(self) -> list:
        """The record a recorder stores in the bag (JSON): per run its span (first and last
        sequence with their sample times [s]), chunk size, and held and dropped ranges."""
        out = []
        for run in self.runs.values():
            if run.first_seq is None:
                continue
            out.append({"run_id": run.run_id, "first_sequence": run.first_seq, "first_stamp_s": run.first_t0_s,
                        "last_sequence": run.last_seq, "end_stamp_s": run.end_s, "chunk_samples": run.chunk_samples,
                        "sample_rate_hz": run.fs_hz, "held": run.held.r, "dropped": run.dropped.r})
        return out

    def merge(self, state, held_as: str = "claimed") -> None:
        """Merge a stored record: spans and dropped ranges; its held ranges into ``held_as``
        (``claimed`` for ``bag info``: what the files should hold; ``held`` for a resumed recorder)."""
        for r in state or []:
            run = self._run(int(r["run_id"]))
            run.extend(int(r["first_sequence"]), float(r["first_stamp_s"]), int(r["chunk_samples"]),
                       float(r["sample_rate_hz"]), int(r["last_sequence"]), float(r["end_stamp_s"]))
            getattr(run, held_as).update(r.get("held", []))
            run.dropped.update(r.get("dropped", []))

    def summary(self) -> dict:
        """Counts [chunks] and completeness [-]; lost_across_restarts_s and overlap_s [s]."""
        runs = sorted((r for r in self.runs.values() if r.first_seq is not None), key=lambda r: r.first_t0_s)
        expected = held = dropped = transport = missing = 0
        restart_chunks, restart_s, overlap_s = 0, 0.0, 0.0
        prev = None
        for run in runs:
            span = run.last_seq - run.first_seq + 1
            h = run.held.r
            d = _minus(run.dropped.r, h)
            c = _minus(_minus(run.claimed.r, h), d)
            seen = _merge(h + d + c)
            expected += span
            held += _size(h)
            dropped += _size(d)
            missing += _size(c)
            transport += span - _size(seen)
            if prev is not None and run.fs_hz > 0 and run.chunk_samples > 0:
                gap = run.first_t0_s - prev.end_s
                samples = int(round(gap * run.fs_hz))
                if samples > 0:
                    restart_s += samples / run.fs_hz
                    restart_chunks += math.ceil(samples / run.chunk_samples)
                elif gap < 0:
                    overlap_s += -gap
            prev = run if prev is None or run.end_s >= prev.end_s else prev
        expected += restart_chunks
        last = runs[-1] if runs else None
        return {"completeness": held / expected if expected else 1.0, "held": held, "expected": expected,
                "received": self.received, "duplicates": self.duplicates,
                "lost_in_transport": transport, "lost_across_restarts": restart_chunks,
                "lost_across_restarts_s": restart_s, "restarts": max(0, len(runs) - 1), "overlap_s": overlap_s,
                "dropped_by_recorder": dropped, "missing_from_files": missing,
                "device_gaps": self.device_gaps, "device_gap_samples": self.device_gap_samples,
                "first_sequence": runs[0].first_seq if runs else None,
                "last_sequence": last.last_seq if last else None}
