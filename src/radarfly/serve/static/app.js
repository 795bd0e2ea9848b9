// radarfly planner page: plain JavaScript, no build step, nothing from the network.
// The page holds the scenario it edits (the last valid one) and sends it whole with every request.
"use strict";

const $ = (id) => document.getElementById(id);
const S = {
  scenario: null,        // last valid scenario (the server's normalised JSON)
  bounds: null,          // [[x0, x1], [y0, y1], [z0, z1]]
  terrain: null,         // {nx, ny, hillshade, contours, geo_lines, ...}
  shadeCanvas: null,     // hillshade as an offscreen canvas
  overlayCanvas: null,   // coverage / exposure layer as an offscreen canvas
  radarsAt: [],          // [{name, x, y, z, on}] at the timeline's time
  plan: null,            // the last plan summary
  flight: null,          // the last flight's result
  selected: 0,           // index of the radar in the side panel
  drag: null,            // {kind: "start" | "goal" | "radar", index, x, y}
  viewSeq: 0, viewShown: 0, viewBusy: false, viewPending: false,
  job: null, events: null,
};
const T = { firstPaint: null, coverage: [], plans: [] };  // timings (ms, performance.now())
window.rf = { S, T, toCanvas, toWorld, planNow, requestView };

// ---- HTTP -------------------------------------------------------------------------------------------

