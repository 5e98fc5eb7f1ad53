"""The report as one self-contained HTML file: CSS inline, figures as data: URIs, no script, no URL.

Every number a reader may want to check carries its exact value in a ``data-value`` attribute (JSON)
beside the rounded text, in rows that name the bag, channel, period or passage (``data-bag``,
``data-channel``, ``data-period``, ``data-passage-id``), so a test or a script can read them back.
"""
from __future__ import annotations

import html
import json
import pathlib

from railvib.report.build import POST_S, PRE_S, utc

CSS = (pathlib.Path(__file__).with_name("report.css")).read_text()

#: the sections in the order printed: (anchor, title)
SECTIONS = [("campaign", "1 Campaign"), ("instruments", "2 Instruments and calibration"),
            ("completeness", "3 Data completeness"), ("din4150-3", "4 Structures: DIN 4150-3"),
            ("din4150-2", "5 People in buildings: DIN 4150-2"), ("passages", "6 Passages"),
            ("worst", "7 The worst passages"), ("alarms", "8 Alarms"), ("settings", "9 Settings and software")]


def e(x) -> str:
    return html.escape("" if x is None else str(x), quote=True)


def fmt(x, p=3) -> str:
    return "–" if x is None else f"{x:.{p}f}"


def cell(key, value, p=3, text=None, cls="") -> str:
    """A table cell with the exact value in data-value (JSON) and the rounded one as text."""
    shown = text if text is not None else (fmt(value, p) if isinstance(value, (int, float)) or value is None
                                           else e(value))
    c = f' class="{cls}"' if cls else ""
    return f'<td{c} data-key="{e(key)}" data-value="{e(json.dumps(value))}">{shown}</td>'


def table(headers, rows, cls="") -> str:
    head = "".join(f"<th>{h}</th>" for h in headers)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table>'


def verdict_cls(v: str) -> str:
    return {"below": "ok", "met": "ok", "exceeded": "bad", "not met": "bad"}.get(v, "undet")


def _span(rep) -> tuple:
    infos = [b["info"] for b in rep["bags"]]
    start = min(i.start_ns for i in infos) / 1e9
    end = max(i.end_ns for i in infos) / 1e9
    return start, end


def campaign(rep) -> str:
    start, end = _span(rep)
    names = sorted({b["info"].custom_data.get("campaign", "-") for b in rep["bags"]})
    rows = [f"<tr><th>campaign</th><td>{e(', '.join(names))}</td></tr>",
            f"<tr><th>input</th><td>{e(rep['input'])}</td></tr>",
            f"<tr><th>from</th><td>{e(utc(start))}</td></tr>", f"<tr><th>to</th><td>{e(utc(end))}</td></tr>",
            f'<tr><th>duration</th>{cell("duration_s", end - start, 1, f"{(end - start) / 60:.1f} min ({end - start:.1f} s)")}</tr>',
            f'<tr><th>bags</th>{cell("bags", len(rep["bags"]), 0, str(len(rep["bags"])))}</tr>',
            f"<tr><th>software</th><td>{e(rep['software'])}</td></tr>",
            f"<tr><th>report generated</th><td>{e(rep['generated'])}</td></tr>"]
    bag_rows = []
    for i, b in enumerate(rep["bags"]):
        info = b["info"]
        bag_rows.append(f'<tr data-bag="{i}"><td>{e(b["path"])}</td><td>{e(info.custom_data.get("campaign", "-"))}</td>'
                        f"<td>{e(utc(info.start_ns / 1e9))}</td>{cell('duration_s', info.duration_s, 1)}"
                        f"<td>{len(info.files)}</td>{cell('size_mb', info.size_bytes / 1e6, 2)}"
                        f"{cell('messages', info.message_count, 0, str(info.message_count))}"
                        f"{cell('passages', len(b['passages']), 0, str(len(b['passages'])))}</tr>")
    worst = _overall_verdicts(rep)
    return ("<table class='kv'>" + "".join(rows) + "</table>" + worst +
            "<h3>Recordings</h3>" + table(["bag", "campaign", "start", "duration [s]", "files", "size [MB]",
                                           "messages", "passages"], bag_rows))


