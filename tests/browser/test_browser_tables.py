"""Per-cycle tables sort by any column (click or keyboard, aria-sort says the order) and mark outliers
with why; launch forms name parameters in coach words with units, the advanced ones folded. Over the
demo (see test_browser_glance for XCSKI_TEST_DEMO_DIR), on a phone, a laptop and a wide screen: the
table scrolls inside its card, never the page sideways."""

from __future__ import annotations

from typing import Any

import pytest

from .conftest import shot
from .test_browser_glance import AXE, VIEWPORTS, _open, chromium, demo, demo_api

pytestmark = pytest.mark.browser
__all__ = ["chromium", "demo", "demo_api"]  # fixtures shared with the glance test

COLUMN = "Cycle time (s)"


def _column(page: Any, table: Any, label: str) -> list[float]:
    heads = table.locator("thead th").all_inner_texts()
    j = heads.index(label)
    cells = table.locator(f"tbody tr td:nth-child({j + 1})").all_inner_texts()
    return [float(c.replace("−", "-")) for c in cells if c.strip() not in ("", "—")]


def _no_sideways_page_scroll(page: Any, what: str) -> None:
    width = page.evaluate("() => [document.documentElement.scrollWidth, window.innerWidth]")
    assert width[0] <= width[1], (what, width)


@pytest.mark.parametrize("viewport", list(VIEWPORTS))
def test_cycle_table_sorts_and_marks_outliers(
    chromium: Any, demo: Any, demo_api: Any, viewport: str
) -> None:
    srv, email, password = demo
    client, headers, jobs = demo_api
    page = _open(chromium, srv, VIEWPORTS[viewport], email, password)
    try:
        job_id = jobs["pole_analysis"]
        page.goto(f"/#/jobs/{job_id}")
        card = page.locator('[data-table-card="cycles"]')
        table = card.locator("table")
        table.locator("tbody tr").first.wait_for()
        spec = client.get(
            f"/api/v1/jobs/{job_id}/tables/cycles", headers=headers
        ).json()
        assert spec["columns"][-1] == "outlier_why"
        heads = table.locator("thead th").all_inner_texts()
        assert heads[-1] == "Outlier why" and COLUMN in heads
        # the rows as stored, in stroke order; then sorted by the column, by click and by keyboard
        j = spec["columns"].index("cycle_time_s")
        stored = [r[j] for r in spec["rows"] if r[j] is not None]
        th = table.locator("thead th", has_text=COLUMN)
        assert th.get_attribute("aria-sort") == "none"
        th.locator("button").click()
        assert th.get_attribute("aria-sort") == "ascending"
        assert _column(page, table, COLUMN) == pytest.approx(sorted(stored), rel=1e-3)
        th.locator("button").focus()
        page.keyboard.press("Enter")
        assert th.get_attribute("aria-sort") == "descending"
        assert _column(page, table, COLUMN) == pytest.approx(
            sorted(stored, reverse=True), rel=1e-3
        )
        first = table.locator("thead th").first
        assert first.get_attribute("aria-sort") == "none"
        page.keyboard.press(
            "Shift+Tab"
        )  # the previous header is reachable by keyboard too
        page.keyboard.press(" ")
        assert table.locator('thead th[aria-sort="ascending"]').count() == 1
        # outliers: the rows with a reason are marked, and say why
        why = [r[-1] for r in spec["rows"]]
        marked = table.locator("tbody tr.outlier")
        assert marked.count() == sum(1 for w in why if w)
        for k in range(marked.count()):
            assert marked.nth(k).locator("td.why").inner_text().startswith("Outlier: ")
        assert card.locator("p.muted.small", has_text="outlier").count() == 1
        if AXE.exists():
            page.add_script_tag(content=AXE.read_text(encoding="utf-8"))
            found = page.evaluate(
                "async () => (await axe.run(document, {resultTypes: ['violations']})).violations"
                ".filter((v) => v.impact === 'serious' || v.impact === 'critical')"
                ".map((v) => [v.id, v.nodes.length, v.nodes[0].target.join(' ')])"
            )
            assert found == [], (viewport, found)
        _no_sideways_page_scroll(page, f"cycle table, {viewport}")
        shot(page, f"tables-sorted-{viewport}")

        # the launch form of a pole analysis: coach words, units, advanced settings folded
        trial = client.get(f"/api/v1/jobs/{job_id}", headers=headers).json()[
            "trial_ids"
        ][0]
        session = client.get(f"/api/v1/trials/{trial}", headers=headers).json()[
            "session_id"
        ]
        page.goto(f"/#/sessions/{session}")
        page.locator('button[data-kind="pole_analysis"]').click()
        form = page.locator('form.launcher[data-kind="pole_analysis"]')
        form.wait_for()
        text = form.inner_text()
        assert "Pole length to the grip sensor (m)" in text
        for code in ("Grip Trial Id", "Button Offset S", "hypothesis 2", "_"):
            assert code not in text, code
        advanced = form.locator("details.advanced")
        assert advanced.count() == 1 and not advanced.evaluate("(d) => d.open")
        assert not form.get_by_label("Button clock offset (s)").is_visible()
        advanced.locator("summary").click()
        assert form.get_by_label("Button clock offset (s)").is_visible()
        _no_sideways_page_scroll(page, f"launch form, {viewport}")
        shot(page, f"launch-form-pole-{viewport}")
        assert page.errors == []
    finally:
        page.context.close()
