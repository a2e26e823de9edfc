"""Click to answer, through the HTTP API of a real `xcski serve` (issue 19 item 8).

    python benchmarks/click_to_answer.py [--repeats 5] [--json OUT]

Two waits a coach notices, each timed end to end from the client's side:

* upload → preview: a 10 MB c3d (80 markers × 8000 frames, written with ezc3d) sent as a multipart
  upload, then its preview (channels min/max-reduced, markers in 3-D) fetched. Target ≤ 1 s.
* submit → result: a 30-stroke simulation on one binding-force recording (30 strokes of the
  thesis model's own synthetic session, written as a binding-force export), from
  POST /jobs to the job's `succeeded`, polled every 20 ms; the job log's stage times say where the
  time went. Target ≤ 1.5 s.

The peer row is `/api/v1/health` on the same server (the framework's floor in the same run).
Medians and the worst of the repeats are printed; the machine is shared, so read them as such.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
XCSKI = [sys.executable, "-m", "xcski.cli"]
EMAIL, PASSWORD = "bench@example.org", "bench password long"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def write_big_c3d(
    path: Path, markers: int = 80, frames: int = 8000, rate: float = 200.0
) -> None:
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = [f"M{k:02d}" for k in range(markers)]
    t = np.arange(frames) / rate
    pts = np.ones((4, markers, frames))
    for k in range(markers):
        pts[0, k] = 1000 * (0.3 * k / markers + 4.0 * t)  # walking forward, mm
        pts[1, k] = 100 * np.sin(2 * np.pi * 1.1 * t + k)
        pts[2, k] = 1000 * (0.1 + 1.6 * k / markers) + 20 * np.cos(
            2 * np.pi * 2.2 * t + k
        )
    c["data"]["points"] = pts
    c.write(str(path))


def write_binding_forces(path: Path, strokes: int = 30) -> None:
    from xcski import io as readers
    from xcski.engines.simulation.synthetic import synthetic_session

    ski = synthetic_session(strokes=strokes, model=1, preset="thesis", seed=1)
    t = np.arange(ski.left_force.shape[0]) / ski.force_rate
    readers.write_binding_force(path, t, ski.left_force, ski.right_force)


def _start(data: Path) -> tuple[subprocess.Popen[bytes], str]:
    port = _free_port()
    env = dict(os.environ)
    env.update(
        XCSKI_DATA_DIR=str(data),
        XCSKI_ADMIN_EMAIL=EMAIL,
        XCSKI_ADMIN_PASSWORD=PASSWORD,
        XCSKI_PORT=str(port),
        XCSKI_LOG_LEVEL="WARNING",
        XCSKI_WORKERS="1",
    )
    env.pop("XCSKI_DATABASE_URL", None)
    proc = subprocess.Popen([*XCSKI, "serve"], env=env, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        try:
            if httpx.get(url + "/api/v1/health", timeout=1).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            time.sleep(0.2)
    proc.kill()
    raise SystemExit("the server did not start")


def _stats(values: list[float]) -> dict[str, float]:
    return {
        "median_s": statistics.median(values),
        "worst_s": max(values),
        "n": len(values),
    }


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "big.c3d"
        write_big_c3d(big)
        proc, url = _start(Path(tmp) / "data")
        try:
            with httpx.Client(base_url=url, timeout=120) as c:
                token = c.post(
                    "/api/v1/auth/login", json={"email": EMAIL, "password": PASSWORD}
                ).json()["token"]
                c.headers["Authorization"] = f"Bearer {token}"
                athlete = c.post(
                    "/api/v1/athletes",
                    json={
                        "name": "Bench",
                        "sex": "female",
                        "height_m": 1.7,
                        "mass_kg": 62,
                    },
                ).json()
                health: list[float] = []
                preview: list[float] = []
                simulation: list[float] = []
                dispatch: list[float] = []
                stages: list[str] = []
                forces = Path(tmp) / "binding_forces.txt"
                write_binding_forces(forces)
                force = forces.read_bytes()
                payload = big.read_bytes()
                for k in range(args.repeats):
                    t0 = time.perf_counter()
                    c.get("/api/v1/health")
                    health.append(time.perf_counter() - t0)
                    sid = c.post(
                        "/api/v1/sessions",
                        json={
                            "athlete_id": athlete["id"],
                            "date": f"2026-01-{k + 1:02d}",
                        },
                    )
                    sid = sid.json()["id"]
                    # a different file each time (one byte of padding in the header's spare space is
                    # not parsed), so the server cannot answer "already in this session"
                    blob = bytearray(payload)
                    blob[-1] = k % 256
                    t0 = time.perf_counter()
                    r = c.post(
                        f"/api/v1/sessions/{sid}/trials",
                        files={"file": (f"big{k}.c3d", bytes(blob))},
                    )
                    r.raise_for_status()
                    p = c.get(f"/api/v1/trials/{r.json()['id']}/preview")
                    p.raise_for_status()
                    preview.append(time.perf_counter() - t0)
                    f = c.post(
                        f"/api/v1/sessions/{sid}/trials",
                        files={"file": ("binding_force.txt", force)},
                    )
                    f.raise_for_status()
                    t0 = time.perf_counter()
                    job = c.post(
                        "/api/v1/jobs",
                        json={
                            "kind": "simulation",
                            "params": {"strokes": 30},
                            "trial_ids": [f.json()["id"]],
                        },
                    ).json()
                    seen: list[str] = []
                    while True:
                        j = c.get(f"/api/v1/jobs/{job['id']}").json()
                        stage = f"{j['status']}: {j.get('stage') or ''}"
                        if j["status"] != "queued" and len(dispatch) <= k:
                            dispatch.append(time.perf_counter() - t0)
                        if not seen or not seen[-1].endswith(stage):
                            seen.append(f"{time.perf_counter() - t0:7.3f} s  {stage}")
                        if j["status"] in ("succeeded", "failed", "cancelled"):
                            break
                        time.sleep(0.02)
                    simulation.append(time.perf_counter() - t0)
                    stages.append("\n".join(seen))
                    if j["status"] != "succeeded":
                        raise SystemExit(f"simulation {j['status']}: {j.get('error')}")
                    log = c.get(f"/api/v1/jobs/{job['id']}/log").text
                    stages[-1] += "\n-- job log --\n" + (log or "(empty)")
        finally:
            proc.terminate()
            proc.wait(30)
    out: dict[str, Any] = {
        "health (peer floor)": _stats(health),
        "upload 10 MB c3d -> preview": _stats(preview),
        "submit 30-stroke simulation -> result": _stats(simulation),
        "  of which submit -> job running": _stats(dispatch),
    }
    print(f"{'step':42s} {'median (s)':>11s} {'worst (s)':>10s} {'target':>8s}")
    for name, target in (
        ("health (peer floor)", None),
        ("upload 10 MB c3d -> preview", 1.0),
        ("submit 30-stroke simulation -> result", 1.5),
        ("  of which submit -> job running", None),
    ):
        s = out[name]
        print(
            f"{name:42s} {s['median_s']:11.3f} {s['worst_s']:10.3f} {target or '':>8}"
        )
    print("\nlast simulation, stages as the client saw them (time since submit):\n" + stages[-1])
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