def _overall_verdicts(rep) -> str:
    """One sentence per standard: the worst channel over all bags."""
    items3, items2 = [], []
    for i, b in enumerate(rep["bags"]):
        for period, a in b["analysis"].items():
            for n, c in a["channels"].items():
                if period == rep["periods"][0] and c["din4150_3"]["utilisation"] is not None:
                    items3.append((c["din4150_3"]["utilisation"], n, c, i))   # None: an axis the location does not judge
                if c["kb_fmax"] is not None:
                    items2.append((c["din4150_2"]["verdict"], n, c, period, i))
    out = []
    if items3:
        u, n, c, i = max(items3, key=lambda x: x[0])
        out.append(f"<li>DIN 4150-3: the largest utilisation is {u:.2f} at <b>{e(n)}</b> "
                   f"(PPV {c['ppv_mm_s']:.3f} mm/s at {fmt(c['dominant_frequency_hz'], 1)} Hz against "
                   f"{c['din4150_3']['limit_mm_s']:.2f} mm/s, {e(c['din4150_3']['class'])}): "
                   f"<span class='{verdict_cls(c['din4150_3']['verdict'])}'>{e(c['din4150_3']['verdict'])}</span>.</li>")
    for period in rep["periods"]:
        bad = [x for x in items2 if x[3] == period and x[0] != "met"]
        met = [x for x in items2 if x[3] == period and x[0] == "met"]
        if bad:
            out.append(f"<li>DIN 4150-2, {e(period)}: {len(bad)} of {len(bad) + len(met)} channels not met or "
                       f"undetermined ({e(', '.join(sorted({x[1] for x in bad})))}).</li>")
        elif met:
            out.append(f"<li>DIN 4150-2, {e(period)}: met at all {len(met)} channels.</li>")
    return "<h3>Findings</h3><ul>" + "".join(out) + "</ul>" if out else ""


def instruments(rep) -> str:
    rows, custom = [], []
    for i, b in enumerate(rep["bags"]):
        for sid, s in sorted(b["instruments"].items()):
            classes = sorted({c["din4150_3"]["class"] for n, c in b["analysis"][rep["periods"][0]]["channels"].items()
                              if n.split("/")[0] == sid})
            rows.append(f'<tr data-bag="{i}" data-sensor="{e(sid)}"><td>{e(sid)}</td><td>{e(s["kind"])}</td>'
                        f"<td>{e(s['quantity'])} [{e(s['unit'])}]</td><td>{e(', '.join(s['axes']))}</td>"
                        f"{cell('sample_rate_hz', s['sample_rates_hz'][0] if len(s['sample_rates_hz']) == 1 else s['sample_rates_hz'], 6, ', '.join(f'{r:g}' for r in s['sample_rates_hz']))}"
                        f"<td>{e(s['location'] or '-')}</td><td>{e('; '.join(classes))}</td>"
                        f"{cell('chunks', s['chunks'], 0, str(s['chunks']))}<td>{e(utc(s['first_s']))}</td>"
                        f"<td>{e(utc(s['last_s']))}</td></tr>")
        cd = {k: v for k, v in b["info"].custom_data.items() if k != "railvib_completeness"}
        custom.append(f"<tr><td>{e(b['path'])}</td><td><code>{e(json.dumps(cd, sort_keys=True))}</code></td></tr>")
    return (table(["sensor", "kind", "quantity [unit]", "axes", "sample rate [Hz]", "location", "DIN 4150-3 class",
                   "chunks", "first sample", "last sample"], rows) +
            "<p class='note'>The samples in the bag are calibrated by the sensor driver to the quantity and SI unit "
            "shown (velocity in m/s). The DIN 4150-3 class of each sensor follows its location (the chunks' "
            "frame_id), as the live comparator judges it. What the recorder stored about the campaign "
            "(metadata.yaml custom_data):</p>" + table(["bag", "custom_data"], custom, "small"))


