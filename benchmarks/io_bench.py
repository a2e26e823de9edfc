"""Importer speed and memory against peer parsers, measured in the same run (issue 3).

Targets: a 16 s × 37-marker × 1000 Hz c3d in < 0.3 s; every real c3d with force plates that ezc3d
reads (the c3d.org samples and ../shared/data/external), loaded with plates in ≤ 0.5× the time of
ezc3d with plates (issue 18); a 100 MB MVNX with peak memory < 3× the arrays
returned (MB/s reported); 1 h of 1000 Hz 6-axis IMU CSV at > 50 MB/s, against numpy.loadtxt, pandas
and pyarrow.csv. Each measurement runs in a fresh process so peak RSS is its own.

    python benchmarks/io_bench.py [--quick] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import resource
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


def _rss() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize()


def _reset_peak() -> None:
    """Reset the kernel's resident high-water mark (Linux ≥ 4.0), so imports do not count."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass


def _peak_rss() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _worker(conn: Any, task: str, impl: str, path: str, repeat: int) -> None:
    import defusedxml.ElementTree  # noqa: F401 - every peer's imports before the RSS baseline
    import ezc3d  # noqa: F401
    import pandas  # noqa: F401
    import pyarrow.csv  # noqa: F401
    import xcski.io  # noqa: F401

    fn = IMPLS[task][impl]
    base = _rss()
    _reset_peak()
    out = fn(path)  # first run: peak RSS above the baseline (also warms the page cache)
    peak = _peak_rss()
    tracemalloc.start()  # second run: Python/numpy allocations traced (slow, so not timed)
    fn(path)
    _, traced = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(path)
        best = min(best, time.perf_counter() - t0)
    extra = out if isinstance(out, dict) else {}
    conn.send(
        {"seconds": best, "peak_mb": max(peak - base, 0) / 1e6, "traced_peak_mb": traced / 1e6, **extra}
    )
    conn.close()


def measure(task: str, impl: str, path: Path, repeat: int) -> dict[str, Any]:
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_worker, args=(child, task, impl, str(path), repeat))
    proc.start()
    child.close()
    row = parent.recv()
    proc.join()
    return row


# ---------------------------------------------------------------- c3d
def make_c3d(path: Path, seconds: float) -> int:
    import ezc3d

    n = int(seconds * 1000)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [1000]
    c["parameters"]["POINT"]["LABELS"]["value"] = [f"M{i:02d}" for i in range(37)]
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    rng = np.random.default_rng(0)
    pts = np.ones((4, 37, n))
    pts[:3] = rng.uniform(-2000, 2000, (3, 37, n))
    c["data"]["points"] = pts
    c.write(str(path))
    return n


def c3d_xcski(path: str) -> dict[str, Any]:
    from xcski.io import read_c3d

    rec = read_c3d(path)
    return {"out_mb": rec.data.nbytes / 1e6}


def c3d_xcski_ezc3d_engine(path: str) -> dict[str, Any]:
    from xcski.io import read_c3d

    rec = read_c3d(path, engine="ezc3d")  # ezc3d in a forked child, as for untrusted uploads
    return {"out_mb": rec.data.nbytes / 1e6}


def c3d_ezc3d(path: str) -> dict[str, Any]:
    import ezc3d

    c = ezc3d.c3d(path)
    return {"out_mb": c["data"]["points"].nbytes / 1e6}


# c3d files with force plates that ezc3d also reads (ezc3d has no MIPS and misreads BTS type 1)
_SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
PLATE_FILES = [
    *(
        _SHARED / "c3d-samples" / n
        for n in (
            "sample01-Eb015pi.c3d",
            "sample01-Eb015pr.c3d",
            "sample01-Eb015vi.c3d",
            "sample01-Eb015vr.c3d",
            "sample02-DEC_INT.C3D",
            "sample02-Dec_real.c3d",
            "sample02-pc_int.c3d",
            "sample02-pc_real.c3d",
            "sample04-sub_labels.c3d",
            "sample08-TESTAPI.c3d",
            "sample08-TESTBPI.c3d",
            "sample08-TESTCPI.c3d",
            "sample08-TESTDPI.c3d",
            "sample09-PlugInC3D.c3d",
            "sample10-TYPE-2.C3D",
            "sample10-TYPE-4.C3D",
            "sample10-type-2a.c3d",
            "sample10-type-4a.c3d",
            "sample15-FP1.C3D",
            "sample15-FP2.C3D",
            "sample21-sample21.c3d",
            "sample24-MotionMonitorC3D.c3d",
        )
    ),
    _SHARED / "external" / "kineticstoolkit" / "walk.c3d",
    _SHARED / "external" / "opensim-core" / "walking2.c3d",
    _SHARED / "external" / "pyomeca-ezc3d" / "Qualisys.c3d",
]


def make_plate_list(path: Path) -> int:
    """The benchmark input is a list of the real files (one path a line)."""
    files = [f for f in PLATE_FILES if f.is_file()]
    path.write_text("\n".join(str(f) for f in files))
    return len(files)


