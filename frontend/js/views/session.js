// Session page: drag-and-drop upload of several recordings (progress per file, parsed metadata or
// the importer's message in place), the recordings table, analyses with live progress, report export.
import { canWrite, currentUser, del, download, get, post, uploadFile } from "../api.js";
import { empty, errorBox, fmt, fmtDate, h, loading, mount, openDialog, toast } from "../dom.js";
import { sessionDialog } from "../forms.js";
import { importOptionsForm } from "../import_options.js";
import { jobKinds, jobPanel, kindTitle, launcher, progressBar } from "../jobs.js";
import { previewCard } from "../preview.js";

const KIND_LABELS = {
  c3d: "Motion capture (c3d)",
  mvnx: "Xsens suit (MVNX)",
  imu_csv: "IMU (CSV)",
  binding_force: "Binding forces",
  button_log: "Pole push-button log",
  pole_force: "Pole force handle (CSV)",
};

/** The importer's summary as a few facts a coach can check at a glance. */
export function metaFacts(meta = {}) {
  const facts = [];
  if (meta.rate_hz !== undefined) facts.push(["Rate", `${fmt(meta.rate_hz)} Hz`]);
  if (meta.n_frames !== undefined) facts.push(["Frames", fmt(meta.n_frames)]);
  if (meta.duration_s !== undefined) facts.push(["Duration", `${fmt(meta.duration_s)} s`]);
  if (Array.isArray(meta.channels)) {
    const names = meta.channels.map((c) => (typeof c === "string" ? c : c.name));
    const shown = names.slice(0, 4).join(", ");
    facts.push(["Channels", `${names.length}${names.length ? ` (${shown}${names.length > 4 ? ", …" : ""})` : ""}`]);
  }
  return facts;
}

/** "acc unit m/s^2, rate 100" — the options a recording was imported with, in a line. */
export function describeOptions(options) {
  return Object.entries(options || {})
    .filter(([k]) => k !== "calibration")
    .map(([k, v]) => `${k.replace(/_/g, " ")} ${typeof v === "object" ? JSON.stringify(v) : v}`)
    .join(", ") || "no options";
}

function factsList(meta) {
  return h("dl", { class: "kv small" }, metaFacts(meta).flatMap(([k, v]) => [h("dt", {}, k), h("dd", {}, v)]));
}

