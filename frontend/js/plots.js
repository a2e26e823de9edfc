// Drawing plotly figures sent by the backend's figure builders, plus small charts built here.
import { h } from "./dom.js";

// Okabe & Ito (2008), "Color universal design": distinguishable with every common colour-vision
// deficiency. Black last so it stays free for reference lines.
export const OKABE_ITO = ["#0072B2", "#E69F00", "#009E73", "#D55E00", "#56B4E9", "#CC79A7", "#F0E442", "#000000"];

const CONFIG = {
  responsive: true,
  displaylogo: false,
  // Downloads of the plot image stay local (no call home to plotly's cloud).
  modeBarButtonsToRemove: ["sendDataToCloud", "lasso2d", "select2d"],
  toImageButtonOptions: { format: "png", scale: 2 },
};

// Inline SVG icons: no glyph from a font the page does not ship (⏸ is an empty box with Debian's fonts).
function svgIcon(paths) {
  const ns = "http://www.w3.org/2000/svg";
  const svg = document.createElementNS(ns, "svg");
  svg.setAttribute("viewBox", "0 0 16 16");
  svg.setAttribute("width", "14");
  svg.setAttribute("height", "14");
  svg.setAttribute("focusable", "false");
  for (const d of paths) {
    const p = document.createElementNS(ns, "path");
    p.setAttribute("d", d);
    p.setAttribute("fill", "currentColor");
    svg.append(p);
  }
  return svg;
}
const ICON_PLAY = () => svgIcon(["M4 2 L14 8 L4 14 Z"]);
const ICON_PAUSE = () => svgIcon(["M3 2 H7 V14 H3 Z", "M9 2 H13 V14 H9 Z"]);

// plotly.js (4.8 MB, from the server's installed plotly package) is loaded when the first chart is
// drawn, not with the page: evaluating it held the first screen of every page (the sign-in, the
// roster) for 3–7 s on a loaded 2-core machine at the first visit. Once the page is up it is fetched
// in the background (into the HTTP cache, not run), so the first chart rarely waits for the network.
const PLOTLY_SRC = "/vendor/plotly.min.js";
let plotlyLoading = null;

export function plotlyReady() {
  return typeof window.Plotly !== "undefined";
}

export function loadPlotly() {
  if (plotlyReady()) return Promise.resolve(window.Plotly);
  if (!plotlyLoading) {
    plotlyLoading = new Promise((resolve, reject) => {
      const script = document.createElement("script");
      script.src = PLOTLY_SRC;
      script.onload = () => resolve(window.Plotly);
      script.onerror = () => {
        plotlyLoading = null; // the next chart tries again
        script.remove();
        reject(new Error("The chart library did not load; reload the page."));
      };
      document.head.append(script);
    });
  }
  return plotlyLoading;
}

export function prefetchPlotly() {
  const later = window.requestIdleCallback || ((f) => setTimeout(f, 1000));
  later(() => { if (!plotlyReady()) fetch(PLOTLY_SRC, { priority: "low" }).catch(() => {}); });
}

function axisNames(layout) {
  return Object.keys(layout).filter((k) => /^[xy]axis\d*$/.test(k));
}

/** Apply the house style without overriding what the figure builder chose. */
function styled(layout = {}) {
  const out = { ...layout };
  out.colorway = out.colorway || OKABE_ITO;
  out.font = { family: "system-ui, sans-serif", size: 13, ...(out.font || {}) };
  // Room for the title above subplot titles (annotations), and for a legend below the x axis.
  const hasTitle = Boolean(out.title && (typeof out.title === "string" || out.title.text));
  out.margin = { l: 60, r: 20, t: hasTitle ? 80 : 30, b: 60, ...(out.margin || {}) };
  out.autosize = true;
  delete out.width;
  out.paper_bgcolor = out.paper_bgcolor || "#ffffff";
  out.plot_bgcolor = out.plot_bgcolor || "#ffffff";
  for (const name of axisNames(out)) {
    // Short outside ticks keep the x and y tick labels apart at the corner where the axes meet.
    out[name] = { gridcolor: "#e3e8ed", zerolinecolor: "#b9c2cc", automargin: true, ticks: "outside", ticklen: 5, tickcolor: "#b9c2cc", ...out[name] };
  }
  // The legend sits at the bottom of the whole drawing (container coordinates), below the x-axis title,
  // never on it: plotly grows the bottom margin to fit it.
  if (!out.sliders) {
    const { y, yanchor, ...rest } = out.legend || {};
    out.legend = { orientation: "h", x: 0, xanchor: "left", ...rest, yref: "container", y: 0, yanchor: "bottom" };
  }
  return out;
}

/**
 * Draw `fig` ({data, layout, frames?}) into `div`. Returns a promise resolved when drawn.
 * Animated figures (frames) get a Play / Pause pair of real buttons (keyboard reachable).
 */
