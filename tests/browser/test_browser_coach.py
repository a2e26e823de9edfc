"""The coach's path through the dashboard in a real Chromium against the real server: sign in,
roster, athlete, session, uploads (real c3d + a broken one), a live job, its result, exports, sign out.

Expected values come from outside our code: the c3d header read with ezc3d (independent library),
and the self-test oscillator's closed form x(t) = cos(2πt)."""

from __future__ import annotations

import csv
import io
import math
import re
from typing import Any

import ezc3d
import pytest

from ..conftest import EXTERNAL
from ..support import ADMIN_EMAIL, ADMIN_PASSWORD, wait_job
from .conftest import TABLET, assert_labelled, shot, sign_in

pytestmark = pytest.mark.browser

VICON = EXTERNAL / "pyomeca-ezc3d" / "Vicon.c3d"
# Markup in a name must come out as text: if it were parsed, the <img> would run its handler.
HOSTILE_NAME = 'Åsa <img src=x onerror="window.__xss=1"> Lind'
BROKEN_NAME = "<img src=x onerror=window.__xss=2>truncated.c3d"  # a file name is user text too


def _c3d_facts(path: Any) -> tuple[float, int, str]:
    c = ezc3d.c3d(str(path))
    points = c["header"]["points"]
    rate = float(points["frame_rate"])
    frames = int(points["last_frame"]) - int(points["first_frame"]) + 1
    first_label = c["parameters"]["POINT"]["LABELS"]["value"][0]
    return rate, frames, first_label


def _drop_bytes(page: Any, selector: str, name: str, data: bytes) -> None:
    """A real drop event with a File in its DataTransfer, as when a coach drags a file in."""
    page.evaluate(
        """([selector, name, bytes]) => {
            const dt = new DataTransfer();
            dt.items.add(new File([new Uint8Array(bytes)], name, {type: "application/octet-stream"}));
            const zone = document.querySelector(selector);
            const init = {dataTransfer: dt, bubbles: true, cancelable: true};
            zone.dispatchEvent(new DragEvent("dragover", init));
            zone.dispatchEvent(new DragEvent("drop", init));
        }""",
        [selector, name, list(data)],
    )


