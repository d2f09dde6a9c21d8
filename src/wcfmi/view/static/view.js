// wcfmi live view: draws what wcfmi.view.server sends over its WebSocket (messages: hello, frame, end).
// Live: frames of every new sample; the last one is the pose drawn. Replay: the whole recording comes in hello,
// and a clock here plays it. The drawn pose is in #pose's data attributes (t, x, y, psi), for tests and tools.
"use strict";

const WINDOW = 10;          // seconds of history in the strips
const KEEP = 30;            // seconds of samples kept in a live run (the strips need WINDOW)
const DRAW_PERIOD = 1000 / 30;  // ms: the scene's rate (30 Hz) whatever the frames' (the page's CPU is the run's)
const COLORS = { L: "#1f77b4", R: "#ff7f0e" };

const view = {
  hello: null, index: {}, t: [], cols: [], trail: [], tShow: null, row: -1,
  frames: 0, state: {}, ended: false, dirty: true, drawn: -Infinity,  // drawn only when something changed
  replay: { playing: true, speed: 1, time: 0, last: null },
  box: null,
};

const $ = (id) => document.getElementById(id);

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = "arraybuffer";
  ws.onmessage = (event) => receive(typeof event.data === "string" ? JSON.parse(event.data) : unpack(event.data));
  ws.onclose = () => {
    if (!view.ended && view.hello && view.hello.mode === "live") badge("connection lost", "lost");
  };
}

// a binary frame (wcfmi.view.server.pack): header length, JSON header padded to 8 bytes, float64 rows
function unpack(buffer) {
  const length = new DataView(buffer).getUint32(0, true);
  const msg = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, length)));
  msg.values = new Float64Array(buffer, 4 + length);
  return msg;
}

function badge(text, kind) {
  const b = $("connection");
  b.textContent = text;
  b.className = `badge ${kind || ""}`;
}

function receive(msg) {
  view.dirty = true;
  if (msg.type === "hello") hello(msg);
  else if (msg.type === "frame") frame(msg);
  else if (msg.type === "end") {
    view.ended = true;
    Object.assign(view.state, msg.state);
    badge("run ended", "ended");
  }
}

function hello(msg) {
  view.hello = msg;
  view.index = Object.fromEntries(msg.columns.map((c, i) => [c, i]));
  view.cols = msg.columns.map(() => []);
  $("title").textContent = `wcfmi view: ${msg.title || ""}`;
  document.title = `wcfmi view: ${msg.title || ""}`;
  if (msg.mode === "replay") {
    view.t = msg.recording.t;
    view.cols = msg.recording.cols;
    view.replay.speed = msg.speed || 1;
    view.replay.time = view.t.length ? view.t[0] : 0;
    const speed = $("speed");
    if (![...speed.options].some((o) => Number(o.value) === view.replay.speed)) {
      speed.add(new Option(String(view.replay.speed)));
    }
    speed.value = String(view.replay.speed);
    $("slider").max = String(Math.max(0, view.t.length - 1));
    $("replay").hidden = false;
    badge("replay", "live");
    fitBox(view.t.length);
  } else {
    view.trail = (msg.trail || []).map((p) => [p[1], p[2]]);
    badge("live", "live");
  }
}

function frame(msg) {
  const width = 1 + view.cols.length, values = msg.values;
  for (let i = 0; i < msg.rows; i++) {
    view.t.push(values[i * width]);
    for (let j = 0; j < view.cols.length; j++) {
      const v = values[i * width + 1 + j];
      view.cols[j].push(Number.isFinite(v) ? v : null);
    }
  }
  const cut = upper(view.t, msg.t - KEEP) - 1;
  if (cut > view.t.length / 2) {  // trim in chunks, not at every frame
    view.t.splice(0, cut);
    view.cols.forEach((c) => c.splice(0, cut));
  }
  view.frames += 1;
  view.state = msg.state;
  view.row = view.t.length - 1;
  view.dirty = true;
  const p = pose(view.row);
  if (p) view.trail.push([p.x, p.y]);
}

// index of the first sample later than t (binary search; times increase)
function upper(times, t) {
  let lo = 0, hi = times.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (times[mid] <= t) lo = mid + 1; else hi = mid;
  }
  return lo;
}

function value(role, i) {
  const j = view.index[role];
  return j === undefined ? null : view.cols[j][i];
}

