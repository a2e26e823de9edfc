"""Compare through the API: two sessions overlaid for a technique signal (cycles normalised to 0–100 %),
a metric per cycle side by side, the team trend, sessions without a stored result, and team isolation.

Knee-flexion c3d files are written with a known swing-phase peak (60° and 70°), so the expected
difference comes from how the files were made; the curves are checked against the comparisons stored in
the database (radians, each cycle on its baseline's axis), resampled here with numpy."""

from __future__ import annotations

import math

import numpy as np
from sqlalchemy import select
from xcski.demo.gait import write_knee_c3d
from xcski.store import accounts
from xcski.store.db import session_scope
from xcski.store.models import Comparison, Team, Trial

from ..support import login, wait_job

SIGNAL = "RKneeAngles.x"


def _athlete_with_sessions(
    client, h, tmp_path, name: str, peaks: list[float]
) -> tuple[dict, list[int], list[int]]:
    athlete = client.post(
        "/api/v1/athletes",
        json={"name": name, "height_m": 1.8, "mass_kg": 75},
        headers=h,
    ).json()
    sessions, trials = [], []
    for k, peak in enumerate(peaks):
        s = client.post(
            "/api/v1/sessions",
            json={"athlete_id": athlete["id"], "date": f"2026-01-{5 + 7 * k:02d}"},
            headers=h,
        ).json()
        path = tmp_path / f"{name}-{k}.c3d"
        write_knee_c3d(path, peak_deg=peak, seed=k)
        r = client.post(
            f"/api/v1/sessions/{s['id']}/trials",
            files={"file": (path.name, path.read_bytes())},
            headers=h,
        )
        assert r.status_code == 201, r.text
        sessions.append(s["id"])
        trials.append(r.json()["id"])
    return athlete, sessions, trials


def _baseline_and_compare(
    client, h, athlete_id: int, reference: list[int], trials: list[int]
) -> None:
    r = client.post(
        "/api/v1/baselines",
        json={
            "athlete_id": athlete_id,
            "signal": SIGNAL,
            "trial_ids": reference,
            "name": "reference",
        },
        headers=h,
    )
    assert r.status_code == 202, r.text
    assert wait_job(client, h, r.json()["id"])["status"] == "succeeded"
    baseline = client.get(f"/api/v1/athletes/{athlete_id}/baselines", headers=h).json()[
        0
    ]
    r = client.post(
        f"/api/v1/baselines/{baseline['id']}/compare",
        json={"trial_ids": trials},
        headers=h,
    )
    assert r.status_code == 202, r.text
    assert wait_job(client, h, r.json()["id"])["status"] == "succeeded"


def _stored_curve_deg(settings, session_id: int) -> np.ndarray:
    """The session's stored registered cycles (template + amplitude deviation, radians) → degrees → 101
    points over 0–100 % of the cycle, mean over the cycles."""
    with session_scope(settings.database_url) as db:
        rows = db.execute(
            select(Comparison.data)
            .join(Trial, Trial.id == Comparison.trial_id)
            .where(Trial.session_id == session_id)
        ).all()
        cycles = []
        for (data,) in rows:
            at = data["amplitude_timing"]
            phase = np.asarray(at["phase"], dtype=float)
            for row in at["amplitude"]:
                y = np.degrees(
                    np.asarray(at["template"], dtype=float)
                    + np.asarray(row, dtype=float)
                )
                cycles.append(np.interp(np.linspace(0, 1, 101), phase / phase[-1], y))
    assert cycles
    return np.mean(cycles, axis=0)


