// hushtune dashboard: on a study's URL (#/studies/ID...), ask for the first chart's data while the
// page's modules are still being fetched and compiled. A classic script run from <head>, before
// them; core.js `api()` then takes each answer instead of asking again (once, same URL and key).
(function () {
  const m = /^#\/studies\/(\d+)(?:\/(wall-time|convergence))?/.exec(location.hash);
  if (!m || !window.fetch) return;
  const key = sessionStorage.getItem("hushtune.key") || "";
  const headers = { Accept: "application/json" };
  if (key) headers.Authorization = "Bearer " + key;
  const x = m[2] === "wall-time" ? "wall_time" : "evaluations", id = m[1];
  const paths = [`/studies/${id}/convergence?x=${x}&points=400`, `/studies/${id}/trial-costs?points=4000`,
    `/studies/${id}/best`, `/studies/${id}`];
  window.hushtunePrefetch = { key, answers: new Map(paths.map((p) => [p, fetch("/api/v1" + p, { headers })])) };
})();
