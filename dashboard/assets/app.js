// auv dashboard: one WebSocket (/ws), frames as described in dashboard/src/hub.rs.
// Read-only: the page sends nothing but what the browser's WebSocket does by itself.
"use strict";

const DOF = ["x", "y", "z", "phi", "theta", "psi"];
const UNIT = ["m", "m", "m", "rad", "rad", "rad"];
const MAX_POINTS = 200000; // per series: an hour at 50 Hz
const GONE_MS = 3000;      // no frame of a vehicle for this long: greyed
const FINAL = 3;           // a heartbeat's phase: the service's loop has ended

const fleet = {};          // id -> vehicle (the snapshot's, kept up to date)
const data = {};           // id -> plotted series
const lastFrame = {};      // id -> Date.now() of its latest frame
let selected = null, zenohUp = false, bad = 0, drops = 0, linkUp = false;
let dirtyList = true, dirtyPlots = true, frames = 0;
// What each axis labels now (the browser test reads it): plot name -> labels.
window.auvAxes = {};

function series(id) {
  if (!data[id]) {
    data[id] = {
      st: { t: [], eta: DOF.map(() => []), ref: DOF.map(() => []) },
      te: { t: [], e: DOF.map(() => []) },
      cm: { t: [], tau: DOF.map(() => []) },
      ref: null, saturated: false, epos: [], eatt: [],
      // The bridge run the series are of, and the last tick of each (a tick the page
      // has, from the history or the feed, is not drawn twice).
      runId: null, last: { st: -1, te: -1, cm: -1 },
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

const KEY = { state: "st", telemetry: "te", command: "cm" };

function pushError(s, e) {
  for (let i = 0; i < 6; i++) push(s.te.e[i], e[i] === null ? null : Math.max(Math.abs(e[i]), 1e-9));
  const norm = (a) => (a.some((x) => x === null) ? null : Math.hypot(...a));
  const ep = norm(e.slice(0, 3)), ea = norm(e.slice(3));
  if (ep !== null) push(s.epos, ep);
  if (ea !== null) push(s.eatt, ea);
}

function onSample(m) {
  const env = m.env, id = env.vehicle_id, kind = Object.keys(env.payload)[0], p = env.payload[kind];
  if (typeof id !== "string" || !p || typeof p !== "object") return;
  const v = vehicle(id), s = series(id), tick = num(env.tick) || 0, t = tick / rate(id);
  lastFrame[id] = Date.now();
  v.samples++;
  const key = KEY[kind];
  if (key) {
    // The run id is the bridge's start time: an older bridge's sample is late; a newer
    // one starts a new run if the tick goes back, else it is a restarted bridge.
    const run = num(env.run_id) || 0;
    if (s.runId !== null && run < s.runId) return;
    if (s.runId !== null && run > s.runId) {
      if (tick < s.last[key]) { delete data[id]; return onSample(m); }
      s.runId = run;
    }
    if (s.runId === null) s.runId = run;
    if (tick <= s.last[key]) return; // the page has it (the history overlaps the feed)
    s.last[key] = tick;
  }
  if (kind === "state") {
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
    pushError(s, DOF.map((_, i) => at(p.e, i)));
  } else if (kind === "command") {
    push(s.cm.t, t);
    for (let i = 0; i < 6; i++) push(s.cm.tau[i], at(p.tau, i));
  } else if (kind === "health") {
    v.health[p.service] = env; dirtyList = true;
  } else if (kind === "info") {
    v.info = p; dirtyList = true;
  } else if (kind === "vehicle") {
    v.vehicle = p; v.vehicleAt = Date.now(); dirtyList = true;
  }
  dirtyPlots = true;
}

// The run so far (the dashboard's history, sent on connect): the series start from it.
function onHistory(m) {
  const id = m.vehicle, r = m.run;
  if (typeof id !== "string" || !r || typeof r !== "object") return;
  vehicle(id);
  delete data[id];
  // The vehicle's own rate first, as its live samples are placed (the history's is the
  // rate the dashboard knew at the run's first sample).
  const info = fleet[id].info, hz = (info && num(info.tick_rate_hz)) || num(r.tick_rate_hz) || 1000;
  const s = series(id);
  s.runId = num(r.run_id);
  const part = (x) => {
    const ticks = x && Array.isArray(x.tick) ? x.tick.map((k) => num(k) || 0) : [];
    const col = (i) => {
      const c = x && Array.isArray(x.v) && Array.isArray(x.v[i]) ? x.v[i] : [];
      return ticks.map((_, j) => num(c[j]));
    };
    return { t: ticks.map((k) => k / hz), last: ticks.length ? ticks[ticks.length - 1] : -1, col };
  };
  const st = part(r.state), te = part(r.e), cm = part(r.tau);
  s.st.t = st.t; s.last.st = st.last;
  for (let i = 0; i < 6; i++) { s.st.eta[i] = st.col(i); s.st.ref[i] = st.col(6 + i); }
  const n = st.t.length;
  s.ref = n ? DOF.map((_, i) => s.st.ref[i][n - 1]) : null;
  if (s.ref && s.ref.every((x) => x === null)) s.ref = null;
  s.te.t = te.t; s.last.te = te.last;
  const cols = DOF.map((_, i) => te.col(i));
  for (let j = 0; j < te.t.length; j++) pushError(s, cols.map((c) => c[j]));
  s.cm.t = cm.t; s.last.cm = cm.last;
  for (let i = 0; i < 6; i++) s.cm.tau[i] = cm.col(i);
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
    case "history": onHistory(m); break;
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

// A service is alive, finished (its last heartbeat was final, or the bridge of a run that
// ended: it has no heartbeat of its own) or dead.
function serviceState(v, name) {
  if ((v.alive || {})[name]) return "alive";
  const h = v.health && v.health[name] && v.health[name].payload && v.health[name].payload.health;
  if (h && h.phase === FINAL) return "finished";
  if (v.ended && name === "bridge") return "finished";
  return "dead";
}

// The run's end, in run time.
function endedAt(id) { const v = fleet[id]; return ((num(v.tick) || 0) / rate(id)).toFixed(2); }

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
  card.classList.toggle("ended", !!v.ended);
  card.classList.toggle("selected", id === selected);
  card.querySelector(".scenario").textContent = (v.info ? `scenario ${v.info.scenario}` : "scenario ?") + (v.fresh === false ? " (STALE: not answering)" : "");
  card.querySelector(".tick").textContent = count(v.tick);
  const since = v.info && num(v.info.start_time_unix_ns);
  card.querySelector(".since").textContent = v.ended ? `run finished, ended at t = ${endedAt(id)} s`
    : since ? `up since ${fmtTime(since)}` : `seen since ${fmtTime(num(v.first_seen_ns))}`;
  const svcs = card.querySelector(".services");
  const names = Object.keys(v.alive || {}).sort();
  svcs.replaceChildren(...names.map((n) => el("span", { class: "svc " + serviceState(v, n), "data-service": n }, n)));
}

function renderTop() {
  const link = document.getElementById("link");
  link.textContent = linkUp ? "page: live" : "page: reconnecting";
  link.className = "flag " + (linkUp ? "ok" : "bad");
  // No peer after every run on the page has ended is the normal end, not a fault.
  const ids = Object.keys(fleet), finished = ids.length > 0 && ids.every((id) => fleet[id].ended);
  const z = document.getElementById("zenoh");
  z.textContent = zenohUp ? "zenoh: connected" : finished ? "run finished (zenoh: no peer)" : "zenoh: NOT CONNECTED";
  z.className = "flag " + (zenohUp && linkUp ? "ok" : finished && linkUp ? "idle" : "bad");
  document.getElementById("counts").textContent = `${bad} bad samples skipped, ${drops} frames dropped (slow page)`;
  document.getElementById("counts").dataset.drops = drops;
  try { renderDetail(); } catch (err) { console.error(`vehicle ${selected}:`, err); }
}

// Plots made while the detail was hidden have a guessed width: fit them to their boxes.
function fitPlots() {
  const fit = (p) => { const w = p.root.parentElement.clientWidth - 8; if (w > 0 && Math.abs(w - p.width) > 2) p.setSize({ width: w, height: p.height }); };
  allPlots().forEach(fit);
}
window.addEventListener("resize", fitPlots);

function renderDetail() {
  const id = selected, v = fleet[id];
  if (!v) return;
  const detail = document.getElementById("detail");
  if (detail.hidden) { detail.hidden = false; fitPlots(); }
  document.getElementById("vtitle").textContent = `${id}${v.ended ? ` (run finished, ended at t = ${endedAt(id)} s)` : isGone(id) ? " (gone)" : ""}`;
  const t = (num(v.tick) || 0) / rate(id);
  const d = v.info && num(v.info.duration_s);
  const of = d ? ` of ${d.toFixed(0)} s (${Math.min(100, (100 * t) / d).toFixed(0)} %)` : "";
  document.getElementById("progress").textContent = `t = ${t.toFixed(2)} s${of} (tick ${count(v.tick)})` + (v.ended ? ", run finished" : "");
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
    const h = health[n] && health[n].payload && health[n].payload.health, st = serviceState(v, n);
    const tr = el("tr", { class: st, "data-service": n });
    // A finished service has no rate.
    tr.append(el("td", {}, n), el("td", {}, st === "dead" ? "DEAD" : st),
      el("td", {}, h ? count(h.ticks) : ""), el("td", {}, h && st === "alive" ? `${fixed(h.tick_rate_hz, 0)} Hz` : ""),
      el("td", {}, h ? count(h.deadline_misses) : ""), el("td", {}, h ? `${fixed(h.lateness_p99_us, 1)} us` : ""));
    return tr;
  }));
  renderVehicle(v);
  document.getElementById("plantflags").textContent =
    `plant: failsafe in ${count(v.failsafe_states)}, stale command in ${count(v.stale_states)} of the states received`;
  document.getElementById("sat").textContent = data[id] && data[id].saturated ? "SATURATED" : "";
  document.getElementById("sat").className = "warn";
  renderSummary(id);
}

