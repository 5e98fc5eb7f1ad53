// railvib live view: the state pushed over the WebSocket /ws, drawn with plain DOM and canvas.
// Values arrive in SI (m/s, s); the page shows mm/s. Every number shown also sits in a data-value
// attribute (SI, as received) so that a test can compare it with the topics.
"use strict";

const COLORS = { x: "#1f77b4", y: "#2ca02c", z: "#d62728" };
const AXIS_COLOR = (a, i) => COLORS[a] || ["#9467bd", "#8c564b", "#e377c2"][i % 3];
const LEVELS = ["OK", "WARN", "ERROR", "STALE"];
const S = { sensors: {}, metrics: {}, preview: {}, lastN: {}, alarms: new Map(), passages: new Map(),
            diagnostics: [], recorder: null, t: 0 };
let updates = 0, arrivals = [], lag = null, socket = null, dirty = false;

function el(tag, attrs, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (k === "text") e.textContent = v; else if (k === "cls") e.className = v; else e.setAttribute(k, v);
  }
  for (const k of kids) e.append(k);
  return e;
}
const fmt = (x, d = 3) => (x === null || x === undefined || !isFinite(x)) ? "–" : Number(x).toPrecision(d);
const mm = x => (x === null || x === undefined) ? null : x * 1000;
const utc = t => (t === null || t === undefined) ? "–" : new Date(t * 1000).toISOString().slice(11, 23);
const db = (x) => (x === null || x === undefined) ? "–" : (x >= 0 ? "+" : "") + x.toFixed(1);

// ------------------------------------------------------------------------------ state merge

function addSeries(store, entries, keepS) {
  for (const e of entries) {
    const sid = e.sensor_id;
    const arr = store[sid] || (store[sid] = []);
    if (arr.length && e.n <= arr[arr.length - 1].n) continue;   // already in the snapshot
    arr.push(e);
    const tMin = e.t - keepS;
    while (arr.length && arr[0].t < tMin) arr.shift();
  }
}

function apply(msg) {
  if (msg.type === "snapshot") {
    S.metrics = {}; S.preview = {}; S.alarms.clear(); S.passages.clear();
  } else if (msg.type !== "update") {
    if (msg.type === "error" || (msg.type === "ack" && !msg.ok)) console.warn(msg.message);
    return;
  }
  S.t = msg.t;
  S.sensors = msg.sensors;
  addSeries(S.metrics, msg.metrics, 600);
  addSeries(S.preview, msg.preview, 30);
  for (const a of msg.alarms) S.alarms.set(a.key, a);
  for (const p of msg.passages) S.passages.set(p.passage_id, p);
  const ps = [...S.passages.values()].sort((a, b) => a.start - b.start);
  while (ps.length > 20) S.passages.delete(ps.shift().passage_id);
  S.diagnostics = msg.diagnostics;
  S.recorder = msg.recorder;
  if (msg.lag_s !== undefined && msg.lag_s !== null) lag = msg.lag_s;
  dirty = true;
}

// ------------------------------------------------------------------------------ plots

