"use strict";
// The vehicle's page: plain JS, no libraries (vehicles are offline).
const DOFS = ["X", "Y", "Z", "K", "M", "N"];
const STICKS = ["forward", "lateral", "throttle", "yaw", "roll", "pitch"];
const MODES = {19: "MANUAL", 0: "STABILIZE", 2: "DEPTH HOLD"};
const token = new URLSearchParams(location.search).get("token");
const history = [];            // [t_s, sample] of the last 60 s
let info = null, latest = null;
window.liveUpdates = 0;        // samples drawn since the page loaded (tests read it)
window.liveLastStick = null;

function api(path, options = {}) {
  const headers = Object.assign({"Content-Type": "application/json"}, options.headers || {});
  if (token) headers["X-Rovalloc-Token"] = token;
  return fetch(path, Object.assign({}, options, {headers}));
}
async function apiJson(path, options) {
  const r = await api(path, options);
  let body = null;
  try { body = await r.json(); } catch (e) { body = {ok: false, error: "HTTP " + r.status}; }
  body.httpStatus = r.status;
  return body;
}
const $ = (id) => document.getElementById(id);
const esc = (text) => String(text).replace(/[&<>"']/g, (c) => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;"})[c]);
const fmt = (v, d = 1) => (v === null || v === undefined || Number.isNaN(v)) ? "–" : Number(v).toFixed(d);
const num = (v) => Number(Number(v).toPrecision(6));  // REAL32 on the wire: 6 digits are true
let paramValues = {};
const deg = (rad) => rad === null || rad === undefined ? null : ((rad * 180 / Math.PI) % 360 + 360) % 360;
function el(tag, attrs = {}, text) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

// ---------------------------------------------------------------- views
document.querySelectorAll("nav button").forEach((b) => b.addEventListener("click", () => {
  document.querySelectorAll("nav button").forEach((x) => x.classList.toggle("on", x === b));
  document.querySelectorAll(".view").forEach((v) => v.classList.add("hidden"));
  $("view-" + b.dataset.view).classList.remove("hidden");
  if (b.dataset.view === "tuning") loadParams();
  if (b.dataset.view === "dives") loadDives();
}));

