"""Simulation and pole-analysis jobs through the HTTP API, on files written by our own writers from
synthetic sessions whose truth is known."""

from __future__ import annotations

import numpy as np
from xcski import io as readers
from xcski.engines.poles import synthetic

from ..support import wait_job


def _session(client, h) -> tuple[int, int]:
    a = client.post(
        "/api/v1/athletes",
        json={"name": "Engine", "height_m": 1.83, "mass_kg": 80},
        headers=h,
    ).json()
    s = client.post(
        "/api/v1/sessions",
        json={"athlete_id": a["id"], "date": "2026-02-01"},
        headers=h,
    ).json()
    return a["id"], s["id"]


def _upload(client, h, sid: int, path) -> dict:
    r = client.post(
        f"/api/v1/sessions/{sid}/trials",
        files={"file": (path.name, path.read_bytes())},
        headers=h,
    )
    assert r.status_code == 201, r.text
    return r.json()

def _grip_with_force(client, h, sid: int, tmp_path):  # type: ignore[no-untyped-def]
    """A synthetic pole session (10 cycles, 400 Hz) uploaded as one grip IMU export with its axial force."""
    truth = synthetic.pole_session(n_cycles=10, rate=400.0, seed=5)
    _write_grip_with_force(tmp_path / "grip.csv", truth)
    return truth, _upload(client, h, sid, tmp_path / "grip.csv")


def _write_grip_with_force(path, truth) -> None:  # type: ignore[no-untyped-def]
    """The grip IMU export of a synthetic pole session, with the axial pole force (N) as an extra column."""
    with open(path, "w") as fh:
        fh.write(
            "time [s],acc_x [m/s^2],acc_y [m/s^2],acc_z [m/s^2],gyr_x [rad/s],gyr_y [rad/s],gyr_z [rad/s],"
            "axial force [N]\n"
        )
        np.savetxt(
            fh,
            np.column_stack([truth.grip.time, truth.grip.acc, truth.grip.gyro, truth.force]),
            delimiter=",",
            fmt="%.10g",
        )


def _power_matches_the_truth(rows: list[dict], truth, v: float) -> None:  # type: ignore[no-untyped-def]
    """Each cycle's contact-mean power is v times the generator's propulsive force averaged over that
    true contact, within 5 % (at least 6 of the 10 cycles have a power)."""
    t = truth.grip.time
    checked = 0
    for row in rows:
        if row["power_contact_mean_W"] is None:
            continue
        k = int(np.argmin(np.abs(truth.plant_times - row["plant_time_s"])))
        m = (t >= truth.plant_times[k]) & (t <= truth.lift_times[k])
        f_mean = np.trapezoid(truth.propulsive_force[m], t[m]) / (truth.lift_times[k] - truth.plant_times[k])
        assert abs(row["power_contact_mean_W"] / (v * f_mean) - 1) < 0.05, (row, v * f_mean)
        checked += 1
    assert checked >= 6