// A vehicle run: what ArduSub says of itself, as a ground station shows it first. Red when
// the vehicle is not flown by auv or the link is lost (no heartbeat for 1 s, or no status
// from the bridge for 2 s) or when someone else is flying it (its motor outputs are not
// ours), yellow when a state stream is missing.
function renderVehicle(v) {
  const box = document.getElementById("vehicle"), x = v.vehicle;
  if (!x || typeof x !== "object") { box.hidden = true; return; }
  box.hidden = false;
  const rates = Array.isArray(x.rates_hz) ? x.rates_hz : [];
  const rate = (n) => { const r = rates.find((e) => Array.isArray(e) && e[0] === n); return r ? num(r[1]) : null; };
  const hz = (n) => { const r = rate(n); return r === null ? "-" : `${r.toFixed(0)} Hz`; };
  const ms = (m) => num(m) === null ? "never" : `${num(m).toFixed(0)} ms`;
  const quiet = Date.now() - (v.vehicleAt || 0) > 2000;
  const lost = quiet || num(x.heartbeat_age_ms) === null || num(x.heartbeat_age_ms) > 1000;
  const who = x.given_up ? "given up: a pilot took the vehicle" : x.commanded ? "flown by auv" : "not flown by auv";
  const battery = num(x.battery_v) !== null
    ? `${num(x.battery_v).toFixed(2)} V` + (num(x.battery_pct) !== null ? `, ${num(x.battery_pct)} %` : "")
    : "unknown";
  const rows = x.heard ? [
    ["vehicle", `${x.armed ? "ARMED" : "DISARMED"}  ${String(x.mode || "?")}  ${who}${x.failsafe ? "  FAILSAFE" : ""}` +
      (x.overridden ? "  SOMEONE ELSE IS FLYING IT (motor outputs not ours)"
        : num(x.overridden_events) ? `  flown by someone else ${count(x.overridden_events)} time(s)` : "")],
    ["link", `heartbeat ${ms(x.heartbeat_age_ms)} ago${lost ? " (LOST)" : ""}, state ${ms(x.state_age_ms)} old` +
      (num(x.state_refused) ? `, ${count(x.state_refused)} refused` : "")],
    ["state rates", `ATTITUDE ${hz("ATTITUDE")}, LOCAL_POSITION_NED ${hz("LOCAL_POSITION_NED")}, GLOBAL_POSITION_INT ${hz("GLOBAL_POSITION_INT")}`],
    ["other rates", `SERVO_OUTPUT_RAW ${hz("SERVO_OUTPUT_RAW")}, HEARTBEAT ${hz("HEARTBEAT")}, SYS_STATUS ${hz("SYS_STATUS")}`],
    ["battery", battery],
    ["depth from", `${String(x.depth_source || "none")}${x.depth_sensor ? "" : ", NO depth sensor"}`],
  ] : [["vehicle", "no heartbeat from the vehicle yet"]];
  const missing = (rate("ATTITUDE") || 0) < 1 || x.depth_source === "none";
  box.className = "vstatus " + (!x.heard || lost || x.failsafe || x.given_up || !x.armed || !x.commanded || x.overridden ? "bad" : missing ? "warn" : "good");
  const tab = el("table", { id: "vehicle-table" });
  for (const [k, text] of rows) { const tr = el("tr"); tr.append(el("th", {}, k), el("td", {}, text)); tab.append(tr); }
  box.replaceChildren(tab);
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
window.auvPlots = plots; // for the browser test
const COLOURS = ["#2a6fdb", "#d9480f", "#2f9e44", "#ae3ec9", "#f59f00", "#0c8599"];

// The decimals a tick spacing needs: 0.25 -> 2, 1e-4 -> 4, 20 -> 0.
function decimals(incr) {
  if (!(incr > 0) || !Number.isFinite(incr)) return 2;
  for (let d = 0; d <= 12; d++) {
    const k = incr * 10 ** d;
    if (Math.abs(k - Math.round(k)) < 1e-6 * Math.max(1, k)) return d;
  }
  return 12;
}
function tickText(v, incr) {
  if (v == null) return "";
  return (Math.abs(v) < incr * 1e-6 ? 0 : v).toFixed(decimals(incr));
}
// Linear ticks, each as precise as the spacing needs (a 1 mrad range reads 0.4001,
// 0.4002, not 0.4, 0.4); recorded in window.auvAxes[name].
const linear = (name) => (u, splits, ax, space, incr) => {
  const out = splits.map((v) => tickText(v, incr));
  window.auvAxes[name] = out;
  return out;
};
// Log ticks: the powers of ten only, as 1e-3 (uPlot's default prints 1e-7 as "0").
const powers = (name) => (u, splits) => {
  const out = splits.map((v) => {
    if (v == null || !(v > 0)) return "";
    const p = Math.log10(v), r = Math.round(p);
    return Math.abs(p - r) > 1e-6 ? "" : r === 0 ? "1" : `1e${r}`;
  });
  window.auvAxes[name] = out;
  return out;
};
// The y axis as wide as its longest label.
const ySize = (u, values) => 18 + 7 * Math.max(3, ...(values || []).map((v) => String(v).length));

function mkPlot(container, name, title, names, yLabel, opts) {
  const w = container.clientWidth || 320;
  const o = opts || {};
  return new uPlot(Object.assign({
    title, width: w - 8, height: 170,
    series: [{}].concat(names.map((n, i) => ({ label: n, stroke: COLOURS[(o.colour0 || 0) + i], width: 1.2, spanGaps: true }))),
    scales: { x: { time: false } },
    axes: [{ label: "t [s]", size: 36, values: linear(name + ".t") },
      { label: yLabel, labelSize: 18, size: ySize, values: o.log ? powers(name) : linear(name) }],
    legend: { live: false }, cursor: { drag: { x: false, y: false } },
  }, o.uplot || {}), [[]].concat(names.map(() => [])), container);
}

// The actuator box of the selected vehicle (info.tau_max), dashed, in each axis' colour.
const limitLines = (first) => (u) => {
  const v = fleet[selected], m = v && v.info && v.info.tau_max;
  if (!Array.isArray(m)) return;
  const g = u.ctx;
  g.save(); g.setLineDash([6, 4]); g.lineWidth = 1;
  m.slice(first, first + 3).forEach((lim, i) => {
    g.strokeStyle = COLOURS[first + i];
    for (const y of [lim, -lim]) {
      const py = u.valToPos(y, "y", true);
      if (py < u.bbox.top || py > u.bbox.top + u.bbox.height) continue;
      g.beginPath(); g.moveTo(u.bbox.left, py); g.lineTo(u.bbox.left + u.bbox.width, py); g.stroke();
    }
  });
  g.restore();
};
// The y range takes in the box, so its lines are on the plot.
const boxRange = (first) => (u, lo, hi) => {
  const v = fleet[selected], m = v && v.info && v.info.tau_max;
  const lim = Array.isArray(m) ? Math.max(...m.slice(first, first + 3).map((x) => num(x) || 0)) * 1.05 : 0;
  const top = Math.max(Math.abs(lo || 0), Math.abs(hi || 0), lim, 1e-3);
  return [-top, top];
};

function initPlots() {
  const dof = document.getElementById("dof");
  plots.dof = DOF.map((d, i) => {
    const c = el("div"); dof.append(c);
    return mkPlot(c, d, d, [d, d + " ref"], `${d} [${UNIT[i]}]`);
  });
  const log = { log: true, uplot: { scales: { x: { time: false }, y: { distr: 3 } } } };
  plots.epos = mkPlot(document.getElementById("epos"), "e.position", "", ["|e x|", "|e y|", "|e z|"], "|e| [m]", log);
  plots.eatt = mkPlot(document.getElementById("eatt"), "e.attitude", "", ["|e phi|", "|e theta|", "|e psi|"], "|e| [rad]",
    Object.assign({ colour0: 3 }, log));
  const tau = (first) => ({ colour0: first, uplot: { scales: { x: { time: false }, y: { range: boxRange(first) } }, hooks: { draw: [limitLines(first)] } } });
  plots.force = mkPlot(document.getElementById("force"), "tau.force", "", ["X", "Y", "Z"], "force [N]", tau(0));
  plots.moment = mkPlot(document.getElementById("moment"), "tau.moment", "", ["K", "M", "N"], "moment [N m]", tau(3));
}

function allPlots() { return plots.dof ? plots.dof.concat([plots.epos, plots.eatt, plots.force, plots.moment]) : []; }

function from(t, win) { // first index inside the window
  if (!win || !t.length) return 0;
  const t0 = t[t.length - 1] - win;
  let lo = 0, hi = t.length;
  while (lo < hi) { const m = (lo + hi) >> 1; if (t[m] < t0) lo = m + 1; else hi = m; }
  return lo;
}

// A step of 1, 2 or 5 times a power of ten, about span / n.
function niceStep(span, n) {
  const raw = span / n, p = 10 ** Math.floor(Math.log10(raw));
  for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

// A view of the path, to scale (one metre is as long across as up), with its axes, a
// scale bar, the reference (dashed) and the vehicle now: a dot and its heading.
// h, v: the horizontal and vertical coordinates; vDown: v grows downwards (depth).
function drawView(canvas, name, h, v, rh, rv, now, o) {
  const g = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
  const L = 50, R = 10, T = 10, B = 34;
  g.clearRect(0, 0, W, H);
  const all = (a, b) => a.concat(b).filter((x) => x !== null);
  const X = all(h, rh), Y = all(v, rv);
  if (!X.length || !Y.length) return;
  const [h0, h1, v0, v1] = [Math.min(...X), Math.max(...X), Math.min(...Y), Math.max(...Y)];
  const pw = W - L - R, ph = H - T - B;
  const k = Math.min(pw / Math.max((h1 - h0) * 1.1, 1e-3), ph / Math.max((v1 - v0) * 1.1, 1e-3)); // px per m
  const ch = (h0 + h1) / 2, cv = (v0 + v1) / 2;
  const px = (x) => L + pw / 2 + (x - ch) * k;
  const py = (y) => T + ph / 2 + (o.vDown ? 1 : -1) * (y - cv) * k;
  // Grid and tick labels.
  const step = niceStep(Math.max(pw, ph) / k, 5), d = decimals(step);
  g.font = "11px system-ui, sans-serif"; g.fillStyle = "#333"; g.strokeStyle = "#e3e7ec"; g.lineWidth = 1; g.setLineDash([]);
  const labels = { h: [], v: [] };
  for (let x = Math.ceil((ch - pw / 2 / k) / step) * step; px(x) <= L + pw + 0.5; x += step) {
    g.beginPath(); g.moveTo(px(x), T); g.lineTo(px(x), T + ph); g.stroke();
    const s = tickText(x, step); labels.h.push(s);
    g.textAlign = "center"; g.fillText(s, px(x), T + ph + 13);
  }
  const vLo = cv - ph / 2 / k, vHi = cv + ph / 2 / k;
  for (let y = Math.ceil(vLo / step) * step; y <= vHi + 1e-12; y += step) {
    g.beginPath(); g.moveTo(L, py(y)); g.lineTo(L + pw, py(y)); g.stroke();
    const s = tickText(y, step); labels.v.push(s);
    g.textAlign = "right"; g.fillText(s, L - 4, py(y) + 4);
  }
  window.auvAxes[name] = labels;
  g.strokeStyle = "#9aa5b1"; g.strokeRect(L, T, pw, ph);
  g.textAlign = "center"; g.fillText(o.hLabel, L + pw / 2, H - 4);
  g.save(); g.translate(12, T + ph / 2); g.rotate(-Math.PI / 2); g.fillText(o.vLabel, 0, 0); g.restore();
  // The path and the reference.
  g.save(); g.beginPath(); g.rect(L, T, pw, ph); g.clip();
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
  line(rh, rv, "#888", [5, 4]);
  line(h, v, "#2a6fdb", []);
  // The vehicle now: a dot, and its body x axis projected on the view.
  if (now && now.h !== null && now.v !== null) {
    const x = px(now.h), y = py(now.v);
    g.setLineDash([]); g.fillStyle = "#d9480f"; g.strokeStyle = "#d9480f"; g.lineWidth = 2;
    g.beginPath(); g.arc(x, y, 4, 0, 2 * Math.PI); g.fill();
    const n = Math.hypot(now.dh, now.dv);
    if (n > 0.05) {
      const ex = x + 22 * now.dh, ey = y + (o.vDown ? 1 : -1) * 22 * now.dv;
      g.beginPath(); g.moveTo(x, y); g.lineTo(ex, ey); g.stroke();
    }
  }
  g.restore();
  // Scale bar: one grid step, top right.
  const bar = step * k;
  g.setLineDash([]); g.strokeStyle = "#333"; g.fillStyle = "#333"; g.lineWidth = 2;
  g.beginPath(); g.moveTo(L + pw - 8 - bar, T + 12); g.lineTo(L + pw - 8, T + 12); g.stroke();
  g.textAlign = "right"; g.fillText(`${tickText(step, step)} m`, L + pw - 8, T + 26);
  g.textAlign = "left"; g.fillText("dashed: reference", L + 4, T + 12);
}

function renderPlots() {
  const s = data[selected];
  if (!s || !plots.dof) return;
  const win = Number(document.getElementById("window").value);
  const a = from(s.st.t, win), t = s.st.t.slice(a);
  plots.dof.forEach((p, i) => p.setData([t, s.st.eta[i].slice(a), s.st.ref[i].slice(a)]));
  const b = from(s.te.t, win), te = s.te.t.slice(b);
  plots.epos.setData([te].concat(s.te.e.slice(0, 3).map((e) => e.slice(b))));
  plots.eatt.setData([te].concat(s.te.e.slice(3).map((e) => e.slice(b))));
  const c = from(s.cm.t, win), tc = s.cm.t.slice(c);
  plots.force.setData([tc].concat(s.cm.tau.slice(0, 3).map((e) => e.slice(c))));
  plots.moment.setData([tc].concat(s.cm.tau.slice(3).map((e) => e.slice(c))));
  // Paths: at most ~4000 points drawn.
  const step = Math.max(1, Math.ceil(t.length / 4000)), pick = (arr) => arr.slice(a).filter((_, i) => i % step === 0);
  const [x, y, z, rx, ry, rz] = [s.st.eta[0], s.st.eta[1], s.st.eta[2], s.st.ref[0], s.st.ref[1], s.st.ref[2]].map(pick);
  const n = s.st.t.length - 1, last = (i) => (n >= 0 ? s.st.eta[i][n] : null);
  const th = last(4) || 0, ps = last(5) || 0;
  // NED: the top view is north (x) up, east (y) right; the side view x right, depth (z) down.
  drawView(document.getElementById("top"), "top", y, x, ry, rx,
    { h: last(1), v: last(0), dh: Math.sin(ps) * Math.cos(th), dv: Math.cos(ps) * Math.cos(th) },
    { hLabel: "y east [m]", vLabel: "x north [m]", vDown: false });
  drawView(document.getElementById("side"), "side", x, z, rx, rz,
    { h: last(0), v: last(2), dh: Math.cos(ps) * Math.cos(th), dv: -Math.sin(th) },
    { hLabel: "x north [m]", vLabel: "z depth [m], down", vDown: true });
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
