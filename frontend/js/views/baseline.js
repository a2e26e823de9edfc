// One baseline: its envelope (template ± spread over the cycle), member trials, delete.
import { canWrite, del, get } from "../api.js";
import { empty, errorBox, fmt, fmtDate, h, loading, mount } from "../dom.js";
import { drawFigure } from "../plots.js";

export async function baselineView(main, { params: [baselineId], go }) {
  mount(main, loading("Loading the baseline…"));
  const b = await get(`baselines/${baselineId}`);
  const athlete = b.athlete_id ? await get(`athletes/${b.athlete_id}`).catch(() => null) : null;
  const fig = h("div", { class: "figure", id: "baseline-envelope", role: "figure", "aria-label": "Baseline envelope" });
  const msg = h("div", {});
  const remove = canWrite() ? h("button", {
    type: "button", class: "danger",
    onclick: async () => {
      if (!window.confirm(`Delete the baseline “${b.name}”? Comparisons already made keep their numbers.`)) return;
      try { await del(`baselines/${baselineId}`); go(athlete ? `#/athletes/${athlete.id}` : "#/athletes"); } catch (err) { mount(msg, errorBox(err.message)); }
    },
  }, "Delete baseline") : null;
  const facts = Object.entries(b).filter(([k, v]) => !["figure", "name", "id", "athlete_id", "template", "envelope"].includes(k) && (typeof v !== "object" || Array.isArray(v)));
  mount(main,
    h("p", { class: "crumbs" }, h("a", { href: "#/athletes" }, "Athletes"),
      athlete ? [" › ", h("a", { href: `#/athletes/${athlete.id}` }, athlete.name)] : null),
    h("div", { class: "row space" }, h("h1", {}, b.name || `Baseline ${b.id}`), remove), msg,
    h("section", { class: "card" },
      h("dl", { class: "kv" }, facts.flatMap(([k, v]) => [h("dt", {}, k.replace(/_/g, " ")), h("dd", {}, /_at$/.test(k) ? fmtDate(v) : fmt(v, 4))]))),
    h("section", { class: "card" }, h("h2", {}, "Envelope"), b.figure ? fig : empty("This baseline has no envelope yet (it is still being built).")));
  if (b.figure) await drawFigure(fig, b.figure);
}