function pose(i) {
  if (i < 0 || i >= view.t.length) return null;
  const x = value("x", i), y = value("y", i), psi = value("psi", i);
  if (x === null || y === null || psi === null) return null;
  return { t: view.t[i], x, y, psi, phiL: value("phi_L", i) || 0, phiR: value("phi_R", i) || 0 };
}

// --- replay clock ---------------------------------------------------------------------------------------------

function tick(now) {
  const r = view.replay;
  if (view.hello && view.hello.mode === "replay" && view.t.length) {
    const end = view.t[view.t.length - 1];
    if (r.playing && r.last !== null) r.time = Math.min(end, r.time + (now - r.last) / 1000 * r.speed);
    if (r.time >= end) setPlaying(false);
    r.last = now;
    const row = Math.max(0, upper(view.t, r.time) - 1);
    if (row !== view.row) {
      view.row = row;
      view.dirty = true;
      $("slider").value = String(row);
      $("clock").textContent = `${view.t[row].toFixed(3)} s`;
    }
  }
  if (view.dirty && now - view.drawn >= DRAW_PERIOD) { view.dirty = false; view.drawn = now; draw(); }
  requestAnimationFrame(tick);
}

function setPlaying(playing) {
  view.replay.playing = playing;
  $("play").textContent = playing ? "pause" : "play";
}

function controls() {
  $("play").addEventListener("click", () => {
    const r = view.replay;
    if (!r.playing && view.t.length && r.time >= view.t[view.t.length - 1]) r.time = view.t[0];  // again
    setPlaying(!r.playing);
  });
  $("speed").addEventListener("change", (e) => { view.replay.speed = Number(e.target.value); });
  $("slider").addEventListener("input", (e) => { view.replay.time = view.t[Number(e.target.value)]; });
}

// --- drawing ----------------------------------------------------------------------------------------------------

function fitCanvas(canvas) {
  const ratio = window.devicePixelRatio || 1;
  const w = Math.round(canvas.clientWidth * ratio), h = Math.round(canvas.clientHeight * ratio);
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  return { ctx, w: canvas.clientWidth, h: canvas.clientHeight };
}

// the floor area shown: course, path and chair, only ever growing (a steady picture)
function grow(x, y, margin) {
  const b = view.box;
  if (!b) { view.box = [x - margin, y - margin, x + margin, y + margin]; return; }
  b[0] = Math.min(b[0], x - margin); b[1] = Math.min(b[1], y - margin);
  b[2] = Math.max(b[2], x + margin); b[3] = Math.max(b[3], y + margin);
}

function fitBox(rows) {
  const course = view.hello.course;
  if (course) for (const p of [...course.path, ...course.cones]) grow(p[0], p[1], 1.0);
  const stride = Math.max(1, Math.floor(rows / 2000));
  for (let i = 0; i < rows; i += stride) {
    const p = pose(i);
    if (p) grow(p.x, p.y, 1.5);
  }
}

function draw() {
  if (!view.hello) return;
  const p = pose(view.row);
  if (p) {
    grow(p.x, p.y, 1.5);
    const out = $("pose");
    out.dataset.t = String(p.t); out.dataset.x = String(p.x); out.dataset.y = String(p.y);
    out.dataset.psi = String(p.psi);
    out.textContent = `t ${p.t.toFixed(3)} s  x ${p.x.toFixed(3)} m  y ${p.y.toFixed(3)} m  ψ ${(p.psi * 180 / Math.PI).toFixed(1)}°`;
  } else if (view.hello.course) {
    fitBox(0);
  }
  view.tShow = p ? p.t : (view.t.length ? view.t[view.row] : null);
  drawScene(p);
  drawStrips();
  drawState();
}

