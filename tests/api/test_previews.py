"""Issue 19: a recording's preview (channels min/max-reduced, markers in 3-D), its import options asked
again, and a re-import with other options — on real files, checked against ezc3d and closed forms."""

from __future__ import annotations

import json

import ezc3d
import numpy as np
import pytest
from xcski.figures.recording_preview import envelope

from ..conftest import EXTERNAL

IMU = (
    EXTERNAL / "gaitmap" / "imu_sample.csv"
)  # m/s², deg/s, 204.8 Hz, 7928 samples (its SOURCE.md)
WALKING = EXTERNAL / "opensim-core" / "walking2.c3d"
IMU_OPTIONS = {"acc_unit": "m/s^2", "gyro_unit": "deg/s", "rate": 204.8}


def _session(client, headers) -> int:  # type: ignore[no-untyped-def]
    athlete = client.post(
        "/api/v1/athletes", json={"name": "Preview athlete"}, headers=headers
    ).json()
    return int(
        client.post(
            "/api/v1/sessions",
            json={"athlete_id": athlete["id"], "date": "2026-03-02"},
            headers=headers,
        ).json()["id"]
    )


def _upload(client, headers, sid: int, path, options=None):  # type: ignore[no-untyped-def]
    data = {"options": json.dumps(options)} if options else None
    r = client.post(
        f"/api/v1/sessions/{sid}/trials",
        files={"file": (path.name, path.read_bytes())},
        data=data,
        headers=headers,
    )
    assert r.status_code == 201, r.text
    return r.json()


def test_envelope_keeps_every_bucket_extreme_and_the_gaps() -> None:
    t = np.arange(100_000) / 1000.0
    y = np.sin(2 * np.pi * 1.3 * t)
    y[71_234] = 5.0  # one-sample spike: a plain every-n-th sample would drop it
    y[10_000:12_000] = np.nan  # an occluded stretch longer than a bucket
    tt, yy = envelope(t, y, 500)
    assert len(tt) <= 1000 and np.all(np.diff(tt) >= 0)
    assert np.nanmax(yy) == 5.0 and tt[np.nanargmax(yy)] == pytest.approx(71.234)
    assert np.nanmin(yy) == pytest.approx(
        -1.0, abs=1e-4
    )  # a full sine's trough is inside some bucket
    assert np.isnan(
        yy[(tt > 10.25) & (tt < 11.75)]
    ).all()  # the gap is shown, not bridged
    short_t, short_y = envelope(
        t[:900], y[:900], 500
    )  # already small: returned as it is
    assert short_t is t[:900] or np.array_equal(short_t, t[:900])


def test_preview_of_a_c3d_matches_ezc3d(client, admin_headers) -> None:  # type: ignore[no-untyped-def]
    sid = _session(client, admin_headers)
    trial = _upload(client, admin_headers, sid, WALKING)
    r = client.get(f"/api/v1/trials/{trial['id']}/preview", headers=admin_headers)
    assert r.status_code == 200, r.text
    body = r.json()
    c = ezc3d.c3d(str(WALKING))
    labels = [str(x) for x in c["parameters"]["POINT"]["LABELS"]["value"]]
    n_frames = (
        int(c["header"]["points"]["last_frame"])
        - int(c["header"]["points"]["first_frame"])
        + 1
    )
    assert body["rate_hz"] == pytest.approx(float(c["header"]["points"]["frame_rate"]))
    assert body["n_frames"] == n_frames
    assert len(body["channels"]) == 3 * len(labels)
    assert 1 <= len(body["shown"]) <= 8
    # the first drawn line is its channel, in m, reduced but with its extremes
    first = body["figure"]["data"][0]
    label, axis = body["shown"][0].rsplit(".", 1)
    xyz = (
        c["data"]["points"][:3, labels.index(label), :] / 1000.0
    )  # ezc3d gives the file's mm
    truth = xyz["xyz".index(axis)]
    drawn = np.array([np.nan if v is None else v for v in first["y"]], dtype=float)
    assert np.nanmax(drawn) == pytest.approx(np.nanmax(truth), abs=1e-5)
    assert np.nanmin(drawn) == pytest.approx(np.nanmin(truth), abs=1e-5)
    assert len(first["x"]) <= 2 * 600
    # markers in 3-D: one frame per slider step, at most 60, each with every marker
    scene = body["scene"]
    assert scene is not None and 2 <= len(scene["frames"]) <= 60
    assert len(scene["layout"]["sliders"][0]["steps"]) == len(scene["frames"])
    assert len(scene["data"][0]["x"]) <= len(labels)
    # a channel picked by name; an unknown one is refused with its name
    pick = body["channels"][5]["name"]
    r = client.get(
        f"/api/v1/trials/{trial['id']}/preview",
        params={"channels": pick},
        headers=admin_headers,
    )
    assert r.json()["shown"] == [pick] and len(r.json()["figure"]["data"]) == 1
    r = client.get(
        f"/api/v1/trials/{trial['id']}/preview",
        params={"channels": "NOPE.x"},
        headers=admin_headers,
    )
    assert r.status_code == 422 and "NOPE.x" in r.json()["detail"]
    r = client.get(
        f"/api/v1/trials/{trial['id']}/preview",
        params={"buckets": 1},
        headers=admin_headers,
    )
    assert r.status_code == 422