def test_browser_coach_flow(new_page: Any, api: Any, tmp_path: Any) -> None:
    client, headers = api
    page = new_page()

    # --- sign in with the keyboard only -------------------------------------------------------
    page.goto("/")
    page.locator("#login-title").wait_for()
    shot(page, "01-sign-in")
    page.keyboard.type(ADMIN_EMAIL)  # the email field has focus on arrival
    page.keyboard.press("Tab")
    page.keyboard.type(ADMIN_PASSWORD)
    page.keyboard.press("Enter")
    page.locator("#athlete-search").wait_for(timeout=60_000)
    me = client.get("/api/v1/auth/me", headers=headers).json()
    assert page.get_by_test_id("coach-name").inner_text() == me["coach"]["name"]
    assert me["team"]["name"] in page.get_by_test_id("team-name").inner_text()
    assert page.evaluate("sessionStorage.getItem('xcski.token')")
    assert "xcs_" not in page.url  # the token never appears in an address

    # --- add an athlete (dialog, labelled fields) ----------------------------------------------
    page.locator("#add-athlete").click()
    dialog = page.locator("dialog")
    dialog.get_by_label("Name").fill(HOSTILE_NAME)
    dialog.get_by_label("Height (m)").fill("1.78")
    dialog.get_by_label("Body mass (kg)").fill("72.5")
    dialog.get_by_label("Sex").select_option("female")
    dialog.get_by_label("Birth year").fill("2001")
    assert_labelled(page)
    dialog.get_by_role("button", name="Add athlete").click()
    page.wait_for_url(re.compile(r"#/athletes/\d+$"))
    athlete_id = int(page.url.rsplit("/", 1)[1])
    stored = client.get(f"/api/v1/athletes/{athlete_id}", headers=headers).json()
    assert stored["name"] == HOSTILE_NAME
    assert (stored["height_m"], stored["mass_kg"], stored["sex"], stored["birth_year"]) == (
        1.78,
        72.5,
        "female",
        2001,
    )
    assert page.locator("h1").inner_text() == HOSTILE_NAME
    assert page.locator("main img").count() == 0
    assert page.evaluate("window.__xss") is None
    page.get_by_text("No sessions yet").wait_for()

    # --- a bad value gets a message, not a silent failure ---------------------------------------
    page.get_by_role("button", name="Edit athlete").click()
    dialog = page.locator("dialog")
    dialog.get_by_label("Body mass (kg)").fill("74")
    dialog.get_by_role("button", name="Save changes").click()
    dialog.wait_for(state="detached")
    assert client.get(f"/api/v1/athletes/{athlete_id}", headers=headers).json()["mass_kg"] == 74

    # --- create a session ----------------------------------------------------------------------
    page.locator("#new-session").click()
    dialog = page.locator("dialog")
    dialog.get_by_label("Date").fill("2026-12-10")
    dialog.get_by_label("Place").fill("Torsby ski tunnel")
    dialog.get_by_label("Snow temperature (°C)").fill("-4")
    dialog.get_by_role("button", name="Create session").click()
    page.wait_for_url(re.compile(r"#/sessions/\d+$"))
    session_id = int(page.url.rsplit("/", 1)[1])
    page.locator("#dropzone").wait_for()
    page.get_by_text("No recordings yet").wait_for()

    # --- uploads: a real Vicon file chosen, a truncated one dropped -----------------------------
    rate, frames, first_label = _c3d_facts(VICON)
    # "Choose files…" works from the keyboard: Enter on it opens the file chooser.  Playwright turns on
    # the interception of file choosers when a listener is added; a listener added only by
    # expect_file_chooser races the key press (seen once in a full run: the chooser opened natively
    # and the wait timed out; puppeteer#6040 describes the same race), so one is in place first.
    page.on("filechooser", lambda _chooser: None)
    page.locator('label[for="upload-input"]').focus()
    with page.expect_file_chooser() as chooser:
        page.keyboard.press("Enter")
    assert chooser.value.is_multiple()
    chooser.value.set_files(str(VICON))
    _drop_bytes(page, "#dropzone", BROKEN_NAME, VICON.read_bytes()[:1500])
    good = page.locator('#upload-list li[data-file="Vicon.c3d"]')
    bad = page.locator(f'#upload-list li[data-file="{BROKEN_NAME}"]')
    good.locator(".detected-kind").wait_for()
    bad.locator("[role=alert]").wait_for()
    assert good.locator(".detected-kind").get_attribute("data-kind") == "c3d"
    good_text = good.inner_text()
    assert f"{rate:g} Hz" in good_text
    assert str(frames) in good_text
    assert f"{frames / rate:g} s" in good_text
    assert first_label in good_text
    assert good.get_by_role("progressbar").get_attribute("aria-valuenow") == "100"
    error = bad.locator("[role=alert]").inner_text()
    assert "Not stored" in error and BROKEN_NAME in error  # the importer's words, the file's own name
    assert page.locator("main img").count() == 0 and page.evaluate("window.__xss") is None
    trials = client.get(f"/api/v1/sessions/{session_id}/trials", headers=headers).json()
    assert [t["original_name"] for t in trials] == ["Vicon.c3d"]  # nothing of the broken file kept
    page.locator(f'#trials tr[data-trial-id="{trials[0]["id"]}"]').wait_for()
    shot(page, "04-session-uploads")

    # --- run the self-test job and watch the bar reach 100 % ------------------------------------
    # The first listing of job kinds loads the engines on the server: allow for it on a busy machine.
    page.locator('button[data-kind="selftest"]').wait_for(timeout=90_000)
    page.locator('button[data-kind="selftest"]').click()
    form = page.locator('form.launcher[data-kind="selftest"]')
    assert form.get_by_label("Seconds (s)").input_value() == "0"  # default from the schema, unit shown
    assert_labelled(page)
    form.get_by_label("Steps").fill("8")
    form.get_by_label("Seconds (s)").fill("3")
    form.get_by_role("button", name="Run").click()
    panel = page.locator(".job-panel").first
    panel.wait_for()
    # Record every value the bar shows (a MutationObserver in the page, no polling from here).
    page.evaluate(
        """() => {
            const bar = document.querySelector('.job-panel [role=progressbar]');
            window.__seen = [Number(bar.getAttribute('aria-valuenow'))];
            new MutationObserver(() => window.__seen.push(Number(bar.getAttribute('aria-valuenow'))))
                .observe(bar, {attributes: true, attributeFilter: ['aria-valuenow']});
        }"""
    )
    panel.locator('[data-status="succeeded"]').wait_for(timeout=60_000)
    seen = page.evaluate("window.__seen")
    assert seen[-1] == 100
    assert seen == sorted(seen), seen  # progress never goes backwards
    assert any(0 < v < 100 for v in seen), seen  # it moved live, not just jumped at the end
    assert "Finished" in panel.inner_text()
    job_id = int(panel.get_attribute("data-job-id"))
    assert client.get(f"/api/v1/jobs/{job_id}", headers=headers).json()["progress"] == 1.0
    shot(page, "05-session-job-done")

    # --- the result page: every figure drawn by plotly with titled axes, tables, CSV exports -----
    panel.get_by_role("link", name="Open result").click()
    page.wait_for_url(re.compile(rf"#/jobs/{job_id}$"))
    listed = client.get(f"/api/v1/jobs/{job_id}/figures", headers=headers).json()
    assert listed, "the self-test job has figures on the server"
    for spec in listed:
        div = page.locator(f'#figures [data-figure="{spec["name"]}"]')
        div.locator(".main-svg").first.wait_for()
        drawn = div.evaluate(
            """(gd) => ({
                traces: gd._fullData.length,
                svgTraces: gd.querySelectorAll('.scatterlayer .trace, .barlayer .trace').length,
                xtitle: gd._fullLayout.xaxis.title.text, ytitle: gd._fullLayout.yaxis.title.text,
            })"""
        )
        assert drawn["traces"] >= 1 and drawn["svgTraces"] >= 1, spec
        assert drawn["xtitle"] and drawn["ytitle"], spec
        assert page.locator("#figures h3", has_text=spec["title"]).count() == 1
    osc = page.locator('#figures [data-figure="oscillator"]').evaluate(
        """(gd) => gd._fullData.map((t) => ({name: t.name, x: Array.from(t.x), y: Array.from(t.y)}))"""
    )
    by_name = {t["name"]: t for t in osc}
    assert set(by_name) == {"integrated", "closed form"}
    # Closed form of the oscillator near t = 1 s (one full period): cos(2π) = 1.
    xs = by_name["closed form"]["x"]
    i = min(range(len(xs)), key=lambda k: abs(xs[k] - 1.0))
    assert by_name["closed form"]["y"][i] == pytest.approx(math.cos(2 * math.pi * xs[i]), abs=1e-12)
    assert by_name["integrated"]["y"][i] == pytest.approx(math.cos(2 * math.pi * xs[i]), abs=1e-3)

    # The raw result arrays, read from the .npz in the browser and drawn over time (for the scientist).
    page.locator("#for-the-scientist > summary").click()
    arrays = page.locator('[data-figure="arrays"]')
    arrays.locator(".main-svg").first.wait_for()
    raw = arrays.evaluate(
        """(gd) => ({names: gd._fullData.map((t) => t.name), t: Array.from(gd._fullData[0].x),
                     xtitle: gd._fullLayout.xaxis.title.text})"""
    )
    assert sorted(raw["names"]) == ["x", "x_exact"] and raw["xtitle"] == "time (s)"
    shot(page, "06-job-result")

    tables = client.get(f"/api/v1/jobs/{job_id}/tables", headers=headers).json()
    assert tables
    for spec in tables:
        card = page.locator(f'main [data-table-card="{spec["name"]}"]')
        card.locator("table tbody tr").first.wait_for()
        # people read the columns in words with units; the CSV keeps the names with unit suffixes
        assert card.locator("thead th").all_inner_texts() == [str(c) for c in spec["labels"]]
        with page.expect_download() as info:
            card.locator(f'button[data-table="{spec["name"]}"]').click()
        path = tmp_path / info.value.suggested_filename
        info.value.save_as(path)
        rows = list(csv.reader(io.StringIO(path.read_text())))
        assert rows[0] == spec["columns"]
        table_url = f"/api/v1/jobs/{job_id}/tables/{spec['name']}"
        server_rows = client.get(table_url, headers=headers).json()["rows"]
        assert len(rows) - 1 == len(server_rows) == card.locator("tbody tr").count()
    samples = list(csv.reader(io.StringIO((tmp_path / f"job-{job_id}-samples.csv").read_text())))
    for t, _, exact in samples[1:]:
        assert float(exact) == pytest.approx(math.cos(2 * math.pi * float(t)), abs=1e-9)

    with page.expect_download() as info:
        page.locator("#arrays-csv").click()
    assert info.value.suggested_filename == f"job-{job_id}-selftest-arrays.csv"
    path = tmp_path / info.value.suggested_filename
    info.value.save_as(path)
    rows = list(csv.reader(io.StringIO(path.read_text())))
    assert rows[0] == ["t (s)", "x", "x_exact"]
    assert len(rows) - 1 == len(raw["t"])
    for t, _, exact in rows[1::97]:
        assert float(exact) == pytest.approx(math.cos(2 * math.pi * float(t)), abs=1e-12)

    # --- reload and Back keep the place (hash routing, token in sessionStorage) ------------------
    page.reload()
    page.locator("#for-the-scientist > summary").click()  # the raw arrays load when unfolded
    page.locator('[data-figure="arrays"] .main-svg').first.wait_for()
    page.go_back()
    page.wait_for_url(re.compile(rf"#/sessions/{session_id}$"))
    page.locator("#trials").wait_for()

    # --- the session report: one self-contained HTML file, fetched with the token, saved as a Blob -
    with page.expect_download() as info:
        page.locator("#export-report").click()
    report = tmp_path / info.value.suggested_filename
    info.value.save_as(report)
    assert report.suffix == ".html"
    html = report.read_text()
    assert "<html" in html.lower()
    assert not re.search(r"""<(script|link|img)[^>]+(src|href)=["']?https?:""", html)  # opens offline
    assert "<img src=x" not in html  # the athlete's name went in as text
    page.get_by_text("Saved ").wait_for()

    page.locator(".crumbs a", has_text="Lind").click()
    page.wait_for_url(re.compile(rf"#/athletes/{athlete_id}$"))
    page.locator("#sessions li").first.wait_for()
    assert "Torsby ski tunnel" in page.locator("#sessions").inner_text()
    shot(page, "03-athlete")

    # --- roster search -----------------------------------------------------------------------------
    page.locator("#nav a", has_text="Athletes").click()
    page.locator("#athlete-search").fill("lind")
    page.locator("main table tbody tr").first.wait_for()
    assert page.locator("main table tbody tr").count() == 1
    assert page.locator("main table tbody tr td").nth(6).inner_text() != "—"  # last session shown
    shot(page, "02-roster")
    page.locator("#athlete-search").fill("nobody-by-this-name")
    page.get_by_text("No athlete matches").wait_for()

    # --- sign out: token revoked on the server and forgotten by the page ------------------------
    token = page.evaluate("sessionStorage.getItem('xcski.token')")
    page.locator("#sign-out").click()
    page.locator("#login-title").wait_for()
    assert page.evaluate("sessionStorage.getItem('xcski.token')") is None
    assert page.locator("#who").inner_text().strip() == ""
    r = client.get("/api/v1/auth/me", headers={"Authorization": f"Bearer {token}"})
    assert r.status_code == 401
    shot(page, "07-signed-out")