// ---------------------------------------------------------------- live
function bar(value, lo, hi) {
  const span = Math.max(hi, -lo) || 1;
  const w = Math.min(Math.abs(value) / span, 1) * 50;
  const left = value >= 0 ? 50 : 50 - w;
  return `<span class="bar"><i></i><span style="left:${left}%;width:${w}%"></span></span>`;
}
function drawLive(s) {
  const mode = MODES[s.custom_mode] || String(s.custom_mode);
  const rows = [
    ["Armed", s.armed ? "ARMED" : "disarmed", s.armed ? "bad" : "good"],
    ["Mode", mode, ""],
    ["Failsafe", s.failsafe ? "no pilot input (neutral)" : "pilot input live", s.failsafe ? "bad" : "good"],
    ["Thruster test", s.motor_test ? "running" : "–", s.motor_test ? "bad" : ""],
    ["Depth / target, m", fmt(s.depth_m, 2) + " / " + fmt(s.depth_target_m, 2), ""],
    ["Heading / target, °", fmt(deg(s.heading_rad), 0) + " / " + fmt(deg(s.heading_target_rad), 0), ""],
    ["Battery in use, V", fmt(s.supply_v, 2) + (s.measured_v === null ? "" : ` (measured ${fmt(s.measured_v, 2)})`), ""],
    ["Preflight", s.preflight, s.preflight === "passed" ? "good" : "bad"],
  ];
  $("state").innerHTML = rows.map(([k, v, c]) => `<tr><th>${k}</th><td id="state-${k.split(" ")[0].toLowerCase()}" class="${c}">${v}</td></tr>`).join("");
  $("sticks").innerHTML = STICKS.map((n, i) => `<tr><th>${n}</th><td id="stick-${n}">${fmt(s.sticks[i], 2)}</td><td>${bar(s.sticks[i], -1, 1)}</td></tr>`).join("");
  window.liveLastStick = s.sticks;
  const sub = info ? info.vehicle.subsystems : [];
  let w = "<tr><th></th>" + DOFS.map((d) => `<th>${d}</th>`).join("") + "</tr>";
  for (const [name, key] of [["demanded", "tau_demanded"], ["feasible", "tau_feasible"], ["achieved", "tau_achieved"]]) {
    w += `<tr><th>${name}</th>` + s[key].map((v, i) => `<td id="tau-${key.slice(4, 5)}-${DOFS[i]}">${fmt(v, 1)}</td>`).join("") + "</tr>";
  }
  w += `<tr><th>stage-1 scale</th><td colspan="6" style="text-align:left">overall ${fmt(s.scale, 3)}; ` +
    s.subsystem_scales.map((v, k) => `${sub[k] ? sub[k].name : k + 1} ${fmt(v, 3)}`).join(", ") + "</td></tr>";
  $("wrench").innerHTML = w;
  const th = info ? info.vehicle.thrusters : [];
  let t = "<tr><th>#</th><th>name</th><th>thrust, N</th><th></th><th>bounds, N</th><th>PWM, µs</th><th>saturated</th></tr>";
  s.thrust_n.forEach((f, i) => {
    const d = th[i] || {f_min_n: -1, f_max_n: 1, name: ""};
    const sat = s.saturated_upper[i] ? "upper" : s.saturated_lower[i] ? "lower" : "";
    t += `<tr class="${sat ? "sat" : ""}" id="thr-row-${i + 1}"><td>${i + 1}</td><td style="text-align:left">${d.name}</td>` +
      `<td id="thr-${i + 1}">${fmt(f, 1)}</td><td>${bar(f, d.f_min_n, d.f_max_n)}</td>` +
      `<td>${fmt(d.f_min_n, 1)} … ${fmt(d.f_max_n, 1)}</td><td id="pwm-${i + 1}">${s.pwm_us[i]}</td><td>${sat ? "SATURATED " + sat : ""}</td></tr>`;
  });
  $("thrusters").innerHTML = t;
}
function plot(canvas, series, lo, hi, colors) {
  const c = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
  c.clearRect(0, 0, W, H);
  c.strokeStyle = "#ccc"; c.strokeRect(0, 0, W, H);
  if (history.length < 2) return;
  const t1 = history[history.length - 1][0], t0 = t1 - 60;
  let min = lo, max = hi;
  if (min === null) { min = Infinity; max = -Infinity;
    for (const [, s] of history) for (const f of series) { const v = f(s); if (v !== null) { min = Math.min(min, v); max = Math.max(max, v); } }
    if (!Number.isFinite(min)) { min = 0; max = 1; } if (max - min < 0.1) { max += 0.05; min -= 0.05; } }
  c.fillStyle = "#666"; c.fillText(fmt(max, 1), 2, 10); c.fillText(fmt(min, 1), 2, H - 2);
  series.forEach((f, k) => {
    c.strokeStyle = colors[k % colors.length]; c.beginPath(); let pen = false;
    for (const [t, s] of history) {
      const v = f(s); if (v === null) { pen = false; continue; }
      const x = (t - t0) / 60 * W, y = H - (v - min) / (max - min) * H;
      if (pen) c.lineTo(x, y); else c.moveTo(x, y); pen = true;
    }
    c.stroke();
  });
}
const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"];
function drawPlots() {
  plot($("plot-depth"), [(s) => s.depth_m, (s) => s.depth_target_m], null, null, ["#1f77b4", "#ff7f0e"]);
  plot($("plot-scale"), [(s) => s.scale], 0, 1.05, ["#2ca02c"]);
  const n = latest ? latest.thrust_n.length : 0;
  plot($("plot-thrust"), [...Array(n).keys()].map((i) => (s) => s.thrust_n[i]), null, null, COLORS);
}
let rateCount = 0, rateStart = performance.now();
function onLive(data) {
  if (!data.connected || !data.sample) {
    $("link-state").textContent = "no daemon"; $("link-state").className = "bad"; return;
  }
  const s = data.sample; latest = s;
  const now = performance.now() / 1000;
  history.push([now, s]);
  while (history.length && history[0][0] < now - 60) history.shift();
  drawLive(s);
  window.liveUpdates += 1; rateCount += 1;
  const dt = (performance.now() - rateStart) / 1000;
  if (dt >= 2) { $("link-state").dataset.rate = (rateCount / dt).toFixed(1); rateCount = 0; rateStart = performance.now(); }
  $("link-state").textContent = `live, ${$("link-state").dataset.rate || "…"} updates/s`;
  $("link-state").className = "good";
}
function connect() {
  const src = new EventSource("api/live/stream" + (token ? "?token=" + encodeURIComponent(token) : ""));
  src.onmessage = (e) => onLive(JSON.parse(e.data));
  src.onerror = () => { $("link-state").textContent = "page server lost"; $("link-state").className = "bad"; };
}
setInterval(drawPlots, 250);
async function pollStatus() {
  const st = await apiJson("api/status");
  const items = [];
  if (st.preflight) {
    items.push(`<p>Preflight: <b>${esc(st.preflight.state)}</b>${st.preflight.refusal ? " – " + esc(st.preflight.refusal) : ""}</p>`);
    for (const f of st.preflight.findings || []) {
      const words = typeof f === "string" ? f : `${f.fatal ? "refuses arming" : "warning"}: ${f.text}`;
      items.push(`<li class="${f.fatal ? "bad" : ""}">${esc(words)}</li>`);
    }
  } else if (latest) items.push(`<p>Preflight: <b>${esc(latest.preflight)}</b></p>`);
  if (st.failsafe_action) items.push(`<p>Failsafe action: ${esc(st.failsafe_action.action)}${st.failsafe_action.holding ? " (holding)" : ""}</p>`);
  for (const w of st.warnings || []) items.push(`<li class="bad">${esc(w)}</li>`);
  if (st.mqtt) items.push(`<p>MQTT: ${st.mqtt.connected ? "connected" : "not connected"}, daemon ${esc(st.mqtt.state || "unknown")}</p>`);
  if (st.source) items.push(`<p class="small">from the ${esc(st.source)}</p>`);
  $("findings").innerHTML = items.join("") || "<p>no status file or MQTT telemetry for the page</p>";
  // the daemon's words, which may carry what anyone on the link sent it: text, never markup
  $("texts").innerHTML = (st.texts || []).slice(-20).reverse().map((t) => `<li>${new Date(t.time_unix * 1000).toLocaleTimeString()} ${esc(t.text)}</li>`).join("");
}
setInterval(pollStatus, 1000);

