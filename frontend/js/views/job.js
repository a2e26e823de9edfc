// Result of one job: live progress while it runs; then the figures and tables the backend's figure
// builders made for its kind (stroke forces, technique evolution, pole angles), CSV export, the
// simulation's what-if sliders, and the raw result arrays for the sport scientist.
import { canWrite, currentUser, download, fetchBytes, get, post, saveBlob } from "../api.js";
import { empty, errorBox, fmt, fmtDate, h, loading, mount, uid } from "../dom.js";
import { jobKinds, jobPanel, kindTitle, statusBadge } from "../jobs.js";
import { readNpz } from "../npz.js";
import { drawFigure } from "../plots.js";

/** A value of a result summary: lists of records as a table, records as nested lists, else text. */
function valueNode(v, depth = 0) {
  if (Array.isArray(v) && v.length && v.every((r) => r && typeof r === "object" && !Array.isArray(r))) {
    // Records (e.g. one per stroke or per recording) as a table; nested records become
    // "feature_delta.peak" columns so every number has its own cell.
    const flat = v.map((r) => flatten(r));
    const cols = [...new Set(flat.flatMap((r) => Object.keys(r)))];
    if (cols.every((c) => flat.every((r) => r[c] === undefined || r[c] === null || typeof r[c] !== "object"))) {
      return dataTable(cols, flat.map((r) => cols.map((c) => r[c])));
    }
  }
  if (v && typeof v === "object" && !Array.isArray(v) && depth < 2) return kv(v, depth + 1);
  return h("span", { class: "value" }, fmt(v, 4));
}

function flatten(obj, prefix = "", out = {}) {
  for (const [k, v] of Object.entries(obj)) {
    const key = prefix ? `${prefix}.${k}` : k;
    if (v && typeof v === "object" && !Array.isArray(v)) flatten(v, key, out);
    else out[key] = v;
  }
  return out;
}

function kv(obj, depth = 0) {
  const entries = Object.entries(obj || {});
  if (!entries.length) return empty("—");
  const rows = entries.flatMap(([k, v]) => {
    const big = v && typeof v === "object" && (Array.isArray(v) ? v.length > 6 : Object.keys(v).length > 3);
    const node = valueNode(v, depth);
    const label = k.replace(/_/g, " ");
    // Long lists and records fold away so the page stays readable for the coach.
    return [h("dt", {}, label), h("dd", {}, big ? h("details", {}, h("summary", {}, Array.isArray(v) ? `${v.length} items` : "details"), node) : node)];
  });
  return h("dl", { class: "kv" }, rows);
}

const MAX_ROWS = 500;

/** Sort rows by column j: numbers by value, text alphabetically, empty cells last whatever the direction. */
function sortRows(rows, j, dir) {
  const empty = (v) => v === null || v === undefined || v === "";
  return rows.map((r, i) => [r, i]).sort(([a, ia], [b, ib]) => {
    const x = a[j];
    const y = b[j];
    if (empty(x) || empty(y)) return empty(x) === empty(y) ? ia - ib : empty(x) ? 1 : -1;
    const c = typeof x === "number" && typeof y === "number" ? x - y : String(x).localeCompare(String(y), undefined, { numeric: true });
    return (dir === "ascending" ? c : -c) || ia - ib;
  }).map(([r]) => r);
}

/**
 * A data table (columns, rows) as an HTML table; long tables show the first rows, CSV has all.
 * Every header sorts the rows (a button: click, Enter or Space; aria-sort says the order); a row whose
 * `outlier_why` column (raw name in `rawColumns`) has a reason is marked, the reason in its cell.
 */
