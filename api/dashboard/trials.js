// hushtune dashboard: a study's trial table, sorted, filtered and paged on the server
// (GET /studies/ID/trials), exported whole (GET /studies/ID/trials/export) as CSV or JSON.
// A row click shows that trial's gains in the gains panel; aborted flights are flagged.
import { $, API, api, fmt, showError, state, text } from "./core.js";

// The terms of Eq. 17 as stored: weighted contributions, dimensionless (hushtune.names.TERM_NAMES).
const TERMS = [
  ["mission_time", "time"], ["final_distance", "final dist."], ["attitude_oscillation", "att. osc."],
  ["thrust_oscillation", "thrust osc."], ["completion", "compl."], ["overshoot", "oversh."],
  ["power", "power"], ["noise", "noise"], ["no_movement", "no move"],
];
const COLUMNS = [
  { key: "number", label: "#", num: true, title: "trial number (order asked)" },
  { key: "status", label: "status" },
  { key: "cost", label: "cost", num: true, title: "total cost of Eq. 17 (weighted sum of the terms, dimensionless; lower is better)" },
  ...TERMS.map(([key, label]) => ({ key, label, num: true, term: true, title: `${key}: weighted term of Eq. 17 (dimensionless)` })),
  { key: "abort_reason", label: "abort reason", title: "why the flight stopped early (it then carries a penalty cost)" },
  { key: "elapsed_s", label: "at [s]", num: true, title: "active study time when the trial finished [s]" },
  { key: "evaluation_s", label: "sim [s]", num: true, sortable: false, title: "wall time of the simulation itself [s]" },
];
const FIELDS = "number,status,cost,terms,abort_reason,error,elapsed_s,evaluation_s,cached_from";
// "Show" choices: a status and/or the aborted flag.
const SHOW = {
  "": {}, complete: { status: "complete" }, flown: { status: "complete", aborted: "false" },
  aborted: { aborted: "true" }, failed: { status: "failed" }, pending: { status: "pending" }, running: { status: "running" },
};
const table = { sort: "number", offset: 0, ticket: 0, onPick: null, onState: null, count: 0, timer: null };
const SORT_KEYS = new Set(COLUMNS.filter((c) => c.sortable !== false).flatMap((c) => [c.key, "-" + c.key]));
const DEFAULT_LIMIT = "50";

// The table's settings that differ from a fresh table, as URL parameters (so a filtered, sorted
// page can be linked, bookmarked and reloaded).
export function tableParams() {
  const q = new URLSearchParams();
  const put = (k, v, dflt = "") => { if (v !== dflt) q.set(k, v); };
  put("show", $("#tt-show").value);
  put("cost_min", $("#tt-cost-min").value.trim());
  put("cost_max", $("#tt-cost-max").value.trim());
  put("reason", $("#tt-reason").value.trim());
  put("sort", table.sort, "number");
  put("rows", $("#tt-limit").value, DEFAULT_LIMIT);
  put("offset", String(table.offset), "0");
  return q;
}

// Takes the settings of a URL (anything unknown or malformed falls back to the default); true if
// the table changed.
export function applyTableParams(q) {
  const before = tableParams().toString();
  const pick = (k, ok, dflt = "") => { const v = (q.get(k) || "").trim(); return v && ok(v) ? v : dflt; };
  const isNumber = (v) => Number.isFinite(Number(v));
  $("#tt-show").value = pick("show", (v) => v in SHOW);
  $("#tt-cost-min").value = pick("cost_min", isNumber);
  $("#tt-cost-max").value = pick("cost_max", isNumber);
  $("#tt-reason").value = pick("reason", (v) => v.length <= 200);
  table.sort = pick("sort", (v) => SORT_KEYS.has(v), "number");
  $("#tt-limit").value = pick("rows", (v) => [...$("#tt-limit").options].some((o) => o.value === v), DEFAULT_LIMIT);
  const limit = Number($("#tt-limit").value);
  table.offset = Number(pick("offset", (v) => /^\d+$/.test(v), "0"));
  table.offset -= table.offset % limit;
  return tableParams().toString() !== before;
}

