"""Issue #18 item 9: an upload that only lacks import options answers every missing option at once."""

from __future__ import annotations

from ..conftest import EXTERNAL


def test_upload_lists_every_missing_option_with_guesses(client, admin_headers) -> None:  # type: ignore[no-untyped-def]
    athlete = client.post("/api/v1/athletes", json={"name": "Options athlete"}, headers=admin_headers).json()
    sid = client.post(
        "/api/v1/sessions", json={"athlete_id": athlete["id"], "date": "2026-03-02"}, headers=admin_headers
    ).json()["id"]
    imu = EXTERNAL / "gaitmap" / "imu_sample.csv"  # m/s², deg/s, 204.8 Hz per its SOURCE.md; no units
    r = client.post(
        f"/api/v1/sessions/{sid}/trials", files={"file": (imu.name, imu.read_bytes())}, headers=admin_headers
    )
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["code"] == "import_options_needed" and imu.name in body["detail"]
    options = {o["option"]: o for o in body["options"]}
    assert list(options) == ["acc_unit", "gyro_unit", "rate"]
    assert (options["acc_unit"]["guess"], options["gyro_unit"]["guess"]) == ("m/s^2", "deg/s")
    assert options["rate"]["guess"] is None
    assert client.get(f"/api/v1/sessions/{sid}/trials", headers=admin_headers).json() == []
