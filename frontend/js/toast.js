// @ts-check
// Transient messages (rejections with the server's reason, confirmations).

export function toast(message, kind = "error", ms = 6000) {
  const box = document.getElementById("toasts");
  const el = document.createElement("div");
  el.className = `toast ${kind}`;
  el.textContent = message;
  box.append(el);
  while (box.children.length > 4) box.firstChild.remove();
  setTimeout(() => el.remove(), ms);
  return el;
}