function query() {
  const q = new URLSearchParams(SHOW[$("#tt-show").value] || {});
  const lo = $("#tt-cost-min").value.trim(), hi = $("#tt-cost-max").value.trim(), reason = $("#tt-reason").value.trim();
  if (lo) q.set("cost_min", lo);
  if (hi) q.set("cost_max", hi);
  if (reason) q.set("reason", reason);
  q.set("sort", table.sort);
  return q;
}

// The header is built once and updated in place (re-creating it under the pointer would swallow
// a click that started on the old one).
function header() {
  const head = $("#trials-table thead");
  if (!head.rows.length) {
    const tr = document.createElement("tr");
    for (const c of COLUMNS) {
      const th = text("th", c.label, c.num ? "num" : "");
      if (c.title) th.title = c.title;
      if (c.sortable !== false) {
        th.dataset.sort = c.key;
        th.classList.add("sortable");
        th.addEventListener("click", () => {
          table.sort = table.sort === c.key ? "-" + c.key : c.key;
          table.offset = 0;
          load();
        });
      }
      tr.append(th);
    }
    head.append(tr);
  }
  COLUMNS.forEach((c, i) => {
    if (c.sortable === false) return;
    const th = head.rows[0].cells[i];
    const dir = table.sort === c.key ? "ascending" : table.sort === "-" + c.key ? "descending" : "none";
    th.setAttribute("aria-sort", dir);
    th.textContent = c.label + (dir === "ascending" ? " ▲" : dir === "descending" ? " ▼" : "");
  });
}

function cell(c, t) {
  if (c.term) return text("td", fmt(t.terms ? t.terms[c.key] : null), "num");
  if (c.key === "abort_reason") {
    if (t.abort_reason) return text("td", "⚠ " + t.abort_reason, "abort");
    return text("td", t.status === "failed" && t.error ? "failed: " + t.error.slice(0, 60) : "–", t.status === "failed" ? "abort" : "muted");
  }
  if (c.key === "status") {
    const td = text("td", t.abort_reason ? "aborted" : t.status, "status status-" + (t.abort_reason ? "failed" : t.status));
    if (t.cached_from != null) {
      // A cache hit: the same gains were flown before in this deterministic scenario.
      td.append(text("span", " ↺ cached", "cached"));
      td.title = `not flown again: copied from the trial with id ${t.cached_from} (same gains, deterministic scenario)`;
    }
    return td;
  }
  if (c.key === "number") return text("td", String(t.number), "num");
  return text("td", fmt(t[c.key]), "num");
}

