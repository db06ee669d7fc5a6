// hushtune dashboard: the Campaigns view. The list of campaigns, and one campaign's studies with
// their progress and its tables: paper Tables 4-7 with the paper's numbers beside ours when
// `hushtune reproduce` made it (GET /campaigns/{id}/paper-tables: the rows that command prints),
// else Tables 4-5 of its live summary (GET /campaigns/{id}/summary).
import { $, api, fmt, progressBar, registerView, row, setRoute, showError, text } from "./core.js";

const cp = { id: null, timer: null };

function statusText(counts) {
  return Object.entries(counts).filter(([, n]) => n).map(([s, n]) => `${n} ${s}`).join(", ") || "–";
}
async function drawList() {
  try {
    const page = await api("/campaigns?limit=200");
    const body = $("#cp-table tbody"); body.replaceChildren();
    if (!page.data.length) {
      const td = text("td", "no campaigns yet: hushtune reproduce --quick makes one (or POST /api/v1/campaigns)", "muted");
      td.colSpan = 6; body.append(row([td]));
    }
    for (const c of page.data) {
      const tr = row([text("td", c.id, "num"), c.name, new Date(c.created_at).toLocaleString(), text("td", c.study_ids.length, "num"),
        statusText(c.status_counts), c.spec && c.spec.paper_tables ? "Tables 4-7 with the paper's" : c.spec && c.spec.reproduce ? "when finished" : "–"]);
      tr.className = "link";
      tr.addEventListener("click", () => { setRoute(`#/campaigns/${c.id}`); openCampaign(c.id); });
      body.append(tr);
    }
    showError("");
  } catch (err) { showError(err.message); }
}

// --------------------------------------------------------------- one campaign
// A captioned table; the caption sits above the table's scroll box, so a narrow screen reads it whole.
function table(caption, heads, rows, cls = "compact") {
  const t = document.createElement("table"); t.className = cls;
  const thead = document.createElement("thead");
  for (const h of heads) thead.append(row(h.map((c) => (typeof c === "object" ? c : text("th", c)))));
  const tbody = document.createElement("tbody");
  for (const r of rows) tbody.append(r);
  t.append(thead, tbody);
  const scroll = document.createElement("div"); scroll.className = "scroll"; scroll.append(t);
  const box = document.createElement("div"); box.className = "captioned";
  box.append(text("p", caption, "caption"), scroll);
  return box;
}
const num = (v, d = 1, cls = "num") => text("td", fmt(v, d), cls);
const pct = (v) => text("td", v === null || v === undefined ? "–" : `${v > 0 ? "+" : ""}${v.toFixed(1)} %`, "num");
const paperCell = (v, d = 1) => text("td", fmt(v, d), "num paper");
const th = (t, span, cls = "") => { const e = text("th", t, cls); if (span > 1) e.colSpan = span; return e; };

