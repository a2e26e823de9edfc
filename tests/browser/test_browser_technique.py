"""Technique baselines in the browser (thesis ch. 4): build a baseline from chosen recordings, see its
envelope, compare a later session with it, read the result figures and tables, follow the athlete's
technique evolution and open a session by clicking its point.

The recordings are synthetic knee-flexion c3d files whose swing-peak flexion is set when they are
written (xcski.demo.gait), so the expected change of the key feature is known in advance."""

from __future__ import annotations

import csv
import io
import re
from typing import Any

import pytest
from xcski.demo.gait import write_knee_c3d

from ..support import ADMIN_EMAIL, ADMIN_PASSWORD, wait_job
from .conftest import assert_labelled, shot, sign_in

pytestmark = pytest.mark.browser

SIGNAL = "RKneeAngles.x"
DATES = ["2026-01-05", "2026-01-12", "2026-01-26"]
PEAKS_DEG = [60.0, 60.0, 70.0]  # the swing peak grows by 10° in the last session


def _upload(client: Any, headers: dict[str, str], session_id: int, path: Any) -> dict[str, Any]:
    r = client.post(
        f"/api/v1/sessions/{session_id}/trials",
        files={"file": (path.name, path.read_bytes())},
        headers=headers,
    )
    assert r.status_code == 201, r.text
    return r.json()


def _click_point(page: Any, selector: str, trace: int, index: int) -> None:
    """Click a plotted point where plotly draws it (axis offset + data-to-pixel of its x and y)."""
    x, y = page.locator(selector).evaluate(
        """(gd, [trace, index]) => {
            const t = gd._fullData[trace], xa = gd._fullLayout.xaxis, ya = gd._fullLayout.yaxis;
            const r = gd.querySelector('.nsewdrag').getBoundingClientRect();
            return [r.left + xa.l2p(xa.d2l(t.x[index])), r.top + ya.l2p(ya.d2l(t.y[index]))];
        }""",
        [trace, index],
    )
    page.mouse.move(x, y)
    page.mouse.click(x, y)


def _check_figure(page: Any, selector: str) -> dict[str, Any]:
    div = page.locator(selector)
    div.locator(".main-svg").first.wait_for()
    drawn = div.evaluate(
        """(gd) => ({traces: gd._fullData.length,
                     svg: gd.querySelectorAll('.scatterlayer .trace, .barlayer .trace').length,
                     x: gd._fullLayout.xaxis.title.text, y: gd._fullLayout.yaxis.title.text})"""
    )
    assert drawn["traces"] >= 1 and drawn["svg"] >= 1, (selector, drawn)
    assert drawn["x"] and drawn["y"], (selector, drawn)
    return drawn


