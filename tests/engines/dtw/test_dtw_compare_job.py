"""The comparison job end to end: cycles from foot-strike events, verdicts in words with p and effect size,
amplitude/timing charts, outliers marked, and a re-run that leaves chosen cycles out."""

from __future__ import annotations

import math

from xcski.demo.gait import write_knee_c3d

from tests.support import wait_job


def _upload(client, headers, session_id: int, path) -> int:  # type: ignore[no-untyped-def]
    r = client.post(f"/api/v1/sessions/{session_id}/trials", files={"file": (path.name, path.read_bytes())},
                    headers=headers)
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def test_compare_job_reports_verdicts_outliers_and_reruns_without_excluded_cycles(  # type: ignore[no-untyped-def]
        client, admin_headers, tmp_path) -> None:
    h = admin_headers
    athlete = client.post("/api/v1/athletes", json={"name": "Knee", "height_m": 1.8, "mass_kg": 75},
                          headers=h).json()
    trials = []
    for k, (date, peak) in enumerate((("2026-01-05", 60.0), ("2026-01-12", 60.0), ("2026-01-19", 60.0),
                                      ("2026-01-26", 70.0))):
        s = client.post("/api/v1/sessions", json={"athlete_id": athlete["id"], "date": date},
                        headers=h).json()
        path = tmp_path / f"knee_{k}.c3d"
        write_knee_c3d(path, peak_deg=peak, seed=k)
        trials.append(_upload(client, h, s["id"], path))
    r = client.post("/api/v1/baselines", json={"athlete_id": athlete["id"], "signal": "RKneeAngles.x",
                                               "trial_ids": trials[:3]}, headers=h)
    job = wait_job(client, h, r.json()["id"])
    assert job["status"] == "succeeded", job
    summary = job["result_summary"]
    assert summary["n_sessions"] == 3 and summary["held_out_distance_mean"] > summary["member_distance_mean"]
    assert all(rec["cycle_source"] == "foot-strike events" for rec in summary["recordings"])
    baseline_id = client.get(f"/api/v1/athletes/{athlete['id']}/baselines", headers=h).json()[0]["id"]

    r = client.post(f"/api/v1/baselines/{baseline_id}/compare", json={"trial_ids": trials[3:]}, headers=h)
    job = wait_job(client, h, r.json()["id"])
    assert job["status"] == "succeeded", job
    (trial,) = job["result_summary"]["trials"]
    assert trial["headline"].startswith("Cycles from foot-strike events.")
    assert trial["verdicts"]["peak"].startswith("changed (p")
    assert "3 reference sessions" in trial["test_method"]
    # 10° more swing flexion: the effect size is in baseline SDs of one cycle, the delta in rad.
    assert abs(math.degrees(trial["feature_delta"]["peak"]) - 10.0) < 1.5
    assert trial["feature_effect"]["peak"] > 2
    figs = {f["name"] for f in client.get(f"/api/v1/jobs/{job['id']}/figures", headers=h).json()}
    assert {"amplitude_0", "timing_0"} <= figs
    amp = client.get(f"/api/v1/jobs/{job['id']}/figures/amplitude_0", headers=h).json()
    assert "°" in amp["layout"]["yaxis"]["title"]["text"]
    cycles = client.get(f"/api/v1/jobs/{job['id']}/tables/cycles", headers=h).json()
    assert cycles["columns"][:2] == ["recording", "cycle"] and [row[1] for row in cycles["rows"]][0] == 1
    n = trial["n_cycles"]
    features = client.get(f"/api/v1/jobs/{job['id']}/tables/features", headers=h).json()
    assert {"effect_sd", "z", "p", "verdict", "unit"} <= set(features["columns"])

    # Re-run without cycle 1: one cycle fewer, and the page says which were left out.
    r = client.post(f"/api/v1/baselines/{baseline_id}/compare",
                    json={"trial_ids": trials[3:], "params": {"exclude_cycles": {str(trials[3]): [1]}}},
                    headers=h)
    again = wait_job(client, h, r.json()["id"])
    assert again["status"] == "succeeded", again
    (trial2,) = again["result_summary"]["trials"]
    assert trial2["n_cycles"] == n - 1 and trial2["excluded_cycles"] == [1]
    # A cycle that does not exist is refused in words.
    r = client.post(f"/api/v1/baselines/{baseline_id}/compare",
                    json={"trial_ids": trials[3:], "params": {"exclude_cycles": {str(trials[3]): [99]}}},
                    headers=h)
    bad = wait_job(client, h, r.json()["id"])
    assert bad["status"] == "failed" and "cycle 99 cannot be excluded" in bad["error"]
