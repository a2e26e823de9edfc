// Live job progress (server-sent events read through fetch), cancel, retry, and the launcher with
// a parameter form generated from the job kind's schema and defaults.
import { canWrite, del, followJob, get, getText, post } from "./api.js";
import { errorBox, h, mount, openDialog } from "./dom.js";
import { paramsForm } from "./forms.js";

// Kind titles come from the server (/job-kinds), the one place that names the kinds.
const kindTitles = {};
/** The title of a job kind once jobKinds() has answered; the kind's name until then. */
export function kindTitle(kind) {
  return kindTitles[kind] || kind;
}

const STATUS_WORDS = {
  queued: "Waiting for a free worker…",
  running: "Running",
  succeeded: "Finished",
  failed: "Failed",
  cancelled: "Cancelled",
};

let kindsCache = null;
// Per kind, the parameters' schema (coach words: title, x-unit, x-choices) for the "with …" line.
const kindParams = {};
/** Job kinds this server runs: [{kind, title, params_schema, defaults}]. */
export async function jobKinds() {
  if (!kindsCache) {
    kindsCache = get("job-kinds")
      .then((kinds) => {
        for (const k of kinds) {
          kindTitles[k.kind] = k.title;
          kindParams[k.kind] = (k.params_schema && k.params_schema.properties) || {};
        }
        return kinds;
      })
      .catch((err) => { kindsCache = null; throw err; });
  }
  return kindsCache;
}

export function statusBadge(status) {
  return h("span", { class: `badge ${status}`, "data-status": status }, status);
}

/** A progress bar with role=progressbar (screen readers) and a visible percentage. */
export function progressBar(label) {
  const bar = h("div", { class: "bar" });
  const pct = h("span", { class: "pct" }, "0 %");
  const el = h("div", {
    class: "progress", role: "progressbar", "aria-label": label,
    "aria-valuemin": "0", "aria-valuemax": "100", "aria-valuenow": "0",
  }, bar, pct);
  return {
    el,
    set(fraction, state = "") {
      const v = Math.max(0, Math.min(100, Math.round(fraction * 100)));
      bar.style.width = `${v}%`;
      pct.textContent = `${v} %`;
      el.setAttribute("aria-valuenow", String(v));
      el.classList.toggle("done", state === "done");
      el.classList.toggle("failed", state === "failed");
    },
  };
}

/**
 * A panel that follows one job live: status, stage text, progress bar, cancel while running,
 * retry after failure or cancel, a link to the result when it succeeded.
 * onFinished(job) is called once the job (or its retry) ends.
 */
/** "a.c3d, b.csv" — the recordings a job read, by name where the page knows them. */
function inputsLine(j, inputsOf) {
  const ids = j.trial_ids || [];
  if (!ids.length) return "no recording";
  const names = inputsOf ? inputsOf(ids) : [];
  return names.length ? names.join(", ") : `${ids.length} ${ids.length === 1 ? "recording" : "recordings"}`;
}

/** "mu 0.05, n strokes 30" — the parameters a job was given (all of them: they decide the result). */
function paramsLine(params, kind) {
  const shown = Object.entries(params || {}).filter(([, v]) => v !== null && v !== undefined && typeof v !== "object");
  if (!shown.length) return "the defaults";
  const words = shown.slice(0, 8).map(([k, v]) => {
    const p = (kindParams[kind] || {})[k] || {};
    const name = p.title ? p.title.charAt(0).toLowerCase() + p.title.slice(1) : k.replace(/_/g, " ");
    const value = (p["x-choices"] && p["x-choices"][String(v)]) || (typeof v === "boolean" ? (v ? "yes" : "no") : String(v));
    const unit = p["x-unit"] ? (["°", "%"].includes(p["x-unit"]) ? p["x-unit"] : ` ${p["x-unit"]}`) : "";
    return `${name}: ${value}${typeof v === "number" ? unit : ""}`;
  });
  return words.join(", ") + (shown.length > 8 ? `, … (${shown.length} in all)` : "");
}

