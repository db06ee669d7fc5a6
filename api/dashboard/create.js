// hushtune dashboard: the create-study form (#/new). It builds a StudySpec from the fields and
// posts it to POST /api/v1/studies (write scope); a 422 puts the API's reason next to the field it
// names, success opens the new study's page. The algorithms come from GET /algorithms (the
// optimizer registry), the missions from GET /missions.
import { $, api, applyRoute, registerView, setRoute, showError, state } from "./core.js";

const form = { algorithms: new Map(), loaded: false };

async function load() {
  try {
    const [algos, missions] = await Promise.all([api("/algorithms"), api("/missions?limit=200")]);
    const as = $("#nw-algorithm"), keepA = as.value || "gwo"; as.replaceChildren();
    form.algorithms = new Map(algos.data.map((a) => [a.name, a]));
    for (const a of algos.data) as.append(new Option(a.name, a.name));
    as.value = form.algorithms.has(keepA) ? keepA : algos.data[0].name;
    const ms = $("#nw-mission"), keepM = ms.value || "training_composite"; ms.replaceChildren();
    for (const m of missions.data) ms.append(new Option(`${m.name} (${m.waypoints.length} waypoints)`, m.name));
    ms.value = keepM;
    form.loaded = true;
    showAlgorithm();
    showError("");
  } catch (err) { showError(err.message); }
}

// What the picked algorithm is, and whether it has a population (the field is off otherwise).
function showAlgorithm() {
  const a = form.algorithms.get($("#nw-algorithm").value);
  if (!a) return;
  $("#nw-algorithm-about").textContent = a.summary;
  const pop = $("#nw-population");
  pop.disabled = !a.population;
  pop.placeholder = a.population ? `default ${a.settings.population}` : "no population";
  if (!a.population) pop.value = "";
}
$("#nw-algorithm").addEventListener("change", showAlgorithm);
$("#nw-warm").addEventListener("change", () => { $("#nw-warm-id").hidden = !["controller", "study"].includes($("#nw-warm").value); });

function showKeyNote() {
  const note = $("#nw-key");
  note.textContent = state.key
    ? "The study will belong to the pasted key; it starts as soon as a scheduler (hushtune serve) runs on this database."
    : "Creating a study needs an API key with the write scope: paste one above (make one with " +
      "hushtune apikey create --name NAME --scopes read,write). Reading works without one on a public-read server.";
  note.className = state.key ? "muted" : "error-inline";
}

// The note follows the key form (pasting or forgetting a key), after main.js has stored the key.
for (const [sel, ev] of [["#keyform", "submit"], ["#forget", "click"]]) $(sel).addEventListener(ev, () => setTimeout(showKeyNote));

function clearErrors() {
  document.querySelectorAll("#nw-form .field-error").forEach((e) => { e.textContent = ""; });
  $("#nw-msg").textContent = ""; $("#nw-msg").className = "muted";
}
// The error box of an API field name: the longest data-for that is the field or a dotted prefix of it.
export function errorBoxFor(field) {
  let best = null;
  for (const el of document.querySelectorAll("#nw-form .field-error")) {
    const f = el.dataset.for;
    if ((field === f || field.startsWith(f + ".")) && (!best || f.length > best.dataset.for.length)) best = el;
  }
  return best;
}
function fieldError(field, reason) {
  const box = errorBoxFor(field);
  if (box) box.textContent = `${field}: ${reason}`;
  else { $("#nw-msg").textContent = `${field}: ${reason}`; $("#nw-msg").className = "error-inline"; }
}

const intOrNull = (sel) => ($(sel).value.trim() === "" ? null : Number($(sel).value));

// The StudySpec the fields describe; `study:ID` becomes that study's best gains (the API takes
// gains, or {"controller": id}, as a warm start).
async function specOf() {
  const spec = {
    name: $("#nw-name").value.trim(), algorithm: $("#nw-algorithm").value, mission: $("#nw-mission").value,
    budget: { max_evaluations: intOrNull("#nw-budget") }, seed: intOrNull("#nw-seed") ?? 0,
    turbulence: { enabled: $("#nw-turb").checked },
  };
  const pop = intOrNull("#nw-population");
  if (pop !== null && !$("#nw-population").disabled) spec.settings = { population: pop };
  const warm = $("#nw-warm").value, id = intOrNull("#nw-warm-id");
  if (warm === "none") spec.warm_start = null;
  else if (warm === "controller" || warm === "study") {
    if (id === null || !Number.isInteger(id) || id < 1) { fieldError("warm_start", `${warm}:ID needs the id of a stored ${warm}`); return null; }
    if (warm === "controller") spec.warm_start = { controller: id };
    else {
      try { spec.warm_start = (await api(`/studies/${id}/best`)).gains; }
      catch (err) { fieldError("warm_start", err.status === 404 ? `study ${id} has no best trial (yet)` : err.message); return null; }
    }
  } else spec.warm_start = warm;
  return spec;
}

$("#nw-form").addEventListener("submit", async (e) => {
  e.preventDefault();
  clearErrors();
  showKeyNote();
  if (!state.key) { $("#nw-msg").textContent = "no API key pasted: nothing was sent"; $("#nw-msg").className = "error-inline"; return; }
  const submit = $("#nw-submit");
  submit.disabled = true;
  try {
    const spec = await specOf();
    if (!spec) return;
    const created = await api("/studies", { method: "POST", body: spec });
    $("#nw-msg").textContent = `study ${created.id} created`; $("#nw-msg").className = "good";
    setRoute(`#/studies/${created.id}`);
    await applyRoute();
  } catch (err) {
    if (err.status === 422 && err.fields && err.fields.length) for (const f of err.fields) fieldError(f.field, f.reason);
    else { $("#nw-msg").textContent = err.message; $("#nw-msg").className = "error-inline"; }
  } finally { submit.disabled = false; }
});

// #/new
registerView("new", {
  href: () => "#/new",
  async route() { showKeyNote(); if (!form.loaded) await load(); },
});