function plot(canvas, series, hlines, opts) {
  // opts: x0, x1 [s]; ymin (linear: the lower end, e.g. 0); log: a log10 y axis (values <= 0 left out)
  const dpr = window.devicePixelRatio || 1, W = canvas.clientWidth || 420, H = canvas.clientHeight || 180;
  if (canvas.width !== W * dpr) { canvas.width = W * dpr; canvas.height = H * dpr; }
  const g = canvas.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, W, H);
  const L = 52, R = 8, T = 8, B = 22, log = !!opts.log;
  const tr = y => (y === null || y === undefined || !isFinite(y)) ? null : log ? (y > 0 ? Math.log10(y) : null) : y;
  let x0 = opts.x0, x1 = opts.x1, y0 = Infinity, y1 = -Infinity;
  for (const s of series) for (const [x, y] of s.points) { const v = tr(y); if (v !== null && x >= x0) { y0 = Math.min(y0, v); y1 = Math.max(y1, v); } }
  for (const h of hlines) { const v = tr(h.y); if (v !== null) { y0 = Math.min(y0, v); y1 = Math.max(y1, v); } }
  if (!isFinite(y0) || !isFinite(y1)) { y0 = log ? -3 : 0; y1 = log ? 0 : 1; }
  if (log) { y0 = Math.floor(y0); y1 = Math.max(Math.ceil(y1), y0 + 1); }
  else {
    if (opts.ymin !== undefined) y0 = Math.min(opts.ymin, y0);
    if (y1 - y0 < 1e-12) y1 = y0 + (Math.abs(y0) || 1);
    const pad = (y1 - y0) * 0.08; y1 += pad; if (opts.ymin === undefined) y0 -= pad;
  }
  const X = x => L + (x - x0) / (x1 - x0) * (W - L - R), Y = v => T + (y1 - v) / (y1 - y0) * (H - T - B);
  g.font = "11px system-ui, sans-serif"; g.fillStyle = "#445"; g.strokeStyle = "#e3e6ea"; g.lineWidth = 1;
  const ticks = log ? Array.from({ length: y1 - y0 + 1 }, (_, i) => y0 + i) : [0, 1, 2, 3, 4].map(i => y0 + (y1 - y0) * i / 4);
  for (const v of ticks) {
    const py = Y(v);
    g.beginPath(); g.moveTo(L, py); g.lineTo(W - R, py); g.stroke();
    g.fillText(log ? (10 ** v).toPrecision(1) : v.toPrecision(3), 2, py + 4);
  }
  for (let i = 0; i <= 4; i++) {
    const x = x0 + (x1 - x0) * i / 4;
    g.fillText(x.toFixed(0) + " s", X(x) - 12, H - 6);
  }
  for (const h of hlines) {
    const v = tr(h.y);
    if (v === null) continue;
    g.strokeStyle = h.color; g.setLineDash([6, 4]); g.beginPath(); g.moveTo(L, Y(v)); g.lineTo(W - R, Y(v)); g.stroke();
    g.setLineDash([]); g.fillStyle = h.color; g.fillText(h.label, W - R - g.measureText(h.label).width - 2, Y(v) - 3);
  }
  for (const s of series) {
    g.strokeStyle = s.color; g.lineWidth = s.width || 1.5; g.setLineDash(s.dash || []);
    g.beginPath(); let pen = false;
    for (const [x, y] of s.points) {
      const v = tr(y);
      if (v === null || x < x0) { pen = false; continue; }
      if (pen) g.lineTo(X(x), Y(v)); else { g.moveTo(X(x), Y(v)); pen = true; }
    }
    g.stroke(); g.setLineDash([]);
  }
  if (opts.empty && !series.some(s => s.points.length)) { g.fillStyle = "#889"; g.fillText(opts.empty, L + 10, T + 20); }
}

// ------------------------------------------------------------------------------ rendering

function sensorCard(sid) {
  let card = document.getElementById("sensor-" + sid);
  if (card) return card;
  document.getElementById("no-sensors").hidden = true;
  card = el("div", { cls: "sensor", id: "sensor-" + sid, "data-sensor": sid },
    el("h3", { id: "title-" + sid, text: sid }),
    el("table", { id: "table-" + sid }, el("thead", {}, el("tr", {},
      ...["axis", "KB_F now", "KB_Fmax (interval)", "A_u", "A_o", "KB_FTm", "PPV mm/s", "limit mm/s", "utilisation", "f Hz", "VdB max"]
        .map(t => el("th", { text: t })))), el("tbody")),
    el("div", { cls: "plots" },
      el("figure", {}, el("canvas", { id: "kb-" + sid }), el("figcaption", { text: "KB_F(t) per axis (log); dashed: A_u, A_o" })),
      el("figure", {}, el("canvas", { id: "ppv-" + sid }), el("figcaption", { text: "PPV per interval [mm/s] (log); dashed: DIN 4150-3 limit" })),
      el("figure", {}, el("canvas", { id: "wave-" + sid }), el("figcaption", { text: "velocity, decimated [mm/s]; thin: peak |v|" }))));
  document.getElementById("sensors").append(card);
  return card;
}