def test_browser_baseline_comparison_and_evolution(new_page: Any, api: Any, tmp_path: Any) -> None:
    client, headers = api
    athlete = client.post(
        "/api/v1/athletes", json={"name": "Kari Knee", "height_m": 1.74, "mass_kg": 66}, headers=headers
    ).json()
    sessions, trials = [], []
    for k, (date, peak) in enumerate(zip(DATES, PEAKS_DEG, strict=True)):
        s = client.post(
            "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": date}, headers=headers
        ).json()
        path = tmp_path / f"knee_{k}.c3d"
        write_knee_c3d(path, peak_deg=peak, seed=k)
        sessions.append(s)
        trials.append(_upload(client, headers, s["id"], path))

    page = new_page()
    sign_in(page, ADMIN_EMAIL, ADMIN_PASSWORD)
    page.goto(f"/#/athletes/{athlete['id']}")
    page.get_by_text("Nothing to show yet").wait_for()

    # --- build the baseline from the first two sessions ---------------------------------------
    page.locator("#build-baseline").click()
    for t in trials[:2]:
        page.get_by_label(re.compile(rf"^{t['original_name']} ")).check()
    assert_labelled(page)
    page.get_by_label("Signal to track").fill(SIGNAL)
    page.get_by_label("Name", exact=True).fill("January reference")
    page.get_by_role("button", name="Build baseline", exact=True).click()
    panel = page.locator(".job-panel")
    panel.locator('[data-status="succeeded"]').wait_for(timeout=120_000)
    link = page.locator("#baselines a", has_text="January reference")
    link.wait_for()
    baselines = client.get(f"/api/v1/athletes/{athlete['id']}/baselines", headers=headers).json()
    assert [(b["signal"], sorted(b["member_trial_ids"])) for b in baselines] == [
        (SIGNAL, sorted(t["id"] for t in trials[:2]))
    ]
    link.click()
    page.wait_for_url(re.compile(rf"#/baselines/{baselines[0]['id']}$"))
    drawn = _check_figure(page, "#baseline-envelope")
    assert "cycle" in drawn["x"] and "deg" in drawn["y"]  # degrees at the edges (DESIGN conventions)
    shot(page, "20-baseline-envelope")

    # --- the first two sessions compared through the API, the last one through the page ----------
    r = client.post(
        f"/api/v1/baselines/{baselines[0]['id']}/compare",
        json={"trial_ids": [t["id"] for t in trials[:2]]},
        headers=headers,
    )
    assert r.status_code == 202, r.text
    assert wait_job(client, headers, r.json()["id"])["status"] == "succeeded"

    page.goto(f"/#/sessions/{sessions[2]['id']}")
    page.locator(f"#use-trial-{trials[2]['id']}").check()
    page.locator('button[data-kind="dtw_compare"]').click()
    page.get_by_label("Baseline", exact=True).select_option(str(baselines[0]["id"]))
    page.locator('form.launcher[data-kind="dtw_compare"]').get_by_role("button", name="Run").click()
    panel = page.locator(".job-panel").first
    panel.locator('[data-status="succeeded"]').wait_for(timeout=120_000)
    job_id = int(panel.get_attribute("data-job-id"))
    panel.get_by_role("link", name="Open result").click()
    page.wait_for_url(re.compile(rf"#/jobs/{job_id}$"))
    # The first screen says in words what changed, with p, and how the score is defined.
    said = page.locator("#comparison").inner_text()
    assert "peak: changed (p" in said and "SE = √" in said and "Cycles from foot-strike events." in said
    listed = client.get(f"/api/v1/jobs/{job_id}/figures", headers=headers).json()
    assert listed
    page.locator("#for-the-scientist > summary").click()  # the method charts are folded
    for spec in listed:
        _check_figure(page, f'main [data-figure="{spec["name"]}"]')
    # The features table: the swing peak of the last session is 10° above the baseline's.
    tables = client.get(f"/api/v1/jobs/{job_id}/tables", headers=headers).json()
    assert tables
    for spec in tables:
        page.locator(f'main [data-table-card="{spec["name"]}"]').locator("tbody tr").first.wait_for()
    feature_spec = next(t for t in tables if t["name"] == "features")
    card = page.locator(f'main [data-table-card="{feature_spec["name"]}"]')
    with page.expect_download() as info:
        card.locator('button[data-table="features"]').click()
    path = tmp_path / info.value.suggested_filename
    info.value.save_as(path)
    rows = list(csv.DictReader(io.StringIO(path.read_text())))
    assert len(rows) == card.locator("tbody tr").count()
    shot(page, "21-comparison-result")
    peak = [r for r in rows if r["feature"] == "peak"]
    assert len(peak) == 1
    assert peak[0]["unit"] == "°"  # angles in degrees at the edges (DESIGN conventions)
    assert float(peak[0]["change"]) == pytest.approx(PEAKS_DEG[2] - PEAKS_DEG[0], abs=1.5)

    # --- technique evolution on the athlete page: a point per session, click opens it ------------
    page.goto(f"/#/athletes/{athlete['id']}")
    page.locator("#evolution-figure .main-svg").first.wait_for()
    evo = client.get(
        f"/api/v1/athletes/{athlete['id']}/evolution", params={"signal": SIGNAL}, headers=headers
    ).json()
    assert [p["session_id"] for p in evo["points"]] == [s["id"] for s in sessions]
    assert page.locator("#evolution-figure").evaluate("(gd) => gd._fullData[0].x.length") == len(sessions)
    _check_figure(page, "#evolution-figure")
    # The key-feature table under the chart, in degrees: each session's swing peak as written.
    table = page.locator("#evolution-table table")
    heads = table.locator("thead th").all_inner_texts()
    col = heads.index("peak (°)")
    for k, tr in enumerate(table.locator("tbody tr").all()):
        value = float(tr.locator("td").nth(col).inner_text().split(" (z")[0])
        assert value == pytest.approx(PEAKS_DEG[k], abs=2.0), (k, value)
    shot(page, "22-athlete-evolution")
    with page.expect_download() as info:
        page.get_by_role("button", name="⇩ CSV").click()
    evo_path = tmp_path / info.value.suggested_filename
    info.value.save_as(evo_path)
    evo_csv = list(csv.DictReader(io.StringIO(evo_path.read_text())))
    assert [int(r["session_id"]) for r in evo_csv] == [s["id"] for s in sessions]
    # The last session drifted from the reference: its distance is the largest.
    distances = [float(r["dtw_distance"]) for r in evo_csv]
    assert distances[2] == max(distances)
    # The CSV is in degrees, as the screen (issue 20: it was in radians), and says so in its header.
    for k, r in enumerate(evo_csv):
        assert float(r["peak_deg"]) == pytest.approx(PEAKS_DEG[k], abs=2.0), (k, r)
    _click_point(page, "#evolution-figure", 0, 2)
    page.wait_for_url(re.compile(rf"#/sessions/{sessions[2]['id']}$"))
    page.locator("#trials").wait_for()

    # --- the roster sparkline now shows this athlete's evolution ---------------------------------
    page.goto("/#/athletes")
    row = page.locator("main table tbody tr", has_text="Kari Knee")
    row.locator("svg.sparkline polyline").wait_for()
    points = row.locator("svg.sparkline polyline").get_attribute("points").split()
    assert len(points) == len(sessions)
