"""Opening the offline session report, in Chromium (issue 20 item 8: ≤ 1.5 s offline).

    python benchmarks/report_open.py [--repeats 3] [--sessions 4] [--json OUT]

Builds the demo (`xcski demo --reset`) in a temporary data folder, serves it, downloads the report of
each demo session, and opens each saved file in Debian's Chromium as a coach opens a download: the time
from navigation to the report's `drawn` mark (every chart of the first screen drawn). The peer row is
the same report carrying plotly.js's full bundle (what every report carried before), swapped in from
the same run, so the ratio reads the bundle's cost alone. The machine is shared; read medians.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from click_to_answer import XCSKI, _start  # noqa: E402  # one way to start a benchmark server

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def _demo(data: Path) -> tuple[str, str]:
    env = dict(os.environ, XCSKI_DATA_DIR=str(data), XCSKI_WORKERS="1")
    env.pop("XCSKI_DATABASE_URL", None)
    r = subprocess.run([*XCSKI, "demo", "--reset"], env=env, capture_output=True, text=True, check=True)
    m = re.search(r"^demo login: (\S+) / (\S+)$", r.stdout, re.M)
    if m is None:
        raise SystemExit(f"no demo login in: {r.stdout[-500:]}")
    return m.group(1), m.group(2)


def _with_full_bundle(report: str) -> str:
    from xcski.figures.report import plotly_packed

    full = plotly_packed("full")[0]
    return re.sub(
        r'(<script id="plotly-packed" type="text/plain" data-bundle=")\w+(">).*?(</script>)',
        lambda m: f"{m.group(1)}full{m.group(2)}{full}{m.group(3)}",
        report,
        count=1,
        flags=re.S,
    )


def _open_times(files: list[Path], repeats: int) -> list[float]:
    from playwright.sync_api import sync_playwright

    times = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_FLAGS)
        for _ in range(repeats):
            for f in files:
                ctx = browser.new_context(viewport={"width": 1366, "height": 768})
                page = ctx.new_page()
                started = time.perf_counter()
                page.goto(f.as_uri())
                page.wait_for_function("() => document.body.dataset.drawn !== undefined", timeout=120_000)
                times.append(time.perf_counter() - started)
                ctx.close()
        browser.close()
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sessions", type=int, default=4, help="demo sessions whose report is opened")
    ap.add_argument("--quick", action="store_true", help="1 repeat, 2 sessions")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    if args.quick:
        args.repeats, args.sessions = 1, 2
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        email, password = _demo(data)
        proc, url = _start(data)
        try:
            with httpx.Client(base_url=url + "/api/v1", timeout=120) as c:
                token = c.post("/auth/login", json={"email": email, "password": password}).json()["token"]
                h = {"Authorization": f"Bearer {token}"}
                ids = [s["id"] for s in c.get("/sessions", params={"limit": 200}, headers=h).json()["items"]]
                reports = [c.get(f"/sessions/{sid}/report", headers=h).text for sid in ids[: args.sessions]]
        finally:
            proc.terminate()
            proc.wait(30)
        ours, peer = [], []
        for i, report in enumerate(reports):
            ours.append(Path(tmp) / f"report-{i}.html")
            ours[-1].write_text(report, encoding="utf-8")
            peer.append(Path(tmp) / f"report-{i}-full.html")
            peer[-1].write_text(_with_full_bundle(report), encoding="utf-8")
        rows = {}
        for name, files in (("report (its bundle)", ours), ("same report, full plotly.js", peer)):
            t = _open_times(files, args.repeats)
            sizes = [f.stat().st_size for f in files]
            rows[name] = {
                "median_s": statistics.median(t),
                "worst_s": max(t),
                "n": len(t),
                "size_mb": max(sizes) / 1e6,
            }
    for name, r in rows.items():
        print(
            f"{name:30s} median {r['median_s']:.2f} s  worst {r['worst_s']:.2f} s  "
            f"largest file {r['size_mb']:.2f} MB  (n={r['n']})"
        )
    ratio = rows["same report, full plotly.js"]["median_s"] / rows["report (its bundle)"]["median_s"]
    print(f"full bundle / ours: {ratio:.1f}x   target: ours ≤ 1.5 s, file ≤ 2 MB")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "ratio": ratio}, indent=2))


if __name__ == "__main__":
    main()
