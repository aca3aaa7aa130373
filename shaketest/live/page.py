# ruff: noqa: E501  (the page's script and style, kept as written for a browser)
"""The live page: one HTML document with its CSS and script inline and its plots drawn on
canvases, so it loads nothing from anywhere but the view's own server (docs/live.md).

The script opens ``/events`` (server-sent events) and redraws on every update; without
EventSource it polls ``/state``. What it has received is kept in ``window.liveProbe`` (the
updates, the frames they were for, the stages seen) for the browser test to read.
"""

PAGE = r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>shaketest live</title>
<link rel="icon" href="data:,">
<style>
body{font:14px system-ui,sans-serif;margin:0;background:#f6f7f9;color:#1c2330}
header{background:#1c2330;color:#fff;padding:8px 16px;display:flex;gap:24px;align-items:baseline}
header h1{font-size:16px;margin:0}
#status{font-weight:600}
#status.finished{color:#7fd67f}#status.stopped{color:#ff8a80}#status.running{color:#ffd54f}
main{display:grid;grid-template-columns:minmax(520px,3fr) minmax(360px,2fr);gap:12px;padding:12px}
section{background:#fff;border:1px solid #d9dde3;border-radius:4px;padding:8px 10px}
section h2{font-size:13px;margin:0 0 6px;text-transform:uppercase;letter-spacing:.04em;color:#4a5568}
canvas{width:100%;height:170px;display:block}
table{border-collapse:collapse;width:100%;font-size:12.5px}
td,th{padding:2px 6px;text-align:right;border-bottom:1px solid #eef0f3}
td:first-child,th:first-child{text-align:left}
.PASS{color:#1b7f2a;font-weight:600}.FAIL{color:#c62828;font-weight:600}
.AT.FLOOR,.AT_FLOOR{color:#b26a00;font-weight:600}
.bar{height:9px;background:#e3e7ec;position:relative;min-width:80px}
.bar i{position:absolute;left:0;top:0;bottom:0;background:#3b82f6}
.bar i.low{background:#f59e0b}.bar i.out{background:#c62828}
#verdict{margin:4px 0 0;font-size:12.5px}
.note{color:#6b7280;font-size:12px}
</style></head>
<body>
<header><h1>shaketest live</h1><span id="status" class="waiting">connecting</span>
<span id="stage"></span><span id="frame"></span><span id="message" class="note"></span></header>
<main>
<div>
<section id="acceleration"><h2>Reference and achieved acceleration (g)</h2>
<canvas id="c-acc"></canvas></section>
<section id="error"><h2>Error: achieved − reference (g)</h2><canvas id="c-err"></canvas></section>
<section id="drive"><h2>Drive (displacement command, mm)</h2><canvas id="c-drive"></canvas></section>
<section id="transmissibility"><h2>Transmissibility as found (sweep)</h2>
<canvas id="c-tr"></canvas><div id="tr-note" class="note">no sweep in this stage</div></section>
</div>
<div>
<section id="criteria"><h2>Running criteria of the verdict</h2>
<table><thead><tr><th>criterion</th><th>value</th><th>threshold</th><th>status</th></tr></thead>
<tbody id="criteria-rows"></tbody></table><div id="verdict"></div></section>
<section id="convergence"><h2>Pass-by-pass convergence (in-band RMS error, %)</h2>
<canvas id="c-conv"></canvas><table><thead><tr><th>pass</th><th>in-band RMS</th>
<th>RMS</th><th>corr.</th><th>verdict</th></tr></thead><tbody id="conv-rows"></tbody></table>
</section>
<section id="margins"><h2>Interlock margins (threshold left: this frame / lowest)</h2>
<table><thead><tr><th>detector</th><th>peak</th><th>threshold</th><th>margin</th><th></th></tr>
</thead><tbody id="margin-rows"></tbody></table></section>
</div></main>
<script>
"use strict";
var probe = window.liveProbe = {updates: 0, frames: [], stages: [], last: null,
                                shown: {}, closed: false, connected: false, firstFrameAt: null};
var COLORS = {reference: "#9aa3ae", achieved: "#2563eb", error: "#dc2626", drive: "#059669"};
function fmt(v, d) { return v === null || v === undefined ? "—" : Number(v).toPrecision(d || 3); }
function pct(v) { return v === null || v === undefined ? "—" : (100 * v).toFixed(2) + " %"; }
function prepare(cv) {
  var r = window.devicePixelRatio || 1, w = cv.clientWidth, h = cv.clientHeight;
  if (cv.width !== Math.round(w * r)) { cv.width = Math.round(w * r); cv.height = Math.round(h * r); }
  var g = cv.getContext("2d"); g.setTransform(r, 0, 0, r, 0, 0); g.clearRect(0, 0, w, h);
  return {g: g, w: w, h: h};
}
function plot(cv, series, opt) {
  var p = prepare(cv), g = p.g, L = 52, R = 8, T = 6, B = 20, W = p.w - L - R, H = p.h - T - B;
  var x0 = opt.x0 || 0, x1 = opt.x1, y0 = Infinity, y1 = -Infinity;
  series.forEach(function (s) { s.x.forEach(function (x, i) {
    var y = s.y[i]; if (y === null) return; if (x1 === undefined || x > x1) x1 = opt.x1 || x;
    if (y < y0) y0 = y; if (y > y1) y1 = y; }); });
  if (!isFinite(y0)) { g.fillStyle = "#9aa3ae"; g.fillText(opt.empty || "no data yet", L + 8, T + 16); return false; }
  if (opt.zero) { y0 = Math.min(y0, 0); }
  if (y1 - y0 < 1e-12) { y1 += 1e-6; y0 -= 1e-6; }
  var pad = 0.05 * (y1 - y0); y0 -= pad; y1 += pad; if (!(x1 > x0)) x1 = x0 + 1;
  if (opt.zero && y0 < 0) y0 = 0;
  var lx = opt.logx, fx = function (x) { return L + W * (lx ? Math.log(x / x0) / Math.log(x1 / x0) : (x - x0) / (x1 - x0)); };
  var fy = function (y) { return T + H * (1 - (y - y0) / (y1 - y0)); };
  g.strokeStyle = "#cfd5dc"; g.lineWidth = 1; g.strokeRect(L, T, W, H);
  g.fillStyle = "#4a5568"; g.font = "11px system-ui,sans-serif";
  g.fillText(fmt(y1, 3), 2, T + 10); g.fillText(fmt(y0, 3), 2, T + H);
  g.fillText(fmt(x0, 3), L, T + H + 14); g.fillText(fmt(x1, 3) + " " + (opt.xlabel || ""), L + W - 70, T + H + 14);
  if (y0 < 0 && y1 > 0) { g.strokeStyle = "#eef0f3"; g.beginPath(); g.moveTo(L, fy(0)); g.lineTo(L + W, fy(0)); g.stroke(); }
  (opt.hlines || []).forEach(function (h) { g.strokeStyle = "#f59e0b"; g.setLineDash([4, 3]);
    g.beginPath(); g.moveTo(L, fy(h)); g.lineTo(L + W, fy(h)); g.stroke(); g.setLineDash([]); });
  series.forEach(function (s, k) {
    g.strokeStyle = s.color; g.fillStyle = s.color; g.lineWidth = s.width || 1.2; g.beginPath();
    var up = false;
    s.x.forEach(function (x, i) { var y = s.y[i]; if (y === null || (lx && !(x > 0))) { up = false; return; }
      if (s.dots) { g.fillRect(fx(x) - 2, fy(y) - 2, 4, 4); return; }
      if (up) g.lineTo(fx(x), fy(y)); else g.moveTo(fx(x), fy(y)); up = true; });
    if (!s.dots) g.stroke();
    g.fillText(s.label, L + 8 + 110 * k, T + 12);
  });
  return true;
}
function curve(p, name, label) { return p && p[name] ? {x: p[name].t, y: p[name].y, color: COLORS[name], label: label,
  width: name === "reference" ? 3 : 1.2} : null; }
function cell(tr, text, cls) { var td = document.createElement("td"); td.textContent = text; if (cls) td.className = cls; tr.appendChild(td); return td; }
function rows(id, list, fill) { var tb = document.getElementById(id); tb.textContent = "";
  list.forEach(function (r) { var tr = document.createElement("tr"); fill(tr, r); tb.appendChild(tr); }); }
function bar(tr, m) { var td = cell(tr, ""), d = document.createElement("div"), i = document.createElement("i");
  d.className = "bar"; var v = Math.max(0, Math.min(1, m)); i.style.width = (100 * v) + "%";
  i.className = m <= 0 ? "out" : (m < 0.25 ? "low" : ""); d.appendChild(i); td.appendChild(d); }
function show(u) {
  probe.updates += 1; probe.last = u;
  if (probe.frames.indexOf(u.seq) < 0 && u.frame.index !== null) {
    probe.frames.push(u.seq); if (probe.firstFrameAt === null) probe.firstFrameAt = Date.now(); }
  if (u.stage.label && probe.stages.indexOf(u.stage.label) < 0) probe.stages.push(u.stage.label);
  var st = document.getElementById("status"); st.textContent = u.status; st.className = u.status;
  document.getElementById("stage").textContent = u.stage.label || "";
  document.getElementById("frame").textContent = u.frame.index === null ? "" :
    "frame " + (u.frame.index + 1) + " of " + u.frame.count + " · " + u.frame.seconds.toFixed(1) + " s";
  document.getElementById("message").textContent = u.message;
  var p = u.plots || {}, xr = {x1: p.duration, xlabel: "s"};
  probe.shown.acceleration = plot(document.getElementById("c-acc"),
    [curve(p, "reference", "reference"), curve(p, "achieved", "achieved")].filter(Boolean), xr);
  probe.shown.error = plot(document.getElementById("c-err"), [curve(p, "error", "error")].filter(Boolean),
    {x1: p.duration, xlabel: "s", empty: "no reference in this stage"});
  probe.shown.drive = plot(document.getElementById("c-drive"), [curve(p, "drive", "drive")].filter(Boolean), xr);
  rows("criteria-rows", u.criteria, function (tr, c) { cell(tr, c.what); cell(tr, c.value);
    cell(tr, c.threshold); cell(tr, c.verdict, c.status.replace(" ", "_")); });
  document.getElementById("verdict").textContent = u.verdict;
  probe.shown.criteria = u.criteria.length;
  var conv = u.convergence;
  probe.shown.convergence = plot(document.getElementById("c-conv"), conv.length ? [{x: conv.map(function (c) { return c.index; }),
    y: conv.map(function (c) { return c.inband_rms_error === null ? null : 100 * c.inband_rms_error; }),
    color: "#7c3aed", label: "in-band RMS error", width: 2}] : [], {x0: 0.5, x1: Math.max(conv.length, 1) + 0.5, xlabel: "pass",
    zero: true, empty: "no pass completed yet"}) ? conv.length : 0;
  rows("conv-rows", conv, function (tr, c) { cell(tr, String(c.index)); cell(tr, pct(c.inband_rms_error));
    cell(tr, pct(c.rms_error)); cell(tr, pct(c.correlation)); cell(tr, c.banner, c.passed ? "PASS" : "FAIL"); });
  rows("margin-rows", u.margins, function (tr, m) { cell(tr, m.detector.replace(/_/g, " "));
    cell(tr, fmt(m.peak) + " " + m.units); cell(tr, fmt(m.threshold) + " " + m.units);
    cell(tr, pct(m.margin) + " / " + pct(m.lowest)); bar(tr, m.margin); });
  probe.shown.margins = u.margins.length;
  var tr = u.transmissibility, note = document.getElementById("tr-note");
  if (tr.length) {
    var sp = tr.some(function (q) { return q.specimen !== null; });
    probe.shown.transmissibility = plot(document.getElementById("c-tr"), [{x: tr.map(function (q) { return q.f; }),
      y: tr.map(function (q) { return sp ? q.specimen : q.table; }), color: "#2563eb", dots: true,
      label: sp ? "specimen / table" : "table / command"}], {x0: Math.min.apply(null, tr.map(function (q) { return q.f; })),
      x1: Math.max.apply(null, tr.map(function (q) { return q.f; })) * 1.01, logx: true, xlabel: "Hz", zero: true}) ? tr.length : 0;
    note.textContent = tr.length + " points, up to " + tr[tr.length - 1].f.toFixed(2) + " Hz";
  } else { prepare(document.getElementById("c-tr")); probe.shown.transmissibility = 0;
    note.textContent = u.stage.kind === "sweep" ? "waiting for the first cycles" : "no sweep in this stage"; }
}
function poll() { fetch("/state").then(function (r) { return r.json(); }).then(function (u) {
  if (u.seq !== undefined) show(u); if (!u.status || u.status === "running" || u.status === "waiting") setTimeout(poll, 500); }); }
if (window.EventSource) {
  var es = new EventSource("/events");
  es.onopen = function () { probe.connected = true; };
  es.onmessage = function (e) { show(JSON.parse(e.data)); };
  es.addEventListener("closed", function () { probe.closed = true; es.close();
    document.getElementById("message").textContent += " (viewer closed)"; });
} else { poll(); }
</script></body></html>
"""