export function dataTable(allColumns, allRows, caption, name, { rawColumns = null } = {}) {
  // Columns with no value at all (e.g. pole force without a force channel) stay in the CSV only.
  const cellOf = (r, j) => (Array.isArray(r) ? r[j] : r[allColumns[j]]);
  // The outlier column stays even when empty: "—" there says no row was found odd.
  const keep = allColumns.map((_, j) => j).filter((j) => !allRows.length || (rawColumns && rawColumns[j] === "outlier_why")
    || allRows.some((r) => cellOf(r, j) !== null && cellOf(r, j) !== undefined));
  const columns = keep.map((j) => allColumns[j]);
  const rows = allRows.map((r) => keep.map((j) => cellOf(r, j)));
  const whyAt = rawColumns ? keep.findIndex((j) => rawColumns[j] === "outlier_why") : -1;
  const shown = rows.slice(0, MAX_ROWS);
  const cell = (r, j) => r[j];
  // A column is numeric (right-aligned) when its values are numbers or empty.
  const numeric = columns.map((_, j) => shown.some((r) => typeof cell(r, j) === "number")
    && shown.every((r) => typeof cell(r, j) === "number" || cell(r, j) === null || cell(r, j) === undefined));
  const tbody = h("tbody", {});
  const renderRows = (list) => mount(tbody, list.map((r) => {
    const why = whyAt >= 0 ? r[whyAt] : null;
    return h("tr", { class: why ? "outlier" : null },
      columns.map((_, j) => h("td", { class: `${numeric[j] ? "num" : ""}${j === whyAt && why ? " why" : ""}`.trim() || null },
        j === whyAt && why ? [h("span", { class: "outlier-flag" }, "Outlier: "), String(why)] : fmt(cell(r, j), 4))));
  }));
  renderRows(shown);
  const heads = columns.map((c, j) => {
    const th = h("th", { scope: "col", class: numeric[j] ? "num" : "", "aria-sort": "none" });
    const button = h("button", { type: "button", class: "sort", title: `Sort by ${c}` }, String(c), h("span", { class: "sort-mark", "aria-hidden": "true" }));
    button.addEventListener("click", () => {
      const dir = th.getAttribute("aria-sort") === "ascending" ? "descending" : "ascending";
      for (const other of heads) other.setAttribute("aria-sort", "none");
      th.setAttribute("aria-sort", dir);
      renderRows(sortRows(shown, j, dir));
    });
    th.append(button);
    return th;
  });
  const outliers = whyAt >= 0 ? rows.filter((r) => r[whyAt]).length : 0;
  // A scrollable region is keyboard reachable (tabindex 0) and named, so it can be scrolled without a mouse.
  return h("div", {},
    h("div", { class: "table-wrap scroll", tabindex: "0", role: "region", "aria-label": name || caption || "Table" }, h("table", { class: "sortable" },
      caption ? h("caption", {}, caption) : null,
      h("thead", {}, h("tr", {}, heads)),
      tbody)),
    whyAt >= 0 ? h("p", { class: "muted small" }, outliers
      ? `${outliers} ${outliers === 1 ? "row is" : "rows are"} marked as outliers (more than 3.5 robust SDs from the median, or the engine's own check); the reason is in the last column. Nothing is left out.`
      : "No outliers (nothing beyond 3.5 robust SDs from the median).") : null,
    rows.length > MAX_ROWS ? h("p", { class: "muted small" }, `First ${MAX_ROWS} of ${rows.length} rows shown; the CSV has them all. Sorting sorts the rows shown.`) : null);
}

/** The headline card (figures/headline.py): numbers in words with units, change and spread, a sentence. */
function headlineCard(head) {
  if (!head || !head.items || !head.items.length) return null;
  const items = head.items.map((it) => {
    const flag = it.outside_spread === true ? "outside" : it.outside_spread === false ? "within" : "none";
    return h("div", { class: `hl-item hl-${flag}`, "data-outside": String(it.outside_spread) },
      h("dt", {}, it.label),
      h("dd", { class: "hl-value" }, it.text),
      it.change_text ? h("dd", { class: "hl-change" }, flag === "outside" ? h("strong", {}, it.change_text) : it.change_text) : null,
      it.note ? h("dd", { class: "hl-note muted small" }, it.note) : null);
  });
  return h("section", { class: "card headline", id: "headline", "aria-labelledby": "hl-title" },
    h("h2", { id: "hl-title" }, "At a glance"),
    h("p", { class: "hl-sentence" }, head.sentence || ""),
    h("dl", { class: "hl-items" }, items),
    head.caution ? h("p", { class: "hl-caution", role: "note" }, h("strong", {}, "Note: "), head.caution) : null,
    head.against ? h("p", { class: "muted small" }, `Changes are against ${head.against}; "outside ±2 SD" means beyond twice its usual spread.`) : null);
}

/** A long method note in a title's last parentheses ("… (angles: …; events: …)") goes under the heading. */
function splitTitle(title) {
  const m = /^(.*?) \(((?:angles|events|method)[^]*)\)$/.exec(title || "");
  return m && m[2].length > 30 ? [m[1], `Method — ${m[2]}`] : [title, null];
}

/** A chart's text alternative: what it shows, in words (axes, series), after the page's headline. */
export function chartDescription(fig, title) {
  const L = fig.layout || {};
  const t = (a) => (a && a.title ? (typeof a.title === "string" ? a.title : a.title.text || "") : "");
  const axes = Object.keys(L).filter((k) => /^[xy]axis\d*$/.test(k)).map((k) => t(L[k])).filter(Boolean);
  const names = [...new Set((fig.data || []).map((d) => d.name).filter(Boolean))].slice(0, 8);
  return `${title}. ${axes.length ? `Axes: ${axes.join("; ")}.` : ""} ${names.length ? `Shows: ${names.join(", ")}.` : ""}`;
}

