// rocky7 plan: the planner's page.  Plain JavaScript, no libraries, nothing fetched from outside.
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.getElementById(id);
const state = { zoom: 0.5, frames: [], site: null, camera: null, top: null, plan: [], designation: null,
                trajectory: [], counters: { waypoint: 0, soil: 0, rock: 0, seismometer: 0 }, compileSeq: 0,
                failedLine: null };

async function api(path, body) {
  const opt = { headers: { "X-Rocky7-Token": TOKEN } };
  if (body !== undefined) {
    opt.method = "POST";
    opt.headers["Content-Type"] = "application/json";
    opt.body = JSON.stringify(body);
  }
  const r = await fetch(path, opt);
  let data = null;
  try { data = await r.json(); } catch (e) { data = { error: `${r.status} ${r.statusText}` }; }
  if (!r.ok) throw new Error(data.error || `${r.status} ${r.statusText}`);
  return data;
}

function status(text, bad) {
  const s = $("status");
  s.textContent = text;
  s.className = bad ? "bad" : "";
}

const fmt = (v, d = 2) => (v === null || v === undefined) ? "—" : Number(v).toFixed(d);
function duration(s) {
  if (s >= 3600) return `${(s / 3600).toFixed(2)} h`;
  if (s >= 60) return `${(s / 60).toFixed(1)} min`;
  return `${s.toFixed(0)} s`;
}

// ------------------------------------------------------------------ panorama

function pxPerDeg() { return (Math.PI / 180) / state.camera.ifov_rad; }

function layoutFrames() {
  // west on the left (azimuth grows counter-clockwise from east), up at the top
  const f0 = state.frames[0];
  let relMax = -1e9, elMax = -1e9;
  for (const f of state.frames) {
    // the frames of a tier go counter-clockwise from the first (a panorama may span more than 180 deg)
    f.rel = (((f.azimuth_deg - f0.azimuth_deg) % 360) + 360) % 360;
    if (f.rel > 359) f.rel -= 360;  // the first frame itself, after rounding
    relMax = Math.max(relMax, f.rel);
    elMax = Math.max(elMax, f.elevation_deg);
  }
  let w = 0, h = 0;
  for (const f of state.frames) {
    f.left = (relMax - f.rel) * pxPerDeg();
    f.top = (elMax - f.elevation_deg) * pxPerDeg();
    w = Math.max(w, f.left + f.width);
    h = Math.max(h, f.top + f.height);
  }
  state.panoSize = [w, h];
}

function buildPanorama() {
  const pano = $("pano");
  pano.textContent = "";
  for (const f of state.frames) {
    const img = document.createElement("img");
    img.className = "frame";
    img.id = `frame-${f.index}`;
    img.dataset.index = f.index;
    img.alt = `frame ${f.index}: azimuth ${f.azimuth_deg.toFixed(1)} deg, elevation ${f.elevation_deg.toFixed(1)} deg`;
    img.title = img.alt;
    img.draggable = false;
    img.src = `/api/frame/${f.index}.png?token=${encodeURIComponent(TOKEN)}`;
    img.addEventListener("click", (e) => onFrameClick(e, f));
    pano.appendChild(img);
  }
  applyZoom();
}

function applyZoom() {
  const z = state.zoom;
  for (const f of state.frames) {
    const img = $(`frame-${f.index}`);
    img.style.left = `${f.left * z}px`;
    img.style.top = `${f.top * z}px`;
    img.style.width = `${f.width * z}px`;
    img.style.height = `${f.height * z}px`;
  }
  $("pano").style.width = `${state.panoSize[0] * z}px`;
  $("pano").style.height = `${state.panoSize[1] * z}px`;
  $("zoom-level").textContent = `${Math.round(z * 100)}%`;
  drawPanoMarks();
}

function setZoom(z) {
  const view = $("pano-view");
  const cx = (view.scrollLeft + view.clientWidth / 2) / state.zoom;
  const cy = (view.scrollTop + view.clientHeight / 2) / state.zoom;
  state.zoom = Math.min(4, Math.max(0.1, z));
  applyZoom();
  view.scrollLeft = cx * state.zoom - view.clientWidth / 2;
  view.scrollTop = cy * state.zoom - view.clientHeight / 2;
}