function paperTables(pt) {
  const t = pt.tables, out = [];
  const cases = t.cases;
  // Table 4: best training cost per algorithm and case, with the paper's, then the same gains on the unseen mission.
  const t4 = t.table4;
  const heads = [["algorithm", ...cases.map((c) => th(`case ${c}`, c === 3 ? 4 : 3))],
    ["", ...cases.flatMap((c) => ["ours", th("paper", 1, "paper"), "unseen", ...(c === 3 ? ["unseen, turbulent"] : [])].map((h) => (typeof h === "object" ? h : th(h, 1, "num"))))]];
  const line = (name, cellsOf) => row([name, ...cases.flatMap((c) => {
    const cell = cellsOf(c) || { unseen: {} };
    return [num(cell.ours), paperCell(cell.paper), num(cell.unseen.calm), ...(c === 3 ? [num(cell.unseen.turbulent)] : [])];
  })]);
  const rows4 = t4.rows.map((r) => line(r.algorithm, (c) => r.cases[String(c)]));
  if (Object.keys(t4.manual).length) rows4.push(line("manual gains", (c) => t4.manual[String(c)]));
  out.push(table(`Table 4 · best training cost J (training_composite; dimensionless, lower is better), the paper's beside ours; ` +
    `the same gains on unseen_test (seed 0) · paper: ${t4.source}`, heads, rows4));
  for (const n of t4.notes) out.push(text("p", "Note: " + n, "muted"));
  // Table 5: time per evaluation.
  const t5 = t.table5;
  out.push(table(`Table 5 · seconds per evaluation (active wall time / evaluations) and the overhead beyond simulating; the paper's ` +
    `per iteration with a ${t5.single_simulation_s} s simulation · paper: ${t5.source}`,
  [["algorithm", "case", th("evaluations", 1, "num"), th("failed", 1, "num"), th("s / evaluation", 1, "num"), th("simulating [s / evaluation]", 1, "num"),
    th("overhead [%]", 1, "num"), th("paper [s / iteration]", 1, "num paper"), th("paper overhead [%]", 1, "num paper")]],
  t5.rows.map((r) => row([r.algorithm, String(r.case), text("td", r.evaluations ?? "–", "num"), text("td", r.failed ?? "–", "num"),
    num(r.seconds_per_evaluation, 4), num(r.simulation_seconds_per_evaluation, 4), num(r.overhead_pct, 1), paperCell(r.paper_seconds_per_iteration, 2),
    paperCell(r.paper_overhead_pct, 1)]))));
  // Tables 6 and 7, per case: the best algorithm's gains against the manual ones on the unseen mission.
  t.table6.cases.forEach((c6, i) => {
    const c7 = t.table7.cases[i], best = c6.best_algorithm;
    const cond = c6.condition === "turbulent" ? "with turbulence (seed 0)" : "no turbulence";
    out.push(table(`Table 6 · case ${c6.case}: cost terms on ${c6.mission}, ${cond}: manual gains vs ${best} (the case's best); paper: GWO, case 3 · ${t.table6.source}`,
      [["cost term (dimensionless)", th("manual", 1, "num"), th(best, 1, "num"), th("change", 1, "num"), th("paper manual", 1, "num paper"),
        th("paper GWO", 1, "num paper"), th("paper change", 1, "num paper")]],
      c6.rows.map((r) => row([r.term, num(r.baseline, 2), num(r.optimized, 2), pct(r.change_pct), paperCell(r.paper_baseline, 2),
        paperCell(r.paper_optimized, 2), pct(r.paper_change_pct)], r.term === "total" ? "total" : ""))));
    const diff = (v, unit) => text("td", v === null || v === undefined ? "–" : unit === "dB" ? `${v > 0 ? "+" : ""}${v.toFixed(2)} dB` : `${v > 0 ? "+" : ""}${v.toFixed(1)} %`, "num");
    out.push(table(`Table 7 · case ${c7.case}: acoustic and energy indicators on ${c7.mission} (means over time), manual vs ${best} · ${t.table7.source}`,
      [["indicator", th("manual", 1, "num"), th(best, 1, "num"), th("change", 1, "num"), th("paper manual", 1, "num paper"),
        th("paper GWO", 1, "num paper"), th("paper change", 1, "num paper")]],
      c7.rows.map((r) => row([r.indicator, num(r.baseline, 2), num(r.optimized, 2), diff(r.change, r.unit), paperCell(r.paper_baseline, 2),
        paperCell(r.paper_optimized, 2), diff(r.paper_change, r.unit)]))));
  });
  const det = document.createElement("details");
  det.append(text("summary", "as hushtune reproduce prints them"));
  const pre = text("pre", pt.text, "mono"); pre.id = "cp-text";
  det.append(pre);
  out.push(det);
  return out;
}