function drawScene(p) {
  const { ctx, w, h } = fitCanvas($("scene"));
  ctx.clearRect(0, 0, w, h);
  const b = view.box || [-3, -3, 3, 3];
  const s = Math.min(w / (b[2] - b[0]), h / (b[3] - b[1]));
  const cx = (b[0] + b[2]) / 2, cy = (b[1] + b[3]) / 2;
  const X = (x) => w / 2 + (x - cx) * s, Y = (y) => h / 2 - (y - cy) * s;  // floor y up on the screen
  // grid in metres, labelled
  const step = s > 25 ? 1 : s > 6 ? 5 : 10;
  ctx.lineWidth = 1; ctx.strokeStyle = "#e6e6e6"; ctx.fillStyle = "#999"; ctx.font = "11px sans-serif";
  const x0 = cx - w / 2 / s, x1 = cx + w / 2 / s, y0 = cy - h / 2 / s, y1 = cy + h / 2 / s;
  for (let gx = Math.ceil(x0 / step) * step; gx <= x1; gx += step) {
    ctx.beginPath(); ctx.moveTo(X(gx), 0); ctx.lineTo(X(gx), h); ctx.stroke();
    ctx.fillText(`${gx} m`, X(gx) + 2, h - 4);
  }
  for (let gy = Math.ceil(y0 / step) * step; gy <= y1; gy += step) {
    ctx.beginPath(); ctx.moveTo(0, Y(gy)); ctx.lineTo(w, Y(gy)); ctx.stroke();
    ctx.fillText(`${gy} m`, 2, Y(gy) - 2);
  }
  const course = view.hello.course;
  if (course) {
    ctx.setLineDash([8, 6]); ctx.strokeStyle = "#2ca02c"; ctx.lineWidth = 2;
    ctx.beginPath();
    course.path.forEach((q, i) => (i ? ctx.lineTo(X(q[0]), Y(q[1])) : ctx.moveTo(X(q[0]), Y(q[1]))));
    ctx.stroke(); ctx.setLineDash([]);
    ctx.fillStyle = "#ff6a00";
    for (const c of course.cones) {
      ctx.beginPath(); ctx.arc(X(c[0]), Y(c[1]), Math.max(3, course.cone_radius * s), 0, 2 * Math.PI); ctx.fill();
    }
  }
  // the path behind the chair
  ctx.strokeStyle = "#555"; ctx.lineWidth = 1.5; ctx.beginPath();
  if (view.hello.mode === "replay") {
    const stride = Math.max(1, Math.floor(view.row / 4000));
    let first = true;
    for (let i = 0; i <= view.row; i += stride) {
      const q = pose(i);
      if (!q) continue;
      if (first) { ctx.moveTo(X(q.x), Y(q.y)); first = false; } else ctx.lineTo(X(q.x), Y(q.y));
    }
    if (p) ctx.lineTo(X(p.x), Y(p.y));
  } else {
    view.trail.forEach((q, i) => (i ? ctx.lineTo(X(q[0]), Y(q[1])) : ctx.moveTo(X(q[0]), Y(q[1]))));
  }
  ctx.stroke();
  if (p) drawChair(ctx, X(p.x), Y(p.y), s, p);
}

// the chair in its body frame (x forward, y left, metres): rear wheels, frame, casters at the estimated angles
function drawChair(ctx, sx, sy, s, p) {
  const g = view.hello.geometry;
  ctx.save();
  ctx.translate(sx, sy); ctx.scale(s, -s); ctx.rotate(p.psi);
  ctx.lineWidth = 1.5 / s;
  ctx.fillStyle = "rgba(80, 80, 80, 0.15)"; ctx.strokeStyle = "#444";
  ctx.beginPath(); ctx.rect(-0.08, -(g.b - 0.04), g.x_s + 0.08, 2 * (g.b - 0.04)); ctx.fill(); ctx.stroke();
  for (const side of [1, -1]) {
    ctx.fillStyle = side > 0 ? COLORS.L : COLORS.R;
    ctx.fillRect(-g.r, side * g.b - 0.025, 2 * g.r, 0.05);
    const phi = side > 0 ? p.phiL : p.phiR;
    const sxw = g.x_s, syw = side * g.y_s;
    const cxw = sxw - g.d * Math.cos(phi), cyw = syw - g.d * Math.sin(phi);  // contact C = S − d(cos φ, sin φ)
    ctx.strokeStyle = "#444"; ctx.beginPath(); ctx.moveTo(sxw, syw); ctx.lineTo(cxw, cyw); ctx.stroke();
    ctx.save(); ctx.translate(cxw, cyw); ctx.rotate(phi);
    ctx.fillStyle = "#111"; ctx.fillRect(-g.r_c, -0.02, 2 * g.r_c, 0.04);
    ctx.restore();
  }
  ctx.strokeStyle = "#d62728"; ctx.beginPath(); ctx.moveTo(0, 0); ctx.lineTo(g.x_s + 0.25, 0); ctx.stroke();
  ctx.restore();
}