// Method details (validation, agreement statistics, energy terms) fold under "For the scientist".
const SCIENTIST_FIGURES = new Set(["bland_altman", "timing_errors", "acceleration"]);
const isScientistFigure = (name) => SCIENTIST_FIGURES.has(name) || /^(deviation|amplitude|timing)_\d+$/.test(name);
const SCIENTIST_TABLES = new Set(["steady_state", "energy_budget", "agreement", "bland_altman", "validation", "amplitude_timing"]);

async function figuresSection(job, box, headline, scientistFigures, deferred) {
  let list;
  try {
    list = await get(`jobs/${job.id}/figures`);
  } catch (err) {
    if (err.status === 404) return false;
    mount(box, errorBox(err.message));
    return true;
  }
  if (!list.length) return false;
  mount(box);
  for (const f of list) {
    // A <figure> (not role=img: the plot's toolbar buttons are interactive) named by its heading and
    // described in words, so a screen reader gets the point without the drawing.
    const tid = uid("fig");
    const did = uid("figdesc");
    const div = h("div", { class: "figure", "data-figure": f.name });
    const desc = h("p", { class: "visually-hidden", id: did }, f.title);
    const caption = h("p", { class: "muted small figure-caption", hidden: true, "data-heading": f.title });
    const [heading, method] = splitTitle(f.title);
    const card = h("figure", { class: "card figure-card", "aria-labelledby": tid, "aria-describedby": did },
      h("h3", { id: tid }, heading), method ? h("p", { class: "muted small" }, method) : null, caption, div, desc);
    const sci = isScientistFigure(f.name);
    (sci ? scientistFigures : box).append(card);
    const draw = async () => {
      try {
        const fig = await get(`jobs/${job.id}/figures/${encodeURIComponent(f.name)}`);
        desc.textContent = `${chartDescription(fig, f.title)} ${headline && headline.sentence ? headline.sentence : ""}`;
        await drawFigure(div, fig, { caption });
      } catch (err) {
        div.replaceWith(errorBox(`This chart could not be drawn: ${err.message}`));
      }
    };
    // The scientist's charts are fetched and drawn when the fold opens (at their real width).
    if (sci) deferred.push(draw);
    else await draw();
  }
  return true;
}

async function tablesSection(job, box, scientistTables) {
  let list;
  try {
    list = await get(`jobs/${job.id}/tables`);
  } catch (err) {
    if (err.status === 404) return false;
    mount(box, errorBox(err.message));
    return true;
  }
  if (!list.length) return false;
  mount(box);
  for (const t of list) {
    const msg = h("div", {});
    const csv = h("button", {
      type: "button", class: "secondary", "data-table": t.name,
      onclick: () => download(`jobs/${job.id}/tables/${encodeURIComponent(t.name)}`, `job-${job.id}-${t.name}.csv`, { format: "csv" })
        .catch((err) => mount(msg, errorBox(err.message))),
    }, "⇩ CSV");
    const body = h("div", {}, loading());
    const sci = SCIENTIST_TABLES.has(t.name);
    (sci ? scientistTables : box).append(h("section", { class: sci ? "" : "card", "data-table-card": t.name },
      h("div", { class: "row space" }, h("h3", {}, splitTitle(t.title)[0]), csv),
      splitTitle(t.title)[1] ? h("p", { class: "muted small" }, splitTitle(t.title)[1]) : null, msg, body));
    try {
      const data = await get(`jobs/${job.id}/tables/${encodeURIComponent(t.name)}`);
      mount(body, data.rows.length ? dataTable(data.labels || data.columns, data.rows, null, t.title, { rawColumns: data.columns }) : empty("This table is empty."));
    } catch (err) {
      mount(body, errorBox(err.message));
    }
  }
  return true;
}

// ---- steady state, warnings, energy budget (simulation) --------------------------------------------
// A run's mean speed is a transient (speed settles over minutes); the answer to "how fast at the same
// effort" is the cyclic steady state, under two labelled assumptions (engines/simulation/steady.py).
const EFFORTS = [
  ["same_force_profile", "Same force profile"],
  ["same_power", "Same mean propulsive power"],
];

