// Runs api/dashboard/app.js in Node against a live API, with a minimal DOM and a Plotly stub
// that records what would be drawn. Usage: node dashboard_harness.js BASE_URL KEY APP_JS STUDY_ID CONTROLLER_ID
"use strict";
const fs = require("fs");
const vm = require("vm");
const [base, key, appPath, studyId, controllerId] = process.argv.slice(2);
const drawn = {};
const errors = [];
process.on("unhandledRejection", (e) => errors.push(String(e && e.stack || e)));

function makeEl(name) {
  return {
    name, value: "", hidden: true, textContent: "", checked: false, style: {}, dataset: {}, className: "",
    classList: { toggle() {} }, children: [], listeners: {},
    addEventListener(t, f) { (this.listeners[t] = this.listeners[t] || []).push(f); },
    append(...c) { this.children.push(...c); },
    replaceChildren() { this.children = []; },
    async fire(t) { for (const f of this.listeners[t] || []) await f({ preventDefault() {}, stopPropagation() {} }); },
  };
}
const els = {};
const document = {
  querySelector(sel) { return (els[sel] = els[sel] || makeEl(sel)); },
  querySelectorAll() { return []; },
  createElement(tag) { return makeEl(tag); },
};
for (const sel of ["#conv-x", "#cmp-x"]) document.querySelector(sel).value = "evaluations";
const realFetch = globalThis.fetch;
const sandbox = {
  document, console, TextDecoder, AbortController, JSON, Math, String, Object, Promise, Error, Set,
  sessionStorage: { getItem: () => key, setItem() {} },
  fetch: (url, opts) => realFetch(url.startsWith("/") ? base + url : url, opts),
  setInterval() {}, setTimeout,
  Option: class { constructor(text, value) { this.text = text; this.value = value; } },
  Plotly: {
    react(id, data, layout) { drawn[id] = { traces: data.length, points: data.map((d) => (d.x || d.z || []).length), title: layout.title }; return Promise.resolve(); },
    purge(id) { delete drawn[id]; },
  },
};
vm.createContext(sandbox);
vm.runInContext(fs.readFileSync(appPath, "utf8"), sandbox, { filename: "app.js" });

(async () => {
  const wait = (ms) => new Promise((r) => setTimeout(r, ms));
  const t0 = Date.now(); const marks = {};
  await wait(500);
  const studyRows = document.querySelector("#studies tbody").children.length;
  await sandbox.openStudy(Number(studyId));
  await wait(1500);
  vm.runInContext(`state.selected.add(${Number(studyId)})`, sandbox);
  await document.querySelector("#cmp-go").fire("click");
  marks.study = Date.now() - t0;
  await sandbox.loadReplayChoices();
  document.querySelector("#rp-controller").value = controllerId;
  document.querySelector("#rp-mission").value = "unseen_test";
  await document.querySelector("#rp-go").fire("click");
  marks.replay = Date.now() - t0;
  const out = {
    marks, studyRows, drawn, errors,
    error: document.querySelector("#error").textContent,
    live: document.querySelector("#live").textContent,
    replay: document.querySelector("#rp-status").textContent,
    controllers: document.querySelector("#rp-controller").children.length,
    bestRows: document.querySelector("#best-table tbody").children.length,
  };
  console.log(JSON.stringify(out));
  process.exit(0);
})().catch((e) => { console.log(JSON.stringify({ fatal: String(e && e.stack || e), errors })); process.exit(1); });
