"""A coach with real files in the session page (issue 19): the importer's questions as a form with its
guesses marked, a preview of every recording (channels over time, markers in 3-D), import options
changed later (analyses of the old import marked outdated), and a delete that says what goes.

Real files: gaitmap's IMU sample (no units, no time column: the importer must ask) and OpenSim's
walking2.c3d, checked against ezc3d, an independent c3d reader.
"""

from __future__ import annotations

import re
from typing import Any

import ezc3d
import pytest

from ..conftest import EXTERNAL
from ..support import ADMIN_EMAIL, ADMIN_PASSWORD
from .conftest import shot, sign_in

IMU_CSV = EXTERNAL / "gaitmap" / "imu_sample.csv"
WALKING = EXTERNAL / "opensim-core" / "walking2.c3d"


def _digits(text: str) -> str:
    """Numbers as the page may group them (1,234 or 1 234) back to plain digits."""
    return re.sub(r"(?<=\d)[,\u202f\u00a0](?=\d{3})", "", text)


@pytest.fixture()
def session_page(new_page: Any, api: Any) -> tuple[Any, int]:
    client, headers = api
    athlete = client.post(
        "/api/v1/athletes",
        json={"name": "Ida Preview", "sex": "female", "height_m": 1.70, "mass_kg": 62},
        headers=headers,
    ).json()
    session = client.post(
        "/api/v1/sessions",
        json={"athlete_id": athlete["id"], "date": "2026-12-12"},
        headers=headers,
    ).json()
    page = new_page()
    sign_in(page, ADMIN_EMAIL, ADMIN_PASSWORD)
    page.goto(f"/#/sessions/{session['id']}")
    page.locator("#dropzone").wait_for()
    return page, session["id"]


