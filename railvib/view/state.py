"""The live view's state: messages in (the JSON form of ``railvib.io.msg_schema.to_json``), the
JSON the page shows out. ``snapshot()`` is everything (for a page that connects), ``take_update()``
what changed since the last call (pushed every 250 ms). Series entries carry a running number ``n``
so a page that got a snapshot between two updates drops what it already has. Thread-safe (the rclpy
callbacks write, the server thread reads)."""
from __future__ import annotations

import collections
import math
import os
import shutil
import threading
import time

#: DiagnosticStatus levels
OK, WARN, ERROR, STALE = 0, 1, 2, 3
#: VibrationAlarm severities
SEVERITY_NAMES = {0: "INFO", 1: "WARNING", 2: "ALARM", 3: "CLEAR"}
CLEAR = 3
#: a status not repeated for this long is shown as stale [s]
STALE_AFTER_S = 5.0


def stamp_s(t: dict) -> float:
    """Seconds of a builtin_interfaces/Time in its JSON form."""
    return t["sec"] + t["nanosec"] * 1e-9


def _finite(x):
    return x if isinstance(x, (int, float)) and math.isfinite(x) else None


def disk_free_bytes(path: str):
    """Free bytes on the file system holding the folder ``path``, or None when that folder is not on
    this machine (a recorder elsewhere: its disk is not ours to report)."""
    try:
        return shutil.disk_usage(path).free if path and os.path.isdir(path) else None
    except OSError:
        return None


