// hushtune dashboard: plain JS over the REST API (/api/v1) with plotly.js from the plotly package.
// The API key lives in sessionStorage and goes out as `Authorization: Bearer`; event streams are
// read with fetch() because EventSource cannot send that header.
"use strict";

const API = "/api/v1";
const state = { key: sessionStorage.getItem("hushtune.key") || "", study: null, selected: new Set(), stream: null };

function $(sel) { return document.querySelector(sel); }
function fmt(v, digits = 2) {
  if (v === null || v === undefined) return "–";
  if (typeof v !== "number") return String(v);
  return Math.abs(v) >= 1e4 ? v.toExponential(2) : v.toFixed(digits);
}
function duration(s) {
  if (s === null || s === undefined) return "–";
  s = Math.round(s);
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  return h ? `${h}h${String(m).padStart(2, "0")}m` : m ? `${m}m${String(r).padStart(2, "0")}s` : `${r}s`;
}
function showError(msg) {
  const el = $("#error");
  el.textContent = msg; el.hidden = !msg;
}
function text(tag, value, cls) {
  const el = document.createElement(tag);
  el.textContent = value;
  if (cls) el.className = cls;
  return el;
}

async function api(path, options = {}) {
  const headers = Object.assign({ "Accept": "application/json" }, options.headers || {});
  if (state.key) headers["Authorization"] = "Bearer " + state.key;
  if (options.body && typeof options.body !== "string") {
    headers["Content-Type"] = "application/json";
    options.body = JSON.stringify(options.body);
  }
  const res = await fetch(API + path, Object.assign({}, options, { headers }));
  if (res.status === 204) return null;
  const data = await res.json().catch(() => ({}));
  if (!res.ok) {
    const err = data.error || {};
    throw new Error(`${res.status} ${err.code || ""}: ${err.message || res.statusText}`);
  }
  return data;
}

// ---------------------------------------------------------------- navigation and key
document.querySelectorAll("nav button").forEach((b) => b.addEventListener("click", () => {
  document.querySelectorAll("nav button").forEach((o) => o.classList.toggle("active", o === b));
  for (const v of ["studies", "compare", "replay"]) $("#view-" + v).hidden = v !== b.dataset.view;
  if (b.dataset.view === "replay") loadReplayChoices();
}));
$("#keyform").addEventListener("submit", (e) => {
  e.preventDefault();
  state.key = $("#apikey").value.trim();
  sessionStorage.setItem("hushtune.key", state.key);
  $("#apikey").value = "";
  $("#whoami").textContent = state.key ? "key " + state.key.slice(0, 13) + "…" : "";
  refreshStudies();
});
if (state.key) $("#whoami").textContent = "key " + state.key.slice(0, 13) + "…";

// ---------------------------------------------------------------- studies list
async function refreshStudies() {
  const status = $("#filter-status").value;
  try {
    const page = await api(`/studies?limit=100${status ? "&status=" + status : ""}`);
    showError("");
    const body = $("#studies tbody");
    body.replaceChildren();
    for (const s of page.data) {
      const p = s.progress;
      const tr = document.createElement("tr");
      const box = document.createElement("input");
      box.type = "checkbox"; box.checked = state.selected.has(s.id);
      box.addEventListener("click", (e) => {
        e.stopPropagation();
        if (box.checked) state.selected.add(s.id); else state.selected.delete(s.id);
      });
      const cb = document.createElement("td"); cb.append(box); tr.append(cb);
      tr.append(text("td", s.id), text("td", s.name), text("td", s.algorithm),
        text("td", s.status, "status-" + s.status));
      const bar = document.createElement("td");
      const outer = document.createElement("span"); outer.className = "bar";
      const inner = document.createElement("span"); inner.style.width = Math.round(100 * (p.fraction || 0)) + "%";
      outer.append(inner); bar.append(outer, text("span", ` ${p.evaluations_done}/${p.max_evaluations ?? "∞"}`, "muted"));
      tr.append(bar, text("td", fmt(p.best_cost)), text("td", fmt(p.evaluations_per_s)), text("td", duration(p.eta_seconds)));
      tr.addEventListener("click", () => openStudy(s.id));
      body.append(tr);
    }
  } catch (err) { showError(err.message); }
}
$("#filter-status").addEventListener("change", refreshStudies);
setInterval(() => { if (!$("#view-studies").hidden) refreshStudies(); }, 3000);

// ---------------------------------------------------------------- one study
async function openStudy(id) {
  state.study = id;
  $("#study-detail").hidden = false;
  try {
    const s = await api(`/studies/${id}`);
    $("#study-title").textContent = `Study ${s.id}: ${s.name} (${s.algorithm}, ${s.status})`;
  } catch (err) { showError(err.message); }
  await Promise.all([drawConvergence(), drawBest()]);
  followEvents(id);
}