def completeness(rep) -> str:
    rows = []
    for i, b in enumerate(rep["bags"]):
        for topic, s in sorted(b["info"].completeness.items()):
            if topic.startswith("_"):
                continue
            pct = s["completeness"] * 100
            rows.append(f'<tr data-bag="{i}" data-topic="{e(topic)}"><td>{e(topic)}</td>'
                        f"{cell('completeness', s['completeness'], 6, f'{pct:.3f} %', 'ok' if pct >= 99.9 else 'bad')}"
                        f"{cell('held', s['held'], 0, str(s['held']))}{cell('expected', s['expected'], 0, str(s['expected']))}"
                        f"<td>{s['lost_in_transport']}</td><td>{s['lost_across_restarts']} ({s['restarts']} restarts)</td>"
                        f"<td>{s['dropped_by_recorder']}</td><td>{s['missing_from_files']}</td>"
                        f"<td>{s['device_gaps']} ({s['device_gap_samples']} samples)</td></tr>")
        drop = b["info"].completeness.get("_recorder", {}).get("dropped_by_recorder", 0)
        if drop:
            rows.append(f"<tr data-bag='{i}'><td colspan='9'>dropped by the recorder (all topics): {drop}</td></tr>")
    probs = [f"<li>{e(p)}</li>" for b in rep["bags"] for p in b["problems"]]
    return (table(["sensor topic", "completeness", "chunks held", "expected", "lost in transport",
                   "lost across driver restarts", "dropped by recorder", "missing from files", "device gaps"], rows) +
            ("<h3>Damage and problems found</h3><ul>" + "".join(probs) + "</ul>" if probs else
             "<p class='note'>No damage found in the files.</p>"))


def din4150_3(rep) -> str:
    out = []
    p0 = rep["periods"][0]
    for i, b in enumerate(rep["bags"]):
        rows = []
        for n, c in b["analysis"][p0]["channels"].items():
            d = c["din4150_3"]
            rows.append(f'<tr data-bag="{i}" data-channel="{e(n)}"><td>{e(n)}</td><td>{e(d["class"])}</td>'
                        f"{cell('ppv_mm_s', c['ppv_mm_s'], 3)}{cell('dominant_frequency_hz', c['dominant_frequency_hz'], 1)}"
                        f"<td>{e(c['frequency_method'])}</td>{cell('limit_mm_s', d['limit_mm_s'], 2)}"
                        f"{cell('utilisation', d['utilisation'], 3)}"
                        f"{cell('din4150_3_verdict', d['verdict'], cls=verdict_cls(d['verdict']))}"
                        f"<td>{e(utc(c['peak_time_s']))}</td></tr>")
        out.append(f"<h3>{e(b['path'])}</h3>" + table(["channel", "class", "PPV [mm/s]", "f [Hz]", "frequency from",
                                                      "guideline [mm/s]", "utilisation", "verdict", "peak at"], rows))
        figs = "".join(f'<figure><img alt="DIN 4150-3 chart of {e(sid)}" src="{uri}">'
                       f"<figcaption>{e(sid)}: the guideline lines of DIN 4150-3 (log-log) with the record maximum of "
                       f"each axis and every passage (PPV of the passage at the dominant frequency of its time "
                       f"history).</figcaption></figure>" for sid, uri in b["charts"].items())
        out.append(f"<div class='figs'>{figs}</div>")
    return "".join(out)


def din4150_2(rep) -> str:
    out = []
    for i, b in enumerate(rep["bags"]):
        rows = []
        for period in rep["periods"]:
            for n, c in b["analysis"][period]["channels"].items():
                d = c["din4150_2"]
                inv = " (investigate)" if d.get("investigate") else ""
                rows.append(f'<tr data-bag="{i}" data-channel="{e(n)}" data-period="{e(period)}"><td>{e(n)}</td>'
                            f"<td>{e(period)}</td><td>{e(d['class'])}</td>{cell('kb_fmax', c['kb_fmax'], 3)}"
                            f"{cell('kb_ftm', c['kb_ftm'], 3)}{cell('kb_ftr', d['kb_ftr'], 3)}"
                            f"{cell('a_u', d['a_u'], 3)}{cell('a_o', d['a_o'], 3, (fmt(d['a_o'], 3) + ('' if d['a_o_is_criterion'] else ' (no criterion)')) if d['a_o'] is not None else None)}"
                            f"{cell('a_r', d['a_r'], 3)}"
                            f"{cell('din4150_2_verdict', d['verdict'], text=e(d['verdict']) + inv, cls=verdict_cls(d['verdict']))}"
                            f"<td class='reason'>{e(d.get('reason'))}</td></tr>")
        out.append(f"<h3>{e(b['path'])}</h3>" + table(["channel", "period", "class", "KB_Fmax", "KB_FTm", "KB_FTr",
                                                      "A_u", "A_o", "A_r", "verdict", "reason"], rows))
    s = rep["settings"] or {}
    out.append("<p class='note'>KB_F(t): DIN 45669-1 weighting, exponential r.m.s. with τ = 0.125 s; KB_FTm over "
               f"{'30 s clock cycles' if s.get('cycles') == 'clock' else 'the record as one cycle'}; KB_FTr over the "
               "reference time of the period "
               + ("as if the record stood for the whole period (the conservative choice)" if s.get('trains_per_hour') is None
                  else f"with {s['trains_per_hour']:g} passages per hour")
               + ". Each period is judged with its own limits (Table 1).</p>")
    return "".join(out)


