// hushtune dashboard: the Compare view (best-so-far curves of the ticked studies, and the empirical
// distribution function of their trial costs, as optuna-dashboard's EDF plot).
import {
  $, PLOT_CONFIG, api, costAxis, duration, fmt, layout, react, registerView, row, setRoute, showError, state, text, xTitleOf,
} from "./core.js";

// ---------------------------------------------------------------- compare
export function showCompareSelection() {
  $("#cmp-selection").textContent = state.selected.size
    ? `${state.selected.size} stud${state.selected.size === 1 ? "y" : "ies"} ticked: ${[...state.selected].sort((a, b) => a - b).join(", ")}`
    : "no study ticked yet";
}

$("#cmp-go").addEventListener("click", () => {
  if (state.selected.size) setRoute(`#/compare/${[...state.selected].sort((a, b) => a - b).join(",")}`);
  compare();
});
export async function compare() {
  const x = $("#cmp-x").value, ticket = ++state.drawn.compare;
  const traces = [];
  const body = $("#cmp-table tbody");
  body.replaceChildren();
  try {
    const ids = [...state.selected].sort((a, b) => a - b);
    const rows = await Promise.all(ids.map((id) => Promise.all([
      api(`/studies/${id}`), api(`/studies/${id}/convergence?x=${x}&points=400`), api(`/studies/${id}/trial-costs?points=${EDF_POINTS}`),
    ])));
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
    react("plot-compare", traces, layout("Best cost so far", xTitleOf(x), "best cost J (dimensionless; lower is better)", {
      yaxis: costAxis(costs, "best cost J (dimensionless; lower is better)"),
      legend: { orientation: "v", x: 1.02, y: 1 },
    }), PLOT_CONFIG);
    drawEdf(rows.map(([s, , tc]) => [s, tc]));
    $("#cmp-table").hidden = !traces.length;
    showError(traces.length ? "" : "tick one or more studies in the Studies list first");
  } catch (err) { showError(err.message); }
}

// ---------------------------------------------------------------- EDF
// The share of a study's complete trials whose cost is at most x: a curve further left (and higher)
// found good gains more often. Exact up to EDF_POINTS trials; past that the server keeps each run's
// cheapest and costliest trial, which the legend says. Log x once the costs span more than a decade.
const EDF_POINTS = 20000;
export function edf(costs) {
  const x = costs.filter((c) => typeof c === "number" && Number.isFinite(c)).sort((a, b) => a - b);
  return { x, y: x.map((_, i) => (i + 1) / x.length) };
}
function drawEdf(studies) {
  const traces = [], all = [];
  studies.forEach(([s, tc], n) => {
    const { x, y } = edf(tc.cost);
    all.push(...x);
    const note = tc.downsampled ? `, ${x.length} of ${tc.count} trials` : `, ${x.length} trials`;
    traces.push({ x, y, mode: "lines", line: { shape: "hv", width: Math.max(1.5, 3.5 - n), dash: ["solid", "dash", "dot", "dashdot"][n % 4] },
      name: `#${s.id} ${s.name} (${s.algorithm}${note})`, hovertemplate: "cost ≤ %{x:.2f}: %{y:.1%} of trials<extra></extra>" });
  });
  const xTitle = "trial cost J (Eq. 17, dimensionless; lower is better)";
  return react("plot-edf", traces, layout("Empirical distribution of trial costs (EDF) · left and high: good gains found often",
    xTitle, "fraction of trials with cost ≤ J [0-1]", {
      xaxis: costAxis(all, xTitle), yaxis: { title: { text: "fraction of trials with cost ≤ J [0-1]" }, range: [0, 1.02], automargin: true },
      legend: { orientation: "v", x: 1.02, y: 1 },
    }), PLOT_CONFIG);
}

// #/compare · #/compare/1,2,3 (draws at once)
const compareHref = () => (state.selected.size ? `#/compare/${[...state.selected].sort((p, q) => p - q).join(",")}` : "#/compare");
registerView("compare", {
  href: compareHref,
  async route(parts) {
    if (parts[0]) state.selected = new Set(parts[0].split(",").filter((v) => /^\d+$/.test(v)).map(Number));
    showCompareSelection();
    if (parts[0]) await compare();
  },
});
