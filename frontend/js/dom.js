// Building DOM nodes. Every piece of data goes in as text (textContent / text nodes), never as HTML,
// so names, notes and importer messages cannot inject markup (no XSS).

/**
 * h("button", {class: "secondary", onclick: fn, "aria-label": "..."}, "text", child, ...)
 * Attribute values: functions for on* keys become listeners; booleans toggle the attribute;
 * null/undefined are skipped; `text` sets textContent; `dataset` is an object.
 */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === null || value === undefined || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      el.addEventListener(key.slice(2).toLowerCase(), value);
    } else if (key === "text") {
      el.textContent = String(value);
    } else if (key === "dataset") {
      Object.assign(el.dataset, value);
    } else if (key === "value" && "value" in el) {
      el.value = String(value);
    } else if (key === "checked" || key === "selected" || key === "disabled" || key === "multiple") {
      el[key] = Boolean(value);
      if (value === true) el.setAttribute(key, "");
    } else if (value === true) {
      el.setAttribute(key, "");
    } else {
      el.setAttribute(key, String(value));
    }
  }
  append(el, children);
  return el;
}

function append(el, children) {
  for (const child of children.flat(Infinity)) {
    if (child === null || child === undefined || child === false) continue;
    el.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
}

/** Replace an element's content with the given children. */
export function mount(el, ...children) {
  el.replaceChildren();
  append(el, children);
  return el;
}

let fieldSeq = 0;
/** A unique id for label/control pairs. */
export function uid(prefix = "f") {
  fieldSeq += 1;
  return `${prefix}-${fieldSeq}`;
}

/** A labelled form control: returns {wrap, input}. */
export function field(labelText, input, hint) {
  if (!input.id) input.id = uid();
  const label = h("label", { for: input.id }, labelText);
  const wrap = h("div", { class: "field" }, label, input);
  if (hint) {
    const hintEl = h("span", { class: "hint", id: `${input.id}-hint` }, hint);
    input.setAttribute("aria-describedby", hintEl.id);
    wrap.append(hintEl);
  }
  return { wrap, input };
}

export function loading(text = "Loading…") {
  return h("p", { class: "loading", role: "status" }, text);
}

export function empty(text) {
  return h("p", { class: "empty" }, text);
}

export function errorBox(text) {
  return h("p", { class: "error", role: "alert" }, text);
}

/** Numbers for people: fixed significant digits, no "1.0000000002". */
export function fmt(value, digits = 3) {
  if (value === null || value === undefined || value === "") return "—";
  if (typeof value === "number") {
    if (!Number.isFinite(value)) return String(value);
    if (Number.isInteger(value)) return String(value);
    const abs = Math.abs(value);
    if (abs !== 0 && (abs < 1e-3 || abs >= 1e6)) return value.toExponential(digits - 1);
    return String(Number(value.toPrecision(digits)));
  }
  if (typeof value === "boolean") return value ? "yes" : "no";
  if (Array.isArray(value)) return value.map((v) => fmt(v, digits)).join(", ");
  if (typeof value === "object") return JSON.stringify(value);
  return String(value);
}

export function fmtDate(iso) {
  if (!iso) return "—";
  const d = new Date(iso.length === 10 ? `${iso}T00:00:00` : iso);
  if (Number.isNaN(d.getTime())) return String(iso);
  return iso.length === 10
    ? d.toLocaleDateString(undefined, { year: "numeric", month: "short", day: "numeric" })
    : d.toLocaleString(undefined, { dateStyle: "medium", timeStyle: "short" });
}

let toastTimer = 0;
export function toast(text) {
  const el = document.getElementById("toast");
  el.textContent = text;
  el.hidden = false;
  clearTimeout(toastTimer);
  toastTimer = setTimeout(() => { el.hidden = true; }, 4000);
}

/** A modal <dialog> with a form; resolves with the FormData-like values or null on cancel. */
export function openDialog(title, body, { submitText = "Save", onSubmit } = {}) {
  const titleId = uid("dlg");
  const error = h("div", { "aria-live": "assertive" });
  const submit = h("button", { type: "submit" }, submitText);
  const cancel = h("button", { type: "button", class: "secondary" }, "Cancel");
  const form = h("form", { method: "dialog", novalidate: true }, h("h2", { id: titleId }, title), body, error,
    h("div", { class: "row" }, submit, cancel));
  const dlg = h("dialog", { "aria-labelledby": titleId }, form);
  document.body.append(dlg);
  const close = () => { dlg.close(); dlg.remove(); };
  cancel.addEventListener("click", close);
  dlg.addEventListener("cancel", (ev) => { ev.preventDefault(); close(); });
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (!form.reportValidity()) return;
    submit.disabled = true;
    mount(error);
    try {
      await onSubmit();
      close();
    } catch (err) {
      mount(error, errorBox(err.message || String(err)));
      submit.disabled = false;
    }
  });
  dlg.showModal();
  const first = form.querySelector("input, select, textarea");
  if (first) first.focus();
  return dlg;
}
