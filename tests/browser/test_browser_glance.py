"""Result pages read at a glance, over the demo, on a phone (390×844), a laptop (1366×768) and a wide
screen (1920×1080): the headline card comes first with units, no chart prints text over its own text
(bounding boxes of the rendered SVG text), the page never scrolls sideways, the laptop shows the
headline and the first chart above the fold, axe-core finds nothing serious or critical, and every CSV
header carries its unit.

The demo takes minutes of engine work: ``XCSKI_TEST_DEMO_DIR`` names a data folder already built with
``xcski demo --reset`` (copied, never changed) and ``XCSKI_TEST_DEMO_LOGIN`` its "email password";
without them the run's demo is built once and copied (tests/support.built_demo)."""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from ..support import (
    REPO,
    built_demo,
    live_server,
    login,
)
from .conftest import shot, sign_in

pytestmark = pytest.mark.browser

VIEWPORTS = {"phone": (390, 844), "laptop": (1366, 768), "wide": (1920, 1080)}
RESULT_KINDS = ("simulation", "pole_analysis", "dtw_compare")
AXE = REPO / "tests" / ".axe" / "node_modules" / "axe-core" / "axe.min.js"

# Visible SVG text of every chart, as boxes; two boxes of one chart that overlap by more than 2 px both
# ways are text printed over text.
TEXT_BOXES = """(root) => Array.from(root.querySelectorAll('.figure')).map((fig) => {
    const boxes = [];
    for (const el of fig.querySelectorAll('.main-svg text, .main-svg .legendtext')) {
        if (el.closest('.modebar-container')) continue;
        const s = getComputedStyle(el);
        if (s.display === 'none' || s.visibility === 'hidden' || Number(s.opacity) === 0) continue;
        if (!el.textContent.trim()) continue;
        const r = el.getBoundingClientRect();
        if (r.width < 1 || r.height < 1) continue;
        boxes.push({t: el.textContent.trim().slice(0, 40), x0: r.left, y0: r.top, x1: r.right, y1: r.bottom});
    }
    return {name: fig.dataset.figure || fig.id, boxes};
})"""


def _overlaps(boxes: list[dict[str, Any]], tol: float = 2.0) -> list[tuple[str, str]]:
    out = []
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            dx = min(a["x1"], b["x1"]) - max(a["x0"], b["x0"])
            dy = min(a["y1"], b["y1"]) - max(a["y0"], b["y0"])
            if dx > tol and dy > tol:
                out.append((a["t"], b["t"]))
    return out


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, str, str]]:
    data = tmp_path_factory.mktemp("demo") / "data"
    email, password = built_demo(tmp_path_factory, data)
    with live_server(data, XCSKI_WORKERS="1") as srv:
        yield srv, email, password


@pytest.fixture(scope="module")
def demo_api(
    demo: Any,
) -> Iterator[tuple[httpx.Client, dict[str, str], dict[str, int]]]:
    srv, email, password = demo
    with httpx.Client(base_url=srv.url, timeout=60) as client:
        headers = login(client, email, password)
        jobs = client.get("/api/v1/jobs?limit=100", headers=headers).json()["items"]
        first = {}
        for j in sorted(jobs, key=lambda j: j["id"]):
            if j["status"] == "succeeded" and j["kind"] in RESULT_KINDS:
                first.setdefault(j["kind"], j["id"])
        assert set(first) == set(RESULT_KINDS), jobs
        yield client, headers, first


@pytest.fixture(scope="module")
def chromium(browser: Any) -> Any:
    """The session's browser (tests/browser/conftest.py): a second sync Playwright in the same
    process fails ("Sync API inside the asyncio loop") once a module before has started the first."""
    return browser


def _open(chromium: Any, srv: Any, size: tuple[int, int], email: str, password: str) -> Any:
    # bypass_csp: only so the test can inject axe-core; the app itself runs under its policy
    ctx = chromium.new_context(
        viewport={"width": size[0], "height": size[1]}, base_url=srv.url, bypass_csp=True
    )
    ctx.set_default_timeout(60_000)
    page = ctx.new_page()
    page.errors = []
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    sign_in(page, email, password)
    return page


