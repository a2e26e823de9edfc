// Compare: two sessions (one athlete's, or two athletes') overlaid and side by side for a signal over
// the cycle (0–100 %) or a metric per cycle; and the team's trend of a metric over the season.
// Everything comes from stored results (GET /compare, /team/trend): a session without one says so.
import { get } from "../api.js";
import { empty, errorBox, fmt, fmtDate, h, loading, mount, uid } from "../dom.js";
import { drawFigure } from "../plots.js";
import { chartDescription } from "./job.js";

function hashParams() {
  return new URLSearchParams(location.hash.split("?")[1] || "");
}

/** The server's choices (GET /compare/choices) as <option>s: value "curve:key[:signal]" or "metric:key[:signal]". */
function choiceOptions(choices, { curves = true, selected = "" } = {}) {
  const opt = (o) => h("option", { value: o.value, selected: o.value === selected }, o.label);
  const of = (mode) => choices.options.filter((o) => o.mode === mode).map(opt);
  return [
    curves ? h("optgroup", { label: "Over the cycle (0–100 %)" }, of("curve")) : null,
    h("optgroup", { label: curves ? "Per cycle" : "Metric" }, of("metric")),
  ];
}

function parseChoice(value) {
  const [mode, key, ...rest] = value.split(":");
  const signal = rest.join(":");
  return { mode, key, signal: signal || null };
}

function figureCard(title, fig, sentence, onClick) {
  const tid = uid("fig");
  const did = uid("figdesc");
  const div = h("div", { class: "figure", "data-figure": title });
  const desc = h("p", { class: "visually-hidden", id: did }, `${chartDescription(fig, title)} ${sentence || ""}`);
  const caption = h("p", { class: "muted small figure-caption", hidden: true, "data-heading": title });
  const card = h("figure", { class: "card figure-card", "aria-labelledby": tid, "aria-describedby": did },
    h("h3", { id: tid }, title), caption, div, desc);
  return { card, draw: () => drawFigure(div, fig, { caption, onClick }) };
}

function numbersTable(sessions, unit, mode) {
  const u = unit ? ` (${unit})` : "";
  return h("div", { class: "table-wrap scroll", tabindex: "0", role: "region", "aria-label": "Numbers of each session" },
    h("table", { id: "compare-numbers" },
      h("caption", {}, mode === "curve" ? "Each session: cycles averaged, and the curve's highest and lowest point" : "Each session: cycles, mean and SD"),
      h("thead", {}, h("tr", {},
        h("th", { scope: "col" }, "Session"),
        h("th", { scope: "col", class: "num" }, "Cycles"),
        mode === "curve"
          ? [h("th", { scope: "col", class: "num" }, `Highest${u}`), h("th", { scope: "col", class: "num" }, `Lowest${u}`)]
          : [h("th", { scope: "col", class: "num" }, `Mean${u}`), h("th", { scope: "col", class: "num" }, `SD${u}`)],
        h("th", { scope: "col" }, "From"))),
      h("tbody", {}, sessions.map((s) => {
        const link = h("a", { href: `#/sessions/${s.session_id}` }, s.name);
        if (s.missing) return h("tr", { class: "missing" }, h("td", {}, link), h("td", { colspan: "4" }, s.missing));
        const finite = mode === "curve" ? s.mean.filter((v) => Number.isFinite(v)) : [];
        const cells = mode === "curve" ? [Math.max(...finite), Math.min(...finite)] : [s.mean, s.sd];
        return h("tr", {}, h("td", {}, link), h("td", { class: "num" }, String(s.n_cycles)),
          cells.map((v) => h("td", { class: "num" }, fmt(v, 3))), h("td", {}, s.source));
      }))));
}

async function sessionsOf(athleteId, cache) {
  if (!cache.has(athleteId)) cache.set(athleteId, (await get("sessions", { athlete_id: athleteId, limit: 500 })).items);
  return cache.get(athleteId);
}

