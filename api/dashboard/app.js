// hushtune dashboard: plain JS over the REST API (/api/v1) with plotly.js from the plotly package.
// The API key lives in sessionStorage and goes out as `Authorization: Bearer`; event streams are
// read with fetch() because EventSource cannot send that header.
"use strict";

const API = "/api/v1";
const state = {
  key: sessionStorage.getItem("hushtune.key") || "", study: null, studyStatus: null, selected: new Set(),
  stream: null, drawn: { convergence: 0, best: 0, compare: 0 },
};
// Which study transitions make sense from which status (the API answers 409 to the others).
const ACTIONS = {
  pause: ["queued", "running"], resume: ["paused"], cancel: ["queued", "running", "paused"],
};
const PLOT_CONFIG = { responsive: true, displaylogo: false };
// plotly.js (4.8 MB) is a deferred script placed after this one, so the first API requests go out
// while the browser is still compiling it; drawing waits for it (deferred scripts have all run
// when DOMContentLoaded fires).
const plotlyReady = new Promise((resolve) => {
  if (window.Plotly) resolve();
  else window.addEventListener("DOMContentLoaded", () => resolve());
});
async function react(id, data, lay, config) { await plotlyReady; return Plotly.react(id, data, lay, config); }
function purge(id) { if (window.Plotly) Plotly.purge(id); }

function $(sel) { return document.querySelector(sel); }
function fmt(v, digits = 2) {
  if (v === null || v === undefined) return "–";
  if (typeof v !== "number") return String(v);
  return Math.abs(v) >= 1e4 ? v.toExponential(2) : v.toFixed(digits);
}
// Counts (evaluations, waypoints, steps) print as integers; everything else with fixed decimals.
function fmtCount(v) { return typeof v === "number" && Number.isInteger(v) ? String(v) : fmt(v); }
const COUNT_TERM = /^(n_|waypoints_reached$)|_steps$|_count$/;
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
function row(cells, cls) {
  const tr = document.createElement("tr");
  if (cls) tr.className = cls;
  for (const c of cells) tr.append(typeof c === "object" && c !== null ? c : text("td", c));
  return tr;
}
// plotly.js 3 takes titles only as {text}; a bare string is silently ignored.
// On a narrow screen a long title breaks at its " · " separators instead of running off the chart,
// and the legend goes to the bottom of the figure in a margin kept for it (a legend below the plot
// area in paper units would run over the next chart once it wraps to several rows).
function layout(title, xTitle, yTitle, extra = {}) {
  const narrow = window.innerWidth < 700, lines = narrow ? title.split(" · ").length : 1;
  const out = Object.assign({
    title: { text: narrow ? title.split(" · ").join("<br>") : title, x: 0.02, xanchor: "left", font: { size: narrow ? 13 : 15 } },
    margin: { t: 30 + 18 * lines, r: 16, b: 56, l: 64 },
    xaxis: { title: { text: xTitle }, automargin: true },
    yaxis: { title: { text: yTitle }, automargin: true },
    legend: { orientation: "h", x: 0, y: -0.2 },
    font: { family: "system-ui, sans-serif", size: 12 },
    paper_bgcolor: "#fff", plot_bgcolor: "#fff",
  }, extra);
  if (narrow && !out.scene) {
    out.legend = { orientation: "h", x: 0, xref: "container", y: 0, yref: "container", yanchor: "bottom", font: { size: 11 } };
    out.margin = Object.assign({}, out.margin, { b: 120, r: 12, l: 56 });
    out.height = 460;
  }
  return out;
}
// The y axis of a convergence plot: framed on all the data (best so far, every trial, the
// baseline), so no dot sits outside the frame; log once the data spans more than a decade, with
// ticks at 1, 2 and 5 of each decade labelled in full (plotly's own log ticks label the minor
// ones with a single digit: "5 4 3 2 1000 9 8").
function costAxis(values, title = "cost (lower is better)") {
  const v = values.filter((x) => typeof x === "number" && x > 0 && Number.isFinite(x));
  if (!v.length) return { title: { text: title }, automargin: true };
  let lo = v[0], hi = v[0];
  for (const x of v) { if (x < lo) lo = x; if (x > hi) hi = x; }
  if (hi / lo <= 10) {
    const pad = 0.06 * (hi - lo || hi);
    return { title: { text: title }, type: "linear", range: [Math.max(0, lo - pad), hi + pad], automargin: true };
  }
  const range = [Math.log10(lo) - 0.04, Math.log10(hi) + 0.04];
  const tickvals = [];
  for (let e = Math.floor(range[0]); e <= Math.ceil(range[1]); e++) {
    for (const m of [1, 2, 5]) {
      const t = m * 10 ** e;
      if (Math.log10(t) >= range[0] && Math.log10(t) <= range[1]) tickvals.push(t);
    }
  }
  const ticktext = tickvals.map((t) => (t >= 1e5 || t < 0.01 ? t.toExponential(0) : String(+t.toPrecision(3))));
  return { title: { text: title }, type: "log", range, tickvals, ticktext, automargin: true };
}
function xTitleOf(x) { return x === "evaluations" ? "evaluations" : "active wall time [s]"; }

