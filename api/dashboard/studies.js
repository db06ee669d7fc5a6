// hushtune dashboard: the Studies view (list, one study's convergence, decomposition, gains, trial
// table, parallel coordinates and importances, live events). The study page's own charts are drawn
// by chart.js (no wait for plotly.js); only the parallel coordinates load plotly, when scrolled to.
import {
  $, emptyPlot, API, COUNT_TERM, api, costAxis, download, duration, fmt, fmtCount,
  registerView, replaceRoute, row, setRoute, showAuth, showError, state, text, xTitleOf,
} from "./core.js";
import { studyNote } from "./notes.js";
import { drawScenarios } from "./scenarios.js";
import { barChart, xyChart } from "./chart.js";
import { LOOPS, gainUnit } from "./gains.js";
import { initInsights, showInsights } from "./insights.js";
import { applyTableParams, initTrialTable, load as loadTrialTable, resetTrialTable, tableParams } from "./trials.js";

// Which study transitions make sense from which status (the API answers 409 to the others).
const ACTIONS = {
  pause: ["queued", "running"], resume: ["paused"], cancel: ["queued", "running", "paused"],
};
// ---------------------------------------------------------------- studies list
export async function refreshStudies() {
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
export function missionLabel(m) {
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
  studyNote(s);
}

// `params`: the trial table's settings from a URL (else a new study's table starts fresh).
export async function openStudy(id, route = true, params = null) {
  const other = state.study !== id;
  if (params) applyTableParams(params);
  state.study = id; state.studyStatus = null;
  if (route) setRoute(studyRoute());
  $("#study-detail").hidden = false;
  // The header and both charts load in parallel, both charts from one /best answer; the trial
  // table then (its page would only compete with the first chart for the server).
  const best = api(`/studies/${id}/best`);
  best.catch(() => {});  // each chart handles a failure its own way
  await Promise.all([
    api(`/studies/${id}`).then((s) => { showStudyHeader(s); drawScenarios(s); }).catch((err) => showError(err.message)),
    drawConvergence(best), drawBest(best),
  ]);
  if (state.study !== id) return;
  await (other && !params ? resetTrialTable() : loadTrialTable());
  showInsights(true);  // the insights below draw once the study's own charts are up (and in view)
  followEvents(id);
}

// The best-so-far curve (server-downsampled) over every complete trial's cost (server-downsampled
// past a few thousand trials), in either x; both start at 0 with the study's baseline (its warm
// start flown once), so the two views tell the same story from the same point.
async function drawConvergence(bestAnswer) {
  const id = state.study, x = $("#conv-x").value, ticket = ++state.drawn.convergence;
  try {
    const [c, tc, best] = await Promise.all([
      api(`/studies/${id}/convergence?x=${x}&points=400`),
      api(`/studies/${id}/trial-costs?points=4000`),
      (bestAnswer || api(`/studies/${id}/best`)).catch(() => null),
    ]);
    if (ticket !== state.drawn.convergence || id !== state.study) return;
    const xs = x === "evaluations" ? tc.number.map((n) => n + 1) : tc.elapsed_s.map((e) => e ?? 0);
    const unit = x === "evaluations" ? "evaluation" : "active s";
    // Aborted flights (a penalty cost) get a marker of their own; the rest are grey dots.
    const reasons = tc.abort_reason || [];
    const flown = { x: [], y: [], n: [] }, aborted = { x: [], y: [], n: [], why: [] };
    tc.cost.forEach((cost, i) => {
      const to = reasons[i] ? aborted : flown;
      to.x.push(xs[i]); to.y.push(cost); to.n.push(tc.number[i]);
      if (reasons[i]) to.why.push(reasons[i]);
    });
    const note = tc.downsampled ? ` (${tc.cost.length} of ${tc.count}: cheapest and costliest of each run)` : "";
    const traces = [];
    if (flown.x.length) {
      traces.push({ name: `each trial${note}`, mode: "markers", x: flown.x, y: flown.y, customdata: flown.n,
        color: "rgba(120,130,150,0.45)", size: 4, hover: (i) => `trial ${flown.n[i]} · ${unit} ${fmt(flown.x[i], 1)} · cost ${fmt(flown.y[i])}` });
    }
    if (aborted.x.length) {
      traces.push({ name: "aborted flight (penalty cost)", mode: "markers", symbol: "x", size: 7, x: aborted.x, y: aborted.y, customdata: aborted.n,
        color: "#d62728", hover: (i) => `trial ${aborted.n[i]} · aborted: ${aborted.why[i]} · cost ${fmt(aborted.y[i])}` });
    }
    const steps = c.points;
    traces.push({ name: "best so far", mode: "steps", x: steps.map((p) => p.x), y: steps.map((p) => p.best_cost),
      customdata: steps.map((p) => p.trial_number), color: "#1f5fbf", extendTo: Math.max(0, ...xs.slice(-1)),
      hover: (i) => `best so far at ${unit} ${fmt(steps[i].x, 1)}: ${fmt(steps[i].best_cost)} (trial ${steps[i].trial_number})` });
    const baseCost = best && best.baseline_status === "evaluated" ? best.baseline_cost : null;
    if (baseCost !== null) {
      traces.push({ name: `baseline (${best.baseline === "warm_start" ? "warm start" : best.baseline})`, mode: "markers", symbol: "diamond",
        size: 11, x: [0], y: [baseCost], color: "#ff5a36", hover: () => `baseline: ${fmt(baseCost)}` });
    }
    const ys = [...tc.cost, ...steps.map((p) => p.best_cost), ...(baseCost !== null ? [baseCost] : [])];
    const xmax = Math.max(0, ...steps.map((p) => p.x), ...xs.slice(-1));
    const title = steps.length
      ? `Convergence · ${c.evaluations_done} evaluations, ${c.improvements} improvement${c.improvements === 1 ? "" : "s"}`
      : "Convergence · no finished trial yet";
    const axis = costAxis(ys, "cost (dimensionless, lower is better)");
    if (!axis.range) axis.range = [0, 1];
    axis.type = axis.type || "linear";
    axis.title = "cost (dimensionless, lower is better)";
    xyChart($("#plot-convergence"), {
      title, xTitle: xTitleOf(x), xRange: [0, xmax * 1.02 || 1], yAxis: axis, traces,
      onClick: (ti, i) => { const n = traces[ti].customdata && traces[ti].customdata[i]; if (typeof n === "number") showTrialGains(n); },
    });
    performance.mark("first-chart");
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

async function drawBest(bestAnswer) {
  const body = $("#best-table tbody"), id = state.study, ticket = ++state.drawn.best;
  try {
    const b = await (bestAnswer || api(`/studies/${id}/best`));
    state.bestShown = b.trial_number;
    if (ticket !== state.drawn.best || id !== state.study) return;
    body.replaceChildren();
    showGains(b.gains, `the best trial (${b.trial_number}, cost ${fmt(b.cost)})`, `study-${id}-best-gains.json`);
    $("#gains-best").hidden = true;
    const terms = b.terms.filter((t) => t.term !== "total");
    // The stored baseline (the study's warm start flown once); null until the scheduler evaluated it.
    const evaluated = b.baseline_status === "evaluated";
    const base = b.baseline === "warm_start" ? "warm start" : b.baseline;
    const series = [];
    if (evaluated) series.push({ name: `baseline (${base})`, values: terms.map((t) => t.baseline), color: "#9aa5b8" });
    // Horizontal bars keep the term names readable; the first term stays on top.
    series.push({ name: `best (trial ${b.trial_number})`, values: terms.map((t) => t.best), color: "#1f5fbf" });
    const title = evaluated ? `Cost decomposition · best ${fmt(b.cost)} vs ${base} ${fmt(b.baseline_cost)}`
      : `Cost decomposition · best ${fmt(b.cost)} (${b.baseline_note})`;
    barChart($("#plot-decomposition"), {
      title, xTitle: "weighted term of Eq. 17 (dimensionless)", labels: terms.map((t) => t.term), series,
      format: (v) => fmt(v),
    });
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
    const el = $("#plot-decomposition");
    // 404: no such trial yet; 409: the study has no complete trial yet (a new or all-failed study).
    const none = err.status === 404 || err.status === 409;
    emptyPlot(el, none ? "No complete trial yet: the cost decomposition of the best appears here with the first one." : "The cost decomposition could not be loaded.");
    body.replaceChildren();
    const td = text("td", none ? "no complete trial yet: the best and its gains appear with the first one" : err.message, "muted");
    td.colSpan = 4;
    body.append(row([td]));
    // Never leave another study's gains on show under this one's header.
    $("#gains-panel").hidden = true;
  }
}

// ---------------------------------------------------------------- gains of a trial
const gainsShown = { of: "", gains: null, file: "" };
function showGains(gains, of, file) {
  gainsShown.gains = gains; gainsShown.of = of; gainsShown.file = file;
  $("#gains-panel").hidden = false;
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
  download(gainsShown.file, gainsJson());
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
initTrialTable(showTrialGains, () => { if (!$("#view-studies").hidden && state.study) replaceRoute(studyRoute()); });
initInsights();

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
          // Evaluations the cache answered (identical gains, deterministic scenario) were not flown.
          const cached = ev.simulations != null ? ev.evaluations_done - ev.simulations : 0;
          const flown = cached > 0 ? ` (${ev.simulations} flown, ${cached} from the cache)` : "";
          $("#live").textContent = `${live}: ${ev.status} · ${ev.evaluations_done}/${ev.max_evaluations ?? "∞"} evaluations${flown} · ` +
            `${fmt(ev.evaluations_per_s)} eval/s${eta} · best ${fmt(ev.best_cost)}`;
          if (ev.status !== state.studyStatus) {
            api(`/studies/${id}`).then((s) => { showStudyHeader(s); drawScenarios(s); }).catch(() => {});
          }
          // Extend the curve with the latest trials now and then, not only when a new best arrives.
          if (name === "progress" && Date.now() - lastRedraw > 5000) { lastRedraw = Date.now(); drawConvergence(); }
        }
        // A study that had already finished when opened sends "end" at once: nothing new to draw.
        // The stream opens with the current best, already drawn: only a new best redraws.
        if ((name === "best" && ev.trial_number !== state.bestShown) || (name === "end" && !wasOver)) {
          drawConvergence(); drawBest(); loadTrialTable(); showInsights(true);
          if (name === "best") api(`/studies/${id}`).then(drawScenarios).catch(() => {});
        }
      }
    }
  } catch (err) { if (err.name !== "AbortError") $("#live").textContent = "live updates stopped (stream closed)"; }
}

// #/studies · #/studies/ID (= #/studies/ID/convergence) · #/studies/ID/wall-time, each with the
// trial table's settings as a query (?sort=-cost&show=aborted&offset=100...).
function studyRoute() {
  const q = tableParams().toString();
  return `#/studies/${state.study}/${$("#conv-x").value === "wall_time" ? "wall-time" : "convergence"}${q ? "?" + q : ""}`;
}
registerView("studies", {
  href: () => (state.study ? studyRoute() : "#/studies"),
  async route(parts, params) {
    if (!/^\d+$/.test(parts[0] || "")) return;
    const id = Number(parts[0]), x = parts[1] === "wall-time" ? "wall_time" : "evaluations";
    const xChanged = $("#conv-x").value !== x;
    $("#conv-x").value = x;
    if (state.study !== id) { await openStudy(id, false, params); return; }
    if (xChanged) drawConvergence();
    if (applyTableParams(params)) loadTrialTable();
  },
});
