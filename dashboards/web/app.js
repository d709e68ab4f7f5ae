// The tellegen dashboard page: frames (JSON, see dashboards/src/frame.rs) arrive over server-sent
// events from /events; the page keeps the last WINDOW_S seconds and draws plots, the arm and the
// tables on plain canvas and DOM (no libraries, works offline). It only reads.
"use strict";

const WINDOW_S = 10;
// no frame for this long: the dashboard server is unreachable (frames come even when the set is
// silent)
const SERVER_LOST_MS = 2000;
const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2"];
const PLOTS = [
  { id: "plot-q", title: "q measured, planned (dashed)", unit: "rad|m",
    fields: [["q", false], ["q_plan", true]] },
  { id: "plot-qd", title: "q' measured, planned (dashed)", unit: "rad/s|m/s",
    fields: [["qd", false], ["qd_plan", true]] },
  { id: "plot-tau", title: "T commanded, model (dashed)", unit: "N m|N",
    fields: [["tau_cmd", false], ["tau_pred", true]] },
  { id: "plot-error", title: "tracking error q plan - q", unit: "rad|m",
    fields: [["error", false]] },
  { id: "plot-force", title: "joint reaction |F|", unit: "N", fields: [["force", false]] },
  { id: "plot-moment", title: "joint reaction |N|", unit: "N m", fields: [["moment", false]] },
];

const wanted = new URLSearchParams(location.search).get("robot");
const samples = []; // { t, joints } of live frames, oldest first
let lastFrameAt = 0;
let armBox = null; // { id, min: [x, y, z], max: [x, y, z] } of every point drawn so far

const $ = (id) => document.getElementById(id);

function fmt(v, digits = 4) {
  return v === null || v === undefined ? "-" : (v >= 0 ? "+" : "") + v.toFixed(digits);
}

function setConn(state, text) {
  const el = $("conn");
  el.dataset.state = state;
  el.textContent = text;
}

function fillTable(id, rows) {
  const body = $(id).querySelector("tbody");
  body.replaceChildren(...rows.map(({ cells, bad }) => {
    const tr = document.createElement("tr");
    if (bad) tr.className = "bad";
    for (const c of cells) {
      const td = document.createElement("td");
      td.textContent = c; // text, never markup: names come from the network
      tr.appendChild(td);
    }
    return tr;
  }));
}

function drawPlot(canvas, spec, now) {
  const ctx = canvas.getContext("2d");
  const W = canvas.width, H = canvas.height, L = 58, R = 10, T = 20, B = 20;
  ctx.clearRect(0, 0, W, H);
  ctx.font = "12px system-ui, sans-serif";
  ctx.fillStyle = "#1d2330";
  ctx.fillText(`${spec.title} [${spec.unit}]`, L, 13);
  let lo = Infinity, hi = -Infinity;
  for (const s of samples) for (const j of s.joints) for (const [f] of spec.fields) {
    const v = j[f];
    if (v !== null && v !== undefined) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  }
  if (lo > hi) {
    ctx.fillStyle = "#889";
    ctx.fillText("no data", W / 2 - 20, H / 2);
    canvas.dataset.points = "0";
    return;
  }
  if (hi - lo < 1e-9) { const pad = Math.abs(hi) * 0.1 + 1e-3; lo -= pad; hi += pad; }
  const x = (t) => L + (t - (now - WINDOW_S)) / WINDOW_S * (W - L - R);
  const y = (v) => T + (hi - v) / (hi - lo) * (H - T - B);
  ctx.strokeStyle = "#e3e6ea";
  ctx.fillStyle = "#556";
  ctx.lineWidth = 1;
  ctx.setLineDash([]);
  for (let k = 0; k <= 4; k++) {
    const v = lo + (hi - lo) * k / 4;
    ctx.beginPath(); ctx.moveTo(L, y(v)); ctx.lineTo(W - R, y(v)); ctx.stroke();
    ctx.fillText(v.toPrecision(3), 2, y(v) + 4);
  }
  for (let s = 0; s <= WINDOW_S; s += 2) {
    ctx.fillText(s === 0 ? "now" : `-${s} s`, x(now - s) - 12, H - 5);
  }
  let points = 0;
  const n = Math.max(0, ...samples.map((s) => s.joints.length));
  for (let i = 0; i < n; i++) {
    for (const [f, dashed] of spec.fields) {
      ctx.strokeStyle = COLORS[i % COLORS.length];
      ctx.setLineDash(dashed ? [5, 4] : []);
      ctx.lineWidth = dashed ? 1.2 : 1.6;
      ctx.beginPath();
      let pen = false;
      for (const s of samples) {
        const v = s.joints[i] ? s.joints[i][f] : null;
        if (v === null || v === undefined) { pen = false; continue; }
        if (pen) ctx.lineTo(x(s.t), y(v)); else ctx.moveTo(x(s.t), y(v));
        pen = true;
        points++;
      }
      ctx.stroke();
    }
    ctx.fillStyle = COLORS[i % COLORS.length];
    ctx.fillText(`j${i + 1}`, W - R - 24 * (n - i), 13);
  }
  ctx.setLineDash([]);
  canvas.dataset.points = String(points);
}

