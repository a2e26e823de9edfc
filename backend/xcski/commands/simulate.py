"""`xcski simulate --model 1 --preset thesis --strokes 30 [--set KEY=VALUE ...] --json OUT`.

Runs the skier model (thesis ch. 2/3) on the bundled synthetic reference stroke and writes every output
array (as nested lists) plus the summary to OUT; prints the summary's headline numbers.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np


def _parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _overrides(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        out[key.strip()] = _parse_value(value.strip())
    return out


def run(args: argparse.Namespace) -> int:
    from xcski.engines.simulation import simulate

    try:
        overrides = _overrides(args.set or [])

        def progress(fraction: float, stage: str) -> None:
            if args.verbose:
                print(f"{100 * fraction:5.1f} %  {stage}", file=sys.stderr)

        result = simulate(
            model=args.model, preset=args.preset, strokes=args.strokes, overrides=overrides, progress=progress
        )
    except ValueError as exc:
        print(f"xcski simulate: {exc}", file=sys.stderr)
        return 2
    summary = result.summary()
    if args.json:
        payload: dict[str, Any] = {"summary": summary}
        payload["arrays"] = {k: np.asarray(v).tolist() for k, v in result.to_arrays().items()}
        Path(args.json).write_text(json.dumps(payload, allow_nan=False))
    print(
        f"model {args.model}, preset {args.preset}: {len(summary['strokes'])} strokes, "
        f"mean travel speed {summary['mean_speed']:.3f} m/s, "
        f"max ‖C‖ {summary['max_constraint_violation']:.1e}"
    )
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="run the skate-skier multibody model (thesis ch. 2–3)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--model", type=int, choices=(1, 2), default=1, help="1: prismatic knee (ch. 2), 2: revolute"
    )
    p.add_argument("--preset", choices=("thesis", "field"), default="thesis")
    p.add_argument("--strokes", type=int, default=30)
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter (JSON value)")
    p.add_argument("--json", metavar="OUT", help="write all arrays and the summary as JSON")
    p.add_argument("-v", "--verbose", action="store_true", help="print progress per stroke")
    p.set_defaults(func=run)
