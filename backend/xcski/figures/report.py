"""A session report as one self-contained HTML file: figures embedded with plotly.js inline, so it
opens offline and prints; every figure comes from the same builders the API serves."""

from __future__ import annotations

import base64
import gzip
import hashlib
import html
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import plotly

from xcski.figures.labels import header_label

PLOTLY_JS = Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"
# plotly.js's basic bundle (scatter, bar, pie), the same version (vendor/SOURCE.md): evaluating the
# full 4.8 MB bundle was most of a report's opening time (3–6 s against 0.7–0.9 s on 2 cores,
# benchmarks/report_open.py), and the report's charts are lines and bars.
PLOTLY_BASIC_JS = Path(__file__).resolve().parent / "vendor" / "plotly-basic.min.js"
BUNDLES = {"basic": PLOTLY_BASIC_JS, "full": PLOTLY_JS}
BASIC_TRACES = frozenset({"scatter", "bar", "pie"})
MAX_POINTS = 1000  # per trace in the report: a printed chart 17 cm wide shows no more

# The report carries plotly.js gzip-compressed in base85 (4.8 MB → 1.8 MB) and unpacks it with the
# browser's DecompressionStream; "<" is swapped for "." so the text can never close its <script>.
_B85 = "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz!#$%&()*+-;<=>?@^_`{|}~"
_B85_SAFE = _B85.replace("<", ".")


@lru_cache(maxsize=len(BUNDLES))
def plotly_packed(bundle: str = "full") -> tuple[str, str]:
    """(a plotly.js bundle as gzip + base85 text, the CSP hash of the script it becomes)."""
    source = BUNDLES[bundle].read_text(encoding="utf-8")
    packed = pack(source)
    digest = base64.b64encode(hashlib.sha256(source.encode("utf-8")).digest()).decode()
    return packed, f"'sha256-{digest}'"


def bundle_for(figures: Sequence[dict[str, Any]]) -> str:
    """"basic" when every trace is one the basic bundle draws, else "full"."""
    types = {trace.get("type", "scatter") for fig in figures for trace in fig.get("data", [])}
    return "basic" if types <= BASIC_TRACES else "full"


def _plain(values: Any) -> Any:
    """A plotly typed array ({"dtype", "bdata", "shape"}) as a plain list; anything else unchanged."""
    if isinstance(values, dict) and "bdata" in values and "dtype" in values:
        a = np.frombuffer(base64.b64decode(values["bdata"]), dtype=np.dtype(values["dtype"]))
        shape = values.get("shape")
        if shape:
            a = a.reshape([int(n) for n in str(shape).split(",")] if isinstance(shape, str) else shape)
        return a.tolist()
    return values


def _round(v: Any, digits: int) -> Any:
    if isinstance(v, float):
        return float(f"{v:.{digits}g}") if np.isfinite(v) else None
    if isinstance(v, list):
        return [_round(x, digits) for x in v]
    return v