def test_browser_failed_job_retry_and_cancel(new_page: Any, api: Any) -> None:
    client, headers = api
    athlete = client.post("/api/v1/athletes", json={"name": "Jobs Tester"}, headers=headers).json()
    session = client.post(
        "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": "2026-12-11"}, headers=headers
    ).json()
    page = new_page()
    sign_in(page, ADMIN_EMAIL, ADMIN_PASSWORD)
    page.goto(f"/#/sessions/{session['id']}")

    # A job that fails: the reason in words, and Retry starts a new job linked to the old one.
    page.locator('button[data-kind="selftest"]').click()
    form = page.locator('form.launcher[data-kind="selftest"]')
    form.get_by_label("Fail").check()
    form.get_by_role("button", name="Run").click()
    failed = page.locator(".job-panel").first
    failed.locator('[data-status="failed"]').wait_for(timeout=60_000)
    assert "asked to fail" in failed.get_by_role("alert").inner_text()
    old_id = int(failed.get_attribute("data-job-id"))
    failed.get_by_role("button", name="Retry").click()
    retried = page.locator(".job-panel").first
    # A function with an argument, not an expression: Playwright evaluates a polled expression with
    # eval(), which the page's Content-Security-Policy (no 'unsafe-eval') refuses.
    page.wait_for_function(
        "(id) => document.querySelector('.job-panel').dataset.jobId !== id", arg=str(old_id)
    )
    new_id = int(retried.get_attribute("data-job-id"))
    assert client.get(f"/api/v1/jobs/{new_id}", headers=headers).json()["retry_of"] == old_id
    retried.locator('[data-status="failed"]').wait_for(timeout=60_000)
    shot(page, "08-job-failed")

    # A long job cancelled while it runs.
    page.locator('button[data-kind="selftest"]').click()
    form = page.locator('form.launcher[data-kind="selftest"]')
    form.get_by_label("Steps").fill("50")
    form.get_by_label("Seconds (s)").fill("60")
    form.get_by_role("button", name="Run").click()
    # A function with an argument, not an expression: Playwright evaluates a polled expression with
    # eval(), which the page's Content-Security-Policy (no 'unsafe-eval') refuses.
    page.wait_for_function(
        "(id) => document.querySelector('.job-panel').dataset.jobId !== id", arg=str(new_id)
    )
    long_run = page.locator(".job-panel").first
    long_run.locator('[data-status="running"]').wait_for(timeout=60_000)
    long_run.get_by_role("button", name="Cancel").click()
    long_run.locator('[data-status="cancelled"]').wait_for(timeout=60_000)
    long_id = int(long_run.get_attribute("data-job-id"))
    assert client.get(f"/api/v1/jobs/{long_id}", headers=headers).json()["status"] == "cancelled"
    assert long_run.get_by_role("button", name="Retry").is_visible()

    # A parameter out of range is caught in the form, in words, before anything is sent.
    page.locator('button[data-kind="selftest"]').click()
    form = page.locator('form.launcher[data-kind="selftest"]')
    form.get_by_label("Steps").fill("0")
    before = client.get("/api/v1/jobs", headers=headers).json()["total"]
    form.get_by_role("button", name="Run").click()
    assert "“Steps” must be at least 1" in form.get_by_role("alert").inner_text()
    assert client.get("/api/v1/jobs", headers=headers).json()["total"] == before