class ApiError extends Error {
  constructor(status, code, message) { super(`${status} ${code}: ${message}`); this.status = status; }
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
    let msg = err.message || res.statusText;
    const scope = (options.method || "GET") === "GET" ? "read" : "read,write";
    if (res.status === 401) msg += ` — paste an API key with the ${scope.replace(",", " and ")} scope${scope === "read" ? "" : "s"} above (hushtune apikey create --name NAME --scopes ${scope})`;
    if (res.status === 403) msg += " — this needs a key with the write scope that owns the study (or an admin key)";
    throw new ApiError(res.status, err.code || "", msg);
  }
  return data;
}

// ---------------------------------------------------------------- navigation and key
// Every view has its own URL (hash routes), so it can be linked, bookmarked and reloaded:
//   #/studies · #/studies/ID (= #/studies/ID/convergence) · #/studies/ID/wall-time
//   #/compare · #/compare/1,2,3 (draws at once) · #/replay · #/replay/CONTROLLER_ID
function showView(view) {
  document.querySelectorAll("nav button").forEach((o) => o.classList.toggle("active", o.dataset.view === view));
  for (const v of ["studies", "compare", "replay"]) $("#view-" + v).hidden = v !== view;
  if (view === "compare") showCompareSelection();
  // Charts drawn while their view was hidden (or at another window size) take the width they
  // have now; plotly's own resize handler skips hidden plots.
  requestAnimationFrame(() => document.querySelectorAll(`#view-${view} .js-plotly-plot`).forEach((el) => {
    if (el.offsetParent !== null && window.Plotly) Plotly.Plots.resize(el);
  }));
}
function setRoute(hash) { if (location.hash !== hash) history.pushState(null, "", hash); }
function studyRoute() {
  return `#/studies/${state.study}/${$("#conv-x").value === "wall_time" ? "wall-time" : "convergence"}`;
}
async function applyRoute() {
  const parts = location.hash.replace(/^#\/?/, "").split("/").filter(Boolean);
  const view = ["studies", "compare", "replay"].includes(parts[0]) ? parts[0] : "studies";
  showView(view);
  if (view === "studies" && /^\d+$/.test(parts[1] || "")) {
    const id = Number(parts[1]), x = parts[2] === "wall-time" ? "wall_time" : "evaluations";
    const xChanged = $("#conv-x").value !== x;
    $("#conv-x").value = x;
    if (state.study !== id) await openStudy(id, false);
    else if (xChanged) drawConvergence();
  } else if (view === "compare" && parts[1]) {
    state.selected = new Set(parts[1].split(",").filter((v) => /^\d+$/.test(v)).map(Number));
    showCompareSelection();
    await compare();
  } else if (view === "replay") {
    await loadReplayChoices();
    if (/^\d+$/.test(parts[1] || "")) $("#rp-controller").value = parts[1];
  }
}
// hashchange also fires on Back/Forward over the entries setRoute pushed (their fragments differ).
window.addEventListener("hashchange", applyRoute);
document.querySelectorAll("nav button").forEach((b) => b.addEventListener("click", () => {
  const v = b.dataset.view;
  setRoute(v === "studies" && state.study ? studyRoute() : v === "compare" && state.selected.size
    ? `#/compare/${[...state.selected].sort((p, q) => p - q).join(",")}` : `#/${v}`);
  applyRoute();
}));

// How the page is authenticated, in words: with a pasted key, or anonymously on a public-read server.
function showAuth(anonymousOk) {
  const who = $("#whoami");
  if (state.key) {
    who.textContent = `using key ${state.key.slice(0, 13)}… (kept in this tab only)`;
    who.className = "auth ok";
  } else if (anonymousOk) {
    who.textContent = "public read: viewing without a key; paste a write key to pause, cancel or fly";
    who.className = "auth ok";
  } else {
    who.textContent = "no key: this server needs an API key with the read scope";
    who.className = "auth missing";
  }
  $("#forget").hidden = !state.key;
}
$("#keyform").addEventListener("submit", (e) => {
  e.preventDefault();
  state.key = $("#apikey").value.trim();
  sessionStorage.setItem("hushtune.key", state.key);
  $("#apikey").value = "";
  refreshStudies();
});
$("#forget").addEventListener("click", () => {
  state.key = "";
  sessionStorage.removeItem("hushtune.key");
  refreshStudies();
});

// ---------------------------------------------------------------- studies list
async function refreshStudies() {
  const status = $("#filter-status").value;
  try {
    const page = await api(`/studies?limit=100${status ? "&status=" + status : ""}`);
    showError("");
    showAuth(true);
    const body = $("#studies tbody");
    body.replaceChildren();
    if (!page.data.length) {
      const td = text("td", status ? `no ${status} studies` : "no studies yet: submit one with POST /api/v1/studies", "muted");
      td.colSpan = 9;
      body.append(row([td]));
    }
    for (const s of page.data) {
      const p = s.progress;
      const box = document.createElement("input");
      box.type = "checkbox"; box.checked = state.selected.has(s.id); box.title = "include in Compare";
      box.addEventListener("click", (e) => {
        e.stopPropagation();
        if (box.checked) state.selected.add(s.id); else state.selected.delete(s.id);
      });
      const cb = document.createElement("td"); cb.append(box);
      const bar = document.createElement("td");
      const outer = document.createElement("span"); outer.className = "bar";
      const inner = document.createElement("span"); inner.style.width = Math.round(100 * (p.fraction || 0)) + "%";
      outer.append(inner);
      bar.append(outer, text("span", ` ${p.evaluations_done}/${p.max_evaluations ?? "∞"}`, "muted"));
      const tr = row([cb, text("td", s.id, "num"), s.name, s.algorithm, text("td", s.status, "status status-" + s.status),
        bar, text("td", fmt(p.best_cost), "num"), text("td", fmt(p.evaluations_per_s), "num"),
        text("td", s.status === "running" ? duration(p.eta_seconds) : "–", "num")],
      s.id === state.study ? "selected" : "");
      tr.addEventListener("click", () => openStudy(s.id));
      body.append(tr);
    }
  } catch (err) {
    if (err.status === 401) {
      showAuth(false);
      $("#studies tbody").replaceChildren();
    }
    showError(err.message);
  }
}
$("#filter-status").addEventListener("change", refreshStudies);
setInterval(() => { if (!$("#view-studies").hidden) refreshStudies(); }, 3000);

// ---------------------------------------------------------------- one study
// A mission is a name, or (custom) a list of waypoints or {"waypoints": [...]}.
function missionLabel(m) {
  if (typeof m === "string") return m;
  const wps = Array.isArray(m) ? m : m && Array.isArray(m.waypoints) ? m.waypoints : null;
  return wps ? `custom (${wps.length} waypoint${wps.length === 1 ? "" : "s"})` : "custom";
}
function showStudyHeader(s) {
  state.studyStatus = s.status;
  $("#study-title").textContent = `Study ${s.id}: ${s.name}`;
  const st = $("#study-status");
  st.textContent = `${s.algorithm} · ${missionLabel(s.spec.mission)} · ${s.status}${s.stop_reason && s.stop_reason !== s.status ? " (" + s.stop_reason + ")" : ""}`;
  document.querySelectorAll("#study-detail [data-action]").forEach((b) => {
    b.disabled = !ACTIONS[b.dataset.action].includes(s.status);
  });
}

async function openStudy(id, route = true) {
  state.study = id; state.studyStatus = null;
  if (route) setRoute(studyRoute());
  $("#study-detail").hidden = false;
  // The header and both charts load in parallel (the first chart should not wait for the header).
  await Promise.all([
    api(`/studies/${id}`).then(showStudyHeader).catch((err) => showError(err.message)),
    drawConvergence(), drawBest(),
  ]);
  followEvents(id);
}

// The best-so-far curve (server-downsampled) over every complete trial's cost (server-downsampled
// past a few thousand trials), in either x; both start at 0 with the study's baseline (its warm
// start flown once), so the two views tell the same story from the same point.
async function drawConvergence() {
  const id = state.study, x = $("#conv-x").value, ticket = ++state.drawn.convergence;
  try {
    const [c, tc, best] = await Promise.all([
      api(`/studies/${id}/convergence?x=${x}&points=400`),
      api(`/studies/${id}/trial-costs?points=4000`),
      api(`/studies/${id}/best`).catch(() => null),
    ]);
    if (ticket !== state.drawn.convergence || id !== state.study) return;
    const traces = [];
    const tx = x === "evaluations" ? tc.number.map((n) => n + 1) : tc.elapsed_s.map((e) => e ?? 0);
    const note = tc.downsampled ? ` (${tc.cost.length} of ${tc.count}: cheapest and costliest of each run)` : "";
    traces.push({
      x: tx, y: tc.cost, mode: "markers", name: `each trial${note}`, type: "scatter",
      marker: { size: 4, color: "rgba(120,130,150,0.45)" }, customdata: tc.number,
      hovertemplate: "trial %{customdata}: %{y:.2f}<extra></extra>",
    });
    traces.push({
      x: c.points.map((p) => p.x), y: c.points.map((p) => p.best_cost),
      mode: "lines+markers", line: { shape: "hv", width: 2.5, color: "#1f5fbf" }, marker: { size: 6 }, name: "best so far",
      customdata: c.points.map((p) => p.trial_number), hovertemplate: "%{x}: %{y:.2f} (trial %{customdata})<extra></extra>",
    });
    const baseCost = best && best.baseline_status === "evaluated" ? best.baseline_cost : null;
    if (baseCost !== null) {
      traces.push({ x: [0], y: [baseCost], mode: "markers", name: `baseline (${best.baseline === "warm_start" ? "warm start" : best.baseline})`,
        marker: { size: 11, symbol: "diamond", color: "#ff5a36" }, hovertemplate: "baseline: %{y:.2f}<extra></extra>" });
    }
    const ys = [...tc.cost, ...traces[1].y, ...(baseCost !== null ? [baseCost] : [])];
    const xmax = Math.max(0, ...traces[1].x, ...tx.slice(-1));
    const title = c.points.length
      ? `Convergence · ${c.evaluations_done} evaluations, ${c.improvements} improvement${c.improvements === 1 ? "" : "s"}`
      : "Convergence · no finished trial yet";
    const el = await react("plot-convergence", traces, layout(title, xTitleOf(x), "cost (lower is better)", {
      yaxis: costAxis(ys), xaxis: { title: { text: xTitleOf(x) }, range: [0, xmax * 1.02 || 1], automargin: true },
    }), PLOT_CONFIG);
    if (el && el.on && !el.dataset.clicks) {
      el.dataset.clicks = "1";
      el.on("plotly_click", (d) => {
        const pt = d.points && d.points[0];
        if (pt && typeof pt.customdata === "number") showTrialGains(pt.customdata);
      });
    }
  } catch (err) { showError(err.message); }
}
$("#conv-x").addEventListener("change", () => { setRoute(studyRoute()); drawConvergence(); });

function changeCell(t, colour) {
  const pct = t.change_pct === null || t.change_pct === undefined ? null : Math.abs(t.change_pct) < 0.05 ? 0 : t.change_pct;
  const ch = pct === null ? "–" : (pct > 0 ? "+" : "") + pct.toFixed(1) + " %";
  // Cost terms: lower is better, so a fall is good news. Indicators have no single good direction.
  const cls = !colour || !pct ? "num" : pct < 0 ? "num good" : "num bad";
  return text("td", ch, cls);
}

async function drawBest() {
  const body = $("#best-table tbody"), id = state.study, ticket = ++state.drawn.best;
  try {
    const b = await api(`/studies/${id}/best`);
    if (ticket !== state.drawn.best || id !== state.study) return;
    body.replaceChildren();
    showGains(b.gains, `the best trial (${b.trial_number}, cost ${fmt(b.cost)})`, `study-${id}-best-gains.json`);
    $("#gains-best").hidden = true;
    const terms = b.terms.filter((t) => t.term !== "total");
    // The stored baseline (the study's warm start flown once); null until the scheduler evaluated it.
    const evaluated = b.baseline_status === "evaluated";
    const base = b.baseline === "warm_start" ? "warm start" : b.baseline;
    const traces = [];
    if (evaluated) {
      traces.push({ type: "bar", orientation: "h", name: `baseline (${base})`, y: terms.map((t) => t.term), x: terms.map((t) => t.baseline),
        marker: { color: "#9aa5b8" }, hovertemplate: "%{y}: %{x:.2f}<extra>baseline</extra>" });
    }
    // Horizontal bars keep the term names readable; the first term stays on top.
    traces.push({ type: "bar", orientation: "h", name: `best (trial ${b.trial_number})`, y: terms.map((t) => t.term), x: terms.map((t) => t.best),
      marker: { color: "#1f5fbf" }, hovertemplate: "%{y}: %{x:.2f}<extra>best</extra>" });
    const title = evaluated ? `Cost decomposition · best ${fmt(b.cost)} vs ${base} ${fmt(b.baseline_cost)}`
      : `Cost decomposition · best ${fmt(b.cost)} (${b.baseline_note})`;
    react("plot-decomposition", traces, layout(title, "cost term (lower is better)", "", {
      barmode: "group", yaxis: { autorange: "reversed", automargin: true },
    }), PLOT_CONFIG);
    const section = (label) => { const th = text("th", label); th.colSpan = 4; return row([th], "section"); };
    body.append(section("cost terms (lower is better)"));
    for (const t of b.terms) {
      body.append(row([t.term, text("td", fmt(t.best), "num"), text("td", fmt(t.baseline), "num"), changeCell(t, true)],
        t.term === "total" ? "total" : ""));
    }
    body.append(section("flight indicators"));
    for (const t of b.metrics) {
      const f = COUNT_TERM.test(t.term) ? fmtCount : fmt;
      body.append(row([t.term, text("td", f(t.best), "num"), text("td", f(t.baseline), "num"), changeCell(t, false)]));
    }
    $("#best-baseline").textContent = evaluated ? `baseline (${base})` : `baseline (${b.baseline_note})`;
  } catch (err) {
    if (ticket !== state.drawn.best) return;
    purge("plot-decomposition");
    body.replaceChildren();
    const td = text("td", err.status === 404 ? "no best trial yet" : err.message, "muted");
    td.colSpan = 4;
    body.append(row([td]));
  }
}

// ---------------------------------------------------------------- gains of a trial
// The 15 gains in vector order (hushtune.names.GAIN_NAMES), with the loop each belongs to and its
// unit, from what the loop maps (sim/assets/gains_and_bounds.json "loops"): Kp is output per
// error, Ki output per (error x s), Kd output per (error / s).
const LOOPS = {
  pos: ["position → horizontal velocity", "m", "m/s"], alt: ["altitude → vertical velocity", "m", "m/s"],
  att: ["roll/pitch attitude → body moments", "rad", "N·m"], hsp: ["horizontal speed → roll/pitch", "m/s", "rad"],
  vsp: ["vertical speed → thrust correction", "m/s", "N"],
};
function gainUnit(term, loop) {
  const [, i, o] = LOOPS[loop];
  const den = i.includes("/") ? `(${i})` : i;
  if (i === "m" && o === "m/s") return { kp: "1/s", ki: "1/s²", kd: "1 (dimensionless)" }[term];
  if (term === "kp") return `${o}/${den}`;
  if (term === "ki") return `${o}/(${i}·s)`;
  return `${o}·s/${den}`;
}
const gainsShown = { of: "", gains: null, file: "" };
function showGains(gains, of, file) {
  gainsShown.gains = gains; gainsShown.of = of; gainsShown.file = file;
  $("#gains-of").textContent = of;
  const body = $("#gains-table tbody"); body.replaceChildren();
  Object.entries(gains).forEach(([name, v], i) => {
    const [term, loop] = name.split("_");
    const nameCell = text("td", name, "mono");
    if (LOOPS[loop]) nameCell.title = LOOPS[loop][0];
    const tr = row([text("td", String(i + 1), "num"), nameCell, text("td", LOOPS[loop] ? LOOPS[loop][0] : loop, "loop"),
      text("td", Math.abs(v) >= 1e4 || (v !== 0 && Math.abs(v) < 1e-3) ? v.toExponential(4) : v.toPrecision(6), "num"),
      LOOPS[loop] ? gainUnit(term, loop) : ""]);
    body.append(tr);
  });
}
function gainsJson() { return JSON.stringify(gainsShown.gains, null, 2) + "\n"; }
$("#gains-copy").addEventListener("click", async () => {
  if (!gainsShown.gains) return;
  try {
    await navigator.clipboard.writeText(gainsJson());
  } catch {
    // No clipboard API (e.g. not a secure context): copy through a selected text area.
    const ta = document.createElement("textarea"); ta.value = gainsJson(); document.body.append(ta);
    ta.select(); document.execCommand("copy"); ta.remove();
  }
  $("#gains-msg").textContent = `copied the gains of ${gainsShown.of}: paste into a file for hushtune evaluate --gains FILE`;
});
$("#gains-download").addEventListener("click", () => {
  if (!gainsShown.gains) return;
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([gainsJson()], { type: "application/json" }));
  a.download = gainsShown.file; document.body.append(a); a.click(); a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
});
async function showTrialGains(number) {
  try {
    const page = await api(`/studies/${state.study}/trials?sort=number&offset=${number}&limit=1&fields=number,cost,gains`);
    const t = page.data[0];
    if (!t || t.number !== number || !t.gains) return;
    showGains(t.gains, `trial ${number} (cost ${fmt(t.cost)})`, `study-${state.study}-trial-${number}-gains.json`);
    $("#gains-best").hidden = false;
  } catch (err) { showError(err.message); }
}
$("#gains-best").addEventListener("click", () => drawBest());

