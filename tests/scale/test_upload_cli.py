"""`xcski upload` against a live server: a folder of real-format recordings and one broken file."""

from __future__ import annotations

import subprocess
from pathlib import Path

import httpx
from xcski import io as readers
from xcski.demo.gait import write_knee_c3d
from xcski.engines.poles import synthetic

from ..support import XCSKI, live_server, login, server_env


def _upload(args: list[str], tmp_path: Path) -> subprocess.CompletedProcess[str]:
    env = server_env(tmp_path / "cli")
    return subprocess.run([*XCSKI, "upload", *args], env=env, capture_output=True, text=True, timeout=180)


def test_upload_folder_creates_session_reports_each_file_and_fails_on_bad_ones(tmp_path: Path) -> None:
    folder = tmp_path / "session"
    folder.mkdir()
    truth = synthetic.pole_session(n_cycles=4, rate=200.0, seed=1)
    readers.write_imu_csv(folder / "grip.csv", truth.grip.time, truth.grip.acc, truth.grip.gyro)
    readers.write_button_log(folder / "button.csv", truth.button_time, truth.button_state)
    write_knee_c3d(folder / "knee.c3d", peak_deg=60.0, seed=0)
    (folder / "broken.c3d").write_bytes(b"\x02\x50" + b"\x00" * 100)  # c3d header, then nothing
    (folder / ".DS_Store").write_bytes(b"finder junk")
    with live_server(tmp_path / "data") as server, httpx.Client(base_url=server.url, timeout=60) as c:
        h = login(c)
        token = c.post("/api/v1/tokens", json={"name": "bulk upload"}, headers=h).json()["token"]
        args = ["--server", server.url, "--token", token, "--athlete", "Bulk Athlete", "--date", "2026-02-03"]
        r = _upload([*args, str(folder)], tmp_path)
        assert r.returncode == 1, r.stdout + r.stderr  # one file failed
        lines = {
            ln.split(":")[0].split()[-1]: ln for ln in r.stdout.splitlines() if ln.startswith(("ok", "FAIL"))
        }
        assert set(lines) == {"broken.c3d", "button.csv", "grip.csv", "knee.c3d"}  # hidden file skipped
        assert lines["broken.c3d"].startswith("FAIL") and "422" in lines["broken.c3d"]
        assert all(lines[n].startswith("ok") for n in ("button.csv", "grip.csv", "knee.c3d"))
        assert "3 of 4 files uploaded, 1 failed" in r.stdout

        athletes = c.get("/api/v1/athletes", params={"q": "Bulk Athlete"}, headers=h).json()["items"]
        assert len(athletes) == 1
        sessions = c.get("/api/v1/sessions", params={"athlete_id": athletes[0]["id"]}, headers=h).json()[
            "items"
        ]
        assert [s["date"] for s in sessions] == ["2026-02-03"]
        trials = c.get(f"/api/v1/sessions/{sessions[0]['id']}/trials", headers=h).json()
        kinds = {t["original_name"]: t["kind"] for t in trials}
        assert kinds == {"grip.csv": "imu_csv", "button.csv": "button_log", "knee.c3d": "c3d"}
        # The bytes stored are the bytes sent.
        for t in trials:
            got = c.get(f"/api/v1/trials/{t['id']}/download", headers=h).content
            assert got == (folder / t["original_name"]).read_bytes()

        # Again, without the broken file: same athlete and session reused, files recognised, exit 0.
        (folder / "broken.c3d").unlink()
        r = _upload([*args, str(folder)], tmp_path)
        assert r.returncode == 0, r.stdout + r.stderr
        assert r.stdout.count("already in the session") == 3 and "created" not in r.stdout
        assert len(c.get(f"/api/v1/sessions/{sessions[0]['id']}/trials", headers=h).json()) == 3

        r = _upload(
            ["--server", server.url, "--token", "wrong", "--session", str(sessions[0]["id"]), str(folder)],
            tmp_path,
        )
        assert r.returncode == 2 and "401" in r.stderr
        r = _upload(["--server", server.url, "--token", token, str(folder)], tmp_path)
        assert r.returncode == 2 and "--athlete" in r.stderr