def _speed_text(p) -> str:
    m = p.get("speed_method") or ""
    if p.get("speed_kmh") is None:
        return f"– ({e(m or 'unknown')}{': ' + e(p['speed_note']) if p.get('speed_note') else ''})"
    unc = f" ± {p['speed_uncertainty_kmh']:.2f}" if p.get("speed_uncertainty_kmh") is not None else ""
    how = {"axle_spacing": "from the axle spacing", "nominal": "nominal (no estimate)",
           "announced": "announced"}.get(m, m)
    return f"{p['speed_kmh']:.1f}{unc} km/h, {e(how)}"


def passages(rep) -> str:
    rows, n = [], 0
    for i, b in enumerate(rep["bags"]):
        for p in b["passages"]:
            n += 1
            rec = p.get("recorded") or {}
            pred = {f"{s['sensor_id']}/{s['axis']}": s for s in rec.get("sensors", [])}
            first = True
            for sid, axis, ppv, kb in p["sensors"]:
                name = f"{sid}/{axis}"
                pr = pred.get(name, {})
                head = (f"<td rowspan='{len(p['sensors'])}'>{e(p['passage_id'])}<br>{e(utc(p['t_start_s']))}<br>"
                        f"{p['t_end_s'] - p['t_start_s']:.1f} s</td><td rowspan='{len(p['sensors'])}'>"
                        f"{e(p.get('vehicle') or '–')}</td><td rowspan='{len(p['sensors'])}'>{_speed_text(p)}</td>"
                        if first else "")
                first = False
                ppv_mm = None if ppv is None else ppv * 1e3
                rows.append(f'<tr data-bag="{i}" data-passage-id="{e(p["passage_id"])}" data-channel="{e(name)}">'
                            f"{head}<td>{e(name)}</td>{cell('ppv_mm_s', ppv_mm, 3)}"
                            f"{cell('frequency_hz', p['frequency_hz'].get(name), 1)}"
                            f"{cell('predicted_ppv_mm_s', pr.get('predicted_ppv_mm_s'), 3)}"
                            f"{_interval_cell(pr.get('predicted_ppv_mm_s_interval'))}{cell('kb_fmax', kb, 3)}"
                            f"{cell('predicted_kb_fmax', pr.get('predicted_kb_fmax'), 3)}"
                            f"{cell('ppv_error_db', pr.get('ppv_error_db'), 1)}</tr>")
        for r in b["only_recorded"]:
            rows.append(f'<tr data-bag="{i}" data-recorded-only="{e(r["passage_id"])}"><td>{e(r["passage_id"])}<br>'
                        f"{e(utc(r['t_start_s']))}</td><td>{e(r['vehicle'] or '–')}</td><td>{_speed_text(r)}</td>"
                        "<td colspan='8'>published live on /railvib/passages, not found again by the offline "
                        "analysis (e.g. cut at the end of the recording)</td></tr>")
    live = any(p.get("recorded") for b in rep["bags"] for p in b["passages"])
    return (f'<p>{n} passage{"s" if n != 1 else ""} found by the analysis '
            f'(<span data-key="passage_count" data-value="{n}">{n}</span>). Measured values: the offline analysis '
            "(the live comparator's core). Predicted values: as published live on /railvib/passages"
            + ("" if live else " (none recorded in this campaign)") + ".</p>" +
            table(["passage", "vehicle", "speed (how obtained)", "channel", "PPV [mm/s]", "f [Hz]",
                   "predicted PPV [mm/s]", "its interval [mm/s]", "KB_Fmax", "predicted KB_Fmax", "PPV error [dB]"],
                  rows, "small"))


def _interval_cell(iv) -> str:
    """A table cell with the live prediction's PPV interval [mm/s] ('–' without one)."""
    if not iv or None in iv:
        return "<td data-key='predicted_ppv_mm_s_interval' data-value='null'>–</td>"
    return (f"<td data-key='predicted_ppv_mm_s_interval' data-value=\"{e(json.dumps(iv))}\">"
            f"{fmt(iv[0], 3)}–{fmt(iv[1], 3)}</td>")