def test_browser_viewer_sees_no_write_buttons(new_page: Any, api: Any) -> None:
    client, headers = api
    email, password = "viewer@example.org", "only looking 2026"
    r = client.post(
        "/api/v1/coaches",
        json={"email": email, "name": "Vera Viewer", "password": password, "role": "viewer"},
        headers=headers,
    )
    assert r.status_code == 201, r.text
    athlete = client.post("/api/v1/athletes", json={"name": "Viewed Athlete"}, headers=headers).json()
    session = client.post(
        "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": "2026-12-12"}, headers=headers
    ).json()
    page = new_page()
    sign_in(page, email, password)
    assert page.get_by_test_id("coach-name").inner_text() == "Vera Viewer"
    assert "read only" in page.locator("#who").inner_text()
    page.get_by_role("link", name="Viewed Athlete").wait_for()
    assert page.locator("#add-athlete").count() == 0
    assert page.get_by_role("button", name="Edit").count() == 0
    page.get_by_role("link", name="Viewed Athlete").click()
    page.locator("#sessions").wait_for()
    assert page.locator("#new-session").count() == 0
    assert page.get_by_role("button", name="Edit athlete").count() == 0
    page.locator("#sessions a").first.click()
    page.wait_for_url(re.compile(rf"#/sessions/{session['id']}$"))
    page.get_by_text("Viewer accounts can open results").wait_for()
    assert page.locator("#dropzone").count() == 0
    assert page.locator("button[data-kind]").count() == 0
    shot(page, "09-viewer-session")


