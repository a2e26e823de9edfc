"""`xcski inspect FILE [--kind K] [--json] [-o key=value ...]`: parse a recording, print its metadata."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from xcski.io import KINDS, ReadError, load


def _option(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"option {text!r} is not key=value")
    for cast in (int, float):
        try:
            return key, cast(value)
        except ValueError:
            pass
    if value.lower() in ("true", "false"):
        return key, value.lower() == "true"
    return key, value


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "inspect", help="read a recording (c3d, mvnx, IMU/binding/button text) and show its metadata"
    )
    p.add_argument("file", help="recording to read")
    p.add_argument("--kind", choices=KINDS, help="skip content detection")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument(
        "--option",
        "-o",
        action="append",
        type=_option,
        default=[],
        metavar="KEY=VALUE",
        help="reader option, e.g. -o rate=204.8 -o acc_unit=m/s^2 -o gyro_unit=deg/s",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        rec = load(args.file, kind=args.kind, **dict(args.option))
    except ReadError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    summary = rec.summary()
    if args.json:
        print(json.dumps(summary, indent=2, ensure_ascii=False))
        return 0
    print(
        f"{summary['source']}: {summary['kind']}, {summary['rate_hz']:g} Hz, {summary['n_frames']} frames, "
        f"{summary['duration_s']:.3f} s, {len(summary['channels'])} channels"
    )
    for key, value in summary.items():
        if key in (
            "source",
            "kind",
            "rate_hz",
            "n_frames",
            "duration_s",
            "channels",
            "meta",
            "point_labels",
            "analog_channels",
        ):
            continue
        if isinstance(value, list) and len(value) > 8:
            value = [*value[:8], f"... {len(value) - 8} more"]
        print(f"  {key}: {value}")
    names = [f"{c['name']} [{c['unit']}]" for c in summary["channels"][:12]]
    more = len(summary["channels"]) - len(names)
    print("  channels: " + ", ".join(names) + (f", ... {more} more" if more > 0 else ""))
    return 0