export async function compareView(main, { signal }) {
  mount(main, loading("Loading…"));
  const q = hashParams();
  const [choices, athletesPage] = await Promise.all([get("compare/choices"), get("athletes", { limit: 500 })]);
  if (signal.aborted) return;
  const athletes = athletesPage.items;
  const cache = new Map();
  const given = (q.get("sessions") || "").split(",").map(Number).filter((n) => n > 0);

  const what = h("select", { id: "compare-what" }, choiceOptions(choices, { selected: q.get("show") || "" }));
  const result = h("div", { id: "compare-result", "aria-live": "polite" });
  const pickers = [0, 1].map((k) => {
    const athlete = h("select", { id: `compare-athlete-${k}` }, athletes.map((a) => h("option", { value: String(a.id) }, a.name)));
    const session = h("select", { id: `compare-session-${k}` });
    const box = h("fieldset", { class: "compare-pick" }, h("legend", {}, k === 0 ? "First session" : "Second session"),
      h("div", { class: "field" }, h("label", { for: athlete.id }, "Athlete"), athlete),
      h("div", { class: "field" }, h("label", { for: session.id }, "Session"), session));
    return { athlete, session, box };
  });

  async function fillSessions(p, prefer) {
    const list = await sessionsOf(Number(p.athlete.value), cache);
    mount(p.session, list.length ? list.map((s) => h("option", { value: String(s.id), selected: s.id === prefer },
      `${fmtDate(s.date)}${s.place ? ` · ${s.place}` : ""}`)) : h("option", { value: "" }, "no session yet"));
    p.session.disabled = !list.length;
    return list;
  }

  // Where the page was opened from: ?sessions=a,b, ?athlete=id (its two latest sessions), or the roster
  // (the first two athletes, each with their latest session).
  async function initial() {
    if (given.length === 2) {
      const found = await Promise.all(given.map((id) => get(`sessions/${id}`)));
      for (const [k, s] of found.entries()) {
        pickers[k].athlete.value = String(s.athlete_id);
        await fillSessions(pickers[k], s.id);
      }
      return true;
    }
    const one = Number(q.get("athlete"));
    if (one) {
      for (const p of pickers) p.athlete.value = String(one);
      const list = await fillSessions(pickers[0], null);
      // sessions come newest first or oldest first depending on the list: pick by date
      const byDate = [...list].sort((a, b) => a.date.localeCompare(b.date));
      const first = byDate[0];
      const last = byDate[byDate.length - 1];
      if (first) pickers[0].session.value = String(first.id);
      await fillSessions(pickers[1], last ? last.id : null);
      return byDate.length > 1;
    }
    if (athletes.length > 1) pickers[1].athlete.value = String(athletes[1].id);
    for (const p of pickers) {
      const list = await fillSessions(p, null);
      const latest = [...list].sort((a, b) => b.date.localeCompare(a.date))[0];
      if (latest) p.session.value = String(latest.id);
    }
    return false;
  }
  for (const p of pickers) p.athlete.addEventListener("change", () => fillSessions(p, null));

  async function show() {
    const ids = pickers.map((p) => Number(p.session.value)).filter((n) => n > 0);
    if (ids.length < 2) { mount(result, empty("Choose two sessions.")); return; }
    if (ids[0] === ids[1]) { mount(result, empty("Choose two different sessions.")); return; }
    const choice = parseChoice(what.value);
    history.replaceState(null, "", `#/compare?sessions=${ids.join(",")}&show=${encodeURIComponent(what.value)}`);
    mount(result, loading("Comparing…"));
    let body;
    try {
      body = await get("compare", {
        session_ids: ids.join(","), [choice.mode]: choice.key, ...(choice.signal ? { signal: choice.signal } : {}),
      });
    } catch (err) { mount(result, errorBox(err.message)); return; }
    if (signal.aborted) return;
    const missing = body.sessions.filter((s) => s.missing);
    const notes = missing.map((s) => h("p", { class: "compare-missing", role: "note" }, h("strong", {}, `${s.name}: `), s.missing));
    const cards = [];
    const figs = body.figures || {};
    if (figs.overlay) cards.push(figureCard(`${body.label}: overlaid`, figs.overlay, body.sentence));
    if (figs.side_by_side) cards.push(figureCard(`${body.label}: side by side`, figs.side_by_side, body.sentence));
    if (figs.per_cycle) cards.push(figureCard(`${body.label}: per cycle`, figs.per_cycle, body.sentence));
    mount(result,
      h("section", { class: "card", id: "compare-summary", "aria-labelledby": "cmp-sum" },
        h("h2", { id: "cmp-sum" }, body.label + (body.unit ? ` (${body.unit})` : "")),
        body.sentence ? h("p", { class: "hl-sentence" }, body.sentence) : null,
        notes,
        cards.length ? null : empty("Nothing to draw: neither session has a stored result for this choice."),
        numbersTable(body.sessions, body.unit, body.mode)),
      cards.length ? h("div", { class: "compare-figures" }, cards.map((c) => c.card)) : null);
    for (const c of cards) {
      try { await c.draw(); } catch (err) { c.card.append(errorBox(`This chart could not be drawn: ${err.message}`)); }
    }
  }

  const form = h("form", { class: "card", id: "compare-form", "aria-label": "What to compare", novalidate: true },
    h("div", { class: "compare-picks" }, pickers.map((p) => p.box)),
    h("div", { class: "field" }, h("label", { for: "compare-what" }, "Show"), what),
    h("div", { class: "row" }, h("button", { type: "submit", id: "compare-go" }, "Compare"),
      h("a", { href: "#/trend" }, "Team trend over the season")));
  form.addEventListener("submit", (ev) => { ev.preventDefault(); show(); });
  mount(main,
    h("nav", { class: "crumbs", "aria-label": "Breadcrumb" }, h("a", { href: "#/athletes" }, "Athletes")),
    h("h1", {}, "Compare sessions"),
    h("p", { class: "muted" }, "Two sessions of one athlete, or of two athletes, from their stored results. Curves are averaged over the cycles, each cycle from 0 to 100 %."),
    form, result);
  if (!athletes.length) { mount(result, empty("No athletes yet.")); return; }
  await initial();
  if (signal.aborted) return;
  await show();
}