def plates_xcski(path: str) -> dict[str, Any]:
    from xcski.io import read_c3d

    n, times = 0, []
    for f in Path(path).read_text().splitlines():
        t0 = time.perf_counter()
        n += len(read_c3d(f).force_plates)  # default load: markers, analogs, plates (numpy)
        times.append(time.perf_counter() - t0)
    return {"plates": n, "median_file_s": float(np.median(times))}


def plates_ezc3d(path: str) -> dict[str, Any]:
    import ezc3d

    n, times = 0, []
    for f in Path(path).read_text().splitlines():
        t0 = time.perf_counter()
        n += len(ezc3d.c3d(f, extract_forceplat_data=True)["data"]["platform"])
        times.append(time.perf_counter() - t0)
    return {"plates": n, "median_file_s": float(np.median(times))}


# ---------------------------------------------------------------- mvnx
SEGMENTS = [f"Segment{i}" for i in range(23)]
JOINTS = [f"j{i}" for i in range(22)]
SENSORS = [f"Sensor{i}" for i in range(17)]


def make_mvnx(path: Path, target_mb: float) -> int:
    from xcski.io import write_mvnx

    rng = np.random.default_rng(1)
    # ~2.63 kB per frame for a full 23-segment suit with free acceleration (6-digit values)
    n = int(target_mb * 1e6 / 2630)
    write_mvnx(
        path,
        rate=60.0,
        segments=SEGMENTS,
        joints=JOINTS,
        sensors=SENSORS,
        joint_angles=rng.uniform(-1, 1, (n, 22, 3)),
        orientation=rng.uniform(-1, 1, (n, 23, 4)),
        position=rng.uniform(-5, 5, (n, 23, 3)),
        free_acceleration=rng.uniform(-20, 20, (n, 17, 3)),
        calibration={
            "npose": {"orientation": np.tile([1.0, 0, 0, 0], (23, 1)), "position": np.zeros((23, 3))}
        },
    )
    return n


def mvnx_xcski(path: str) -> dict[str, Any]:
    from xcski.io import read_mvnx

    rec = read_mvnx(path)
    out = rec.data.nbytes + rec.orientation.nbytes + rec.position.nbytes + rec.time.nbytes
    out += rec.free_acceleration.nbytes if rec.free_acceleration is not None else 0
    return {"out_mb": out / 1e6}


def mvnx_dom(path: str) -> dict[str, Any]:
    """Peer: the whole-tree approach (defusedxml ElementTree.parse, then numbers per frame)."""
    from defusedxml.ElementTree import parse

    root = parse(path).getroot()
    ns = "{http://www.xsens.com/mvn/mvnx}"
    rows: dict[str, list[np.ndarray]] = {
        "orientation": [],
        "position": [],
        "jointAngle": [],
        "sensorFreeAcceleration": [],
    }
    for frame in root.iter(f"{ns}frame"):
        if frame.get("type") != "normal":
            continue
        for name, acc in rows.items():
            el = frame.find(f"{ns}{name}")
            acc.append(np.array(el.text.split(), dtype=float))
    arrays = [np.vstack(v) for v in rows.values()]
    return {"out_mb": sum(a.nbytes for a in arrays) / 1e6}


# ---------------------------------------------------------------- imu csv
def make_imu(path: Path, seconds: float) -> int:
    from xcski.io import write_imu_csv

    n = int(seconds * 1000)
    rng = np.random.default_rng(2)
    t = np.arange(n) / 1000.0
    write_imu_csv(
        path, t, rng.normal(0, 5, (n, 3)), rng.normal(0, 2, (n, 3)), acc_unit="m/s^2", gyro_unit="rad/s"
    )
    return n


def imu_xcski(path: str) -> dict[str, Any]:
    from xcski.io import read_imu_csv

    rec = read_imu_csv(path)
    return {"out_mb": rec.data.nbytes / 1e6}


def imu_loadtxt(path: str) -> dict[str, Any]:
    a = np.loadtxt(path, delimiter=",", skiprows=1)
    return {"out_mb": a.nbytes / 1e6}


def imu_pandas(path: str) -> dict[str, Any]:
    import pandas as pd

    a = pd.read_csv(path, dtype=np.float64).to_numpy()
    return {"out_mb": a.nbytes / 1e6}


def imu_pyarrow(path: str) -> dict[str, Any]:
    import pyarrow.csv as pacsv

    t = pacsv.read_csv(path)
    a = np.column_stack([c.to_numpy() for c in t.columns])
    return {"out_mb": a.nbytes / 1e6}


