// auv dashboard: one WebSocket (/ws), frames as described in dashboard/src/hub.rs.
// Read-only: the page sends nothing but what the browser's WebSocket does by itself.
"use strict";

const DOF = ["x", "y", "z", "phi", "theta", "psi"];
const MAX_POINTS = 200000; // per series: an hour at 50 Hz
const GONE_MS = 3000;      // no frame of a vehicle for this long: greyed

const fleet = {};          // id -> vehicle (the snapshot's, kept up to date)
const data = {};           // id -> plotted series
const lastFrame = {};      // id -> Date.now() of its latest frame
let selected = null, zenohUp = false, bad = 0, drops = 0, linkUp = false;
let dirtyList = true, dirtyPlots = true, frames = 0;

function series(id) {
  if (!data[id]) {
    data[id] = {
      st: { t: [], eta: DOF.map(() => []), ref: DOF.map(() => []) },
      te: { t: [], e: DOF.map(() => []) },
      cm: { t: [], tau: DOF.map(() => []) },
      ref: null, saturated: false, epos: [], eatt: [], lastTick: -1,
    };
  }
  return data[id];
}

function vehicle(id) {
  if (!fleet[id]) {
    fleet[id] = { info: null, alive: {}, health: {}, tick: 0, samples: 0,
      failsafe_states: 0, stale_states: 0, ended: false, first_seen_ns: Date.now() * 1e6 };
  }
  return fleet[id];
}

// What arrives may have any shape (without --trust, anyone can put anything): a number
// that is null (NaN or infinity on the wire), missing or not a number is "missing", and
// never stops the render loop.
function num(x) { return typeof x === "number" && Number.isFinite(x) ? x : null; }
function at(a, i) { return Array.isArray(a) ? num(a[i]) : null; }
function fixed(x, d) { const n = num(x); return n === null ? "?" : n.toFixed(d); }
function count(x) { const n = num(x); return n === null ? "?" : String(n); }

function push(arr, v) { arr.push(v); if (arr.length > MAX_POINTS) arr.splice(0, arr.length - MAX_POINTS); }

function rate(id) { const i = fleet[id] && fleet[id].info; return (i && num(i.tick_rate_hz)) || 1000; }

function onSample(m) {
  const env = m.env, id = env.vehicle_id, kind = Object.keys(env.payload)[0], p = env.payload[kind];
  if (typeof id !== "string" || !p || typeof p !== "object") return;
  const v = vehicle(id), s = series(id), tick = num(env.tick) || 0, t = tick / rate(id);
  lastFrame[id] = Date.now();
  v.samples++;
  if (kind === "state") {
    if (tick < s.lastTick) { delete data[id]; return onSample(m); } // a new run
    s.lastTick = tick;
    v.tick = tick;
    if (p.status & 1) v.ended = true;
    if (p.input_status & 2) v.failsafe_states++;
    if (p.input_status & 1) v.stale_states++;
    push(s.st.t, t);
    for (let i = 0; i < 6; i++) {
      push(s.st.eta[i], at(p.eta, i));
      push(s.st.ref[i], s.ref ? s.ref[i] : null);
    }
  } else if (kind === "telemetry") {
    s.ref = Array.isArray(p.eta_ref) ? DOF.map((_, i) => at(p.eta_ref, i)) : null;
    s.saturated = p.saturated === true;
    push(s.te.t, t);
    const e = DOF.map((_, i) => at(p.e, i));
    for (let i = 0; i < 6; i++) push(s.te.e[i], e[i] === null ? null : Math.max(Math.abs(e[i]), 1e-9));
    const norm = (a) => (a.some((x) => x === null) ? null : Math.hypot(...a));
    const ep = norm(e.slice(0, 3)), ea = norm(e.slice(3));
    if (ep !== null) push(s.epos, ep);
    if (ea !== null) push(s.eatt, ea);
  } else if (kind === "command") {
    push(s.cm.t, t);
    for (let i = 0; i < 6; i++) push(s.cm.tau[i], at(p.tau, i));
  } else if (kind === "health") {
    v.health[p.service] = env; dirtyList = true;
  } else if (kind === "info") {
    v.info = p; dirtyList = true;
  }
  dirtyPlots = true;
}

