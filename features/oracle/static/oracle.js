// The oracle page: timeline of phases unfolding into details, a 3D path, per feature the
// series its definition measures (fetched when opened), accept/reject, tolerance, Save.
"use strict";
const TOKEN = new URLSearchParams(location.search).get("token") || "";
const COLORS = {
  movement: "#4c72b0", intermediary_point: "#d62728", surface_proximity: "#8c564b",
  speed_below: "#1f77b4", constant_speed: "#2ca02c", constant_angular_velocity: "#9467bd",
  accelerating: "#ff7f0e", decelerating: "#bcbd22", constant_direction: "#17becf",
  shaking: "#e377c2", orientation_hold: "#7f7f7f", axis_hold: "#393b79",
};
let state = null;
const decisions = {};       // id -> true | false | null, what Save writes
const expanded = new Set(); // phases whose details are unfolded
let openId = null;
let view = { yaw: -0.6, pitch: 0.5 };

function api(path, body) {
  const opts = { headers: { "X-Tacit-Token": TOKEN } };
  if (body !== undefined) {
    opts.method = "POST";
    opts.headers["Content-Type"] = "application/json";
    opts.body = JSON.stringify(body);
  }
  return fetch(path, opts).then(async (r) => {
    const doc = await r.json();
    if (!r.ok) throw new Error(doc.error || r.statusText);
    return doc;
  });
}

function el(tag, attrs, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (k === "class") e.className = v; else if (k.startsWith("on")) e[k] = v;
    else e.setAttribute(k, v);
  }
  for (const k of kids) e.append(k);
  return e;
}

function esc(text) {
  return String(text).replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);
}

function status(text) { document.getElementById("status").textContent = text; }

function summary() {
  const v = Object.values(decisions);
  const n = (x) => v.filter((d) => d === x).length;
  document.getElementById("summary").textContent =
    `${state.phases.length} phases, ${state.features.length} features: ` +
    `${n(true)} accepted, ${n(false)} rejected, ${n(null)} undecided`;
}

function index(doc) {
  doc.byId = {};
  doc.children = {};
  doc.phases = [];
  for (const f of doc.features) {
    doc.byId[f.id] = f;
    if (f.parent === null || f.parent === undefined) doc.phases.push(f);
    else (doc.children[f.parent] = doc.children[f.parent] || []).push(f);
  }
  const ts = doc.features.map((f) => f.t_start), te = doc.features.map((f) => f.t_end);
  const pt = doc.path ? doc.path.t : [];
  doc.t0 = Math.min(...ts, ...(pt.length ? [pt[0]] : []), 0);
  doc.t1 = Math.max(...te, ...(pt.length ? [pt[pt.length - 1]] : []), doc.t0 + 1);
}

function drawTimeline() {
  const svg = document.getElementById("timeline");
  const width = svg.clientWidth || 600;
  const lanes = [...new Set(state.phases.map((f) => f.kind))];
  const laneH = 14, top = 4, axis = 16;
  const height = top + lanes.length * laneH + axis;
  svg.setAttribute("height", height);
  const x = (t) => 90 + (width - 100) * (t - state.t0) / (state.t1 - state.t0);
  const parts = [];
  lanes.forEach((k, i) => {
    parts.push(`<text x="0" y="${top + i * laneH + 10}" font-size="10">${esc(k)}</text>`);
  });
  for (const f of state.phases) {
    const i = lanes.indexOf(f.kind);
    const w = Math.max(2, x(f.t_end) - x(f.t_start));
    const d = decisions[f.id];
    const stroke = d === true ? "#0a0" : d === false ? "#c00" : "none";
    parts.push(`<rect data-id="${esc(f.id)}" x="${x(f.t_start)}" y="${top + i * laneH + 1}" ` +
      `width="${w}" height="${laneH - 3}" fill="${COLORS[f.kind] || "#999"}" ` +
      `stroke="${stroke}" stroke-width="2"><title>${esc(f.id)}</title></rect>`);
  }
  const y = top + lanes.length * laneH + 11;
  const step = Math.max(1, Math.round((state.t1 - state.t0) / 10));
  for (let t = Math.ceil(state.t0); t <= state.t1; t += step) {
    parts.push(`<text x="${x(t)}" y="${y}" font-size="9">${t}s</text>`);
  }
  svg.innerHTML = parts.join("");
  svg.onclick = (e) => {
    const id = e.target.getAttribute && e.target.getAttribute("data-id");
    if (id) { expanded.add(id); drawList(); openFeature(id); }
  };
}

