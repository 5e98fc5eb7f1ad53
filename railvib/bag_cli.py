"""``railvib bag info|recover|export BAG``: inspect, repair and export recorded campaigns (offline)."""
from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import pathlib
import sys

import numpy as np

from railvib import topics as T
from railvib.io.bags import BagError, Decoder, bag_info, iter_raw, recover
from railvib.io.msg_schema import to_json


def _fmt_time(ns):
    return datetime.datetime.fromtimestamp(ns / 1e9, datetime.timezone.utc).isoformat(timespec="milliseconds")


def cmd_info(args) -> int:
    info = bag_info(args.bag)
    if args.json:
        print(json.dumps({"path": info.path, "storage": info.storage, "files": info.files,
                          "size_bytes": info.size_bytes, "duration_s": info.duration_s,
                          "start_ns": info.start_ns, "end_ns": info.end_ns, "messages": info.message_count,
                          "topics": {k: {"type": t.type, "count": t.count} for k, t in info.topics.items()},
                          "completeness": info.completeness, "problems": info.problems}))
        return 0
    print(f"Files:             {', '.join(info.files)}")
    print(f"Bag size:          {info.size_bytes / 1e6:.3f} MB")
    print(f"Storage id:        {info.storage}")
    print(f"Duration:          {info.duration_s:.3f} s")
    if info.start_ns:
        print(f"Start:             {_fmt_time(info.start_ns)}")
        print(f"End:               {_fmt_time(info.end_ns)}")
    print(f"Messages:          {info.message_count}")
    print("Topic information:")
    for name, t in sorted(info.topics.items()):
        print(f"  Topic: {name} | Type: {t.type} | Count: {t.count} | Serialization Format: cdr")
    sensors = {k: v for k, v in info.completeness.items() if k.startswith(T.SENSOR_PREFIX)}
    if sensors:
        print("Data completeness per sensor (from the chunks the files hold):")
        for name, c in sorted(sensors.items()):
            held = c.get("held", c.get("received", 0))
            line = (f"  {name}: {c['completeness'] * 100:.3f} % ({held} of {c['expected']} chunks; "
                    f"{c['lost_in_transport']} lost in transport")
            if c.get("restarts"):
                line += (f"; {c['lost_across_restarts']} lost across {c['restarts']} driver restart(s) "
                         f"({c['lost_across_restarts_s']:.3f} s)")
            if c.get("dropped_by_recorder"):
                line += f"; {c['dropped_by_recorder']} dropped by the recorder"
            if c.get("missing_from_files"):
                line += f"; {c['missing_from_files']} recorded but missing from the files"
            if c.get("duplicates"):
                line += f"; {c['duplicates']} duplicates"
            print(line + f"; device gaps {c['device_gaps']} ({c['device_gap_samples']} samples))")
    rec = info.completeness.get("_recorder")
    if rec is not None:
        print(f"Dropped by the recorder: {rec.get('dropped_by_recorder', 0)}")
    resumed = info.custom_data.get("resumed_count")
    if resumed:
        print(f"Resumed:           {resumed} time(s), at {info.custom_data.get('resumed_at', '?')}")
    for p in info.problems:
        print(f"problem: {p}")
    return 0


def cmd_recover(args) -> int:
    rep = recover(args.bag)
    if rep["healthy"]:
        print(f"{args.bag}: healthy ({len(rep['files'])} files, {rep['messages']} messages); nothing to recover, "
              "nothing changed")
        return 0
    for name, f in rep["files"].items():
        print(f"{name}: {f['messages']} messages kept" + (f"; {f['damage']}" if f["damage"] else ""))
    print(f"recovered {len(rep['files'])} damaged file(s) ({rep['messages']} messages); originals kept as "
          "*.mcap.damaged")
    return 0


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


def export(bag, out_dir, topics=None, formats=FORMATS, progress=sys.stderr) -> list[pathlib.Path]:
    """Topics of ``bag`` as CSV and JSON lines in ``out_dir``; a progress bar (or a line per tenth)
    on ``progress`` (None: quiet)."""
    from railvib.prediction.study import progress_line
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
            print(f"railvib bag export: warning: {p}", file=sys.stderr)
    out_dir = pathlib.Path(out_dir)
    jsonl, rows, sensor_csv = {}, {}, {}
    written, skipped = [], {}

    def fname(topic, ext):
        return out_dir / (topic.strip("/").replace("/", "__") + ext)
    total = sum(t.count for name, t in info.topics.items() if name in wanted)
    step = max(1, total // 200)
    for k, (topic, type_name, t_ns, data) in enumerate(iter_raw(bag, topics, info), 1):
        if k % step == 0 or k == total:
            progress_line(min(k, total), total, progress, label="export", what="messages")
        if not dec.can_decode(type_name):
            skipped[topic] = skipped.get(topic, 0) + 1
            continue
        try:
            msg = dec.decode(type_name, data)
        except Exception as exc:
            print(f"railvib bag export: warning: {topic}: message at {t_ns} ns does not decode as {type_name} "
                  f"({exc}); skipped", file=sys.stderr)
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
            print(f"railvib bag export: warning: {topic}: {n} messages not exported", file=sys.stderr)
    if not written:
        raise BagError(f"{bag}: nothing exported: " + ("; ".join(dec.problems) if dec.problems
                                                        else "the topics hold no decodable message"))
    return written


def cmd_export(args) -> int:
    topics = [t for t in args.topics.split(",") if t] if args.topics else None
    for p in export(args.bag, args.out, topics, tuple(args.format.split(","))):
        print(p)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="railvib bag", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("info", help="topics, types, counts, duration, size, completeness per sensor")
    p.add_argument("bag", type=pathlib.Path)
    p.add_argument("--json", action="store_true")
    p = sub.add_parser("recover", help="rebuild damaged MCAP files from their complete chunks")
    p.add_argument("bag", type=pathlib.Path)
    p = sub.add_parser("export", help="topics as CSV and JSON lines (the form of msgs_json/)")
    p.add_argument("bag", type=pathlib.Path)
    p.add_argument("--topics", help="comma-separated topics (default: all)")
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("--format", default="csv,jsonl")
    args = ap.parse_args(argv)
    try:
        return {"info": cmd_info, "recover": cmd_recover, "export": cmd_export}[args.cmd](args)
    except BagError as exc:
        print(f"railvib bag: {exc}", file=sys.stderr)
        return 2