@pytest.mark.parametrize("viewport", list(VIEWPORTS))
def test_result_pages_at_a_glance(chromium: Any, demo: Any, demo_api: Any, viewport: str) -> None:
    srv, email, password = demo
    client, headers, jobs = demo_api
    size = VIEWPORTS[viewport]
    page = _open(chromium, srv, size, email, password)
    try:
        for kind in RESULT_KINDS:
            job_id = jobs[kind]
            page.goto(f"/#/jobs/{job_id}")
            card = page.locator("#headline")
            card.wait_for()
            # the headline comes first: right after the page title, before any chart
            first = page.evaluate(
                "() => { const m = document.querySelector('main'); const h = m.querySelector('#headline');"
                " const f = m.querySelector('.figure-card');"
                " return !f || (h.compareDocumentPosition(f) & 4) > 0; }"
            )
            assert first, kind
            head = client.get(f"/api/v1/jobs/{job_id}/headline", headers=headers).json()
            assert 3 <= len(head["items"]) <= 6, head
            texts = card.locator(".hl-value").all_inner_texts()
            assert len(texts) == len(head["items"])
            for item, text in zip(head["items"], texts, strict=True):
                assert item["unit"] is not None
                if item["unit"]:
                    assert item["unit"] in text, (item, text)
            assert card.locator(".hl-sentence").inner_text().strip().endswith(".")
            # every chart drawn, none with text over text
            n = client.get(f"/api/v1/jobs/{job_id}/figures", headers=headers).json()
            page.locator("#figures .figure-card, #figures .error").first.wait_for()
            page.locator("#for-the-scientist > summary").click()  # the method charts draw when unfolded
            page.wait_for_function(
                "(n) => document.querySelectorAll('#figures .figure .main-svg, #scientist-figures .figure"
                " .main-svg').length >= n",
                arg=len(n),
            )
            page.wait_for_timeout(300)  # plotly's responsive relayout after the first draw
            for fig in page.evaluate(TEXT_BOXES, page.locator("main").element_handle()):
                assert _overlaps(fig["boxes"]) == [], (
                    kind,
                    viewport,
                    fig["name"],
                    _overlaps(fig["boxes"]),
                )
            width = page.evaluate("() => [document.documentElement.scrollWidth, window.innerWidth]")
            assert width[0] <= width[1], (kind, viewport, width)
            if viewport in ("laptop", "wide"):
                page.evaluate("() => window.scrollTo(0, 0)")  # opening the fold scrolled the page
                tops = page.evaluate(
                    "() => [document.querySelector('#headline').getBoundingClientRect().bottom,"
                    " document.querySelector('#figures .figure-card').getBoundingClientRect().top]"
                )
                assert tops[0] <= size[1] and tops[1] < size[1], (kind, tops)
            if AXE.exists():
                page.add_script_tag(content=AXE.read_text(encoding="utf-8"))
                found = page.evaluate(
                    "async () => (await axe.run(document, {resultTypes: ['violations']})).violations"
                    ".filter((v) => v.impact === 'serious' || v.impact === 'critical')"
                    ".map((v) => [v.id, v.nodes.length, v.nodes[0].target.join(' ')])"
                )
                assert found == [], (kind, viewport, found)
            shot(page, f"glance-{kind}-{viewport}")
        assert page.errors == []
    finally:
        page.context.close()


def test_csv_headers_carry_units(demo_api: Any) -> None:
    client, headers, jobs = demo_api
    unitless = {
        "stroke",
        "side",
        "cycle",
        "recording",
        "feature",
        "unit",
        "verdict",
        "test",
        "term",
        "metric",
        "component",
        "effort",
        "outlier_why",
        "left_out",
        "reference",
        "method",
        "event",
        "n",
        "z",
        "p",
        "effect_sd",
        "pearson_r",
        "push_scale",
        "left_strokes",
        "right_strokes",
        "mu",
        "frames",
        "kind",
        "file",
        "dtw_distance",
        "dtw_distance_z",
        "session_id",
        "date",
        "left_mean",
        "right_mean",
    }
    # rows of mixed units say theirs in a "unit" (features) or "metric" (symmetry) column
    unitless |= {"session_mean", "baseline_mean", "baseline_sd", "change"}
    unit_re = re.compile(
        r"_(s|ms|N|Ns|kN|W|J|deg|percent|pct|per_min|m_per_s|m2|kg|Hz|m|count|per_100_cycles)$"
    )
    for kind, job_id in jobs.items():
        for table in client.get(f"/api/v1/jobs/{job_id}/tables", headers=headers).json():
            r = client.get(
                f"/api/v1/jobs/{job_id}/tables/{table['name']}",
                params={"format": "csv"},
                headers=headers,
            )
            header = next(csv.reader(io.StringIO(r.text)))
            bad = [h for h in header if h not in unitless and not unit_re.search(h) and not h.endswith("_z")]
            assert bad == [], (kind, table["name"], header)
            assert "_rad" not in ",".join(header)
            if "stroke" in header or "cycle" in header:
                col = header.index("stroke" if "stroke" in header else "cycle")
                first = next(csv.reader(io.StringIO(r.text.splitlines()[1])))
                assert first[col] == "1", (kind, table["name"], first)


def _report_figures(report: str) -> list[dict[str, Any]]:
    """The figures a report embeds, unpacked as its page does (base85 with "." for "<", gzip)."""
    import base64
    import gzip
    import json
    import re

    packed = re.search(r'<script id="figures" type="text/plain">(.*?)</script>', report, re.S)
    assert packed is not None
    return json.loads(gzip.decompress(base64.b85decode(packed.group(1).replace(".", "<"))))


def test_report_size_and_headline(demo_api: Any, tmp_path: Path, chromium: Any) -> None:
    client, headers, jobs = demo_api
    sim = client.get(f"/api/v1/jobs/{jobs['simulation']}", headers=headers).json()
    trial = client.get(f"/api/v1/trials/{sim['trial_ids'][0]}", headers=headers).json()
    r = client.get(f"/api/v1/sessions/{trial['session_id']}/report", headers=headers)
    assert r.status_code == 200
    size = len(r.content)
    assert size <= 2_000_000, size
    path = tmp_path / "report.html"
    path.write_bytes(r.content)
    ctx = chromium.new_context(viewport={"width": 1366, "height": 768})
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.as_uri())
    page.wait_for_function("() => document.body.dataset.drawn !== undefined", timeout=30_000)
    assert errors == []
    assert page.locator(".headline").count() >= 1
    # The demo's charts are lines and bars: the report carries plotly.js's basic bundle, which has
    # every trace type they use (an unknown type would be skipped without an error).
    assert page.locator("#plotly-packed").get_attribute("data-bundle") == "basic"
    used = {t.get("type", "scatter") for fig in _report_figures(r.text) for t in fig["data"]}
    known = set(page.evaluate("() => Object.keys(Plotly.PlotSchema.get().traces)"))
    assert used and used <= known, (used, known)
    shot(page, "glance-report")
    ctx.close()
