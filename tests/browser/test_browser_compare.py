"""Compare pages over the demo on a phone (390×844), a laptop (1366×768) and a wide screen (1920×1080):
two athletes from the roster, two sessions of one athlete from the athlete page, and the team trend.
Every chart drawn without text over text (bounding boxes of the rendered SVG text), no sideways page
scroll, axe-core finds nothing serious or critical, a session without a stored result says so.

The numbers shown are checked against the jobs' own stored tables (the technique job's per-recording
feature means), a different path through the server than the compare routes. The demo comes from
``XCSKI_TEST_DEMO_DIR`` (see test_browser_glance) or is the run's demo, built once
(tests/support.built_demo)."""

from __future__ import annotations

import math
import re
from typing import Any

import pytest

from ..support import REPO
from .conftest import shot
from .test_browser_glance import (
    AXE,
    TEXT_BOXES,
    VIEWPORTS,
    _open,
    _overlaps,
    chromium,
    demo,
    demo_api,
)

pytestmark = pytest.mark.browser
__all__ = ["chromium", "demo", "demo_api"]  # fixtures shared with the glance test

SIGNAL = "RKneeAngles.x"
SCREENSHOT = REPO / "docs" / "screenshots" / "23-compare.png"


def _wait_figures(page: Any, n: int) -> None:
    page.wait_for_function(
        "(n) => document.querySelectorAll('main .figure .main-svg').length >= n",
        arg=n,
        timeout=60_000,
    )
    page.wait_for_timeout(300)  # plotly's responsive relayout after the first draw


def _check_page(page: Any, what: str, viewport: str) -> None:
    for fig in page.evaluate(TEXT_BOXES, page.locator("main").element_handle()):
        assert fig["boxes"], (what, viewport, fig["name"])
        assert _overlaps(fig["boxes"]) == [], (
            what,
            viewport,
            fig["name"],
            _overlaps(fig["boxes"]),
        )
    width = page.evaluate(
        "() => [document.documentElement.scrollWidth, window.innerWidth]"
    )
    assert width[0] <= width[1], (what, viewport, width)
    if AXE.exists():
        if not page.evaluate("() => typeof axe !== 'undefined'"):
            page.add_script_tag(content=AXE.read_text(encoding="utf-8"))
        found = page.evaluate(
            "async () => (await axe.run(document, {resultTypes: ['violations']})).violations"
            ".filter((v) => v.impact === 'serious' || v.impact === 'critical')"
            ".map((v) => [v.id, v.nodes.length, v.nodes[0].target.join(' ')])"
        )
        assert found == [], (what, viewport, found)


def _feature_means(client: Any, headers: dict[str, str]) -> dict[int, float]:
    """Session id → mean peak knee flexion (°) from the technique jobs' own 'features' tables (the
    newest job of a recording wins, as on the compare page)."""
    out: dict[int, float] = {}
    jobs = client.get("/api/v1/jobs?limit=100", headers=headers).json()["items"]
    for job in sorted(jobs, key=lambda j: j["id"]):
        summary = job.get("result_summary") or {}
        if (
            job["kind"] != "dtw_compare"
            or job["status"] != "succeeded"
            or summary.get("signal") != SIGNAL
        ):
            continue
        session_of = {
            t["name"]: client.get(
                f"/api/v1/trials/{t['trial_id']}", headers=headers
            ).json()["session_id"]
            for t in summary["trials"]
        }
        table = client.get(
            f"/api/v1/jobs/{job['id']}/tables/features", headers=headers
        ).json()
        for row in table["rows"]:
            rec = dict(zip(table["columns"], row, strict=True))
            if rec["feature"] == "peak":
                assert rec["unit"] == "°", rec
                out[session_of[rec["recording"]]] = float(rec["session_mean"])
    return out


