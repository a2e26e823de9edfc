// Forms shared by several pages: athlete, session, and the job-parameter form generated from a
// job kind's JSON schema (pydantic), with units taken from the field descriptions.
import { patch, post } from "./api.js";
import { field, h, openDialog, uid } from "./dom.js";

function numberInput(name, value, { min, max, step = "any" } = {}) {
  return h("input", { type: "number", name, value: value ?? "", min, max, step, inputmode: "decimal" });
}

function numOrNull(input) {
  const v = input.value.trim();
  return v === "" ? null : Number(v);
}

/** Add or edit an athlete in a dialog. Resolves with the saved athlete (via onSaved). */
export function athleteDialog(athlete, onSaved) {
  const a = athlete || {};
  const name = h("input", { name: "name", required: true, maxlength: 200, value: a.name || "", autocomplete: "off" });
  const sex = h("select", { name: "sex" },
    h("option", { value: "" }, "not given"),
    ...["female", "male", "other"].map((s) => h("option", { value: s, selected: a.sex === s }, s)));
  const birth = numberInput("birth_year", a.birth_year, { min: 1900, max: 2100, step: 1 });
  const height = numberInput("height_m", a.height_m, { min: 0.51, max: 2.59, step: 0.01 });
  const mass = numberInput("mass_kg", a.mass_kg, { min: 15.1, max: 249, step: 0.1 });
  const notes = h("textarea", { name: "notes", maxlength: 10000 });
  notes.value = a.notes || "";
  const body = h("div", {},
    field("Name", name).wrap,
    h("div", { class: "form-grid" },
      field("Sex", sex).wrap,
      field("Birth year", birth).wrap,
      field("Height (m)", height, "e.g. 1.78 — used for the body-segment model").wrap,
      field("Body mass (kg)", mass, "e.g. 72.5").wrap),
    field("Notes", notes).wrap);
  openDialog(athlete ? `Edit ${a.name}` : "Add an athlete", body, {
    submitText: athlete ? "Save changes" : "Add athlete",
    onSubmit: async () => {
      const payload = {
        name: name.value.trim(),
        sex: sex.value || null,
        birth_year: numOrNull(birth),
        height_m: numOrNull(height),
        mass_kg: numOrNull(mass),
        notes: notes.value,
      };
      if (!payload.name) throw new Error("Please give the athlete a name.");
      const saved = athlete ? await patch(`athletes/${a.id}`, payload) : await post("athletes", payload);
      onSaved(saved);
    },
  });
}

/** Create or edit a training session. */
export function sessionDialog(athleteId, session, onSaved) {
  const s = session || {};
  const today = new Date().toISOString().slice(0, 10);
  const date = h("input", { type: "date", name: "date", required: true, value: s.date || today });
  const place = h("input", { name: "place", maxlength: 200, value: s.place || "", placeholder: "e.g. Torsby ski tunnel" });
  const technique = h("select", { name: "technique" },
    ...["skating", "classic", "double poling", "roller ski", "other"].map(
      (t) => h("option", { value: t, selected: (s.technique || "skating") === t }, t)));
  const snow = numberInput("snow_temperature_c", s.snow_temperature_c, { min: -60, max: 20, step: 0.1 });
  const air = numberInput("air_temperature_c", s.air_temperature_c, { min: -60, max: 50, step: 0.1 });
  const notes = h("textarea", { name: "notes", maxlength: 10000 });
  notes.value = s.notes || "";
  const body = h("div", {},
    h("div", { class: "form-grid" },
      field("Date", date).wrap,
      field("Technique", technique).wrap,
      field("Snow temperature (°C)", snow).wrap,
      field("Air temperature (°C)", air).wrap),
    field("Place", place).wrap,
    field("Notes", notes).wrap);
  openDialog(session ? "Edit session" : "New training session", body, {
    submitText: session ? "Save changes" : "Create session",
    onSubmit: async () => {
      const payload = {
        date: date.value,
        place: place.value.trim(),
        technique: technique.value,
        snow_temperature_c: numOrNull(snow),
        air_temperature_c: numOrNull(air),
        notes: notes.value,
      };
      const saved = session
        ? await patch(`sessions/${s.id}`, payload)
        : await post("sessions", { athlete_id: athleteId, ...payload });
      onSaved(saved);
    },
  });
}

// ---- parameter form from a JSON schema ------------------------------------------------------------

/**
 * The unit of a parameter from its description: a short parenthesised unit such as "(s)", "(m)",
 * "(Hz)", "(m/s^2)" anywhere in it ("body height (m); else the athlete's"), or "in m".
 * Longer parentheses ("(ch. 2)", "(tests the error path)") are not units.
 */
export function unitOf(description = "") {
  const paren = /\(([A-Za-zµ°²³/·^%*-]{1,8}\d?)\)/.exec(description);
  if (paren) return paren[1];
  const inUnit = /\bin (m|s|kg|N|Hz|deg|degrees|rad|m\/s|m²|m\^2|°)\b/.exec(description);
  return inUnit ? inUnit[1] : "";
}