document.querySelectorAll("#study-detail [data-action]").forEach((b) => b.addEventListener("click", async () => {
  if (b.dataset.action === "cancel" && !confirm(`Cancel study ${state.study}? A cancelled study cannot be resumed.`)) return;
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
    let buf = "", lastRedraw = Date.now();
    const wasOver = ["completed", "failed", "cancelled"].includes(state.studyStatus);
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
          const live = name === "end" ? "finished" : "live";
          // An ETA only means something while the study runs (a paused one is not getting closer).
          const eta = ev.status === "running" && ev.eta_seconds != null ? ` · ETA ${duration(ev.eta_seconds)}` : "";
          $("#live").textContent = `${live}: ${ev.status} · ${ev.evaluations_done}/${ev.max_evaluations ?? "∞"} evaluations · ` +
            `${fmt(ev.evaluations_per_s)} eval/s${eta} · best ${fmt(ev.best_cost)}`;
          if (ev.status !== state.studyStatus) api(`/studies/${id}`).then(showStudyHeader).catch(() => {});
          // Extend the curve with the latest trials now and then, not only when a new best arrives.
          if (name === "progress" && Date.now() - lastRedraw > 5000) { lastRedraw = Date.now(); drawConvergence(); }
        }
        // A study that had already finished when opened sends "end" at once: nothing new to draw.
        if (name === "best" || (name === "end" && !wasOver)) { drawConvergence(); drawBest(); }
      }
    }
  } catch (err) { if (err.name !== "AbortError") $("#live").textContent = "live updates stopped (stream closed)"; }
}