function onFrame(m) {
  frames++;
  switch (m.type) {
    case "snapshot":
      // The snapshot is the whole fleet: a vehicle it no longer has was forgotten.
      for (const id of Object.keys(fleet)) if (!(id in m.fleet.vehicles)) forget(id);
      for (const [id, v] of Object.entries(m.fleet.vehicles)) {
        const old = fleet[id];
        fleet[id] = v;
        if (old) { v.failsafe_states = Math.max(v.failsafe_states, old.failsafe_states); }
        if (!lastFrame[id]) lastFrame[id] = Date.now() - (Date.now() * 1e6 - v.last_seen_ns) / 1e6;
      }
      zenohUp = m.zenoh; bad = m.bad; dirtyList = true; break;
    case "status": zenohUp = m.zenoh; bad = m.bad; dirtyList = true; break;
    case "client": drops = m.drops; dirtyList = true; break;
    case "alive": vehicle(m.vehicle).alive[m.service] = m.alive; lastFrame[m.vehicle] = Date.now(); dirtyList = true; break;
    case "fresh": vehicle(m.vehicle).fresh = m.fresh; dirtyList = true; break;
    case "evicted": forget(m.vehicle); break;
    case "sample": onSample(m); break;
  }
}

function forget(id) {
  delete fleet[id]; delete data[id]; delete lastFrame[id];
  document.querySelector(`#vehicles [data-vehicle="${CSS.escape(id)}"]`)?.remove();
  if (selected === id) selected = null;
  dirtyList = true; dirtyPlots = true;
}

function connect() {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + location.pathname.replace(/[^/]*$/, "") + "ws");
  ws.onopen = () => { linkUp = true; dirtyList = true; };
  ws.onmessage = (e) => { try { onFrame(JSON.parse(e.data)); } catch (err) { console.error(err); } };
  ws.onclose = () => { linkUp = false; dirtyList = true; setTimeout(connect, 1000); };
}

function fmtTime(ns) { return ns ? new Date(ns / 1e6).toLocaleTimeString() : "?"; }

function isGone(id) {
  const v = fleet[id];
  return v.fresh === false || !Object.values(v.alive || {}).some(Boolean) || Date.now() - (lastFrame[id] || 0) > GONE_MS;
}

function el(tag, attrs, text) {
  const e = document.createElement(tag);
  for (const [k, val] of Object.entries(attrs || {})) e.setAttribute(k, val);
  if (text !== undefined) e.textContent = text;
  return e;
}

function renderList() {
  const box = document.getElementById("vehicles");
  const ids = Object.keys(fleet).sort();
  if (!ids.length) return;
  if (!selected || !fleet[selected]) select(ids[0]);
  box.querySelector(".empty")?.remove();
  for (const id of ids) {
    // One vehicle's odd data costs that vehicle's card, not the others'.
    try { renderCard(box, id); } catch (err) { console.error(`vehicle ${id}:`, err); }
  }
  renderTop();
}

function renderCard(box, id) {
  const v = fleet[id];
  let card = box.querySelector(`[data-vehicle="${CSS.escape(id)}"]`);
  if (!card) {
    card = el("div", { class: "vehicle", "data-vehicle": id });
    card.append(el("div", { class: "id" }, id), el("div", { class: "scenario" }),
      el("div", {}, ""), el("div", { class: "services" }), el("div", { class: "since" }));
    card.children[2].append("t = ", el("span", { class: "tick" }, "0"), " ticks");
    card.onclick = () => select(id);
    box.append(card);
  }
  card.classList.toggle("gone", isGone(id));
  card.classList.toggle("selected", id === selected);
  card.querySelector(".scenario").textContent = (v.info ? `scenario ${v.info.scenario}` : "scenario ?") + (v.fresh === false ? " (STALE: not answering)" : "");
  card.querySelector(".tick").textContent = count(v.tick);
  const since = v.info && num(v.info.start_time_unix_ns);
  card.querySelector(".since").textContent = since ? `up since ${fmtTime(since)}` : `seen since ${fmtTime(num(v.first_seen_ns))}`;
  const svcs = card.querySelector(".services");
  const names = Object.keys(v.alive || {}).sort();
  svcs.replaceChildren(...names.map((n) => el("span", { class: "svc " + (v.alive[n] ? "alive" : "dead"), "data-service": n }, n)));
}