function steadyTable(ss, base) {
  if (!ss) return null;
  const rows = EFFORTS.map(([key, label]) => {
    const a = ss[key] || {};
    const b = base && base[key];
    let speed = typeof a.mean_speed === "number" ? `${fmt(a.mean_speed, 3)} m/s` : "none";
    if (b && typeof a.mean_speed === "number" && typeof b.mean_speed === "number") {
      speed += ` (${a.mean_speed >= b.mean_speed ? "+" : ""}${fmt(100 * (a.mean_speed / b.mean_speed - 1), 2)} %)`;
    }
    const t95 = typeof a.time_to_95 === "number" ? `${fmt(a.time_to_95, 3)} s` : "—";
    return h("tr", {}, h("th", { scope: "row" }, label), h("td", {}, speed), h("td", {}, t95),
      h("td", { class: "small" }, a.note ? `${a.meaning}. ${a.note}.` : `${a.meaning}.`));
  });
  return h("table", { class: "steady-state" },
    h("thead", {}, h("tr", {}, h("th", {}, "Effort"), h("th", {}, "Steady speed"),
      h("th", {}, "95 % reached after (from the recorded start)"), h("th", {}, "What it means"))),
    h("tbody", {}, rows));
}

function warningsBox(list) {
  if (!list || !list.length) return null;
  return h("div", { class: "error", role: "alert" }, h("strong", {}, "Outside physical skiing: "),
    h("ul", {}, list.map((w) => h("li", {}, w))));
}

// What each line of the energy budget stands for (engines/simulation/energy.py, eq. E1).
const BUDGET_LINES = [
  ["push", "Pushing leg (the measured or reference binding force)"],
  ["friction", "Ski–snow friction (eq. 2.23)"],
  ["drag", "Air drag (eq. 2.25)"],
  ["gravity", "Gravity, within the strokes"],
  ["drivers", "Prescribed drivers: the modelled leg's own motion (height, leg angles, extension) — muscular work the thesis prescribes instead of computing"],
];

function scientistParts(s) {
  const eb = s.energy_budget;
  const sb = s.support_balance;
  const parts = [];
  if (eb) {
    const rows = BUDGET_LINES.map(([k, label]) => [label, eb.work[k]]);
    rows.push(["Hand-overs: kinetic energy jump when the model is placed on the new ski", eb.handover_kinetic]);
    rows.push(["Hand-overs: potential energy jump (re-placed height)", eb.handover_potential]);
    rows.push(["Kinetic energy change over the run", eb.kinetic_change]);
    rows.push(["Potential energy change over the run", eb.potential_change]);
    rows.push(["Closure residual (quadrature)", eb.residual]);
    parts.push(h("h3", {}, "Energy budget (J)"), dataTable(["term", "work or change (J)"], rows.map(([a, b]) => [a, b])),
      h("p", { class: "muted small" }, `Residual ${fmt(eb.relative_residual, 2)} of the push work.`));
  }
  if (sb) {
    parts.push(h("h3", {}, "Vertical support over whole strokes"), kv({
      "mean vertical support incl. hand-over impulses (N)": sb.mean_vertical_support,
      "without the hand-over impulses (N)": sb.mean_vertical_support_without_handovers,
      "supported weight: leg weight less what the pushing leg and drag carry (N)": sb.supported_weight,
    }));
  }
  parts.push(h("h3", {}, "Thesis comparison"), h("p", { class: "small" },
    "Reproduced from the thesis: the two models (Tables 2.1–3.1), their parameters, the 18-coordinate equations (2.29). "
    + "Not reproducible here: Pearson r = 0.94 and the Bland–Altman limits need the thesis's measured binding forces; "
    + "the preset start speed (4.36 m/s) is the thesis's own simulated speed, so matching it is circular; "
    + "the thesis's 10.78 % is (4.83 − 4.36)/4.36, its simulated speed against motion capture."));
  return parts;
}

function simulationCards(s) {
  if (!s) return [];
  return [
    h("section", { class: "card", id: "steady-state", "aria-labelledby": "ss-title" },
      h("h2", { id: "ss-title" }, "Steady speed"), warningsBox(s.warnings), steadyTable(s.steady_state)),
  ];
}

/** Solver statistics, the raw summary (SI units: angles in radians), parameters, method tables and figures,
 *  raw arrays and the log: all folded, never on the coach's first screen. */
const SOLVER_WORDS = {
  duration: ["Simulated time", "s"],
  max_constraint_violation: ["Largest constraint violation", "m or rad"],
  max_velocity_violation: ["Largest velocity constraint violation", "m/s or rad/s"],
  nfev: ["Right-hand-side evaluations", ""],
  mean_com_speed: ["Mean centre-of-mass speed", "m/s"],
};

function solverList(s) {
  const rows = Object.entries(SOLVER_WORDS).filter(([k]) => typeof s[k] === "number")
    .map(([k, [label, unit]]) => [label, `${fmt(s[k], 4)}${unit ? ` ${unit}` : ""}`]);
  return rows.length ? [h("h3", {}, "Solver"), dataTable(["quantity", "value"], rows, null, "Solver statistics")] : [];
}

