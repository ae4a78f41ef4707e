// @ts-check
// A run's note and tags, editable on its detail page (PATCH /api/runs/ID; the token when the
// server has one, never the control lease).  The typed text stays in the fields until the server
// confirms it; a refusal is shown at the field, in words, and nothing typed is lost.

import { api, ApiError } from "./api.js";
import { $, esc } from "./dom.js";

export const MAX_NOTE = 500;
export const MAX_TAGS = 20;
export const TAG_RE = /^[\w.:+-]{1,32}$/u;

/** "phantom, rl  flow-2" → ["phantom", "rl", "flow-2"] (commas or spaces; repeats dropped). */
export function parseTags(text) {
  return [...new Set(String(text || "").split(/[\s,]+/u).filter(Boolean))];
}

/** What is wrong with a note and tags text, in words (null: nothing). */
export function tagsProblem(text) {
  const tags = parseTags(text);
  const bad = tags.find((t) => !TAG_RE.test(t));
  if (bad) return `"${bad}" is not a tag: use 1–32 letters, digits or _ . : + - (no spaces).`;
  if (tags.length > MAX_TAGS) return `At most ${MAX_TAGS} tags (${tags.length} given).`;
  return null;
}

/** Tag chips for a table cell or the detail header (escaped). */
export function tagChips(tags) {
  return (tags || []).map((t) => `<span class="tag" data-tag="${esc(t)}">${esc(t)}</span>`).join("");
}

/** The editor's markup for `run`. */
export function notesForm(run) {
  return `<form class="run-annotate" id="run-annotate" aria-label="Note and tags of run ${esc(run.id)}" novalidate>
      <label for="run-note-edit">Note</label>
      <textarea id="run-note-edit" rows="2" maxlength="${MAX_NOTE}"
        aria-describedby="run-note-msg">${run.note == null ? "" : esc(run.note)}</textarea>
      <p class="field-msg" id="run-note-msg" hidden></p>
      <label for="run-tags-edit">Tags</label>
      <input id="run-tags-edit" type="text" autocomplete="off" value="${esc((run.tags || []).join(", "))}"
        placeholder="e.g. phantom, rl, flow-2" aria-describedby="run-tags-msg">
      <p class="field-msg" id="run-tags-msg" hidden></p>
      <div><button type="submit" id="run-annotate-save">Save note and tags</button>
        <span id="run-annotate-status" class="muted" role="status"></span></div>
    </form>`;
}

function problem(id, text) {
  const input = $(id);
  const msg = $(`${id.replace("-edit", "")}-msg`);
  msg.textContent = text || "";
  msg.hidden = !text;
  if (text) input.setAttribute("aria-invalid", "true");
  else input.removeAttribute("aria-invalid");
}

/** A server refusal in words at the field it names (FastAPI's detail list), else at the form. */
function showRefusal(err) {
  const items = Array.isArray(err.body?.detail) ? err.body.detail : [];
  const field = (d) => (d.loc || []).find((p) => p === "note" || p === "tags");
  const note = items.find((d) => field(d) === "note");
  const tags = items.find((d) => field(d) === "tags");
  if (note) problem("run-note-edit", `Note not saved: ${note.msg} (at most ${MAX_NOTE} characters).`);
  if (tags) problem("run-tags-edit", `Tags not saved: ${tags.msg}.`);
  if (!note && !tags) {
    const why = err.status === 401 ? "enter the access token first (Access panel)" : err.detail;
    $("run-annotate-status").textContent = `Not saved: ${why}.`;
  }
}

/** Wire the editor of `run`; `onSaved(run id, {note, tags})` after the server confirmed. */
export function bindNotes(run, onSaved) {
  const form = $("run-annotate");
  for (const id of ["run-note-edit", "run-tags-edit"]) {
    $(id).addEventListener("input", () => {
      problem(id, id === "run-tags-edit" ? tagsProblem($(id).value) : null);
      $("run-annotate-status").textContent = "not saved";
    });
  }
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    const text = $("run-tags-edit").value;
    const bad = tagsProblem(text);
    problem("run-tags-edit", bad);
    if (bad) return;
    const body = { note: $("run-note-edit").value, tags: parseTags(text) };
    $("run-annotate-status").textContent = "saving…";
    try {
      const saved = await api("PATCH", `/api/runs/${run.id}`, body);
      problem("run-note-edit", null);
      $("run-annotate-status").textContent = "saved";
      $("run-note-edit").value = saved.note ?? "";
      $("run-tags-edit").value = saved.tags.join(", ");
      onSaved(run.id, saved);
    } catch (err) {
      if (!(err instanceof ApiError)) throw err;
      showRefusal(err);
    }
  });
}
