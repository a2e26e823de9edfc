"""Baselines and technique evolution through the API, on knee-flexion c3d files whose technique
parameters are known (written with ezc3d, read back by our importer)."""

from __future__ import annotations

import math

from xcski.demo.gait import write_knee_c3d

from ..support import wait_job


def _upload(client, headers, session_id: int, path) -> int:
    r = client.post(
        f"/api/v1/sessions/{session_id}/trials",
        files={"file": (path.name, path.read_bytes())},
        headers=headers,
    )
    assert r.status_code == 201, r.text
    return r.json()["id"]


def test_baseline_compare_and_evolution(client, admin_headers, tmp_path) -> None:
    h = admin_headers
    athlete = client.post(
        "/api/v1/athletes", json={"name": "Knee", "height_m": 1.8, "mass_kg": 75}, headers=h
    ).json()
    dates = ["2026-01-05", "2026-01-12", "2026-01-19", "2026-01-26"]
    peaks = [60.0, 60.0, 66.0, 72.0]  # the athlete's swing-phase knee flexion grows after week 2
    sessions, trials = [], []
    for k, (date, peak) in enumerate(zip(dates, peaks, strict=True)):
        s = client.post(
            "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": date}, headers=h
        ).json()
        path = tmp_path / f"knee_{k}.c3d"
        write_knee_c3d(path, peak_deg=peak, seed=k)
        sessions.append(s["id"])
        trials.append(_upload(client, h, s["id"], path))

    r = client.post(
        "/api/v1/baselines",
        json={
            "athlete_id": athlete["id"],
            "signal": "RKneeAngles.x",
            "trial_ids": trials[:2],
            "name": "January reference",
        },
        headers=h,
    )
    assert r.status_code == 202, r.text
    job = wait_job(client, h, r.json()["id"])
    assert job["status"] == "succeeded", job
    assert job["result_summary"]["n_cycles"] >= 10  # 6 cycles per file, cut at Right foot strikes
    baselines = client.get(f"/api/v1/athletes/{athlete['id']}/baselines", headers=h).json()
    assert len(baselines) == 1 and baselines[0]["signal"] == "RKneeAngles.x"
    baseline = client.get(f"/api/v1/baselines/{baselines[0]['id']}", headers=h).json()
    fig = baseline["figure"]
    assert fig["data"] and fig["layout"]["xaxis"]["title"]["text"] == "cycle (%)"
    assert "deg" in fig["layout"]["yaxis"]["title"]["text"]

    r = client.post(f"/api/v1/baselines/{baselines[0]['id']}/compare", json={"trial_ids": trials}, headers=h)
    assert r.status_code == 202, r.text
    job = wait_job(client, h, r.json()["id"])
    assert job["status"] == "succeeded", job
    by_trial = {t["trial_id"]: t for t in job["result_summary"]["trials"]}
    # Peak flexion delta in rad must match what the files were written with (±1.5° for noise and filtering).
    for trial_id, peak in zip(trials, peaks, strict=True):
        delta_deg = math.degrees(by_trial[trial_id]["feature_delta"]["peak"])
        assert abs(delta_deg - (peak - 60.0)) < 1.5, (trial_id, delta_deg)
    assert by_trial[trials[3]]["distance_mean"] > by_trial[trials[0]]["distance_mean"]

    figs = client.get(f"/api/v1/jobs/{job['id']}/figures", headers=h).json()
    assert {f["name"] for f in figs} >= {"envelope_0", "deviation_0"}
    one = client.get(f"/api/v1/jobs/{job['id']}/figures/deviation_3", headers=h).json()
    assert one["data"] and one["layout"]["yaxis"]["title"]["text"]
    table = client.get(f"/api/v1/jobs/{job['id']}/tables/features", headers=h).json()
    assert "z" in table["columns"] and len(table["rows"]) == 4 * 5
    csv = client.get(f"/api/v1/jobs/{job['id']}/tables/features?format=csv", headers=h)
    assert csv.headers["content-type"].startswith("text/csv") and csv.text.startswith("recording,feature")

    evo = client.get(f"/api/v1/athletes/{athlete['id']}/evolution?signal=RKneeAngles.x", headers=h).json()
    assert [p["date"] for p in evo["points"]] == dates
    distances = [p["distance"] for p in evo["points"]]
    assert distances[3] > distances[2] > max(distances[:2])  # the trend the files were written with
    assert evo["figure"]["data"]
    evo_csv = client.get(
        f"/api/v1/athletes/{athlete['id']}/evolution?signal=RKneeAngles.x&format=csv", headers=h
    )
    assert evo_csv.text.splitlines()[0].startswith("session_id,date,dtw_distance")
    assert len(evo_csv.text.strip().splitlines()) == 5
    assert client.get(f"/api/v1/athletes/{athlete['id']}/signals", headers=h).json() == ["RKneeAngles.x"]

    # The answer is cached and revalidated by ETag: unchanged -> 304 without a body ...
    url = f"/api/v1/athletes/{athlete['id']}/evolution?signal=RKneeAngles.x"
    first = client.get(url, headers=h)
    etag = first.headers["etag"]
    assert client.get(url, headers=h).json() == first.json()
    again = client.get(url, headers={**h, "If-None-Match": etag})
    assert again.status_code == 304 and again.content == b"" and again.headers["etag"] == etag
    # ... but moving a session to another date re-orders the points and changes the ETag at once.
    moved = client.patch(f"/api/v1/sessions/{sessions[0]}", json={"date": "2026-02-02"}, headers=h)
    assert moved.status_code == 200, moved.text
    after = client.get(url, headers={**h, "If-None-Match": etag})
    assert after.status_code == 200 and after.headers["etag"] != etag
    assert [p["date"] for p in after.json()["points"]] == [*dates[1:], "2026-02-02"]
    assert after.json()["points"][-1]["distance"] == evo["points"][0]["distance"]
    # Deleting a recording drops its comparison from the answer.
    assert client.delete(f"/api/v1/trials/{trials[3]}", headers=h).status_code == 204
    dropped = client.get(url, headers=h).json()
    assert [p["date"] for p in dropped["points"]] == [dates[1], dates[2], "2026-02-02"]

    # A second baseline, compared with nothing yet, does not hide the season's trend (issue 19): the
    # default stays on the newest baseline that has comparisons, the picker lists both, newest first.
    week3_body = {"athlete_id": athlete["id"], "signal": "RKneeAngles.x", "trial_ids": trials[1:3]}
    week3_body["name"] = "Week 3"
    r = client.post("/api/v1/baselines", json=week3_body, headers=h)
    assert wait_job(client, h, r.json()["id"])["status"] == "succeeded"
    evo = client.get(url, headers=h).json()
    assert evo["baseline_id"] == baselines[0]["id"] and evo["baseline_name"] == "January reference"
    listed = [(b["name"], b["comparisons"]) for b in evo["baselines"]]
    assert listed == [("Week 3", 0), ("January reference", 3)]
    assert evo["figure"]["layout"]["title"]["text"] == "Technique evolution against January reference"
    assert len(evo["points"]) == 3
    week3 = evo["baselines"][0]["id"]
    chosen = client.get(url + f"&baseline_id={week3}", headers=h).json()
    assert chosen["baseline_id"] == week3 and chosen["points"] == [] and chosen["figure"] is None
    # One session compared: a dated point with a fortnight around it; its error bar stops at zero.
    r = client.post(f"/api/v1/baselines/{week3}/compare", json={"trial_ids": [trials[0]]}, headers=h)
    assert wait_job(client, h, r.json()["id"])["status"] == "succeeded"
    one = client.get(url + f"&baseline_id={week3}", headers=h).json()
    assert len(one["points"]) == 1
    xaxis = one["figure"]["layout"]["xaxis"]
    assert xaxis["type"] == "date" and xaxis["range"] == ["2026-01-26", "2026-02-09"]  # 2026-02-02 ± 7 days
    trace = one["figure"]["data"][0]
    assert trace["x"] == ["2026-02-02"]
    assert trace["error_y"]["arrayminus"][0] <= trace["y"][0]  # never below zero distance