// ---- what-if (simulation) ----------------------------------------------------------------------
// Ranges cover skate skiing on snow and roller skis: μ ≈ 0.02–0.1 (eq. 2.23–2.24), cd·A of a crouched to
// upright skier ≈ 0.2–0.8 m² (eq. 2.25), slopes of a tunnel treadmill or course, skating angles ±.
const WHAT_IF = [
  { key: "mu", label: "Friction coefficient μ", unit: "", min: 0, max: 0.2, step: 0.001, fallback: 0.03 },
  { key: "cd_a", label: "Drag area cd·A", unit: "m²", min: 0.1, max: 1.0, step: 0.01, fallback: 0.5 },
  { key: "mass", label: "Body mass", unit: "kg", min: 30, max: 130, step: 0.1, fallback: 70 },
  { key: "slope_deg", label: "Slope", unit: "°", min: -15, max: 15, step: 0.1, fallback: 0 },
  { key: "skating_angle_deg", label: "Skating angle", unit: "°", min: 0, max: 45, step: 0.1, fallback: 15 },
];

function whatIfPanel(job) {
  // Start from the run's own values: the parameters the simulation actually used (summary.params),
  // then what the coach asked for (overrides, the athlete's mass).
  const params = job.params || {};
  const s = job.result_summary || {};
  const used = s.params || {};
  const p = { ...used, ...params, ...(params.overrides || {}) };
  if (params.athlete && typeof params.athlete.mass === "number") p.mass = params.athlete.mass;
  if (typeof p.cd_a !== "number" && typeof p.cd === "number" && typeof p.frontal_area === "number") p.cd_a = p.cd * p.frontal_area;
  const inputs = {};
  const figure = h("div", { class: "figure", id: "what-if-figure", role: "figure", "aria-label": "What-if result", hidden: true });
  const summary = h("div", { "aria-live": "polite" });
  const msg = h("div", {}, h("p", { class: "muted small" }, "Move a slider to re-run the stroke under other conditions."));
  // The engine's one parameter table (summary.what_if_parameters) names each slider and bounds it.
  const table = s.what_if_parameters || {};
  const rows = WHAT_IF.map((base) => {
    const def = table[base.key];
    const w = def ? {
      ...base,
      label: def.description ? def.description.charAt(0).toUpperCase() + def.description.slice(1) : base.label,
      unit: def.unit ?? base.unit,
      min: typeof def.min === "number" ? Math.max(base.min, def.min) : base.min,
      max: typeof def.max === "number" ? Math.min(base.max, def.max) : base.max,
    } : base;
    const known = typeof p[w.key] === "number";
    const start = known ? p[w.key] : w.fallback;
    const id = uid("wi");
    const input = h("input", {
      type: "range", id, min: Math.min(w.min, start), max: Math.max(w.max, start), step: w.step, value: start, "data-param": w.key,
    });
    const out = h("output", { for: id }, `${fmt(start, 4)}${w.unit ? ` ${w.unit}` : ""}`);
    // A range input snaps to its step grid (14.3° shows as 14.5): "unchanged" means at that snapped value.
    inputs[w.key] = { input, out, w, start, snapped: Number(input.value) };
    return h("div", { class: "slider-row" }, h("label", { for: id }, w.label, w.unit ? h("span", { class: "unit" }, ` (${w.unit})`) : null), input, out);
  });
  let seq = 0;
  let timer = 0;
  async function rerun() {
    // Only what the coach moved is sent: the rest stays exactly as in the stored run.
    const body = {};
    for (const [k, { input, snapped }] of Object.entries(inputs)) {
      if (Number(input.value) !== snapped) body[k] = Number(input.value);
    }
    const mine = ++seq;
    if (!Object.keys(body).length) {
      figure.hidden = true;
      mount(summary);
      mount(msg, h("p", { class: "muted small" }, "All sliders are at the run's values."));
      return;
    }
    mount(msg, loading("Re-running the stroke… (the first re-run of a result takes longest)"));
    try {
      const res = await post(`jobs/${job.id}/what-if`, body);
      if (mine !== seq) return;
      mount(msg);
      figure.hidden = false;
      // The server's figure overlays the stored run and the re-run.
      await drawFigure(figure, res.figure || { data: [], layout: {} });
      const { steady_state: ss, base_steady_state: base, warnings, ...rest } = res.summary || {};
      mount(summary, warningsBox(warnings), steadyTable(ss, base), kv(rest));
    } catch (err) {
      if (mine === seq) mount(msg, errorBox(err.message));
    }
  }
  for (const { input, out, w } of Object.values(inputs)) {
    input.addEventListener("input", () => {
      out.textContent = `${fmt(Number(input.value), 4)}${w.unit ? ` ${w.unit}` : ""}`;
      clearTimeout(timer);
      timer = setTimeout(rerun, 350);
    });
  }
  const reset = h("button", {
    type: "button", class: "secondary",
    onclick: () => {
      for (const { input, out, w, start } of Object.values(inputs)) { input.value = start; out.textContent = `${fmt(start, 4)}${w.unit ? ` ${w.unit}` : ""}`; }
      rerun();
    },
  }, "Back to the run's values");
  return h("section", { class: "card", id: "what-if", "aria-labelledby": "wi-title" },
    h("h2", { id: "wi-title" }, "What if…"),
    rows, h("div", { class: "row" }, reset), msg, figure, summary);
}