async function api(path, body) {
  const res = await fetch(path, {
    method: body === undefined ? "GET" : "POST",
    headers: { "Content-Type": "application/json" },
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  const type = res.headers.get("Content-Type") || "";
  if (!res.ok) {
    let err = { message: `${res.status} ${res.statusText}` };
    if (type.includes("json")) err = (await res.json()).error || err;
    const e = new Error(err.message);
    e.field = err.field;
    e.status = res.status;
    throw e;
  }
  return type.includes("json") ? res.json() : res.blob();
}

function status(text, kind) {
  const el = $("status");
  el.textContent = text;
  el.className = "status" + (kind ? " " + kind : "");
}

const clone = (o) => JSON.parse(JSON.stringify(o));
const fmt = (v, d = 1) => (v === null || v === undefined ? "-" : Number(v).toFixed(d));

// ---- geometry ---------------------------------------------------------------------------------------

function frame() {
  const c = $("map");
  const b = S.bounds;
  const sx = b[0][1] - b[0][0], sy = b[1][1] - b[1][0];
  const k = Math.min(c.width / sx, c.height / sy);
  return { k, ox: (c.width - k * sx) / 2, oy: (c.height - k * sy) / 2, b };
}
function toCanvas(x, y) {
  const f = frame();
  return [f.ox + (x - f.b[0][0]) * f.k, f.oy + (f.b[1][1] - y) * f.k];
}
function toWorld(px, py) {
  const f = frame();
  return [f.b[0][0] + (px - f.ox) / f.k, f.b[1][1] - (py - f.oy) / f.k];
}

// ---- layers -----------------------------------------------------------------------------------------

function bytes(b64) {
  const s = atob(b64);
  const out = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
  return out;
}

function gridCanvas(nx, ny, paint) {
  // row 0 of the server's grids is y = ymin: flip so the canvas's row 0 is the north edge
  const c = document.createElement("canvas");
  c.width = nx; c.height = ny;
  const ctx = c.getContext("2d");
  const img = ctx.createImageData(nx, ny);
  for (let r = 0; r < ny; r++) {
    const src = (ny - 1 - r) * nx, dst = r * nx * 4;
    for (let i = 0; i < nx; i++) paint(src + i, img.data, dst + 4 * i);
  }
  ctx.putImageData(img, 0, 0);
  return c;
}

function setTerrain(t) {
  S.terrain = t;
  const v = bytes(t.hillshade);
  S.shadeCanvas = gridCanvas(t.nx, t.ny, (s, d, o) => {
    const g = 70 + 0.7 * v[s];
    d[o] = g; d[o + 1] = g; d[o + 2] = g * 0.97; d[o + 3] = 255;
  });
}

const CODE_RGBA = [[0, 0, 0, 0], [65, 105, 225, 100], [230, 30, 30, 140], [90, 60, 30, 140]];

function setOverlay(view) {
  if (view.coverage) {
    const v = bytes(view.coverage.codes);
    S.overlayCanvas = gridCanvas(view.coverage.nx, view.coverage.ny, (s, d, o) => {
      const c = CODE_RGBA[v[s]];
      d[o] = c[0]; d[o + 1] = c[1]; d[o + 2] = c[2]; d[o + 3] = c[3];
    });
  } else if (view.exposure) {
    const v = bytes(view.exposure.exposure);
    S.overlayCanvas = gridCanvas(view.exposure.nx, view.exposure.ny, (s, d, o) => {
      const e = v[s] / 255;
      d[o] = 255; d[o + 1] = Math.round(220 * (1 - e)); d[o + 2] = 0; d[o + 3] = e > 0.002 ? Math.round(60 + 150 * e) : 0;
    });
  } else {
    S.overlayCanvas = null;
  }
}

// ---- drawing ----------------------------------------------------------------------------------------

function polyline(ctx, pts, close) {
  ctx.beginPath();
  pts.forEach((p, i) => { const [u, v] = toCanvas(p[0], p[1]); if (i) ctx.lineTo(u, v); else ctx.moveTo(u, v); });
  if (close) ctx.closePath();
  ctx.stroke();
}

function radarXY(i) {
  const r = S.scenario.radars[i];
  if (S.drag && S.drag.kind === "radar" && S.drag.index === i) return [S.drag.x, S.drag.y];
  return r.position;
}

function draw() {
  const c = $("map"), ctx = c.getContext("2d");
  ctx.clearRect(0, 0, c.width, c.height);
  if (!S.bounds) return;
  const f = frame();
  const w = (f.b[0][1] - f.b[0][0]) * f.k, h = (f.b[1][1] - f.b[1][0]) * f.k;
  ctx.imageSmoothingEnabled = true;
  if (S.shadeCanvas) ctx.drawImage(S.shadeCanvas, f.ox, f.oy, w, h);
  ctx.imageSmoothingEnabled = false;
  if (S.overlayCanvas) ctx.drawImage(S.overlayCanvas, f.ox, f.oy, w, h);
  if (S.terrain) {
    ctx.strokeStyle = "rgba(139, 69, 19, 0.55)"; ctx.lineWidth = 0.8;
    for (const line of S.terrain.contours) polyline(ctx, line.xy);
    ctx.strokeStyle = "rgba(20, 20, 120, 0.45)"; ctx.lineWidth = 0.7; ctx.fillStyle = "#223";
    ctx.font = "10px sans-serif";
    for (const g of S.terrain.geo_lines) {
      polyline(ctx, g.xy);
      const [u, v] = toCanvas(g.xy[0][0], g.xy[0][1]);
      ctx.fillText(g.label, g.kind === "lat" ? u + 2 : u + 2, g.kind === "lat" ? v - 2 : v - 4);
    }
  }
  const scn = S.scenario;
  if (S.plan) {
    ctx.strokeStyle = "#1f4fd8"; ctx.lineWidth = 2; ctx.setLineDash([7, 4]);
    polyline(ctx, S.plan.samples.xyz);
    ctx.setLineDash([]);
  }
  if (S.flight && S.flight.xyz.length) {
    ctx.strokeStyle = "#ff5a1f"; ctx.lineWidth = 2.2;
    polyline(ctx, S.flight.xyz.filter((p) => p[0] !== null));
    for (const r of S.flight.replans) {
      const p = positionAt(S.flight.t, S.flight.xyz, r.t);
      if (!p) continue;
      const [u, v] = toCanvas(p[0], p[1]);
      ctx.fillStyle = r.adopted ? "#8e24aa" : "#bbb";
      ctx.beginPath(); ctx.arc(u, v, 5, 0, 2 * Math.PI); ctx.fill();
    }
  }
  // radars: at the timeline's time (filled when on), with their t = 0 station as the drag handle
  const t = Number($("timeline").value);
  scn.radars.forEach((r, i) => {
    const at = S.radarsAt[i];
    const [hx, hy] = radarXY(i);
    const [u, v] = toCanvas(hx, hy);
    if (at && t > 0 && (Math.abs(at.x - hx) > 1e-6 || Math.abs(at.y - hy) > 1e-6)) {
      const [a, b] = toCanvas(at.x, at.y);
      ctx.strokeStyle = "rgba(120,0,0,0.6)"; ctx.setLineDash([3, 3]);
      ctx.beginPath(); ctx.moveTo(u, v); ctx.lineTo(a, b); ctx.stroke(); ctx.setLineDash([]);
      triangle(ctx, a, b, at.on, false);
    }
    const on = !at || t === 0 ? r.appears_at <= 0 : at.on && !(Math.abs(at.x - hx) > 1e-6 || Math.abs(at.y - hy) > 1e-6);
    triangle(ctx, u, v, on, i === S.selected);
    ctx.fillStyle = "#600"; ctx.font = "11px sans-serif";
    ctx.fillText(r.name, u + 7, v - 6);
  });
  const start = S.drag && S.drag.kind === "start" ? [S.drag.x, S.drag.y] : scn.mission.start;
  const goal = S.drag && S.drag.kind === "goal" ? [S.drag.x, S.drag.y] : scn.mission.goal;
  marker(ctx, start, "start");
  marker(ctx, goal, "goal");
  const veh = vehicleAt(t);
  if (veh) {
    const [u, v] = toCanvas(veh[0], veh[1]);
    ctx.fillStyle = "#000"; ctx.beginPath(); ctx.arc(u, v, 4, 0, 2 * Math.PI); ctx.fill();
  }
}

function triangle(ctx, u, v, on, selected) {
  ctx.beginPath(); ctx.moveTo(u, v - 8); ctx.lineTo(u - 7, v + 6); ctx.lineTo(u + 7, v + 6); ctx.closePath();
  ctx.fillStyle = on ? "#b00000" : "rgba(255,255,255,0.7)";
  ctx.fill();
  ctx.lineWidth = selected ? 2.5 : 1; ctx.strokeStyle = selected ? "#ffd400" : "#000"; ctx.stroke();
}

function marker(ctx, p, kind) {
  const [u, v] = toCanvas(p[0], p[1]);
  ctx.lineWidth = 1; ctx.strokeStyle = "#000";
  if (kind === "start") {
    ctx.fillStyle = "#32cd32"; ctx.beginPath(); ctx.arc(u, v, 8, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
  } else {
    ctx.fillStyle = "#ffd700"; ctx.beginPath();
    for (let k = 0; k < 10; k++) {
      const a = -Math.PI / 2 + (k * Math.PI) / 5, rad = k % 2 ? 4.5 : 11;
      ctx.lineTo(u + rad * Math.cos(a), v + rad * Math.sin(a));
    }
    ctx.closePath(); ctx.fill(); ctx.stroke();
  }
}

function positionAt(ts, xyz, t) {
  if (!ts || !ts.length) return null;
  let i = 0;
  while (i < ts.length - 1 && ts[i + 1] < t) i++;
  return xyz[Math.min(i + 1, xyz.length - 1)];
}
function vehicleAt(t) {
  if (S.flight && S.flight.t.length) return positionAt(S.flight.t, S.flight.xyz, t);
  if (S.plan) return positionAt(S.plan.samples.t, S.plan.samples.xyz, t);
  return null;
}

// ---- the view (coverage / exposure at an altitude and a time) ----------------------------------------

function viewParams(withTerrain) {
  const layer = $("layer").value;
  return {
    scenario: S.scenario,
    altitude: Number($("altitude").value),
    mode: $("mode").value,
    t: Number($("timeline").value),
    layers: layer === "none" ? [] : [layer],
    terrain: !!withTerrain,
  };
}

async function requestView(withTerrain) {
  if (S.viewBusy) { S.viewPending = true; S.viewPendingTerrain ||= !!withTerrain; return; }
  S.viewBusy = true;
  const seq = ++S.viewSeq, t0 = performance.now();
  try {
    applyView(await api("/api/view", viewParams(withTerrain)), seq, t0);
  } catch (e) {
    status(e.message, "error");
  } finally {
    S.viewBusy = false;
    if (S.viewPending) {
      const terr = S.viewPendingTerrain;
      S.viewPending = false; S.viewPendingTerrain = false;
      requestView(terr);
    }
  }
}

// ---- the scenario: edits validated by the server's schema -----------------------------------------

function clearErrors() {
  document.querySelectorAll(".err").forEach((e) => { e.textContent = ""; });
}

function showFieldError(e) {
  const field = e.field || "";
  let slot = document.querySelector(`.err[data-err-for="${field}"]`);
  const m = field.match(/^radars\[(\d+)\]\.(\w+)/);
  if (!slot && m && Number(m[1]) === S.selected) slot = $("e-" + m[2]);
  if (slot) slot.textContent = e.message;
  status(e.message, "error");
}

// The sections a world is built from: an edit elsewhere (start, goal, seed, planner) keeps the layers.
const worldPart = (scn) => JSON.stringify([scn.world, scn.terrain, scn.radars, scn.geo, scn.vehicle && scn.vehicle.rcs]);

// Validate a candidate scenario; on success it becomes the page's scenario (returns true). An edit of the
// mission with a plan shown re-plans at once: the plan request validates the scenario itself.
async function commit(candidate, { replan = false } = {}) {
  const layers = worldPart(candidate) !== worldPart(S.scenario);
  if (replan && S.plan && $("autoplan").checked) {
    const ok = await planNow(candidate);
    if (ok && layers) requestView(false);
    return ok;
  }
  try {
    const res = await api("/api/validate", { scenario: candidate });
    clearErrors();
    S.scenario = res.scenario;
    if (S.plan) { S.plan = null; S.flight = null; showPlan(null); }
    fillPanel();
    status("ok");
    if (layers) requestView(false);
    return true;
  } catch (e) {
    showFieldError(e);  // the last valid scenario stays
    return false;
  }
}

function setPath(obj, path, i, value) {
  const keys = path.split(".");
  let o = obj;
  for (const k of keys.slice(0, -1)) o = o[k];
  const last = keys[keys.length - 1];
  if (i === undefined) o[last] = value;
  else o[last][i] = value;
}

function parseValue(el) {
  const raw = el.value.trim();
  if (el.dataset.key === "name") return raw;
  const n = Number(raw);
  return raw === "" || !Number.isFinite(n) ? raw : n;   // the schema names what is wrong with text
}

function fillPanel() {
  const scn = S.scenario;
  $("scn-name").textContent = scn.name;
  $("m-start-x").value = fmt(scn.mission.start[0], 1); $("m-start-y").value = fmt(scn.mission.start[1], 1);
  $("m-goal-x").value = fmt(scn.mission.goal[0], 1); $("m-goal-y").value = fmt(scn.mission.goal[1], 1);
  const w = scn.disturbance.wind;
  $("d-wind-x").value = w[0]; $("d-wind-y").value = w[1]; $("d-wind-z").value = w[2];
  $("d-gust").value = scn.disturbance.gust_std;
  const list = $("radar-list");
  list.innerHTML = "";
  scn.radars.forEach((r, i) => {
    const o = document.createElement("option");
    o.value = String(i);
    o.textContent = `${r.name}  (${r.position[0].toFixed(0)}, ${r.position[1].toFixed(0)})  R ${r.range} m`;
    list.appendChild(o);
  });
  S.selected = Math.min(S.selected, scn.radars.length - 1);
  list.value = String(S.selected);
  const r = scn.radars[S.selected];
  $("f-name").value = r.name;
  $("f-x").value = fmt(r.position[0], 1); $("f-y").value = fmt(r.position[1], 1);
  $("f-range").value = r.range; $("f-mast").value = r.mast; $("f-appears_at").value = r.appears_at;
  $("f-vx").value = r.velocity[0]; $("f-vy").value = r.velocity[1];
  $("f-scan_period").value = r.scan_period; $("f-swerling").value = String(r.swerling);
  const b = scn.world.bounds;
  const alt = $("altitude");
  alt.min = String(b[2][0]); alt.max = String(b[2][1]);
  $("alt-value").textContent = alt.value;
  const tl = $("timeline");
  const latest = Math.max(0, ...scn.radars.map((q) => q.appears_at));
  const dur = Math.max(60, latest * 1.5 + 10, S.plan ? S.plan.duration_s : 0,
    S.flight && S.flight.t.length ? S.flight.t[S.flight.t.length - 1] : 0);
  tl.max = String(Math.ceil(dur));
  drawTicks();
  draw();
}

function onRadarField(el) {
  const cand = clone(S.scenario);
  const r = cand.radars[S.selected];
  const v = el.id === "f-swerling" ? Number(el.value) : parseValue(el);
  if (el.dataset.i !== undefined) r[el.dataset.key][Number(el.dataset.i)] = v;
  else r[el.dataset.key] = v;
  commit(cand);
}

function onPathField(el) {
  const cand = clone(S.scenario);
  setPath(cand, el.dataset.path, el.dataset.i === undefined ? undefined : Number(el.dataset.i), parseValue(el));
  commit(cand, { replan: el.dataset.path.startsWith("mission.") });
}

function addRadar() {
  const cand = clone(S.scenario);
  const b = cand.world.bounds;
  const names = new Set(cand.radars.map((r) => r.name));
  let k = cand.radars.length + 1;
  while (names.has("R" + k)) k++;
  const span = Math.min(b[0][1] - b[0][0], b[1][1] - b[1][0]);
  cand.radars.push({
    name: "R" + k,
    position: [(b[0][0] + b[0][1]) / 2, (b[1][0] + b[1][1]) / 2],
    range: Math.round(span * 0.15),
    mast: 10.0,
  });
  S.selected = cand.radars.length - 1;
  commit(cand);
}

function deleteRadar() {
  const cand = clone(S.scenario);
  cand.radars.splice(S.selected, 1);
  commit(cand).then((ok) => { if (ok) S.selected = Math.max(0, S.selected - 1); fillPanel(); });
}

// ---- dragging start, goal and radars ------------------------------------------------------------

function hit(px, py) {
  const scn = S.scenario;
  const near = (p) => { const [u, v] = toCanvas(p[0], p[1]); return Math.hypot(u - px, v - py) <= 12; };
  if (near(scn.mission.goal)) return { kind: "goal" };
  if (near(scn.mission.start)) return { kind: "start" };
  for (let i = scn.radars.length - 1; i >= 0; i--) if (near(scn.radars[i].position)) return { kind: "radar", index: i };
  return null;
}

function canvasXY(ev) {
  const rect = $("map").getBoundingClientRect();
  const c = $("map");
  return [((ev.clientX - rect.left) * c.width) / rect.width, ((ev.clientY - rect.top) * c.height) / rect.height];
}

function onDown(ev) {
  if (!S.scenario) return;
  const [px, py] = canvasXY(ev);
  const h = hit(px, py);
  if (!h) return;
  const [x, y] = toWorld(px, py);
  S.drag = { ...h, x, y, moved: false };
  if (h.kind === "radar") { S.selected = h.index; fillPanel(); }
  ev.preventDefault();
}

function clampXY(x, y) {
  const b = S.scenario.world.bounds;
  return [Math.min(b[0][1], Math.max(b[0][0], x)), Math.min(b[1][1], Math.max(b[1][0], y))];
}

function onMove(ev) {
  if (!S.drag) return;
  const [px, py] = canvasXY(ev);
  [S.drag.x, S.drag.y] = clampXY(...toWorld(px, py));
  S.drag.moved = true;
  draw();
}

function onUp() {
  const d = S.drag;
  S.drag = null;
  if (!d || !d.moved) { draw(); return; }
  const cand = clone(S.scenario);
  const x = Math.round(d.x * 10) / 10, y = Math.round(d.y * 10) / 10;
  if (d.kind === "radar") cand.radars[d.index].position = [x, y];
  else cand.mission[d.kind] = [x, y, cand.mission[d.kind][2]];
  T.dragEnd = performance.now();
  commit(cand, { replan: true }).then(draw);
}

// ---- plan -------------------------------------------------------------------------------------------

function seedValue() {
  const v = Number($("seed").value);
  return Number.isInteger(v) ? v : $("seed").value;
}

async function planNow(candidate) {
  const scenario = candidate && candidate.world ? candidate : S.scenario;
  const t0 = performance.now();
  status("planning...", "busy");
  $("plan-btn").disabled = true;
  try {
    const plan = await api("/api/plan", { scenario, seed: seedValue() });
    S.scenario = plan.scenario;
    clearErrors();
    S.plan = plan;
    S.flight = null;
    showPlan(plan);
    fillPanel();
    const t1 = performance.now();
    T.plans.push({ ms: t1 - t0, at: t1, planning_time_s: plan.planning_time_s });
    document.body.dataset.plans = String(T.plans.length);
    status(`planned in ${(t1 - t0).toFixed(0)} ms (planner ${plan.planning_time_s.toFixed(2)} s, ${plan.iterations} samples)`);
    return true;
  } catch (e) {
    if (e.field) { showFieldError(e); return false; }  // an invalid edit: the last valid scenario and plan stay
    S.plan = null;
    showPlan(null);
    status(e.message, "error");
    document.body.dataset.planError = e.message;
    return false;
  } finally {
    $("plan-btn").disabled = false;
  }
}

function showPlan(p) {
  $("r-length").textContent = p ? `${p.length_m.toFixed(1)} m` : "-";
  $("r-margin").textContent = p ? (p.min_margin_m === null ? "no radar in sight" : `${p.min_margin_m.toFixed(1)} m`) : "-";
  $("r-pseen").textContent = p ? p.p_seen.toFixed(4) : "-";
  $("r-limit").textContent = !p || p.max_detection_probability === null ? "none"
    : `${p.max_detection_probability} (${p.within_limit ? "met" : "NOT met"})`;
  $("r-time").textContent = p ? `${p.planning_time_s.toFixed(2)} s` : "-";
  $("r-note").textContent = p && p.timed
    ? "The take-off plan knows the radars on at take-off (the flight replans); its margin and P(seen) " +
      "count every radar at its time, where it is then." : "";
  const tab = $("r-radars");
  tab.innerHTML = "";
  if (!p) { draw(); return; }
  const head = tab.insertRow();
  head.innerHTML = "<th>radar</th><th>P(seen)</th>";
  p.radar_names.forEach((n, i) => {
    const row = tab.insertRow();
    row.innerHTML = `<td>${n}</td><td>${p.p_seen_per_radar[i].toFixed(4)}</td>`;
  });
  draw();
}

// ---- fly --------------------------------------------------------------------------------------------

async function flyNow() {
  if (S.events) S.events.close();
  status("planning and starting the flight...", "busy");
  $("fly-btn").disabled = true;
  try {
    const job = await api("/api/fly", { scenario: S.scenario, seed: seedValue(), controller: $("controller").value });
    S.job = job.id;
    $("cancel-btn").disabled = false;
    const es = new EventSource(`/api/fly/${job.id}/events`);
    S.events = es;
    es.addEventListener("progress", (m) => {
      const s = JSON.parse(m.data);
      $("fly-progress").value = s.duration > 0 ? s.t / s.duration : 0;
      status(`flying: ${s.t.toFixed(1)} of ${s.duration.toFixed(1)} s simulated (${s.wall_s.toFixed(1)} s)`, "busy");
    });
    es.addEventListener("end", (m) => { es.close(); S.events = null; flightEnded(JSON.parse(m.data)); });
    es.onerror = () => { if (S.events) { es.close(); S.events = null; flightDone(); status("the flight's event stream closed", "error"); } };
  } catch (e) {
    flightDone();
    status(e.message, "error");
  }
}

function flightDone() {
  $("fly-btn").disabled = false;
  $("cancel-btn").disabled = true;
  S.job = null;
}

function flightEnded(s) {
  flightDone();
  if (s.state === "cancelled") { status("flight cancelled"); return; }
  if (s.state === "failed") { status(s.error, "error"); return; }
  const r = s.result, m = r.metrics;
  S.flight = r;
  $("fly-progress").value = 1;
  const rows = [
    ["detected steps", m.detected_steps],
    ["P(seen)", fmt(m.detection_probability, 4)],
    ["min radar margin", `${fmt(m.min_radar_margin_m, 2)} m`],
    ["min clearance", `${fmt(m.min_terrain_clearance_m, 2)} m`],
    ["RMSE", `${fmt(m.rmse_pos_m, 3)} m`],
    ["reached goal", String(m.reached_goal)],
    ["replans", `${r.replans.length} (${r.replans.filter((q) => q.adopted).length} adopted)`],
  ];
  $("fly-result").innerHTML = rows.map(([k, v]) => `<tr><th>${k}</th><td>${v}</td></tr>`).join("");
  fillPanel();
  status(`flown: ${r.status}; ${m.detected_steps} detected steps, P(seen) ${fmt(m.detection_probability, 4)}`);
}

async function cancelFlight() {
  if (S.job) await api(`/api/fly/${S.job}/cancel`, {});
}

function drawTicks() {
  const c = $("ticks"), ctx = c.getContext("2d");
  ctx.clearRect(0, 0, c.width, c.height);
  const tl = $("timeline"), max = Number(tl.max);
  const rect = tl.getBoundingClientRect(), base = c.getBoundingClientRect();
  const x0 = rect.left - base.left + 8, w = rect.width - 16;
  const at = (t) => x0 + (w * t) / max;
  if (S.scenario) for (const r of S.scenario.radars) if (r.appears_at > 0) {
    ctx.fillStyle = "#b00000"; ctx.fillRect(at(r.appears_at) - 1, 0, 2, 7);
  }
  if (S.flight) for (const r of S.flight.replans) {
    ctx.fillStyle = r.adopted ? "#8e24aa" : "#999"; ctx.fillRect(at(r.t) - 1, 7, 3, 7);
  }
}

// ---- 3-D view, export, save, load -----------------------------------------------------------------

function loadPlotly() {
  if (window.Plotly) return Promise.resolve();
  return new Promise((ok, fail) => {
    const s = document.createElement("script");
    s.src = "/static/plotly.min.js";
    s.onload = ok;
    s.onerror = () => fail(new Error("plotly.js did not load"));
    document.head.appendChild(s);
  });
}

async function showScene() {
  status("building the 3-D view...", "busy");
  try {
    const [fig] = await Promise.all([
      api("/api/scene", {
        scenario: S.scenario,
        route: S.plan ? S.plan.samples.xyz.filter((_, i) => i % 4 === 0) : null,
        track: S.flight ? S.flight.xyz : null,
      }),
      loadPlotly(),
    ]);
    await window.Plotly.newPlot("scene3d", fig.data, fig.layout, { responsive: true });
    status("3-D view drawn");
  } catch (e) {
    status(e.message, "error");
  }
}

function download(blob, name) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = name;
  document.body.appendChild(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
}

async function exportRoute() {
  const format = $("export-format").value;
  status("exporting...", "busy");
  try {
    const blob = await api("/api/export", { scenario: S.scenario, seed: seedValue(), format });
    const ext = { plan: ".plan", waypoints: ".waypoints", kml: ".kml", geojson: ".geojson" }[format];
    download(blob, S.scenario.name + ext);
    status(`exported ${S.scenario.name}${ext}`);
  } catch (e) {
    status(e.message, "error");
  }
}

async function saveScenario() {
  try {
    download(await api("/api/save", { scenario: S.scenario }), S.scenario.name + ".toml");
    status(`saved ${S.scenario.name}.toml`);
  } catch (e) {
    status(e.message, "error");
  }
}

async function loadFile(ev) {
  const file = ev.target.files[0];
  if (!file) return;
  status(`loading ${file.name}...`, "busy");
  try {
    const res = await api("/api/load", { toml: await file.text() });
    S.scenario = res.scenario; S.plan = null; S.flight = null; S.selected = 0;
    showPlan(null); clearErrors(); fillPanel();
    await requestView(true);
    status(`loaded ${file.name}`);
  } catch (e) {
    status(e.message, "error");
  } finally {
    ev.target.value = "";
  }
}

// ---- start ------------------------------------------------------------------------------------------

function applyView(view, seq, t0) {
  S.bounds = view.bounds;
  if (view.terrain) setTerrain(view.terrain);
  setOverlay(view);
  S.radarsAt = view.radars;
  draw();
  S.viewShown = seq;
  const t1 = performance.now();
  T.coverage.push({ seq, altitude: view.altitude, mode: view.mode, ms: t1 - t0, at: t1 });
  if (T.firstPaint === null && S.shadeCanvas) {
    T.firstPaint = -1;
    // after the frame holding the map is painted: the next task after the next animation frame
    requestAnimationFrame(() => setTimeout(() => {
      T.firstPaint = performance.now();
      document.body.dataset.ready = "1";
    }, 0));
  }
  document.body.dataset.viewSeq = String(seq);
}

async function init() {
  try {
    // the page arrives with its scenario and its first layers (no round trip before the first paint)
    const embedded = document.getElementById("initial-data");
    const init = embedded && embedded.textContent.trim().startsWith("{")
      ? JSON.parse(embedded.textContent) : await api("/api/initial");
    S.scenario = init.scenario;
    S.bounds = init.scenario.world.bounds;
    for (const c of init.controllers) $("controller").add(new Option(c, c));
    $("seed").value = String(init.scenario.seed);
    const alt = $("altitude");  // its range first: a value outside the range would be clamped
    alt.min = String(S.bounds[2][0]); alt.max = String(S.bounds[2][1]);
    alt.value = String(init.view ? init.view.altitude : Math.round(0.75 * (S.bounds[2][0] + S.bounds[2][1])));
    if (init.view) applyView(init.view, ++S.viewSeq, performance.now());
    fillPanel();
    if (!init.view) await requestView(true);
    status(`${init.source || init.scenario.name}: drag the start, the goal or a radar; Plan; Fly`);
  } catch (e) {
    status(e.message, "error");
  }
  const map = $("map");
  map.addEventListener("mousedown", onDown);
  window.addEventListener("mousemove", onMove);
  window.addEventListener("mouseup", onUp);
  $("altitude").addEventListener("input", () => { $("alt-value").textContent = $("altitude").value; requestView(false); });
  $("mode").addEventListener("change", () => requestView(false));
  $("layer").addEventListener("change", () => requestView(false));
  $("timeline").addEventListener("input", () => { $("t-value").textContent = `${$("timeline").value} s`; requestView(false); });
  $("radar-list").addEventListener("change", () => { S.selected = Number($("radar-list").value); clearErrors(); fillPanel(); });
  document.querySelectorAll("#radar-fields input, #radar-fields select").forEach((el) => el.addEventListener("change", () => onRadarField(el)));
  document.querySelectorAll("[data-path]").forEach((el) => el.addEventListener("change", () => onPathField(el)));
  $("add-radar").addEventListener("click", addRadar);
  $("del-radar").addEventListener("click", deleteRadar);
  $("plan-btn").addEventListener("click", () => planNow());
  $("fly-btn").addEventListener("click", flyNow);
  $("cancel-btn").addEventListener("click", cancelFlight);
  $("scene-btn").addEventListener("click", showScene);
  $("export-btn").addEventListener("click", exportRoute);
  $("save-btn").addEventListener("click", saveScenario);
  $("load-file").addEventListener("change", loadFile);
}

init();
