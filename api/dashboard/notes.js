// hushtune dashboard: free-text notes on studies and controllers (PATCH /studies/{id} and
// /controllers/{id}, owner or admin with the write scope). A note holds up to 2000 characters:
// tab and newlines, no other control character (the API answers 422 naming `note` otherwise).
import { $, api, state, text } from "./core.js";

export const NOTE_MAX = 2000;

// An editor for one note in `box`: the text area, a Save button and a status line that shows what
// the API said (saved, or why not: no key, not the owner, a bad character).
export function noteEditor(box, { label, path, note, onSaved }) {
  box.replaceChildren();
  box.classList.add("note");
  const area = document.createElement("textarea");
  area.maxLength = NOTE_MAX; area.rows = 2; area.value = note || "";
  area.placeholder = "a note: what this is for, what you learnt (saved on the server, visible to every reader)";
  area.setAttribute("aria-label", label);
  const save = text("button", "Save note");
  const msg = text("span", "", "muted");
  const count = () => { msg.className = "muted"; msg.textContent = `${area.value.length}/${NOTE_MAX} characters`; };
  area.addEventListener("input", count);
  save.addEventListener("click", async () => {
    if (!state.key) {
      msg.className = "error-inline";
      msg.textContent = "saving a note needs an API key with the write scope (paste it above)";
      return;
    }
    save.disabled = true;
    try {
      const saved = await api(path, { method: "PATCH", body: { note: area.value } });
      area.value = saved.note;
      msg.className = "good"; msg.textContent = "note saved";
      if (onSaved) onSaved(saved);
    } catch (err) {
      msg.className = "error-inline";
      msg.textContent = err.message;
    } finally { save.disabled = false; }
  });
  const head = text("label", label + " ");
  head.className = "note-label";
  box.append(head, area, save, msg);
  count();
  return area;
}

// The study header's note (called by the Studies view when it shows a study): the editor sits in
// its own box below the header, made here so the page markup of that view needs no change.
export function studyNote(study) {
  let box = $("#study-note");
  if (!box) {
    box = document.createElement("div");
    box.id = "study-note";
    $("#study-detail h2").after(box);
  }
  if (box.dataset.study === String(study.id) && box.contains(document.activeElement)) return;  // being edited
  box.dataset.study = String(study.id);
  noteEditor(box, { label: `Note on study ${study.id}`, path: `/studies/${study.id}`, note: study.note });
}