function renderTop() {
  const link = document.getElementById("link");
  link.textContent = linkUp ? "page: live" : "page: reconnecting";
  link.className = "flag " + (linkUp ? "ok" : "bad");
  const z = document.getElementById("zenoh");
  z.textContent = zenohUp ? "zenoh: connected" : "zenoh: NOT CONNECTED";
  z.className = "flag " + (zenohUp && linkUp ? "ok" : "bad");
  document.getElementById("counts").textContent = `${bad} bad samples skipped, ${drops} frames dropped (slow page)`;
  document.getElementById("counts").dataset.drops = drops;
  try { renderDetail(); } catch (err) { console.error(`vehicle ${selected}:`, err); }
}

// Plots made while the detail was hidden have a guessed width: fit them to their boxes.
function fitPlots() {
  const fit = (p) => { const w = p.root.parentElement.clientWidth - 8; if (w > 0 && Math.abs(w - p.width) > 2) p.setSize({ width: w, height: p.height }); };
  if (plots.dof) { plots.dof.forEach(fit); fit(plots.err); fit(plots.tau); }
}
window.addEventListener("resize", fitPlots);

function renderDetail() {
  const id = selected, v = fleet[id];
  if (!v) return;
  const detail = document.getElementById("detail");
  if (detail.hidden) { detail.hidden = false; fitPlots(); }
  document.getElementById("vtitle").textContent = `${id}${isGone(id) ? " (gone)" : ""}`;
  const t = (num(v.tick) || 0) / rate(id);
  const d = v.info && num(v.info.duration_s);
  const of = d ? ` of ${d.toFixed(0)} s (${Math.min(100, (100 * t) / d).toFixed(0)} %)` : "";
  document.getElementById("progress").textContent = `t = ${t.toFixed(2)} s${of} (tick ${count(v.tick)})` + (v.ended ? ", run ended" : "");
  const lim = v.info && (Array.isArray(v.info.tau_max)
    ? `limits (dashed): +-${v.info.tau_max.map((x) => fixed(x, 0)).join(", ")}`
    : Array.isArray(v.info.thrust_limits)
      ? `eight T200: +${fixed(v.info.thrust_limits[0], 1)} / -${fixed(v.info.thrust_limits[1], 1)} N each, tau = B f`
      : v.info.actuator === "box" ? "no actuator limits (the paper's ideal actuator)" : "");
  document.getElementById("limits").textContent = lim || "";
  const tb = document.querySelector("#services tbody");
  const alive = v.alive || {}, health = v.health || {};
  const names = [...new Set([...Object.keys(alive), ...Object.keys(health)])].sort();
  tb.replaceChildren(...names.map((n) => {
    const h = health[n] && health[n].payload && health[n].payload.health, up = !!alive[n];
    const tr = el("tr", { class: up ? "alive" : "dead", "data-service": n });
    tr.append(el("td", {}, n), el("td", {}, up ? "alive" : "DEAD"),
      el("td", {}, h ? count(h.ticks) : ""), el("td", {}, h ? `${fixed(h.tick_rate_hz, 0)} Hz` : ""),
      el("td", {}, h ? count(h.deadline_misses) : ""), el("td", {}, h ? `${fixed(h.lateness_p99_us, 1)} us` : ""));
    return tr;
  }));
  document.getElementById("plantflags").textContent =
    `plant: failsafe in ${count(v.failsafe_states)}, stale command in ${count(v.stale_states)} of the states received`;
  document.getElementById("sat").textContent = data[id] && data[id].saturated ? "SATURATED" : "";
  document.getElementById("sat").className = "warn";
  renderSummary(id);
}