// ---- raw arrays (.npz) ---------------------------------------------------------------------------
/** The technique comparison in words: per recording the headline, each feature's verdict with its p, and
 *  the outlier cycles, which the coach can tick and leave out on a re-run (exclude_cycles). */
function comparisonCard(job, go) {
  const trials = (job.result_summary || {}).trials || [];
  const ticks = [];
  const blocks = trials.map((t) => {
    const verdicts = Object.entries(t.verdicts || {}).map(([k, v]) => {
      const effect = k === "distance" ? null : (t.feature_effect || {})[k];
      return h("li", {}, `${k.replaceAll("_", " ")}: ${v}${effect === null || effect === undefined ? "" : `, effect ${fmt(effect, 2)} SD`}`);
    });
    const outliers = (t.outlier_cycles || []).map((o) => {
      const id = uid("cycle");
      const box = h("input", { type: "checkbox", id, checked: true });
      ticks.push({ trial: t.trial_id, cycle: o.cycle, box });
      return h("li", {}, box, h("label", { for: id }, ` cycle ${o.cycle}: ${o.why}`));
    });
    const left = t.excluded_cycles || [];
    return h("div", { class: "comparison-trial", dataset: { trial: String(t.trial_id) } },
      h("h3", {}, t.name), h("p", {}, t.headline || ""), h("ul", {}, verdicts),
      outliers.length ? [h("p", { class: "small" }, "Outlier cycles (ticked ones are left out on a re-run):"), h("ul", {}, outliers)] : null,
      left.length ? h("p", { class: "muted small" }, `Left out in this run: cycle${left.length > 1 ? "s" : ""} ${left.join(", ")}`) : null);
  });
  const msg = h("div", { "aria-live": "polite" });
  const rerun = ticks.length && canWrite() ? h("button", {
    type: "button",
    onclick: async () => {
      const exclude = { ...(job.params.exclude_cycles || {}) };
      for (const tk of ticks) {
        if (!tk.box.checked) continue;
        const key = String(tk.trial);
        exclude[key] = [...new Set([...(exclude[key] || []), tk.cycle])].sort((a, b) => a - b);
      }
      try {
        const res = await post(`baselines/${job.params.baseline_id}/compare`, { trial_ids: job.trial_ids, params: { ...job.params, exclude_cycles: exclude } });
        go(`#/jobs/${res.id}`);
      } catch (err) { mount(msg, errorBox(err.message)); }
    },
  }, "Re-run without the ticked cycles") : null;
  const help = "How to read it: delta = session mean − baseline mean; effect = delta / SD of one baseline cycle; "
    + "z = delta / SE, the session mean judged by the spread of session means: SE = √(σb² + σw²/m + s²(session means)/G) "
    + "with G ≥ 2 baseline sessions (Student t, G − 1 df), or √(sx²/n + sy²/m) with one baseline session (Welch t; "
    + "day-to-day variation is then not known yet). \"changed\" means p < 0.05; the DTW distance is tested one-sided. "
    + "Amplitude = the angle after the cycle is registered in time to the baseline (landmark registration), timing = how "
    + "much earlier or later each part of the cycle comes (% of the cycle).";
  return h("section", { class: "card", id: "comparison", "aria-labelledby": "cmp-title" },
    h("h2", { id: "cmp-title" }, "What changed"), blocks, h("p", { class: "muted small" }, help),
    h("div", { class: "row" }, rerun), msg);
}

function isTime(name) {
  return /^(t|time|time_s|t_s)$/i.test(name);
}

/** Equal-length 1-D arrays as CSV text (time first). */
export function arraysCsv(arrays) {
  const cols = arrays.filter((a) => a.values && a.shape.length === 1);
  const n = Math.max(0, ...cols.map((a) => a.shape[0]));
  const same = cols.filter((a) => a.shape[0] === n).sort((a, b) => Number(isTime(b.name)) - Number(isTime(a.name)));
  const lines = [same.map((a) => (isTime(a.name) ? `${a.name} (s)` : a.name)).join(",")];
  for (let i = 0; i < n; i += 1) lines.push(same.map((a) => String(a.values[i])).join(","));
  return `${lines.join("\n")}\n`;
}

