"""`xcski demo --reset`: every page has content, every engine's results exist, the login works."""

from __future__ import annotations

import httpx

from ..support import built_demo, demo_reset, live_server


def test_demo_reset_builds_a_usable_demo(tmp_path, tmp_path_factory) -> None:  # type: ignore[no-untyped-def]
    data = tmp_path / "data"
    built_demo(tmp_path_factory, data)  # the run's demo, built once by `xcski demo --reset`
    email, password = demo_reset(data)  # a second --reset rebuilds rather than duplicating (asserted below)
    with (
        live_server(data, XCSKI_ADMIN_EMAIL="", XCSKI_ADMIN_PASSWORD="") as server,
        httpx.Client(base_url=server.url, timeout=60) as c,
    ):
        login = c.post("/api/v1/auth/login", json={"email": email, "password": password})
        assert login.status_code == 200, login.text
        h = {"Authorization": f"Bearer {login.json()['token']}"}
        athletes = c.get("/api/v1/athletes", headers=h).json()
        assert athletes["total"] == 3
        assert sum("synthetic" in a["name"] for a in athletes["items"]) == 2
        jobs = c.get("/api/v1/jobs?limit=100", headers=h).json()["items"]
        assert {j["kind"] for j in jobs} >= {"simulation", "pole_analysis", "baseline_build", "dtw_compare"}
        assert all(j["status"] == "succeeded" for j in jobs), [(j["kind"], j["error"]) for j in jobs]
        for a in athletes["items"]:
            signals = c.get(f"/api/v1/athletes/{a['id']}/signals", headers=h).json()
            assert len(signals) == 1
            evo = c.get(
                f"/api/v1/athletes/{a['id']}/evolution", params={"signal": signals[0]}, headers=h
            ).json()
            assert evo["points"] and evo["figure"]
            if "Bjørn" in a["name"]:
                d = [p["distance"] for p in evo["points"]]
                # The demo's technique drifts away from the weeks-1–2 baseline over six weeks.
                assert len(d) == 6 and d[-1] > 2 * min(d[:2])
        trials = []
        for s in c.get("/api/v1/sessions?limit=100", headers=h).json()["items"]:
            trials += c.get(f"/api/v1/sessions/{s['id']}/trials", headers=h).json()
        kinds = {t["kind"] for t in trials}
        assert kinds >= {"c3d", "binding_force", "imu_csv", "button_log"}
        assert any(t["label"].startswith("real:") for t in trials)