function row(f, detail) {
  const kids = state.children[f.id] || [];
  const d = decisions[f.id];
  const badge = el("span", { class: `badge ${d}` }, d === true ? "accepted" : d === false ? "rejected" : "undecided");
  const toggle = el("span", { class: "toggle" }, detail || !kids.length ? "" : expanded.has(f.id) ? "\u25be" : "\u25b8");
  toggle.onclick = () => { if (expanded.has(f.id)) expanded.delete(f.id); else expanded.add(f.id); drawList(); };
  const name = el("span", { class: "name", onclick: () => openFeature(f.id) },
    `${f.id} ${f.t_start.toFixed(2)}-${f.t_end.toFixed(2)} s`,
    kids.length ? ` (${kids.length} details)` : "", el("div", { class: "figures" }, f.figures));
  const set = (v) => () => { decisions[f.id] = v; drawList(); drawTimeline(); summary(); };
  return el("div", { class: `row${detail ? " detail" : ""}${f.id === openId ? " open-feature" : ""}`, "data-id": f.id },
    toggle, name, badge,
    el("button", { class: "accept", onclick: set(true) }, "accept"),
    el("button", { class: "reject", onclick: set(false) }, "reject"));
}

function drawList() {
  const list = document.getElementById("list");
  const out = document.createDocumentFragment();
  for (const f of state.phases) {
    out.append(row(f, false));
    if (expanded.has(f.id)) for (const c of state.children[f.id] || []) out.append(row(c, true));
  }
  list.replaceChildren(out);
}

function openFeature(id) {
  openId = id;
  const f = state.byId[id];
  document.getElementById("feature-title").textContent = `${f.id}: ${f.kind} ${f.t_start.toFixed(2)}-${f.t_end.toFixed(2)} s`;
  document.getElementById("feature-figures").textContent = f.figures;
  drawList();
  draw3d();
  drawTolerance(f);
  const canvas = document.getElementById("measure");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!state.path) { ctx.fillText("no demonstration: no series to draw", 10, 20); return; }
  api(`/api/measure?id=${encodeURIComponent(id)}`).then((m) => {
    if (openId === id) drawMeasure(canvas, f, m);
  }).catch((e) => status(e.message));
}

function drawMeasure(canvas, f, m) {
  const ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height, L = 50, B = 24;
  ctx.clearRect(0, 0, W, H);
  const ys = m.y.filter((v) => v !== null).concat(Object.values(m.lines), m.band || []);
  let lo = Math.min(...ys), hi = Math.max(...ys);
  if (!(hi > lo)) { lo -= 1; hi += 1; }
  const pad = 0.05 * (hi - lo); lo -= pad; hi += pad;
  const t0 = m.t[0], t1 = m.t[m.t.length - 1];
  const x = (t) => L + (W - L - 8) * (t - t0) / Math.max(t1 - t0, 1e-9);
  const y = (v) => H - B - (H - B - 8) * (v - lo) / (hi - lo);
  ctx.fillStyle = "rgba(255,160,60,0.25)";
  ctx.fillRect(x(f.t_start), 8, x(f.t_end) - x(f.t_start), H - B - 8);
  if (m.band) { ctx.fillStyle = "rgba(60,160,60,0.3)"; ctx.fillRect(x(f.t_start), y(m.band[1]), x(f.t_end) - x(f.t_start), y(m.band[0]) - y(m.band[1])); }
  ctx.strokeStyle = "#1f77b4"; ctx.lineWidth = 1.3; ctx.beginPath();
  let pen = false;
  m.t.forEach((t, i) => { const v = m.y[i]; if (v === null) { pen = false; return; } if (pen) ctx.lineTo(x(t), y(v)); else ctx.moveTo(x(t), y(v)); pen = true; });
  ctx.stroke();
  ctx.setLineDash([4, 3]); ctx.fillStyle = "#a00"; ctx.strokeStyle = "#a00";
  for (const [name, v] of Object.entries(m.lines)) { ctx.beginPath(); ctx.moveTo(L, y(v)); ctx.lineTo(W - 8, y(v)); ctx.stroke(); ctx.fillText(name, W - 80, y(v) - 2); }
  ctx.setLineDash([]);
  if (m.ramp) { ctx.strokeStyle = "#2ca02c"; ctx.beginPath(); ctx.moveTo(x(m.ramp[0][0]), y(m.ramp[0][1])); ctx.lineTo(x(m.ramp[1][0]), y(m.ramp[1][1])); ctx.stroke(); }
  ctx.fillStyle = "#000";
  ctx.fillText(`${m.quantity} [${m.unit}]`, L, 10);
  ctx.fillText(hi.toPrecision(3), 2, 14); ctx.fillText(lo.toPrecision(3), 2, H - B);
  ctx.fillText(`${t0.toFixed(1)} s`, L, H - 8); ctx.fillText(`${t1.toFixed(1)} s`, W - 50, H - 8);
  window.tacitOpened = performance.now();
}

function drawTolerance(f) {
  const box = document.getElementById("tolerance");
  box.replaceChildren();
  if (!f.tolerances.length) { box.append(el("div", { class: "figures" }, `${f.kind} has no tolerance to change`)); return; }
  const inputs = f.tolerances.map((s) => {
    const input = el("input", { type: "number", step: "any", min: "0", "data-key": s.key, value: s.value === null ? "" : s.value });
    box.append(el("label", {}, `${s.label} [${s.unit}] `, input));
    return input;
  });
  const button = el("button", { id: "redetect" }, "re-detect on this interval");
  button.onclick = () => {
    const values = {};
    for (const i of inputs) if (i.value !== "") values[i.dataset.key] = Number(i.value);
    status("re-detecting ...");
    api("/api/redetect", { id: f.id, values }).then((r) => {
      status(r.replaced.length ? `${r.replaced.join(", ")} replace ${f.id}` : r.message);
      if (r.replaced.length) return load().then(() => openFeature(r.replaced[0]));
    }).catch((e) => status(e.message));
  };
  box.append(button);
}

