// The importer's questions as one small form: when a file is readable once a few options are given
// (units, rate, …), the server answers 422 `import_options_needed` with every missing option at once,
// each with its choices and, where the data allow, a guess and what the guess rests on. The coach
// confirms or corrects them all and the file is imported again with them.
import { h, uid } from "./dom.js";

// The importers' option names in a coach's words; anything else is shown as its name in words.
const OPTION_LABELS = {
  acc_unit: "Accelerometer unit",
  gyro_unit: "Gyroscope unit",
  mag_unit: "Magnetometer unit",
  time_unit: "Unit of the time column",
  rate: "Sampling rate (Hz)",
  force_unit: "Force unit",
  side: "Side",
};

// Options whose value is a number (the others are text or one of the listed choices).
const NUMERIC = new Set(["rate", "button_offset_s", "offset_s"]);

export function optionLabel(name) {
  if (OPTION_LABELS[name]) return OPTION_LABELS[name];
  const words = String(name).replace(/_/g, " ");
  return words.charAt(0).toUpperCase() + words.slice(1);
}

/**
 * The form for an `import_options_needed` answer. `options` is the server's list
 * ({option, why, choices, guess, guess_basis}); `current` the values already given (a re-import);
 * `onSubmit(values)` gets {option: value} with numbers as numbers. Returns the <form>.
 */
export function importOptionsForm(options, { current = {}, submitText = "Import with these options", onSubmit }) {
  const inputs = [];
  const rows = options.map((opt) => {
    const id = uid("opt");
    const given = current[opt.option];
    const value = given !== undefined && given !== null ? given : opt.guess;
    let input;
    if (Array.isArray(opt.choices) && opt.choices.length) {
      input = h("select", { id, name: opt.option, required: true },
        value === null || value === undefined ? h("option", { value: "" }, "choose…") : null,
        opt.choices.map((c) => h("option", { value: String(c), selected: String(c) === String(value) }, String(c))));
    } else if (NUMERIC.has(opt.option)) {
      input = h("input", { id, name: opt.option, type: "number", step: "any", min: opt.option === "rate" ? "0.001" : null,
        required: true, value: value ?? "", inputmode: "decimal" });
    } else {
      input = h("input", { id, name: opt.option, type: "text", required: true, value: value ?? "" });
    }
    inputs.push([opt.option, input]);
    const guessed = given === undefined && opt.guess !== null && opt.guess !== undefined;
    const note = guessed
      ? h("p", { class: "hint guess", "data-guess": opt.option }, `A guess, please check: ${stripGuess(opt.guess_basis)}.`)
      : opt.guess_basis && given === undefined
        ? h("p", { class: "hint" }, capital(opt.guess_basis) + ".")
        : null;
    return h("div", { class: "field" },
      h("label", { for: id }, optionLabel(opt.option)),
      h("p", { class: "hint" }, `Needed because: ${opt.why}.`),
      input, note);
  });
  const error = h("p", { class: "error small", "aria-live": "assertive" });
  const submit = h("button", { type: "submit" }, submitText);
  const form = h("form", { class: "import-options", novalidate: true },
    h("p", { class: "small" }, "The file can be read once these are known. Values marked as guesses come from the data; confirm or correct them."),
    rows, error, h("div", { class: "row" }, submit));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const values = {};
    for (const [name, input] of inputs) {
      const raw = input.value.trim();
      if (raw === "") {
        error.textContent = NUMERIC.has(name)
          ? `${optionLabel(name)}: enter a positive number.`
          : `${optionLabel(name)}: needed to read the file.`;
        input.focus();
        return;
      }
      if (NUMERIC.has(name)) {
        const n = Number(raw);
        if (!Number.isFinite(n) || (name === "rate" && n <= 0)) {
          error.textContent = `${optionLabel(name)}: enter a positive number.`;
          input.focus();
          return;
        }
        values[name] = n;
      } else {
        values[name] = raw;
      }
    }
    error.textContent = "";
    submit.disabled = true;
    try {
      await onSubmit(values);
    } finally {
      submit.disabled = false;
    }
  });
  return form;
}

function stripGuess(text) {
  return String(text || "from the data").replace(/^guess:\s*/i, "");
}

function capital(text) {
  const s = String(text);
  return s.charAt(0).toUpperCase() + s.slice(1);
}