function panoMark(frameIndex, u, v, text, cls) {
  const f = state.frames[frameIndex];
  const m = document.createElement("div");
  m.className = `mark ${cls}`;
  m.textContent = text;
  m.style.left = `${(f.left + u + 0.5) * state.zoom}px`;
  m.style.top = `${(f.top + v + 0.5) * state.zoom}px`;
  $("pano").appendChild(m);
  return m;
}

function drawPanoMarks() {
  for (const m of document.querySelectorAll("#pano .mark")) m.remove();
  for (const p of state.plan) {
    for (const hit of p.frames || []) {
      const m = panoMark(hit.frame, hit.u, hit.v, `✚ ${p.name || p.op}`, `plan ${p.kind}`);
      m.dataset.name = p.name || "";
      m.dataset.line = p.line;
    }
  }
  const d = state.designation;
  if (d) panoMark(d.frame, d.u, d.v, "✛", "click");
}

async function onFrameClick(e, f) {
  const rect = e.currentTarget.getBoundingClientRect();
  const u = (e.clientX - rect.left) / rect.width * f.width - 0.5;
  const v = (e.clientY - rect.top) / rect.height * f.height - 0.5;
  status("correlating…");
  let d;
  try {
    d = await api("/api/designate", { frame: f.index, u, v });
  } catch (err) {
    status(err.message, true);
    return;
  }
  state.designation = d;
  const box = $("des-result");
  if (!d.ok) {
    box.className = "refused";
    box.textContent = `Refused (frame ${f.index}, pixel ${u.toFixed(1)}, ${v.toFixed(1)}): ${d.reason}`;
    $("des-actions").hidden = true;
    status("designation refused", true);
  } else {
    box.className = "";
    box.textContent = `Designated (${fmt(d.x)} m, ${fmt(d.y)} m), height ${fmt(d.z)} m — range ${fmt(d.range_m, 1)} m, ` +
      `expected error ±${fmt(d.error_m)} m, disparity ${fmt(d.disparity_px)} px, confidence ${fmt(d.confidence)}`;
    $("des-actions").hidden = false;
    status("designated");
  }
  drawPanoMarks();
  drawTop();
}

// ------------------------------------------------------------------ mission text

const KIND_PREFIX = { waypoint: "wp", soil: "soil", rock: "rock", seismometer: "seis" };

function cm(v) { return Math.round(v * 100); }