def test_browser_tablet_layout_fits(new_page: Any, api: Any) -> None:
    client, headers = api
    athlete = client.post(
        "/api/v1/athletes", json={"name": "Tablet Tove", "height_m": 1.7, "mass_kg": 60}, headers=headers
    ).json()
    session = client.post(
        "/api/v1/sessions",
        json={"athlete_id": athlete["id"], "date": "2026-12-12", "place": "Track side"},
        headers=headers,
    ).json()
    selftest = {"kind": "selftest", "params": {"steps": 2}}
    job = client.post("/api/v1/jobs", json=selftest, headers=headers).json()
    assert wait_job(client, headers, job["id"])["status"] == "succeeded"
    page = new_page(TABLET)
    sign_in(page, ADMIN_EMAIL, ADMIN_PASSWORD)
    for route, ready, name in (
        ("#/athletes", "main table", "10-tablet-roster"),
        (f"#/athletes/{athlete['id']}", "#sessions", "11-tablet-athlete"),
        (f"#/sessions/{session['id']}", "#dropzone", "12-tablet-session"),
        (f"#/jobs/{job['id']}", "#figures .main-svg", "13-tablet-result"),
    ):
        page.goto(f"/{route}")
        page.locator(ready).first.wait_for()
        # Nothing wider than the screen: no sideways scrolling on a tablet.
        assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth"), route
        shot(page, name)
    # Controls stay finger-sized (>= 36 CSS px high) on the tablet.
    heights = page.locator("main button").evaluate_all(
        "(els) => els.map((e) => e.getBoundingClientRect().height)"
    )
    assert heights and min(heights) >= 36, heights