def _predicted(rep, b, pid) -> str:
    """The predicted histories of one worst passage, or one sentence why there are none."""
    site = rep.get("site")
    if site is None:
        return ("<p class='note' data-predicted='none'>No predicted time history: the report was made without "
                "<code>--site</code>.</p>")
    panels = b.get("predicted", {}).get(pid)
    if panels is None:
        return (f"<p class='note' data-predicted='none'>No predicted time history: no /railvib/forces recorded "
                f"for passage {e(pid)}.</p>")
    if not panels:
        return (f"<p class='note' data-predicted='none'>No predicted time history: site {e(site['name'])} maps no "
                f"receiver to a channel measured in passage {e(pid)}.</p>")
    return "".join(
        f'<figure class="predicted" data-passage-id="{e(pid)}" data-channel="{e(h["receiver"])}">'
        f'<img alt="measured and predicted velocity of {e(h["receiver"])} in passage {e(pid)}" src="{h["uri"]}">'
        f"<figcaption>{e(h['receiver'])}: measured and predicted velocity and KB_F(t). Predicted from the "
        f"forces of passage {e(pid)} recorded on /railvib/forces through site {e(site['name'])}'s mobility of "
        f"receiver {e(h['receiver'])} ({e(site['path'])}), as <code>railvib analyze BAG --site</code>: "
        f"predicted PPV <span data-key='predicted_ppv_mm_s' data-value=\"{e(json.dumps(h['predicted_ppv_mm_s']))}\">"
        f"{fmt(h['predicted_ppv_mm_s'], 3)}</span> mm/s, predicted KB_Fmax <span data-key='predicted_kb_fmax' "
        f"data-value=\"{e(json.dumps(h['predicted_kb_fmax']))}\">{fmt(h['predicted_kb_fmax'], 3)}</span>. "
        + _interval_text(h) +
        "The predicted history starts at the forces' stamp (the passage's start) and includes the simulated "
        "run-up to the defect, so its impacts are not aligned with the measured ones."
        "</figcaption></figure>" for h in panels)


def _interval_text(h) -> str:
    """The caption's sentence on a predicted panel's interval (shaded in the figure)."""
    iv = h.get("predicted_ppv_mm_s_interval")
    if not iv or None in iv:
        return ""
    return (f"Its interval (shaded; every assumed vehicle and track value, the Hertz constant, the speed's "
            f"uncertainty and the mobility's random error drawn, railvib.prediction.uncertainty): PPV "
            f"<span data-key='predicted_ppv_mm_s_interval' data-value=\"{e(json.dumps(iv))}\">{fmt(iv[0], 3)}–"
            f"{fmt(iv[1], 3)}</span> mm/s, mostly <span data-key='interval_largest_source'>"
            f"{e(h.get('interval_largest_source') or '')}</span>. ")


def worst(rep) -> str:
    out = []
    for b in rep["bags"]:
        by_id = {p["passage_id"]: p for p in b["passages"]}
        for pid in b["worst"]:
            p = by_id[pid]
            figs = "".join(f'<figure><img alt="time histories of {e(h["sensor_id"])} in passage {e(pid)}" '
                           f'src="{h["uri"]}"><figcaption>{e(h["sensor_id"])}: velocity, KB_F(t) with the DIN 4150-2 '
                           "limits, amplitude spectrum (Hann) and the DIN 4150-3 chart of this passage"
                           + (f"; {h['missing_samples']} samples missing (shown as 0)" if h["missing_samples"] else "")
                           + "</figcaption></figure>" for h in b["histories"].get(pid, []))
            rec = p.get("recorded") or {}
            has_pred = any(s.get("predicted_ppv_mm_s") is not None for s in rec.get("sensors", []))
            out.append(f'<div class="passage" data-passage-id="{e(pid)}"><h3>Passage {e(pid)}, {e(utc(p["t_start_s"]))}: '
                       f"{e(p.get('vehicle') or 'vehicle unknown')}, {_speed_text(p)}</h3>"
                       + ("<p class='note'>Predicted at the receivers (live): "
                          + ", ".join(f"{e(s['sensor_id'])}/{e(s['axis'])} {fmt(s['predicted_ppv_mm_s'], 3)} mm/s"
                                      for s in rec["sensors"] if s.get("predicted_ppv_mm_s") is not None) + "</p>"
                          if has_pred else "<p class='note'>No prediction recorded for this passage.</p>")
                       + figs + _predicted(rep, b, pid) + "</div>")
    if not out:
        return "<p>No passage was found.</p>"
    return (f"<p>The {min(rep['worst_n'], max(len(b['passages']) for b in rep['bags']))} passages with the largest "
            "measured PPV of each recording, "
            f"{PRE_S:g} s before to {POST_S:g} s after the passage.</p>"
            + "".join(out))