def test_simulation_job_on_the_bundled_stroke(client, admin_headers) -> None:
    h = admin_headers
    r = client.post(
        "/api/v1/jobs",
        json={"kind": "simulation", "params": {"model": 1, "strokes": 2, "reference_stroke": True}},
        headers=h,
    )
    assert r.status_code == 202, r.text
    job = wait_job(client, h, r.json()["id"], timeout=300)
    assert job["status"] == "succeeded", job
    s = job["result_summary"]
    assert len(s["strokes"]) == 2 and s["max_constraint_violation"] < 1e-6
    assert [st["side"] for st in s["strokes"]] == ["left", "right"]
    assert 1.0 < s["mean_speed"] < 15.0
    figs = client.get(f"/api/v1/jobs/{job['id']}/figures", headers=h).json()
    assert {f["name"] for f in figs} >= {"forces", "speed", "com_xy", "com_xz", "leg"}
    for f in figs:
        fig = client.get(f"/api/v1/jobs/{job['id']}/figures/{f['name']}", headers=h).json()
        assert fig["data"], f
        layout = fig["layout"]
        axis_titles = [
            v["title"]["text"]
            for k, v in layout.items()
            if k.startswith(("xaxis", "yaxis", "scene")) and isinstance(v, dict) and "title" in v
        ]
        assert axis_titles or "scene" in layout, f
    assert client.get(f"/api/v1/jobs/{job['id']}/figures/leg", headers=h).json()["frames"]
    strokes = client.get(f"/api/v1/jobs/{job['id']}/tables/strokes", headers=h).json()
    assert len(strokes["rows"]) == 2
    # For the scientist: the energy budget closes (work of every force and the hand-over jumps = ΔT).
    budget = {
        r[0]: r[1]
        for r in client.get(f"/api/v1/jobs/{job['id']}/tables/energy_budget", headers=h).json()["rows"]
    }
    work = sum(v for k, v in budget.items() if k.startswith("work: "))
    assert abs(work + budget["handover kinetic"] - budget["kinetic change"]) < 1e-3 * budget["work: push"]
    # What-if: more ski–snow friction can only slow the skier down (the forces in are the same).
    base_mu = s["params"]["mu"]
    slower = client.post(f"/api/v1/jobs/{job['id']}/what-if", json={"mu": base_mu * 2}, headers=h)
    assert slower.status_code == 200, slower.text
    faster = client.post(f"/api/v1/jobs/{job['id']}/what-if", json={"mu": base_mu / 2}, headers=h).json()
    assert slower.json()["summary"]["mean_speed"] < s["mean_speed"] < faster["summary"]["mean_speed"]
    assert slower.json()["figure"]["data"]
    bad_change = client.post(f"/api/v1/jobs/{job['id']}/what-if", json={"strokes": 3}, headers=h)
    assert bad_change.status_code == 422
    # Out-of-range values are a 422 that names the parameter and its range (once a 500).
    for change, words in (
        ({"mass": 1e308}, "'mass' must be a number in [15, 250] kg"),
        ({"mu": 1e200}, "'mu' must be a non-negative number in [0, 1]"),
        ({"cd_a": 1e200}, "'cd_a' must be a non-negative number in [0, 3]"),
    ):
        r = client.post(f"/api/v1/jobs/{job['id']}/what-if", json=change, headers=h)
        assert r.status_code == 422 and words in r.json()["detail"], r.text
    # The steady state: in the job result, and under both effort assumptions in the what-if answer.
    steady = s["steady_state"]
    assert steady["cycle_strokes"] == 2
    assert steady["same_force_profile"]["mean_speed"] == steady["same_power"]["mean_speed"] > 0
    answer = slower.json()["summary"]["steady_state"]
    force, power = answer["same_force_profile"], answer["same_power"]
    assert force["mean_speed"] < power["mean_speed"] < steady["same_power"]["mean_speed"]
    assert power["push_scale"] > 1
    bad = client.post("/api/v1/jobs", json={"kind": "simulation", "params": {"model": 3}}, headers=h)
    assert bad.status_code == 422 and "model" in bad.json()["detail"]


def test_pole_analysis_job_on_a_synthetic_session(client, admin_headers, tmp_path) -> None:
    h = admin_headers
    _, sid = _session(client, h)
    truth = synthetic.pole_session(n_cycles=20, rate=500.0, seed=3)
    # The grip logger also records the axial pole force (N) in an extra column.
    _write_grip_with_force(tmp_path / "grip.csv", truth)
    readers.write_button_log(tmp_path / "button.csv", truth.button_time, truth.button_state)
    grip = _upload(client, h, sid, tmp_path / "grip.csv")
    button = _upload(client, h, sid, tmp_path / "button.csv")
    assert (grip["kind"], button["kind"]) == ("imu_csv", "button_log")
    r = client.post(
        "/api/v1/jobs",
        json={
            "kind": "pole_analysis",
            "trial_ids": [grip["id"], button["id"]],
            "params": {"pole_length": truth.pole_length},
        },
        headers=h,
    )
    assert r.status_code == 202, r.text
    job = wait_job(client, h, r.json()["id"], timeout=300)
    assert job["status"] == "succeeded", job
    s = job["result_summary"]
    art = client.get(f"/api/v1/jobs/{job['id']}/artifact", headers=h)
    (tmp_path / "r.npz").write_bytes(art.content)
    with np.load(tmp_path / "r.npz") as arrays:
        plants = arrays["pendulum_plant_times"]
        propulsive = arrays["propulsive_force"]
    # The propulsive (travel-direction) component from the measured axial force and the estimated pitch
    # follows the synthetic truth: within 5 % of its peak wherever the pole is planted.
    planted = truth.propulsive_force > 1.0
    err = np.abs(propulsive[planted] - truth.propulsive_force[planted])
    assert np.percentile(err, 95) < 0.05 * truth.propulsive_force.max()
    # Every true pole plant found within 10 ms (the synthetic truth is on the grip clock).
    nearest = np.min(np.abs(plants[:, None] - truth.plant_times[None, :]), axis=0)
    assert np.all(nearest < 0.01), nearest.max()
    assert s["inputs"]["button"] == "button.csv" and s["validation"]
    wrong = client.post(
        "/api/v1/jobs",
        json={"kind": "pole_analysis", "trial_ids": [button["id"]]},
        headers=h,
    )
    assert wrong.status_code == 422 and "grip IMU" in wrong.json()["detail"]