export async function drawFigure(div, fig, { onClick, caption } = {}) {
  await loadPlotly();
  const layout = styled(fig.layout);
  // On a card the heading names the chart: the figure's own title moves out of the drawing (one line of
  // text less to collide, more room for the data) into a caption when it says more than the heading.
  if (caption) {
    const t = layout.title && (typeof layout.title === "string" ? layout.title : layout.title.text);
    delete layout.title;
    layout.margin = { ...layout.margin, t: 30 };
    const heading = (caption.dataset.heading || "").toLowerCase();
    const says = t && !heading.includes(t.toLowerCase().replace(/<[^>]*>/g, ""));
    caption.textContent = says ? t.replace(/<[^>]*>/g, "") : "";
    caption.hidden = !says;
  }
  const hasFrames = Array.isArray(fig.frames) && fig.frames.length > 0;
  // Our own controls below (plotly's are not keyboard friendly, and its slider's time labels overprint
  // each other on a narrow screen): Play / Pause buttons and a range input over the frames.
  const steps = hasFrames ? fig.frames.map((f) => f.name) : [];
  if (hasFrames) { delete layout.updatemenus; delete layout.sliders; }
  // 3-D scenes (the leg stick figure) need more room than a time series to be readable.
  if (Object.keys(layout).some((k) => /^scene\d*$/.test(k)) && !layout.height) div.style.minHeight = "520px";
  await window.Plotly.react(div, fig.data || [], layout, CONFIG);
  if (hasFrames) {
    await window.Plotly.addFrames(div, fig.frames);
    if (div.nextElementSibling && div.nextElementSibling.classList.contains("anim-controls")) div.nextElementSibling.remove();
    const controls = h("div", { class: "row no-print anim-controls", role: "group", "aria-label": "Animation" },
      h("button", {
        type: "button", class: "secondary",
        onclick: () => window.Plotly.animate(div, null, {
          frame: { duration: 40, redraw: false }, transition: { duration: 0 }, fromcurrent: true, mode: "immediate",
        }).catch(() => {}), // a Pause interrupts the animation: plotly rejects its promise then
      }, h("span", { "aria-hidden": "true", class: "icon" }, ICON_PLAY()), " Play animation"),
      h("button", {
        type: "button", class: "secondary",
        onclick: () => window.Plotly.animate(div, [null], { mode: "immediate", frame: { duration: 0 } }).catch(() => {}),
      }, h("span", { "aria-hidden": "true", class: "icon" }, ICON_PAUSE()), " Pause"));
    const id = `frame-${Math.random().toString(36).slice(2)}`;
    const out = h("output", { for: id }, `t = ${steps[0]} s`);
    const range = h("input", { type: "range", id, min: 0, max: steps.length - 1, step: 1, value: 0, "aria-label": "Animation time" });
    range.addEventListener("input", () => {
      const name = steps[Number(range.value)];
      out.textContent = `t = ${name} s`;
      window.Plotly.animate(div, [name], { mode: "immediate", frame: { duration: 0, redraw: true }, transition: { duration: 0 } }).catch(() => {});
    });
    div.on("plotly_animatingframe", (ev) => {
      const k = steps.indexOf(ev && ev.name);
      if (k >= 0) { range.value = String(k); out.textContent = `t = ${ev.name} s`; }
    });
    controls.append(h("label", { for: id, class: "visually-hidden" }, "Animation time"), range, out);
    div.after(controls);
  }
  if (onClick) {
    div.removeAllListeners?.("plotly_click");
    div.on("plotly_click", (ev) => { if (ev && ev.points && ev.points.length) onClick(ev.points[0]); });
  }
  return div;
}

/** Title text of an axis whatever form the builder used (string or {text}). */
export function axisTitle(axis) {
  if (!axis || !axis.title) return "";
  return typeof axis.title === "string" ? axis.title : axis.title.text || "";
}

/**
 * A tiny inline SVG line (roster sparkline). Values are drawn left to right by session order;
 * the label describes the trend for screen readers.
 */
export function sparkline(values, { width = 120, height = 28, label = "" } = {}) {
  const ns = "http://www.w3.org/2000/svg";
  const svg = document.createElementNS(ns, "svg");
  svg.setAttribute("width", String(width));
  svg.setAttribute("height", String(height));
  svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
  svg.setAttribute("role", "img");
  svg.setAttribute("class", "sparkline");
  const title = document.createElementNS(ns, "title");
  title.textContent = label;
  svg.append(title);
  svg.setAttribute("aria-label", label);
  const finite = values.filter((v) => Number.isFinite(v));
  if (finite.length === 0) return svg;
  const lo = Math.min(...finite);
  const hi = Math.max(...finite);
  const span = hi - lo || 1;
  const pad = 3;
  const step = finite.length > 1 ? (width - 2 * pad) / (finite.length - 1) : 0;
  const pts = finite.map((v, i) => [pad + i * step, height - pad - ((v - lo) / span) * (height - 2 * pad)]);
  const line = document.createElementNS(ns, "polyline");
  line.setAttribute("points", pts.map(([x, y]) => `${x.toFixed(1)},${y.toFixed(1)}`).join(" "));
  line.setAttribute("fill", "none");
  line.setAttribute("stroke", OKABE_ITO[0]);
  line.setAttribute("stroke-width", "2");
  svg.append(line);
  const [lx, ly] = pts[pts.length - 1];
  const dot = document.createElementNS(ns, "circle");
  dot.setAttribute("cx", String(lx));
  dot.setAttribute("cy", String(ly));
  dot.setAttribute("r", "3");
  dot.setAttribute("fill", OKABE_ITO[1]);
  svg.append(dot);
  return svg;
}