async function drawConvergence() {
  const id = state.study, x = $("#conv-x").value;
  try {
    const c = await api(`/studies/${id}/convergence?x=${x}&points=400`);
    Plotly.react("plot-convergence", [{
      x: c.points.map((p) => p.x), y: c.points.map((p) => p.best_cost),
      mode: "lines+markers", line: { shape: "hv" }, name: "best so far",
      text: c.points.map((p) => "trial " + p.trial_number),
    }], {
      title: "Convergence", margin: { t: 40 },
      xaxis: { title: x === "evaluations" ? "evaluations" : "active wall time [s]" },
      yaxis: { title: "best cost", type: "log" },
    }, { responsive: true });
  } catch (err) { showError(err.message); }
}
$("#conv-x").addEventListener("change", drawConvergence);

async function drawBest() {
  const body = $("#best-table tbody");
  body.replaceChildren();
  try {
    const b = await api(`/studies/${state.study}/best`);
    const terms = b.terms.filter((t) => t.term !== "total");
    Plotly.react("plot-decomposition", [
      { type: "bar", name: "baseline (" + b.baseline + ")", x: terms.map((t) => t.term), y: terms.map((t) => t.baseline) },
      { type: "bar", name: "best (trial " + b.trial_number + ")", x: terms.map((t) => t.term), y: terms.map((t) => t.best) },
    ], { title: "Cost decomposition vs baseline", barmode: "group", margin: { t: 40, b: 110 } }, { responsive: true });
    for (const t of b.terms.concat(b.metrics)) {
      const tr = document.createElement("tr");
      const ch = t.change_pct === null ? "–" : (t.change_pct > 0 ? "+" : "") + t.change_pct.toFixed(1) + " %";
      tr.append(text("td", t.term), text("td", fmt(t.best)), text("td", fmt(t.baseline)),
        text("td", ch, t.change_pct > 0 ? "pos" : "neg"));
      body.append(tr);
    }
  } catch (err) {
    Plotly.purge("plot-decomposition");
    body.append(Object.assign(document.createElement("tr"), { textContent: err.message }));
  }
}

document.querySelectorAll("#study-detail [data-action]").forEach((b) => b.addEventListener("click", async () => {
  try { await api(`/studies/${state.study}/${b.dataset.action}`, { method: "POST" }); showError(""); openStudy(state.study); }
  catch (err) { showError(err.message); }
}));

// Server-Sent Events over fetch: parse "event:"/"data:" blocks as they arrive.
async function followEvents(id) {
  if (state.stream) state.stream.abort();
  const ctrl = new AbortController();
  state.stream = ctrl;
  const headers = state.key ? { Authorization: "Bearer " + state.key } : {};
  try {
    const res = await fetch(`${API}/studies/${id}/events`, { headers, signal: ctrl.signal });
    if (!res.ok) return;
    const reader = res.body.getReader();
    const decoder = new TextDecoder();
    let buf = "";
    for (;;) {
      const { value, done } = await reader.read();
      if (done) break;
      buf += decoder.decode(value, { stream: true });
      let cut;
      while ((cut = buf.indexOf("\n\n")) >= 0) {
        const block = buf.slice(0, cut); buf = buf.slice(cut + 2);
        let name = "message"; const data = [];
        for (const line of block.split("\n")) {
          if (line.startsWith("event:")) name = line.slice(6).trim();
          else if (line.startsWith("data:")) data.push(line.slice(5).trim());
        }
        if (!data.length || state.study !== id) continue;
        const ev = JSON.parse(data.join("\n"));
        if (name === "progress" || name === "end") {
          $("#live").textContent = `${ev.status} · ${ev.evaluations_done}/${ev.max_evaluations ?? "∞"} evaluations · ` +
            `${fmt(ev.evaluations_per_s)} eval/s · ETA ${duration(ev.eta_seconds)} · best ${fmt(ev.best_cost)}`;
        }
        if (name === "best" || name === "end") { drawConvergence(); drawBest(); }
      }
    }
  } catch (err) { if (err.name !== "AbortError") $("#live").textContent = "stream closed"; }
}