function addPoint(kind) {
  const d = state.designation;
  if (!d || !d.ok) return;
  const name = $("des-name").value.trim();
  if (!/^[A-Za-z_][A-Za-z0-9_]*$/.test(name)) {
    status(`"${name}" is not a name: letters, digits and _ , not starting with a digit`, true);
    return;
  }
  const pt = `(${fmt(d.x)} m, ${fmt(d.y)} m)`;
  const note = `# lander stereo: frame ${d.frame} (${fmt(d.u, 1)}, ${fmt(d.v, 1)}), range ${fmt(d.range_m, 1)} m, ` +
    `expected error ${cm(d.error_m)} cm`;
  let decl, action;
  if (kind === "rock") {
    const within = Math.max(20, Math.ceil(cm(d.error_m) * 1.5));
    decl = `target ${name} = rock near ${pt} within ${within} cm   ${note}`;
    action = `spectrometer ${name} approach side or skip`;
  } else {
    decl = `target ${name} = ${pt}   ${note}`;
    action = { waypoint: `goto ${name}`, soil: `spectrometer ${name} approach down or skip`,
               seismometer: `bury seismometer at ${name} depth 10 cm or skip` }[kind];
  }
  const lines = $("text").value.replace(/\n+$/, "").split("\n");
  const isDecl = (l) => /^\s*(target|let)\b/.test(l);
  const isSetting = (l) => /^\s*(mission|terrain|lander|start|time|budget|site|use)\b/.test(l);
  let at = -1;
  for (let i = 0; i < lines.length; i++) if (isDecl(lines[i])) at = i;
  if (at < 0) for (let i = 0; i < lines.length; i++) if (isSetting(lines[i])) at = i;
  lines.splice(at + 1, 0, decl);
  // the action: before a final `return to lander`, else at the end
  let last = lines.length - 1;
  while (last >= 0 && /^\s*(#.*)?$/.test(lines[last])) last--;
  if (last >= 0 && /^\s*return to lander\b/.test(lines[last])) lines.splice(last, 0, action);
  else lines.push(action);
  $("text").value = lines.join("\n") + "\n";
  state.counters[kind] += 1;
  delete $("des-name").dataset.edited;
  nextName(kind);
  state.designation = null;
  $("des-actions").hidden = true;
  $("des-result").textContent = `Added ${kind} ${name}. Click the panorama to designate another point.`;
  onTextChanged(true);
}

function usedNames() {
  const names = new Set();
  for (const m of $("text").value.matchAll(/^\s*(?:target|let|define)\s+([A-Za-z_][A-Za-z0-9_]*)/gm)) names.add(m[1]);
  return names;
}

function nextName(kind) {
  const used = usedNames();
  let n = 1;
  while (used.has(`${KIND_PREFIX[kind]}${n}`)) n++;
  $("des-name").value = `${KIND_PREFIX[kind]}${n}`;
}

function updateGutter(diags) {
  const n = $("text").value.split("\n").length;
  const sev = {};
  for (const d of diags || []) {
    if (!sev[d.line] || d.severity === "error") sev[d.line] = d.severity;
  }
  const g = $("gutter");
  g.textContent = "";
  for (let i = 1; i <= n; i++) {
    const div = document.createElement("div");
    div.textContent = i;
    div.id = `line-${i}`;
    if (sev[i]) div.className = sev[i];
    if (state.failedLine === i) div.classList.add("failed");
    g.appendChild(div);
  }
  g.scrollTop = $("text").scrollTop;
}

let compileTimer = null;
function onTextChanged(now) {
  clearTimeout(compileTimer);
  updateGutter(state.lastDiagnostics);
  compileTimer = setTimeout(compileNow, now ? 0 : 300);
}

async function compileNow() {
  const seq = ++state.compileSeq;
  let res;
  try {
    res = await api("/api/compile", { text: $("text").value, path: $("path").value });
  } catch (err) {
    status(err.message, true);
    return;
  }
  if (seq !== state.compileSeq) return;  // a newer edit is being compiled
  state.lastDiagnostics = res.diagnostics;
  const list = $("diagnostics");
  list.textContent = "";
  for (const d of res.diagnostics) {
    const li = document.createElement("li");
    li.className = d.severity;
    li.dataset.line = d.line;
    li.textContent = d.text;
    li.addEventListener("click", () => gotoLine(d.line, d.column));
    list.appendChild(li);
  }
  updateGutter(res.diagnostics);
  const est = $("estimate");
  if (res.estimate) {
    const b = res.budget || {};
    const over = (b.time_s && res.estimate.time_s > b.time_s) || (b.energy_Wh && res.estimate.energy_Wh > b.energy_Wh);
    est.className = over ? "over" : "";
    est.textContent = `estimate: ${duration(res.estimate.time_s)}` + (b.time_s ? ` of ${duration(b.time_s)} budget` : " (no time budget)") +
      `, ${fmt(res.estimate.energy_Wh, 1)} Wh` + (b.energy_Wh ? ` of ${fmt(b.energy_Wh, 1)} Wh` : " (no energy budget)") +
      `, ${fmt(res.estimate.distance_m, 1)} m straight-line`;
  } else {
    est.className = "";
    est.textContent = "not compiled: no estimate";
  }
  state.plan = res.plan;
  const n = res.diagnostics.filter((d) => d.severity === "error").length;
  status(n ? `${n} error${n > 1 ? "s" : ""}` : "compiled", n > 0);
  drawPanoMarks();
  drawTop();
}

function gotoLine(line, col) {
  const ta = $("text");
  const lines = ta.value.split("\n");
  let pos = 0;
  for (let i = 0; i < line - 1 && i < lines.length; i++) pos += lines[i].length + 1;
  ta.focus();
  ta.setSelectionRange(pos + Math.max(0, col - 1), pos + (lines[line - 1] || "").length);
  ta.scrollTop = Math.max(0, (line - 4) * 16);
}

// ------------------------------------------------------------------ top view

function siteToTop(x, y) {
  const c = $("top-canvas");
  return [x / state.site.width_m * c.width, (1 - y / state.site.length_m) * c.height];
}

function drawTop() {
  const c = $("top-canvas");
  const g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  const s = c.width / state.site.width_m;  // px per metre
  const [lx, ly] = siteToTop(...state.site.lander);
  g.strokeStyle = "#9ec9ff"; g.lineWidth = 2;
  g.beginPath(); g.arc(lx, ly, 0.75 * s, 0, 2 * Math.PI); g.stroke();
  if (state.trajectory.length) {
    g.strokeStyle = "#ff5252"; g.lineWidth = 2; g.beginPath();
    state.trajectory.forEach(([x, y], i) => { const [px, py] = siteToTop(x, y); i ? g.lineTo(px, py) : g.moveTo(px, py); });
    g.stroke();
  }
  // the planned route: the goto goals in order, from the start
  const gotos = state.plan.filter((p) => p.op === "goto");
  if (gotos.length) {
    g.strokeStyle = "rgba(79,195,247,0.8)"; g.setLineDash([4, 3]); g.lineWidth = 1.5; g.beginPath();
    const [sx, sy] = siteToTop(...state.site.start); g.moveTo(sx, sy);
    for (const p of gotos) g.lineTo(...siteToTop(p.x, p.y));
    g.stroke(); g.setLineDash([]);
  }
  g.font = "11px sans-serif";
  for (const p of state.plan) {
    const [px, py] = siteToTop(p.x, p.y);
    g.fillStyle = p.kind === "rock" ? "#ff9800" : (p.op === "goto" ? "#4fc3f7" : "#81c784");
    g.beginPath(); g.arc(px, py, 4, 0, 2 * Math.PI); g.fill();
    if (p.name) g.fillText(p.name, px + 6, py - 4);
  }
  const d = state.designation;
  if (d && d.ok) {
    const [px, py] = siteToTop(d.x, d.y);
    g.strokeStyle = "#ffeb3b"; g.lineWidth = 1.5;
    g.beginPath(); g.arc(px, py, Math.max(4, d.error_m * s), 0, 2 * Math.PI); g.stroke();
  }
  c.dataset.marks = String(state.plan.length);
}

function setTruth(on) {
  $("top-img").src = `/api/${on ? "truth" : "top"}.png?token=${encodeURIComponent(TOKEN)}`;
  $("top-title").textContent = on ? "TRUTH: ground-truth heights (evaluation only)" : "Top view from the lander's stereo";
}

// ------------------------------------------------------------------ save and run

async function save() {
  try {
    const r = await api("/api/save", { path: $("path").value, text: $("text").value });
    status(`saved ${r.saved}`);
    return r.saved;
  } catch (err) {
    status(`not saved: ${err.message}`, true);
    return null;
  }
}

async function run() {
  const saved = await save();
  if (!saved) return;
  let job;
  try {
    job = await api("/api/run", { path: saved });
  } catch (err) {
    status(`not run: ${err.message}`, true);
    return;
  }
  state.trajectory = [];
  state.failedLine = null;
  $("run-panel").hidden = false;
  $("run-summary").textContent = "";
  $("run-link").hidden = true;
  $("run-progress").textContent = `run ${job.id} starting…`;
  status(`running ${saved}`);
  poll(job.id);
}

async function poll(id) {
  let r;
  try {
    r = await api(`/api/run/${encodeURIComponent(id)}`);
  } catch (err) {
    status(err.message, true);
    return;
  }
  const p = r.progress || {};
  if (r.running) {
    $("run-progress").textContent = `run ${id}: ${p.events} events, simulated ${fmt(p.sim_s || 0, 0)} s` +
      (p.op ? `, command ${p.command} (${p.op}) at ${p.src}` : "") + ` — ${fmt(p.wall_s, 0)} s`;
    setTimeout(() => poll(id), 700);
    return;
  }
  showRun(r);
}

function showRun(r) {
  const s = r.summary;
  const link = $("run-link");
  link.href = `${r.folder}?token=${encodeURIComponent(TOKEN)}`;
  link.textContent = `run folder ${r.folder_path}`;
  link.hidden = false;
  const tbl = $("run-summary");
  tbl.textContent = "";
  if (!s) {
    $("run-progress").textContent = `run ${r.id} ended (exit ${r.exit_code}) without a summary:\n${r.log || ""}`;
    status("run failed", true);
    return;
  }
  $("run-progress").textContent = `run ${r.id}: ${s.status}`;
  const rows = [["status", s.status], ["failure", s.failure_reason], ["failure category", s.failure_category && (s.failure_category +
      (s.failure_category_text ? ` (${s.failure_category_text})` : ""))],
    ["rover's failure category", s.rover_failure_category],
    ["failed at", s.failed_source], ["commands", `${s.commands_done} / ${s.commands_total}`],
    ["simulated time", duration(s.sim_time_s)], ["distance", `${fmt(s.distance_m)} m`],
    ["energy", `${fmt(s.energy_Wh)} Wh`], ["collisions", s.collisions],
    ["final localization error", `${fmt(s.final_localization_error_m)} m`]];
  for (const [k, v] of rows) {
    if (v === null || v === undefined) continue;
    const tr = document.createElement("tr");
    if (s.status !== "success" && k.startsWith("fail")) tr.className = "failed";
    tr.innerHTML = "<td></td><td></td>";
    tr.children[0].textContent = k;
    tr.children[1].textContent = String(v);
    tr.dataset.key = k;
    tbl.appendChild(tr);
  }
  state.trajectory = r.trajectory || [];
  if (s.failed_source) {
    const m = /:(\d+):\d+$/.exec(s.failed_source);
    state.failedLine = m ? Number(m[1]) : null;
  }
  updateGutter(state.lastDiagnostics);
  drawTop();
  status(`run ${s.status}`, s.status !== "success");
}

// ------------------------------------------------------------------ start

async function main() {
  let st;
  try {
    st = await api("/api/state");
  } catch (err) {
    status(err.message, true);
    return;
  }
  state.frames = st.frames; state.site = st.site; state.camera = st.camera; state.top = st.top;
  $("site-info").textContent = `${st.site.terrain} seed ${st.site.seed}, ${st.site.width_m} × ${st.site.length_m} m; ` +
    `lander camera ${st.camera.baseline_m * 100} cm baseline, ${st.camera.hfov_deg.toFixed(1)}° field, ` +
    `${st.camera.mast_height_m} m mast; ${st.frames.length} frames`;
  $("path").value = st.path;
  $("text").value = st.text;
  const c = $("top-canvas");
  c.width = Math.round(st.site.width_m / st.top.cell_m * st.top.scale);
  c.height = Math.round(st.site.length_m / st.top.cell_m * st.top.scale);
  $("top-legend").textContent = `height ${fmt(st.top.height_lo_m)} m (dark blue) to ${fmt(st.top.height_hi_m)} m ` +
    "(yellow), grey unknown; dashed: the planned route; red: the run's true path; circle: the lander";
  setTruth(false);
  layoutFrames();
  state.zoom = Math.max(0.1, $("pano-view").clientWidth / state.panoSize[0]);
  buildPanorama();
  $("zoom-in").onclick = () => setZoom(state.zoom * 1.25);
  $("zoom-out").onclick = () => setZoom(state.zoom / 1.25);
  $("zoom-fit").onclick = () => setZoom($("pano-view").clientWidth / state.panoSize[0]);
  $("pano-view").addEventListener("wheel", (e) => {
    if (!e.ctrlKey) return;
    e.preventDefault();
    setZoom(state.zoom * (e.deltaY < 0 ? 1.15 : 1 / 1.15));
  }, { passive: false });
  $("truth").onchange = (e) => setTruth(e.target.checked);
  for (const kind of ["waypoint", "soil", "rock", "seismometer"]) {
    $(`add-${kind}`).onclick = () => addPoint(kind);
    $(`add-${kind}`).addEventListener("mouseenter", () => {
      if (!$("des-name").dataset.edited) nextName(kind);
    });
  }
  $("des-name").addEventListener("input", () => { $("des-name").dataset.edited = "1"; });
  $("text").addEventListener("input", () => onTextChanged(false));
  $("text").addEventListener("scroll", () => { $("gutter").scrollTop = $("text").scrollTop; });
  $("save").onclick = save;
  $("run").onclick = run;
  nextName("waypoint");
  onTextChanged(true);
  document.body.dataset.ready = "1";
}

main();