def downsample_figure(fig: dict[str, Any], max_points: int = MAX_POINTS, digits: int = 4) -> dict[str, Any]:
    """Every long trace thinned to about ``max_points`` samples (every k-th, the last kept), numbers
    rounded to ``digits`` significant digits: a report chart is read and printed, not zoomed to single
    samples, and rounded decimals compress far better than binary arrays."""
    data = []
    for trace in fig.get("data", []):
        t = {k: _plain(v) for k, v in trace.items()}
        n = max((len(t[k]) for k in ("x", "y") if isinstance(t.get(k), list)), default=0)
        step = max(1, -(-n // max_points))
        if step > 1 and t.get("type", "scatter") in ("scatter", "scattergl"):
            for k in ("x", "y", "customdata", "text"):
                if isinstance(t.get(k), list) and len(t[k]) == n:
                    t[k] = t[k][::step] + ([t[k][-1]] if (n - 1) % step else [])
        for k in ("x", "y", "z"):
            if isinstance(t.get(k), list):
                t[k] = _round(t[k], digits)
        data.append(t)
    return {**fig, "data": data}


def pack(text: str) -> str:
    """gzip + base85 with "<" swapped for "." (never closes a <script>); unpacked in the page."""
    return (
        base64.b85encode(gzip.compress(text.encode("utf-8"), compresslevel=9, mtime=0))
        .decode()
        .translate(str.maketrans("<", "."))
    )


def printable(fig: dict[str, Any]) -> bool:
    """Animated and 3-D figures stay in the app: on paper they are a blank box."""
    layout = fig.get("layout", {})
    return not fig.get("frames") and not any(k.startswith("scene") for k in layout)


@dataclass
class ReportSection:
    title: str
    status: str
    figures: list[tuple[str, dict[str, Any]]] = field(default_factory=list)  # (title, plotly JSON)
    tables: list[tuple[str, list[str], list[list[Any]]]] = field(default_factory=list)
    note: str = ""
    headline: dict[str, Any] | None = None


def _headline(head: dict[str, Any] | None) -> str:
    if not head or not head.get("items"):
        return ""
    cells = []
    for it in head["items"]:
        change = it.get("change_text")
        cls = " class=outside" if it.get("outside_spread") else ""
        cells.append(
            f"<div{cls}><dt>{html.escape(str(it['label']))}</dt>"
            f"<dd class=v>{html.escape(str(it['text']))}</dd>"
            + (f"<dd>{html.escape(change)}</dd>" if change else "")
            + "</div>"
        )
    caution = f"<p class=caution>{html.escape(head['caution'])}</p>" if head.get("caution") else ""
    return (
        f"<div class=headline><p>{html.escape(str(head.get('sentence', '')))}</p>"
        f"<dl class=hl>{''.join(cells)}</dl>{caution}</div>"
    )


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return html.escape(f"{value:.4g}")
    if value is None:
        return "—"
    return html.escape(str(value))


def _table(columns: Sequence[str], rows: Sequence[Sequence[Any]], limit: int = 200) -> str:
    head = "".join(f"<th>{html.escape(header_label(str(c)))}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{_cell(v)}</td>" for v in row) + "</tr>" for row in rows[:limit])
    more = f"<p class=muted>{len(rows) - limit} more rows in the CSV export.</p>" if len(rows) > limit else ""
    return f"<div class=wrap><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>{more}"


@dataclass(frozen=True)
class RenderedReport:
    html: str
    bundle: str  # the plotly.js bundle it carries ("basic" or "full"), whose script hash its CSP names


def render_session_report(
    *,
    team: str,
    athlete: dict[str, Any],
    session: dict[str, Any],
    recordings: list[dict[str, Any]],
    sections: list[ReportSection],
    generated_at: str,
) -> RenderedReport:
    """All user text is escaped; figure JSON is embedded as data (``</`` escaped), never as markup."""
    parts: list[str] = []
    figure_payloads: list[dict[str, Any]] = []
    info = [
        ("Athlete", athlete.get("name")),
        ("Date", session.get("date")),
        ("Place", session.get("place")),
        ("Technique", session.get("technique")),
        ("Snow temperature (°C)", session.get("snow_temperature_c")),
        ("Air temperature (°C)", session.get("air_temperature_c")),
        ("Height (m)", athlete.get("height_m")),
        ("Mass (kg)", athlete.get("mass_kg")),
    ]
    parts.append("<dl>" + "".join(f"<dt>{html.escape(k)}</dt><dd>{_cell(v)}</dd>" for k, v in info) + "</dl>")
    if session.get("notes"):
        parts.append(f"<p>{html.escape(str(session['notes']))}</p>")
    parts.append("<h2>Recordings</h2>")
    parts.append(
        _table(
            ["file", "kind", "rate_Hz", "frames", "duration_s"],
            [
                [
                    r["original_name"],
                    r["kind"],
                    r["meta"].get("rate_hz"),
                    r["meta"].get("n_frames"),
                    r["meta"].get("duration_s"),
                ]
                for r in recordings
            ],
        )
    )
    for section in sections:
        parts.append(f"<section><h2>{html.escape(section.title)}</h2>")
        if section.note:
            parts.append(f"<p class=muted>{html.escape(section.note)}</p>")
        parts.append(_headline(section.headline))
        for title, fig in section.figures:
            if not printable(fig):
                parts.append(
                    f"<p class=muted>{html.escape(title)}: animated 3-D chart, shown in the app.</p>"
                )
                continue
            idx = len(figure_payloads)
            figure_payloads.append(downsample_figure(fig))
            alt = html.escape(f"{title}. {(section.headline or {}).get('sentence', '')}")
            parts.append(
                f'<figure aria-label="{html.escape(title)}"><figcaption>{html.escape(title)}</figcaption>'
                f"<div class=plot id=fig{idx}></div><p class=alt>{alt}</p></figure>"
            )
        for title, columns, rows in section.tables:
            parts.append(f"<h3>{html.escape(title)}</h3>{_table(columns, rows)}")
        parts.append("</section>")
    data = pack(json.dumps(figure_payloads, separators=(",", ":"), allow_nan=False))
    bundle = bundle_for(figure_payloads)
    packed, _ = plotly_packed(bundle)
    title = f"XC Ski Lab — {athlete.get('name', '')}, {session.get('date', '')}"
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
body{{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;margin:2rem auto;max-width:1100px;
 color:#1b1b1b;padding:0 1rem}}
h1{{font-size:1.6rem}} h2{{border-bottom:2px solid #0072B2;padding-bottom:.2rem;margin-top:2rem}}
dl{{display:grid;grid-template-columns:max-content 1fr;gap:.2rem 1rem}} dt{{font-weight:600}}
table{{border-collapse:collapse;width:100%;font-size:.9rem;margin:.5rem 0}}
th,td{{border:1px solid #ccc;padding:.25rem .5rem;text-align:left}} th{{background:#f0f4f8}}
.plot{{width:100%;height:420px}} figure{{margin:1rem 0;break-inside:avoid}} figcaption{{font-weight:600}}
.muted{{color:#555}} footer{{margin-top:3rem;color:#555;font-size:.85rem}}
.wrap{{overflow-x:auto;max-width:100%}} .alt{{position:absolute;left:-9999px}}
.headline{{border-left:4px solid #0072B2;padding:.25rem 1rem;margin:1rem 0;background:#f7fafc}}
.hl{{display:grid;grid-template-columns:repeat(auto-fit,minmax(11rem,1fr));gap:.5rem}}
.hl div{{border:1px solid #ccd;border-radius:4px;padding:.3rem .5rem}} .hl dd{{margin:0}}
.hl .v{{font-size:1.15rem;font-weight:600}} .hl .outside{{border-color:#D55E00;background:#fff4ec}}
.caution{{background:#fffbe6;border:1px solid #e6d28a;padding:.3rem .5rem}}
@media print{{.plot{{height:360px}} body{{margin:0}} section{{break-before:page}}
 .modebar-container{{display:none}} .wrap{{overflow:visible}}}}
</style></head><body>
<h1>{html.escape(title)}</h1>
<p class=muted>Team {html.escape(team)} · generated {html.escape(generated_at)}</p>
{"".join(parts)}
<footer>Made with XC Ski Lab. Simulation after Bruzzo (2017), ch. 2–3; DTW baselines ch. 4; pole IMU ch. 5.
Figures marked synthetic come from generated data.</footer>
<script id="plotly-packed" type="text/plain" data-bundle="{bundle}">{packed}</script>
<script id="figures" type="text/plain">{data}</script>
<script>
(async () => {{
  const A = "{_B85_SAFE}";
  const T = new Uint8Array(128);
  for (let i = 0; i < 85; i++) T[A.charCodeAt(i)] = i;
  async function unpack(id) {{
    const s = document.getElementById(id).textContent;
    const n = s.length, pad = (5 - n % 5) % 5, out = new Uint8Array(Math.ceil(n / 5) * 4);
    let o = 0;
    for (let i = 0; i < n; i += 5) {{
      let v = 0;
      for (let j = 0; j < 5; j++) v = v * 85 + (i + j < n ? T[s.charCodeAt(i + j)] : 84);
      out[o++] = (v >>> 24) & 255; out[o++] = (v >>> 16) & 255;
      out[o++] = (v >>> 8) & 255; out[o++] = v & 255;
    }}
    const stream = new Blob([out.subarray(0, o - pad)]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Response(stream).text();
  }}
  performance.mark("unpack-start");
  const el = document.createElement("script");
  el.text = await unpack("plotly-packed");
  performance.mark("unpacked");
  document.head.append(el);
  performance.mark("plotly-ready");
  const figs = JSON.parse(await unpack("figures"));
  // Charts are drawn as they come near the screen (the first screen first), all of them before printing.
  const drawn = new Map();
  const draw = (i) => {{
    if (!drawn.has(i)) {{
      const f = figs[i];
      drawn.set(i, Plotly.newPlot("fig" + i, f.data, f.layout, {{responsive: true, displaylogo: false}}));
    }}
    return drawn.get(i);
  }};
  let firstLook;
  const looked = new Promise((r) => {{ firstLook = r; }});
  const seen = new IntersectionObserver((entries) => {{
    for (const e of entries) {{
      if (e.isIntersecting) {{ draw(Number(e.target.id.slice(3))); seen.unobserve(e.target); }}
    }}
    firstLook();
  }}, {{rootMargin: "300px"}});
  figs.forEach((_, i) => seen.observe(document.getElementById("fig" + i)));
  addEventListener("beforeprint", () => figs.forEach((_, i) => draw(i)));
  if (figs.length) await looked;  // the charts on the first screen
  await Promise.all([...drawn.values()]);
  performance.mark("drawn");
  document.body.dataset.drawn = String(drawn.size);
  document.body.dataset.figures = String(figs.length);
}})();
</script>
</body></html>
"""
    return RenderedReport(page, bundle)