// ---------------------------------------------------------------- compare
function showCompareSelection() {
  $("#cmp-selection").textContent = state.selected.size
    ? `${state.selected.size} stud${state.selected.size === 1 ? "y" : "ies"} ticked: ${[...state.selected].sort((a, b) => a - b).join(", ")}`
    : "no study ticked yet";
}

$("#cmp-go").addEventListener("click", () => {
  if (state.selected.size) setRoute(`#/compare/${[...state.selected].sort((a, b) => a - b).join(",")}`);
  compare();
});
async function compare() {
  const x = $("#cmp-x").value, ticket = ++state.drawn.compare;
  const traces = [];
  const body = $("#cmp-table tbody");
  body.replaceChildren();
  try {
    const ids = [...state.selected].sort((a, b) => a - b);
    const rows = await Promise.all(ids.map((id) => Promise.all([api(`/studies/${id}`), api(`/studies/${id}/convergence?x=${x}&points=400`)])));
    if (ticket !== state.drawn.compare) return;  // a newer comparison was asked for meanwhile
    body.replaceChildren();
    const costs = [];
    for (const [s, c] of rows) {
      // Overlapping curves (same best found by several studies) stay visible: dashed, thicker first.
      const n = traces.length;
      traces.push({ x: c.points.map((p) => p.x), y: c.points.map((p) => p.best_cost), mode: "lines+markers",
        line: { shape: "hv", width: Math.max(1.5, 4 - n), dash: ["solid", "dash", "dot", "dashdot"][n % 4] },
        marker: { size: 5 }, name: `#${s.id} ${s.name} (${s.algorithm})` });
      costs.push(...c.points.map((p) => p.best_cost));
      const p = s.progress;
      body.append(row([`#${s.id} ${s.name}`, s.algorithm, text("td", s.status, "status status-" + s.status),
        text("td", fmt(p.best_cost), "num"), text("td", p.evaluations_done, "num"), text("td", duration(p.active_seconds), "num"),
        text("td", fmt(p.evaluations_per_s), "num"), text("td", c.improvements, "num")]));
    }
    react("plot-compare", traces, layout("Best cost so far", xTitleOf(x), "best cost (lower is better)", {
      yaxis: costAxis(costs, "best cost (lower is better)"),
      legend: { orientation: "v", x: 1.02, y: 1 },
    }), PLOT_CONFIG);
    $("#cmp-table").hidden = !traces.length;
    showError(traces.length ? "" : "tick one or more studies in the Studies list first");
  } catch (err) { showError(err.message); }
}

