"""A session report as one self-contained HTML file: figures embedded with plotly.js inline, so it
opens offline and prints; every figure comes from the same builders the API serves."""

from __future__ import annotations

import html
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import plotly

PLOTLY_JS = Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"


@dataclass
class ReportSection:
    title: str
    status: str
    figures: list[tuple[str, dict[str, Any]]] = field(default_factory=list)  # (title, plotly JSON)
    tables: list[tuple[str, list[str], list[list[Any]]]] = field(default_factory=list)
    note: str = ""


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return html.escape(f"{value:.4g}")
    if value is None:
        return "—"
    return html.escape(str(value))


def _table(columns: Sequence[str], rows: Sequence[Sequence[Any]], limit: int = 200) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{_cell(v)}</td>" for v in row) + "</tr>" for row in rows[:limit])
    more = f"<p class=muted>{len(rows) - limit} more rows in the CSV export.</p>" if len(rows) > limit else ""
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>{more}"


def render_session_report(
    *,
    team: str,
    athlete: dict[str, Any],
    session: dict[str, Any],
    recordings: list[dict[str, Any]],
    sections: list[ReportSection],
    generated_at: str,
) -> str:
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
            ["file", "kind", "rate (Hz)", "frames", "duration (s)"],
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
        for title, fig in section.figures:
            idx = len(figure_payloads)
            figure_payloads.append(fig)
            parts.append(
                f"<figure><figcaption>{html.escape(title)}</figcaption>"
                f"<div class=plot id=fig{idx}></div></figure>"
            )
        for title, columns, rows in section.tables:
            parts.append(f"<h3>{html.escape(title)}</h3>{_table(columns, rows)}")
        parts.append("</section>")
    data = json.dumps(figure_payloads).replace("</", "<\\/")
    title = f"XC Ski Lab — {athlete.get('name', '')}, {session.get('date', '')}"
    return f"""<!doctype html>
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
@media print{{.plot{{height:360px}} body{{margin:0}} section{{break-before:page}}}}
</style></head><body>
<h1>{html.escape(title)}</h1>
<p class=muted>Team {html.escape(team)} · generated {html.escape(generated_at)}</p>
{"".join(parts)}
<footer>Made with XC Ski Lab. Simulation after Bruzzo (2017), ch. 2–3; DTW baselines ch. 4; pole IMU ch. 5.
Figures marked synthetic come from generated data.</footer>
<script>{PLOTLY_JS.read_text(encoding="utf-8")}</script>
<script id="figures" type="application/json">{data}</script>
<script>
const figs = JSON.parse(document.getElementById("figures").textContent);
figs.forEach((f, i) => Plotly.newPlot("fig" + i, f.data, f.layout, {{responsive: true, displaylogo: false}}));
</script>
</body></html>
"""