function cell(id, value, text, extra) {
  const td = el("td", Object.assign(id ? { id, cls: "num", text } : { cls: "num", text }, extra || {}));
  if (value !== null && value !== undefined) td.setAttribute("data-value", String(value));
  return td;
}

function renderSensor(sid) {
  const meta = S.sensors[sid], card = sensorCard(sid);
  const metrics = S.metrics[sid] || [], preview = S.preview[sid] || [];
  const last = metrics.length ? metrics[metrics.length - 1] : null, lastP = preview.length ? preview[preview.length - 1] : null;
  const title = document.getElementById("title-" + sid);
  title.textContent =
    `${sid}${meta.location ? " · " + meta.location : ""} · DIN 4150-3: ${meta.din4150_3_class || "–"} · DIN 4150-2: ${meta.din4150_2_class || "–"}`;
  if (meta.age_s > 3) title.append(el("span", { cls: "lvl2", id: "silent-" + sid, text: ` · nothing received for ${meta.age_s.toFixed(0)} s` }));
  const tbody = card.querySelector("tbody");
  const rows = [];
  meta.axes.forEach((ax) => {
    const m = last ? last.axes[ax] || {} : {};
    const pi = lastP ? lastP.axes.indexOf(ax) : -1;
    const kbNow = pi >= 0 ? lastP.kb_f[pi] : m.kb_f;
    const util = (m.ppv !== null && m.ppv_limit) ? m.ppv / m.ppv_limit : null;
    const k = `${sid}-${ax}`, st = last ? { "data-t": String(last.t) } : {};
    rows.push(el("tr", { "data-axis": ax }, el("td", { text: ax, style: `color:${AXIS_COLOR(ax, 0)}` }),
      cell("kbf-" + k, kbNow, fmt(kbNow)), cell("kbfmax-" + k, m.kb_fmax, fmt(m.kb_fmax), st),
      cell("au-" + k, m.a_u, fmt(m.a_u)), cell("ao-" + k, m.a_o, fmt(m.a_o)), cell("kbftm-" + k, m.kb_ftm, fmt(m.kb_ftm)),
      cell("ppv-" + k, m.ppv, fmt(mm(m.ppv)), st), cell("ppvlimit-" + k, m.ppv_limit, fmt(mm(m.ppv_limit))),
      cell("util-" + k, util, util === null ? "–" : (util * 100).toFixed(1) + " %"),
      cell("freq-" + k, m.dominant_frequency, fmt(m.dominant_frequency)), cell("vdb-" + k, m.vdb_max, fmt(m.vdb_max, 4))));
  });
  tbody.replaceChildren(...rows);
  // the time axis: seconds before the newest sample of this sensor
  const tEnd = Math.max(last ? last.t : -Infinity, lastP ? lastP.t : -Infinity);
  const kbSeries = [], ppvSeries = [], waveSeries = [], ppvLim = [];
  meta.axes.forEach((ax, i) => {
    const c = AXIS_COLOR(ax, i);
    const pts = preview.filter(e => e.axes.includes(ax)).map(e => [e.t - tEnd, e.kb_f[e.axes.indexOf(ax)]]);
    kbSeries.push({ color: c, points: pts.some(p => p[1] !== null) ? pts : metrics.map(e => [e.t - tEnd, (e.axes[ax] || {}).kb_f]) });
    ppvSeries.push({ color: c, points: metrics.map(e => [e.t - tEnd, mm((e.axes[ax] || {}).ppv)]) });
    ppvLim.push({ color: c, width: 1, dash: [6, 4], points: metrics.map(e => [e.t - tEnd, mm((e.axes[ax] || {}).ppv_limit)]) });
    const pw = preview.filter(e => e.axes.includes(ax));
    waveSeries.push({ color: c, points: pw.map(e => [e.t - tEnd, mm(e.v[e.axes.indexOf(ax)])]) });
    waveSeries.push({ color: c, width: 0.6, points: pw.map(e => [e.t - tEnd, mm(e.peak[e.axes.indexOf(ax)])]) });
    waveSeries.push({ color: c, width: 0.6, points: pw.map(e => [e.t - tEnd, -mm(e.peak[e.axes.indexOf(ax)])]) });
  });
  const m0 = last ? Object.values(last.axes)[0] || {} : {};
  const kbLines = [{ y: m0.a_u ?? null, label: "A_u " + fmt(m0.a_u), color: "#a86400" },
                   { y: m0.a_o ?? null, label: "A_o " + fmt(m0.a_o), color: "#c0182a" }];
  const kbSpan = preview.length > 1 ? 30 : 120;
  plot(document.getElementById("kb-" + sid), kbSeries, kbLines, { x0: -kbSpan, x1: 0, log: true, empty: "no KB_F yet" });
  plot(document.getElementById("ppv-" + sid), ppvSeries.concat(ppvLim), [], { x0: -120, x1: 0, log: true, empty: "no /railvib/metrics yet" });
  plot(document.getElementById("wave-" + sid), waveSeries, [], { x0: -30, x1: 0, empty: `no /railvib/preview/${sid} yet` });
}