IMPLS: dict[str, dict[str, Callable[[str], dict[str, Any]]]] = {
    "c3d_16s_37markers_1kHz": {
        "xcski": c3d_xcski,
        "xcski_engine_ezc3d": c3d_xcski_ezc3d_engine,
        "ezc3d": c3d_ezc3d,
    },
    "c3d_with_plates_real": {"xcski": plates_xcski, "ezc3d": plates_ezc3d},
    "mvnx_stream": {"xcski": mvnx_xcski, "defusedxml_dom": mvnx_dom},
    "imu_csv_1kHz_6axis": {
        "xcski": imu_xcski,
        "pyarrow.csv": imu_pyarrow,
        "pandas": imu_pandas,
        "numpy.loadtxt": imu_loadtxt,
    },
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="smaller inputs, done in under a minute")
    ap.add_argument("--json", type=Path, help="write the rows as JSON")
    args = ap.parse_args()
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        c3d_path = d / "trial.c3d"
        n_c3d = make_c3d(c3d_path, 16.0)  # the thesis trial size even in --quick: it is small
        mvnx_path = d / "suit.mvnx"
        n_mvnx = make_mvnx(mvnx_path, 4.0 if args.quick else 100.0)
        imu_path = d / "imu.csv"
        n_imu = make_imu(imu_path, 120.0 if args.quick else 3600.0)
        plate_list = d / "plate_files.txt"
        n_plate_files = make_plate_list(plate_list)
        cases = [
            ("c3d_16s_37markers_1kHz", c3d_path, n_c3d, 1 if args.quick else 3),
            ("c3d_with_plates_real", plate_list, n_plate_files, 3 if args.quick else 7),
            ("mvnx_stream", mvnx_path, n_mvnx, 1),
            ("imu_csv_1kHz_6axis", imu_path, n_imu, 2 if args.quick else 1),
        ]
        for task, path, n, repeat in cases:
            size_mb = path.stat().st_size / 1e6
            if path == plate_list:  # the input is the listed files
                size_mb = sum(Path(f).stat().st_size for f in path.read_text().splitlines()) / 1e6
            for impl in IMPLS[task]:
                repeat_i = 1 if args.quick and impl == "numpy.loadtxt" else repeat
                row = measure(task, impl, path, repeat_i)
                row.update(
                    {
                        "impl": impl,
                        "task": task,
                        "n": n,
                        "file_mb": size_mb,
                        "mb_per_s": size_mb / row["seconds"],
                    }
                )
                rows.append(row)
                print(
                    f"  {task:24s} {impl:18s} {row['seconds']:8.3f} s  {row['mb_per_s']:7.1f} MB/s",
                    flush=True,
                )
    print()
    print(
        f"{'task':24s} {'impl':18s} {'n':>9s} {'file MB':>8s} {'s':>8s} {'MB/s':>7s} {'peak MB':>8s} "
        f"{'traced MB':>9s} {'out MB':>7s} {'vs xcski':>8s}"
    )
    for task in IMPLS:
        ours = next(r for r in rows if r["task"] == task and r["impl"] == "xcski")
        for r in (r for r in rows if r["task"] == task):
            r["ratio_vs_xcski"] = r["seconds"] / ours["seconds"]
            print(
                f"{r['task']:24s} {r['impl']:18s} {r['n']:9d} {r['file_mb']:8.1f} {r['seconds']:8.3f} "
                f"{r['mb_per_s']:7.1f} {r['peak_mb']:8.1f} {r['traced_peak_mb']:9.1f} "
                f"{r.get('out_mb', 0):7.1f} "
                f"{r['ratio_vs_xcski']:8.2f}"
            )
    c3d = next(r for r in rows if r["task"] == "c3d_16s_37markers_1kHz" and r["impl"] == "xcski")
    fp = next(r for r in rows if r["task"] == "c3d_with_plates_real" and r["impl"] == "ezc3d")
    fp_ours = next(r for r in rows if r["task"] == "c3d_with_plates_real" and r["impl"] == "xcski")
    mv = next(r for r in rows if r["task"] == "mvnx_stream" and r["impl"] == "xcski")
    imu = next(r for r in rows if r["task"] == "imu_csv_1kHz_6axis" and r["impl"] == "xcski")
    print()
    print(f"c3d 16 s: {c3d['seconds']:.3f} s (target < 0.3 s)")
    print(
        f"mvnx: peak traced {mv['traced_peak_mb']:.1f} MB = "
        f"{mv['traced_peak_mb'] / mv['out_mb']:.2f}× output "
        f"(RSS {mv['peak_mb'] / mv['out_mb']:.2f}×; target < 3×), {mv['mb_per_s']:.1f} MB/s"
    )
    print(f"imu csv: {imu['mb_per_s']:.1f} MB/s (target > 50 MB/s)")
    print(
        f"c3d with plates, {fp['n']} real files: xcski {1.0 / fp['ratio_vs_xcski']:.2f}× the time of "
        f"ezc3d with plates in total, {fp_ours['median_file_s'] / fp['median_file_s']:.2f}× per file "
        f"(median {1e3 * fp_ours['median_file_s']:.1f} ms vs {1e3 * fp['median_file_s']:.1f} ms; "
        "target ≤ 0.5×)"
    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "2")
    raise SystemExit(main())