const STRIPS = {
  "strip-speed": [["omega_ref_L", "L", false], ["omega_L", "L", true], ["omega_ref_R", "R", false],
                  ["omega_R", "R", true]],
  "strip-moment": [["M_L", "L", false], ["M_BF_L", "L", true], ["M_R", "R", false], ["M_BF_R", "R", true]],
  "strip-error": [["error_L", "L", false], ["error_R", "R", false]],
};

function series(role, i) {
  if (role.startsWith("error_")) {
    const side = role.slice(-1);
    const ref = value(`omega_ref_${side}`, i), wheel = value(`omega_${side}`, i);  // ω_wheel − ω*, as the plot
    return ref === null || wheel === null || ref === undefined || wheel === undefined ? null : wheel - ref;
  }
  const v = value(role, i);
  return v === undefined ? null : v;
}

function drawStrips() {
  const t1 = view.tShow;
  for (const [id, lines] of Object.entries(STRIPS)) {
    const canvas = $(id);
    const { ctx, w, h } = fitCanvas(canvas);
    ctx.clearRect(0, 0, w, h);
    ctx.fillStyle = "#555"; ctx.font = "12px sans-serif"; ctx.fillText(canvas.dataset.title, 6, 14);
    if (t1 === null) continue;
    const t0 = t1 - WINDOW;
    const i0 = Math.max(0, upper(view.t, t0) - 1), i1 = Math.min(view.t.length, upper(view.t, t1));
    const stride = Math.max(1, Math.floor((i1 - i0) / w));  // a point per pixel
    let lo = Infinity, hi = -Infinity;
    for (const [role] of lines) {
      for (let i = i0; i < i1; i += stride) {
        const v = series(role, i);
        if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
      }
    }
    if (!(hi >= lo)) continue;
    if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
    const pad = 0.08 * (hi - lo); lo -= pad; hi += pad;
    const top = 20, X = (t) => (t - t0) / WINDOW * w, Y = (v) => top + (hi - v) / (hi - lo) * (h - top - 4);
    ctx.strokeStyle = "#ddd"; ctx.lineWidth = 1;
    if (lo < 0 && hi > 0) { ctx.beginPath(); ctx.moveTo(0, Y(0)); ctx.lineTo(w, Y(0)); ctx.stroke(); }
    ctx.fillStyle = "#999"; ctx.font = "11px sans-serif";
    ctx.fillText(hi.toPrecision(3), 4, top + 10); ctx.fillText(lo.toPrecision(3), 4, h - 6);
    for (const [role, side, dashed] of lines) {
      ctx.strokeStyle = COLORS[side]; ctx.lineWidth = 1.5; ctx.setLineDash(dashed ? [5, 4] : []);
      ctx.beginPath();
      let pen = false;
      for (let i = i0; i < i1; i += stride) {
        const v = series(role, i);
        if (v === null) { pen = false; continue; }
        if (pen) ctx.lineTo(X(view.t[i]), Y(v)); else { ctx.moveTo(X(view.t[i]), Y(v)); pen = true; }
      }
      ctx.stroke();
    }
    ctx.setLineDash([]);
  }
}

function fmt(v) {
  if (typeof v !== "number") return v === null || v === undefined ? "–" : String(v);
  return Number.isInteger(v) ? String(v) : v.toFixed(3);
}

function drawState() {
  const rows = [];
  if (view.hello.mode === "replay") {
    const end = view.t.length ? view.t[view.t.length - 1] : 0;
    rows.push(["time", `${fmt(view.tShow)} s of ${fmt(end)} s`], ["speed", `${view.replay.speed}×`]);
  } else {
    for (const [k, v] of Object.entries(view.state)) rows.push([k, k === "time" ? `${fmt(v)} s` : fmt(v)]);
    rows.push(["frames", String(view.frames)]);
  }
  const dl = $("state");
  const key = JSON.stringify(rows);
  if (dl.dataset.rows !== key) {  // as text, never as markup
    dl.replaceChildren(...rows.flatMap(([k, v]) => {
      const dt = document.createElement("dt"), dd = document.createElement("dd");
      dt.textContent = k; dd.textContent = v;
      return [dt, dd];
    }));
    dl.dataset.rows = key;
  }
  document.body.dataset.frames = String(view.frames);
  document.body.dataset.ended = String(view.ended);
}

controls();
window.addEventListener("resize", () => { view.dirty = true; });
connect();
requestAnimationFrame(tick);
