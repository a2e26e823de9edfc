"""`xcski dtw A.csv B.csv [--column NAME] [--metric ...] [--window W] --json OUT`: align two recordings."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from xcski.engines.dtw import dtw


def read_numeric_csv(path: Path, columns: list[str] | None) -> np.ndarray:
    """Plain numeric CSV (comma, semicolon or tab separated), with or without one header row.

    ``columns`` picks columns by header name or 0-based index; without it the file must have exactly
    one column (several columns become channels only when named, so a time column is never warped).
    """
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise ValueError(f"{path}: cannot read ({exc.strerror})") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"{path}: no data")
    delim = max((",", ";", "\t"), key=lambda d: lines[0].count(d))
    if lines[0].count(delim) == 0:
        delim = ","
    first = [c.strip() for c in lines[0].split(delim)]
    try:
        [float(c) for c in first]
        header: list[str] | None = None
        body = lines
        start_line = 1
    except ValueError:
        header = first
        body = lines[1:]
        start_line = 2
    rows = []
    for k, ln in enumerate(body):
        cells = [c.strip() for c in ln.split(delim)]
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise ValueError(f"{path}: line {k + start_line}: non-numeric value in {ln!r}") from None
    width = len(rows[0]) if rows else 0
    for k, r in enumerate(rows):
        if len(r) != width:
            raise ValueError(f"{path}: line {k + start_line}: {len(r)} columns, expected {width}")
    if not rows:
        raise ValueError(f"{path}: header but no data rows")
    data = np.asarray(rows, dtype=np.float64)
    if columns is None:
        if data.shape[1] != 1:
            names = header if header is not None else [str(i) for i in range(data.shape[1])]
            raise ValueError(f"{path}: {data.shape[1]} columns ({', '.join(names)}); choose with --column")
        return data[:, 0]
    idx = []
    for c in columns:
        if header is not None and c in header:
            idx.append(header.index(c))
        elif c.isdigit() and int(c) < data.shape[1]:
            idx.append(int(c))
        else:
            known = f" (columns: {', '.join(header)})" if header else ""
            raise ValueError(f"{path}: no column {c!r}{known}")
    return data[:, idx[0]] if len(idx) == 1 else data[:, idx]


def run(args: argparse.Namespace) -> int:
    cols = [c.strip() for c in args.column.split(",")] if args.column else None
    try:
        a = read_numeric_csv(Path(args.a), cols)
        b = read_numeric_csv(Path(args.b), cols)
        res = dtw(a, b, metric=args.metric, step_pattern=args.step_pattern, window=args.window,
                  open_begin=args.open_begin, open_end=args.open_end, return_path=not args.no_path)
    except ValueError as exc:
        print(f"xcski dtw: {exc}", file=sys.stderr)
        return 2
    out: dict[str, Any] = {
        "a": str(args.a), "b": str(args.b), "n": res.n, "m": res.m, "metric": res.metric,
        "step_pattern": res.step_pattern, "window": res.window, "open_begin": res.open_begin,
        "open_end": res.open_end, "distance": res.distance,
        "normalized_distance": None if np.isnan(res.normalized_distance) else res.normalized_distance,
        "path": None if res.path is None else res.path.tolist(),
    }
    text = json.dumps(out)
    if args.json == "-":
        print(text)
    else:
        Path(args.json).write_text(text, encoding="utf-8")
        print(f"distance {res.distance:.6g} (normalised {res.normalized_distance:.6g}), "
              f"{'no path' if res.path is None else f'path of {len(res.path)} steps'} -> {args.json}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("dtw", help="dynamic time warping of two CSV recordings (thesis §4.1)",
                              description="Align B to A with DTW; write distance and warping path as JSON.")
    p.add_argument("a", help="query CSV (numeric columns, optional header)")
    p.add_argument("b", help="reference CSV")
    p.add_argument("--column", help="column name(s) or 0-based index(es), comma-separated (channels)")
    p.add_argument("--metric", default="manhattan", choices=["manhattan", "euclidean", "sqeuclidean"])
    p.add_argument("--step-pattern", default="symmetric1", choices=["symmetric1", "symmetric2"])
    p.add_argument("--window", type=int, default=None, help="Sakoe–Chiba band: |i - j| <= W samples")
    p.add_argument("--open-begin", action="store_true", help="A may start anywhere in B")
    p.add_argument("--open-end", action="store_true", help="A may end anywhere in B")
    p.add_argument("--no-path", action="store_true", help="distance only (fastest)")
    p.add_argument("--json", required=True, help="output JSON file ('-' for stdout)")
    p.set_defaults(func=run)