// ---------------------------------------------------------------- tuning
async function loadParams() {
  const values = paramValues = (await apiJson("api/params")).values || {};
  const box = $("params");
  if (!box.dataset.built) {
    box.dataset.built = "1";
    for (const [group, entries] of Object.entries(info.param_groups)) {
      if (!entries.length) continue;
      const fs = el("fieldset"); fs.appendChild(el("legend", {}, group));
      const table = el("table", {class: "param"});
      for (const e of entries) {
        const tr = el("tr");
        tr.innerHTML = `<th>${e.name}</th><td><input id="p-${e.name}" type="number" step="any" min="${e.min}" max="${e.max}"></td>` +
          `<td>${e.units || ""}</td><td>[${num(e.min)}, ${num(e.max)}]</td><td><button data-name="${e.name}">Set</button></td>` +
          `<td id="ps-${e.name}"></td><td class="desc">${e.longDesc}</td>`;
        table.appendChild(tr);
      }
      fs.appendChild(table); box.appendChild(fs);
    }
    box.addEventListener("click", (ev) => { if (ev.target.dataset.name) setParam(ev.target.dataset.name); });
  }
  for (const [name, v] of Object.entries(values)) { const i = $("p-" + name); if (i && document.activeElement !== i) i.value = num(v); }
}
async function setParam(name) {
  const input = $("p-" + name), status = $("ps-" + name);
  const value = Number(input.value);
  status.textContent = "sent…"; status.className = "";
  const r = await apiJson("api/params", {method: "POST", body: JSON.stringify({name, value})});
  if (r.ok) { status.textContent = "done: " + num(r.value); status.className = "good"; paramValues[name] = r.value; }
  else {
    status.textContent = "refused: " + (r.reason || r.error); status.className = "bad";
    const held = r.value !== undefined ? r.value : paramValues[name];  // what the daemon holds
    if (held !== undefined) input.value = num(held);
  }
  $("param-result").textContent = `${name}: ${status.textContent}`;
}