export function jobPanel(job, { signal, onFinished, showLink = true, inputsOf, onRunAgain, onDeleted } = {}) {
  const title = h("strong", {}, `${kindTitle(job.kind)} · job ${job.id}`);
  jobKinds().then(() => {
    title.textContent = `${kindTitle(job.kind)} · job ${job.id}`;
    if (current) show(current); // the "with …" line in the form's words
  }, () => {});
  const badge = h("span", {});
  const stage = h("span", { class: "stage muted", "aria-live": "polite" });
  const bar = progressBar(`Progress of job ${job.id}`);
  const actions = h("div", { class: "row" });
  const message = h("div", {});
  const used = h("p", { class: "small muted job-used" });
  // The technical log, for the scientist: stages with their times and what the engine reported,
  // re-read every second while the job runs and the log is open.
  const logText = h("pre", { class: "small job-log", tabindex: "0", "aria-label": `Technical log of job ${job.id}` });
  const logBox = h("details", { class: "job-log-box" }, h("summary", {}, "Technical log"), logText);
  let logTimer = 0;
  async function readLog() {
    clearTimeout(logTimer);
    if (!logBox.open) return;
    try { logText.textContent = (await getText(`jobs/${job.id}/log`)).trim() || "(nothing logged yet)"; } catch (err) { logText.textContent = err.message; }
    if (logBox.open && !["succeeded", "failed", "cancelled"].includes(current.status) && !(signal && signal.aborted)) {
      logTimer = setTimeout(readLog, 1000);
    }
  }
  logBox.addEventListener("toggle", readLog);
  const panel = h("div", { class: "card job-panel", "data-job-id": String(job.id) },
    h("div", { class: "row space" }, title, badge), used, bar.el, h("div", { class: "row" }, stage), message, actions, logBox);
  let current = job;
  let finished = false;

  function show(j) {
    current = j;
    mount(badge, statusBadge(j.status));
    const words = STATUS_WORDS[j.status] || j.status;
    stage.textContent = j.status === "running" && j.stage ? `${words}: ${j.stage}` : words;
    bar.set(j.status === "succeeded" ? 1 : j.progress || 0, j.status === "succeeded" ? "done" : j.status === "failed" ? "failed" : "");
    used.textContent = `On ${inputsLine(j, inputsOf)} with ${paramsLine(j.params, j.kind)}.`;
    // A failed job in one sentence: what ran on what, why it stopped, and what to do about it (the
    // same inputs and parameters fail the same way again, so the way out is to change them).
    const what = `${kindTitle(j.kind)} on ${inputsLine(j, inputsOf)} with ${paramsLine(j.params, j.kind)}`;
    const why = String(j.error || "no reason was given").replace(/\.$/, "");
    mount(message, j.status === "failed"
      ? errorBox(`${what} stopped: ${why}. Change the recordings or parameters with “Run again with changes”, or open the technical log on the job page.`)
      : null);
    const buttons = [];
    if (canWrite() && (j.status === "queued" || j.status === "running")) {
      buttons.push(h("button", {
        type: "button", class: "danger",
        onclick: async (ev) => {
          ev.target.disabled = true;
          try { show(await post(`jobs/${j.id}/cancel`)); } catch (err) { mount(message, errorBox(err.message)); ev.target.disabled = false; }
        },
      }, "Cancel"));
    }
    if (canWrite() && (j.status === "failed" || j.status === "cancelled")) {
      buttons.push(h("button", {
        type: "button", class: "secondary",
        onclick: async (ev) => {
          ev.target.disabled = true;
          try {
            const again = await post(`jobs/${j.id}/retry`);
            const next = jobPanel(again, { signal, onFinished, showLink });
            panel.replaceWith(next);
          } catch (err) { mount(message, errorBox(err.message)); ev.target.disabled = false; }
        },
      }, j.status === "failed" ? "Retry as it was" : "Retry"));
    }
    if (canWrite() && onRunAgain && ["succeeded", "failed", "cancelled"].includes(j.status)) {
      buttons.push(h("button", { type: "button", class: "secondary", onclick: () => onRunAgain(j) }, "Run again with changes"));
    }
    if (showLink && j.status === "succeeded") buttons.push(h("a", { class: "button", href: `#/jobs/${j.id}` }, "Open result"));
    if (canWrite() && ["succeeded", "failed", "cancelled"].includes(j.status)) {
      buttons.push(h("button", { type: "button", class: "link danger", "aria-label": `Delete job ${j.id}`, onclick: () => confirmDelete(j) }, "Delete"));
    }
    mount(actions, buttons);
  }

  // What goes with a job: its result files and, for a comparison, its points on the evolution
  // chart; a baseline it built stays (the athlete page deletes baselines).
  function confirmDelete(j) {
    const also = j.kind === "dtw_compare" ? " Its points leave the technique-evolution chart."
      : j.kind === "baseline_build" ? " The baseline it built stays; delete that on the athlete page." : "";
    openDialog(`Delete ${kindTitle(j.kind).toLowerCase()} · job ${j.id}?`,
      h("p", {}, `The job and its results will be deleted.${also} The recordings stay.`), {
        submitText: "Delete job",
        onSubmit: async () => {
          await del(`jobs/${j.id}`);
          panel.remove();
          if (onDeleted) onDeleted(j);
        },
      });
  }

  show(job);
  if (!["succeeded", "failed", "cancelled"].includes(job.status)) {
    followJob(job.id, show, signal).then((end) => {
      if (end) show(end);
      readLog(); // the last lines (done, or why it failed)
      if (!finished && end && onFinished) { finished = true; onFinished(end); }
    }).catch((err) => { if (!signal || !signal.aborted) mount(message, errorBox(err.message)); });
  }
  return panel;
}

/**
 * A "Run …" form for one job kind: the schema-generated parameters, and a Run button that starts
 * the job with the chosen recordings (trialIds() → ids) and hands the created job to onStarted.
 */
export function launcher(kindInfo, { trialIds, onStarted, hidden = [], extra = {}, start, sessionId } = {}) {
  const form = paramsForm(kindInfo.params_schema, kindInfo.defaults, { hidden });
  const message = h("div", { "aria-live": "assertive" });
  const run = h("button", { type: "submit" }, "Run");
  const el = h("form", { class: "launcher", novalidate: true, "data-kind": kindInfo.kind, "aria-label": `Parameters: ${kindInfo.title}` },
    form.element, message, h("div", { class: "row" }, run));
  el.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    mount(message);
    let params;
    try { params = { ...form.values(), ...(typeof extra === "function" ? extra() : extra) }; } catch (err) { mount(message, errorBox(err.message)); return; }
    run.disabled = true;
    try {
      const ids = trialIds ? trialIds() : [];
      const job = start ? await start(params, ids) : await post("jobs", { kind: kindInfo.kind, params, trial_ids: ids, ...(sessionId ? { session_id: sessionId } : {}) });
      onStarted(job);
    } catch (err) {
      mount(message, errorBox(err.message));
    } finally {
      run.disabled = false;
    }
  });
  return el;
}