def test_import_options_form_preview_reimport_and_delete(
    session_page: Any, api: Any
) -> None:
    page, session_id = session_page
    client, headers = api

    # --- a CSV without units or time: the importer's questions, guesses marked -----------------
    page.locator("#upload-input").set_input_files(str(IMU_CSV))
    row = page.locator('#upload-list li[data-file="imu_sample.csv"]')
    form = row.locator("form.import-options")
    form.wait_for(timeout=60_000)
    assert "Not stored yet" in row.inner_text()
    acc = form.get_by_label("Accelerometer unit")
    gyro = form.get_by_label("Gyroscope unit")
    rate = form.get_by_label("Sampling rate (Hz)")
    # The guesses come from the data (gravity in m/s², gyro too fast for rad/s) and say so.
    assert acc.input_value() == "m/s^2" and gyro.input_value() == "deg/s"
    assert (
        form.locator('[data-guess="acc_unit"]')
        .inner_text()
        .startswith("A guess, please check")
    )
    assert rate.input_value() == ""  # nothing in the file gives the rate: no guess
    assert (
        client.get(f"/api/v1/sessions/{session_id}/trials", headers=headers).json()
        == []
    )
    shot(page, "19-import-options-form")
    form.get_by_role("button", name="Import with these options").click()
    assert (
        "positive number" in form.locator(".error").inner_text()
    )  # the empty rate is caught
    rate.fill("204.8")
    form.get_by_role("button", name="Import with these options").click()
    row = page.locator('#upload-list li[data-file="imu_sample.csv"]')
    row.locator(".detected-kind").wait_for(timeout=60_000)
    assert "imported with" in row.inner_text()
    (stored,) = client.get(
        f"/api/v1/sessions/{session_id}/trials", headers=headers
    ).json()
    assert stored["meta"]["rate_hz"] == pytest.approx(204.8)
    assert stored["meta"]["import_options"] == {
        "acc_unit": "m/s^2",
        "gyro_unit": "deg/s",
        "rate": 204.8,
    }
    # two header rows (sensor, axis), then one row per sample with its index in the first column
    frames = int(IMU_CSV.read_text().rstrip().rsplit("\n", 1)[1].split(",", 1)[0]) + 1
    assert stored["meta"]["n_frames"] == frames

    # --- preview of the IMU: channels with units, drawn -----------------------------------------
    imu_row = page.locator(f'#trials tr[data-trial-id="{stored["id"]}"]')
    imu_row.get_by_role("button", name=re.compile("Preview")).click()
    card = page.locator(f'[data-preview="{stored["id"]}"]')
    card.locator(".main-svg").first.wait_for(timeout=60_000)
    facts = card.locator("dl").inner_text()
    assert "204.8 Hz" in facts and "m/s" in facts
    assert f"{frames} frames" in _digits(facts)

    # --- walking2.c3d: facts as ezc3d reads them, markers in 3-D ---------------------------------
    page.locator("#upload-input").set_input_files(str(WALKING))
    uploaded = page.locator('#upload-list li[data-file="walking2.c3d"]')
    uploaded.locator(".detected-kind").wait_for(timeout=60_000)
    uploaded.get_by_role("button", name="Show preview").click()
    c3d_trial = next(
        t
        for t in client.get(
            f"/api/v1/sessions/{session_id}/trials", headers=headers
        ).json()
        if t["original_name"] == "walking2.c3d"
    )
    card = page.locator(f'[data-preview="{c3d_trial["id"]}"]')
    card.locator(f"#preview-scene-{c3d_trial['id']} .main-svg").first.wait_for(
        timeout=60_000
    )
    c = ezc3d.c3d(str(WALKING))
    rate = float(c["header"]["points"]["frame_rate"])
    n_frames = (
        int(c["header"]["points"]["last_frame"])
        - int(c["header"]["points"]["first_frame"])
        + 1
    )
    facts = card.locator("dl").inner_text()
    assert f"{rate:g} Hz" in facts and f"{n_frames} frames" in _digits(facts)
    assert card.get_by_text("Markers in 3-D").count() == 1
    # the scene's slider steps through the trial; its first marker set is the file's markers
    n_markers = page.evaluate(
        f"document.querySelector('#preview-scene-{c3d_trial['id']}').data[0].x.length"
    )
    labels = [str(x).strip() for x in c["parameters"]["POINT"]["LABELS"]["value"]]
    assert 0 < n_markers <= len(labels)
    # pick two channels: the chart redraws with just those
    picker = card.locator("select.channel-picker")
    first_two = picker.locator("option").evaluate_all(
        "os => os.slice(0, 2).map(o => o.value)"
    )
    picker.select_option(first_two)
    card.get_by_role("button", name="Show these channels").click()
    page.wait_for_function(
        "(id) => { const d = document.getElementById(id); return d && d.data && d.data.length === 2; }",
        arg=f"preview-plot-{c3d_trial['id']}",
        timeout=60_000,
    )
    shot(page, "19-preview-c3d")

    # --- an analysis of the IMU, then the options changed: the analysis is marked outdated -------
    job = client.post(
        "/api/v1/jobs",
        json={"kind": "pole_analysis", "trial_ids": [stored["id"]]},
        headers=headers,
    )
    assert job.status_code == 202, job.text
    page.reload()
    page.locator(f'[data-job-id="{job.json()["id"]}"]').wait_for(timeout=60_000)
    imu_row = page.locator(f'#trials tr[data-trial-id="{stored["id"]}"]')
    imu_row.get_by_role("button", name=re.compile("Import options")).click()
    dialog = page.locator("dialog")
    dialog.get_by_label("Sampling rate (Hz)").wait_for()
    assert (
        dialog.get_by_label("Sampling rate (Hz)").input_value() == "204.8"
    )  # what it was read with
    dialog.get_by_label("Sampling rate (Hz)").fill("102.4")
    dialog.get_by_role("button", name="Import again with these options").click()
    dialog.wait_for(state="detached", timeout=60_000)
    again = client.get(f"/api/v1/trials/{stored['id']}", headers=headers).json()
    assert again["meta"]["rate_hz"] == pytest.approx(102.4)
    assert again["meta"]["duration_s"] == pytest.approx(frames / 102.4)
    outdated = page.locator(f'[data-job-id="{job.json()["id"]}"] .outdated')
    outdated.wait_for(timeout=30_000)
    assert "imu_sample.csv" in outdated.inner_text()

    # --- delete the c3d: the dialog says what goes ------------------------------------------------
    row = page.locator(f'#trials tr[data-trial-id="{c3d_trial["id"]}"]')
    row.get_by_role("button", name="Delete walking2.c3d").click()
    dialog = page.locator("dialog")
    assert "walking2.c3d and its stored file will be deleted" in dialog.inner_text()
    dialog.get_by_role("button", name="Delete").click()
    dialog.wait_for(state="detached", timeout=30_000)
    assert (
        client.get(f"/api/v1/trials/{c3d_trial['id']}", headers=headers).status_code
        == 404
    )
    page.locator(f'#trials tr[data-trial-id="{c3d_trial["id"]}"]').wait_for(
        state="detached"
    )