def test_import_options_asked_again_and_a_reimport(client, admin_headers) -> None:  # type: ignore[no-untyped-def]
    sid = _session(client, admin_headers)
    trial = _upload(client, admin_headers, sid, IMU, IMU_OPTIONS)
    n = trial["meta"]["n_frames"]
    assert n == 7928 and trial["meta"]["duration_s"] == pytest.approx(n / 204.8)
    preview = client.get(
        f"/api/v1/trials/{trial['id']}/preview", headers=admin_headers
    ).json()
    assert preview["scene"] is None  # an IMU has no positions to show in 3-D
    units = {c["stored_unit"] for c in preview["channels"]}
    assert units == {"m/s^2", "rad/s"}  # stored in SI, whatever the file's units
    # ... and shown in degrees, a coach's unit
    assert {c["unit"] for c in preview["channels"]} == {"m/s^2", "deg/s"}
    gyro = next(j for j, c in enumerate(preview["shown"]) if "/gyr_" in c)
    shown_gyro = preview["shown"][gyro]
    trace = preview["figure"]["data"][gyro]
    assert trace["name"] == f"{shown_gyro} (deg/s)"
    # the file itself is in deg/s: the drawn line's extremes are its column's (rounded to 1e-6)
    head = [line.split(",") for line in IMU.read_text().splitlines()[:2]]
    column = [f"{a}/{b}" for a, b in zip(head[0], head[1], strict=True)].index(shown_gyro)
    in_file = np.loadtxt(IMU, delimiter=",", skiprows=2, usecols=column)
    drawn = np.array([np.nan if v is None else v for v in trace["y"]], dtype=float)
    assert np.nanmax(drawn) == pytest.approx(in_file.max(), abs=2e-6)
    assert np.nanmin(drawn) == pytest.approx(in_file.min(), abs=2e-6)

    asked = client.get(
        f"/api/v1/trials/{trial['id']}/import-options", headers=admin_headers
    ).json()
    assert [o["option"] for o in asked["options"]] == ["acc_unit", "gyro_unit", "rate"]
    assert asked["current"] == IMU_OPTIONS

    # gyro in rad/s would be 57× too fast; the coach says deg/s at half the rate instead
    r = client.post(
        f"/api/v1/trials/{trial['id']}/reimport",
        json={"options": {**IMU_OPTIONS, "rate": 102.4}},
        headers=admin_headers,
    )
    assert r.status_code == 200, r.text
    meta = r.json()["meta"]
    assert meta["rate_hz"] == pytest.approx(102.4) and meta[
        "duration_s"
    ] == pytest.approx(n / 102.4)
    assert meta["import_options"]["rate"] == 102.4 and meta["reimported_at"]

    # missing options: refused with the importer's questions, and nothing changes
    r = client.post(
        f"/api/v1/trials/{trial['id']}/reimport",
        json={"options": {"acc_unit": "g"}},
        headers=admin_headers,
    )
    assert r.status_code == 422 and r.json()["code"] == "import_options_needed"
    assert {o["option"] for o in r.json()["options"]} == {"gyro_unit", "rate"}
    kept = client.get(f"/api/v1/trials/{trial['id']}", headers=admin_headers).json()[
        "meta"
    ]
    assert (
        kept["rate_hz"] == pytest.approx(102.4)
        and kept["import_options"]["acc_unit"] == "m/s^2"
    )

    # an option no importer takes, and a calibration that is not a mapping, are refused by name
    r = client.post(
        f"/api/v1/trials/{trial['id']}/reimport",
        json={"options": {**IMU_OPTIONS, "colour": "red"}},
        headers=admin_headers,
    )
    assert r.status_code == 422 and "colour" in r.json()["detail"]
    r = client.post(
        f"/api/v1/trials/{trial['id']}/reimport",
        json={"options": {**IMU_OPTIONS, "calibration": "/etc/passwd"}},
        headers=admin_headers,
    )
    assert r.status_code == 422 and "root:" not in r.text


def test_a_c3d_asks_for_no_import_options(client, admin_headers) -> None:  # type: ignore[no-untyped-def]
    sid = _session(client, admin_headers)
    trial = _upload(client, admin_headers, sid, WALKING)
    asked = client.get(
        f"/api/v1/trials/{trial['id']}/import-options", headers=admin_headers
    ).json()
    assert asked == {"trial_id": trial["id"], "options": [], "current": {}}