class ViewState:
    """Everything the page shows, kept for ``history_s`` of metrics and ``waveform_s`` of preview
    (sample clock of each sensor), the last ``max_passages`` passages and ``max_alarms`` alarm
    episodes."""

    def __init__(self, history_s: float = 600.0, waveform_s: float = 30.0, max_passages: int = 20,
                 max_alarms: int = 200, clock=time.time, disk_free=disk_free_bytes):
        self.history_s, self.waveform_s = history_s, waveform_s
        self.max_passages, self.max_alarms = max_passages, max_alarms
        self.clock, self.disk_free = clock, disk_free
        self.lock = threading.Lock()
        self.n = 0                      # running number of series entries
        self.sensors: dict[str, dict] = {}
        self.alarms: collections.OrderedDict[str, dict] = collections.OrderedDict()
        self._open: dict[tuple, str] = {}     # episode (without stamp) -> row key of its open row
        self._seen_alarms: set = set()
        self.passages: dict[str, dict] = {}
        self.statuses: dict[str, dict] = {}
        self.counts = collections.Counter()   # messages in, per kind
        self._new: dict[str, list] = {"metrics": [], "preview": []}
        self._changed_alarms: set = set()
        self._changed_passages: set = set()
        self._oldest_rx = None          # receive time of the oldest message not yet pushed [s]

    # -------------------------------------------------------------------------------- messages in

    def _sensor(self, sid: str) -> dict:
        s = self.sensors.get(sid)
        if s is None:
            s = self.sensors[sid] = {"meta": {"sensor_id": sid, "axes": [], "location": "",
                                              "din4150_3_class": "", "din4150_2_class": ""},
                                     "t_rx": self.clock(),
                                     "metrics": collections.deque(), "preview": collections.deque()}
        return s

    def _received(self, kind: str):
        self.counts[kind] += 1
        if self._oldest_rx is None:
            self._oldest_rx = self.clock()

    @staticmethod
    def _trim(series: collections.deque, keep_s: float):
        t_last = series[-1]["t"]
        while series and series[0]["t"] < t_last - keep_s:
            series.popleft()
        while len(series) > 20000:  # stamps that do not advance must not grow it without end
            series.popleft()

    def on_metrics(self, m: dict):
        """A VibrationMetrics message (JSON form)."""
        with self.lock:
            self._received("metrics")
            s = self._sensor(m["sensor_id"])
            s["t_rx"] = self.clock()
            s["meta"].update(axes=[a["axis"] for a in m["axes"]], din4150_3_class=m["din4150_3_class"],
                             din4150_2_class=m["din4150_2_class"])
            self.n += 1
            e = {"n": self.n, "sensor_id": m["sensor_id"], "t": stamp_s(m["header"]["stamp"]),
                 "t0": stamp_s(m["interval_start"]),
                 "axes": {a["axis"]: {k: _finite(v) for k, v in a.items() if k not in ("axis", "frequency_method")}
                          | {"frequency_method": a["frequency_method"]} for a in m["axes"]}}
            s["metrics"].append(e)
            self._trim(s["metrics"], self.history_s)
            self._new["metrics"].append(e)

    def on_preview(self, p: dict):
        """A VibrationPreview message (JSON form)."""
        with self.lock:
            self._received("preview")
            s = self._sensor(p["sensor_id"])
            s["t_rx"] = self.clock()
            if p["header"]["frame_id"]:
                s["meta"]["location"] = p["header"]["frame_id"]
            if not s["meta"]["axes"]:
                s["meta"]["axes"] = list(p["axes"])
            self.n += 1
            e = {"n": self.n, "sensor_id": p["sensor_id"], "t": stamp_s(p["header"]["stamp"]),
                 "dt": _finite(p["interval_s"]), "axes": list(p["axes"]),
                 "peak": [_finite(x) for x in p["peak_m_s"]], "v": [_finite(x) for x in p["v_m_s"]],
                 "kb_f": [_finite(x) for x in p["kb_f"]]}
            s["preview"].append(e)
            self._trim(s["preview"], self.waveform_s)
            self._new["preview"].append(e)

    def on_alarm(self, a: dict):
        """A VibrationAlarm message (JSON form): one row per episode (WARNING, then ALARM, then CLEAR
        update the same row); the same message twice (a transient-local history) counts once."""
        t = stamp_s(a["header"]["stamp"])
        episode = (a["source"], a["standard"], a["sensor_id"], a["axis"], a["quantity"], a["episode_id"])
        ident = episode + (a["severity"], t)
        with self.lock:
            self._received("alarms")
            if ident in self._seen_alarms:
                return
            self._seen_alarms.add(ident)
            key = self._open.get(episode) if a["episode_id"] else None
            row = self.alarms.get(key) if key else None
            if row is None:
                key = f"{a['source']}:{a['sensor_id']}:{a['axis']}:{a['quantity']}:{a['episode_id']}:{round(t * 1e6)}"
                row = {"key": key, "episode_id": a["episode_id"], "source": "predicted" if a["source"] == 1 else "measured",
                       "standard": a["standard"], "clause": a["clause"], "sensor_id": a["sensor_id"],
                       "axis": a["axis"], "quantity": a["quantity"], "t": t, "severity": SEVERITY_NAMES.get(a["severity"], str(a["severity"])),
                       "active": a["severity"] != CLEAR, "t_clear": None, "acknowledged": None}
                self.alarms[key] = row
                while len(self.alarms) > self.max_alarms:
                    old, _ = self.alarms.popitem(last=False)
                    self._open = {k: v for k, v in self._open.items() if v != old}
            if a["severity"] == CLEAR:
                row.update(active=False, t_clear=t)
                self._open.pop(episode, None)
            else:
                rank = {"INFO": 0, "WARNING": 1, "ALARM": 2}
                new = SEVERITY_NAMES.get(a["severity"], str(a["severity"]))
                if rank.get(new, 2) >= rank.get(row["severity"], 2):
                    row["severity"] = new
                if a["episode_id"]:
                    self._open[episode] = key
            row.update(value=_finite(a["value"]), limit=_finite(a["limit"]), frequency=_finite(a["frequency"]),
                       passage_id=a["passage_id"], text=a["text"])
            self._changed_alarms.add(key)

    def on_passage(self, p: dict):
        """A PassageEvent (JSON form); a passage published again (with its prediction) replaces it."""
        with self.lock:
            self._received("passages")
            e = {k: p[k] for k in ("passage_id", "vehicle", "speed_method", "speed_note")}
            e.update(origin="announced" if p["origin"] == 1 else "detected", start=stamp_s(p["start"]),
                     end=stamp_s(p["end"]), speed=_finite(p["speed"]),
                     speed_uncertainty=_finite(p["speed_uncertainty"]), vehicle_score=_finite(p["vehicle_score"]),
                     sensors=[{k: (_finite(v) if not isinstance(v, str) else v) for k, v in r.items()}
                              for r in p["sensors"]])
            self.passages[e["passage_id"]] = e
            for old in sorted(self.passages.values(), key=lambda x: x["start"])[:-self.max_passages]:
                del self.passages[old["passage_id"]]
                self._changed_passages.discard(old["passage_id"])
            if e["passage_id"] in self.passages:
                self._changed_passages.add(e["passage_id"])

    def on_diagnostics(self, d: dict):
        """A DiagnosticArray (JSON form): the latest of each status, by name."""
        now = self.clock()
        with self.lock:
            self._received("diagnostics")
            for st in d["status"]:
                self.statuses[st["name"]] = {"name": st["name"], "level": st["level"], "message": st["message"],
                                             "hardware_id": st["hardware_id"], "node": d["header"]["frame_id"],
                                             "values": {kv["key"]: kv["value"] for kv in st["values"]},
                                             "t_rx": now}

    def acknowledge(self, key: str, by: str = "") -> bool:
        """Mark an alarm row acknowledged (it stays in the list); False if there is no such row."""
        with self.lock:
            row = self.alarms.get(key)
            if row is None:
                return False
            if row["acknowledged"] is None:
                row["acknowledged"] = {"t": self.clock(), "by": by}
                self._changed_alarms.add(key)
            return True

    # -------------------------------------------------------------------------------- JSON out

    def _diagnostics(self, now):
        out = []
        for st in sorted(self.statuses.values(), key=lambda s: (s["node"], s["name"])):
            age = now - st["t_rx"]
            out.append(st | {"age_s": age, "stale": age > STALE_AFTER_S})
        return out

    def _recorder(self, now):
        """The recorder's status: bag folder, size, files, messages, dropped, free disk, and the
        completeness of each recorded sensor topic."""
        main = self.statuses.get("railvib recorder")
        if main is None:
            return None
        v = main["values"]
        free = v.get("free_bytes")
        free = float(free) if free not in (None, "") else self.disk_free(main["hardware_id"])
        topics = []
        for name, st in sorted(self.statuses.items()):
            if name.startswith("railvib recorder: "):
                c = st["values"].get("completeness")
                topics.append({"topic": st["hardware_id"] or name[len("railvib recorder: "):],
                               "completeness": float(c) if c not in (None, "", "None") else None,
                               "level": st["level"], "message": st["message"], "values": st["values"]})
        def num(k):
            try:
                return float(v[k])
            except (KeyError, ValueError):
                return None
        return {"bag": main["hardware_id"], "level": main["level"], "message": main["message"],
                "bytes": num("bytes"), "files": num("files"), "messages": num("messages"),
                "dropped": num("dropped_by_recorder"), "free_bytes": free, "age_s": now - main["t_rx"],
                "stale": now - main["t_rx"] > STALE_AFTER_S, "topics": topics}

    def _common(self, now):
        return {"t": now, "sensors": {sid: s["meta"] | {"age_s": now - s["t_rx"]} for sid, s in sorted(self.sensors.items())},
                "diagnostics": self._diagnostics(now), "recorder": self._recorder(now),
                "counts": dict(self.counts), "n": self.n}

    def snapshot(self) -> dict:
        """Everything, for a page that has just connected."""
        now = self.clock()
        with self.lock:
            out = self._common(now)
            out.update(type="snapshot",
                       metrics=[e for s in self.sensors.values() for e in s["metrics"]],
                       preview=[e for s in self.sensors.values() for e in s["preview"]],
                       alarms=[dict(r) for r in self.alarms.values()],
                       passages=sorted(self.passages.values(), key=lambda x: x["start"]))
            return out

    def take_update(self) -> dict:
        """What changed since the last call; ``lag_s``: how long the oldest message in it waited."""
        now = self.clock()
        with self.lock:
            out = self._common(now)
            out.update(type="update", metrics=self._new["metrics"], preview=self._new["preview"],
                       alarms=[dict(self.alarms[k]) for k in self.alarms if k in self._changed_alarms],
                       passages=[self.passages[k] for k in sorted(self._changed_passages,
                                                                   key=lambda k: self.passages[k]["start"])],
                       lag_s=(now - self._oldest_rx) if self._oldest_rx is not None else None)
            self._new = {"metrics": [], "preview": []}
            self._changed_alarms, self._changed_passages = set(), set()
            self._oldest_rx = None
            return out
