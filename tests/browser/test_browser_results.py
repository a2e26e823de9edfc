"""Engine results in the browser: stroke forces (simulation, thesis ch. 2) with the what-if sliders and
the animated leg, and pole angles (ch. 5) from IMU and push-button files uploaded together.

The pole files are written from a synthetic session whose pole plants are known, so the per-cycle
table can be checked against that truth."""

from __future__ import annotations

import csv
import io
import re
from typing import Any

import numpy as np
import pytest
from xcski import io as readers
from xcski.engines.poles import synthetic

from ..support import ADMIN_EMAIL, ADMIN_PASSWORD
from .conftest import assert_labelled, shot, sign_in

pytestmark = pytest.mark.browser

AXES_TITLES = """(gd) => {
    const L = gd._fullLayout;
    const names = Object.keys(L).filter((k) => /^([xy]axis|scene)\\d*$/.test(k));
    const titles = [];
    for (const n of names) {
        const axes = n.startsWith("scene") ? ["xaxis", "yaxis", "zaxis"].map((a) => L[n][a]) : [L[n]];
        if (n.startsWith("scene")) for (const a of axes) titles.push(a.title.text);
        else if (L[n].visible !== false) titles.push(L[n].title.text);
    }
    return {traces: gd._fullData.length, titles,
            svg: gd.querySelectorAll('.scatterlayer .trace, .barlayer .trace, .gl-container canvas').length};
}"""


def _all_figures_drawn(page: Any, client: Any, headers: dict[str, str], job_id: int) -> list[str]:
    listed = client.get(f"/api/v1/jobs/{job_id}/figures", headers=headers).json()
    assert listed
    fold = page.locator("#for-the-scientist")
    if not fold.evaluate("(d) => d.open"):
        fold.locator("> summary").click()  # method charts are folded for the scientist
    for spec in listed:
        div = page.locator(f'main [data-figure="{spec["name"]}"]')
        div.locator(".main-svg").first.wait_for()
        drawn = div.evaluate(AXES_TITLES)
        assert drawn["traces"] >= 1 and drawn["svg"] >= 1, (spec, drawn)
        assert drawn["titles"] and all(drawn["titles"]), (spec, drawn)  # units on every axis
    return [s["name"] for s in listed]


def _session(client: Any, headers: dict[str, str], name: str) -> dict[str, Any]:
    athlete = client.post(
        "/api/v1/athletes", json={"name": name, "height_m": 1.83, "mass_kg": 80}, headers=headers
    ).json()
    return client.post(
        "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": "2026-02-01"}, headers=headers
    ).json()


def test_browser_stroke_forces_and_what_if(new_page: Any, api: Any) -> None:
    client, headers = api
    session = _session(client, headers, "Sim Sigrid")
    page = new_page()
    sign_in(page, ADMIN_EMAIL, ADMIN_PASSWORD)
    page.goto(f"/#/sessions/{session['id']}")
    page.locator('button[data-kind="simulation"]').click()
    form = page.locator('form.launcher[data-kind="simulation"]')
    # The form comes from the job kind's schema: defaults filled, nested athlete values grouped.
    kinds = {k["kind"]: k for k in client.get("/api/v1/job-kinds", headers=headers).json()}
    defaults = kinds["simulation"]["defaults"]
    assert form.get_by_label("Strokes").input_value() == str(defaults["strokes"])
    assert form.locator('fieldset[data-param="athlete"] legend').count() == 1
    assert "(m)" in form.locator('fieldset[data-param="athlete"]').inner_text()  # unit of the height
    assert_labelled(page)
    form.get_by_label("Strokes").fill("2")
    # No binding-force recording in this session: the thesis's reference stroke is an explicit choice.
    form.get_by_label(re.compile("reference stroke", re.I)).check()
    form.get_by_role("button", name="Run").click()
    panel = page.locator(".job-panel").first
    panel.locator('[data-status="succeeded"]').wait_for(timeout=150_000)
    job_id = int(panel.get_attribute("data-job-id"))
    panel.get_by_role("link", name="Open result").click()
    page.wait_for_url(re.compile(rf"#/jobs/{job_id}$"))
    names = _all_figures_drawn(page, client, headers, job_id)
    assert {"forces", "speed", "leg"} <= set(names)
    assert_labelled(page)  # the what-if sliders

    # The animated leg: frames were added and the Play button moves it.
    leg = page.locator('#figures [data-figure="leg"]')
    n_frames = leg.evaluate("(gd) => (gd._transitionData._frames || []).length")
    assert n_frames > 1
    before = leg.evaluate("(gd) => JSON.stringify(Array.from(gd._fullData[0].x))")
    page.get_by_role("button", name="Play animation").click()
    page.wait_for_function(
        """(before) => {
            const gd = document.querySelector('#figures [data-figure="leg"]');
            return JSON.stringify(Array.from(gd._fullData[0].x)) !== before;
        }""",
        arg=before,
        timeout=20_000,
    )
    page.get_by_role("button", name="Pause").click()

    # What-if: a higher friction coefficient must slow the skier (Coulomb friction opposes motion, eq. 2.23).
    panel = page.locator("#what-if")
    slider = panel.locator('input[data-param="mu"]')
    start = float(slider.input_value())
    slider.fill(f"{min(start + 0.05, float(slider.get_attribute('max'))):g}")
    panel.locator("#what-if-figure .main-svg").first.wait_for(timeout=150_000)
    traces = panel.locator("#what-if-figure").evaluate("(gd) => gd._fullData.map((t) => t.name)")
    assert "stored run" in traces and len(traces) >= 2  # the re-run is overlaid on the stored run
    # Only the moved slider is sent: the other conditions stay those of the stored run.
    changes = panel.locator("dl dd dl").first.inner_text()
    assert "mu" in changes and "skating" not in changes and "mass" not in changes, changes
    summary = panel.locator("dl").first.inner_text()
    assert "delta mean speed" in summary
    delta = float(re.search(r"delta mean speed\s+(-?[\d.e+-]+)", summary).group(1))
    assert delta < 0
    shot(page, "30-stroke-forces")

    tables = client.get(f"/api/v1/jobs/{job_id}/tables", headers=headers).json()
    for spec in tables:
        page.locator(f'main [data-table-card="{spec["name"]}"]').locator("tbody tr").first.wait_for()