def test_pole_analysis_job_on_both_poles_with_a_force_handle(client, admin_headers, tmp_path) -> None:
    """Issue 23 items 4–5: left and right grips (paired by name), one force handle logging both poles on
    its own clock (synced by its taps), a typed speed: the L/R table, force, impulse and power per cycle."""
    h = admin_headers
    _, sid = _session(client, h)
    delay, speed = 0.15, 4.0
    left = synthetic.pole_session(n_cycles=14, rate=400.0, seed=11, contact_fraction=0.40)
    right = synthetic.pole_session(n_cycles=14, rate=400.0, seed=11, contact_fraction=0.45, ski_delay=delay)
    hl = synthetic.force_handle(left, rate=250.0, clock=(1.0 + 120e-6, 2.35), seed=1)
    hr = synthetic.force_handle(right, rate=250.0, clock=(1.0 + 120e-6, 2.35), seed=2)
    n = min(hl.time.size, hr.time.size)
    readers.write_pole_force(
        tmp_path / "handle.csv",
        hl.time[:n],
        {"left": hl.force[:n], "right": hr.force[:n]},
    )
    ids = []
    for name, s, shift in (
        ("left_grip.csv", left, 0.0),
        ("right_grip.csv", right, 5.5),
    ):
        readers.write_imu_csv(tmp_path / name, s.grip.time + shift, s.grip.acc, s.grip.gyro)
        ids.append(_upload(client, h, sid, tmp_path / name)["id"])
    handle = _upload(client, h, sid, tmp_path / "handle.csv")
    assert handle["kind"] == "pole_force"
    r = client.post(
        "/api/v1/jobs",
        json={
            "kind": "pole_analysis",
            "trial_ids": [*ids, handle["id"]],
            "params": {"pole_length": left.pole_length, "speed_mps": speed},
        },
        headers=h,
    )
    assert r.status_code == 202, r.text
    job = wait_job(client, h, r.json()["id"], timeout=300)
    assert job["status"] == "succeeded", job
    s = job["result_summary"]
    assert s["inputs"]["left"]["grip"] == "left_grip.csv" and s["inputs"]["right"]["force"] == "handle.csv"
    assert "staggered" in s["bilateral"]["pattern"]
    assert abs(s["bilateral"]["lr_offset_ms_median"] - 1e3 * delay) < 5.0
    # poling-time symmetry by construction (0.40 − 0.45)/0.425 = −11.8 %
    assert abs(s["bilateral"]["symmetry_pct_median"]["poling_time"] + 11.76) < 2.0
    tables = {t["name"]: t for t in client.get(f"/api/v1/jobs/{job['id']}/tables", headers=h).json()}
    assert {"cycles", "cycles_right", "bilateral"} <= set(tables)
    assert {"propulsive_impulse_Ns", "power_cycle_mean_W", "cycle_rate_per_min"} <= set(
        tables["cycles"]["columns"]
    )
    rows = s["cycle_rows"]
    # impulse per cycle vs the truth ∫F·(Rẑ)_x dt over each true contact; power = F_prop·v
    t = left.grip.time
    for row in rows[2:-2]:
        k = int(np.argmin(np.abs(left.plant_times - row["plant_time_s"])))
        m = (t >= left.plant_times[k]) & (t <= left.lift_times[k])
        truth = np.trapezoid(left.propulsive_force[m], t[m])
        assert abs(row["propulsive_impulse_Ns"] / truth - 1) < 0.05, (row, truth)
        assert abs(row["power_contact_mean_W"] - speed * row["propulsive_force_mean_N"]) < 1e-6
    figs = client.get(f"/api/v1/jobs/{job['id']}/figures", headers=h).json()
    names = {f["name"] for f in figs} if isinstance(figs, list) else set(figs)
    assert {"force", "bilateral"} <= names
    one = client.get(f"/api/v1/jobs/{job['id']}/figures/force", headers=h)
    assert one.status_code == 200 and len(one.json()["data"]) >= 3