def test_baseline_errors_are_in_coach_words(client, admin_headers, tmp_path) -> None:
    h = admin_headers
    athlete = client.post("/api/v1/athletes", json={"name": "E"}, headers=h).json()
    s = client.post(
        "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": "2026-01-05"}, headers=h
    ).json()
    path = tmp_path / "k.c3d"
    write_knee_c3d(path, peak_deg=60)
    trial = _upload(client, h, s["id"], path)
    r = client.post(
        "/api/v1/baselines",
        json={"athlete_id": athlete["id"], "signal": "RHipAngles.x", "trial_ids": [trial]},
        headers=h,
    )
    job = wait_job(client, h, r.json()["id"])
    assert job["status"] == "failed" and "has no signal 'RHipAngles.x'" in job["error"]
    assert "RKneeAngles.x" in job["error"]
    other = client.post("/api/v1/athletes", json={"name": "Other"}, headers=h).json()
    r = client.post(
        "/api/v1/baselines",
        json={"athlete_id": other["id"], "signal": "RKneeAngles.x", "trial_ids": [trial]},
        headers=h,
    )
    assert r.status_code == 422 and "not one of Other's recordings" in r.json()["detail"]


def test_session_report_is_self_contained_and_escapes_user_text(client, admin_headers, tmp_path) -> None:
    h = admin_headers
    evil = '<script>alert("x")</script>'
    athlete = client.post("/api/v1/athletes", json={"name": evil}, headers=h).json()
    s = client.post(
        "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": "2026-01-05", "notes": evil}, headers=h
    ).json()
    trials = []
    for k in range(2):
        path = tmp_path / f"k{k}.c3d"
        write_knee_c3d(path, peak_deg=60, seed=k)
        trials.append(_upload(client, h, s["id"], path))
    job = client.post(
        "/api/v1/baselines",
        json={"athlete_id": athlete["id"], "signal": "RKneeAngles.x", "trial_ids": trials},
        headers=h,
    ).json()
    assert wait_job(client, h, job["id"])["status"] == "succeeded"
    r = client.get(f"/api/v1/sessions/{s['id']}/report", headers=h)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert "attachment" in r.headers["content-disposition"]
    page = r.text
    assert evil not in page and "&lt;script&gt;alert" in page
    assert "<script src" not in page and "<link" not in page  # nothing fetched: plotly.js is inline
    assert "Plotly.newPlot" in page and 'id="figures"' in page and "k0.c3d" in page