// ---------------------------------------------------------------- vehicle
function drawVehicle(v) {
  const ext = Math.max(...v.thrusters.map((t) => Math.max(Math.abs(t.r_b_m[0]), Math.abs(t.r_b_m[1]), Math.abs(t.r_b_m[2])))) || 0.3;
  const k = 150 / ext;
  for (const [id, a, b] of [["top", 1, 0], ["side", 0, 2]]) {
    // top: screen x = y (starboard right), screen y = -x (forward up); side: screen x = x, y = z (down)
    let g = `<rect x="${-0.9 * ext * k}" y="${-0.6 * ext * k}" width="${1.8 * ext * k}" height="${1.2 * ext * k}" fill="#eef3f7" stroke="#99a"/>`;
    if (id === "top") g = `<rect x="${-0.6 * ext * k}" y="${-0.9 * ext * k}" width="${1.2 * ext * k}" height="${1.8 * ext * k}" fill="#eef3f7" stroke="#99a"/><text x="0" y="-195" text-anchor="middle">forward ↑</text>`;
    else g += `<text x="150" y="-195" text-anchor="middle">forward →</text>`;
    const labels = {};
    for (const t of v.thrusters) {
      const px = id === "top" ? t.r_b_m[1] * k : t.r_b_m[0] * k, py = id === "top" ? -t.r_b_m[0] * k : t.r_b_m[2] * k;
      const dx = id === "top" ? t.d_b[1] : t.d_b[0], dy = id === "top" ? -t.d_b[0] : t.d_b[2];
      const out = id === "top" ? t.d_b[2] : t.d_b[1];  // the component out of the drawing
      const color = t.reversed ? "#b00020" : "#1f5fa0";
      g += `<circle cx="${px}" cy="${py}" r="14" fill="#fff" stroke="${color}" stroke-width="2"/>`;
      if (Math.hypot(dx, dy) > 0.2) g += `<line x1="${px}" y1="${py}" x2="${px + dx * 45}" y2="${py + dy * 45}" stroke="${color}" stroke-width="3" marker-end="url(#arrow)"/>`;
      else g += `<text x="${px + 18}" y="${py + 4}" font-size="11" fill="${color}">${out > 0 ? (id === "top" ? "⊗ down" : "⊗ to starboard") : (id === "top" ? "⊙ up" : "⊙ to port")}</text>`;
      g += `<text x="${px}" y="${py + 4}" text-anchor="middle" font-weight="bold">${t.number}</text>`;
      const key = `${Math.round(px)},${Math.round(py)}`;
      (labels[key] = labels[key] || {px, py, items: []}).items.push(`${t.number}: out ${t.channel}${t.reversed ? " reversed" : ""}`);
    }
    for (const {px, py, items} of Object.values(labels)) g += `<text x="${px + 16}" y="${py - 18}" font-size="11">${items.join("; ")}</text>`;
    $(id).innerHTML = `<defs><marker id="arrow" viewBox="0 0 10 10" refX="5" refY="5" markerWidth="5" markerHeight="5" orient="auto-start-reverse"><path d="M 0 0 L 10 5 L 0 10 z"/></marker></defs>` + g;
  }
  let t = "<tr><th>#</th><th>name</th><th>output</th><th>position r_b, m</th><th>direction d_b</th><th>reversed</th><th>bounds, N</th></tr>";
  for (const x of v.thrusters) t += `<tr><td>${x.number}</td><td>${x.name}</td><td>${x.channel}</td><td>${x.r_b_m.map((q) => fmt(q, 3)).join(", ")}</td><td>${x.d_b.map((q) => fmt(q, 3)).join(", ")}</td><td>${x.reversed ? "yes" : "no"}</td><td>${fmt(x.f_min_n, 1)} … ${fmt(x.f_max_n, 1)}</td></tr>`;
  $("vehicle-table").innerHTML = t;
  const box = $("slices"); box.innerHTML = "";
  for (const s of v.slices) {
    // each axis to its own scale (a force in N against a moment in N·m)
    const mx = Math.max(...s.attainable.map((p) => Math.abs(p[0])), s.garus[0]) * 1.1;
    const my = Math.max(...s.attainable.map((p) => Math.abs(p[1])), s.garus[1]) * 1.1;
    const qx = 95 / mx, qy = 95 / my, pts = s.attainable.map(([x, y]) => `${x * qx},${-y * qy}`).join(" ");
    const [ga, gb] = s.garus;
    const svg = `<svg width="220" height="230" viewBox="-110 -110 220 230"><line x1="-105" y1="0" x2="105" y2="0" stroke="#bbb"/><line x1="0" y1="-105" x2="0" y2="105" stroke="#bbb"/>` +
      `<polygon points="${pts}" fill="rgba(31,119,180,0.3)" stroke="#1f77b4"/>` +
      `<polygon points="${ga * qx},0 0,${-gb * qy} ${-ga * qx},0 0,${gb * qy}" fill="rgba(255,127,14,0.5)" stroke="#ff7f0e"/>` +
      `<text x="100" y="-4" text-anchor="end">${s.dofs[0]}</text><text x="4" y="-100">${s.dofs[1]}</text>` +
      `<text x="0" y="118" text-anchor="middle" font-size="11">${s.subsystem}: ${s.dofs[0]} ±${fmt(mx / 1.1, 0)}, ${s.dofs[1]} ±${fmt(my / 1.1, 0)}</text></svg>`;
    const d = el("div", {class: "slice"}); d.innerHTML = svg; box.appendChild(d);
  }
}