export async function load() {
  const id = state.study, ticket = ++table.ticket, limit = Number($("#tt-limit").value);
  header();
  if (!id) return;
  $("#tt-msg").textContent = "";
  const q = query();
  if (q.has("cost_min") && q.has("cost_max") && Number(q.get("cost_min")) > Number(q.get("cost_max"))) {
    $("#tt-msg").textContent = "cost ≤ must be at least cost ≥";
    return;
  }
  q.set("fields", FIELDS); q.set("limit", String(limit)); q.set("offset", String(table.offset));
  try {
    const page = await api(`/studies/${id}/trials?${q}`);
    if (ticket !== table.ticket || id !== state.study) return;
    table.count = page.count;
    const body = $("#trials-table tbody");
    body.replaceChildren();
    for (const t of page.data) {
      const tr = document.createElement("tr");
      tr.dataset.number = t.number;
      if (t.abort_reason) tr.className = "aborted";
      else if (t.status === "failed") tr.className = "failed";
      for (const c of COLUMNS) tr.append(cell(c, t));
      tr.title = `trial ${t.number}: click to show its gains`;
      tr.addEventListener("click", () => {
        body.querySelectorAll("tr.picked").forEach((r) => r.classList.remove("picked"));
        tr.classList.add("picked");
        if (table.onPick) table.onPick(t.number);
      });
      body.append(tr);
    }
    if (!page.data.length) {
      const filtered = [...tableParams().keys()].some((k) => !["sort", "rows", "offset"].includes(k));
      const td = text("td", page.count ? "past the last page" : filtered ? "no trial matches these filters" : "no trial yet", "muted");
      td.colSpan = COLUMNS.length;
      const tr = document.createElement("tr"); tr.append(td); body.append(tr);
    }
    const pages = Math.max(1, Math.ceil(page.count / limit)), at = Math.floor(table.offset / limit) + 1;
    $("#tt-page").textContent = page.count
      ? `rows ${(table.offset + 1).toLocaleString("en")}–${(table.offset + page.data.length).toLocaleString("en")} of ${page.count.toLocaleString("en")} · page ${at} of ${pages.toLocaleString("en")}`
      : "0 trials";
    $("#tt-goto").max = String(pages);
    $("#tt-goto").value = String(at);
    $("#tt-prev").disabled = table.offset === 0;
    $("#tt-next").disabled = page.next_offset === null || page.next_offset === undefined;
    if (table.onState) table.onState();
  } catch (err) {
    if (ticket !== table.ticket) return;
    // A bad filter (cost_max below cost_min, say) is the user's to fix: say so next to the filters.
    if (err.status === 422) $("#tt-msg").textContent = err.message.replace(/^422 \w+: /, "");
    else showError(err.message);
  }
}

function changed() {
  table.offset = 0;
  clearTimeout(table.timer);
  table.timer = setTimeout(load, 250);
}

// Download the whole filtered, sorted table (streamed by the server) under the key in this tab.
async function exportAs(format) {
  const q = query();
  q.set("format", format);
  const msg = $("#tt-msg");
  msg.textContent = `exporting ${table.count.toLocaleString("en")} trials as ${format.toUpperCase()}…`;
  try {
    const headers = state.key ? { Authorization: "Bearer " + state.key } : {};
    const res = await fetch(`${API}/studies/${state.study}/trials/export?${q}`, { headers });
    if (!res.ok) {
      const body = await res.json().catch(() => ({}));
      throw new Error((body.error && body.error.message) || res.statusText);
    }
    const blob = await res.blob();
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = `study-${state.study}-trials.${format}`;
    document.body.append(a); a.click(); a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
    msg.textContent = `exported ${table.count.toLocaleString("en")} trials (${(blob.size / 1e6).toFixed(2)} MB ${format.toUpperCase()})`;
  } catch (err) { msg.textContent = "export failed: " + err.message; }
}

// Called once: wires the controls; onPick(number) shows a trial's gains, onState() is told after
// each page is shown (the URL follows the table).
export function initTrialTable(onPick, onState) {
  table.onPick = onPick;
  table.onState = onState;
  $("#tt-show").addEventListener("change", changed);
  $("#tt-limit").addEventListener("change", changed);
  for (const id of ["#tt-cost-min", "#tt-cost-max", "#tt-reason"]) $(id).addEventListener("input", changed);
  $("#tt-prev").addEventListener("click", () => { table.offset = Math.max(0, table.offset - Number($("#tt-limit").value)); load(); });
  $("#tt-next").addEventListener("click", () => { table.offset += Number($("#tt-limit").value); load(); });
  $("#tt-goto").addEventListener("change", () => {
    const limit = Number($("#tt-limit").value), p = Math.max(1, Math.floor(Number($("#tt-goto").value) || 1));
    table.offset = (Math.min(p, Math.ceil(table.count / limit) || 1) - 1) * limit;
    load();
  });
  $("#tt-csv").addEventListener("click", () => exportAs("csv"));
  $("#tt-json").addEventListener("click", () => exportAs("json"));
}

// A new study: first page, sorted by number, filters kept.
export function resetTrialTable() {
  table.offset = 0;
  table.sort = "number";
  return load();
}