def test_browser_pole_angles(new_page: Any, api: Any, tmp_path: Any) -> None:
    client, headers = api
    session = _session(client, headers, "Pole Per")
    truth = synthetic.pole_session(n_cycles=12, rate=200.0, seed=5)
    readers.write_imu_csv(tmp_path / "grip.csv", truth.grip.time, truth.grip.acc, truth.grip.gyro)
    readers.write_button_log(tmp_path / "button.csv", truth.button_time, truth.button_state)
    page = new_page()
    sign_in(page, ADMIN_EMAIL, ADMIN_PASSWORD)
    page.goto(f"/#/sessions/{session['id']}")
    # Two files chosen at once: each gets its own row, bar and detected kind.
    page.locator("#upload-input").set_input_files([str(tmp_path / "grip.csv"), str(tmp_path / "button.csv")])
    for name, kind in (("grip.csv", "imu_csv"), ("button.csv", "button_log")):
        row = page.locator(f'#upload-list li[data-file="{name}"]')
        row.locator(".detected-kind").wait_for()
        assert row.locator(".detected-kind").get_attribute("data-kind") == kind
    trials = client.get(f"/api/v1/sessions/{session['id']}/trials", headers=headers).json()
    assert len(trials) == 2
    for t in trials:
        page.locator(f"#use-trial-{t['id']}").check()
    page.locator('button[data-kind="pole_analysis"]').click()
    form = page.locator('form.launcher[data-kind="pole_analysis"]')
    assert_labelled(page)
    form.get_by_label("Pole length to the grip sensor (m)").fill(str(truth.pole_length))
    form.get_by_role("button", name="Run").click()
    panel = page.locator(".job-panel").first
    panel.locator('[data-status="succeeded"]').wait_for(timeout=150_000)
    job_id = int(panel.get_attribute("data-job-id"))
    panel.get_by_role("link", name="Open result").click()
    page.wait_for_url(re.compile(rf"#/jobs/{job_id}$"))
    names = _all_figures_drawn(page, client, headers, job_id)
    assert "roll_pitch" in names
    shot(page, "31-pole-angles")

    tables = client.get(f"/api/v1/jobs/{job_id}/tables", headers=headers).json()
    assert tables
    for spec in tables:
        card = page.locator(f'main [data-table-card="{spec["name"]}"]')
        card.locator("tbody tr").first.wait_for()
    cycles = next(t for t in tables if "cycle" in t["name"])
    card = page.locator(f'main [data-table-card="{cycles["name"]}"]')
    with page.expect_download() as info:
        card.locator(f'button[data-table="{cycles["name"]}"]').click()
    path = tmp_path / info.value.suggested_filename
    info.value.save_as(path)
    rows = list(csv.DictReader(io.StringIO(path.read_text())))
    plant_col = next(c for c in rows[0] if "plant" in c)
    plants = np.array([float(r[plant_col]) for r in rows])
    # Every detected pole plant lies within 20 ms of a true one (synthetic truth on the grip clock).
    nearest = np.min(np.abs(plants[:, None] - truth.plant_times[None, :]), axis=1)
    assert np.all(nearest < 0.02), nearest