function renderAlarms() {
  const rows = [...S.alarms.values()].sort((a, b) => b.t - a.t).map(a => {
    const unit = a.quantity === "ppv" ? 1000 : 1, u = a.quantity === "ppv" ? " mm/s" : "";
    const ack = a.acknowledged
      ? el("td", { cls: "acked", text: `✓ ${utc(a.acknowledged.t)} ${a.acknowledged.by}`, "data-acknowledged": "true" })
      : el("td", { "data-acknowledged": "false" }, el("button", { "data-key": a.key, text: "acknowledge" }));
    return el("tr", { cls: a.severity + (a.acknowledged ? " acked" : ""), "data-key": a.key },
      el("td", { text: utc(a.t) }), el("td", { text: a.severity }), el("td", { text: a.active ? "active" : "cleared " + utc(a.t_clear) }),
      el("td", { text: a.source }), el("td", { text: `${a.sensor_id} / ${a.axis}` }),
      el("td", { text: `${a.standard} ${a.quantity}` }),
      cell("", a.value, fmt(a.value === null ? null : a.value * unit) + u),
      cell("", a.limit, fmt(a.limit === null ? null : a.limit * unit) + u), el("td", { text: a.text }), ack);
  });
  document.querySelector("#alarms tbody").replaceChildren(...rows);
}

function renderPassages() {
  const rows = [];
  for (const p of [...S.passages.values()].sort((a, b) => b.start - a.start)) {
    const speed = p.speed === null ? "–" : (p.speed * 3.6).toFixed(1) + (p.speed_uncertainty !== null ? " ± " + (p.speed_uncertainty * 3.6).toFixed(1) : "");
    const n = Math.max(1, p.sensors.length);
    const head = [el("td", { text: utc(p.start), rowspan: n }), el("td", { text: p.passage_id, rowspan: n }),
                  el("td", { text: (p.vehicle || "?") + (p.vehicle_score !== null ? ` (${p.vehicle_score.toFixed(2)})` : ""), rowspan: n }),
                  el("td", { text: `${speed} (${p.speed_method}${p.speed_note ? ": " + p.speed_note : ""})`, rowspan: n })];
    if (!p.sensors.length) rows.push(el("tr", { "data-passage": p.passage_id }, ...head, el("td", { colspan: 7, text: "–" })));
    const f = name => ({ "data-field": name });
    p.sensors.forEach((r, i) => rows.push(el("tr", { "data-passage": p.passage_id, "data-channel": `${r.sensor_id}/${r.axis}` },
      ...(i === 0 ? head : []), el("td", { text: `${r.sensor_id} / ${r.axis}` }),
      cell("", r.measured_ppv, fmt(mm(r.measured_ppv)), f("measured_ppv")),
      cell("", r.predicted_ppv, fmt(mm(r.predicted_ppv)), f("predicted_ppv")),
      cell("", r.ppv_error_db, db(r.ppv_error_db), f("ppv_error_db")),
      cell("", r.measured_kb_fmax, fmt(r.measured_kb_fmax), f("measured_kb_fmax")),
      cell("", r.predicted_kb_fmax, fmt(r.predicted_kb_fmax), f("predicted_kb_fmax")),
      cell("", r.kb_fmax_error_db, db(r.kb_fmax_error_db), f("kb_fmax_error_db")))));
  }
  document.querySelector("#passages tbody").replaceChildren(...rows);
}