function draw3d() {
  const canvas = document.getElementById("view3d"), ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!state.path) { ctx.fillText(state.no_demo ? `no demonstration: ${state.no_demo}` : "no demonstration", 10, 20); return; }
  const p = state.path.xyz, t = state.path.t;
  const rects = [];
  for (const s of state.surfaces || []) {
    if (!s.axes || !s.extent) continue;
    const [[u0, u1], [v0, v1]] = s.extent;
    rects.push([[u0, v0], [u1, v0], [u1, v1], [u0, v1], [u0, v0]].map(([u, v]) => [0, 1, 2].map((k) => s.point[k] + u * s.axes[0][k] + v * s.axes[1][k])));
  }
  const all = p.concat(...rects);
  const lo = [0, 1, 2].map((k) => Math.min(...all.map((q) => q[k])));
  const hi = [0, 1, 2].map((k) => Math.max(...all.map((q) => q[k])));
  const c = lo.map((v, k) => (v + hi[k]) / 2), span = Math.max(...hi.map((v, k) => v - lo[k]), 1e-3);
  const cy = Math.cos(view.yaw), sy = Math.sin(view.yaw), cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
  const scale = 0.8 * Math.min(canvas.width, canvas.height) / span;
  const proj = (q) => {
    const x = q[0] - c[0], y = q[1] - c[1], z = q[2] - c[2];
    const u = cy * x - sy * y, w = sy * x + cy * y;
    return [canvas.width / 2 + scale * u, canvas.height / 2 - scale * (cp * z - sp * w)];
  };
  ctx.strokeStyle = COLORS.surface_proximity;
  for (const r of rects) { ctx.beginPath(); r.forEach((q, i) => { const [a, b] = proj(q); if (i) ctx.lineTo(a, b); else ctx.moveTo(a, b); }); ctx.stroke(); }
  const f = openId ? state.byId[openId] : null;
  const line = (from, to, color, width) => {
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.beginPath();
    for (let i = from; i < to; i++) { const [a, b] = proj(p[i]); if (i > from) ctx.lineTo(a, b); else ctx.moveTo(a, b); }
    ctx.stroke();
  };
  line(0, p.length, "#888", 1);
  if (f) {
    const i0 = t.findIndex((v) => v >= f.t_start), i1 = t.findIndex((v) => v > f.t_end);
    if (i0 >= 0) line(i0, i1 < 0 ? p.length : i1, COLORS[f.kind] || "#000", 3);
  }
  ctx.lineWidth = 1;
  for (const g of state.features) if (g.position) { const [a, b] = proj(g.position); ctx.fillStyle = COLORS.intermediary_point; ctx.fillRect(a - 3, b - 3, 6, 6); }
}

function drag3d() {
  const canvas = document.getElementById("view3d");
  let last = null;
  canvas.onmousedown = (e) => { last = [e.clientX, e.clientY]; };
  window.onmouseup = () => { last = null; };
  canvas.onmousemove = (e) => {
    if (!last) return;
    view.yaw += 0.01 * (e.clientX - last[0]);
    view.pitch = Math.max(-1.5, Math.min(1.5, view.pitch + 0.01 * (e.clientY - last[1])));
    last = [e.clientX, e.clientY];
    draw3d();
  };
}

function load() {
  return api("/api/state").then((doc) => {
    index(doc);
    for (const f of doc.features) if (!(f.id in decisions)) decisions[f.id] = f.approved;
    for (const id of Object.keys(decisions)) if (!(id in doc.byId)) delete decisions[id];
    state = doc;
    document.getElementById("notice").textContent = doc.path ? "" :
      `No demonstration${doc.no_demo ? ` (${doc.no_demo})` : ""}: the timeline alone; pass --demo for the path and the series.`;
    drawTimeline(); drawList(); summary(); draw3d();
  });
}

document.getElementById("save").onclick = () => {
  status("saving ...");
  api("/api/save", { decisions }).then((r) => {
    status(`wrote ${r.out}: ${r.approved} approved, ${r.rejected} rejected, ${r.undecided} undecided`);
    document.body.dataset.saved = String(Number(document.body.dataset.saved || 0) + 1);
  }).catch((e) => status(`not saved: ${e.message}`));
};
document.getElementById("done").onclick = () => api("/api/quit", {}).then(() => status("server stopped; close this page"));
drag3d();
load().then(() => {
  window.tacitTimelineMs = performance.now();
  document.body.dataset.timeline = "drawn";
}).catch((e) => status(`cannot load: ${e.message}`));