// Tables 4-5 of the campaign's summary (any campaign; live while its studies run).
function summaryTables(sm) {
  const cell = (c, a) => sm.best_cost.find((r) => r.case === c && r.algorithm === a);
  const rows4 = sm.algorithms.map((a) => row([a, ...sm.cases.map((c) => { const r = cell(c, a); return num(r ? r.best_cost : null); })]));
  const rows5 = sm.timing.map((t) => row([t.algorithm, text("td", t.evaluations, "num"), num(t.seconds_per_evaluation, 4),
    num(t.simulation_seconds_per_evaluation, 4), num(t.overhead_seconds_per_evaluation, 4)]));
  return [
    table("Table 4 · best cost J per case and algorithm (dimensionless, lower is better; so far)", [["algorithm", ...sm.cases.map((c) => th(c, 1, "num"))]], rows4),
    table("Table 5 · seconds per evaluation (active wall time / evaluations)", [["algorithm", th("evaluations", 1, "num"), th("s / evaluation", 1, "num"),
      th("simulating [s / evaluation]", 1, "num"), th("overhead [s / evaluation]", 1, "num")]], rows5),
  ];
}

async function openCampaign(id) {
  cp.id = id;
  $("#cp-list").hidden = true; $("#cp-detail").hidden = false;
  try {
    const [c, studies, sm, pt] = await Promise.all([
      api(`/campaigns/${id}`), api(`/studies?campaign_id=${id}&limit=200`), api(`/campaigns/${id}/summary`),
      api(`/campaigns/${id}/paper-tables`).catch((err) => (err.status === 404 ? err : Promise.reject(err))),
    ]);
    if (cp.id !== id) return;
    $("#cp-title").textContent = `Campaign ${c.id}: ${c.name}`;
    $("#cp-sub").textContent = `${c.study_ids.length} studies · ${statusText(c.status_counts)}${c.description ? " · " + c.description : ""}`;
    const caseOf = new Map(sm.best_cost.map((r) => [r.study_id, r.case]));
    const body = $("#cp-studies tbody"); body.replaceChildren();
    for (const s of [...studies.data].sort((a, b) => a.id - b.id)) {
      const p = s.progress;
      const tr = row([text("td", s.id, "num"), caseOf.get(s.id) || "–", s.algorithm, text("td", s.status, "status status-" + s.status),
        progressBar(p), num(p.best_cost, 2), num(p.evaluations_per_s, 1)]);
      tr.className = "link"; tr.title = `open study ${s.id}`;
      tr.addEventListener("click", () => { location.hash = `#/studies/${s.id}`; });
      body.append(tr);
    }
    const box = $("#cp-tables"); box.replaceChildren();
    if (pt instanceof Error) {
      $("#cp-msg").textContent = pt.message.replace(/^404 [a-z_]*: /, "");
      box.append(...summaryTables(sm));
    } else {
      $("#cp-msg").textContent = `Tables 4-7 as hushtune reproduce stored them (${pt.config.algorithms.join(", ")}; cases ${pt.config.cases.join(", ")}); paper values in grey`;
      box.append(...paperTables(pt));
    }
    showError("");
    // Refresh while its studies run.
    clearTimeout(cp.timer);
    const running = (c.status_counts.running || 0) + (c.status_counts.queued || 0);
    if (running) cp.timer = setTimeout(() => { if (!$("#view-campaigns").hidden && cp.id === id) openCampaign(id); }, 3000);
  } catch (err) { showError(err.message); }
}
$("#cp-back").addEventListener("click", () => { cp.id = null; setRoute("#/campaigns"); showList(); });
function showList() { $("#cp-list").hidden = false; $("#cp-detail").hidden = true; return drawList(); }

// #/campaigns · #/campaigns/ID
registerView("campaigns", {
  href: () => (cp.id ? `#/campaigns/${cp.id}` : "#/campaigns"),
  async route(parts) {
    if (/^\d+$/.test(parts[0] || "")) await openCampaign(Number(parts[0]));
    else { cp.id = null; await showList(); }
  },
});