def alarms(rep) -> str:
    rows, note = [], []
    for i, b in enumerate(rep["bags"]):
        lst = b["recorded_alarms"]
        if not b["has_alarm_topic"]:
            lst = [{"t_s": a["t_s"], "severity": {0: "INFO", 1: "WARNING", 2: "ALARM", 3: "CLEAR"}.get(a["severity"], a["severity"]),
                    "source": "measured (offline analysis)", "standard": a["standard"], "clause": a["clause"],
                    "sensor_id": a["sensor_id"], "axis": a["axis"], "quantity": a["quantity"], "value": a["value"],
                    "limit": a["limit"], "passage_id": a["passage_id"], "text": a["text"]}
                   for a in b["analysis"][rep["periods"][0]]["alarms"]]
            note.append(f"{b['path']}: no /railvib/alarms recorded; the alarms of the offline analysis are shown")
        for a in lst:
            rows.append(f'<tr data-bag="{i}" class="{e(a["severity"]).lower()}"><td>{e(utc(a["t_s"]))}</td>'
                        f"<td>{e(a['severity'])}</td><td>{e(a['source'])}</td><td>{e(a['standard'])}, {e(a['clause'])}</td>"
                        f"<td>{e(a['sensor_id'])}/{e(a['axis'])}</td><td>{e(a['passage_id'] or '–')}</td>"
                        f"<td>{e(a['text'])}</td></tr>")
    count = f'<p><span data-key="alarm_count" data-value="{len(rows)}">{len(rows)}</span> alarm messages.</p>'
    return (count + "".join(f"<p class='note'>{e(n)}</p>" for n in note) +
            (table(["time", "severity", "source", "standard", "channel", "passage", "text"], rows, "small") if rows else ""))


def settings(rep) -> str:
    s = rep["settings"] or {}
    rows = "".join(f"<tr><th>{e(k)}</th>{cell(k, v, text=e(v))}</tr>" for k, v in s.items())
    warn = "".join(f"<li>{e(w)}</li>" for w in rep["warnings"])
    return (f"<table class='kv' id='settings-table'>{rows}"
            f"<tr><th>DIN 4150-2 periods judged</th><td>{e(', '.join(rep['periods']))}</td></tr>"
            f"<tr><th>software</th><td>{e(rep['software'])}</td></tr></table>"
            "<p class='note'>DIN 4150-3 location and duration are those of each sensor's location where it names "
            "one (foundation, top floor, floor slab); the settings above apply otherwise. "
            "The analysis equals <code>railvib analyze BAG --json</code> with the same options.</p>"
            + (f"<h3>Warnings</h3><ul>{warn}</ul>" if warn else ""))


RENDER = {"campaign": campaign, "instruments": instruments, "completeness": completeness, "din4150-3": din4150_3,
          "din4150-2": din4150_2, "passages": passages, "worst": worst, "alarms": alarms, "settings": settings}


def render(rep) -> str:
    """The whole document."""
    names = ", ".join(sorted({b["info"].custom_data.get("campaign", "") for b in rep["bags"]} - {""})) or rep["input"]
    toc = "".join(f'<li><a href="#{a}">{e(t)}</a></li>' for a, t in SECTIONS)
    body = "".join(f'<section id="{a}"><h2>{e(t)}</h2>{RENDER[a](rep)}</section>' for a, t in SECTIONS)
    return ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
            f"<title>Vibration report: {e(names)}</title><style>{CSS}</style></head><body>"
            f"<header><h1>Ground and building vibration from rail traffic</h1><p class='sub'>Campaign {e(names)} · "
            f"DIN 4150-3 (structures) and DIN 4150-2 (people in buildings), DIN 45669-1 measurement chain · "
            f"{e(rep['software'])}</p><nav><ol>{toc}</ol></nav></header>{body}</body></html>")