def test_a_failed_job_says_what_it_ran_and_runs_again_with_changes(session_page: Any, api: Any) -> None:
    page, session_id = session_page
    client, headers = api
    page.locator('button[data-kind="selftest"]').click()
    form = page.locator('form.launcher[data-kind="selftest"]')
    form.get_by_label("Fail").check()
    form.get_by_label("Steps").fill("3")
    form.get_by_role("button", name="Run").click()
    failed = page.locator(".job-panel").first
    failed.locator('[data-status="failed"]').wait_for(timeout=90_000)
    sentence = failed.get_by_role("alert").inner_text()
    # what ran, on what, with which parameters, why it stopped and what to do — in one sentence
    assert "on no recording with" in sentence and "steps: 3" in sentence and "fail: yes" in sentence
    assert "asked to fail" in sentence and "Run again with changes" in sentence
    # the technical log: the run's stages with their times, and why it stopped
    failed.locator("summary", has_text="Technical log").click()
    log = failed.locator("pre.job-log")
    page.wait_for_function("(el) => el.textContent.includes('failed')", arg=log.element_handle())
    text = log.inner_text()
    assert re.search(r"^\s*0\.000 s  started", text, re.M), text
    assert re.search(r"^\s*\d+\.\d{3} s  run 1 of selftest on 0 recording", text, re.M), text
    assert "failed: the self-test was asked to fail" in text
    old_id = int(failed.get_attribute("data-job-id"))
    failed.get_by_role("button", name="Run again with changes").click()
    form = page.locator('form.launcher[data-kind="selftest"]')
    assert form.get_by_label("Fail").is_checked() and form.get_by_label("Steps").input_value() == "3"
    form.get_by_label("Fail").uncheck()
    form.get_by_role("button", name="Run").click()
    page.wait_for_function(
        "(id) => document.querySelector('.job-panel').dataset.jobId !== id", arg=str(old_id)
    )
    again = page.locator(".job-panel").first
    again.locator('[data-status="succeeded"]').wait_for(timeout=90_000)
    new_id = int(again.get_attribute("data-job-id"))
    params = client.get(f"/api/v1/jobs/{new_id}", headers=headers).json()["params"]
    assert params["steps"] == 3 and not params.get("fail")


def test_every_analysis_stays_findable_and_can_be_deleted_and_an_athlete_archived(
    session_page: Any, api: Any
) -> None:
    """A job that reads no recording stays on its session after a reload and on the athlete's list of
    analyses; a finished job is deleted from its card; the athlete is archived off the roster and
    brought back."""
    page, session_id = session_page
    client, headers = api
    page.locator('button[data-kind="selftest"]').click()
    form = page.locator('form.launcher[data-kind="selftest"]')
    form.get_by_label("Steps").fill("2")
    form.get_by_role("button", name="Run").click()
    card = page.locator(".job-panel").first
    card.locator('[data-status="succeeded"]').wait_for(timeout=90_000)
    job_id = int(card.get_attribute("data-job-id"))
    assert client.get(f"/api/v1/jobs/{job_id}", headers=headers).json()["session_id"] == session_id
    page.reload()
    card = page.locator(f'.job-panel[data-job-id="{job_id}"]')
    card.wait_for()  # before: listed through its recordings only, so gone after a reload
    athlete_id = client.get(f"/api/v1/sessions/{session_id}", headers=headers).json()["athlete_id"]

    page.goto(f"/#/athletes/{athlete_id}")
    row = page.locator(f'#athlete-analyses tr[data-job-id="{job_id}"]')
    row.wait_for()
    assert "Self-test" in row.inner_text() or "self-test" in row.inner_text().lower()
    assert row.locator(f'a[href="#/sessions/{session_id}"]').count() == 1
    shot(page, "athlete-analyses")

    page.goto(f"/#/sessions/{session_id}")
    card = page.locator(f'.job-panel[data-job-id="{job_id}"]')
    card.get_by_role("button", name=f"Delete job {job_id}").click()
    dialog = page.get_by_role("dialog")
    assert "The recordings stay" in dialog.inner_text()
    dialog.get_by_role("button", name="Delete job").click()
    card.wait_for(state="detached")
    assert client.get(f"/api/v1/jobs/{job_id}", headers=headers).status_code == 404

    page.goto(f"/#/athletes/{athlete_id}")
    page.locator("#archive-athlete").click()
    page.get_by_role("dialog").get_by_role("button", name="Archive").click()
    page.locator("#archived-badge").wait_for()
    roster = [a["id"] for a in client.get("/api/v1/athletes", headers=headers).json()["items"]]
    assert athlete_id not in roster
    page.goto("/#/athletes")
    page.locator("#show-archived").check()
    page.locator(f'a[href="#/athletes/{athlete_id}"]').wait_for()
    shot(page, "roster-archived")
    page.locator(f'a[href="#/athletes/{athlete_id}"]').click()
    page.locator("#archive-athlete", has_text="Bring back").click()
    page.get_by_role("dialog").get_by_role("button", name="Bring back").click()
    page.locator("#archived-badge").wait_for(state="detached")
    roster = [a["id"] for a in client.get("/api/v1/athletes", headers=headers).json()["items"]]
    assert athlete_id in roster