// ---------------------------------------------------------------- compare
$("#cmp-go").addEventListener("click", async () => {
  const x = $("#cmp-x").value;
  const traces = [];
  try {
    for (const id of state.selected) {
      const [s, c] = await Promise.all([api(`/studies/${id}`), api(`/studies/${id}/convergence?x=${x}&points=400`)]);
      traces.push({ x: c.points.map((p) => p.x), y: c.points.map((p) => p.best_cost), mode: "lines",
        line: { shape: "hv" }, name: `${s.id} ${s.name} (${s.algorithm})` });
    }
    Plotly.react("plot-compare", traces, {
      title: "Best cost", xaxis: { title: x === "evaluations" ? "evaluations" : "active wall time [s]" },
      yaxis: { title: "best cost", type: "log" },
    }, { responsive: true });
    showError(traces.length ? "" : "tick one or more studies in the Studies list first");
  } catch (err) { showError(err.message); }
});

// ---------------------------------------------------------------- replay a controller
async function loadReplayChoices() {
  try {
    const [ctrls, missions] = await Promise.all([api("/controllers?limit=200"), api("/missions?limit=200")]);
    const cs = $("#rp-controller"); cs.replaceChildren();
    for (const c of ctrls.data) cs.append(new Option(`${c.name}${c.cost !== null ? " (cost " + fmt(c.cost) + ")" : ""}`, c.id));
    const ms = $("#rp-mission"); ms.replaceChildren();
    for (const m of missions.data) ms.append(new Option(m.name, m.name));
    ms.value = "unseen_test";
  } catch (err) { showError(err.message); }
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

$("#rp-go").addEventListener("click", async () => {
  const status = $("#rp-status");
  try {
    let ev = await api(`/controllers/${$("#rp-controller").value}/evaluations`, {
      method: "POST", body: { mission: $("#rp-mission").value, turbulence: { enabled: $("#rp-turb").checked } },
    });
    while (ev.status === "queued" || ev.status === "running") {
      status.textContent = `evaluation ${ev.id}: ${ev.status}…`;
      await sleep(1000);
      ev = await api(`/evaluations/${ev.id}`);
    }
    if (ev.status !== "complete") { status.textContent = `evaluation ${ev.id} failed: ${ev.error}`; return; }
    status.textContent = `evaluation ${ev.id}: cost ${fmt(ev.cost)}`;
    const ind = $("#rp-indicators tbody"); ind.replaceChildren();
    for (const [k, v] of Object.entries(ev.indicators)) {
      const tr = document.createElement("tr"); tr.append(text("td", k), text("td", fmt(v))); ind.append(tr);
    }
    const tr = await api(`/evaluations/${ev.id}/trace?points=1500`);
    const col = (a, i) => a.map((r) => r[i]);
    Plotly.react("plot-trajectory", [
      { type: "scatter3d", mode: "lines", name: "flight", x: col(tr.position, 0), y: col(tr.position, 1), z: col(tr.position, 2) },
      { type: "scatter3d", mode: "markers", name: "waypoints", x: col(tr.waypoints, 0), y: col(tr.waypoints, 1),
        z: col(tr.waypoints, 2), marker: { size: 4 } },
    ], { title: "Trajectory", margin: { t: 40, l: 0, r: 0, b: 0 } }, { responsive: true });
    const deg = (a, i) => a.map((r) => (r[i] * 180) / Math.PI);
    Plotly.react("plot-attitude", ["roll", "pitch", "yaw"].map((n, i) => ({ x: tr.t, y: deg(tr.euler, i), name: n, mode: "lines" })),
      { title: "Attitude [deg]", xaxis: { title: "t [s]" }, margin: { t: 40 } }, { responsive: true });
    Plotly.react("plot-power", [{ x: tr.t, y: tr.power, mode: "lines", name: "power" }],
      { title: "Power [W]", xaxis: { title: "t [s]" }, margin: { t: 40 } }, { responsive: true });
    Plotly.react("plot-swl", [{ x: tr.t, y: tr.swl_db, mode: "lines", name: "SWL" }],
      { title: "Source SWL [dB]", xaxis: { title: "t [s]" }, margin: { t: 40 } }, { responsive: true });
    try {
      const nm = await api(`/evaluations/${ev.id}/noise-map`);
      Plotly.react("plot-noisemap", [
        { type: "heatmap", x: nm.x, y: nm.y, z: nm.spl_avg_db, colorbar: { title: "dB" } },
        { x: col(tr.position, 0), y: col(tr.position, 1), mode: "lines", line: { color: "white" }, name: "ground track" },
      ], { title: `Ground noise map (mean SPL at receivers ${fmt(nm.mean_spl_receivers_db)} dB)`, margin: { t: 40 } },
      { responsive: true });
    } catch (err) { Plotly.purge("plot-noisemap"); status.textContent += ` · noise map: ${err.message}`; }
  } catch (err) { status.textContent = err.message; }
});

refreshStudies();