// ---------------------------------------------------------------- set-up
async function readSetup() {
  $("setup-note").textContent = "reading the autopilot…";
  const r = await apiJson("api/setup");
  $("setup-table").textContent = r.table || r.error || "";
  $("setup-note").textContent = r.ok ? "everything matches" : (r.error || "something does not match (see the table)");
}
$("setup-refresh").addEventListener("click", readSetup);
$("setup-apply").addEventListener("click", async () => {
  if (!confirm("Change the autopilot's parameters (setup-autopilot --apply)? The vehicle must be disarmed.")) return;
  $("setup-note").textContent = "applying…";
  const r = await apiJson("api/setup/apply", {method: "POST", body: JSON.stringify({confirm: true})});
  $("setup-table").textContent = r.table || $("setup-table").textContent;
  $("setup-note").textContent = r.error ? "refused: " + r.error : (r.ok ? "applied: everything matches" : "applied; something still does not match");
});

// ---------------------------------------------------------------- thruster test
function expectation() {
  const v = info.vehicle, i = Number($("test-thruster").value) - 1, t = v.thrusters[i];
  const sign = Number($("test-percent").value) >= 0 ? 1 : -1;
  const [x, y, z] = t.d_b.map((q) => q * sign);
  const words = [];
  if (Math.abs(x) > 0.3) words.push(x > 0 ? "forward" : "backward");
  if (Math.abs(y) > 0.3) words.push(y > 0 ? "to starboard" : "to port");
  if (Math.abs(z) > 0.3) words.push(z > 0 ? "down" : "up");
  const r = t.r_b_m, m = [r[1] * z - r[2] * y, r[2] * x - r[0] * z, r[0] * y - r[1] * x];
  if (Math.abs(m[2]) > 0.02) words.push(m[2] > 0 ? "nose turning to starboard" : "nose turning to port");
  $("test-expect").textContent = `Thruster ${t.number} (${t.name}, output ${t.channel}${t.reversed ? ", reversed" : ""}) should push the vehicle ${words.join(", ")}. ` +
    `If it pushes the other way, its propeller or direction is wrong (flip MOT${t.number}_DIR below); if another thruster turns, the outputs are swapped.`;
  $("test-flip").textContent = `Flip MOT${t.number}_DIR`;
  $("test-flip").dataset.name = `MOT${t.number}_DIR`;
}
$("test-flip").addEventListener("click", async () => {
  const name = $("test-flip").dataset.name;
  const values = (await apiJson("api/params")).values || {};
  const now = values[name] === undefined ? 1 : values[name];
  if (!confirm(`Set ${name} from ${num(now)} to ${num(-now)}? The thruster then pushes the other way for the same command.`)) return;
  const r = await apiJson("api/params", {method: "POST", body: JSON.stringify({name, value: -now})});
  $("test-result").textContent = r.ok ? `${name} is now ${num(r.value)} (the daemon confirmed it)` : "refused: " + (r.reason || r.error);
  $("test-result").className = "note " + (r.ok ? "good" : "bad");
});
$("test-thruster").addEventListener("change", expectation);
$("test-percent").addEventListener("input", expectation);
$("test-run").addEventListener("click", async () => {
  const n = Number($("test-thruster").value);
  if (!confirm(`Run thruster ${n} at ${$("test-percent").value} % for ${$("test-duration").value} s? Keep hands clear.`)) return;
  const r = await apiJson("api/motor-test", {method: "POST", body: JSON.stringify({
    thruster: n, percent: Number($("test-percent").value), duration_s: Number($("test-duration").value), confirm: true})});
  $("test-result").textContent = r.ok ? (r.text || "running") : "refused: " + (r.text || r.error);
  $("test-result").className = "note " + (r.ok ? "good" : "bad");
});