@pytest.mark.parametrize("viewport", list(VIEWPORTS))
def test_compare_pages(chromium: Any, demo: Any, demo_api: Any, viewport: str) -> None:
    srv, email, password = demo
    client, headers, _ = demo_api
    size = VIEWPORTS[viewport]
    athletes = client.get("/api/v1/athletes", headers=headers).json()["items"]
    synthetic = [a for a in athletes if a["session_count"] >= 2]
    page = _open(chromium, srv, size, email, password)
    try:
        # from the roster: two athletes, their latest sessions, the technique signal overlaid
        page.locator("#compare-athletes").click()
        page.locator("#compare-form").wait_for()
        assert (
            page.locator("#compare-what").input_value() == f"curve:technique:{SIGNAL}"
        )
        _wait_figures(page, 2)
        names = page.locator(
            "#compare-numbers tbody tr td:first-child"
        ).all_inner_texts()
        assert names[0].startswith(athletes[0]["name"]) and names[1].startswith(
            athletes[1]["name"]
        ), names
        assert "(°)" in page.locator("#cmp-sum").inner_text()
        assert re.search(
            r"% of the cycle\.$",
            page.locator("#compare-summary .hl-sentence").inner_text(),
        )
        _check_page(page, "compare athletes", viewport)
        shot(page, f"compare-athletes-{viewport}")
        if viewport == "laptop":
            SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(SCREENSHOT), full_page=True)

        # peak flexion per cycle: the means on the page are the technique jobs' own feature means
        page.locator("#compare-what").select_option(f"metric:peak:{SIGNAL}")
        page.locator("#compare-go").click()
        page.wait_for_function(
            "(k) => document.querySelector('#cmp-sum') && document.querySelector('#cmp-sum').textContent"
            ".startsWith(k)",
            arg="Peak right knee flexion",
        )
        _wait_figures(page, 1)
        sessions = [
            int(v)
            for v in re.search(r"sessions=([\d,]+)", page.url).group(1).split(",")
        ]
        expected = _feature_means(client, headers)
        shown = page.locator("#compare-numbers tbody tr").all()
        for row, sid in zip(shown, sessions, strict=True):
            mean = float(row.locator("td").nth(2).inner_text().replace("−", "-"))
            assert math.isclose(mean, expected[sid], rel_tol=5e-3), (
                sid,
                mean,
                expected[sid],
            )
        _check_page(page, "compare peak", viewport)

        # from an athlete page: its first and latest session; the leg force exists for one only
        one = synthetic[0]
        page.goto(f"/#/athletes/{one['id']}")
        page.locator("#compare-sessions").click()
        page.locator("#compare-form").wait_for()
        _wait_figures(page, 2)
        assert page.locator("#compare-athlete-0").input_value() == str(one["id"])
        assert page.locator("#compare-athlete-1").input_value() == str(one["id"])
        page.locator("#compare-what").select_option("curve:leg_force")
        page.locator("#compare-go").click()
        page.locator(".compare-missing").first.wait_for()
        assert "No stored result" in page.locator(".compare-missing").first.inner_text()
        _wait_figures(page, 2)
        _check_page(page, "compare sessions", viewport)
        shot(page, f"compare-sessions-{viewport}")

        # team trend of peak knee flexion: the latest value of each athlete is the job's feature mean
        page.goto("/#/athletes")
        page.locator("#team-trend").click()
        page.locator("#trend-metric").wait_for()
        page.locator("#trend-metric").select_option(f"metric:peak:{SIGNAL}")
        page.wait_for_function(
            "(k) => document.querySelector('#trend-t') && document.querySelector('#trend-t').textContent"
            ".startsWith(k)",
            arg="Peak right knee flexion",
        )
        _wait_figures(page, 1)
        trend = client.get(
            "/api/v1/team/trend",
            params={"metric": "peak", "signal": SIGNAL},
            headers=headers,
        ).json()
        for a in trend["athletes"]:
            row = page.locator("#trend-table tbody tr", has_text=a["athlete"])
            if a["missing"]:
                assert (
                    "No stored result" in row.inner_text()
                    or "no session" in row.inner_text()
                )
                continue
            latest = a["points"][-1]
            text = row.locator("td").nth(2).inner_text()
            assert math.isclose(
                float(text.split(" ")[0]), expected[latest["session_id"]], rel_tol=5e-3
            ), text
        _check_page(page, "team trend", viewport)
        shot(page, f"compare-trend-{viewport}")
        assert page.errors == []
    finally:
        page.context.close()
