// @ts-check
// Keyboard rules for the E-STOP (README "Operator keys"):
// * Ctrl+Shift+Space: E-STOP from anywhere, even while typing (the documented shortcut);
// * Space: E-STOP only when no control has focus (a focused button or checkbox keeps Space);
// * Esc: E-STOP unless focus is in a text field, a dropdown or a dialog, which keep Esc.

const CONTROLS = "button, input, select, textarea, a[href], summary, [contenteditable], "
  + "[role=button], [role=checkbox], [role=switch], [role=slider], [role=tab], [role=option], "
  + "[role=menuitem], tr[tabindex]";
const NOT_TEXT = ["checkbox", "radio", "range", "button", "submit", "reset", "color", "file", "image"];

/** Keys typed here are text (or pick from a list): never take Esc or letters from them. */
export function isTextEntry(el) {
  if (!el || !el.tagName) return false;
  if (el.isContentEditable || el.tagName === "TEXTAREA" || el.tagName === "SELECT") return true;
  return el.tagName === "INPUT" && !NOT_TEXT.includes(el.type);
}

/** A focused element that answers Space itself (the live canvas is a view, not a control). */
export function isControl(el) {
  return Boolean(el && el.closest && el.closest(CONTROLS));
}

/** Which E-STOP rule a keydown matches: "shortcut", "space", "escape" or null. */
export function estopKey(e) {
  const el = e.target;
  if (e.key === " " && e.ctrlKey && e.shiftKey && !e.altKey && !e.metaKey) return "shortcut";
  if (e.ctrlKey || e.metaKey || e.altKey || e.repeat) return null;
  if (e.key === " " && !isControl(el)) return "space";
  if (e.key === "Escape" && !isTextEntry(el) && !el?.closest?.("dialog")) return "escape";
  return null;
}