function stats(a) {
  if (!a.length) return ["", "", ""];
  let ss = 0, mx = 0; for (const x of a) { ss += x * x; if (x > mx) mx = x; }
  return [Math.sqrt(ss / a.length).toExponential(2), mx.toExponential(2), a[a.length - 1].toExponential(2)];
}

function renderSummary(id) {
  const box = document.getElementById("summary"), v = fleet[id], s = data[id];
  if (!v.ended || !s) { box.replaceChildren(); return; }
  const tab = el("table", { id: "summary-table" });
  tab.append(el("caption", {}, "run summary (of the samples received)"));
  const row = (...c) => { const tr = el("tr"); c.forEach((x) => tr.append(el("td", {}, x))); tab.append(tr); };
  row("", "rms", "max", "final");
  row("|e| position (m)", ...stats(s.epos));
  row("|e| attitude (rad)", ...stats(s.eatt));
  const misses = Object.values(v.health || {}).reduce((n, e) => n + (num(e && e.payload && e.payload.health && e.payload.health.deadline_misses) || 0), 0);
  row("ticks", count(v.tick), "misses", String(misses));
  box.replaceChildren(tab);
}

function select(id) { selected = id; dirtyList = true; dirtyPlots = true; }

// ---- plots ----
const plots = {};
const COLOURS = ["#2a6fdb", "#d9480f", "#2f9e44", "#ae3ec9", "#f59f00", "#0c8599"];

function mkPlot(container, title, names, opts) {
  const w = container.clientWidth || 320;
  return new uPlot(Object.assign({
    title, width: w - 8, height: 170,
    series: [{}].concat(names.map((n, i) => ({ label: n, stroke: COLOURS[i % 6], width: 1.2, spanGaps: true }))),
    scales: { x: { time: false } },
    axes: [{ label: "t (s)", size: 36 }, { size: 60 }], legend: { live: false }, cursor: { drag: { x: false, y: false } },
  }, opts || {}), names.map(() => []).concat([[]]), container);
}

function initPlots() {
  const dof = document.getElementById("dof");
  plots.dof = DOF.map((d) => { const c = el("div"); dof.append(c); return mkPlot(c, d, [d, d + " ref"]); });
  // Log scale: ticks as powers of ten (uPlot's default prints 1e-7 as "0").
  const pow10 = (u, vals) => vals.map((v) => (v == null ? "" : "1e" + Math.round(Math.log10(v))));
  plots.err = mkPlot(document.getElementById("err"), "", DOF.map((d) => "|e " + d + "|"), {
    scales: { x: { time: false }, y: { distr: 3 } },
    axes: [{ label: "t (s)", size: 36 }, { size: 60, values: pow10 }],
  });
  // The actuator box of the selected vehicle (info.tau_max), dashed, in each axis' colour.
  const limitLines = (u) => {
    const v = fleet[selected], m = v && v.info && v.info.tau_max;
    if (!m) return;
    const g = u.ctx;
    g.save(); g.setLineDash([6, 4]); g.lineWidth = 1;
    m.forEach((lim, i) => {
      g.strokeStyle = COLOURS[i];
      for (const y of [lim, -lim]) {
        const py = u.valToPos(y, "y", true);
        if (py < u.bbox.top || py > u.bbox.top + u.bbox.height) continue;
        g.beginPath(); g.moveTo(u.bbox.left, py); g.lineTo(u.bbox.left + u.bbox.width, py); g.stroke();
      }
    });
    g.restore();
  };
  plots.tau = mkPlot(document.getElementById("tau"), "", DOF.map((d) => "tau " + d), {
    // The y range takes in the box, so its lines are on the plot.
    scales: { x: { time: false }, y: { range: (u, lo, hi) => {
      const v = fleet[selected], m = v && v.info && v.info.tau_max;
      const top = Math.max(Math.abs(lo), Math.abs(hi), m ? Math.max(...m) * 1.05 : 0, 1e-3);
      return [-top, top];
    } } },
    hooks: { draw: [limitLines] },
  });
}

