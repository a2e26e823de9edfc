// Athlete page: details, sessions timeline, baselines (build from chosen trials), and the
// technique-evolution chart (distance to the baseline per session; click a point → that session).
import { canWrite, del, download, get, patch, post } from "../api.js";
import { empty, errorBox, fmt, fmtDate, h, loading, mount, openDialog, toast, uid } from "../dom.js";
import { athleteDialog, paramsForm, sessionDialog } from "../forms.js";
import { jobKinds, jobPanel, kindTitle, statusBadge } from "../jobs.js";
import { drawFigure } from "../plots.js";

const FEATURE_WORDS = {
  peak: "peak", peak_timing: "peak timing (cycle fraction)", range_of_motion: "range of motion", cycle_time: "cycle time (s)",
};

/** Key features per session with their z-score against the baseline's own spread (ch. 4). */
// Angles are radians inside; shown in degrees (DESIGN: degrees only at the edges).
const ANGLE_FEATURES = new Set(["peak", "range_of_motion"]);

function featuresTable(points, unit) {
  const names = [...new Set(points.flatMap((p) => Object.keys(p.features || {})))];
  const toDeg = unit === "rad";
  const shown = (n, v) => (toDeg && ANGLE_FEATURES.has(n) && typeof v === "number" ? (v * 180) / Math.PI : v);
  const head = (n) => {
    const base = FEATURE_WORDS[n] || n.replace(/_/g, " ");
    if (!ANGLE_FEATURES.has(n)) return base;
    return toDeg ? `${base} (°)` : unit ? `${base} (${unit})` : base;
  };
  const z = (v) => (typeof v === "number" && Number.isFinite(v) ? ` (z ${fmt(v, 2)})` : "");
  return h("div", { class: "table-wrap" }, h("table", {},
    h("caption", {}, "Per session: distance to the baseline and key features (z = how many baseline SDs away)"),
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "Session"), h("th", { scope: "col", class: "num" }, "Distance"),
      names.map((n) => h("th", { scope: "col", class: "num" }, head(n))))),
    h("tbody", {}, points.map((p) => h("tr", {},
      h("td", {}, h("a", { href: `#/sessions/${p.session_id}` }, fmtDate(p.date))),
      h("td", { class: "num" }, `${fmt(p.distance, 3)}${z(p.distance_z)}`),
      names.map((n) => h("td", { class: "num" }, `${fmt(shown(n, (p.features || {})[n]), 3)}${z((p.feature_z || {})[n])}`)))))));
}