async function arraysSection(job, box) {
  mount(box, loading("Reading the result arrays…"));
  let arrays;
  try {
    arrays = await readNpz(await fetchBytes(`jobs/${job.id}/artifact`));
  } catch (err) {
    mount(box, errorBox(`The result arrays could not be read: ${err.message}`));
    return;
  }
  const numericArrays = arrays.filter((a) => a.values && a.shape.length > 0);
  if (!numericArrays.length) {
    mount(box, h("p", { class: "muted small" }, "The result file holds packed metadata only (no arrays to plot)."));
    return;
  }
  arrays = numericArrays;
  const stats = arrays.map((a) => {
    const finite = a.values ? a.values.filter(Number.isFinite) : [];
    return [a.name, a.shape.join(" × ") || "scalar", a.dtype,
      finite.length ? Math.min(...finite) : null, finite.length ? Math.max(...finite) : null];
  });
  const time = arrays.find((a) => isTime(a.name) && a.shape.length === 1 && a.values);
  const div = h("div", { class: "figure", "data-figure": "arrays", role: "figure", "aria-label": "Result arrays over time" });
  const csvBtn = h("button", {
    type: "button", class: "secondary", id: "arrays-csv",
    onclick: () => saveBlob(new Blob([arraysCsv(arrays)], { type: "text/csv" }), `job-${job.id}-${job.kind}-arrays.csv`),
  }, "⇩ Arrays as CSV");
  mount(box, h("div", { class: "row space" }, h("h3", {}, "Result arrays"), csvBtn),
    dataTable(["array", "shape", "type", "min", "max"], stats), time ? div : null);
  if (time) {
    const n = time.shape[0];
    const traces = arrays.filter((a) => a !== time && a.values && a.shape.length === 1 && a.shape[0] === n)
      .map((a) => ({ type: "scatter", mode: "lines", name: a.name, x: time.values, y: a.values }));
    await drawFigure(div, {
      data: traces,
      layout: {
        xaxis: { title: { text: "time (s)" } },
        yaxis: { title: { text: "value (SI units)" } },
        legend: { orientation: "h", y: 1.02, yanchor: "bottom", x: 0 },
      },
    });
  }
}

/** What the result rests on: the recordings it read (or the explicit reference stroke) and, for a
 * simulation, the athlete's height, mass and sex with where each value came from. */
async function restsOn(job, session) {
  const s = job.result_summary || {};
  let inputs = s.inputs_used;
  if (!inputs) {
    inputs = [];
    for (const id of job.trial_ids || []) {
      try { const t = await get(`trials/${id}`); inputs.push({ id, name: t.original_name, kind: t.kind }); } catch { inputs.push({ id, name: `recording ${id} (deleted)`, kind: "" }); }
    }
  }
  const items = inputs.length
    ? inputs.map((i) => h("li", {}, i.id && session ? h("a", { href: `#/sessions/${session.id}` }, i.name) : i.name))
    : [h("li", {}, "no recording")];
  const units = { height: "m", mass: "kg", sex: "" };
  const values = s.athlete_values ? Object.entries(s.athlete_values).map(([k, v]) =>
    [k.charAt(0).toUpperCase() + k.slice(1), `${fmt(v.value)}${units[k] ? ` ${units[k]}` : ""} (${v.source})`]) : [];
  return h("section", { class: "card rests-on", "aria-labelledby": "rests-on-title" },
    h("h2", { id: "rests-on-title" }, "What this result rests on"),
    h("p", { class: "small" }, "Recordings:"), h("ul", { class: "small", id: "inputs-used" }, items),
    values.length ? h("dl", { class: "kv small", id: "athlete-values" }, values.flatMap(([k, v]) => [h("dt", {}, k), h("dd", {}, v)])) : null);
}

