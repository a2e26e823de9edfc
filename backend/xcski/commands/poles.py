"""`xcski poles GRIP.csv [--tip TIP.csv] [--button BUTTON.csv] --json OUT`: pole angles and contact events.

Reads the grip IMU (and optionally the tip IMU and the push-button log) with the project's readers, runs
the whole pole pipeline (thesis ch. 5) and writes its summary, the per-cycle table and the validation
table as JSON; ``--cycles-csv`` also writes the per-cycle table as CSV (degrees, as the headers say).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from xcski.engines import poles


def _clean(value: Any) -> Any:
    """JSON-safe: NaN/inf → null, numpy scalars → Python."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def run(args: argparse.Namespace) -> int:
    from xcski import io as readers

    try:
        grip = readers.read_imu_csv(Path(args.grip))
        kwargs: dict[str, Any] = {}
        if args.tip:
            tip = readers.read_imu_csv(Path(args.tip))
            kwargs.update(tip_acc=tip.acc(), tip_gyro=tip.gyro(), tip_time=tip.time, tip_rate=tip.rate)
            if args.tip_offset is not None:
                kwargs["tip_offset"] = [0.0, 0.0, args.tip_offset]
        if args.button:
            b = readers.read_button_log(Path(args.button))
            state = b.raw_state if b.raw_state.size else b.data[:, 0]
            kwargs.update(button_time=b.time, button_state=state, button_stable=args.button_stable)
        manual: dict[str, float] = {}
        if args.tip_clock_offset is not None:
            manual["tip"] = args.tip_clock_offset
        if args.button_clock_offset is not None:
            manual["button"] = args.button_clock_offset
        result = poles.analyze(
            grip.acc(),
            grip.gyro(),
            grip.rate,
            pole_length=args.pole_length,
            grip_time=grip.time,
            orientation_method=args.orientation,
            sync=not args.no_sync,
            manual_offsets=manual or None,
            **kwargs,
        )
    except ValueError as exc:  # reader errors (readers.ReadError) and engine errors (incl. SyncError)
        print(f"xcski poles: {exc}", file=sys.stderr)
        return 2
    out = result.summary()
    out["inputs"] = {"grip": str(args.grip), "tip": args.tip, "button": args.button}
    out["cycle_rows"] = result.cycle_rows()
    text = json.dumps(_clean(out))
    if args.json == "-":
        print(text)
    else:
        Path(args.json).write_text(text, encoding="utf-8")
    if args.cycles_csv:
        with open(args.cycles_csv, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=list(poles.CYCLE_COLUMNS))
            w.writeheader()
            for row in result.cycle_rows():
                w.writerow({k: ("" if v is None else v) for k, v in row.items()})
    if args.json != "-":
        n = len(result.cycles)
        val = result.validation_rows()
        head = next((r for r in val if r["method"] == result.primary and r["event"] == "plant"), None)
        extra = f", plant vs button {head['bias_ms']:.1f} ± {head['sd_ms']:.1f} ms" if head else ""
        print(f"{n} cycles, {result.plant_times[result.primary].size} plants{extra} -> {args.json}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "poles",
        help="pole roll/pitch, pole plant and lift from pole IMUs (thesis ch. 5)",
        description="Analyse a grip IMU CSV (optionally tip IMU and push-button log): orientation, "
        "three-tap sync, contact events, per-cycle table and button validation, as JSON.",
    )
    p.add_argument("grip", help="grip IMU CSV (time, acc, gyro)")
    p.add_argument("--tip", help="tip IMU CSV")
    p.add_argument("--button", help="push-button log (time, 0/1 state)")
    p.add_argument("--pole-length", type=float, default=1.45, help="pole tip to grip sensor (m)")
    p.add_argument("--tip-offset", type=float, default=None, help="pole tip to tip sensor (m), default 0.1")
    p.add_argument("--orientation", default="pole", choices=list(poles.ORIENTATION_METHODS))
    p.add_argument("--button-stable", type=int, default=2, help="debounce: samples a state must hold")
    p.add_argument("--no-sync", action="store_true", help="clocks already agree: skip the three-tap sync")
    p.add_argument("--tip-clock-offset", type=float, default=None, help="manual tip clock offset (s)")
    p.add_argument("--button-clock-offset", type=float, default=None, help="manual button clock offset (s)")
    p.add_argument("--cycles-csv", help="also write the per-cycle table as CSV")
    p.add_argument("--json", required=True, help="output JSON file ('-' for stdout)")
    p.set_defaults(func=run)