// ---------------------------------------------------------------- replay a controller
async function loadReplayChoices() {
  try {
    const [ctrls, missions] = await Promise.all([api("/controllers?limit=200"), api("/missions?limit=200")]);
    const cs = $("#rp-controller"), keep = cs.value; cs.replaceChildren();
    for (const c of ctrls.data) cs.append(new Option(`${c.name}${c.cost !== null ? " (cost " + fmt(c.cost) + ")" : ""}`, c.id));
    if (keep) cs.value = keep;
    const ms = $("#rp-mission"), keepM = ms.value; ms.replaceChildren();
    for (const m of missions.data) ms.append(new Option(m.name, m.name));
    ms.value = keepM || "unseen_test";
  } catch (err) { showError(err.message); }
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const INDICATORS = [
  ["mission_time_s", "mission time", "s"], ["mean_power_w", "mean power", "W"], ["mean_swl_db", "mean source SWL", "dB"],
  ["mean_spl_receivers_db", "mean SPL at receivers", "dB"], ["waypoints_reached", "waypoints reached", ""],
  ["n_waypoints", "waypoints", ""], ["final_distance_m", "final distance", "m"],
];
const NOISE_LAYERS = {
  spl_avg_db: "time-averaged SPL (Leq) [dB]", spl_avg_dba: "time-averaged SPL (Leq) [dB(A)]",
  spl_max_db: "maximum SPL [dB]", spl_max_dba: "maximum SPL [dB(A)]",
};
const replay = { ev: null, nm: null, track: null };

function drawIndicators(ev) {
  const ind = $("#rp-indicators tbody"); ind.replaceChildren();
  const known = new Set();
  for (const [k, label, unit] of INDICATORS) {
    if (!(k in ev.indicators)) continue;
    known.add(k);
    const v = ev.indicators[k];
    ind.append(row([label, text("td", (unit ? fmt(v) : fmtCount(v)) + (unit ? " " + unit : ""), "num")]));
  }
  for (const [k, v] of Object.entries(ev.indicators)) if (!known.has(k) && typeof v !== "object") ind.append(row([k, text("td", fmt(v), "num")]));
  const terms = $("#rp-terms tbody"); terms.replaceChildren();
  for (const [k, v] of Object.entries(ev.terms || {})) terms.append(row([k, text("td", fmt(v), "num")]));
  terms.append(row(["total", text("td", fmt(ev.cost), "num")], "total"));
  $("#rp-tables").hidden = false;
}

function drawNoiseMap() {
  const nm = replay.nm, layer = $("#rp-layer").value || "spl_avg_db";
  if (!nm) return;
  const z = nm[layer] || nm.spl_avg_db;
  const unit = layer.endsWith("dba") ? "dB(A)" : "dB";
  react("plot-noisemap", [
    { type: "heatmap", x: nm.x, y: nm.y, z, colorscale: "Viridis", colorbar: { title: { text: unit } },
      hovertemplate: "x %{x} m, y %{y} m: %{z:.1f} " + unit + "<extra></extra>" },
    { x: replay.track[0], y: replay.track[1], mode: "lines", line: { color: "#ff5a36", width: 2 }, name: "ground track" },
    { x: replay.track[2], y: replay.track[3], mode: "markers+text", text: replay.track[4], textposition: "top center",
      marker: { color: "#fff", size: 8, line: { color: "#000", width: 1 } }, name: "waypoints" },
  ], layout(`Ground noise: ${NOISE_LAYERS[layer]} · mean at receivers ${fmt(nm.mean_spl_receivers_db, 1)} dB`, "x [m]", "y [m]", {
    yaxis: { title: { text: "y [m]" }, scaleanchor: "x", scaleratio: 1, automargin: true, constrain: "domain" },
    xaxis: { title: { text: "x [m]" }, automargin: true, constrain: "domain" },
    annotations: [{ text: "blank cells: never heard", xref: "paper", yref: "paper", x: 1, y: -0.13, showarrow: false,
      xanchor: "right", font: { size: 11, color: "#6b7485" } }],
  }), PLOT_CONFIG);
}
$("#rp-layer").addEventListener("change", drawNoiseMap);

$("#rp-controller").addEventListener("change", () => setRoute(`#/replay/${$("#rp-controller").value}`));
$("#rp-go").addEventListener("click", async () => {
  const status = $("#rp-status");
  const go = $("#rp-go");
  go.disabled = true;
  status.className = "muted";
  const fail = (msg) => { status.textContent = msg; status.className = "error-inline"; };
  try {
    let ev = await api(`/controllers/${$("#rp-controller").value}/evaluations`, {
      method: "POST", body: { mission: $("#rp-mission").value, turbulence: { enabled: $("#rp-turb").checked },
                              physics: $("#rp-physics").value },
    });
    const t0 = Date.now();
    while (ev.status === "queued" || ev.status === "running") {
      status.textContent = `evaluation ${ev.id}: ${ev.status}… ${Math.round((Date.now() - t0) / 1000)} s`;
      await sleep(1000);
      ev = await api(`/evaluations/${ev.id}`);
    }
    if (ev.status !== "complete") { fail(`evaluation ${ev.id} failed: ${ev.error}`); return; }
    const abort = (ev.per_seed || []).map((p) => p.abort_reason).filter(Boolean);
    status.textContent = `evaluation ${ev.id} on ${ev.mission}: cost ${fmt(ev.cost)}${abort.length ? " · aborted: " + abort.join(", ") : ""}`;
    drawIndicators(ev);
    const tr = await api(`/evaluations/${ev.id}/trace?points=1500`);
    $("#rp-hint").hidden = true;
    $("#rp-plots").hidden = false;
    const col = (a, i) => a.map((r) => r[i]);
    const wpLabels = tr.waypoints.map((_, i) => String(i + 1));
    replay.track = [col(tr.position, 0), col(tr.position, 1), col(tr.waypoints, 0), col(tr.waypoints, 1), wpLabels];
    const axis = (t) => ({ title: { text: t }, backgroundcolor: "#f3f5f9", showbackground: true });
    react("plot-trajectory", [
      { type: "scatter3d", mode: "lines", name: "flight", x: col(tr.position, 0), y: col(tr.position, 1), z: col(tr.position, 2),
        line: { width: 4, color: tr.t, colorscale: "Blues", cmin: -0.3 * tr.t[tr.t.length - 1] } },
      { type: "scatter3d", mode: "markers+text", name: "waypoints", x: col(tr.waypoints, 0), y: col(tr.waypoints, 1),
        z: col(tr.waypoints, 2), text: wpLabels, marker: { size: 4, color: "#ff5a36" }, textfont: { size: 11 } },
    ], layout("Trajectory (darker = later; numbers: waypoint order)", "", "", {
      margin: { t: 40, l: 0, r: 0, b: 0 },
      scene: { aspectmode: "data", xaxis: axis("x [m]"), yaxis: axis("y [m]"), zaxis: axis("z [m]"),
        camera: { eye: { x: 1.5, y: -1.5, z: 0.9 } } },
    }), PLOT_CONFIG);
    const deg = (a, i) => a.map((r) => (r[i] * 180) / Math.PI);
    react("plot-attitude", ["roll", "pitch", "yaw"].map((n, i) => ({ x: tr.t, y: deg(tr.euler, i), name: n, mode: "lines", line: { width: 1.5 } })),
      layout("Attitude", "t [s]", "angle [deg]"), PLOT_CONFIG);
    const meanP = ev.indicators.mean_power_w;
    react("plot-power", [{ x: tr.t, y: tr.power, mode: "lines", name: "electrical power", line: { width: 1.5 } }],
      layout(`Power · mean ${fmt(meanP, 0)} W`, "t [s]", "power [W]", {
        shapes: meanP ? [{ type: "line", xref: "paper", x0: 0, x1: 1, y0: meanP, y1: meanP, line: { dash: "dash", color: "#888" } }] : [],
      }), PLOT_CONFIG);
    const meanSwl = ev.indicators.mean_swl_db, meanSpl = ev.indicators.mean_spl_receivers_db;
    react("plot-swl", [{ x: tr.t, y: tr.swl_db, mode: "lines", name: "source SWL", line: { width: 1.5 } }],
      layout(`Source sound power level · mean SWL ${fmt(meanSwl, 1)} dB · mean SPL at receivers ${fmt(meanSpl, 1)} dB`,
        "t [s]", "SWL [dB]", {
          shapes: meanSwl ? [{ type: "line", xref: "paper", x0: 0, x1: 1, y0: meanSwl, y1: meanSwl, line: { dash: "dash", color: "#888" } }] : [],
        }), PLOT_CONFIG);
    try {
      replay.nm = await api(`/evaluations/${ev.id}/noise-map`);
      drawNoiseMap();
    } catch (err) { replay.nm = null; purge("plot-noisemap"); status.textContent += ` · noise map: ${err.message}`; }
  } catch (err) { fail(err.message); }
  finally { go.disabled = false; }
});

refreshStudies();
applyRoute();