function from(t, win) { // first index inside the window
  if (!win || !t.length) return 0;
  const t0 = t[t.length - 1] - win;
  let lo = 0, hi = t.length;
  while (lo < hi) { const m = (lo + hi) >> 1; if (t[m] < t0) lo = m + 1; else hi = m; }
  return lo;
}

function drawPath(canvas, xs, ys, rx, ry, flipY) {
  const g = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
  g.clearRect(0, 0, W, H);
  const all = (a, b) => a.concat(b.filter((x) => x !== null));
  const X = all(xs, rx), Y = all(ys, ry);
  if (!X.length) return;
  let [x0, x1, y0, y1] = [Math.min(...X), Math.max(...X), Math.min(...Y), Math.max(...Y)];
  const span = Math.max(x1 - x0, y1 - y0, 1e-3) * 1.1, cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  const px = (x) => (x - cx) / span * (W - 20) + W / 2;
  const py = (y) => (flipY ? 1 : -1) * (y - cy) / span * (H - 20) + H / 2;
  const line = (a, b, color, dash) => {
    g.strokeStyle = color; g.setLineDash(dash); g.lineWidth = 1.5; g.beginPath();
    let pen = false;
    for (let i = 0; i < a.length; i++) {
      if (a[i] === null || b[i] === null) { pen = false; continue; }
      if (pen) g.lineTo(px(a[i]), py(b[i])); else g.moveTo(px(a[i]), py(b[i]));
      pen = true;
    }
    g.stroke();
  };
  line(rx, ry, "#888", [5, 4]);
  line(xs, ys, "#2a6fdb", []);
  g.setLineDash([]); g.fillStyle = "#333"; g.fillText(`span ${span.toFixed(2)} m; dashed: reference`, 6, H - 6);
}

function renderPlots() {
  const s = data[selected];
  if (!s || !plots.dof) return;
  const win = Number(document.getElementById("window").value);
  const a = from(s.st.t, win), t = s.st.t.slice(a);
  plots.dof.forEach((p, i) => p.setData([t, s.st.eta[i].slice(a), s.st.ref[i].slice(a)]));
  const b = from(s.te.t, win);
  plots.err.setData([s.te.t.slice(b)].concat(s.te.e.map((e) => e.slice(b))));
  const c = from(s.cm.t, win);
  plots.tau.setData([s.cm.t.slice(c)].concat(s.cm.tau.map((e) => e.slice(c))));
  // Paths: at most ~4000 points drawn.
  const step = Math.max(1, Math.ceil(t.length / 4000)), pick = (arr) => arr.slice(a).filter((_, i) => i % step === 0);
  drawPath(document.getElementById("top"), pick(s.st.eta[0]), pick(s.st.eta[1]), pick(s.st.ref[0]), pick(s.st.ref[1]), false);
  drawPath(document.getElementById("side"), pick(s.st.eta[0]), pick(s.st.eta[2]), pick(s.st.ref[0]), pick(s.st.ref[2]), true);
}

// ---- the loop: DOM at 10 Hz, plots at 20 Hz, rAF counted (window.auvFrames) ----
window.auvFrames = 0;
let lastList = 0, lastPlot = 0;
function loop(now) {
  // Asked first: whatever a render throws, the next frame comes.
  requestAnimationFrame(loop);
  window.auvFrames++;
  try {
    if (now - lastList > 100) { lastList = now; dirtyList = false; renderList(); }
    if (dirtyPlots && now - lastPlot > 50) { lastPlot = now; dirtyPlots = false; renderPlots(); }
  } catch (err) { console.error(err); }
}
document.getElementById("window").onchange = () => { dirtyPlots = true; };
initPlots();
connect();
requestAnimationFrame(loop);
