// Roster: the team's athletes with search, add/edit, last session and a sparkline of the
// technique-evolution distance (distance of each session to the athlete's baseline, ch. 4).
import { canWrite, get } from "../api.js";
import { empty, errorBox, fmt, fmtDate, h, loading, mount } from "../dom.js";
import { athleteDialog } from "../forms.js";
import { sparkline } from "../plots.js";

const PAGE = 25;

/** The evolution distances of an athlete's first tracked signal, or null when there is none. */
async function evolutionDistances(athleteId, signal) {
  const signals = await get(`athletes/${athleteId}/signals`);
  if (!Array.isArray(signals) || signals.length === 0 || signal.aborted) return null;
  const evo = await get(`athletes/${athleteId}/evolution`, { signal: signals[0] });
  return { signal: signals[0], values: (evo.points || []).map((p) => p.distance) };
}

export async function rosterView(main, { signal, go }) {
  const params = new URLSearchParams(location.hash.split("?")[1] || "");
  let offset = 0;
  const search = h("input", { type: "search", id: "athlete-search", placeholder: "Search by name", autocomplete: "off" });
  search.value = params.get("q") || "";
  const list = h("div", { "aria-live": "polite" });
  const pager = h("div", { class: "row" });
  const addBtn = canWrite()
    ? h("button", { type: "button", id: "add-athlete", onclick: () => athleteDialog(null, (a) => go(`#/athletes/${a.id}`)) }, "+ Add athlete")
    : null;

  // Archived athletes (left the team, a season out) are apart from the roster, everything kept.
  const showArchived = h("input", { type: "checkbox", id: "show-archived", checked: params.get("archived") === "1" });
  mount(main,
    h("div", { class: "row space" }, h("h1", {}, "Athletes"),
      h("div", { class: "row" },
        h("a", { class: "button secondary", href: "#/compare", id: "compare-athletes" }, "Compare athletes"),
        h("a", { class: "button secondary", href: "#/trend", id: "team-trend" }, "Team trend"),
        addBtn)),
    h("div", { class: "card" },
      h("div", { class: "row" },
        h("div", { class: "field", role: "search" }, h("label", { for: "athlete-search" }, "Search athletes"), search),
        h("div", { class: "field check" }, showArchived, h("label", { for: "show-archived" }, "Archived athletes instead"))),
      list, pager));

  async function load() {
    mount(list, loading("Loading athletes…"));
    let page;
    try {
      page = await get("athletes", { q: search.value.trim(), limit: PAGE, offset, ...(showArchived.checked ? { archived: "true" } : {}) });
    } catch (err) {
      mount(list, errorBox(err.message));
      return;
    }
    if (signal.aborted) return;
    if (page.items.length === 0) {
      mount(list, empty(search.value.trim()
        ? `No ${showArchived.checked ? "archived " : ""}athlete matches “${search.value.trim()}”.`
        : showArchived.checked ? "No archived athletes. An athlete is archived from the athlete page."
          : canWrite() ? "No athletes yet. Add the first one with “Add athlete”." : "No athletes yet."));
      mount(pager);
      return;
    }
    const rows = page.items.map((a) => {
      const spark = h("td", { class: "hide-phone" }, h("span", { class: "muted small" }, a.session_count ? "…" : "—"));
      const edit = canWrite()
        ? h("button", { type: "button", class: "secondary", "aria-label": `Edit ${a.name}`, onclick: () => athleteDialog(a, () => load()) }, "Edit")
        : null;
      const tr = h("tr", {},
        h("td", {}, h("a", { href: `#/athletes/${a.id}` }, a.name)),
        h("td", { class: "hide-narrow" }, a.sex || "—"),
        h("td", { class: "num hide-narrow" }, a.birth_year ?? "—"),
        h("td", { class: "num" }, a.height_m ? fmt(a.height_m) : "—"),
        h("td", { class: "num" }, a.mass_kg ? fmt(a.mass_kg) : "—"),
        h("td", { class: "num" }, String(a.session_count)),
        h("td", {}, fmtDate(a.last_session_date)),
        spark,
        h("td", {}, edit));
      return { tr, spark, athlete: a };
    });
    mount(list, h("div", { class: "table-wrap" }, h("table", {},
      h("caption", {}, `${page.total} ${showArchived.checked ? "archived " : ""}athlete${page.total === 1 ? "" : "s"}`),
      h("thead", {}, h("tr", {},
        h("th", { scope: "col" }, "Name"),
        h("th", { scope: "col", class: "hide-narrow" }, "Sex"),
        h("th", { scope: "col", class: "num hide-narrow" }, "Born"),
        h("th", { scope: "col", class: "num" }, "Height (m)"),
        h("th", { scope: "col", class: "num" }, "Mass (kg)"),
        h("th", { scope: "col", class: "num" }, "Sessions"),
        h("th", { scope: "col" }, "Last session"),
        h("th", { scope: "col", class: "hide-phone" }, "Evolution (distance to baseline)"),
        h("th", { scope: "col" }, h("span", { class: "visually-hidden" }, "Actions")))),
      h("tbody", {}, rows.map((r) => r.tr)))));
    const pages = Math.ceil(page.total / PAGE);
    mount(pager, pages > 1 ? [
      h("button", { type: "button", class: "secondary", disabled: offset === 0, onclick: () => { offset -= PAGE; load(); } }, "‹ Previous"),
      h("span", {}, `Page ${offset / PAGE + 1} of ${pages}`),
      h("button", { type: "button", class: "secondary", disabled: offset + PAGE >= page.total, onclick: () => { offset += PAGE; load(); } }, "Next ›"),
    ] : []);
    // Sparklines one after another: the server is shared with running jobs, so no request storm.
    for (const r of rows) {
      if (signal.aborted || !r.athlete.session_count) continue;
      try {
        const evo = await evolutionDistances(r.athlete.id, signal);
        if (!evo || evo.values.length === 0) mount(r.spark, h("span", { class: "muted small" }, "no baseline yet"));
        else {
          const last = evo.values[evo.values.length - 1];
          mount(r.spark, sparkline(evo.values, {
            label: `${evo.signal}: ${evo.values.length} sessions, latest distance ${fmt(last)}`,
          }));
        }
      } catch {
        mount(r.spark, h("span", { class: "muted small" }, "—"));
      }
    }
  }

  let timer = 0;
  const reload = () => {
    offset = 0;
    const query = new URLSearchParams();
    if (search.value.trim()) query.set("q", search.value.trim());
    if (showArchived.checked) query.set("archived", "1");
    history.replaceState(null, "", query.toString() ? `#/athletes?${query}` : "#/athletes");
    load();
  };
  search.addEventListener("input", () => {
    clearTimeout(timer);
    timer = setTimeout(reload, 250);
  });
  showArchived.addEventListener("change", reload);
  await load();
}