export async function trendView(main, { signal, go }) {
  mount(main, loading("Loading…"));
  const q = hashParams();
  const choices = await get("compare/choices");
  if (signal.aborted) return;
  const what = h("select", { id: "trend-metric" }, choiceOptions(choices, { curves: false, selected: q.get("show") || "" }));
  const result = h("div", { id: "trend-result", "aria-live": "polite" });

  async function show() {
    const choice = parseChoice(what.value);
    history.replaceState(null, "", `#/trend?show=${encodeURIComponent(what.value)}`);
    mount(result, loading("Loading the trend…"));
    let body;
    try {
      body = await get("team/trend", { metric: choice.key, ...(choice.signal ? { signal: choice.signal } : {}) });
    } catch (err) { mount(result, errorBox(err.message)); return; }
    if (signal.aborted) return;
    const u = body.unit ? ` (${body.unit})` : "";
    const rows = body.athletes.map((a) => {
      const link = h("a", { href: `#/athletes/${a.athlete_id}` }, a.athlete);
      if (a.missing) return h("tr", { class: "missing" }, h("th", { scope: "row" }, link), h("td", { colspan: "4" }, a.missing));
      const first = a.points[0];
      const last = a.points[a.points.length - 1];
      return h("tr", {}, h("th", { scope: "row" }, link), h("td", { class: "num" }, String(a.points.length)),
        h("td", { class: "num" }, `${fmt(first.mean, 3)} (${fmtDate(first.date)})`),
        h("td", { class: "num" }, `${fmt(last.mean, 3)} (${fmtDate(last.date)})`),
        h("td", { class: "num" }, a.points.length > 1 ? `${last.mean - first.mean >= 0 ? "+" : "−"}${fmt(Math.abs(last.mean - first.mean), 3)}` : "—"));
    });
    const table = h("div", { class: "table-wrap scroll", tabindex: "0", role: "region", "aria-label": "Each athlete's trend" },
      h("table", { id: "trend-table" },
        h("caption", {}, "Each athlete: sessions with a result, the first and the latest session mean, and the change"),
        h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "Athlete"), h("th", { scope: "col", class: "num" }, "Sessions"),
          h("th", { scope: "col", class: "num" }, `First${u}`), h("th", { scope: "col", class: "num" }, `Latest${u}`),
          h("th", { scope: "col", class: "num" }, `Change${u}`))),
        h("tbody", {}, rows)));
    // A point opens its session (the builder puts the session id in customdata).
    const open = (pt) => { const sid = Number(Array.isArray(pt.customdata) ? pt.customdata[0] : pt.customdata); if (sid) go(`#/sessions/${sid}`); };
    const card = body.figure ? figureCard(`${body.label}: team trend over the season`, body.figure, "", open) : null;
    mount(result,
      card ? card.card : h("section", { class: "card" }, empty("No athlete has a stored result for this metric yet.")),
      h("section", { class: "card", "aria-labelledby": "trend-t" }, h("h2", { id: "trend-t" }, `${body.label}${u}`), table));
    if (card) {
      try { await card.draw(); } catch (err) { card.card.append(errorBox(`This chart could not be drawn: ${err.message}`)); }
    }
  }
  what.addEventListener("change", show);
  mount(main,
    h("nav", { class: "crumbs", "aria-label": "Breadcrumb" }, h("a", { href: "#/athletes" }, "Athletes")),
    h("h1", {}, "Team trend"),
    h("p", { class: "muted" }, "Each athlete's session mean of a metric over the season (bars: ±1 SD over the session's cycles), from stored results. Click a point to open that session, or an athlete in the table."),
    h("div", { class: "card" }, h("div", { class: "field" }, h("label", { for: "trend-metric" }, "Metric"), what),
      h("p", {}, h("a", { href: "#/compare" }, "Compare two sessions"))),
    result);
  await show();
}