function resolve(schema, root) {
  if (schema && schema.$ref) {
    const path = schema.$ref.replace(/^#\//, "").split("/");
    let node = root;
    for (const p of path) node = node && node[p];
    const { $ref, ...rest } = schema;
    return { ...(node || {}), ...rest };
  }
  return schema || {};
}

/** Nullable fields from pydantic come as anyOf [{type: X}, {type: "null"}]. */
function unwrap(schema, root) {
  const s = resolve(schema, root);
  const alts = s.anyOf || s.oneOf;
  if (alts) {
    const real = alts.map((a) => resolve(a, root)).filter((a) => a.type !== "null");
    const nullable = real.length < alts.length;
    const { anyOf, oneOf, ...rest } = s;
    if (real.length === 1) return { ...rest, ...real[0], nullable };
    return { ...rest, nullable };
  }
  return s;
}

function scalarField(name, s, value, root) {
  const title = s.title || name.replace(/_/g, " ");
  // The kind's form words (jobs/kinds FORM, merged by the registry): x-unit, x-choices, x-advanced.
  const unit = s["x-unit"] ?? unitOf(s.description);
  const id = uid("p");
  const unitText = unit ? ` ${unit}` : "";
  let input;
  let read;
  if (s.enum) {
    const words = s["x-choices"] || {};
    input = h("select", { id, name }, ...s.enum.map((opt) => h("option", { value: String(opt), selected: opt === value }, words[String(opt)] || String(opt))));
    read = () => s.enum.find((opt) => String(opt) === input.value);
  } else if (s.type === "boolean") {
    input = h("input", { id, name, type: "checkbox", checked: Boolean(value) });
    read = () => input.checked;
  } else if (s.type === "integer" || s.type === "number") {
    input = numberInput(name, value, { min: s.minimum ?? s.exclusiveMinimum, max: s.maximum ?? s.exclusiveMaximum, step: s.type === "integer" ? 1 : "any" });
    input.id = id;
    if (s.nullable) input.placeholder = "automatic";
    read = () => {
      const v = input.value.trim();
      if (v === "") {
        if (s.nullable) return null;
        throw new Error(`“${title}” needs a value.`);
      }
      const n = Number(v);
      if (!Number.isFinite(n) || (s.type === "integer" && !Number.isInteger(n))) {
        throw new Error(`“${title}” must be ${s.type === "integer" ? "a whole number" : "a number"}.`);
      }
      if (s.minimum !== undefined && n < s.minimum) throw new Error(`“${title}” must be at least ${s.minimum}${unitText}.`);
      if (s.maximum !== undefined && n > s.maximum) throw new Error(`“${title}” must be at most ${s.maximum}${unitText}.`);
      if (s.exclusiveMinimum !== undefined && n <= s.exclusiveMinimum) throw new Error(`“${title}” must be more than ${s.exclusiveMinimum}${unitText}.`);
      if (s.exclusiveMaximum !== undefined && n >= s.exclusiveMaximum) throw new Error(`“${title}” must be less than ${s.exclusiveMaximum}${unitText}.`);
      return n;
    };
  } else if (s.type === "string") {
    input = h("input", { id, name, value: value ?? "", maxlength: s.maxLength });
    read = () => {
      if (input.value === "" && s.nullable) return null;
      if (s.minLength && input.value.trim().length < s.minLength) throw new Error(`“${title}” needs a value.`);
      return input.value;
    };
  } else {
    // Lists and free-form maps (e.g. preset overrides): JSON text, checked before sending.
    input = h("textarea", { id, name, spellcheck: "false", rows: 2 });
    input.value = value === undefined || value === null ? "" : JSON.stringify(value);
    read = () => {
      if (input.value.trim() === "") return s.nullable ? null : undefined;
      try { return JSON.parse(input.value); } catch { throw new Error(`“${title}” must be valid JSON, e.g. [1, 2, 3] or {"mu": 0.03}.`); }
    };
  }
  const label = h("label", { for: id }, title, unit ? h("span", { class: "unit" }, ` (${unit})`) : null);
  const wrap = h("div", { class: s.type === "boolean" ? "field check" : "field", "data-param": name });
  if (s.type === "boolean") wrap.append(input, label);
  else wrap.append(label, input);
  if (s.description) {
    const hint = h("span", { class: "hint", id: `${id}-hint` }, s.description);
    input.setAttribute("aria-describedby", hint.id);
    wrap.append(hint);
  }
  return { wrap, read };
}

function buildFields(schema, root, defaults, hidden) {
  const readers = [];
  const grid = h("div", { class: "form-grid" });
  const advanced = h("div", { class: "form-grid" });
  const groups = [];
  for (const [name, raw] of Object.entries(schema.properties || {})) {
    if (hidden.includes(name)) continue;
    const s = unwrap(raw, root);
    const value = defaults && name in defaults ? defaults[name] : s.default;
    if (s.properties) {
      // A nested model (e.g. the athlete's body values): its own labelled group.
      const inner = buildFields(s, root, value || {}, []);
      groups.push(h("fieldset", { "data-param": name }, h("legend", {}, s.title || name), inner.element));
      readers.push([name, inner.read]);
    } else {
      const f = scalarField(name, s, value, root);
      (s["x-advanced"] ? advanced : grid).append(f.wrap);
      readers.push([name, f.read]);
    }
  }
  return {
    // Advanced settings fold away: a coach runs with the defaults, a scientist opens them.
    element: h("div", {}, grid, groups, advanced.childElementCount
      ? h("details", { class: "advanced" }, h("summary", {}, `Advanced settings (${advanced.childElementCount})`), advanced) : null),
    read() {
      const out = {};
      for (const [name, read] of readers) {
        const v = read();
        if (v !== undefined) out[name] = v;
      }
      return out;
    },
  };
}

/**
 * Inputs for each property of a job kind's JSON schema, filled with its defaults; units from the
 * descriptions. Returns {element, values()}; values() throws an Error naming the field to fix.
 */
export function paramsForm(schema, defaults = {}, { hidden = [] } = {}) {
  const built = buildFields(schema, schema, defaults, hidden);
  return { element: built.element, values: built.read };
}