def test_browser_expired_sign_in_returns_to_the_page(new_page: Any, api: Any) -> None:
    client, headers = api
    athlete = client.post("/api/v1/athletes", json={"name": "Expiry Eva"}, headers=headers).json()
    page = new_page()
    sign_in(page, ADMIN_EMAIL, ADMIN_PASSWORD)
    token = page.evaluate("sessionStorage.getItem('xcski.token')")
    # The token dies on the server (as when it expires); the page must notice and ask again.
    assert client.post("/api/v1/auth/logout", headers={"Authorization": f"Bearer {token}"}).status_code == 204
    page.goto(f"/#/athletes/{athlete['id']}")
    page.locator("#login-title").wait_for()
    assert "sign-in has expired" in page.locator("#toast").inner_text()
    page.get_by_label("Email").fill(ADMIN_EMAIL)
    page.get_by_label("Password").fill(ADMIN_PASSWORD)
    page.get_by_role("button", name="Sign in").click()
    page.wait_for_url(re.compile(rf"#/athletes/{athlete['id']}$"), timeout=60_000)
    page.get_by_role("heading", name="Expiry Eva").wait_for()
    # A wrong password is said plainly and nothing is stored.
    page.locator("#sign-out").click()
    page.get_by_label("Email").fill(ADMIN_EMAIL)
    page.get_by_label("Password").fill("not the password")
    page.get_by_role("button", name="Sign in").click()
    assert page.get_by_role("alert").inner_text() == "Wrong email or password."
    assert page.evaluate("sessionStorage.getItem('xcski.token')") is None