function drawArm(id, pose) {
  const canvas = $("arm");
  const ctx = canvas.getContext("2d");
  const W = canvas.width, H = canvas.height, M = 28;
  ctx.clearRect(0, 0, W, H);
  ctx.font = "12px system-ui, sans-serif";
  if (!pose || pose.measured.length === 0 && pose.planned.length === 0) {
    ctx.fillStyle = "#889";
    ctx.fillText("no pose yet", W / 2 - 30, H / 2);
    canvas.dataset.segments = "0";
    return;
  }
  const all = [...pose.measured, ...pose.planned, ...pose.path_planned, ...pose.path_measured];
  if (!armBox || armBox.id !== id) armBox = { id, min: [...all[0]], max: [...all[0]] };
  for (const p of all) for (let k = 0; k < 3; k++) {
    armBox.min[k] = Math.min(armBox.min[k], p[k]);
    armBox.max[k] = Math.max(armBox.max[k], p[k]);
  }
  // the view plane: the two world axes along which the arm spans most
  const span = [0, 1, 2].map((k) => armBox.max[k] - armBox.min[k]);
  const [a, b] = [0, 1, 2].sort((p, q) => span[q] - span[p]).slice(0, 2).sort();
  const names = ["x", "y", "z"];
  const size = Math.max(span[a], span[b], 1e-3) * 1.15;
  const scale = Math.min(W - 2 * M, H - 2 * M) / size;
  const ca = (armBox.min[a] + armBox.max[a]) / 2, cb = (armBox.min[b] + armBox.max[b]) / 2;
  const px = (p) => [W / 2 + (p[a] - ca) * scale, H / 2 - (p[b] - cb) * scale];
  const line = (pts, color, width, dash) => {
    if (pts.length < 2) return;
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.setLineDash(dash);
    ctx.beginPath();
    pts.forEach((p, k) => { const [u, v] = px(p); if (k) ctx.lineTo(u, v); else ctx.moveTo(u, v); });
    ctx.stroke();
  };
  // world axes through O0
  const [ou, ov] = px([0, 0, 0]);
  ctx.fillStyle = "#889"; ctx.strokeStyle = "#ccd"; ctx.lineWidth = 1; ctx.setLineDash([]);
  ctx.beginPath(); ctx.moveTo(M / 2, ov); ctx.lineTo(W - M / 2, ov); ctx.moveTo(ou, M / 2);
  ctx.lineTo(ou, H - M / 2); ctx.stroke();
  ctx.fillText(`${names[a]} →`, W - M - 10, ov - 5);
  ctx.fillText(`${names[b]} ↑`, ou + 5, M / 2 + 10);
  ctx.fillText(`view plane ${names[a]}-${names[b]}, 100 mm = ${(0.1 * scale).toFixed(0)} px`, 4, H - 4);
  // the planned path wide and light under the measured one
  line(pose.path_planned, "#a9c4ea", 6, []);
  line(pose.path_measured, "#ff7f0e", 1.5, []);
  line(pose.planned, "#9aa5b8", 2, [6, 4]);
  line(pose.measured, "#1d2330", 4, []);
  ctx.setLineDash([]);
  for (const [k, p] of pose.measured.entries()) {
    const [u, v] = px(p);
    ctx.fillStyle = k === pose.measured.length - 1 ? "#d62728" : "#fff";
    ctx.strokeStyle = "#1d2330"; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.arc(u, v, 5, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
  }
  const tool = pose.measured[pose.measured.length - 1];
  canvas.dataset.segments = String(Math.max(0, pose.measured.length - 1));
  canvas.dataset.pathPoints = String(pose.path_planned.length);
  if (tool) canvas.dataset.tool = tool.map((c) => (c * 1e3).toFixed(1)).join(",");
  $("arm-legend").textContent = tool
    ? `tool at (${tool.map((c) => (c * 1e3).toFixed(1)).join(", ")}) mm; planned path ${pose.path_planned.length} points, measured ${pose.path_measured.length}`
    : "";
}

function onFrame(frame) {
  lastFrameAt = performance.now();
  const robot = frame.robots.find((r) => r.id === wanted) || (!wanted && frame.robots[0]);
  $("meta").textContent = `${frame.peers} Zenoh peers · frame ${frame.seq}` +
    (frame.undecodable ? ` · ${frame.undecodable} undecodable` : "");
  if (!robot) {
    setConn(frame.peers ? "waiting" : "disconnected",
      frame.peers ? "no robot seen yet" : "disconnected: no Zenoh peers (reconnecting)");
    return;
  }
  $("robot").textContent = robot.id;
  if (robot.live && frame.peers > 0) {
    setConn("live", "live");
    samples.push({ t: frame.t, joints: robot.joints });
  } else {
    const silent = robot.silent_s === null ? "" : ` for ${robot.silent_s.toFixed(1)} s`;
    setConn("disconnected", `disconnected: no data from ${robot.id}${silent}` +
      (frame.peers ? "" : ", no Zenoh peers (reconnecting)"));
  }
  while (samples.length && samples[0].t < frame.t - WINDOW_S) samples.shift();
  for (const spec of PLOTS) drawPlot($(spec.id), spec, frame.t);
  drawArm(robot.id, robot.pose);
  const t = robot.task;
  $("task").textContent = t
    ? `task ${t.id}: ${t.state}` + (t.progress === null ? "" : ` ${(t.progress * 100).toFixed(0)} %`) +
      (t.reason ? ` (${t.reason})` : "") + (robot.mode ? ` · ${robot.mode}` : "")
    : "no task";
  fillTable("joints", robot.joints.map((j, i) => ({
    cells: [i + 1, fmt(j.q), fmt(j.q_plan), fmt(j.error), fmt(j.qd), fmt(j.qd_plan),
      fmt(j.tau_cmd), fmt(j.tau_pred), fmt(j.force, 3), fmt(j.moment, 4)],
  })));
  fillTable("servos", robot.servos.map((s) => ({
    cells: [s.id, s.torque_on ? "on" : "off", s.voltage_v.toFixed(2), s.temperature_raw,
      s.errors.length ? s.errors.join(" ") : "none", s.details.length ? s.details.join(" ") : "none",
      s.checksum_errors, s.timeouts],
    bad: s.status_error !== 0,
  })));
  fillTable("processes", robot.processes.map((p) => ({
    cells: [p.name, p.lost ? "LOST" : "alive",
      p.rate_hz === null ? "-" : `${p.rate_hz.toFixed(0)} Hz`,
      p.overruns === null ? "-" : p.overruns,
      p.loop_p99_us === null ? "-" : `${p.loop_p99_us.toFixed(0)} us`,
      p.heartbeat_age_s === null ? "-" : `${p.heartbeat_age_s.toFixed(1)} s ago`],
    bad: p.lost,
  })));
}

const events = new EventSource("/events");
events.onmessage = (e) => onFrame(JSON.parse(e.data));
// the browser retries by itself; until a frame comes the dashboard counts as unreachable
events.onerror = () => setConn("server-lost", "dashboard unreachable (retrying)");
setInterval(() => {
  if (lastFrameAt && performance.now() - lastFrameAt > SERVER_LOST_MS) {
    setConn("server-lost", "dashboard unreachable (retrying)");
  }
}, 500);
