// hushtune dashboard entry point: loads every view module (each registers its route), wires the nav
// and the API key form, then draws the view the URL names. Plain ES modules, no build step.
import { $, applyRoute, navigate, state } from "./core.js";
import { refreshStudies } from "./studies.js";
import "./compare.js";
import "./pareto.js";
import "./replay.js";
import "./campaigns.js";
import "./create.js";

// hashchange also fires on Back/Forward over the entries setRoute pushed (their fragments differ).
window.addEventListener("hashchange", applyRoute);
document.querySelectorAll("nav button").forEach((b) => b.addEventListener("click", () => navigate(b.dataset.view)));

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

performance.mark("modules-run");  // benchmarks/dashboard.py: when the page's code starts
refreshStudies();
applyRoute();
