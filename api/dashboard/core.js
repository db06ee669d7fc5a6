// hushtune dashboard, shared core: the REST client (/api/v1), formatting, chart layout and the
// hash router every view registers with. The API key lives in sessionStorage and goes out as
// `Authorization: Bearer`; event streams are read with fetch() because EventSource cannot send it.
export const API = "/api/v1";
export const state = {
  key: sessionStorage.getItem("hushtune.key") || "", study: null, studyStatus: null, selected: new Set(),
  stream: null, drawn: { convergence: 0, best: 0, compare: 0 },
};
export const PLOT_CONFIG = { responsive: true, displaylogo: false };
// plotly.js (4.8 MB, seconds to compile on a slow machine) is loaded on first use, not with the
// page: the study page draws its own charts without it (chart.js), and a view that needs plotly
// waits for it here. `plotlyReady` starts the load when awaited.
let plotlyLoad = null;
export function loadPlotly() {
  plotlyLoad = plotlyLoad || new Promise((resolve, reject) => {
    if (window.Plotly) { resolve(); return; }
    const s = document.createElement("script");
    s.src = "/dashboard/static/plotly.min.js";
    s.onload = () => resolve();
    s.onerror = () => { plotlyLoad = null; reject(new Error("could not load plotly.js from the server")); };
    document.head.append(s);
  });
  return plotlyLoad;
}
export const plotlyReady = { then: (ok, fail) => loadPlotly().then(ok, fail) };
export async function react(id, data, lay, config) {
  await loadPlotly();
  const el = typeof id === "string" ? document.getElementById(id) : id;
  el.classList.remove("empty");
  el.querySelectorAll(":scope > .plot-empty").forEach((n) => n.remove());
  return Plotly.react(el, data, lay, config);
}
export function purge(id) { if (window.Plotly) Plotly.purge(id); }
// A chart box with nothing to draw yet says so in words instead of standing empty.
export function emptyPlot(id, message) {
  const el = typeof id === "string" ? document.getElementById(id) : id;
  purge(el);
  el.replaceChildren(text("p", message, "muted plot-empty"));
  el.classList.add("empty");
  el.data = []; el._barSpec = null; el._spec = null;
}

