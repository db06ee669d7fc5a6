// hushtune dashboard: what the trials say about the gains — parallel coordinates of the cheapest
// trials' 15 gains coloured by cost (plotly parcoords), and each gain's importance
// (GET /studies/ID/importances: first-order variance shares of the log cost, fANOVA's main
// effects on the stored trials). Both load when their section scrolls into view, so plotly.js is
// only fetched and compiled when someone looks at them.
import { $, PLOT_CONFIG, api, emptyPlot, fmt, react, showError, state } from "./core.js";
import { barChart } from "./chart.js";
import { GAIN_NAMES, gainLabel, LOOPS } from "./gains.js";

const shown = { study: null, ready: null, ticket: 0, visible: false };

const MIN_TRIALS = 32;  // the importances' 16 quantile bins need twice as many complete trials

// Returns the number of complete trials.
async function drawParcoords(id, onCount = null) {
  const n = Number($("#pc-n").value), ticket = ++shown.ticket;
  $("#pc-msg").textContent = "loading…";
  try {
    const page = await api(`/studies/${id}/trials?status=complete&sort=cost&limit=${n}&fields=number,cost,gains`);
    if (ticket !== shown.ticket || id !== state.study) return page.count;
    const rows = page.data.filter((t) => t.gains && typeof t.cost === "number");
    if (!rows.length) {
      $("#pc-msg").textContent = "";
      emptyPlot("plot-parcoords", "No complete trial yet: the gains of the cheapest trials appear here with the first one.");
      return 0;
    }
    if (onCount) onCount(page.count);  // before plotly.js is loaded and compiled for the chart
    const logc = rows.map((t) => Math.log10(Math.max(t.cost, 1e-12)));
    const dims = GAIN_NAMES.map((g) => {
      const values = rows.map((t) => t.gains[g]);
      return { label: gainLabel(g), values };
    });
    dims.push({ label: "cost [log10]", values: logc });
    const narrow = window.innerWidth < 700;
    const trace = {
      type: "parcoords", dimensions: dims, labelangle: -40,  // 16 labels with units fit side by side
      labelfont: { size: narrow ? 10 : 11 }, tickfont: { size: 9 },
      line: {
        color: logc, colorscale: "Viridis", reversescale: true, showscale: true,
        colorbar: { title: { text: "log10 cost", side: "right" }, thickness: 12 },
      },
    };
    await react("plot-parcoords", [trace], {
      title: { text: `Gains of the ${rows.length} cheapest of ${page.count.toLocaleString("en")} complete trials, coloured by cost`, x: 0.01, xanchor: "left", font: { size: 14 } },
      margin: { t: 150, l: 40, r: 70, b: 30 }, font: { family: "system-ui, sans-serif", size: 11 },
      paper_bgcolor: "#fff", height: 520,
    }, Object.assign({}, PLOT_CONFIG, { responsive: true }));
    if (ticket === shown.ticket) $("#pc-msg").textContent = `drag along an axis to keep only those trials · units in brackets`;
    return page.count;
  } catch (err) {
    $("#pc-msg").textContent = "";
    showError(err.message);
    return 0;
  }
}

async function drawImportances(id) {
  const msg = $("#imp-msg");
  msg.textContent = "computing…";
  try {
    const r = await api(`/studies/${id}/importances`);
    if (id !== state.study) return;
    const rows = r.data;
    barChart($("#plot-importances"), {
      title: `Gain importances · ${r.trials_used.toLocaleString("en")} complete trials, log cost`,
      xTitle: "share of the variance the gains explain alone [%]",
      labels: rows.map((d) => d.gain),
      labelTitle: (i) => { const [, loop] = rows[i].gain.split("_"); return `${gainLabel(rows[i].gain)} · ${LOOPS[loop] ? LOOPS[loop][0] : ""}`; },
      series: [{ name: "importance", values: rows.map((d) => 100 * d.importance), color: "#1f5fbf" }],
      format: (v) => `${fmt(v, 1)} %`,
    });
    msg.textContent = `the gains alone explain ${fmt(100 * r.explained, 0)} % of the log cost's variance (the rest: interactions and noise) · ${r.method}`;
  } catch (err) {
    // Too few trials for the bins: say so where the chart would be.
    msg.textContent = err.status === 422 ? err.message.replace(/^422 \w+: (bins: )?/, "") : "";
    if (err.status !== 422) showError(err.message);
  }
}

function maybeDraw() {
  const id = state.study;
  if (!shown.visible || !id || shown.ready !== id || shown.study === id) return;
  // The observer's last word may predate the charts and the table that pushed the section down.
  if ($("#insights").getBoundingClientRect().top > window.innerHeight + 200) return;
  shown.study = id;
  const importances = (complete) => {
    if (complete >= MIN_TRIALS) drawImportances(id);
    else {
      $("#imp-msg").textContent = "";
      emptyPlot("plot-importances", `Gain importances need at least ${MIN_TRIALS} complete trials (this study has ${complete}).`);
    }
  };
  drawParcoords(id, importances).then((complete) => { if (!complete) importances(0); });
}

// Called once a study's own charts are drawn (or it has new trials to show): draws once the
// section is in view, never before (it would compete with the first chart for the server and,
// through plotly.js, for the page's one thread).
export function showInsights(refresh = false) {
  shown.ready = state.study;
  if (refresh) shown.study = null;
  maybeDraw();
}

export function initInsights() {
  new IntersectionObserver((entries) => {
    shown.visible = entries.some((e) => e.isIntersecting);
    maybeDraw();
  }, { rootMargin: "200px" }).observe($("#insights"));
  $("#pc-n").addEventListener("change", () => { if (state.study) drawParcoords(state.study); });
}