export async function athleteView(main, { params: [athleteId], signal, go }) {
  mount(main, loading("Loading the athlete…"));
  const athlete = await get(`athletes/${athleteId}`);
  const sessionsPage = await get("sessions", { athlete_id: athleteId, limit: 500 });
  if (signal.aborted) return;
  const sessions = sessionsPage.items;
  const writer = canWrite();

  const facts = [
    ["Sex", athlete.sex || "—"], ["Born", athlete.birth_year ?? "—"],
    ["Height", athlete.height_m ? `${fmt(athlete.height_m)} m` : "—"],
    ["Body mass", athlete.mass_kg ? `${fmt(athlete.mass_kg)} kg` : "—"],
    ["Sessions", String(athlete.session_count)],
  ];
  const header = h("div", {},
    h("p", { class: "crumbs" }, h("a", { href: "#/athletes" }, "Athletes")),
    h("div", { class: "row space" }, h("h1", {}, athlete.name, athlete.archived ? h("span", { class: "badge", id: "archived-badge" }, " archived") : null),
      h("div", { class: "row" },
        h("a", { class: "button secondary", href: `#/compare?athlete=${athlete.id}`, id: "compare-sessions" }, "Compare sessions"),
        writer ? [
        h("button", { type: "button", class: "secondary", onclick: () => athleteDialog(athlete, () => go(location.hash)) }, "Edit athlete"),
        h("button", { type: "button", id: "new-session", onclick: () => sessionDialog(athlete.id, null, (s) => go(`#/sessions/${s.id}`)) }, "+ New session"),
        h("button", { type: "button", class: "secondary", id: "archive-athlete", onclick: () => archiveAthlete() }, athlete.archived ? "Bring back to the roster" : "Archive athlete"),
        h("button", { type: "button", class: "danger", id: "delete-athlete", onclick: () => deleteAthlete() }, "Delete athlete")]
        : null)),
    athlete.archived ? h("p", { class: "hint" }, `${athlete.name} is archived: hidden from the roster, with every session, baseline and result kept.`) : null,
    h("dl", { class: "kv" }, facts.flatMap(([k, v]) => [h("dt", {}, k), h("dd", {}, v)])),
    athlete.notes ? h("p", {}, athlete.notes) : null);

  // Archive: off the roster (left the team, a season out), everything kept; the roster's
  // "Archived athletes" lists them and this button brings one back.
  function archiveAthlete() {
    const archive = !athlete.archived;
    openDialog(archive ? `Archive ${athlete.name}?` : `Bring ${athlete.name} back to the roster?`,
      h("p", {}, archive ? `${athlete.name} leaves the roster; sessions, recordings, baselines and results are all kept and the athlete can be brought back at any time.`
        : `${athlete.name} will be listed on the roster again.`), {
        submitText: archive ? "Archive" : "Bring back",
        onSubmit: async () => {
          await patch(`athletes/${athlete.id}`, { archived: archive });
          toast(archive ? `${athlete.name} archived.` : `${athlete.name} is back on the roster.`);
          go(location.hash);
        },
      });
  }

  function deleteAthlete() {
    const recordings = sessions.reduce((n, s) => n + (s.trial_count || 0), 0);
    openDialog(`Delete ${athlete.name}?`, h("div", {},
      h("p", {}, `${athlete.name}, ${sessions.length} ${sessions.length === 1 ? "session" : "sessions"}, ${recordings} ${recordings === 1 ? "recording" : "recordings"}, every baseline and every analysis of these recordings will be deleted with their results.`),
      h("p", { class: "small" }, "This cannot be undone.")), {
      submitText: `Delete ${athlete.name}`,
      onSubmit: async () => {
        await del(`athletes/${athlete.id}`, { confirm: "true" });
        toast(`Deleted ${athlete.name}.`);
        go("#/athletes");
      },
    });
  }

  // ---- sessions timeline ----
  const timeline = sessions.length === 0
    ? empty(writer ? "No sessions yet. Create one with “New session”." : "No sessions yet.")
    : h("ol", { class: "timeline", id: "sessions" }, sessions.map((s) => h("li", {},
      h("a", { href: `#/sessions/${s.id}` }, fmtDate(s.date)),
      h("span", { class: "muted" }, ` · ${[s.technique, s.place].filter(Boolean).join(" · ")} · ${s.trial_count} recording${s.trial_count === 1 ? "" : "s"}`))));

  // ---- evolution ----
  const evoSelect = h("select", { id: "evolution-signal" });
  // Which baseline the trend is measured against: the server's default is the newest baseline that
  // has comparisons; the coach can pick any other of this signal (its name is in the chart title).
  const evoBaseline = h("select", { id: "evolution-baseline" });
  const evoBaselineField = h("div", { class: "field", style: "max-width: 22rem", hidden: true },
    h("label", { for: "evolution-baseline" }, "Baseline"), evoBaseline);
  const evoFigure = h("div", { class: "figure", id: "evolution-figure", role: "figure", "aria-label": "Technique evolution chart" });
  const evoMsg = h("div", {});
  const evoTable = h("div", { id: "evolution-table" });
  const evoCsv = h("button", { type: "button", class: "secondary", disabled: true }, "⇩ CSV");
  const evoCard = h("section", { class: "card", "aria-labelledby": "evo-title" },
    h("div", { class: "row space" }, h("h2", { id: "evo-title" }, "Technique evolution"), evoCsv),
    h("div", { class: "row" },
      h("div", { class: "field", style: "max-width: 22rem" }, h("label", { for: "evolution-signal" }, "Signal"), evoSelect),
      evoBaselineField),
    evoMsg, evoFigure, evoTable,
    h("p", { class: "muted small" }, "Distance of each session to the baseline (lower is closer to the athlete's reference technique). Click a point to open that session."));

  async function loadEvolution({ keepBaseline = false } = {}) {
    const sig = evoSelect.value;
    if (!sig) return;
    mount(evoMsg, loading("Loading the evolution…"));
    try {
      const query = { signal: sig };
      if (keepBaseline && evoBaseline.value) query.baseline_id = evoBaseline.value;
      const evo = await get(`athletes/${athleteId}/evolution`, query);
      if (signal.aborted) return;
      const choices = evo.baselines || [];
      evoBaselineField.hidden = choices.length < 2;
      mount(evoBaseline, choices.map((b) => h("option", { value: String(b.id), selected: b.id === evo.baseline_id },
        `${b.name} (${b.comparisons} ${b.comparisons === 1 ? "comparison" : "comparisons"})`)));
      const points = evo.points || [];
      mount(evoMsg, points.length ? null : empty("No session has been compared with this baseline yet."));
      mount(evoTable, points.length ? featuresTable(points, baselineUnits[sig]) : null);
      if (evo.figure) {
        await drawFigure(evoFigure, evo.figure, {
          onClick: (pt) => {
            // The builder may put the session id in customdata; else match the point's index.
            const cd = Array.isArray(pt.customdata) ? pt.customdata[0] : pt.customdata;
            const sid = Number.isFinite(Number(cd)) && cd !== null && cd !== undefined ? Number(cd)
              : points[pt.pointIndex] && points[pt.pointIndex].session_id;
            if (sid) go(`#/sessions/${sid}`);
          },
        });
      }
      evoCsv.disabled = false;
      evoCsv.onclick = () => download(`athletes/${athleteId}/evolution`, `evolution-${athleteId}-${sig}.csv`,
        { signal: sig, format: "csv", ...(evo.baseline_id ? { baseline_id: evo.baseline_id } : {}) })
        .catch((err) => mount(evoMsg, errorBox(err.message)));
    } catch (err) {
      mount(evoMsg, errorBox(err.message));
    }
  }
  evoSelect.addEventListener("change", () => loadEvolution());
  evoBaseline.addEventListener("change", () => loadEvolution({ keepBaseline: true }));

  // ---- baselines ----
  const baselineList = h("div", { id: "baselines" });
  const baselineUnits = {};
  const buildBox = h("div", {});
  async function loadBaselines() {
    let baselines;
    try { baselines = await get(`athletes/${athleteId}/baselines`); } catch (err) { mount(baselineList, errorBox(err.message)); return; }
    if (signal.aborted) return;
    for (const b of baselines) if (!(b.signal in baselineUnits)) baselineUnits[b.signal] = b.unit;
    mount(baselineList, baselines.length === 0 ? empty("No baseline yet. A baseline is built from a few reference recordings of good technique.")
      : h("ul", {}, baselines.map((b) => h("li", {},
        h("a", { href: `#/baselines/${b.id}` }, b.name || `Baseline ${b.id}`),
        h("span", { class: "muted" }, ` · ${b.signal}${b.member_trial_ids ? ` · ${b.member_trial_ids.length} recording${b.member_trial_ids.length === 1 ? "" : "s"}` : ""}${b.n_cycles ? ` · ${b.n_cycles} cycles` : ""}${b.created_at ? ` · ${fmtDate(b.created_at)}` : ""}`),
        writer ? h("button", { type: "button", class: "link danger", "aria-label": `Delete baseline ${b.name || b.id}`, onclick: () => deleteBaseline(b) }, "Delete") : null))));
  }

  function deleteBaseline(b) {
    const name = b.name || `Baseline ${b.id}`;
    openDialog(`Delete the baseline “${name}”?`, h("div", {},
      h("p", {}, `The baseline and every comparison with it will be deleted: its points leave the technique-evolution chart. The recordings it was built from stay, and so do the jobs (their results are history).`),
      h("p", { class: "small" }, "This cannot be undone.")), {
      submitText: "Delete baseline",
      onSubmit: async () => {
        await del(`baselines/${b.id}`);
        toast(`Deleted the baseline “${name}”.`);
        await loadBaselines();
        await loadSignals();
        await loadAnalyses();
      },
    });
  }

  // ---- every analysis of this athlete (session jobs, baselines across sessions, comparisons) ----
  const analysesBox = h("div", { id: "athlete-analyses" });
  const sessionDate = Object.fromEntries(sessions.map((s) => [s.id, s.date]));
  async function loadAnalyses() {
    let page;
    try { page = await get("jobs", { athlete_id: athleteId, limit: 200 }); } catch (err) { mount(analysesBox, errorBox(err.message)); return; }
    if (signal.aborted) return;
    const jobs = page.items;
    mount(analysesBox, jobs.length === 0 ? empty("No analyses yet.") : h("div", { class: "table-wrap", tabindex: "0", role: "region", "aria-label": "Analyses of this athlete" }, h("table", {},
      h("caption", {}, `${page.total} ${page.total === 1 ? "analysis" : "analyses"}, newest first${page.total > jobs.length ? ` (the latest ${jobs.length} shown)` : ""}`),
      h("thead", {}, h("tr", {}, ["Analysis", "Session", "Started", "Status"].map((c) => h("th", { scope: "col" }, c)))),
      h("tbody", {}, jobs.map((j) => h("tr", { "data-job-id": String(j.id) },
        h("td", {}, h("a", { href: `#/jobs/${j.id}` }, `${kindTitle(j.kind)} · job ${j.id}`)),
        h("td", {}, j.session_id && sessionDate[j.session_id] ? h("a", { href: `#/sessions/${j.session_id}` }, fmtDate(sessionDate[j.session_id])) : "several sessions"),
        h("td", {}, fmtDate(j.created_at)),
        h("td", {}, statusBadge(j.status))))))));
  }
  const analysesCard = h("section", { class: "card", "aria-labelledby": "an-title" },
    h("h2", { id: "an-title" }, "Analyses"), analysesBox);

  // A baseline (ch. 4: template + spread of reference cycles) is built by a background job from the
  // ticked reference recordings. Signal and name are asked here; the other baseline_build
  // parameters (cycle cutting, filter, DTW cost) come from the job kind's schema under "More options".
  async function openBuilder() {
    mount(buildBox, loading("Loading recordings…"));
    const all = [];
    for (const s of sessions) {
      if (!s.trial_count) continue;
      try { for (const t of await get(`sessions/${s.id}/trials`)) all.push({ ...t, session: s }); } catch { /* skipped */ }
    }
    if (all.length === 0) { mount(buildBox, empty("Upload recordings to a session first.")); return; }
    let options = null;
    try {
      const info = (await jobKinds()).find((k) => k.kind === "baseline_build");
      if (info) options = paramsForm(info.params_schema, info.defaults, { hidden: ["signal", "name"] });
    } catch { options = null; } // the builder works with the server's defaults
    const boxes = all.map((t) => ({ t, id: uid("bt"), box: null }));
    for (const b of boxes) b.box = h("input", { type: "checkbox", id: b.id, value: String(b.t.id) });
    // Suggest signal names from the recordings' channels, angles (rad) first as the backend does.
    const channels = all.flatMap((t) => (Array.isArray(t.meta.channels) ? t.meta.channels : []))
      .map((c) => (typeof c === "string" ? { name: c, unit: "" } : c));
    const angles = channels.filter((c) => c.unit === "rad").map((c) => c.name);
    const suggestions = [...new Set(angles.length ? angles : channels.map((c) => c.name))].slice(0, 500);
    const sigInput = h("input", { id: "baseline-signal", required: true, maxlength: 100, list: "baseline-signals", value: suggestions[0] || "" });
    const nameInput = h("input", { id: "baseline-name", maxlength: 200, value: `Reference ${new Date().toISOString().slice(0, 10)}` });
    const msg = h("div", { "aria-live": "assertive" });
    const form = h("form", { novalidate: true, "aria-label": "Build a baseline" },
      h("fieldset", {}, h("legend", {}, "Reference recordings"),
        boxes.map(({ t, box, id }) => h("div", { class: "field check" }, box,
          h("label", { for: id }, `${t.original_name} · ${fmtDate(t.session.date)}`)))),
      h("div", { class: "form-grid" },
        h("div", { class: "field" }, h("label", { for: "baseline-signal" }, "Signal to track"), sigInput,
          h("datalist", { id: "baseline-signals" }, suggestions.map((n) => h("option", { value: n })))),
        h("div", { class: "field" }, h("label", { for: "baseline-name" }, "Name"), nameInput)),
      options ? h("details", {}, h("summary", {}, "More options"), options.element) : null,
      msg,
      h("div", { class: "row" }, h("button", { type: "submit" }, "Build baseline"),
        h("button", { type: "button", class: "secondary", onclick: () => mount(buildBox) }, "Cancel")));
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      mount(msg);
      const ids = boxes.filter((b) => b.box.checked).map((b) => b.t.id);
      try {
        if (!ids.length) throw new Error("Tick at least one reference recording.");
        if (!sigInput.value.trim()) throw new Error("Choose the signal the baseline should track.");
        const params = options ? options.values() : {};
        const job = await post("baselines", { athlete_id: athlete.id, signal: sigInput.value.trim(), name: nameInput.value.trim(), trial_ids: ids, params });
        mount(buildBox, jobPanel(job, {
          signal,
          onFinished: (end) => { loadBaselines(); loadSignals(); if (end.status === "succeeded") toast("Baseline ready."); },
        }));
      } catch (err) {
        mount(msg, errorBox(err.message));
      }
    });
    mount(buildBox, h("h3", {}, "Build a baseline"), form);
  }

  const baselineCard = h("section", { class: "card", "aria-labelledby": "bl-title" },
    h("div", { class: "row space" }, h("h2", { id: "bl-title" }, "Baselines"),
      writer ? h("button", { type: "button", class: "secondary", id: "build-baseline", onclick: openBuilder }, "+ Build baseline") : null),
    baselineList, buildBox);

  mount(main, header,
    h("div", { class: "grid" },
      h("section", { class: "card", "aria-labelledby": "sess-title" }, h("h2", { id: "sess-title" }, "Sessions"), timeline),
      baselineCard),
    evoCard, analysesCard);

  await loadBaselines();
  await loadSignals();
  await loadAnalyses();

  async function loadSignals() {
    try {
      const signals = await get(`athletes/${athleteId}/signals`);
      if (signal.aborted) return;
      if (!signals.length) {
        evoSelect.disabled = true;
        evoCsv.disabled = true;
        evoSelect.closest(".field").hidden = true;
        evoFigure.hidden = true;
        mount(evoMsg, empty("Nothing to show yet: build a baseline and compare sessions with it."));
      } else {
        const keep = evoSelect.value;
        evoSelect.disabled = false;
        evoSelect.closest(".field").hidden = false;
        evoFigure.hidden = false;
        mount(evoSelect, signals.map((s) => h("option", { value: s, selected: s === keep })));
        for (const o of evoSelect.options) o.textContent = o.value;
        await loadEvolution();
      }
    } catch (err) {
      evoSelect.disabled = true;
      evoFigure.hidden = true;
      mount(evoMsg, errorBox(`The evolution chart is not available: ${err.message}`));
    }
  }
}