export function $(sel) { return document.querySelector(sel); }
export function fmt(v, digits = 2) {
  if (v === null || v === undefined) return "–";
  if (typeof v !== "number") return String(v);
  return Math.abs(v) >= 1e4 ? v.toExponential(2) : v.toFixed(digits);
}
// Counts (evaluations, waypoints, steps) print as integers; everything else with fixed decimals.
export function fmtCount(v) { return typeof v === "number" && Number.isInteger(v) ? String(v) : fmt(v); }
export const COUNT_TERM = /^(n_|waypoints_reached$)|_steps$|_count$/;
export function duration(s) {
  if (s === null || s === undefined) return "–";
  s = Math.round(s);
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  return h ? `${h}h${String(m).padStart(2, "0")}m` : m ? `${m}m${String(r).padStart(2, "0")}s` : `${r}s`;
}
export function showError(msg) {
  const el = $("#error");
  el.textContent = msg; el.hidden = !msg;
}
export function text(tag, value, cls) {
  const el = document.createElement(tag);
  el.textContent = value;
  if (cls) el.className = cls;
  return el;
}
export function row(cells, cls) {
  const tr = document.createElement("tr");
  if (cls) tr.className = cls;
  for (const c of cells) tr.append(typeof c === "object" && c !== null ? c : text("td", c));
  return tr;
}
// plotly.js 3 takes titles only as {text}; a bare string is silently ignored.
// On a narrow screen a long title breaks at its " · " separators instead of running off the chart,
// and the legend goes to the bottom of the figure in a margin kept for it (a legend below the plot
// area in paper units would run over the next chart once it wraps to several rows).
export function layout(title, xTitle, yTitle, extra = {}) {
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
export function costAxis(values, title = "cost (lower is better)") {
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
export function xTitleOf(x) { return x === "evaluations" ? "evaluations" : "active wall time [s]"; }

export class ApiError extends Error {
  constructor(status, code, message, fields) {
    super(`${status} ${code}: ${message}`); this.status = status; this.fields = fields || [];  // fields: a 422's [{field, reason}]
  }
}

// An answer prefetch.js asked for before the modules ran (a GET under the same key), used once.
function takePrefetched(path, options) {
  const pre = window.hushtunePrefetch;
  if (!pre || (options.method && options.method !== "GET") || pre.key !== state.key || !pre.answers.has(path)) return null;
  const answer = pre.answers.get(path);
  pre.answers.delete(path);
  return answer;
}

export async function api(path, options = {}) {
  const headers = Object.assign({ "Accept": "application/json" }, options.headers || {});
  if (state.key) headers["Authorization"] = "Bearer " + state.key;
  if (options.body && typeof options.body !== "string") {
    headers["Content-Type"] = "application/json";
    options.body = JSON.stringify(options.body);
  }
  const res = await (takePrefetched(path, options) || fetch(API + path, Object.assign({}, options, { headers })));
  if (res.status === 204) return null;
  const data = await res.json().catch(() => ({}));
  if (!res.ok) {
    const err = data.error || {};
    let msg = err.message || res.statusText;
    const scope = (options.method || "GET") === "GET" ? "read" : "read,write";
    if (res.status === 401) msg += ` — paste an API key with the ${scope.replace(",", " and ")} scope${scope === "read" ? "" : "s"} above (hushtune apikey create --name NAME --scopes ${scope})`;
    if (res.status === 403) msg += " — this needs a key with the write scope that owns the study (or an admin key)";
    throw new ApiError(res.status, err.code || "", msg, err.fields);
  }
  return data;
}


// ---------------------------------------------------------------- views and their URLs
// Every view has its own URL (hash routes), so it can be linked, bookmarked and reloaded. A view
// module registers {route(parts), href()}: route draws the view for "#/NAME/parts...", href gives
// the URL the nav button goes to (the view's last state).
const views = new Map();
export function registerView(name, handlers) { views.set(name, handlers); }
export function showView(view) {
  document.querySelectorAll("nav button").forEach((o) => o.classList.toggle("active", o.dataset.view === view));
  for (const v of views.keys()) $("#view-" + v).hidden = v !== view;
  // Charts drawn while their view was hidden (or at another window size) take the width they
  // have now; plotly's own resize handler skips hidden plots.
  requestAnimationFrame(() => document.querySelectorAll(`#view-${view} .js-plotly-plot`).forEach((el) => {
    if (el.offsetParent !== null && window.Plotly) Plotly.Plots.resize(el);
  }));
}
export function setRoute(hash) { if (location.hash !== hash) history.pushState(null, "", hash); }
// The URL follows a view's settings (a table's sort, filters and page) without a history entry each.
export function replaceRoute(hash) { if (location.hash !== hash) history.replaceState(null, "", hash); }
// "#/NAME/part/part?key=value": route(parts, params) gets the parts after NAME and the query.
export async function applyRoute() {
  const [path, query = ""] = location.hash.replace(/^#\/?/, "").split("?");
  const parts = path.split("/").filter(Boolean);
  const view = views.has(parts[0]) ? parts[0] : "studies";
  showView(view);
  await views.get(view).route(parts.slice(1), new URLSearchParams(query));
}
export function navigate(view) {
  setRoute(views.get(view).href());
  return applyRoute();
}
// How the page is authenticated, in words: with a pasted key, or anonymously on a public-read server.
export function showAuth(anonymousOk) {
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
export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
// Offers `body` as a file download named `name` (exports, gains).
export function download(name, body, type = "application/json") {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([body], { type }));
  a.download = name; document.body.append(a); a.click(); a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}
// A study's progress as a bar and "done/budget" (evaluations), for tables of studies.
export function progressBar(p) {
  const td = document.createElement("td");
  const outer = document.createElement("span"); outer.className = "bar";
  const inner = document.createElement("span"); inner.style.width = Math.round(100 * (p.fraction || 0)) + "%";
  outer.append(inner);
  td.append(outer, text("span", ` ${p.evaluations_done}/${p.max_evaluations ?? "∞"}`, "muted"));
  return td;
}
