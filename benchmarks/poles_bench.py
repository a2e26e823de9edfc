"""Pole orientation and pipeline speed/accuracy against peer libraries, measured in the same run (issue 6).

Tasks
- ``swing``: the thesis's inverted-pendulum swing (±15.12°, 30.24° travel, 0.5 °/s gyro bias, YEI noise
  floor) at 100 and 1000 Hz, 60 s (and 1 h without ``--quick``): roll/pitch RMSE, median p2p travel.
- ``broad``: the four BROAD trials (real IMU, optical truth): inclination RMSE over ``movement`` samples,
  raw and — the headline, issue 23 — with the optical reference shifted by the camera lag measured once
  per trial from gyro vs optical rate and applied to every method alike; a last column also scores the
  rectangle-rule peers half a sample earlier (their dt/2 lead; not like for like). The thesis method
  (McGinnis with its 10-Hz prefilter) and the same filter with ``prefilter=False`` both run.
- ``pipeline``: ``analyze`` on a synthetic poling session (grip + tip IMU at 1 kHz + button): samples/s.
- ``session``: the whole default ``analyze`` (sync, orientation, all four contact methods, validation,
  cycles, force) on a 1-h poling session at 1 kHz, grip + tip (``--session-minutes``; 10 with
  ``--quick``): samples/s per core (grip + tip samples / process CPU s), peak traced memory, event and
  pitch accuracy; our orientation alone and vqf's on the same grip stream, for a ratio.
- ``compile``: numba compile time of the pipeline (fresh private cache dir, in a subprocess) and the
  cache-load time of a new process (``--compile``; on by default, off with ``--quick``); every other row
  is timed warm.

Peers: ``vqf`` (offline and real-time), ``imufusion`` (Python loop over its C core), ``ahrs``
(Complementary, Madgwick, Mahony; pure Python) — peers get the gyro debiased with the still-period mean.
Each fast implementation runs three times: a first call (``first s``: numba cache load, lazy imports), a
timed call, and a call under tracemalloc for the peak memory (numpy and numba buffers are traced; the
timed call is not slowed by tracing). Pure-Python ahrs runs once and is not traced (tracing slows it ~10×).

    python benchmarks/poles_bench.py [--quick] [--session-minutes M] [--[no-]compile] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
BROAD = REPO.parent / "shared" / "data" / "external" / "broad"

from xcski.engines.poles import analyze, estimate_orientation  # noqa: E402
from xcski.engines.poles.orientation import quat_to_dcm, roll_pitch_from_up  # noqa: E402
from xcski.engines.poles.synthetic import pendulum_swing, pole_session  # noqa: E402

Up = np.ndarray


HELD_MB: dict[int, float] = {}  # traced memory still held by a result after its call, by id(result)


def _measure(
    fn: Callable[..., Any], *args: Any, warm: bool = True, memory: bool = True
) -> tuple[Any, float, float, float, float]:
    """(result, wall s, CPU s, tracemalloc peak MB, first-call wall s). The shared 2-core machine is often
    overloaded, so the per-core throughput is computed from the process CPU time; wall time is reported
    beside it. ``warm``: a first call (numba cache load, imports) is made and timed separately; ``memory``:
    one more call under tracemalloc gives the peak (NaN when not measured) and, in ``HELD_MB``, what the
    returned result itself keeps allocated."""
    first = float("nan")
    if warm:
        t0 = time.perf_counter()
        fn(*args)
        first = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    peak = float("nan")
    if memory:
        del out
        tracemalloc.start()
        out = fn(*args)
        held_b, peak_b = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        peak = peak_b / 2**20
        HELD_MB[id(out)] = held_b / 2**20
    return out, wall, cpu, peak, first


# ---- implementations: each returns the lab vertical in sensor axes (n×3) -----------------------------


def _debias(gyr: np.ndarray, still: slice) -> np.ndarray:
    return gyr - gyr[still].mean(axis=0)


def ours(method: str, grip_offset: np.ndarray | None = None, **gains: Any) -> Callable[..., Up]:
    def run(acc: np.ndarray, gyr: np.ndarray, rate: float, still: slice) -> Up:
        return estimate_orientation(acc, gyr, rate, method=method, grip_offset=grip_offset, **gains).up

    return run


def vqf_realtime(acc: np.ndarray, gyr: np.ndarray, rate: float, still: slice) -> Up:
    import vqf

    out = vqf.VQF(1.0 / rate).updateBatch(
        np.ascontiguousarray(_debias(gyr, still)), np.ascontiguousarray(acc)
    )
    return quat_to_dcm(out["quat6D"])[:, 2, :]


def imufusion_default(acc: np.ndarray, gyr: np.ndarray, rate: float, still: slice) -> Up:
    import imufusion

    a = imufusion.Ahrs()
    a.set_settings(
        imufusion.AhrsSettings(
            sample_rate=int(round(rate)),
            convention=imufusion.CONVENTION_NWU,
            gain=0.5,
            gyroscope_range=2000,
            acceleration_rejection=0,
            magnetic_rejection=0,
            rejection_timeout=0,
        )
    )
    g = np.degrees(_debias(gyr, still))
    f = acc / 9.80665
    q = np.empty((acc.shape[0], 4))
    for k in range(acc.shape[0]):
        a.update_no_magnetometer(g[k], f[k])
        q[k] = a.get_quaternion()
    return quat_to_dcm(q)[:, 2, :]


def ahrs_filter(name: str, **kw: Any) -> Callable[..., Up]:
    def run(acc: np.ndarray, gyr: np.ndarray, rate: float, still: slice) -> Up:
        import ahrs

        cls = getattr(ahrs.filters, name)
        g = _debias(gyr, still)
        if name == "Complementary":
            f = cls(gyr=g, acc=acc, frequency=rate, **kw)
        else:
            f = cls(gyr=g, acc=acc, frequency=rate, **kw)
        return quat_to_dcm(np.asarray(f.Q))[:, 2, :]

    return run


def peers(include_slow: bool) -> dict[str, Callable[..., Up]]:
    from importlib.util import find_spec

    p: dict[str, Callable[..., Up]] = {
        "vqf_offline": ours("vqf"),
        "vqf_realtime": vqf_realtime,
    }
    # the other peers are optional extras: a run without them says so instead of stopping
    if find_spec("imufusion") is not None:
        p["imufusion_default"] = imufusion_default
    else:
        print("imufusion not installed: its rows are skipped")
    if include_slow and find_spec("ahrs") is not None:
        p["ahrs_complementary"] = ahrs_filter("Complementary")
        p["ahrs_madgwick"] = ahrs_filter("Madgwick")
        p["ahrs_mahony"] = ahrs_filter("Mahony")
    elif include_slow:
        print("ahrs not installed: its rows are skipped")
    return p


# ---- tasks --------------------------------------------------------------------------------------------


def _p2p(pitch: np.ndarray, t: np.ndarray, t0: float, t1: float) -> float:
    vals = [np.ptp(pitch[(t >= k) & (t < k + 1)]) for k in range(int(np.ceil(t0)), int(np.floor(t1)))]
    return float(np.degrees(np.median(vals)))


def swing_rows(rate: float, duration: float, ahrs_limit: int) -> list[dict[str, Any]]:
    s = pendulum_swing(rate=rate, duration=duration, seed=2)
    still = slice(0, int(s.still[0] * rate) - 1)
    n = s.time.size
    impls: dict[str, Callable[..., Up]] = {
        "ours_pole_pendulum": ours("pole", s.grip_offset),
        "ours_pole": ours("pole"),
        "ours_mcginnis": ours("mcginnis"),
    }
    impls.update(peers(include_slow=n <= ahrs_limit))
    rows = []
    for name, fn in impls.items():
        fast = not name.startswith("ahrs")
        up, sec, cpu, mb, first = _measure(fn, s.acc, s.gyro, rate, still, warm=fast, memory=fast)
        roll, pitch = roll_pitch_from_up(up)
        sw = (s.time > s.still[0]) & (s.time < s.still[0] + duration)
        last = s.time > s.still[0] + duration - 60.0
        rows.append(
            {
                "impl": name,
                "task": f"swing_{int(rate)}Hz_{int(duration)}s",
                "n": n,
                "seconds": sec,
                "cpu_seconds": cpu,
                "peak_mb": mb,
                "first_call_s": first,
                "samples_per_s": n / cpu,
                "roll_rmse_deg": float(np.degrees(np.sqrt(np.mean(roll[sw] ** 2)))),
                "pitch_rmse_deg": float(np.degrees(np.sqrt(np.mean((pitch - s.pitch)[sw] ** 2)))),
                "pitch_rmse_last_minute_deg": float(
                    np.degrees(np.sqrt(np.mean((pitch - s.pitch)[last & sw] ** 2)))
                ),
                "p2p_deg": _p2p(pitch, s.time, s.still[0] + 3, s.still[0] + duration - 3),
            }
        )
    return rows


def _lag(gyr: np.ndarray, quat: np.ndarray, rate: float, mv: np.ndarray) -> float:
    sys.path.insert(0, str(REPO / "tests" / "engines" / "poles"))
    from test_poles_broad import reference_lag

    return reference_lag(gyr, quat, rate, mv)


def _incl(up: np.ndarray, quat: np.ndarray, mv: np.ndarray, lag: float) -> float:
    from test_poles_broad import inclination_rmse_deg

    return inclination_rmse_deg(up, quat, mv, lag)


def broad_rows(trials: list[str], include_slow: bool) -> list[dict[str, Any]]:
    import h5py

    rows = []
    for trial in trials:
        with h5py.File(BROAD / trial, "r") as h:
            acc, gyr, quat = h["imu_acc"][:], h["imu_gyr"][:], h["opt_quat"][:]
            mv = h["movement"][:].astype(bool)
            rate = float(h.attrs["sampling_rate"])
        still = slice(0, int(np.argmax(mv)) - 1)
        lag = _lag(gyr, quat, rate, mv)
        impls = {
            "ours_pole": ours("pole"),
            "ours_mcginnis (thesis)": ours("mcginnis"),
            "ours_mcginnis prefilter=False": ours("mcginnis", prefilter=False),
        }
        impls.update(peers(include_slow))
        for name, fn in impls.items():
            fast = not name.startswith("ahrs")
            up, sec, cpu, mb, first = _measure(fn, acc, gyr, rate, still, warm=fast, memory=fast)
            # the headline column scores every method against the same reference: the optical orientation
            # shifted by the camera lag measured once per trial (gyro vs optical rate). Rectangle-rule
            # filters (all peers) lead by dt/2; the last column also scores them at that lag − ½ sample
            # (their own best alignment, not like for like)
            rect = not name.startswith("ours")
            rows.append(
                {
                    "impl": name,
                    "task": f"broad_{trial[:2]}",
                    "n": acc.shape[0],
                    "seconds": sec,
                    "cpu_seconds": cpu,
                    "peak_mb": mb,
                    "first_call_s": first,
                    "samples_per_s": acc.shape[0] / cpu,
                    "camera_lag_samples": lag,
                    "inclination_rmse_raw_deg": _incl(up, quat, mv, 0.0),
                    "inclination_rmse_deg": _incl(up, quat, mv, lag),
                    "incl_rmse_own_lead_deg": _incl(up, quat, mv, lag - (0.5 if rect else 0.0)),
                }
            )
    return rows


def pipeline_rows(n_cycles: int) -> list[dict[str, Any]]:
    s = pole_session(n_cycles=n_cycles, seed=5)
    kw = s.analyze_kwargs()
    rows = []
    for label, extra in (
        ("all_methods", {}),
        ("pendulum_only", {"methods": ("pendulum",)}),
    ):
        res, sec, cpu, mb, first = _measure(
            lambda e=extra: analyze(s.grip.acc, s.grip.gyro, s.grip.rate, **kw, **e)
        )
        n = s.grip.time.size + s.tip.time.size
        plant = res.validation.get("pendulum", "plant")
        lift = res.validation.get("pendulum", "lift")
        rows.append(
            {
                "impl": f"ours_analyze_{label}",
                "task": f"pipeline_{n_cycles}_cycles",
                "n": n,
                "seconds": sec,
                "cpu_seconds": cpu,
                "peak_mb": mb,
                "first_call_s": first,
                "samples_per_s": n / cpu,
                "plant_bias_ms": plant.bias_ms,
                "plant_sd_ms": plant.sd_ms,
                "lift_bias_ms": lift.bias_ms,
                "lift_sd_ms": lift.sd_ms,
                "sync_tip_residual_ms": 1e3 * res.sync["tip"].residual_rms,
                "sync_button_residual_ms": 1e3 * res.sync["button"].residual_rms,
            }
        )
    return rows


def session_rows(minutes: float) -> list[dict[str, Any]]:
    """The whole default pipeline on a long session (1 h at 1 kHz, grip + tip, by default)."""
    n_cycles = max(10, int(round((minutes * 60.0 - 20.0) / 1.2)))  # 1.2-s cycles + ~20 s of still and taps
    t0 = time.perf_counter()
    s = pole_session(n_cycles=n_cycles, seed=5)
    gen = time.perf_counter() - t0
    dur = float(s.grip.time[-1])
    label = f"session_{dur / 60:.0f}min_1kHz"
    kw = s.analyze_kwargs()
    res, sec, cpu, mb, first = _measure(lambda: analyze(s.grip.acc, s.grip.gyro, s.grip.rate, **kw))
    n = s.grip.time.size + s.tip.time.size
    inputs_mb = sum(a.nbytes for a in (s.grip.acc, s.grip.gyro, s.tip.acc, s.tip.gyro)) / 2**20
    plant, lift = (
        res.validation.get("pendulum", "plant"),
        res.validation.get("pendulum", "lift"),
    )
    sk = (s.grip.time > s.info["skiing"][0]) & (s.grip.time < s.info["skiing"][1])
    pitch_err = np.degrees(np.sqrt(np.mean((res.orientation.pitch - s.pitch)[sk] ** 2)))
    rows: list[dict[str, Any]] = [
        {
            "impl": "ours_analyze_default",
            "task": f"{label}_grip+tip_whole_pipeline",
            "n": n,
            "seconds": sec,
            "cpu_seconds": cpu,
            "peak_mb": mb,
            "first_call_s": first,
            "samples_per_s": n / cpu,
            "input_imu_mb": inputs_mb,
            "result_held_mb": HELD_MB.get(id(res), float("nan")),
            "hour_cpu_s": cpu * 3600.0 / dur,
            "plant_bias_ms": plant.bias_ms,
            "plant_sd_ms": plant.sd_ms,
            "lift_bias_ms": lift.bias_ms,
            "lift_sd_ms": lift.sd_ms,
            "plant_detection": plant.detection_rate,
            "pitch_rmse_deg": float(pitch_err),
            "generate_s": gen,
        }
    ]
    del res
    # orientation alone on the grip stream, against vqf on the same samples
    still = slice(0, int(s.info["still"] * s.grip.rate) - 1)
    impls: dict[str, Callable[..., Up]] = {
        "ours_pole_pendulum": ours("pole", s.grip.offset),
        "vqf_offline": ours("vqf"),
        "vqf_realtime": vqf_realtime,
    }
    for name, fn in impls.items():
        up, sec, cpu, mb, first = _measure(fn, s.grip.acc, s.grip.gyro, s.grip.rate, still)
        _, pitch = roll_pitch_from_up(up)
        rows.append(
            {
                "impl": name,
                "task": f"{label}_grip_orientation",
                "n": s.grip.time.size,
                "seconds": sec,
                "cpu_seconds": cpu,
                "peak_mb": mb,
                "first_call_s": first,
                "samples_per_s": s.grip.time.size / cpu,
                "pitch_rmse_deg": float(np.degrees(np.sqrt(np.mean((pitch - s.pitch)[sk] ** 2)))),
            }
        )
    return rows


_COMPILE_PROBE = """
import json, sys, time
t0 = time.perf_counter()
from xcski.engines.poles import analyze
from xcski.engines.poles.synthetic import pole_session
t_import = time.perf_counter() - t0
s = pole_session(n_cycles=6, rate=1000.0, seed=3)
kw = s.analyze_kwargs()
t0 = time.perf_counter()
analyze(s.grip.acc, s.grip.gyro, s.grip.rate, **kw)
first = time.perf_counter() - t0
t0 = time.perf_counter()
analyze(s.grip.acc, s.grip.gyro, s.grip.rate, **kw)
warm = time.perf_counter() - t0
print(json.dumps({"import": t_import, "first": first, "warm": warm, "n": int(s.grip.time.size)}))
"""


def compile_rows() -> list[dict[str, Any]]:
    """numba compile time (empty private cache) and cache-load time (second process, same cache) of
    ``analyze``; the shared cache of the checkout is not touched."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="poles_numba_") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(REPO / "backend"))
        for label in ("cold_compile", "cache_load"):
            out = subprocess.run(
                [sys.executable, "-c", _COMPILE_PROBE],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            r = json.loads(out.stdout.strip().splitlines()[-1])
            rows.append(
                {
                    "impl": f"ours_analyze_{label}",
                    "task": "compile",
                    "n": r["n"],
                    "seconds": r["first"],
                    "cpu_seconds": r["first"],
                    "peak_mb": float("nan"),
                    "first_call_s": r["first"],
                    "samples_per_s": r["n"] / r["first"],
                    "jit_s": r["first"] - r["warm"],
                    "import_s": r["import"],
                    "warm_call_s": r["warm"],
                }
            )
    return rows


def print_table(rows: list[dict[str, Any]]) -> None:
    by_task: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_task.setdefault(r["task"], []).append(r)
    for task, rs in by_task.items():
        # "vs ours": speed relative to the first of our implementations in the task (> 1 = faster than ours)
        ref = next((r for r in rs if r["impl"].startswith("ours")), rs[0])
        print(f"\n== {task} (n = {rs[0]['n']})")
        skip = (
            "impl",
            "task",
            "n",
            "seconds",
            "cpu_seconds",
            "peak_mb",
            "samples_per_s",
            "first_call_s",
        )
        keys = [k for k in rs[0] if k not in skip]
        print(
            f"{'impl':28s} {'wall s':>8s} {'cpu s':>8s} {'M/s/cpu':>8s} {'vs ours':>7s} {'MB':>7s} "
            f"{'first s':>8s} " + " ".join(f"{k[:22]:>22s}" for k in keys)
        )
        for r in rs:
            ratio = ref["cpu_seconds"] / r["cpu_seconds"]
            vals = " ".join(
                f"{r.get(k, float('nan')):22.3f}" if isinstance(r.get(k), float) else f"{r.get(k)!s:>22s}"
                for k in keys
            )
            print(
                f"{r['impl']:28s} {r['seconds']:8.3f} {r['cpu_seconds']:8.3f} "
                f"{r['samples_per_s'] / 1e6:8.3f} {ratio:7.2f} "
                f"{r['peak_mb']:7.1f} {r.get('first_call_s', float('nan')):8.3f} {vals}"
            )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--quick",
        action="store_true",
        help="60-s swings, two BROAD trials, short session (< 1 min)",
    )
    ap.add_argument("--json", help="write the rows as JSON to this file")
    ap.add_argument(
        "--session-minutes",
        type=float,
        default=None,
        help="length of the whole-pipeline session (default 60; 10 with --quick; 0 skips it)",
    )
    ap.add_argument(
        "--tasks",
        default="swing,broad,pipeline,session,compile",
        help="comma-separated subset of swing, broad, pipeline, session, compile (default: all)",
    )
    ap.add_argument(
        "--compile",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="measure the numba compile time in a subprocess (default: on, off with --quick)",
    )
    args = ap.parse_args()
    minutes = args.session_minutes if args.session_minutes is not None else (10.0 if args.quick else 60.0)
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    tasks = {t.strip() for t in args.tasks.split(",") if t.strip()}
    unknown = tasks - {"swing", "broad", "pipeline", "session", "compile"}
    if unknown:
        ap.error(f"unknown task(s) {sorted(unknown)}")
    do_compile = "compile" in tasks and (args.compile if args.compile is not None else not args.quick)
    rows: list[dict[str, Any]] = compile_rows() if do_compile else []
    if args.quick:
        if "swing" in tasks:
            rows += swing_rows(100.0, 60.0, ahrs_limit=8000)
            rows += swing_rows(1000.0, 60.0, ahrs_limit=0)
        if "broad" in tasks:
            rows += broad_rows(sorted(p.name for p in BROAD.glob("*.hdf5")), False)
        if "pipeline" in tasks:
            rows += pipeline_rows(30)
    else:
        if "swing" in tasks:
            for rate in (100.0, 1000.0):
                rows += swing_rows(rate, 60.0, ahrs_limit=80_000)
                rows += swing_rows(rate, 3600.0, ahrs_limit=0)
        if "broad" in tasks:
            rows += broad_rows(sorted(p.name for p in BROAD.glob("*.hdf5")), True)
        if "pipeline" in tasks:
            rows += pipeline_rows(200)
    if minutes > 0 and "session" in tasks:
        rows += session_rows(minutes)
    print_table(rows)
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
