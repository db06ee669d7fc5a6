// hushtune dashboard: the Replay view (fly a stored controller on a mission; trajectory, attitude,
// power, source SWL and the ground noise map).
import { $, PLOT_CONFIG, api, fmt, fmtCount, layout, purge, react, registerView, row, setRoute, showError, sleep, text } from "./core.js";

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
      method: "POST", body: { mission: $("#rp-mission").value, turbulence: { enabled: $("#rp-turb").checked } },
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

// #/replay · #/replay/CONTROLLER_ID
registerView("replay", {
  href: () => ($("#rp-controller").value ? `#/replay/${$("#rp-controller").value}` : "#/replay"),
  async route(parts) {
    await loadReplayChoices();
    if (/^\d+$/.test(parts[0] || "")) $("#rp-controller").value = parts[0];
  },
});