def test_compare_two_sessions_metric_trend_and_missing(
    client, settings, admin_headers, tmp_path
) -> None:
    h = admin_headers
    athlete, sessions, trials = _athlete_with_sessions(
        client, h, tmp_path, "Knee", [60.0, 60.0, 70.0]
    )
    _baseline_and_compare(client, h, athlete["id"], trials[:2], trials)
    # a second athlete with one session that has a recording but no analysis, and one with no session
    other, other_sessions, _ = _athlete_with_sessions(
        client, h, tmp_path, "Fresh", [65.0]
    )
    client.post("/api/v1/athletes", json={"name": "Empty"}, headers=h)

    choices = client.get("/api/v1/compare/choices", headers=h).json()
    assert {c["key"] for c in choices["curves"]} >= {
        "technique",
        "leg_force",
        "pole_pitch",
    }
    assert [s["signal"] for s in choices["signals"]] == [SIGNAL]
    assert choices["signals"][0]["unit"] == "°"

    # two sessions of one athlete, overlaid and side by side, in degrees over 0–100 % of the cycle
    r = client.get(
        "/api/v1/compare",
        params={
            "session_ids": f"{sessions[0]},{sessions[2]}",
            "curve": "technique",
            "signal": SIGNAL,
        },
        headers=h,
    )
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["unit"] == "°" and body["label"] == "Right knee flexion"
    a, b = body["sessions"]
    assert a["missing"] is None and b["missing"] is None
    assert (
        a["cycle_percent"][0] == 0
        and a["cycle_percent"][-1] == 100
        and len(a["mean"]) == 101
    )
    for s, sid in zip((a, b), (sessions[0], sessions[2]), strict=True):
        np.testing.assert_allclose(
            s["mean"], _stored_curve_deg(settings, sid), rtol=1e-9, atol=1e-9
        )
    # the files differ by 10° of swing-phase peak flexion: so do the curves' peaks (noise, filtering: ±1.5°)
    assert abs((max(b["mean"]) - max(a["mean"])) - 10.0) < 1.5
    assert set(body["figures"]) == {"overlay", "side_by_side"}
    overlay = body["figures"]["overlay"]
    assert overlay["layout"]["yaxis"]["title"]["text"] == "Right knee flexion (°)"
    assert "cycle (%)" in overlay["layout"]["xaxis"]["title"]["text"]
    assert "%" in body["sentence"]

    # a metric per cycle: peak flexion, side by side; means from the stored per-cycle features
    r = client.get(
        "/api/v1/compare",
        params={
            "session_ids": f"{sessions[0]},{sessions[2]}",
            "metric": "peak",
            "signal": SIGNAL,
        },
        headers=h,
    )
    assert r.status_code == 200, r.text
    m = r.json()
    assert m["unit"] == "°" and "per_cycle" in m["figures"]
    with session_scope(settings.database_url) as db:
        stored = {
            sid: np.degrees(
                np.concatenate(
                    [
                        np.asarray(d["features"]["peak"], dtype=float)
                        for (d,) in db.execute(
                            select(Comparison.data)
                            .join(Trial, Trial.id == Comparison.trial_id)
                            .where(Trial.session_id == sid)
                        )
                    ]
                )
            )
            for sid in (sessions[0], sessions[2])
        }
    for s in m["sessions"]:
        assert s["n_cycles"] == stored[s["session_id"]].size
        assert math.isclose(
            s["mean"], float(stored[s["session_id"]].mean()), rel_tol=1e-9
        )
    assert abs((m["sessions"][1]["mean"] - m["sessions"][0]["mean"]) - 10.0) < 1.5

    # two athletes: the one without a comparison says so, and nothing is drawn for it
    r = client.get(
        "/api/v1/compare",
        params={
            "session_ids": f"{sessions[2]},{other_sessions[0]}",
            "curve": "technique",
            "signal": SIGNAL,
        },
        headers=h,
    )
    body = r.json()
    assert body["sessions"][0]["missing"] is None
    assert body["sessions"][1]["missing"].startswith("No stored result")
    assert "mean" not in body["sessions"][1]
    assert body["sessions"][1]["name"].startswith("Fresh")
    assert (
        len(
            [
                t
                for t in body["figures"]["overlay"]["data"]
                if t.get("showlegend") is not False
            ]
        )
        == 1
    )

    # a kind this session never ran: no figure, a sentence saying what to run
    r = client.get(
        "/api/v1/compare",
        params={"session_ids": f"{sessions[0]},{sessions[1]}", "curve": "leg_force"},
        headers=h,
    )
    body = r.json()
    assert body["figures"] == {} and all(
        "simulation" in s["missing"] for s in body["sessions"]
    )

    # the team's trend of peak flexion: one point per compared session, in date order
    trend = client.get(
        "/api/v1/team/trend", params={"metric": "peak", "signal": SIGNAL}, headers=h
    ).json()
    by_name = {x["athlete"]: x for x in trend["athletes"]}
    assert set(by_name) == {"Knee", "Fresh", "Empty"}
    pts = by_name["Knee"]["points"]
    assert [p["session_id"] for p in pts] == sessions
    assert math.isclose(pts[2]["mean"], float(stored[sessions[2]].mean()), rel_tol=1e-9)
    assert (
        by_name["Fresh"]["missing"].startswith("No stored result")
        and by_name["Fresh"]["points"] == []
    )
    assert by_name["Empty"]["missing"] == "Empty has no session yet."
    # an archived athlete leaves the team's trend (and comes back with the roster)
    empty_id = by_name["Empty"]["athlete_id"]
    client.patch(f"/api/v1/athletes/{empty_id}", json={"archived": True}, headers=h)
    archived = client.get("/api/v1/team/trend", params={"metric": "peak", "signal": SIGNAL}, headers=h).json()
    assert {x["athlete"] for x in archived["athletes"]} == {"Knee", "Fresh"}
    client.patch(f"/api/v1/athletes/{empty_id}", json={"archived": False}, headers=h)
    assert (
        trend["figure"]["layout"]["yaxis"]["title"]["text"]
        == "Peak right knee flexion (°)"
    )

    # bad requests name what is wrong
    for params in (
        {"session_ids": str(sessions[0]), "curve": "technique", "signal": SIGNAL},
        {"session_ids": f"{sessions[0]},{sessions[1]}"},
        {
            "session_ids": f"{sessions[0]},{sessions[1]}",
            "curve": "technique",
            "metric": "peak",
        },
        {"session_ids": f"{sessions[0]},{sessions[1]}", "metric": "nfev"},
        {
            "session_ids": f"{sessions[0]},{sessions[0]}",
            "metric": "peak",
            "signal": SIGNAL,
        },
        {"session_ids": f"{sessions[0]},{sessions[1]}", "curve": "technique"},
    ):
        r = client.get("/api/v1/compare", params=params, headers=h)
        assert r.status_code == 422, (params, r.text)
        assert r.json()["detail"]
    assert (
        client.get(
            "/api/v1/team/trend", params={"metric": "nfev"}, headers=h
        ).status_code
        == 422
    )

    # another team sees none of it: its sessions are 404s, its trend has none of these athletes
    with session_scope(settings.database_url) as db:
        team = accounts.create_team(db, "Team B")
        accounts.create_coach(
            db, team, "b@example.org", "Coach B", "password of b", role="coach"
        )
        assert db.scalar(select(Team).where(Team.name == "Team B")) is not None
    hb = login(client, "b@example.org", "password of b")
    mine = client.post("/api/v1/athletes", json={"name": "B"}, headers=hb).json()
    s_b = client.post(
        "/api/v1/sessions",
        json={"athlete_id": mine["id"], "date": "2026-02-01"},
        headers=hb,
    ).json()
    r = client.get(
        "/api/v1/compare",
        params={
            "session_ids": f"{s_b['id']},{sessions[0]}",
            "curve": "technique",
            "signal": SIGNAL,
        },
        headers=hb,
    )
    assert r.status_code == 404
    trend_b = client.get(
        "/api/v1/team/trend", params={"metric": "peak", "signal": SIGNAL}, headers=hb
    ).json()
    assert [x["athlete"] for x in trend_b["athletes"]] == ["B"]
    assert client.get("/api/v1/compare/choices", headers=hb).json()["signals"] == []