function renderRecorder() {
  const r = S.recorder, box = document.getElementById("recorder");
  if (!r) return;
  const gib = b => (b === null ? "–" : (b / 2 ** 30).toFixed(2) + " GiB"), mib = b => (b === null ? "–" : (b / 2 ** 20).toFixed(1) + " MiB");
  const table = el("table", {}, el("tbody", {},
    el("tr", {}, el("th", { text: "state" }), el("td", { id: "rec-state", cls: "lvl" + (r.stale ? 3 : r.level), text: r.message + (r.stale ? " (stale)" : "") })),
    el("tr", {}, el("th", { text: "bag" }), el("td", { id: "rec-bag", text: r.bag })),
    el("tr", {}, el("th", { text: "size" }), cell("rec-bytes", r.bytes, `${mib(r.bytes)} in ${fmt(r.files, 3)} file(s), ${fmt(r.messages, 6)} messages, ${fmt(r.dropped, 3)} dropped`)),
    el("tr", {}, el("th", { text: "free disk" }), cell("rec-free", r.free_bytes, gib(r.free_bytes))),
    ...r.topics.map(t => el("tr", {}, el("th", { text: t.topic }),
      cell("", t.completeness, (t.completeness === null ? "–" : (t.completeness * 100).toFixed(3) + " %") + " complete", { cls: "num lvl" + t.level }),
      ))));
  box.replaceChildren(table);
}

function renderHealth() {
  const rows = S.diagnostics.map(d => el("tr", { "data-status": d.name },
    el("td", { text: d.node }), el("td", { text: d.name }),
    el("td", { cls: "lvl" + (d.stale ? 3 : d.level), text: d.stale ? "STALE" : (LEVELS[d.level] || d.level) }),
    el("td", { text: d.message }), el("td", { cls: "num", text: d.age_s.toFixed(1) })));
  document.querySelector("#health tbody").replaceChildren(...rows);
}

function render() {
  if (!dirty) return;
  dirty = false;
  for (const sid of Object.keys(S.sensors)) renderSensor(sid);
  renderAlarms(); renderPassages(); renderRecorder(); renderHealth();
  document.getElementById("clock").textContent = "server " + utc(S.t);
}

// ------------------------------------------------------------------------------ connection

function connect() {
  const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws" + location.search;
  socket = new WebSocket(url);
  const conn = document.getElementById("conn");
  socket.onopen = () => { conn.textContent = "connected"; conn.className = "lvl0"; };
  socket.onmessage = ev => {
    updates += 1;
    const u = document.getElementById("updates");
    u.textContent = updates; u.setAttribute("data-count", String(updates));
    const now = performance.now();
    arrivals.push(now); while (arrivals.length && arrivals[0] < now - 5000) arrivals.shift();
    apply(JSON.parse(ev.data));
  };
  socket.onclose = () => { conn.textContent = "disconnected: reconnecting…"; conn.className = "lvl2"; setTimeout(connect, 1000); };
}

document.addEventListener("click", ev => {
  const key = ev.target.getAttribute && ev.target.getAttribute("data-key");
  if (ev.target.tagName === "BUTTON" && key && socket && socket.readyState === 1) {
    socket.send(JSON.stringify({ ack: key }));
    ev.target.disabled = true;
  }
});

setInterval(() => {
  const now = performance.now();
  const recent = arrivals.filter(t => t > now - 5000);
  const span = recent.length > 1 ? (recent[recent.length - 1] - recent[0]) / 1000 : 0;
  const rate = span > 0 ? (recent.length - 1) / span : 0;
  const r = document.getElementById("rate"); r.textContent = rate.toFixed(1); r.setAttribute("data-value", String(rate));
  const l = document.getElementById("lag"); l.textContent = lag === null ? "–" : lag.toFixed(2);
  if (lag !== null) l.setAttribute("data-value", String(lag));
  render();
}, 100);
connect();
