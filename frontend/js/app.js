// Entry point: header (coach, team, sign out), hash routing (#/athletes/3) so reload and Back work.
import { canWrite, currentUser, forgetSession, refreshMe, setUnauthorizedHandler, signOut, token } from "./api.js";
import { h, mount, toast } from "./dom.js";
import { prefetchPlotly } from "./plots.js";
import { loginView } from "./views/login.js";
import { rosterView } from "./views/roster.js";
import { athleteView } from "./views/athlete.js";
import { sessionView } from "./views/session.js";
import { jobView } from "./views/job.js";
import { baselineView } from "./views/baseline.js";
import { compareView, trendView } from "./views/compare.js";

const main = document.getElementById("main");

const ROUTES = [
  [/^#\/login$/, () => loginView],
  [/^#\/athletes\/?(\?.*)?$/, () => rosterView],
  [/^#\/athletes\/(\d+)$/, () => athleteView],
  [/^#\/sessions\/(\d+)$/, () => sessionView],
  [/^#\/jobs\/(\d+)$/, () => jobView],
  [/^#\/baselines\/(\d+)$/, () => baselineView],
  [/^#\/compare\/?(\?.*)?$/, () => compareView],
  [/^#\/trend\/?(\?.*)?$/, () => trendView],
];

// Each view gets an AbortController; leaving the page stops its live streams.
let current = null;

export function go(hash) {
  if (location.hash === hash) render();
  else location.hash = hash;
}

function renderHeader() {
  const me = currentUser();
  const nav = document.getElementById("nav");
  const who = document.getElementById("who");
  if (!me || !token()) {
    mount(nav);
    mount(who);
    return;
  }
  const onRoster = location.hash.startsWith("#/athletes") && !/\d/.test(location.hash);
  mount(nav, h("a", { href: "#/athletes", "aria-current": onRoster ? "page" : null }, "Athletes"));
  const out = h("button", { type: "button", class: "secondary", id: "sign-out" }, "Sign out");
  out.addEventListener("click", async () => {
    out.disabled = true;
    try { await signOut(); } catch { forgetSession(); }
    renderHeader();
    go("#/login");
    toast("Signed out.");
  });
  mount(who,
    h("span", { class: "coach-name", "data-testid": "coach-name" }, me.coach.name),
    h("span", { class: "team", "data-testid": "team-name" }, `· ${me.team.name}`),
    h("span", { class: "role" }, canWrite() ? me.coach.role : "viewer (read only)"),
    out);
}

async function render() {
  if (current) current.abort();
  current = new AbortController();
  const signal = current.signal;
  let hash = location.hash || "#/athletes";
  if (!token() && hash !== "#/login") {
    sessionStorage.setItem("xcski.after-login", hash);
    hash = "#/login";
    history.replaceState(null, "", hash);
  }
  if (token() && hash === "#/login") {
    hash = "#/athletes";
    history.replaceState(null, "", hash);
  }
  renderHeader();
  for (const [pattern, view] of ROUTES) {
    const m = pattern.exec(hash);
    if (m) {
      main.replaceChildren();
      window.scrollTo(0, 0);
      try {
        await view()(main, { params: m.slice(1).map(Number), signal, go });
      } catch (err) {
        if (signal.aborted) return;
        mount(main, h("h1", {}, "Something went wrong"),
          h("p", { class: "error", role: "alert" }, err.message || String(err)),
          h("p", {}, h("a", { href: "#/athletes" }, "Back to the athletes")));
      }
      const heading = main.querySelector("h1");
      if (heading && !signal.aborted) document.title = `${heading.textContent} · XC Ski Lab`;
      return;
    }
  }
  mount(main, h("h1", {}, "Page not found"), h("p", {}, "This address does not lead anywhere. "),
    h("a", { href: "#/athletes" }, "Go to the athletes"));
}

setUnauthorizedHandler(() => {
  if (location.hash !== "#/login") {
    sessionStorage.setItem("xcski.after-login", location.hash);
    toast("Your sign-in has expired. Please sign in again.");
    go("#/login");
  }
});

window.addEventListener("hashchange", render);
window.addEventListener("xcski:signed-in", () => {
  const next = sessionStorage.getItem("xcski.after-login");
  sessionStorage.removeItem("xcski.after-login");
  go(next && next !== "#/login" ? next : "#/athletes");
});

async function boot() {
  if (token()) {
    try { await refreshMe(); } catch { /* 401 handled by the handler; offline: keep cached identity */ }
  }
  render();
}

boot();
prefetchPlotly(); // charts load plotly.js themselves (plots.js); this only warms the cache