export async function sessionView(main, { params: [sessionId], signal }) {
  mount(main, loading("Loading the session…"));
  const session = await get(`sessions/${sessionId}`);
  const athlete = await get(`athletes/${session.athlete_id}`);
  if (signal.aborted) return;
  const writer = canWrite();
  const selected = new Set();
  const trialsBox = h("div", { "aria-live": "polite" });
  const previewBox = h("div", { id: "previews" });
  const jobsBox = h("div", { id: "jobs" });
  const analysisBox = h("div", {});
  const reportMsg = h("div", {});
  let trials = [];

  const reportBtn = h("button", {
    type: "button", class: "secondary", id: "export-report",
    onclick: async () => {
      reportBtn.disabled = true;
      mount(reportMsg, loading("Preparing the report…"));
      try {
        const out = await download(`sessions/${sessionId}/report`, `session-${sessionId}-report.html`);
        mount(reportMsg, h("p", { class: "ok small" }, `Saved ${out.name}.`));
      } catch (err) {
        mount(reportMsg, errorBox(`The report could not be made: ${err.message}`));
      } finally {
        reportBtn.disabled = false;
      }
    },
  }, "⇩ Export session report (HTML)");

  const header = h("div", {},
    h("p", { class: "crumbs" }, h("a", { href: "#/athletes" }, "Athletes"), " › ",
      h("a", { href: `#/athletes/${athlete.id}` }, athlete.name)),
    h("div", { class: "row space" },
      h("h1", {}, `${athlete.name} · ${fmtDate(session.date)}`),
      h("div", { class: "row" },
        writer ? h("button", { type: "button", class: "secondary", onclick: () => sessionDialog(athlete.id, session, () => location.reload()) }, "Edit session") : null,
        writer ? h("button", { type: "button", class: "danger", id: "delete-session", onclick: () => deleteSession() }, "Delete session") : null,
        reportBtn)),
    reportMsg,
    h("p", { class: "muted" }, [session.technique, session.place,
      session.snow_temperature_c !== null ? `snow ${fmt(session.snow_temperature_c)} °C` : null,
      session.air_temperature_c !== null ? `air ${fmt(session.air_temperature_c)} °C` : null].filter(Boolean).join(" · ")),
    session.notes ? h("p", {}, session.notes) : null);

  function deleteSession() {
    const n = trials.length;
    openDialog(`Delete the session of ${fmtDate(session.date)}?`, h("div", {},
      h("p", {}, `The session, its ${n} ${n === 1 ? "recording" : "recordings"} and its ${jobCards.size} ${jobCards.size === 1 ? "analysis" : "analyses"} (with any other analysis that read only these recordings) will be deleted with their results.`),
      h("p", { class: "small" }, "Baselines built from these recordings stay; this cannot be undone.")), {
      submitText: "Delete session",
      onSubmit: async () => {
        await del(`sessions/${sessionId}`);
        toast("Session deleted.");
        location.hash = `#/athletes/${athlete.id}`;
      },
    });
  }

  // ---- upload ----
  let uploadCard = null;
  if (writer) {
    const input = h("input", { type: "file", id: "upload-input", multiple: true, class: "visually-hidden" });
    const kind = h("select", { id: "upload-kind" },
      h("option", { value: "" }, "detect automatically"),
      ...Object.entries(KIND_LABELS).map(([k, v]) => h("option", { value: k }, v)));
    const list = h("ul", { class: "upload-list", id: "upload-list", "aria-live": "polite" });
    const zone = h("div", { class: "dropzone", id: "dropzone" },
      h("p", {}, "Drop recordings here (several at once is fine)"),
      h("p", {}, "or ", h("label", { for: "upload-input", class: "button", tabindex: "0", role: "button",
        onkeydown: (ev) => { if (ev.key === "Enter" || ev.key === " ") { ev.preventDefault(); input.click(); } } }, "Choose files…")),
      input);
    const start = (files) => {
      for (const file of files) uploadOne(file, kind.value, list);
    };
    input.addEventListener("change", () => { start([...input.files]); input.value = ""; });
    zone.addEventListener("dragover", (ev) => { ev.preventDefault(); zone.classList.add("over"); });
    zone.addEventListener("dragleave", () => zone.classList.remove("over"));
    zone.addEventListener("drop", (ev) => {
      ev.preventDefault();
      zone.classList.remove("over");
      if (ev.dataTransfer && ev.dataTransfer.files.length) start([...ev.dataTransfer.files]);
    });
    uploadCard = h("section", { class: "card", "aria-labelledby": "upload-title" },
      h("h2", { id: "upload-title" }, "Upload recordings"),
      h("div", { class: "field", style: "max-width: 22rem" }, h("label", { for: "upload-kind" }, "File type"), kind),
      zone, list);
  }

  // One file: a row with its own progress bar, then the detected kind + metadata, or the error. A
  // file that only lacks import options (units, rate) gets the importer's questions as a form in its
  // row; submitting it sends the file again with them (they stay with the recording).
  async function uploadOne(file, kindHint, list, options = null, li = null) {
    const bar = progressBar(`Upload of ${file.name}`);
    const result = h("div", { class: "result" }, h("span", { class: "muted small" }, "Sending…"));
    const row = h("li", { "data-file": file.name }, h("strong", {}, file.name), bar.el, result);
    if (li) li.replaceWith(row); else list.append(row);
    li = row;
    const fields = { kind: kindHint };
    if (options) fields.options = JSON.stringify(options);
    const out = await uploadFile(sessionId, file, fields, (f) => {
      bar.set(f);
      if (f >= 1) mount(result, h("span", { class: "muted small" }, "Reading the file…"));
    });
    if (out.error && out.body && out.body.code === "import_options_needed" && Array.isArray(out.body.options)) {
      bar.set(1, "needs options");
      li.classList.add("needs-options");
      mount(result,
        h("p", { class: "small" }, h("strong", {}, "Not stored yet: "), out.error),
        importOptionsForm(out.body.options, {
          current: options || {},
          onSubmit: (values) => uploadOne(file, kindHint, list, { ...(options || {}), ...values }, li),
        }));
      const first = result.querySelector("select, input");
      if (first) first.focus();
      return;
    }
    if (out.error) {
      bar.set(1, "failed");
      li.classList.add("failed");
      mount(result, errorBox(`Not stored. ${out.error}`));
      return;
    }
    bar.set(1, "done");
    const t = out.body;
    mount(result,
      h("p", { class: "ok small" }, out.status === 200 ? "Already in this session (same file)." : "Stored. ",
        "Detected: ", h("strong", { class: "detected-kind", "data-kind": t.kind }, KIND_LABELS[t.kind] || t.kind),
        options ? h("span", { class: "muted" }, ` · imported with ${describeOptions(options)}`) : null),
      factsList(t.meta),
      h("button", { type: "button", class: "secondary", "data-preview-of": String(t.id), onclick: () => showPreview(t) }, "Show preview"));
    await loadTrials();
  }

  // ---- recordings ----
  async function loadTrials() {
    try {
      trials = await get(`sessions/${sessionId}/trials`);
    } catch (err) {
      mount(trialsBox, errorBox(err.message));
      return;
    }
    if (signal.aborted) return;
    if (trials.length === 0) {
      mount(trialsBox, empty(writer ? "No recordings yet: upload them above." : "No recordings in this session yet."));
      return;
    }
    mount(trialsBox, h("div", { class: "table-wrap" }, h("table", { id: "trials" },
      h("caption", {}, "Tick the recordings an analysis should use."),
      h("thead", {}, h("tr", {},
        h("th", { scope: "col" }, "Use"), h("th", { scope: "col" }, "File"), h("th", { scope: "col" }, "Type"),
        h("th", { scope: "col", class: "num" }, "Rate (Hz)"), h("th", { scope: "col", class: "num" }, "Duration (s)"),
        h("th", { scope: "col", class: "num hide-narrow" }, "Channels"), h("th", { scope: "col" }, "Actions"))),
      h("tbody", {}, trials.map((t) => {
        const box = h("input", { type: "checkbox", id: `use-trial-${t.id}`, checked: selected.has(t.id), "aria-label": `Use ${t.original_name}` });
        box.addEventListener("change", () => { if (box.checked) selected.add(t.id); else selected.delete(t.id); });
        const opts = t.meta.import_options;
        return h("tr", { "data-trial-id": String(t.id) },
          h("td", {}, box),
          h("td", {}, t.original_name, t.label ? h("span", { class: "muted small" }, ` · ${t.label}`) : null,
            opts ? h("span", { class: "muted small block" }, `imported with ${describeOptions(opts)}`) : null),
          h("td", {}, KIND_LABELS[t.kind] || t.kind),
          h("td", { class: "num" }, fmt(t.meta.rate_hz)),
          h("td", { class: "num" }, fmt(t.meta.duration_s)),
          h("td", { class: "num hide-narrow" }, Array.isArray(t.meta.channels) ? String(t.meta.channels.length) : "—"),
          h("td", { class: "actions" },
            h("button", { type: "button", class: "link", "aria-label": `Preview ${t.original_name}`, onclick: () => showPreview(t) }, "Preview"),
            writer && opts ? h("button", { type: "button", class: "link", "aria-label": `Import options of ${t.original_name}`, onclick: () => changeOptions(t) }, "Import options") : null,
            h("button", {
              type: "button", class: "link", "aria-label": `Download ${t.original_name}`,
              onclick: () => download(`trials/${t.id}/download`, t.original_name).catch((err) => toast(err.message)),
            }, "Download"),
            writer ? h("button", { type: "button", class: "link danger", "aria-label": `Delete ${t.original_name}`, onclick: () => deleteTrial(t) }, "Delete") : null));
      })))));
    markOutdated();
  }

  function showPreview(t) {
    const open = previewBox.querySelector(`[data-preview="${t.id}"]`);
    if (open) { open.scrollIntoView({ block: "start" }); return; }
    const card = previewCard(t);
    previewBox.prepend(card);
    card.scrollIntoView({ block: "start" });
  }

  // The importer's questions for a stored recording, pre-filled with what it was read with; on submit
  // the stored file is read again with the new values (the analyses of the old import are outdated).
  async function changeOptions(t) {
    let asked;
    try { asked = await get(`trials/${t.id}/import-options`); } catch (err) { toast(err.message); return; }
    const msg = h("div", { "aria-live": "polite" });
    const form = importOptionsForm(asked.options, {
      current: asked.current,
      submitText: "Import again with these options",
      onSubmit: async (values) => {
        try {
          await post(`trials/${t.id}/reimport`, { options: values });
        } catch (err) {
          mount(msg, errorBox(`Not changed: ${err.message}`));
          return;
        }
        dlg.close(); dlg.remove();
        toast(`${t.original_name} imported again.`);
        await loadTrials();
      },
    });
    const cancel = h("button", { type: "button", class: "secondary", onclick: () => { dlg.close(); dlg.remove(); } }, "Cancel");
    const dlg = h("dialog", { "aria-label": `Import options of ${t.original_name}` },
      h("h2", {}, `Import options: ${t.original_name}`),
      h("p", { class: "small" }, "Analyses already made from this recording keep their results and are marked as made from the old import."),
      form, msg, cancel);
    document.body.append(dlg);
    dlg.showModal();
  }

  function deleteTrial(t) {
    const using = [...jobCards.values()].filter((j) => (j.trial_ids || []).includes(t.id));
    const only = using.filter((j) => j.trial_ids.length === 1);
    const body = h("div", {},
      h("p", {}, `${t.original_name} and its stored file will be deleted.`),
      only.length ? h("p", {}, `${only.length} ${only.length === 1 ? "analysis uses" : "analyses use"} only this recording and will be deleted with ${only.length === 1 ? "its" : "their"} results.`) : null,
      using.length > only.length ? h("p", {}, `${using.length - only.length} ${using.length - only.length === 1 ? "analysis" : "analyses"} that also used other recordings will stay.`) : null,
      h("p", { class: "small" }, "This cannot be undone."));
    openDialog(`Delete ${t.original_name}?`, body, {
      submitText: "Delete",
      onSubmit: async () => {
        await del(`trials/${t.id}`);
        selected.delete(t.id);
        for (const j of only) {
          jobCards.delete(j.id);
          const card = jobsBox.querySelector(`[data-job-id="${j.id}"]`);
          if (card) card.remove();
        }
        const pv = previewBox.querySelector(`[data-preview="${t.id}"]`);
        if (pv) pv.remove();
        toast(`Deleted ${t.original_name}.`);
        await loadTrials();
      },
    });
  }

  // An analysis submitted before one of its recordings was imported again used the old import.
  function markOutdated() {
    const reimported = new Map(trials.filter((t) => t.meta.reimported_at).map((t) => [t.id, Date.parse(t.meta.reimported_at)]));
    for (const [id, job] of jobCards) {
      const card = jobsBox.querySelector(`[data-job-id="${id}"]`);
      if (!card) continue;
      const stale = (job.trial_ids || []).filter((tid) => reimported.has(tid) && Date.parse(job.created_at) < reimported.get(tid));
      const old = card.querySelector(".outdated");
      if (old) old.remove();
      if (stale.length) {
        const names = stale.map((tid) => (trials.find((t) => t.id === tid) || {}).original_name).filter(Boolean);
        card.prepend(h("p", { class: "outdated small" }, `Outdated: made before ${names.join(", ")} was imported again with other options. Run it again for results from the new import.`));
      }
    }
  }

  // ---- analyses ----
  const jobIds = new Set();
  const jobCards = new Map(); // id → job, for what a delete takes along and the outdated marks
  function addJob(job, { top = true } = {}) {
    if (jobIds.has(job.id)) return;
    jobIds.add(job.id);
    jobCards.set(job.id, job);
    const panel = jobPanel(job, {
      signal, inputsOf, onRunAgain: runAgain,
      onDeleted: (j) => {
        jobCards.delete(j.id);
        toast(`Deleted job ${j.id}.`);
        if (!jobsBox.querySelector(".job-panel")) mount(jobsBox, empty("No analyses for this session yet."));
      },
    });
    if (top) jobsBox.prepend(panel); else jobsBox.append(panel);
    if (jobsBox.querySelector(".empty")) jobsBox.querySelector(".empty").remove();
  }

  // Names of recordings a job read that are not in this session (a baseline's member of another
  // session): looked up once; a 404 means the recording was deleted.
  const otherNames = new Map();
  function inputsOf(ids) {
    return ids.map((id) => (trials.find((t) => t.id === id) || {}).original_name || otherNames.get(id) || `recording ${id}`);
  }
  async function nameOthers(jobs) {
    const unknown = [...new Set(jobs.flatMap((j) => j.trial_ids || []))].filter((id) => !trials.some((t) => t.id === id) && !otherNames.has(id));
    for (const id of unknown.slice(0, 50)) {
      try { otherNames.set(id, `${(await get(`trials/${id}`)).original_name} (another session)`); } catch { otherNames.set(id, `recording ${id} (deleted)`); }
    }
  }

  // "Run again with changes": the job's recordings ticked and its launch form open, filled with the
  // parameters it ran with, to change before Run (Retry would repeat a deterministic failure).
  let launch = null;
  async function runAgain(job) {
    selected.clear();
    for (const id of job.trial_ids || []) if (trials.some((t) => t.id === id)) selected.add(id);
    await loadTrials();
    if (launch) launch(job.kind, job.params || {});
  }

  // Every job started for this session, those that read no recording too (a reference-stroke
  // simulation); a comparison across sessions is on the athlete page.
  async function loadJobs() {
    let jobs = [];
    try { jobs = (await get("jobs", { session_id: session.id, limit: 200 })).items; } catch (err) { mount(jobsBox, errorBox(err.message)); return; }
    await nameOthers(jobs);
    if (signal.aborted) return;
    if (jobs.length === 0 && jobIds.size === 0) mount(jobsBox, empty("No analyses for this session yet."));
    for (const j of jobs) addJob(j, { top: false });
    markOutdated();
  }

  // What each analysis reads, so the form says before Run which ticked recordings it will use and
  // why the others do not qualify (the server checks the same when the job is submitted).
  const INPUTS = {
    simulation: { need: ["binding_force"], may: ["c3d"],
      what: "binding forces (needed; or tick “Reference stroke” for the thesis's synthetic stroke) and optionally a c3d with leg markers" },
    dtw_compare: { need: [], may: ["c3d", "mvnx", "imu_csv"], what: "recordings with the baseline's signal (c3d, MVNX or IMU)" },
    pole_analysis: { need: ["imu_csv"], may: ["button_log", "pole_force"], what: "a grip IMU (needed), optionally a tip IMU, a button log and a force handle" },
  };
  function inputsNote(kind) {
    const spec = INPUTS[kind];
    if (!spec) return null;
    const ticked = trials.filter((t) => selected.has(t.id));
    const ok = ticked.filter((t) => spec.need.includes(t.kind) || spec.may.includes(t.kind));
    const not = ticked.filter((t) => !ok.includes(t));
    const missing = spec.need.filter((k) => !ticked.some((t) => t.kind === k));
    return h("div", { class: "inputs-note small", "data-inputs-for": kind },
      h("p", {}, `Reads ${spec.what}.`),
      h("p", {}, ok.length ? `Will use: ${ok.map((t) => t.original_name).join(", ")}.` : "No usable recording is ticked yet."),
      not.length ? h("p", { class: "error" }, `Not usable here: ${not.map((t) => `${t.original_name} (${KIND_LABELS[t.kind] || t.kind})`).join(", ")}.`) : null,
      missing.length ? h("p", { class: "hint guess" }, `Missing: ${missing.map((k) => KIND_LABELS[k] || k).join(", ")}.`) : null);
  }

  async function buildAnalyses() {
    if (!writer) { mount(analysisBox, h("p", { class: "muted" }, "Viewer accounts can open results but not start analyses.")); return; }
    mount(analysisBox, loading("Loading the analyses this server runs…"));
    let kinds;
    try { kinds = await jobKinds(); } catch (err) { mount(analysisBox, errorBox(err.message)); return; }
    const byKind = Object.fromEntries(kinds.map((k) => [k.kind, k]));
    const formBox = h("div", { id: "job-form" });
    const chosen = () => [...selected];
    const buttons = [];
    const compareWith = {};
    launch = (kind, params) => {
      const info = byKind[kind];
      if (!info) { toast(`This server no longer runs ${kind}.`); return; }
      if (kind === "dtw_compare") { compareWith.params = params; document.querySelector('button[data-kind="dtw_compare"]').click(); return; }
      open(info, { params });
    };
    const open = (info, opts = {}) => {
      const heading = h("h3", {}, info.title);
      if (opts.params) info = { ...info, defaults: { ...(info.defaults || {}), ...opts.params } };
      mount(formBox, heading, opts.params ? h("p", { class: "small" }, "Filled in with the parameters of the earlier run: change what should differ, then Run.") : null,
        inputsNote(info.kind), opts.before || null, launcher(info, {
        trialIds: chosen, sessionId: session.id, onStarted: (job) => { addJob(job); mount(formBox); toast(`Started: ${kindTitle(job.kind)}`); }, ...opts,
      }));
      heading.tabIndex = -1;
      heading.focus();
    };
    // The pole power P = F_prop·v needs a speed: offer the mean speed of this session's latest succeeded
    // simulation (the server checks that the job read this session's recordings), else say how to give one.
    const speedOffer = async (info) => {
      let sims = [];
      try {
        const page = await get("jobs", { kind: "simulation", status: "succeeded", limit: 100 });
        const mine = new Set(trials.map((t) => t.id));
        sims = page.items.filter((j) => (j.trial_ids || []).some((id) => mine.has(id))
          && Number.isFinite((j.result_summary || {}).mean_speed));
      } catch { /* no offer; a typed speed still works */ }
      if (!sims.length) {
        return h("p", { class: "small", "data-speed-offer": "none" },
          "Power needs a speed: type one (m/s), or run a simulation of this session first to use its mean speed.");
      }
      const sim = sims[0];
      const v = sim.result_summary.mean_speed;
      return h("p", { class: "small", "data-speed-offer": String(sim.id) },
        `This session's simulation (job ${sim.id}) found a mean speed of ${v.toFixed(2)} m/s. `,
        h("button", { type: "button", class: "secondary",
          onclick: () => open(info, { params: { speed_from_job: sim.id },
            before: h("p", { class: "small" }, `Power will use ${v.toFixed(2)} m/s, the mean speed of simulation job ${sim.id} (a typed speed wins).`) }) },
        "Use it for the power"));
    };
    const admin = (currentUser() || { coach: {} }).coach.role === "admin";
    for (const kind of ["simulation", "dtw_compare", "pole_analysis", "selftest"]) {
      const info = byKind[kind];
      if (!info) continue;
      if (kind === "selftest" && !admin) continue; // admin-only (the server lists it only to admins too)
      const label = kind === "dtw_compare" ? "Compare with baseline" : kind === "simulation" ? "Run simulation"
        : kind === "pole_analysis" ? "Analyse poles" : "Run self-test";
      buttons.push(h("button", {
        type: "button", class: kind === "selftest" ? "secondary" : "", "data-kind": kind,
        onclick: async () => {
          if (kind === "pole_analysis") { open(info, { before: await speedOffer(info) }); return; }
          if (kind !== "dtw_compare") { open(info); return; }
          // A comparison needs a baseline of this athlete: choose it, then compare the ticked trials.
          let baselines = [];
          try { baselines = await get(`athletes/${athlete.id}/baselines`); } catch (err) { mount(formBox, errorBox(err.message)); return; }
          if (!baselines.length) {
            mount(formBox, empty(`${athlete.name} has no baseline yet. Build one on the athlete page first.`));
            return;
          }
          const again = compareWith.params;
          compareWith.params = null;
          const sel = h("select", { id: "compare-baseline" }, baselines.map((b) => h("option", {
            value: String(b.id), selected: again && Number(again.baseline_id) === b.id }, `${b.name} (${b.signal})`)));
          open(info, {
            params: again || undefined,
            before: h("div", { class: "field" }, h("label", { for: "compare-baseline" }, "Baseline"), sel),
            hidden: ["baseline_id"],
            start: (params, ids) => post(`baselines/${sel.value}/compare`, { trial_ids: ids, params }),
          });
        },
      }, label));
    }
    mount(analysisBox,
      buttons.length ? h("div", { class: "row", role: "group", "aria-label": "Start an analysis" }, buttons)
        : empty("This server runs no analyses yet."),
      formBox);
  }

  mount(main, header, uploadCard,
    h("section", { class: "card", "aria-labelledby": "trials-title" }, h("h2", { id: "trials-title" }, "Recordings"), trialsBox),
    previewBox,
    h("section", { class: "card", "aria-labelledby": "analyses-title" }, h("h2", { id: "analyses-title" }, "Analyses"), analysisBox,
      h("h3", {}, "Jobs"), jobsBox));
  mount(trialsBox, loading("Loading recordings…"));
  await loadTrials();
  await buildAnalyses();
  await loadJobs();
}