def test_pole_power_says_which_speed_it_used(client, admin_headers, settings, tmp_path) -> None:
    """Issue 23 item 5: the power P = F_prop·v per cycle uses a typed speed or the mean speed of a simulation
    of the same session (the page says which and where from); without a speed there is no power, and the
    page says why. Truth: the generator's propulsive force F·(Rẑ)_x, so the contact-mean power is v times
    its mean over each true contact."""
    from xcski.store.db import session_scope
    from xcski.store.models import Job

    h = admin_headers
    _, sid = _session(client, h)
    truth, grip = _grip_with_force(client, h, sid, tmp_path)

    def run(params: dict) -> dict:
        r = client.post(
            "/api/v1/jobs",
            json={"kind": "pole_analysis", "trial_ids": [grip["id"]], "params": params},
            headers=h,
        )
        assert r.status_code == 202, r.text
        return wait_job(client, h, r.json()["id"], timeout=300)

    none = run({"pole_length": truth.pole_length})
    assert none["status"] == "succeeded", none
    note = none["result_summary"]["power"]
    assert note["power"] is False and note["text"].startswith("No power: no speed is known")
    assert all(r["power_cycle_mean_W"] is None for r in none["result_summary"]["cycle_rows"])
    tables = {t["name"]: t for t in client.get(f"/api/v1/jobs/{none['id']}/tables", headers=h).json()}
    assert "No power: no speed is known" in tables["cycles"]["title"]

    v = 4.25  # a simulation of this session, as the runner stores one (only its mean speed is read)
    with session_scope(settings.database_url) as db:
        team = db.get(Job, none["id"]).team_id
        sims = [
            Job(
                team_id=team,
                kind="simulation",
                params={},
                trial_ids=ids,
                status="succeeded",
                result_summary={"mean_speed": v},
            )
            for ids in ([grip["id"]], [])
        ]
        db.add_all(sims)
        db.flush()
        ours, elsewhere = (j.id for j in sims)
    job = run({"pole_length": truth.pole_length, "speed_from_job": ours})
    assert job["status"] == "succeeded", job
    s = job["result_summary"]
    assert s["power"]["speed_mps"] == v and f"simulation job {ours} of this session" in s["power"]["text"]
    _power_matches_the_truth(s["cycle_rows"], truth, v)
    tables = {t["name"]: t for t in client.get(f"/api/v1/jobs/{job['id']}/tables", headers=h).json()}
    assert f"v = {v:.2f} m/s, the mean speed of simulation job {ours}" in tables["cycles"]["title"]
    typed = run({"pole_length": truth.pole_length, "speed_mps": 3.0, "speed_from_job": ours})
    assert typed["result_summary"]["power"]["speed_mps"] == 3.0  # a typed speed wins
    other = run({"pole_length": truth.pole_length, "speed_from_job": elsewhere})
    assert other["status"] == "failed" and "did not read this session" in other["error"]


def test_pole_power_from_a_marker_speed(client, admin_headers, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The speed for P = F_prop·v from motion capture: a pelvis marker that travels 3.6 m/s forward while
    it sways 0.15 m from side to side (skating) gives 3.6 m/s, its net travel over the time, not its
    zig-zag path; the power follows from the generator's propulsive force as with a typed speed."""
    import ezc3d

    h = admin_headers
    _, sid = _session(client, h)
    truth, grip = _grip_with_force(client, h, sid, tmp_path)
    v, rate, frames = 3.6, 100.0, 401  # 4 s: two whole sway periods, so the sway adds no net travel
    t = np.arange(frames) / rate
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = ["LASI", "RASI"]
    pts = np.ones((4, 2, frames))
    for k, side in enumerate((1.0, -1.0)):
        pts[0, k] = 1000 * v * t  # mm
        pts[1, k] = 1000 * (0.12 * side + 0.15 * np.sin(2 * np.pi * 0.5 * t))
        pts[2, k] = 1000 * (1.0 + 0.03 * np.sin(2 * np.pi * 1.0 * t))
    c["data"]["points"] = pts
    c.write(str(tmp_path / "skating.c3d"))
    mocap = _upload(client, h, sid, tmp_path / "skating.c3d")

    body = {"kind": "pole_analysis", "trial_ids": [grip["id"], mocap["id"]]}
    params = {"pole_length": truth.pole_length}
    refused = client.post("/api/v1/jobs", json={**body, "params": params}, headers=h)
    assert refused.status_code == 422 and "Speed from a marker" in refused.json()["detail"], refused.text

    def run(marker: str) -> dict:
        params = {"pole_length": truth.pole_length, "speed_marker": marker}
        r = client.post("/api/v1/jobs", json={**body, "params": params}, headers=h)
        assert r.status_code == 202, r.text
        return wait_job(client, h, r.json()["id"], timeout=300)

    job = run("LASI")
    assert job["status"] == "succeeded", job
    s = job["result_summary"]
    assert abs(s["power"]["speed_mps"] - v) < 1e-3, s["power"]
    assert "marker LASI in skating.c3d" in s["power"]["text"]
    _power_matches_the_truth(s["cycle_rows"], truth, v)
    missing = run("STRN")
    assert missing["status"] == "failed", missing
    assert "has no marker STRN" in missing["error"] and "LASI" in missing["error"]
