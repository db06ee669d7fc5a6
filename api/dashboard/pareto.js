// hushtune dashboard: the Pareto view of a multi-objective study (#/pareto/ID): a 2-D scatter of its
// front for any two of its objectives (the knee marked, hover shows a point's objectives and Eq. 17
// cost), the hypervolume after each generation, and the knee (or a clicked point) saved as a controller.
import { $, PLOT_CONFIG, api, fmt, layout, react, registerView, row, setRoute, showError, state, text } from "./core.js";

let front = null;       // the last GET /studies/{id}/pareto
let picked = null;      // the trial number the Save button stores (the knee until a point is clicked)

function fill(select, names, index) {
  select.replaceChildren(...names.map((n, i) => { const o = text("option", n); o.value = String(i); return o; }));
  select.value = String(Math.min(index, names.length - 1));
}
function unit(name) {
  return name.endsWith("_s") ? " [s]" : name.endsWith("_j") ? " [J]" : name.endsWith("_db") ? " [dB]" : name.endsWith("_w") ? " [W]" : "";
}
function draw() {
  if (!front) return;
  const names = front.objectives.map((o) => o.name);
  const xi = Number($("#pf-x").value), yi = Number($("#pf-y").value);
  const [xn, yn] = [names[xi], names[yi]];
  const hover = (p) => names.map((n) => `${n} ${fmt(p.objectives[n], 4)}`).join("<br>") + `<br>Eq. 17 cost ${fmt(p.cost, 3)}`;
  const pts = front.points;
  const traces = [{
    x: pts.map((p) => p.objectives[xn]), y: pts.map((p) => p.objectives[yn]), mode: "markers", type: "scatter",
    name: `front (${front.count} trials)`, marker: { size: 7 }, customdata: pts.map((p) => p.trial_number),
    text: pts.map((p) => `trial ${p.trial_number}<br>` + hover(p)), hovertemplate: "%{text}<extra></extra>",
  }];
  if (front.knee) {
    traces.push({ x: [front.knee.objectives[xn]], y: [front.knee.objectives[yn]], mode: "markers", type: "scatter",
      name: `knee (trial ${front.knee.trial_number})`, marker: { size: 14, symbol: "star" },
      text: [`knee: trial ${front.knee.trial_number}<br>` + hover(front.knee)], hovertemplate: "%{text}<extra></extra>" });
  }
  const dir = (i) => (front.objectives[i].direction === "maximize" ? "higher is better" : "lower is better");
  react("plot-pareto", traces, layout(`Pareto front of study #${front.study_id} · ${xn} against ${yn}`,
    `${xn}${unit(xn)} (${dir(xi)})`, `${yn}${unit(yn)} (${dir(yi)})`), PLOT_CONFIG).then(() => {
    const el = document.getElementById("plot-pareto");
    if (el.removeAllListeners) el.removeAllListeners("plotly_click");
    el.on("plotly_click", (ev) => { const n = ev.points[0].customdata; if (n !== undefined) pick(n); });
  });
  const h = front.history;
  react("plot-hv", [{ x: h.map((q) => q.evaluations), y: h.map((q) => q.hypervolume), mode: "lines+markers", name: "hypervolume" }],
    layout("Hypervolume of the front after each generation", "evaluations", "hypervolume (objective units multiplied)"), PLOT_CONFIG);
}
function pick(number) {
  picked = number;
  $("#pf-save").textContent = `Save trial ${number} as a controller`;
  $("#pf-save").disabled = false;
}
async function load(id) {
  try {
    front = await api(`/studies/${id}/pareto?limit=5000&history_points=400`);
    const names = front.objectives.map((o) => o.name);
    fill($("#pf-x"), names, 0); fill($("#pf-y"), names, 1);
    const body = $("#pf-table tbody");
    body.replaceChildren(...front.points.map((p) => row([text("td", p.trial_number + (p.knee ? " (knee)" : "")),
      ...names.map((n) => text("td", fmt(p.objectives[n], 4), "num")), text("td", fmt(p.cost, 3), "num")])));
    $("#pf-head").replaceChildren(...["trial", ...names, "Eq. 17 cost"].map((n) => text("th", n)));
    $("#pf-summary").textContent = `${front.count} trials on the front after ${front.evaluations_told} evaluations; `
      + `hypervolume ${fmt(front.hypervolume, 4)}` + (front.knee ? `; knee: trial ${front.knee.trial_number}` : "");
    $("#pf-msg").textContent = "";
    if (front.knee) pick(front.knee.trial_number); else $("#pf-save").disabled = true;
    draw();
    showError("");
  } catch (err) { front = null; showError(err.message); }
}
$("#pf-x").addEventListener("change", draw);
$("#pf-y").addEventListener("change", draw);
$("#pf-go").addEventListener("click", () => {
  const id = $("#pf-study").value.trim();
  if (/^\d+$/.test(id)) { setRoute(`#/pareto/${id}`); load(id); }
});
$("#pf-save").addEventListener("click", async () => {
  if (!front || picked === null) return;
  try {
    const c = await api(`/studies/${front.study_id}/trials/${picked}/controller`, { method: "POST", body: {} });
    $("#pf-msg").textContent = `saved as controller ${c.id} "${c.name}"; replay it in "Replay a controller"`;
  } catch (err) { $("#pf-msg").textContent = err.message; }
});

// #/pareto · #/pareto/ID
registerView("pareto", {
  href: () => (front ? `#/pareto/${front.study_id}` : "#/pareto"),
  async route(parts) {
    if (parts[0] && /^\d+$/.test(parts[0])) { $("#pf-study").value = parts[0]; await load(parts[0]); }
  },
});
void state;
