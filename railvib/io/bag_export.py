"""A bag's topics as CSV and JSON lines (the form of msgs_json/): ``railvib bag export``'s core."""
from __future__ import annotations

import csv
import json
import logging
import math
import pathlib

import numpy as np

from railvib import topics as T
from railvib.io.bags import BagError, Decoder, bag_info, iter_raw
from railvib.io.msg_schema import to_json


def _flatten(d, prefix=""):
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}{k}."))
    elif isinstance(d, list):
        if all(not isinstance(x, (dict, list)) for x in d):
            out[prefix[:-1]] = json.dumps(d)
        else:
            for i, v in enumerate(d):
                out.update(_flatten(v, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = d
    return out


FORMATS = ("csv", "jsonl")


def export(bag, out_dir, topics=None, formats=FORMATS, progress="stderr", warn=None) -> list[pathlib.Path]:
    """Topics of ``bag`` as CSV and JSON lines in ``out_dir``; a progress bar (or a line per tenth)
    on ``progress`` (None: quiet). What is not exported (a type that does not decode, a damaged
    message) is said through ``warn(text)`` (default: the ``railvib.bag_export`` logger)."""
    warn = warn or logging.getLogger("railvib.bag_export").warning
    from railvib.progress import Progress
    info = bag_info(bag, completeness=False)
    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise BagError(f"--format {','.join(bad)}: expected csv, jsonl or both (csv,jsonl)")
    missing = [t for t in (topics or []) if t not in info.topics]
    if missing:
        raise BagError(f"{bag}: topics not in the bag: {missing}; it has {sorted(info.topics)}")
    dec = Decoder(info)
    wanted = set(topics or info.topics)
    for p in dec.problems:
        if p.split(":", 1)[0] in wanted:
            warn(p)
    out_dir = pathlib.Path(out_dir)
    jsonl, rows, sensor_csv = {}, {}, {}
    written, skipped = [], {}

    def fname(topic, ext):
        return out_dir / (topic.strip("/").replace("/", "__") + ext)
    bar = Progress(sum(t.count for name, t in info.topics.items() if name in wanted), progress, "export", "messages")
    for k, (topic, type_name, t_ns, data) in enumerate(iter_raw(bag, topics, info), 1):
        bar(k)
        if not dec.can_decode(type_name):
            skipped[topic] = skipped.get(topic, 0) + 1
            continue
        try:
            msg = dec.decode(type_name, data)
        except Exception as exc:
            warn(f"{topic}: message at {t_ns} ns does not decode as {type_name} ({exc}); skipped")
            skipped[topic] = skipped.get(topic, 0) + 1
            continue
        out_dir.mkdir(parents=True, exist_ok=True)
        doc = to_json(msg, type_name)
        if "jsonl" in formats:
            if topic not in jsonl:
                jsonl[topic] = open(fname(topic, ".jsonl"), "w")
                written.append(fname(topic, ".jsonl"))
            jsonl[topic].write(json.dumps({"topic": topic, "type": type_name, "log_time_ns": t_ns, "msg": doc}) + "\n")
        if "csv" in formats:
            if type_name == T.SENSOR_TYPE:
                if topic not in sensor_csv:
                    fh = open(fname(topic, ".csv"), "w", newline="")
                    w = csv.writer(fh)
                    w.writerow(["time_s"] + [f"{a}_m_s" for a in doc["axes"]] + ["sequence", "flags"])
                    sensor_csv[topic] = (fh, w)
                    written.append(fname(topic, ".csv"))
                fh, w = sensor_csv[topic]
                n = doc["samples_per_axis"]
                s = np.asarray(msg.samples, dtype=np.float64).reshape(len(doc["axes"]), n)
                t0 = doc["header"]["stamp"]["sec"] + doc["header"]["stamp"]["nanosec"] * 1e-9
                for i in range(n):
                    w.writerow([f"{t0 + i / doc['sample_rate']:.6f}"] + [f"{x:.9g}" for x in s[:, i]]
                               + [doc["sequence"], doc["flags"]])
            else:
                rows.setdefault(topic, []).append({"log_time_ns": t_ns, **_flatten(doc)})
    for fh in jsonl.values():
        fh.close()
    for fh, _ in sensor_csv.values():
        fh.close()
    for topic, rs in rows.items():
        cols = list(dict.fromkeys(k for r in rs for k in r))
        with open(fname(topic, ".csv"), "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=cols)
            w.writeheader()
            for r in rs:
                w.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()})
        written.append(fname(topic, ".csv"))
    undecodable = {p.split(":", 1)[0] for p in dec.problems}
    for topic, n in sorted(skipped.items()):
        if topic not in undecodable:  # (those were named above)
            warn(f"{topic}: {n} messages not exported")
    if not written:
        raise BagError(f"{bag}: nothing exported: " + ("; ".join(dec.problems) if dec.problems
                                                        else "the topics hold no decodable message"))
    return written