// ---------------------------------------------------------------- dives
async function loadDives() {
  const r = await apiJson("api/dives");
  const rows = (r.dives || []).map((d) => `<tr><td style="text-align:left">${d.name}</td><td>${(d.bytes / 1024).toFixed(1)} KiB</td>` +
    `<td><button data-plot="${d.name}">Plot</button></td><td><a class="dive-download" download="${d.name}" href="api/dives/${d.name}${token ? "?token=" + encodeURIComponent(token) : ""}">CSV</a></td>` +
    `<td>${d.tlog ? `<a class="dive-tlog" download="${d.tlog}" href="api/dives/${d.tlog}${token ? "?token=" + encodeURIComponent(token) : ""}">MAVLink log (.tlog)</a>` : ""}</td></tr>`);
  $("dives").innerHTML = "<tr><th>dive</th><th>size</th><th></th><th></th><th></th></tr>" + (rows.join("") || "<tr><td colspan=4>no dive recorded yet</td></tr>");
}
$("dives-refresh").addEventListener("click", loadDives);
$("dives").addEventListener("click", async (ev) => {
  const name = ev.target.dataset.plot; if (!name) return;
  const text = await (await api("api/dives/" + name)).text();
  const lines = text.trim().split("\n").filter((l) => !l.startsWith("#"));
  const head = lines[0].split(","), rows = lines.slice(1).map((l) => l.split(",").map(Number));
  const ti = head.indexOf("t_s"), cols = head.map((h, i) => h.startsWith("thrust_") ? i : -1).filter((i) => i >= 0);
  const c = $("dive-plot").getContext("2d"), W = 900, H = 220; c.clearRect(0, 0, W, H); c.strokeRect(0, 0, W, H);
  if (rows.length < 2) return;
  const tmax = rows[rows.length - 1][ti] || 1;
  let lo = Infinity, hi = -Infinity; for (const r of rows) for (const i of cols) { lo = Math.min(lo, r[i]); hi = Math.max(hi, r[i]); }
  if (hi - lo < 1) { hi += 0.5; lo -= 0.5; }
  cols.forEach((i, k) => { c.strokeStyle = COLORS[k]; c.beginPath();
    rows.forEach((r, j) => { const x = r[ti] / tmax * W, y = H - (r[i] - lo) / (hi - lo) * H; if (j) c.lineTo(x, y); else c.moveTo(x, y); }); c.stroke(); });
  c.fillStyle = "#333"; c.fillText(`${name}: thrusts (N) over ${tmax.toFixed(1)} s`, 6, 12);
});

// ---------------------------------------------------------------- start
(async () => {
  info = await apiJson("api/info");
  if (info.httpStatus !== 200) { document.body.insertAdjacentHTML("afterbegin", `<p class="bad">${esc(info.error)}</p>`); return; }
  $("title").textContent = "rov-thrust-allocator — " + info.vehicle.name;
  drawVehicle(info.vehicle);
  $("test-max").textContent = info.motor_test_max_s;
  $("test-thruster").innerHTML = info.vehicle.thrusters.map((t) => `<option value="${t.number}">${t.number} ${t.name}</option>`).join("");
  expectation();
  if (!info.actions.motor_test) { $("test-run").disabled = true; $("test-result").textContent = "the thruster test is turned off for this page"; }
  if (!info.actions.apply) $("setup-apply").disabled = true;
  if (!info.setup) $("setup-refresh").disabled = true;
  connect(); pollStatus();
})();
