// A recording at a glance: rate, duration, channels with units, events, its channels over time (the
// server reduces them to each bucket's min and max, so peaks stay) with a channel picker, and for c3d
// and MVNX the markers or segments in 3-D with a time slider — the coach sees it is the right trial.
import { get } from "./api.js";
import { errorBox, fmt, h, loading, mount, uid } from "./dom.js";
import { drawFigure } from "./plots.js";

const MAX_CHANNELS = 8;

/** The preview card of one recording (trial); fetched and drawn when inserted. */
export function previewCard(trial, { onClose } = {}) {
  const titleId = uid("pv");
  const facts = h("div", {});
  const chart = h("div", { class: "plot", id: `preview-plot-${trial.id}` });
  const scene = h("div", { class: "plot", id: `preview-scene-${trial.id}` });
  const sceneBox = h("div", {});
  const picker = h("div", {});
  const status = h("div", { "aria-live": "polite" });
  const card = h("section", { class: "card preview", "aria-labelledby": titleId, "data-preview": String(trial.id) },
    h("div", { class: "row space" },
      h("h2", { id: titleId }, `Preview: ${trial.original_name}`),
      h("button", { type: "button", class: "secondary", onclick: () => { card.remove(); if (onClose) onClose(); } }, "Close preview")),
    status, facts, picker, chart, sceneBox);

  async function load(channels) {
    mount(status, loading("Reading the recording…"));
    let body;
    try {
      body = await get(`trials/${trial.id}/preview`, channels ? { channels: channels.join(",") } : undefined);
    } catch (err) {
      mount(status, errorBox(`The preview could not be made: ${err.message}`));
      return;
    }
    mount(status);
    mount(facts, factsOf(body));
    if (!channels) mount(picker, channelPicker(body, load));
    chart.setAttribute("role", "figure");
    chart.setAttribute("aria-label", `Channels ${body.shown.join(", ")} over ${fmt(body.duration_s)} s`);
    await drawFigure(chart, body.figure);
    if (body.scene) {
      mount(sceneBox, h("h3", {}, trial.kind === "mvnx" ? "Segments in 3-D" : "Markers in 3-D"),
        h("p", { class: "hint" }, "Drag to turn the view; the slider below it steps through the recording."), scene);
      scene.setAttribute("role", "figure");
      scene.setAttribute("aria-label", `${trial.kind === "mvnx" ? "Segment" : "Marker"} positions in 3-D over time`);
      if (webglAvailable()) {
        await drawFigure(scene, body.scene);
      } else {
        // No WebGL (a remote desktop, a locked-down browser, headless print): plotly's 3-D scene
        // would stay blank, so the same points and slider are drawn as a side view, and it says so.
        sceneBox.querySelector(".hint").textContent = "This browser cannot draw 3-D (WebGL is off): a side view (x against z) instead; the slider below it steps through the recording.";
        await drawFigure(scene, sideView(body.scene));
      }
    } else {
      mount(sceneBox);
    }
  }
  load(null);
  return card;
}

let webgl = null;
function webglAvailable() {
  if (webgl === null) {
    try { webgl = Boolean(document.createElement("canvas").getContext("webgl")); } catch { webgl = false; }
  }
  return webgl;
}

/** The 3-D scene as a 2-D side view: x across, z up, one scale on both (frames and slider kept). */
function sideView(fig) {
  const flat = (t) => ({ type: "scatter", mode: "markers", x: t.x, y: t.z, text: t.text, name: t.name, marker: t.marker,
    hovertemplate: "%{text}<br>x %{x:.3f} m, z %{y:.3f} m<extra></extra>" });
  const sc = fig.layout.scene || {};
  const layout = { ...fig.layout, scene: undefined,
    xaxis: { ...(sc.xaxis || {}), title: { text: "x (m)" } },
    yaxis: { ...(sc.zaxis || {}), title: { text: "z (m)" }, scaleanchor: "x" },
    margin: { l: 60, r: 10, t: 10, b: 40 } };
  return { data: fig.data.map(flat), layout, frames: (fig.frames || []).map((f) => ({ ...f, data: f.data.map(flat) })) };
}

function factsOf(body) {
  const units = [...new Set(body.channels.map((c) => c.unit).filter(Boolean))];
  const rows = [
    ["Rate", `${fmt(body.rate_hz, 6)} Hz`],
    ["Duration", `${fmt(body.duration_s)} s (${fmt(body.n_frames)} frames)`],
    ["Channels", `${body.channels.length}${units.length ? ` (units: ${units.join(", ")})` : ""}`],
    ["Events", body.events.length
      ? body.events.slice(0, 6).map((e) => `${e.label} at ${fmt(e.time_s)} s`).join("; ") + (body.events.length > 6 ? `; … (${body.events.length} in all)` : "")
      : "none in the file"],
  ];
  return h("dl", { class: "kv small" }, rows.flatMap(([k, v]) => [h("dt", {}, k), h("dd", {}, v)]));
}

function channelPicker(body, reload) {
  const id = uid("ch");
  const select = h("select", { id, multiple: true, size: String(Math.min(8, body.channels.length)), class: "channel-picker" },
    body.channels.map((c) => h("option", { value: c.name, selected: body.shown.includes(c.name) },
      c.unit ? `${c.name} (${c.unit})` : c.name)));
  const note = h("p", { class: "hint" }, `Pick up to ${MAX_CHANNELS} channels (Ctrl/⌘-click for several).`);
  const apply = h("button", { type: "button", class: "secondary", onclick: () => {
    const picked = [...select.selectedOptions].map((o) => o.value);
    if (!picked.length) { note.textContent = "Pick at least one channel."; return; }
    if (picked.length > MAX_CHANNELS) { note.textContent = `At most ${MAX_CHANNELS} channels at once: ${picked.length} are picked.`; return; }
    note.textContent = `Pick up to ${MAX_CHANNELS} channels (Ctrl/⌘-click for several).`;
    reload(picked);
  } }, "Show these channels");
  return h("div", { class: "field", style: "max-width: 28rem" }, h("label", { for: id }, "Channels"), select, note, apply);
}