export async function jobView(main, { params: [jobId], signal, go }) {
  mount(main, loading("Loading the result…"));
  const job = await get(`jobs/${jobId}`);
  let session = null;
  let athlete = null;
  if (job.trial_ids.length) {
    try {
      const trial = await get(`trials/${job.trial_ids[0]}`);
      session = await get(`sessions/${trial.session_id}`);
      athlete = await get(`athletes/${session.athlete_id}`);
    } catch { session = null; }
  }
  await jobKinds().catch(() => null); // the kind's title; its name if the list cannot be had
  if (signal.aborted) return;
  const name = kindTitle(job.kind);
  // team › athlete › session › job (a job that read no recording belongs to no session)
  const team = ((currentUser() || {}).team || {}).name || "Team";
  const crumbs = h("nav", { class: "crumbs", "aria-label": "Breadcrumb" }, h("a", { href: "#/athletes" }, team),
    session ? [" › ", h("a", { href: `#/athletes/${session.athlete_id}` }, athlete ? athlete.name : "Athlete"), " › ", h("a", { href: `#/sessions/${session.id}` }, `Session ${fmtDate(session.date)}`)] : null,
    " › ", h("span", { "aria-current": "page" }, `Job ${job.id}`));
  const head = h("div", {}, crumbs,
    h("div", { class: "row space" }, h("h1", {}, `${name} · job ${job.id}`), statusBadge(job.status)),
    h("p", { class: "muted small" }, `Started ${fmtDate(job.created_at)}${job.finished_at ? ` · finished ${fmtDate(job.finished_at)}` : ""}${job.retry_of ? ` · retry of job ${job.retry_of}` : ""}`));

  if (job.status !== "succeeded") {
    mount(main, head, jobPanel(job, { signal, showLink: false, onFinished: (end) => go(`#/jobs/${end.id}`) }),
      h("section", { class: "card" }, h("h2", {}, "Parameters"), kv(job.params)));
    return;
  }
  const figures = h("div", { id: "figures" }, loading("Loading the charts…"));
  const tables = h("div", { id: "tables" });
  const arrays = h("div", { id: "arrays" });
  const sciFigures = h("div", { id: "scientist-figures" });
  const sciTables = h("div", { id: "scientist-tables" });
  const log = h("pre", { class: "small", style: "white-space: pre-wrap" });
  const logDetails = h("details", {}, h("summary", {}, "Technical log"), log);
  logDetails.addEventListener("toggle", async () => {
    if (logDetails.open && !log.textContent) {
      try {
        const res = await fetch(`/api/v1/jobs/${job.id}/log`, { headers: { Authorization: `Bearer ${sessionStorage.getItem("xcski.token")}` } });
        log.textContent = res.ok ? (await res.text()) || "(empty)" : "The log is not available.";
      } catch { log.textContent = "The log is not available."; }
    }
  });
  const npzBtn = job.has_artifact ? h("button", {
    type: "button", class: "secondary",
    onclick: () => download(`jobs/${job.id}/artifact`, `job-${job.id}-${job.kind}.npz`).catch(() => {}),
  }, "⇩ Arrays (.npz)") : null;
  let headline = null;
  try { headline = await get(`jobs/${job.id}/headline`); } catch { headline = null; }
  if (signal.aborted) return;
  const s = job.result_summary || {};
  const scientist = h("details", { class: "card", id: "for-the-scientist" }, h("summary", {}, "For the scientist"),
    h("p", { class: "muted small" }, "Solver and method details, agreement statistics, the raw result summary (SI units: angles in radians, times in s) and the raw arrays."),
    ...(job.kind === "simulation" ? [...solverList(s), ...scientistParts(s)] : []),
    sciFigures, sciTables,
    h("h3", {}, "Raw result summary"), kv(s),
    h("h3", {}, "Parameters"), kv(job.params), h("div", { class: "row" }, npzBtn), logDetails,
    job.has_artifact ? h("div", {}, arrays) : null);
  mount(main, head,
    headlineCard(headline),
    figures,
    ...(job.kind === "simulation" ? simulationCards(s) : []),
    job.kind === "dtw_compare" ? comparisonCard(job, go) : null,
    tables,
    await restsOn(job, session),
    job.kind === "simulation" && canWrite() ? whatIfPanel(job) : null,
    scientist);
  const deferred = [];
  let folded = true;
  scientist.addEventListener("toggle", () => {
    if (scientist.open) folded = false;
    if (scientist.open) for (const draw of deferred.splice(0)) draw();
  });
  // The raw arrays (large) load when the scientist opens the fold, not for every coach.
  let arraysLoaded = false;
  scientist.addEventListener("toggle", () => {
    // Charts drawn while folded had no width: fit them now that they show.
    if (scientist.open) for (const gd of scientist.querySelectorAll(".js-plotly-plot")) window.Plotly?.Plots.resize(gd);
    if (scientist.open && !arraysLoaded && job.has_artifact && !signal.aborted) {
      arraysLoaded = true;
      arraysSection(job, arrays);
    }
  });
  const hadFigures = await figuresSection(job, figures, headline, sciFigures, deferred);
  if (!folded) for (const draw of deferred.splice(0)) draw();
  if (!hadFigures) mount(figures);
  await tablesSection(job, tables, sciTables);
}
